"""Which front-ends a run needs and which of their constraints each back-end takes, decided at
start-up (before any data is read) from the registries, then against what the dataset has."""

from __future__ import annotations

from dataclasses import dataclass

from hullslam import HullSlamError
from hullslam.backend import BACKENDS, check_supported
from hullslam.constraints import Odometry, PosePrior
from hullslam.frontend import FRONTENDS
from hullslam.pipeline.config import SOURCE_NAMES, ExperimentConfig

# The file that holds each dataset part a front-end may need (for messages).
PART_FILES = {"sonar": "frames.csv", "wheels": "wheels.csv", "imu": "imu.csv",
              "depth": "depth.csv", "hull": "hull.yaml"}


@dataclass(frozen=True)
class Member:
    """One back-end of an experiment: its label (run folder), its single-back-end experiment,
    the sources it asks for (True: required, None: if the data exist, False: off) and the
    front-ends it needs whatever the switches say (``SourceUse.own``)."""

    label: str
    config: ExperimentConfig
    requested: dict[str, bool | None]
    own: frozenset[str]

    def takes(self, name: str, use: dict[str, bool]) -> bool:
        """Whether this back-end takes front-end ``name``'s constraints, given the sources
        in ``use`` (those the dataset allows)."""
        return name in self.own or (use.get(name, False) and self.requested[name] is not False)


def _enabled(config: ExperimentConfig, name: str) -> bool:
    """A front-end's own ``enabled: false`` (in its ``frontend:`` section) turns it off."""
    key = FRONTENDS[name].config_key
    return key is None or getattr(getattr(config.frontend, key), "enabled", True)


def backend_sources(config: ExperimentConfig) -> tuple[set[str], frozenset[str]]:
    """The switchable sources the configured back-end takes (their constraint types are all
    supported, and its ``source_use`` lists them) and the front-ends it needs itself."""
    cls = BACKENDS[config.backend.name]
    for field, names in config.backend.named_sources().items():
        if unknown := [n for n in names if n not in FRONTENDS]:
            raise HullSlamError(f"backend.{field}: '{unknown[0]}' is not a source; the sources "
                                f"are {', '.join(FRONTENDS)}")
    use = cls.source_use(config.backend)
    producing = sorted(n for n, f in FRONTENDS.items() if f.produces == {Odometry})
    for name in sorted((use.only or frozenset()) | use.own):
        if name not in FRONTENDS or not FRONTENDS[name].produces <= cls.supports:
            raise HullSlamError(f"backend.source: '{name}' is not an odometry source; use one "
                                f"of {', '.join(producing)}")
    taken = {n for n in SOURCE_NAMES if FRONTENDS[n].produces <= cls.supports
             and (use.only is None or n in use.only)}
    return taken, use.own


def requested_sources(config: ExperimentConfig) -> tuple[dict[str, bool | None], frozenset[str]]:
    """Start-up check of the source switches against the back-end (before any data is read).

    Returns each source as True (required), None (use when the data exist) or False (off),
    and the front-ends the back-end needs itself. Raises HullSlamError naming the switch when
    an enabled source would be dropped.
    """
    uses, own = backend_sources(config)
    out: dict[str, bool | None] = {}
    for name in SOURCE_NAMES:
        switch = getattr(config.sources, name)
        if switch and name not in uses:
            raise HullSlamError(
                f"sources.{name}: the '{config.backend.name}' back-end does not use it (it uses "
                f"{', '.join(sorted(uses)) or 'only its own odometry'}); set it false or leave "
                f"it out, or choose another back-end")
        out[name] = False if name not in uses else switch
        if switch is None and getattr(FRONTENDS[name], "opt_in", False):
            out[name] = False
        if not _enabled(config, name):
            if out[name]:
                raise HullSlamError(f"sources.{name}: true contradicts frontend."
                                    f"{FRONTENDS[name].config_key}.enabled: false")
            out[name] = False
    if out.get("objects") is not False or out.get("loop_closure") is not False:
        association = getattr(config.backend, "data_association", "known")
        if config.frontend.objects.sightings == "all" and association == "known":
            raise HullSlamError(
                "frontend.objects.sightings: 'all' sends unassociated sightings, which the "
                f"'{config.backend.name}' back-end (associating by id) would each make a "
                "landmark of its own; use it with a back-end that associates them itself "
                "(particle_filter with data_association: maximum_likelihood)")
    produced = {PosePrior}
    for name in [*(n for n, on in out.items() if on is not False), *own]:
        produced |= FRONTENDS[name].produces
    check_supported(BACKENDS[config.backend.name], produced)
    return out, own


def members(config: ExperimentConfig) -> list[Member]:
    """Every back-end of the experiment, validated at start-up (before any data is read).

    With several back-ends a source switched on must be used by at least one of them; each
    takes the sources it uses (a switch on for a source it does not use is off for it).
    Raises HullSlamError naming the switch or the back-end.
    """
    if not config.backends:
        return [Member(config.backend.name, config, *requested_sources(config))]
    out = []
    for i, (label, c) in enumerate(config.per_backend()):
        try:
            uses, _ = backend_sources(c)
            c = c.model_copy(update={"sources": c.sources.model_copy(update={
                n: None for n in SOURCE_NAMES if getattr(c.sources, n) and n not in uses})})
            requested, own = requested_sources(c)
        except HullSlamError as exc:  # name the entry: "backend.source: ..." is entry i's
            msg = str(exc).removeprefix("backend.")
            raise HullSlamError(f"backends.{i}{'.' if msg != str(exc) else ': '}{msg} "
                                f"(back-end '{label}')") from None
        out.append(Member(label, c, requested, own))
    for name in SOURCE_NAMES:
        if getattr(config.sources, name) and not any(m.requested[name] for m in out):
            raise HullSlamError(f"sources.{name}: none of the back-ends uses it; set it false "
                                f"or leave it out")
    return out


def check_experiment(config: ExperimentConfig) -> None:
    """The start-up checks of ``hullslam run`` for one back-end or several (``backends:``),
    without reading any data. Raises HullSlamError naming the switch or the back-end."""
    members(config)


def available(kinds: frozenset[str], where: str, of: list[Member]
              ) -> tuple[dict[str, bool], list[str]]:
    """The sources to use given the dataset's parts (``kinds``): a required source whose data
    is missing is an error naming the file; an automatic one is dropped with a note. A
    front-end a back-end needs itself must find its data.

    Returns each switchable source's use and the notes.
    """
    use: dict[str, bool] = {}
    notes: list[str] = []
    for name in SOURCE_NAMES:
        asks = [m.requested[name] for m in of]
        switch = True if True in asks else None if None in asks else False
        gap = sorted(FRONTENDS[name].needs - kinds)
        if switch is False:
            use[name] = False
        elif not gap:
            use[name] = True
        elif switch:
            raise HullSlamError(f"sources.{name}: {where}/{PART_FILES.get(gap[0], gap[0])} "
                                "is missing")
        else:
            use[name] = False
            notes.append(f"sources.{name}: off, the recording has no "
                         f"{', '.join(PART_FILES.get(g, g) for g in gap)}")
    for name in sorted(set().union(*(m.own for m in of))):
        if gap := sorted(FRONTENDS[name].needs - kinds):
            raise HullSlamError(f"{where}: {name.replace('_', ' ')} needs "
                                f"{' and '.join(PART_FILES.get(g, g) for g in gap)}")
    return use, notes
