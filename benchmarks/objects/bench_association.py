"""Association and loop-closure event time (issue 13: a loop-closure event under 0.2 s, the
thesis's budget 2 s; the candidate search sub-linear in the map's size).

1. Association against maps of N objects (N = 100 ... 10 000, a whole hull): objects at
   random on a 12 m wide strip as long as a density of DENSITY objects per m^2 needs (the
   map grows with the area covered, as on a hull), up to five detections of objects in view
   of a pose, the estimate right with 0.1 m / 0.5 deg sigma. Timed: ``ObjectMap.gate`` (the
   spatial-index query and the Mahalanobis gate) plus ``associate`` (the pairwise joint
   test), per keyframe; and, for comparison, a scan of every object's distance (what the
   index replaces).
2. One loop-closure event on rendered frames (tests/test_loop_closure.py's scene, a revisit
   0.3 m across and 3 deg turned): ``LoopClosureFrontend.after`` on the revisiting keyframe
   (detection, association, the rotation search and the registrations).

    python benchmarks/objects/bench_association.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

cv2.setNumThreads(1)  # one thread, so the thread's CPU time is the whole cost
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from hullslam.config.objects import ObjectAssociationConfig, ObjectsConfig  # noqa: E402
from hullslam.constraints import Keyframe  # noqa: E402
from hullslam.frontend.base import FrontendContext, KeyframeEvent  # noqa: E402
from hullslam.frontend.objects import Detection  # noqa: E402
from hullslam.frontend.objects.association import MapObject, ObjectMap, PoseSource  # noqa: E402
from hullslam.frontend.objects.stage import LoopClosureFrontend  # noqa: E402
from hullslam.geometry import se3  # noqa: E402
from hullslam.io.run import machine_load  # noqa: E402
from hullslam.measurements import SonarFrame  # noqa: E402


class View:
    def __init__(self, wTb: np.ndarray, sigma_m: float, sigma_deg: float) -> None:
        self.wTb = wTb
        self.cov = np.diag(np.r_[np.full(3, np.deg2rad(sigma_deg)) ** 2, np.full(3, sigma_m) ** 2])

    def pose(self, key: int) -> np.ndarray:
        return self.wTb[key]

    def landmark(self, landmark_id: str) -> None:
        return None

    def marginal_covariance(self, key: int) -> np.ndarray:
        return self.cov


DENSITY = 0.5  # objects per m^2 (10 000 on ~20 000 m^2: both sides and the bottom of a hull)


def association(n: int, repeats: int, rng: np.random.Generator
                ) -> tuple[float, float, float, float]:
    """Median ms of gate + associate against n objects and of a plain distance scan, and the
    mean detections and gated pairs per keyframe."""
    kinds = ("anode", "hole", "sea_chest_grating")
    length = n / DENSITY / 12.0
    pts = np.column_stack([rng.uniform(0, length, n), rng.uniform(0, 12, n), np.zeros(n)])
    objects = [MapObject(f"o{i}", kinds[i % 3], w_p=p) for i, p in enumerate(pts)]
    m = ObjectMap(ObjectAssociationConfig(), objects, revisit_s=60.0)
    times, scans, n_dets, n_pairs = [], [], [], []
    for _ in range(repeats):
        wTb = se3.planar(rng.uniform(0, length), rng.uniform(2, 10), rng.uniform(-np.pi, np.pi))
        bTw = se3.inverse(wTb)
        near = np.flatnonzero(np.linalg.norm(pts[:, :2] - wTb[:2, 3] - 4.0 * wTb[:2, 0],
                                             axis=1) < 3.0)[:5]
        dets = [Detection(objects[j].type, 10.0, (bTw @ np.r_[pts[j], 1.0])[:2],
                          np.eye(2) * 0.05 ** 2, 4.0, 0.0, 0.0, 0.0, 0.0, np.zeros(5))
                for j in near]
        poses = PoseSource(View(wTb[None], 0.1, 0.5))
        t0 = time.perf_counter()
        pairs = m.gate(dets, 0, poses)
        m.associate(dets, pairs)
        times.append(time.perf_counter() - t0)
        n_dets.append(len(dets))
        n_pairs.append(len(pairs))
        t0 = time.perf_counter()
        for d in dets:
            w = (wTb @ np.r_[d.xy_b_m, 0.0, 1.0])[:3]
            np.flatnonzero(np.linalg.norm(pts - w, axis=1) < 2.0)
        scans.append(time.perf_counter() - t0)
    return (1e3 * float(np.median(times)), 1e3 * float(np.median(scans)),
            float(np.mean(n_dets)), float(np.mean(n_pairs)))


def loop_closure_event(repeats: int) -> tuple[list[float], list[float]]:
    """Wall and CPU (this thread) ms of the revisiting keyframe's ``after`` (detection to
    verified closure)."""
    from test_loop_closure import CONFIG, SCENE, A, frames
    from test_object_detection import GEO
    B = (100.3, 5.8, np.deg2rad(3.0))
    im_a, im_b = frames(SCENE, [A, B], [5, 6])
    wA, wB = se3.planar(*A), se3.planar(*B)
    out, cpu = [], []
    for _ in range(repeats):
        stage = LoopClosureFrontend.create(CONFIG, FrontendContext(GEO))
        stage.after(KeyframeEvent(Keyframe(0, 0.0), SonarFrame(0, 0.0, im_a), {}),
                    View(wA[None], 0.01, 0.05))
        view = View(np.stack([wA, wB @ se3.planar(0.15, -0.1, np.deg2rad(1.0))]), 0.3, 2.0)
        t0, c0 = time.perf_counter(), time.thread_time()
        closures = stage.after(KeyframeEvent(Keyframe(1, 100.0), SonarFrame(1, 100.0, im_b),
                                             {}), view)
        out.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.thread_time() - c0))
        assert len(closures) == 1, "the benchmark's revisit must be accepted"
    return out, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'map objects':>12} {'gate+associate ms':>18} {'scan ms':>8} {'detections':>10} "
          f"{'pairs':>6}")
    for n in (100, 1000, 3000, 10000):
        assoc, scan, dets, pairs = association(n, args.repeats, rng)
        print(f"{n:>12} {assoc:>18.3f} {scan:>8.3f} {dets:>10.1f} {pairs:>6.1f}")
    ev, cpu = loop_closure_event(max(3, args.repeats // 4))
    print(f"loop-closure event (detection, association, {CONFIG_SEARCH} registrations): "
          f"wall median {np.median(ev):.0f} ms, max {np.max(ev):.0f} ms; CPU median "
          f"{np.median(cpu):.0f} ms, over {len(ev)}")
    print(f"load average {machine_load()['load_average_1min']}")


CONFIG_SEARCH = int(2 * ObjectsConfig().loop_closure.search_deg
                    / ObjectsConfig().loop_closure.search_step_deg) + 2

if __name__ == "__main__":
    main()
