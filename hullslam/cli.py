"""The ``hullslam`` command: each subcommand parses, calls one library function, formats."""

from __future__ import annotations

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
        yield from tqdm(iterable, total=total, desc=label, unit="frame", disable=quiet,
                        dynamic_ncols=True, leave=False, mininterval=0.5)

    return wrap


class _Group(click.Group):
    """Turns HullSlamError into one line on stderr and exit status 1."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except HullSlamError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(1)


@click.group(cls=_Group)
@click.version_option(__version__, prog_name="hullslam")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.pass_context
def main(ctx: click.Context, quiet: bool) -> None:
    """hullslam: sonar-based SLAM on ship hulls."""
    ctx.obj = {"quiet": quiet}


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
    summary = simulate_recording(config, out, progress=_progress(ctx.obj["quiet"]))
    click.echo(f"wrote {out}: {summary}")


@main.command()
@click.argument("recording", type=click.Path(file_okay=False, path_type=Path))
@click.option("--frame", "k", type=int, default=0, show_default=True, help="Frame number.")
@click.option("--out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG to write.")
def show(recording: Path, k: int, out: Path) -> None:
    """Draw a frame of RECORDING (polar, Cartesian, position on the hull) into a PNG."""
    from hullslam.io import open_recording
    from hullslam.viz.show import show_frame

    rec = open_recording(recording)
    for note in rec.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {show_frame(rec, k, out)}")


@main.group()
def config() -> None:
    """Inspect configs."""


@config.command("dump")
@click.argument("section", required=False)
def config_dump(section: str | None) -> None:
    """Print the default scenario config (or one SECTION of it, e.g. sonar) as YAML."""
    from hullslam.config import ScenarioConfig, dump_yaml
    from hullslam.config.base import section_of

    click.echo(dump_yaml(section_of(ScenarioConfig(), section)), nl=False)
