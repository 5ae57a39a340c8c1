"""``hullslam sweep``: one experiment over a grid of overrides and seeds, the cells run on Dask.

```
DIR/
  sweep.json         what DIR was made from: the base experiment as written, the --set
                     overrides, every cell id -> its overrides (a rerun must agree with it)
  cells.csv          id, status (done | failed | pending), the grid values and seed, error;
                     rewritten as cells finish
  recordings/<name>/ the recording of each simulated dataset, one per scenario config and
                     seed, shared by every cell that runs on it
  cells/<id>/        one run folder per cell (``hullslam run``), written by the worker
  failed/<id>.json   a failed cell: its overrides, the error and the traceback
  aggregate.csv      per group and metric: n, mean, std, worst (long format)
  aggregate.md       the same as a table
```

A cell id is a slug of its overrides plus a hash of them (``name-isam2__n_f-2__seed-3__c0e48097``),
so it names the same experiment on every rerun. Run folders appear atomically (``RunWriter``),
so an existing ``cells/<id>/`` is complete and never recomputed: rerunning the same command after
a kill continues where it stopped, and retries the failed cells. A rerun whose base experiment
(as written), ``--set`` or cell overrides differ from sweep.json is refused, and so is one that
lacks some of the cells DIR holds (another sweep); one that adds cells (more seeds or grid
values) continues DIR. The files the experiment points to (scenario, recording) are not
compared.

A cell whose dataset is a scenario runs on the shared recording of its scenario config (the
file with the experiment's ``dataset.overrides`` and seed): it is simulated once, before the
first cell that needs it, and the cell's experiment names it as its ``dataset.recording``.

Workers write their run folders themselves, so an external cluster (``--scheduler``) must see
DIR and the experiment's files at the same paths (a shared filesystem). One sweep at a time per
DIR: on an external cluster, cells already running when the sweep's process dies run to the
end, so wait for them before rerunning.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import platform
import re
import time
import traceback
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from hullslam import HullSlamError
from hullslam.config.base import (
    apply_overrides,
    dump_yaml,
    load_config,
    parse_override,
    read_yaml,
    validate,
)
from hullslam.config.schema import ScenarioConfig
from hullslam.config.sweep import SweepConfig, overlaps
from hullslam.evaluation.metrics import Metric, read_metrics
from hullslam.pipeline import (
    ExperimentConfig,
    Progress,
    check_experiment,  # run_experiment's start-up check
    run_experiment,
)
from hullslam.text import count

# Direction of a metric for the "worst" column, by name: larger is better for these ...
HIGHER_IS_BETTER = ("accepted", "precision", "recall", "f1", "inlier")
# ... and these describe the run without a better or worse (counts, distances travelled).
NO_DIRECTION = ("n_", "distance_")
WORST_RULE = ("worst: the smallest value of a metric where larger is better (name contains "
              f"{', '.join(HIGHER_IS_BETTER)}); none for metrics without a direction (name "
              f"starts with {', '.join(NO_DIRECTION)}); else (errors, times, warning counts) "
              "the value of largest magnitude, sign kept")


@dataclass(frozen=True)
class Cell:
    """One experiment of a sweep."""

    id: str
    overrides: tuple[tuple[str, Any], ...]  # (dotted key, value): grid keys in file order, seed
    data: dict[str, Any]  # the experiment as plain data: base < overrides < --set
    config: ExperimentConfig  # ``data`` validated
    recording: str | None = None  # its simulated dataset: the folder name in DIR/recordings/


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: every cell's experiment checked, nothing run yet."""

    path: Path  # the sweep YAML
    config: SweepConfig
    base_path: Path  # the base experiment YAML, absolute; dataset paths resolve against it
    base_data: dict[str, Any]  # the base experiment as written
    cli_overrides: tuple[tuple[str, Any], ...]  # --set on the sweep command line
    cells: tuple[Cell, ...]
    # The simulated datasets: folder name in DIR/recordings/ -> the scenario config (plain
    # data) that makes it.
    recordings: dict[str, dict[str, Any]]

    @property
    def group_keys(self) -> tuple[str, ...]:
        """The grid keys: a group is the cells that share their values (all seeds)."""
        return tuple(self.config.grid)


@dataclass(frozen=True)
class CellResult:
    """What a worker reports for a cell (its run folder is on disk when status is done)."""

    id: str
    status: str  # "done", "failed", or "skipped" (the folder was already there)
    seconds: float
    summary: str = ""  # run_experiment's one-line summary
    error: str = ""  # one line
    traceback: str = ""
    host: str = ""  # host:pid of the worker process


