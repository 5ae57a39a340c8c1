"""The online loop: measurements in time order -> front-ends -> keyframes -> back-ends, and
the estimate back to the stages that ask for it.

``keyframe_events`` streams a recording (a folder, a streamed simulation, any source of
time-ordered measurements) through the front-ends and yields one ``KeyframeEvent`` per
keyframe as soon as the stream has reached it: the front-ends' constraints that end at it.
``run_backends`` feeds each event to every back-end as it comes: the back-end adds the
keyframe with the sources it takes, then its per-back-end stages read its current estimate
and marginal covariance and hand back more constraints (``Backend.extend``). The events can
also be recorded (``list(...)``) and replayed into other back-ends: the same numbers, as long
as no stage reads an estimate.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hullslam import HullSlamError
from hullslam.backend import Backend, Estimate
from hullslam.constraints import Constraint, Keyframe, PosePrior
from hullslam.frontend import Frontend
from hullslam.frontend.base import KeyframeEvent
from hullslam.io.recording import Recording
from hullslam.measurements import Measurement, SonarFrame, aligned

Progress = Callable[[Iterable, int, str], Iterable]


def no_progress(iterable: Iterable, total: int, label: str) -> Iterable:
    return iterable


class Keyframer(Protocol):
    """Decides, frame by frame, which sonar frames become keyframes."""

    def push(self, measurement: Measurement) -> None:
        ...

    def is_keyframe(self, frame: SonarFrame) -> bool:
        ...


class EveryNthFrame:
    """Every n-th frame, from the first: the sonar pair boundaries (frames k, k + n_f)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def push(self, measurement: Measurement) -> None:
        pass

    def is_keyframe(self, frame: SonarFrame) -> bool:
        return frame.index % self.n == 0


def keyframe_events(recording: Recording, frontends: dict[str, Frontend], keyframer: Keyframer,
                    listeners: Sequence[Frontend] = (), progress: Progress = no_progress,
                    timings_s: dict[str, float] | None = None) -> Iterator[KeyframeEvent]:
    """Stream ``recording`` through ``frontends`` (name -> front-end), one event per keyframe.

    Every front-end, the keyframer and the ``listeners`` (per-back-end front-ends, which are
    asked for their constraints by ``run_backends``) get every measurement, each frame once
    every sensor series has reached its time (``measurements.aligned``). timings_s, when
    given, accumulates each front-end's time under ``frontend_<name>``.
    """
    timings = {} if timings_s is None else timings_s
    for name in frontends:
        timings.setdefault(f"frontend_{name}", 0.0)
    takers = [*frontends.items(), *((f"listener_{i}", f) for i, f in enumerate(listeners))]

    def frames() -> Iterator[SonarFrame]:
        for m in aligned(recording.measurements(), recording.ends):
            keyframer.push(m)
            for name, fe in takers:
                t0 = time.perf_counter()
                fe.push(m)
                if name in frontends:
                    timings[f"frontend_{name}"] += time.perf_counter() - t0
            if isinstance(m, SonarFrame):
                yield m

    k = 0
    for frame in progress(frames(), len(recording), "frames"):
        if not keyframer.is_keyframe(frame):
            continue
        keyframe = Keyframe(k, frame.t)
        made = {}
        for name, fe in frontends.items():
            t0 = time.perf_counter()
            made[name] = fe.constraints(keyframe)
            timings[f"frontend_{name}"] += time.perf_counter() - t0
        yield KeyframeEvent(keyframe, frame, made)
        k += 1


class _View:
    """What a stage may ask of a back-end: its estimate and marginals, nothing that adds."""

    def __init__(self, backend: Backend) -> None:
        self._backend = backend

    def estimate(self) -> Estimate:
        return self._backend.estimate()

    def pose(self, key: int) -> np.ndarray:
        return self._backend.pose(key)

    def landmark(self, landmark_id: str) -> np.ndarray | None:
        return self._backend.landmark(landmark_id)

    def marginal_covariance(self, key: int) -> np.ndarray:
        return self._backend.marginal_covariance(key)


@dataclass
class BackendRun:
    """One back-end in the loop: the front-ends whose constraints it takes (names, in stream
    order), its per-back-end stages, and what the loop measured: each keyframe's update time
    (the back-end's add and extend, ms), each stage's own time (s) and, when ``online`` is a
    list, the newest pose (4, 4) after each keyframe's add and extend."""

    label: str
    backend: Backend
    sources: tuple[str, ...]
    stages: dict[str, Frontend] = field(default_factory=dict)
    update_ms: list[float] = field(default_factory=list)
    stage_s: dict[str, float] = field(default_factory=dict)
    online: list[np.ndarray] | None = None

    def timed(self, name: str, call: Callable, *args):
        t0 = time.perf_counter()
        out = call(*args)
        self.stage_s[name] = self.stage_s.get(name, 0.0) + time.perf_counter() - t0
        return out


def run_backends(events: Iterable[KeyframeEvent], runs: Sequence[BackendRun],
                 start: Callable[[float], PosePrior]) -> int:
    """Feed every keyframe event, as it comes, to every back-end of ``runs``.

    Keyframe 0 gets the known start pose (``start(t0_s)``), then each front-end's constraints
    that the back-end takes, then its stages' own; after the add, each stage sees the
    back-end's estimate and answers with constraints among the added keyframes (``after``).
    Returns the number of keyframes. Raises HullSlamError with fewer than two.
    """
    n = 0
    for event in events:
        kf = event.keyframe
        for run in runs:
            cs: list[Constraint] = [start(kf.t_s)] if kf.key == 0 else []
            for name in run.sources:
                cs.extend(event.made[name])
            for name, stage in run.stages.items():
                cs.extend(run.timed(name, stage.constraints, kf))
            t0 = time.perf_counter()
            run.backend.add(kf, cs)
            update = time.perf_counter() - t0
            for name, stage in run.stages.items():
                more = run.timed(name, stage.after, event, _View(run.backend))
                if more:
                    t0 = time.perf_counter()
                    run.backend.extend(more)
                    update += time.perf_counter() - t0
            run.update_ms.append(1e3 * update)
            if run.online is not None:
                run.online.append(run.backend.pose(kf.key))
        n += 1
    if n < 2:
        raise HullSlamError(f"{n} keyframe(s); a run needs at least two")
    return n
