"""What a stage's estimate reads cost per keyframe as the mission grows (issue 13).

The object and loop-closure stages read, at every keyframe with detections, a few poses,
landmarks and marginals of the back-end (``association.PoseSource``: the keyframe's pose and
marginal, each gated object's reference keyframe's). They used to make the whole
``estimate()`` for that (O(mission) per keyframe for iSAM2); they now ask ``pose(key)`` /
``landmark(id)`` one key at a time.

Mission: a noise-free chain of planar odometry round a circle of 100 keyframes (0.2 m steps,
3.6 deg turns, covariance 1 cm / 0.6 deg per step), so keyframe K (a multiple of 100) is back
where keyframe 0 mapped an object 3 m ahead. At K = 100 ... 10 000, for REPEATS consecutive
keyframes, right after the back-end's ``add`` (nothing cached), the thread's CPU time
(``time.thread_time``: load robust) of ``ObjectMap.gate`` + ``associate`` of that object's
detection, as the stage does it: against the a-priori map holding the object (the reads: pose
and marginal of keyframe K), and against a map where keyframe 0 mapped it (a revisit: also
pose and marginal of keyframe 0); then of ``estimate()`` (what every such keyframe cost
before, on top). One thread.

    python benchmarks/objects/bench_estimate_access.py [--repeats 10]
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

from hullslam.backend import make_backend  # noqa: E402
from hullslam.config.backend import Isam2Config, ParticleFilterConfig  # noqa: E402
from hullslam.config.objects import ObjectAssociationConfig  # noqa: E402
from hullslam.constraints import Keyframe, Odometry, PosePrior  # noqa: E402
from hullslam.frontend.objects import Detection  # noqa: E402
from hullslam.frontend.objects.association import MapObject, ObjectMap, PoseSource  # noqa: E402
from hullslam.geometry import se3  # noqa: E402
from hullslam.io.run import machine_load  # noqa: E402

LAP = 100  # keyframes per circle
STEP = se3.planar(0.2, 0.0, 2.0 * np.pi / LAP)
COV = np.diag([np.deg2rad(0.6) ** 2] * 3 + [0.01 ** 2] * 3)
SIZES = (100, 1000, 3000, 10000)


def detection(wTk: np.ndarray, w_p: np.ndarray) -> Detection:
    xy = (se3.inverse(wTk) @ np.r_[w_p, 1.0])[:2]
    return Detection("hole", 10.0, xy, np.eye(2) * 0.05 ** 2, float(np.hypot(*xy)), 0.0, 0.0,
                     0.0, 0.0, np.zeros(5))


def measure(config, repeats: int) -> list[tuple[int, float, float, float]]:
    """Per mission size K: median CPU ms of the stage's reads for an a-priori object and for
    the revisit of keyframe 0's object, and of estimate()."""
    backend = make_backend(config)
    wTk = np.eye(4)
    w_obj = (wTk @ np.array([3.0, 0.5, 0.0, 1.0]))[:3]
    apriori = ObjectMap(ObjectAssociationConfig(), [MapObject("hole_1", "hole", w_p=w_obj)],
                        revisit_s=60.0)
    mapped = ObjectMap(ObjectAssociationConfig(confirm_sightings=1), [], revisit_s=60.0)
    out, k = [], 0
    for size in SIZES:
        times: list[list[float]] = [[], [], []]
        while k < size + repeats:
            if k == 0:
                backend.add(Keyframe(0, 0.0), [PosePrior(0, wTk, COV * 1e-2)])
                mapped.add(detection(wTk, w_obj), 0, 0.0, PoseSource(backend))
            else:
                wTk = wTk @ STEP
                backend.add(Keyframe(k, float(k)), [Odometry(k - 1, k, STEP, COV, "sonar")])
            if k >= size:
                dets = [detection(wTk, w_obj)]
                for n, m in enumerate((apriori, mapped)):
                    c0 = time.thread_time()
                    gated = m.gate(dets, k, PoseSource(backend))
                    m.associate(dets, gated)
                    times[n].append(1e3 * (time.thread_time() - c0))
                    assert len(gated) == 1, "the object must be gated"
                c0 = time.thread_time()
                backend.estimate()
                times[2].append(1e3 * (time.thread_time() - c0))
            k += 1
        out.append((size, *(float(np.median(t)) for t in times)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    print(f"{'back-end':>16} {'keyframes':>10} {'a-priori object ms':>19} "
          f"{'revisit of key 0 ms':>20} {'estimate() ms':>14}   (CPU, medians)")
    for label, config in (("isam2", Isam2Config()),
                          ("particle_filter", ParticleFilterConfig(particles=500))):
        for size, apriori, revisit, whole in measure(config, args.repeats):
            print(f"{label:>16} {size:>10} {apriori:>19.3f} {revisit:>20.3f} {whole:>14.3f}",
                  flush=True)
    print(f"load average {machine_load()['load_average_1min']}")


if __name__ == "__main__":
    main()
