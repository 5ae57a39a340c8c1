"""External check of the iSAM2 back-end on GTSAM's shipped pose graphs (CI-sized prefixes; the
full 10000-pose runs are in benchmarks/backend)."""

import numpy as np
import pytest

from hullslam.backend import gtsam_datasets as gd
from hullslam.backend import make_backend
from hullslam.config.backend import Isam2Config, RobustConfig
from hullslam.constraints import Keyframe, LoopClosure, Odometry

# Least squares without kernels, so iSAM2 and LM solve exactly the same problem.
PLAIN = {"loop_closure_robust": RobustConfig(kernel="none")}


def run(graph, **cfg):
    be = make_backend(Isam2Config(**(PLAIN | cfg)))
    for k, cs in enumerate(graph.per_key):
        be.add(Keyframe(k, float(k)), cs)
    return be, gd.planar(be.estimate().wTb)


def residuals_to_truth(graph):
    """Measurement minus the relative pose of the ground truth, (x m, y m, theta rad) per edge."""
    out = []
    for cs in graph.per_key:
        for c in cs:
            if isinstance(c, Odometry | LoopClosure):
                a, b = graph.gt[c.key1], graph.gt[c.key2]
                truth = np.linalg.inv(gd.pose2_matrix(*a)) @ gd.pose2_matrix(*b)
                e = np.linalg.inv(c.b1Tb2) @ truth
                out.append([e[0, 3], e[1, 3], np.arctan2(e[1, 0], e[0, 0])])
    return np.array(out)


@pytest.fixture(scope="module")
def city():
    return gd.city10000(500)


def test_city10000_parse_agrees_with_the_shipped_ground_truth():
    """First hypotheses against ISAM2_GT_city10000.txt: white errors of 2 cm / 0.01 rad (the
    file's generating noise), no bias; the second hypotheses of ambiguous lines are outliers."""
    first, second = gd.city10000(1000), gd.city10000(1000, hypothesis=1)
    r1, r2 = residuals_to_truth(first), residuals_to_truth(second)
    assert len(r1) > 1000
    np.testing.assert_allclose(r1.std(axis=0), [0.02, 0.02, 0.01], rtol=0.1)
    assert np.abs(r1.mean(axis=0)).max() < 2e-3
    assert np.abs(r1).max() < 0.1  # no line misread
    changed = np.abs(r2 - r1).max(axis=1) > 0
    assert 5 < changed.sum() < 100
    assert np.linalg.norm(r2[changed, :2], axis=1).min() > 0.3


def test_city10000_isam2_matches_lm_and_the_truth_within_its_covariance(city):
    be, isam = run(city)
    lm_be, lm = run(city, batch=True)
    assert be.warnings == []
    np.testing.assert_allclose(isam[:, :2], lm[:, :2], atol=1e-3)
    np.testing.assert_allclose(isam[:, 2], lm[:, 2], atol=1e-4)
    # The truth is where the optimum says it is, to its uncertainty (3 sigma of x, y).
    for k in (100, 250, 499):
        cov = lm_be.marginal_covariance(k)
        sigma_xy = np.sqrt(cov[3, 3] + cov[4, 4])
        assert np.linalg.norm(lm[k, :2] - city.gt[k, :2]) < 3.0 * sigma_xy


def test_w10000_isam2_matches_lm():
    graph = gd.w10000(300)
    be, isam = run(graph)
    _, lm = run(graph, batch=True)
    assert be.warnings == []
    # Relinearisation thresholds 1 mm / 0.2 mrad on a graph 40 m across: a few mm.
    np.testing.assert_allclose(isam[:, :2], lm[:, :2], atol=3e-3)
    dtheta = (isam[:, 2] - lm[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(dtheta).max() < 2e-4
