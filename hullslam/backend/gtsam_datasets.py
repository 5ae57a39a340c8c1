"""GTSAM's shipped planar pose graphs as hullslam constraints, for external checks of a back-end.

City10000 (``T1_city10000_04.txt``, Olson's simulated city with GTSAM's ground truth
``ISAM2_GT_city10000.txt``) and w10000 (``w10000.graph``). Each pose graph is lifted to Pose3
(z = roll = pitch = 0) so the same ``Isam2Backend.add`` that runs hull missions runs it: a
sequential edge becomes an Odometry, any other edge a LoopClosure.

Victoria Park (``victoria_park.txt``, Guivant and Nebot's car among the trees of Sydney's
Victoria Park, the classic FastSLAM data set, as GTSAM ships it): 6969 poses, 6968 odometry
lines and 3640 tree sightings of 151 landmarks, no ground truth. GTSAM's own reader
(``gtsam.load2D``) interprets the file: an ODOMETRY line is a relative pose with its covariance,
a LANDMARK line a sighting at (x, y) in the car frame, which GTSAM turns into a bearing and a
range with sigmas sqrt(v / 10) rad and sqrt(v) m ("the x-y covariance ... describes the
uncertainty at a range of 10 m"; 0.2 rad and 0.63 m for every line of this file). Each
sighting becomes a LandmarkObservation (the sensor at the car's origin: bTs = identity) of
landmark "l<j>"; the reference solution is GTSAM's batch Levenberg-Marquardt over the same
factors in 2-D (``planar_optimum``).

City10000 lines read ``EDGE2 i 1 j 0 m x1 y1 th1 [x2 y2 th2]``: an edge from pose i to pose j
with m hypotheses of the relative pose j in i (m, m, rad). GTSAM's ISAM2_City10000 example
(examples/ISAM2_City10000.cpp, City10000.h) uses the first hypothesis when it runs "without
ambiguity", sigmas (1/30 m, 1/30 m, 1/100 rad) and a 1e-4 prior on pose 0 at the origin. (That
example gives loop closures sigma 10, which all but ignores them; here they keep the odometry
sigmas, so the optimum is the well-constrained one.) The 200 two-hypothesis lines are all
sequential; their second hypothesis is the outlier.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import numpy as np

from hullslam import HullSlamError
from hullslam.constraints import (
    Constraint,
    LandmarkObservation,
    LoopClosure,
    Odometry,
    PosePrior,
    planar_covariance,
)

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


VICTORIA_PARK = "victoria_park.txt"


@dataclass(frozen=True)
class PlanarSolution:
    """A 2-D solution: poses (K, 3) x, y, theta (m, rad), landmarks id -> (2,) m, the time
    the optimisation took and that of its batch LM alone (s), and the graph's error
    0.5 sum |whitened residual|^2 there."""

    poses: np.ndarray
    landmarks: dict[str, np.ndarray]
    time_s: float
    lm_time_s: float
    error: float


@dataclass(frozen=True)
class VictoriaParkNoise:
    """The measurement noise given to Victoria Park's constraints (None: GTSAM's reading of
    the file, 0.2 rad and 0.63 m): the sightings' bearing and range sigmas, and a factor on
    the odometry's yaw sigma (1: the file's 0.002 rad per step)."""

    bearing_sigma_rad: float | None = None
    range_sigma_m: float | None = None
    odometry_yaw_scale: float = 1.0


def victoria_park(n_poses: int | None = None, noise: VictoriaParkNoise = VictoriaParkNoise()
                  ) -> PlanarGraph:
    """Victoria Park's first ``n_poses`` poses (all if None) as constraints per pose, keyed by
    pose index k = 0, 1, 2, ... in the file's order (the file numbers poses and landmarks with
    one counter, so its pose ids skip those of the landmarks: 0-4, 6-8, 10, ...): a prior on
    pose 0 at the origin, the odometry from the previous pose, the pose's sightings."""
    graph, values = gtsam.load2D(gtsam.findExampleDataFile(VICTORIA_PARK))
    ids = sorted(int(k) for k in values.keys() if gtsam.Symbol(k).chr() == 0)
    index = {pid: k for k, pid in enumerate(ids if n_poses is None else ids[:n_poses])}
    per_key: list[list[Constraint]] = [[] for _ in range(len(index))]
    per_key[0].append(PosePrior(0, np.eye(4), planar_covariance(
        np.eye(3) * CITY10000_PRIOR_SIGMA ** 2, (1e-4,) * 3)))
    yaw = np.diag([1.0, 1.0, noise.odometry_yaw_scale])
    for idx in range(graph.size()):
        f = graph.at(idx)
        keys = [int(k) for k in f.keys()]
        if isinstance(f, gtsam.BetweenFactorPose2) and all(k in index for k in keys):
            i, j = index[keys[0]], index[keys[1]]
            z = f.measured()
            cov3 = yaw @ np.asarray(f.noiseModel().covariance()) @ yaw
            per_key[max(i, j)].append(_edge(i, j, np.array([z.x(), z.y(), z.theta()]), cov3,
                                            "odometry"))
        elif isinstance(f, gtsam.BearingRangeFactor2D) and keys[0] in index:
            m = f.measured()
            sb, sr = f.noiseModel().sigmas()
            sigmas = (sb if noise.bearing_sigma_rad is None else noise.bearing_sigma_rad,
                      sr if noise.range_sigma_m is None else noise.range_sigma_m)
            i = index[keys[0]]
            per_key[i].append(LandmarkObservation(
                i, f"l{gtsam.Symbol(keys[1]).index()}", float(m.bearing().theta()),
                float(m.range()), np.diag(np.square(sigmas))))
    return PlanarGraph(VICTORIA_PARK, per_key, None)