@dataclass(frozen=True)
class SweepResult:
    """Counts of a sweep invocation; the tables are in ``out``."""

    out: Path
    total: int
    done: int  # run now
    failed: int  # failed now (records in out/failed/)
    skipped: int  # complete before this invocation
    notes: tuple[str, ...] = ()

    def summary(self) -> str:
        text = (f"{count(self.total, 'cell')}: {self.done} done, {self.failed} failed, "
                f"{self.skipped} skipped (already done); {self.out / 'aggregate.md'}")
        if self.failed:
            text += f"; errors in {self.out / 'failed'}"
        return text


# --- planning ------------------------------------------------------------------------------
def load_sweep(path: Path | str, overrides: Iterable[str] = ()) -> Sweep:
    """Read a sweep YAML and validate every cell's experiment before anything runs.

    overrides: ``key=value`` texts (``--set``) applied to every cell after its grid values.
    Raises HullSlamError naming the file, the cell and the key for a bad grid key or value, a
    source a cell's back-end would drop, or a ``--set`` that would overwrite a grid key.
    """
    path = Path(path)
    config = load_config(SweepConfig, path)
    base_path = (path.parent / config.base).resolve()
    base_data = read_yaml(base_path)
    if not isinstance(base_data, dict):
        raise HullSlamError(f"{base_path}: expected an experiment mapping at the top level")
    cli = tuple(parse_override(text) for text in overrides)
    swept = [*config.grid, *(["seed"] if config.seeds is not None else [])]
    for key, _ in cli:
        clash = next((k for k in swept if overlaps(key, k)), None)
        if clash is not None:
            raise HullSlamError(f"--set {key}: {path} sweeps {clash}; a --set would give every "
                                f"cell the same value (remove it from one of them)")
    axes = [[(key, v) for v in values] for key, values in config.grid.items()]
    seeds = config.seed_values()
    if seeds is not None:
        axes.append([("seed", s) for s in seeds])
    cells, recordings = [], {}
    scenarios: dict[tuple[Path, tuple[str, ...]], tuple[ScenarioConfig, str]] = {}
    for combo in itertools.product(*axes):
        cell_name = " ".join(f"{k}={_text(v)}" for k, v in combo) or "base"
        data = copy.deepcopy(base_data)
        for key, _ in combo:
            _check_sections(data, key, f"{path}: grid {key}")
        apply_overrides(ExperimentConfig, data, [*combo, *cli])
        where = f"{path}: cell {cell_name}"
        cfg = validate(ExperimentConfig, data, where)
        try:
            check_experiment(cfg)
        except HullSlamError as exc:
            raise HullSlamError(f"{where}: {exc}") from None
        name = None
        if cfg.dataset.scenario is not None:
            name, scenario = _shared_recording(cfg, base_path.parent, scenarios, where)
            recordings.setdefault(name, scenario)
        cells.append(Cell(cell_id(combo), tuple(combo), data, cfg, name))
    return Sweep(path, config, base_path, base_data, cli, tuple(cells), recordings)


def _shared_recording(config: ExperimentConfig, base_dir: Path,
                      scenarios: dict[tuple[Path, tuple[str, ...]], tuple[ScenarioConfig, str]],
                      where: str) -> tuple[str, dict[str, Any]]:
    """The recording a cell with a scenario dataset runs on: its folder name in
    DIR/recordings/ (scenario name, seed and a hash of the scenario config) and the scenario
    config as plain data, the one ``hullslam run`` would simulate (the file, the dataset's
    overrides, the experiment's seed). ``scenarios`` caches the file with its overrides."""
    ds = config.dataset.resolved(base_dir)
    key = (ds.scenario, ds.overrides)
    if key not in scenarios:
        try:
            scenario = load_config(ScenarioConfig, ds.scenario, ds.overrides)
        except HullSlamError as exc:
            raise HullSlamError(f"{where}: dataset.scenario: {exc}") from None
        scenarios[key] = scenario, hashlib.sha1(dump_yaml(scenario).encode()).hexdigest()
    scenario, digest = scenarios[key]
    if config.seed is not None:
        scenario = scenario.model_copy(update={"seed": config.seed})
    tag = hashlib.sha1(f"{digest} {scenario.seed}".encode()).hexdigest()[:8]
    return (f"{_slug(scenario.name)[:40]}__seed-{scenario.seed}__{tag}",
            scenario.model_dump(mode="json"))


