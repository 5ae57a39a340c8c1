"""GTSAM's shipped planar pose graphs as hullslam constraints, for external checks of a back-end.

City10000 (``T1_city10000_04.txt``, Olson's simulated city with GTSAM's ground truth
``ISAM2_GT_city10000.txt``) and w10000 (``w10000.graph``). Each pose graph is lifted to Pose3
(z = roll = pitch = 0) so the same ``Isam2Backend.add`` that runs hull missions runs it: a
sequential edge becomes an Odometry, any other edge a LoopClosure.

City10000 lines read ``EDGE2 i 1 j 0 m x1 y1 th1 [x2 y2 th2]``: an edge from pose i to pose j
with m hypotheses of the relative pose j in i (m, m, rad). GTSAM's ISAM2_City10000 example
(examples/ISAM2_City10000.cpp, City10000.h) uses the first hypothesis when it runs "without
ambiguity", sigmas (1/30 m, 1/30 m, 1/100 rad) and a 1e-4 prior on pose 0 at the origin. (That
example gives loop closures sigma 10, which all but ignores them; here they keep the odometry
sigmas, so the optimum is the well-constrained one.) The 200 two-hypothesis lines are all
sequential; their second hypothesis is the outlier.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from hullslam import HullSlamError
from hullslam.constraints import Constraint, LoopClosure, Odometry, PosePrior, planar_covariance

# GTSAM's City10000.h: kPoseNoiseModel and kPriorNoiseModel sigmas (x m, y m, theta rad).
CITY10000_SIGMAS = (1.0 / 30.0, 1.0 / 30.0, 1.0 / 100.0)
CITY10000_PRIOR_SIGMA = 1e-4
# What the lifted planar graphs do not measure (roll rad, pitch rad, z m): every measurement has
# zero out-of-plane motion, so these only keep the Pose3 problem well posed.
OUT_OF_PLANE_SIGMAS = (0.01, 0.01, 0.01)


@dataclass(frozen=True)
class PlanarGraph:
    """A planar pose graph: constraints per pose (those that end at it) and its ground truth.

    per_key[k]: the constraints ending at pose k (a prior on pose 0 first); gt: (K, 3) x, y,
    theta of each pose (m, rad), or None; name: the file it came from.
    """

    name: str
    per_key: list[list[Constraint]]
    gt: np.ndarray | None


def pose2_matrix(x: float, y: float, theta: float) -> np.ndarray:
    """4 x 4 pose of a planar (x, y, theta) in the z = 0 plane."""
    return gtsam.Pose3(gtsam.Pose2(x, y, theta)).matrix()


def _edge(i: int, j: int, z: np.ndarray, cov3: np.ndarray, source: str) -> Constraint:
    """Edge i -> j (pose j in pose i) as a constraint from the earlier to the later pose.

    A reversed edge (w10000 stores k+1 -> k) becomes z^-1 with covariance Ad(z) cov Ad(z)^T:
    its residual Log(z h^-1) is -Ad(z) Log(z^-1 h) for the same relative pose h.
    """
    T = pose2_matrix(*z)
    cov = planar_covariance(cov3, OUT_OF_PLANE_SIGMAS)
    if i > j:
        ad = gtsam.Pose3(T).AdjointMap()
        i, j, T, cov = j, i, np.linalg.inv(T), ad @ cov @ ad.T
    if j == i + 1:
        return Odometry(i, j, T, cov, source)
    return LoopClosure(i, j, T, cov, score=1.0)


def _group(edges: list[Constraint], n_poses: int, prior_cov3: np.ndarray
           ) -> list[list[Constraint]]:
    per_key: list[list[Constraint]] = [[] for _ in range(n_poses)]
    per_key[0].append(PosePrior(0, np.eye(4), planar_covariance(prior_cov3, (1e-4,) * 3)))
    for c in edges:
        last = max(c.key1, c.key2)
        if last < n_poses:
            per_key[last].append(c)
    return per_key


def city10000(n_poses: int | None = None, hypothesis: int = 0) -> PlanarGraph:
    """City10000 with one hypothesis per line (0: the first, as GTSAM's example; a line with
    fewer hypotheses gives its first), the first ``n_poses`` poses (all if None)."""
    path = gtsam.findExampleDataFile("T1_city10000_04.txt")
    cov3 = np.diag(np.square(CITY10000_SIGMAS))
    edges = []
    with open(path) as f:
        for row, line in enumerate(f, start=1):
            p = line.split()
            try:
                if p[0] != "EDGE2":
                    raise ValueError(f"expected EDGE2, got {p[0]!r}")
                i, j, m = int(p[1]), int(p[3]), int(p[5])
                h = min(hypothesis, m - 1)
                z = np.array([float(v) for v in p[6 + 3 * h: 9 + 3 * h]])
                if len(p) < 6 + 3 * m or z.shape != (3,):
                    raise ValueError(f"{m} hypotheses need {6 + 3 * m} fields, got {len(p)}")
            except (ValueError, IndexError) as exc:
                raise HullSlamError(f"{path}: row {row}: {exc}") from exc
            edges.append(_edge(i, j, z, cov3, "city10000"))
    gt = np.loadtxt(gtsam.findExampleDataFile("ISAM2_GT_city10000.txt"), ndmin=2)
    n = len(gt) if n_poses is None else min(n_poses, len(gt))
    return PlanarGraph("T1_city10000_04.txt", _group(edges, n,
                                                     np.eye(3) * CITY10000_PRIOR_SIGMA ** 2),
                       gt[:n])


def w10000(n_poses: int | None = None) -> PlanarGraph:
    """w10000.graph (no ground truth) with each edge's own noise model, first ``n_poses``."""
    graph, values = gtsam.load2D(gtsam.findExampleDataFile("w10000.graph"))
    edges = []
    for idx in range(graph.size()):
        f = graph.at(idx)
        if isinstance(f, gtsam.BetweenFactorPose2):
            i, j = f.keys()
            z = f.measured()
            cov3 = np.asarray(f.noiseModel().covariance())
            edges.append(_edge(int(i), int(j), np.array([z.x(), z.y(), z.theta()]), cov3,
                               "w10000"))
    n = values.size() if n_poses is None else min(n_poses, values.size())
    return PlanarGraph("w10000.graph", _group(edges, n, np.eye(3) * CITY10000_PRIOR_SIGMA ** 2),
                       None)


def planar(wTb: np.ndarray) -> np.ndarray:
    """(K, 3) x, y, theta of poses (K, 4, 4) in the z = 0 plane."""
    return np.column_stack([wTb[:, 0, 3], wTb[:, 1, 3],
                            np.arctan2(wTb[:, 1, 0], wTb[:, 0, 0])])