def example_graph(name: str, n_poses: int | None = None,
                  noise: VictoriaParkNoise = VictoriaParkNoise()) -> PlanarGraph:
    """One of the files above by its name, its first ``n_poses`` poses (all if None); the
    noise applies to Victoria Park."""
    if name == VICTORIA_PARK:
        return victoria_park(n_poses, noise)
    if noise != VictoriaParkNoise():
        raise HullSlamError(f"{name}: a pose graph; the noise options are Victoria Park's")
    loaders = {"T1_city10000_04.txt": city10000, "w10000.graph": w10000}
    if name not in loaders:
        raise HullSlamError(f"gtsam example file '{name}': not one of "
                            f"{', '.join([VICTORIA_PARK, *loaders])}")
    return loaders[name](n_poses)


def planar_optimum(graph: PlanarGraph) -> PlanarSolution:
    """The optimum of a planar graph's constraints as GTSAM 2-D factors (Pose2 poses, Point2
    landmarks; a Pose3 constraint's planar part and covariance): the batch reference for the
    back-ends on the identical input.

    Levenberg-Marquardt from the odometry chain can stop in a local minimum (Victoria Park:
    error 105 330 against 2 339, the chain drifts by ~100 m), so LM starts from GTSAM's iSAM2
    run pose by pose over the same factors (a new pose from its odometry, a landmark at its
    first sighting) and polishes it (Victoria Park: 2 iterations, 1.5 cm RMS from the iSAM2
    poses). time_s: iSAM2 and LM together, ``lm_time_s`` LM alone.
    """
    planar_idx = [3, 4, 2]
    params = gtsam.ISAM2Params()
    # QR: Cholesky met an indeterminate system on Victoria Park with some noise settings
    # (tighter sightings, looser odometry yaw), QR factors the same graph without complaint.
    params.setFactorization("QR")
    isam = gtsam.ISAM2(params)
    every = gtsam.NonlinearFactorGraph()
    landmarks: dict[str, int] = {}
    start = time.perf_counter()
    for k, constraints in enumerate(graph.per_key):
        new, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        guess = None
        for c in constraints:
            if isinstance(c, PosePrior):
                T = gtsam.Pose2(*planar(np.asarray(c.wTb)[None])[0])
                new.add(gtsam.PriorFactorPose2(k, T, gtsam.noiseModel.Gaussian.Covariance(
                    c.cov[np.ix_(planar_idx, planar_idx)])))
                guess = T
            elif isinstance(c, Odometry | LoopClosure):
                z = gtsam.Pose2(*planar(np.asarray(c.b1Tb2)[None])[0])
                new.add(gtsam.BetweenFactorPose2(c.key1, c.key2, z,
                                                 gtsam.noiseModel.Gaussian.Covariance(
                                                     c.cov[np.ix_(planar_idx, planar_idx)])))
                if guess is None and c.key2 == k:
                    guess = isam.calculateEstimatePose2(c.key1).compose(z)
        values.insert(k, guess if guess is not None else gtsam.Pose2())
        for c in constraints:
            if isinstance(c, LandmarkObservation):
                key = gtsam.symbol("l", landmarks.setdefault(c.landmark_id, len(landmarks)))
                new.add(gtsam.BearingRangeFactor2D(
                    k, key, gtsam.Rot2(c.bearing_rad), c.range_m,
                    gtsam.noiseModel.Gaussian.Covariance(np.asarray(c.cov))))
                if not (isam.getLinearizationPoint().exists(key) or values.exists(key)):
                    values.insert(key, values.atPose2(k).transformFrom(
                        c.range_m * np.array([np.cos(c.bearing_rad), np.sin(c.bearing_rad)])))
        isam.update(new, values)
        every.push_back(new)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    params.setRelativeErrorTol(1e-10)
    params.setAbsoluteErrorTol(1e-12)
    lm_start = time.perf_counter()
    result = gtsam.LevenbergMarquardtOptimizer(every, isam.calculateEstimate(),
                                               params).optimize()
    end = time.perf_counter()
    poses = np.array([[p.x(), p.y(), p.theta()]
                      for p in (result.atPose2(k) for k in range(len(graph.per_key)))])
    return PlanarSolution(poses, {lid: np.asarray(result.atPoint2(gtsam.symbol("l", j)))
                                  for lid, j in landmarks.items()},
                          end - start, end - lm_start, float(every.error(result)))