def cell_id(overrides: Iterable[tuple[str, Any]]) -> str:
    """A readable, stable folder name: ``<last key part>-<value>`` per override, then a hash.

    Both are taken in key order (seed last), so the id depends only on the overrides, not on
    the order of the grid in the file; the hash keeps ids unique when slugs are cut or alike.
    """
    items = sorted(overrides, key=lambda kv: (kv[0] == "seed", kv[0]))
    slug = "__".join(f"{k.rsplit('.', 1)[-1]}-{_slug(v)}" for k, v in items)[:80] or "base"
    digest = hashlib.sha1(_canonical(dict(items)).encode()).hexdigest()[:8]
    return f"{slug.rstrip('_-')}__{digest}"


def _text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)


def _slug(value: Any) -> str:
    return re.sub(r"[^A-Za-z0-9._+]+", "-", _text(value)).strip("-") or "x"


def _canonical(data: Any) -> str:
    return json.dumps(data, sort_keys=True, default=str)


def _plain(data: Any) -> Any:
    """JSON-compatible data as it reads back from sweep.json (tuples become lists, ...)."""
    return json.loads(json.dumps(data, default=str))


def _check_sections(data: dict[str, Any], key: str, where: str) -> None:
    """Every level above a dotted key must be a section (or absent) to be set."""
    node: Any = data
    for part in key.split(".")[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
        if node is not None and not isinstance(node, dict):
            raise HullSlamError(f"{where}: '{part}' is a value in the base experiment, not a "
                                "section")


# --- running -------------------------------------------------------------------------------
def run_cell(data: dict[str, Any], out: str, base_dir: str, dataset_error: str = ""
             ) -> CellResult:
    """Run one cell's experiment (``data``, an ExperimentConfig as plain data, validated here)
    into the run folder ``out``, in a Dask worker process.

    A pure function of its arguments, which are plain data so that they travel to any worker
    as they are (a pickled pydantic model would carry its classes by value). It does not raise
    for a failing experiment: the error and its traceback come back in the result, so one bad
    cell does not stop a sweep. An existing ``out`` is complete (run folders appear
    atomically) and is left alone. dataset_error: why the cell's shared recording could not be
    simulated (see :func:`simulate_shared`; the cell fails with it).
    """
    t0 = time.perf_counter()
    host = f"{platform.node()}:{os.getpid()}"
    name = Path(out).name
    if Path(out).exists():
        return CellResult(name, "skipped", 0.0, host=host)
    if dataset_error:
        return CellResult(name, "failed", 0.0, error=dataset_error, host=host)
    try:
        config = validate(ExperimentConfig, data, out)
        summary = run_experiment(config, out, base_dir=base_dir)
    except Exception as exc:  # noqa: BLE001 (any failure of a cell is recorded, not raised)
        return CellResult(name, "failed", time.perf_counter() - t0, error=_one_line(exc),
                          traceback=traceback.format_exc(), host=host)
    return CellResult(name, "done", time.perf_counter() - t0, summary=summary, host=host)


def simulate_shared(scenario: dict[str, Any], out: str) -> str:
    """Simulate a scenario config (plain data) into the recording folder ``out`` unless it is
    there (recordings appear atomically), in a Dask worker process; returns "" or, when the
    simulation failed, the error for the cells that need the recording."""
    from hullslam.sim.scenario import simulate_recording

    if Path(out).exists():
        return ""
    try:
        simulate_recording(validate(ScenarioConfig, scenario, out), out)
    except Exception as exc:  # noqa: BLE001 (the cells that need it fail with this error)
        return f"its recording {out} could not be simulated: {_one_line(exc)}"
    return ""


def _one_line(exc: Exception) -> str:
    return str(exc) if isinstance(exc, HullSlamError) else f"{type(exc).__name__}: {exc}"


def cell_data(cell: Cell, out: Path) -> dict[str, Any]:
    """The experiment a cell runs: its data, with a simulated dataset replaced by its shared
    recording in ``out``/recordings/."""
    if cell.recording is None:
        return cell.data
    return {**cell.data, "dataset": {"recording": str(out / "recordings" / cell.recording)}}


def check_address(scheduler: str) -> None:
    """Raise HullSlamError unless ``scheduler`` reads as a Dask address (tcp://HOST:PORT)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        parse_host_port(parse_address(scheduler)[1])
    except ValueError as exc:
        raise HullSlamError(f"--scheduler {scheduler}: {exc}; expected tcp://HOST:PORT") \
            from None


@contextmanager
def dask_client(workers: int = 1, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: connected to ``scheduler`` (tcp://HOST:PORT), or to a
    ``LocalCluster`` of ``workers`` processes with one thread each on the loopback interface
    (closed on exit; OpenCV's and the BLAS's threads are the experiment's ``frontend.threads``; the
    dashboard on a free port, as several clusters may share a machine).

    The local cluster logs errors only: its nanny warns when a worker takes more than 4 s to
    exit after the work is done, which a loaded machine often does after importing hullslam.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        check_address(scheduler)
        try:
            client = Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise HullSlamError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield client
        return
    if workers < 1:
        raise HullSlamError(f"--workers {workers}: need at least one worker")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, \
            Client(cluster, set_as_default=False) as client:
        yield client


def run_sweep(sweep: Sweep, out: Path | str, workers: int = 1, scheduler: str | None = None,
              progress: Progress = lambda it, total, label: it) -> SweepResult:
    """Run the cells of ``sweep`` that ``out`` does not hold yet, then aggregate all of them.

    Args:
        sweep: from :func:`load_sweep`.
        out: the sweep folder; made, or continued when it holds the same sweep.
        workers: processes of the embedded LocalCluster (ignored with ``scheduler``).
        scheduler: address of a running Dask scheduler to use instead.
        progress: wraps the stream of finished cells (``progress(iterable, total, label)``).

    Raises HullSlamError when ``out`` holds something else: a folder that is no sweep, or a
    sweep whose base experiment, ``--set`` or cell overrides differ from these.
    """
    out = Path(out).resolve()
    if scheduler is not None:
        check_address(scheduler)
    _check_out(sweep, out)
    record = {"name": sweep.config.name, "sweep_file": str(sweep.path.resolve()),
              "base_file": str(sweep.base_path), "base": _plain(sweep.base_data),
              "set": _plain(dict(sweep.cli_overrides)),
              "cells": {c.id: _plain(dict(c.overrides)) for c in sweep.cells},
              "recordings": {c.id: c.recording for c in sweep.cells if c.recording}}
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "sweep.json", json.dumps(record, indent=1) + "\n")
    cells_dir = out / "cells"
    todo = [c for c in sweep.cells if not (cells_dir / c.id).is_dir()]
    skipped = len(sweep.cells) - len(todo)
    table = CellsTable(sweep, out)
    counts = {"done": 0, "failed": 0, "skipped": 0}
    if todo:
        from distributed import as_completed

        cells_dir.mkdir(exist_ok=True)
        (out / "recordings").mkdir(exist_ok=True)
        with dask_client(workers, scheduler) as client:
            simulated = {name: client.submit(simulate_shared, sweep.recordings[name],
                                             str(out / "recordings" / name), pure=False)
                         for name in dict.fromkeys(c.recording for c in todo if c.recording)}
            futures = {client.submit(run_cell, cell_data(c, out), str(cells_dir / c.id),
                                     str(sweep.base_path.parent),
                                     simulated[c.recording] if c.recording else "",
                                     pure=False): c for c in todo}
            for future in progress(as_completed(list(futures), loop=client.loop), len(futures),
                                   "cells"):
                cell = futures[future]
                result = _result_of(future, cell)
                _record(out, cell, result)
                counts[result.status] += 1
                table.update(cell, result)
    notes = write_aggregate(sweep, out)
    table.write()
    return SweepResult(out, len(sweep.cells), counts["done"], counts["failed"],
                       skipped + counts["skipped"], tuple(notes))


def _check_out(sweep: Sweep, out: Path) -> None:
    """Raise unless ``out`` is new, empty, or holds this sweep (or one with fewer cells)."""
    index = out / "sweep.json"
    if not index.is_file():
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise HullSlamError(f"{out}: exists and holds no sweep.json; choose another --out "
                                "or remove it")
        return
    try:
        previous = json.loads(index.read_text())
        base, sets, cells = previous["base"], previous["set"], previous["cells"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise HullSlamError(f"{index}: unreadable sweep record ({exc})") from None
    advice = "rerun with what made it, or use another --out"
    changed = _differences(base, _plain(sweep.base_data))
    if changed:
        raise HullSlamError(f"{out} was made from another base experiment ({sweep.base_path}: "
                            f"{', '.join(changed)} changed); {advice}")
    changed = _differences(sets, _plain(dict(sweep.cli_overrides)))
    if changed:
        raise HullSlamError(f"{out} was made with other --set overrides ({', '.join(changed)});"
                            f" {advice}")
    for cell in sweep.cells:
        before = cells.get(cell.id)
        if before is not None and before != _plain(dict(cell.overrides)):
            raise HullSlamError(f"{out}: cell {cell.id} was {_canonical(before)}, this sweep "
                                f"makes it {_canonical(dict(cell.overrides))}; {advice}")
    ids = {c.id for c in sweep.cells}
    strays = [i for i in cells if i not in ids]
    if strays:
        raise HullSlamError(
            f"{out} holds another sweep ('{previous.get('name', '?')}' from "
            f"{previous.get('sweep_file', '?')}): {count(len(strays), 'cell')} of it "
            f"({_canonical(cells[strays[0]])}{', ...' if len(strays) > 1 else ''}) "
            f"{'is' if len(strays) == 1 else 'are'} not in {sweep.path}; {advice} (a sweep "
            "may only add cells to a folder: more seeds or grid values)")


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys at which two plain data trees differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = list(a) + [k for k in b if k not in a]
        return [d for k in keys
                for d in _differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [prefix.rstrip(".") or "<root>"]


def _result_of(future: Any, cell: Cell) -> CellResult:
    """The worker's result; a worker that died or a lost task makes a failed result."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 (KilledWorker, CancelledError, unpickling errors)
        return CellResult(cell.id, "failed", 0.0,
                          error=f"the task did not finish: {type(exc).__name__}: {exc}",
                          traceback="".join(traceback.format_exception(exc)))


def _record(out: Path, cell: Cell, result: CellResult) -> None:
    """Write (failed) or clear (done) out/failed/<id>.json."""
    path = out / "failed" / f"{cell.id}.json"
    if result.status == "failed":
        path.parent.mkdir(exist_ok=True)
        info = {"id": cell.id, "overrides": _plain(dict(cell.overrides)), "error": result.error,
                "host": result.host, "seconds": round(result.seconds, 3),
                "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "traceback": result.traceback}
        write_atomic(path, json.dumps(info, indent=1) + "\n")
    elif result.status == "done":
        path.unlink(missing_ok=True)


def write_atomic(path: Path, text: str) -> None:
    """Write a file under a temporary name and rename it into place."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _csv(header: list[str], rows: list[list[Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def _status(out: Path, cell: Cell) -> tuple[str, str]:
    """(done | failed | pending, error) of a cell from the files in ``out``."""
    if (out / "cells" / cell.id).is_dir():
        return "done", ""
    failed = out / "failed" / f"{cell.id}.json"
    if failed.is_file():
        return "failed", json.loads(failed.read_text()).get("error", "")
    return "pending", ""


class CellsTable:
    """DIR/cells.csv: the status of every cell, kept here and rewritten as cells finish.

    A rewrite takes time in proportion to the number of cells, so after one, the next waits
    until 20 times its duration has passed (on a sweep of many short cells a rewrite covers a
    few of them; otherwise every cell is written as it finishes). ``write`` forces one."""

    def __init__(self, sweep: Sweep, out: Path):
        self.sweep, self.out = sweep, out
        self.status = {c.id: _status(out, c) for c in sweep.cells}
        self.next_write = 0.0
        self.write()

    def update(self, cell: Cell, result: CellResult) -> None:
        """Record a worker's result (a skipped cell was done already)."""
        self.status[cell.id] = (("failed", result.error) if result.status == "failed" else
                                ("done", ""))
        if time.monotonic() >= self.next_write:
            self.write()

    def write(self) -> None:
        t0 = time.monotonic()
        swept = [*self.sweep.group_keys,
                 *(["seed"] if self.sweep.config.seeds is not None else [])]
        rows = []
        for cell in self.sweep.cells:
            values = dict(cell.overrides)
            status, error = self.status[cell.id]
            rows.append([cell.id, status, *(_text(values[k]) for k in swept), error])
        write_atomic(self.out / "cells.csv", _csv(["id", "status", *swept, "error"], rows))
        self.next_write = time.monotonic() + 20.0 * (time.monotonic() - t0)


# --- aggregation ---------------------------------------------------------------------------
def cell_metrics(folder: Path) -> list[tuple[str, dict[str, Metric]]]:
    """(label, metrics) of each run in a cell's run folder: ``runs/<label>/metrics.json`` of an
    experiment over several back-ends, else the folder's own ``metrics.json`` (label "-")."""
    runs = sorted(folder.glob("runs/*/metrics.json"))
    if runs:
        return [(p.parent.name, read_metrics(p)) for p in runs]
    if (folder / "metrics.json").is_file():
        return [("-", read_metrics(folder / "metrics.json"))]
    return []


def worst_of(name: str, values: list[float]) -> float | None:
    """The worst of a metric's values (see WORST_RULE)."""
    if name.startswith(NO_DIRECTION):
        return None
    if any(word in name for word in HIGHER_IS_BETTER):
        return min(values)
    return max(values, key=abs)


@dataclass(frozen=True)
class AggregateRow:
    """One metric of one group: the cells sharing their grid values and run label."""

    group: tuple[str, ...]  # the grid values (as text), in grid order
    run: str  # the sub-run label, "-" for a single-back-end cell
    metric: str
    unit: str
    n: int  # cells with a value
    mean: float
    std: float | None  # sample standard deviation (ddof 1), None for n = 1
    worst: float | None


def aggregate(sweep: Sweep, out: Path) -> tuple[list[AggregateRow], list[str]]:
    """The aggregate table over the finished cells in ``out``, and notes on what is missing."""
    notes = []
    values: dict[tuple[tuple[str, ...], str], dict[str, list[float]]] = {}
    units: dict[str, str] = {}
    for cell in sweep.cells:
        folder = out / "cells" / cell.id
        if not folder.is_dir():
            continue
        runs = cell_metrics(folder)
        if not runs:
            notes.append(f"{folder}: no metrics.json nor runs/*/metrics.json")
        overrides = dict(cell.overrides)
        group = tuple(_text(overrides[k]) for k in sweep.group_keys)
        for label, metrics in runs:
            table = values.setdefault((group, label), {})
            for name, m in metrics.items():
                if isinstance(m.value, bool) or not isinstance(m.value, int | float) or \
                        not math.isfinite(m.value):
                    continue
                units.setdefault(name, m.unit)
                table.setdefault(name, []).append(float(m.value))
    metric_order = list(units)
    rows = []
    for name in metric_order:
        for (group, label), table in values.items():
            v = table.get(name)
            if not v:
                continue
            mean = sum(v) / len(v)
            std = (math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1))
                   if len(v) > 1 else None)
            rows.append(AggregateRow(group, label, name, units[name], len(v), mean, std,
                                     worst_of(name, v)))
    return rows, notes


