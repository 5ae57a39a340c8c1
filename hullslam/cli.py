"""The ``hullslam`` command: each subcommand parses, calls one library function, formats."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

import click
from tqdm import tqdm

from hullslam import HullSlamError, __version__

T = TypeVar("T")


def _progress(quiet: bool):
    """A progress wrapper for library loops: ``progress(iterable, total, label)``."""

    def wrap(iterable: Iterable[T], total: int, label: str) -> Iterator[T]:
        yield from tqdm(iterable, total=total, desc=label, disable=quiet,
                        dynamic_ncols=True, leave=False, mininterval=0.5)

    return wrap


def _set_quiet(ctx: click.Context, _param: click.Parameter, quiet: bool) -> None:
    if quiet:
        ctx.ensure_object(dict)["quiet"] = True


def _quiet_option() -> click.Option:
    return click.Option(["--quiet"], is_flag=True, expose_value=False, is_eager=True,
                        callback=_set_quiet, help="No progress bars.")


class _Group(click.Group):
    """Turns HullSlamError into one line on stderr and exit status 1; every command takes
    ``--quiet`` after its name as well as before it."""

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        if not isinstance(cmd, click.Group):
            cmd.params.append(_quiet_option())
        super().add_command(cmd, name)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except HullSlamError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(1)


def _note_unfinished(out: Path) -> None:
    """Say so when an earlier run into ``out`` was killed (its partial folder is removed)."""
    from hullslam.io.atomic import unfinished

    if (note := unfinished(out)) is not None:
        click.echo(f"note: {note}", err=True)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="hullslam")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.pass_context
def main(ctx: click.Context, quiet: bool) -> None:
    """hullslam: sonar-based SLAM on ship hulls."""
    ctx.obj = {"quiet": quiet}
    # OpenCV logs a warning of its own for a file it cannot read; the error we raise for it
    # says more, so only OpenCV's errors reach the terminal (unless the user sets the level).
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")


@main.command()
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Recording folder to write (must not exist or be empty).")
@click.option("--seed", type=int, default=None, help="Overrides the scenario's seed.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a config value, e.g. --set sonar.n_beams=768 (repeatable).")
@click.pass_context
def simulate(ctx: click.Context, scenario: Path, out: Path, seed: int | None,
             overrides: tuple[str, ...]) -> None:
    """Simulate SCENARIO.yaml into a recording folder."""
    from hullslam.config import ScenarioConfig, load_config
    from hullslam.sim.scenario import simulate_recording

    if seed is not None:
        overrides = (*overrides, f"seed={seed}")
    config = load_config(ScenarioConfig, scenario, overrides)
    _note_unfinished(out)
    summary = simulate_recording(config, out, progress=_progress(ctx.obj["quiet"]))
    click.echo(f"wrote {out}: {summary}")


_SKIP_BAD_FRAMES = click.option(
    "--skip-bad-frames", is_flag=True,
    help="Leave out sonar frames whose file is missing or unreadable, and list them, instead "
         "of stopping at the first (reads every frame once up front).")


@main.command()
@click.argument("recording", type=click.Path(file_okay=False, path_type=Path))
@click.option("--frame", "k", type=int, default=0, show_default=True, help="Frame number.")
@click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG to write.")
@_SKIP_BAD_FRAMES
def show(recording: Path, k: int, out: Path, skip_bad_frames: bool) -> None:
    """Draw a frame of RECORDING into a PNG.

    The polar image, its Cartesian fan and the robot's position on the hull chart.
    """
    from hullslam.io import open_recording
    from hullslam.viz.show import show_frame

    rec = open_recording(recording, skip_bad_frames=skip_bad_frames)
    for note in rec.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {show_frame(rec, k, out)}")


@main.command()
@click.argument("image1", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("image2", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--polar", is_flag=True, help="The images are polar sonar frames (rows range, "
              "columns beams): tx is a bearing shift in beams. Implied for the frames of a "
              "recording folder (REC/frames/NNNNNN.png).")
@click.option("--preset", type=click.Choice(["thesis", "default"]), default="default",
              show_default=True)
@click.option("--sonar", "sonar_yaml", type=click.Path(dir_okay=False, path_type=Path),
              help="A recording's sonar.yaml: with --polar, also report rotation_deg "
              "(default for the frames of a recording: its own).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def register(image1: Path, image2: Path, polar: bool, preset: str, sonar_yaml: Path | None,
             as_json: bool) -> None:
    """Register IMAGE2 against IMAGE1 by phase correlation.

    The result is the motion of the content: if IMAGE2(row, col) = IMAGE1(row - ty, col - tx),
    it is (tx, ty). Frames of a recording folder are polar: they are registered as such, with
    the recording's sonar.yaml.
    """
    import json

    from hullslam.io.recording import recording_of_frame
    from hullslam.pipeline import register_images

    rec = recording_of_frame(image1) or recording_of_frame(image2)
    if rec is not None:
        if not polar:
            click.echo(f"note: the images are frames of the recording {rec}: registered as "
                       "polar frames", err=True)
        polar = True
        sonar_yaml = sonar_yaml or rec / "sonar.yaml"
    result = register_images(image1, image2, polar=polar, preset=preset, sonar_yaml=sonar_yaml)
    if as_json:
        click.echo(json.dumps(result))
    else:
        click.echo("  ".join(f"{k} {v:.4f}" if isinstance(v, float) else f"{k} {v}"
                             for k, v in result.items()))


@main.command()
@click.argument("recording", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Run folder to write (must not exist or be empty).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Front-end config YAML (see `hullslam config dump frontend`).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a front-end config value, e.g. sonar_odometry.n_f=2.")
@_SKIP_BAD_FRAMES
@click.pass_context
def odometry(ctx: click.Context, recording: Path, out: Path, config_path: Path | None,
             overrides: tuple[str, ...], skip_bad_frames: bool) -> None:
    """Sonar odometry over RECORDING into a run folder."""
    from hullslam.config import load_config
    from hullslam.io.recording import skipping_bad_frames
    from hullslam.pipeline import FrontendConfig, run_odometry

    config = load_config(FrontendConfig, config_path, overrides)
    _note_unfinished(out)
    with skipping_bad_frames(skip_bad_frames):
        summary = run_odometry(recording, out, config, progress=_progress(ctx.obj["quiet"]))
    click.echo(f"wrote {out}: {summary}")


@main.command()
@click.argument("experiment", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Run folder to write (must not exist or be empty).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override an experiment value (repeatable), e.g. --set seed=7, or --set "
              "backend.name=dead_reckoning to run that back-end instead of the file's.")
@_SKIP_BAD_FRAMES
@click.pass_context
def run(ctx: click.Context, experiment: Path, out: Path, overrides: tuple[str, ...],
        skip_bad_frames: bool) -> None:
    """Run EXPERIMENT.yaml into a run folder.

    The dataset (a recording, or a scenario simulated on the fly), the front-ends and the
    back-end. With several back-ends (backends: in the file) each runs over the same data
    into RUN/runs/LABEL/, and RUN holds their comparison.
    """
    from hullslam.config import load_config
    from hullslam.io.recording import skipping_bad_frames
    from hullslam.pipeline import ExperimentConfig, run_experiment

    config = load_config(ExperimentConfig, experiment, overrides)
    _note_unfinished(out)
    with skipping_bad_frames(skip_bad_frames):
        summary = run_experiment(config, out, progress=_progress(ctx.obj["quiet"]),
                                 base_dir=experiment.parent)
    click.echo(f"wrote {out}: {summary}")


@main.command()
@click.argument("sweep_file", metavar="SWEEP", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Sweep folder: made, or continued if it holds the same sweep.")
@click.option("--scheduler", metavar="tcp://HOST:PORT", default=None,
              help="Run on this Dask scheduler's workers (which must see --out and the "
              "experiment's files at the same paths) instead of a local cluster.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes of the local cluster (one thread each).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override an experiment value in every cell, after the grid (repeatable).")
@click.pass_context
def sweep(ctx: click.Context, sweep_file: Path, out: Path, scheduler: str | None, workers: int,
          overrides: tuple[str, ...]) -> None:
    """Run SWEEP.yaml on Dask, then aggregate its cells.

    A sweep is a base experiment x a grid of overrides x seeds. Finished cells are kept:
    rerun the command to continue or to retry failed cells. Exits with status 1 if a cell
    failed.
    """
    from hullslam.sweep import load_sweep, run_sweep

    plan = load_sweep(sweep_file, overrides)
    result = run_sweep(plan, out, workers=workers, scheduler=scheduler,
                       progress=_progress(ctx.obj["quiet"]))
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {out}: {result.summary()}")
    if result.failed:
        ctx.exit(1)


@main.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder to write (must not exist or be empty).")
def compare(runs: tuple[Path, ...], out: Path) -> None:
    """Compare RUN folders side by side.

    Writes comparison.md and .csv (the metrics side by side), plots and report.html.
    """
    from hullslam.text import count
    from hullslam.viz.compare import compare_to_folder

    c = compare_to_folder(runs, out)
    click.echo(f"wrote {out}: {count(len(c.runs), 'run')} ({', '.join(c.labels)}), "
               f"{count(len(c.rows), 'metric')}")
    for note in c.notes:
        click.echo(f"note: {note}", err=True)


@main.command()
@click.argument("runs", nargs=-1, required=True,
                type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder to write (must not exist or be empty).")
@click.option("--max-error-m", type=click.FloatRange(min=0.0, min_open=True), default=0.2,
              show_default=True,
              help="A loop closure further than this from the true relative pose is wrong.")
def pr(runs: tuple[Path, ...], out: Path, max_error_m: float) -> None:
    """Loop-closure precision and recall of RUN folders.

    Reads each RUN's loop_candidates.csv (or every one below a folder: an experiment of
    several back-ends, a sweep); writes pr.csv (threshold, precision, recall), summary.csv,
    the PR curves with the required precision 0.98 and recall 0.90, the time per loop-closure
    event, the accepted closures on the hull chart and report.html.
    """
    from hullslam.text import count
    from hullslam.viz.pr import pr_to_folder

    result = pr_to_folder(runs, out, max_error_m)
    closures = sum(len(r.closures) for r in result)
    click.echo(f"wrote {out}: {count(len(result), 'run')}, "
               f"{count(closures, 'accepted loop closure')}")


@main.group(cls=_Group)
def config() -> None:
    """Inspect configs."""


@config.command("dump")
@click.argument("key", required=False)
def config_dump(key: str | None) -> None:
    """Print the defaults of a config, or of one key in it, as YAML.

    KEY: [SCHEMA.]SECTION.NAME... where SCHEMA is scenario (the default: hullslam simulate),
    experiment (hullslam run), backend (by name: backend.isam2), frontend or sweep; e.g.
    sonar, sonar.n_beams, experiment.sources, backend.isam2.keyframes, sweep.
    """
    from hullslam.config import ScenarioConfig
    from hullslam.config.dump import dump_defaults
    from hullslam.config.sweep import SweepConfig
    from hullslam.pipeline.config import BackendConfig, ExperimentConfig, FrontendConfig

    schemas = {  # name -> (model, or the union of the back-ends' models; what reads it)
        "scenario": (ScenarioConfig, "hullslam simulate SCENARIO.yaml"),
        "experiment": (ExperimentConfig, "hullslam run EXPERIMENT.yaml"),
        "backend": (BackendConfig, "an experiment's backend: or an entry of its backends:, "
                                   "one of these by name"),
        "frontend": (FrontendConfig, "an experiment's frontend:, or hullslam odometry "
                                     "--config FRONTEND.yaml"),
        "sweep": (SweepConfig, "hullslam sweep SWEEP.yaml"),
    }
    click.echo(dump_defaults(schemas, key), nl=False)


# --- import / export: real recordings in, ROS bags out ------------------------------------------
@main.command("import")
@click.argument("kind")
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Recording folder to write (must not exist or be empty).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Import YAML: topics, frames, sonar mount (examples in configs/import/).")
@click.pass_context
def import_(ctx: click.Context, kind: str, source: Path, out: Path,
            config_path: Path | None) -> None:
    """Import SOURCE into a recording folder. KIND: rosbag (ROS 1 .bag or ROS 2 folder),
    oculus (Oculus raw ping file), images (folder of polar images + times.csv + sonar.yaml),
    or an installed plug-in's name (entry points hullslam.importers)."""
    from hullslam.io.importers import import_recording

    summary = import_recording(kind, source, out, config_path,
                               progress=_progress(ctx.obj["quiet"]))
    for note in summary.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {out}: {summary}")


@main.group(cls=_Group)
def export() -> None:
    """Write a recording in other formats."""


@export.command("rosbag")
@click.argument("recording", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path),
              help="Bag to write: a folder (ROS 2) or a .bag file (ROS 1); must not exist.")
@click.option("--ros1/--ros2", default=False, show_default=True, help="Bag format.")
@click.pass_context
def export_rosbag(ctx: click.Context, recording: Path, out: Path, ros1: bool) -> None:
    """Write RECORDING as a bag of standard messages.

    The topics are listed in hullslam.io.rosbag_export; hullslam import rosbag reads the bag
    back with no import YAML."""
    from hullslam.io.rosbag_export import export_rosbag as export_bag

    summary = export_bag(recording, out, ros1=ros1, progress=_progress(ctx.obj["quiet"]))
    click.echo(f"wrote {out}: {summary}")