def write_aggregate(sweep: Sweep, out: Path) -> list[str]:
    """aggregate.csv and aggregate.md in ``out``; returns notes on cells without metrics."""
    rows, notes = aggregate(sweep, out)
    keys = list(sweep.group_keys)
    header = ["metric", "unit", *keys, "run", "n", "mean", "std", "worst"]

    def number(x: float | None, fmt: str) -> str:
        return "" if x is None else format(x, fmt)

    write_atomic(out / "aggregate.csv", _csv(header, [
        [r.metric, r.unit, *r.group, r.run, r.n, number(r.mean, ".9g"), number(r.std, ".9g"),
         number(r.worst, ".9g")] for r in rows]))
    statuses = [_status(out, c)[0] for c in sweep.cells]
    grid = [f"`{k}` in {_text(v)}" for k, v in sweep.config.grid.items()]
    seeds = sweep.config.seed_values()
    if seeds is not None:
        grid.append(f"{count(len(seeds), 'seed')} {_text(seeds) if len(seeds) <= 10 else ''}"
                    .strip())
    lines = [f"# {sweep.config.name}: aggregate", "",
             f"Base experiment `{sweep.base_path.name}`; {count(len(sweep.cells), 'cell')}: "
             f"{statuses.count('done')} done, {statuses.count('failed')} failed, "
             f"{statuses.count('pending')} pending. Grid: {'; '.join(grid) or 'none'}.",
             "",
             "Per group (the grid values and the run label): n = cells with a value, mean, "
             f"sample std (ddof 1); {WORST_RULE}.", ""]
    show_run = any(r.run != "-" for r in rows)
    cols = ["metric", "unit", *keys, *(["run"] if show_run else []), "n", "mean", "std",
            "worst"]
    lines += ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    for r in rows:
        cells = [r.metric, r.unit, *r.group, *([r.run] if show_run else []), str(r.n),
                 number(r.mean, ".4g"), number(r.std, ".3g"), number(r.worst, ".4g")]
        lines.append("| " + " | ".join(cells) + " |")
    if not rows:
        lines.append("| (no finished cells yet) |" + " |" * (len(cols) - 1))
    write_atomic(out / "aggregate.md", "\n".join(lines) + "\n")
    return notes
