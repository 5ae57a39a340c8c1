"""Contract tests: every registered back-end, same checks (STYLE.md habit 2)."""

import numpy as np
import pytest
from pydantic import TypeAdapter, ValidationError

from hullslam import HullSlamError
from hullslam.backend import (
    BACKENDS,
    BackendContext,
    Diagnostics,
    SourceUse,
    check_supported,
    make_backend,
)
from hullslam.config.base import load_config
from hullslam.config.schema import ScenarioConfig
from hullslam.constraints import Keyframe, LandmarkObservation, LoopClosure, Odometry, PosePrior
from hullslam.geometry.se3 import from_quat, inverse, planar
from hullslam.pipeline.config import BackendConfig
from hullslam.sim.scenario import simulate_mission
from hullslam.types import Metric

SOURCES = ("wheels", "sonar", "dead_reckoning")
COV = np.diag([1e-4] * 3 + [1e-4] * 3)


@pytest.fixture(scope="module")
def truth():
    """True ship-frame keyframe poses of a short turn on the port side (1 s keyframes)."""
    cfg = load_config(ScenarioConfig, "configs/scenarios/turn_56deg.yaml",
                      ["mission.lead_in_m=0.5", "mission.lead_out_m=0.5"])
    mission = simulate_mission(cfg)
    ship = mission.ship_poses()
    idx = np.arange(0, len(ship.t), 10)
    return ship.t[idx], from_quat(ship.position[idx], ship.quat[idx])


# How close a noise-free run must come to the truth, per back-end (m and rad alike): exact for
# the optimisers and the chains; a sampling back-end lists its tolerance here.
# particle_filter: the test's odometry covariance (1 cm, 10 mrad per step and source) spreads
# the cloud to sigma 6-7 cm and 2.1 deg by the last keyframe; the mean of 500 particles is then
# off by ~3 mm (sigma / sqrt(N)); the worst of the 608 matrix entries reached 7.5 mm over
# seeds 0-9, so 2 cm is ~6.5 Monte-Carlo sigmas.
TOLERANCE = {"particle_filter": 0.02}


def backend_config(name):
    return BACKENDS[name].Config()


def run_exact(name, truth, seed=0):
    t, wTb = truth
    backend = make_backend(backend_config(name),
                           BackendContext(rng=np.random.default_rng(seed)))
    for k in range(len(t)):
        cs = [PosePrior(0, wTb[0], COV)] if k == 0 else [
            Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k], COV, s) for s in SOURCES]
        backend.add(Keyframe(k, float(t[k])), cs)
    return backend


@pytest.mark.parametrize("name", BACKENDS)
def test_registry_and_config_agree(name):
    backend = make_backend(backend_config(name))
    assert type(backend) is BACKENDS[name]
    assert backend.name == name


@pytest.mark.parametrize("name", BACKENDS)
def test_noise_free_run_is_exact_with_one_pose_per_increasing_key(name, truth):
    backend = run_exact(name, truth)
    est = backend.estimate()
    t, wTb = truth
    assert np.all(np.diff(est.keys) > 0)
    assert est.keys.tolist() == list(range(len(t)))
    assert est.wTb.shape == (len(t), 4, 4)
    np.testing.assert_allclose(est.t_s, t)
    np.testing.assert_allclose(est.wTb, wTb, atol=TOLERANCE.get(name, 1e-6))
    assert backend.warnings == []


@pytest.mark.parametrize("name", BACKENDS)
def test_same_seed_same_bits_and_diagnostics_per_keyframe(name, truth):
    a, b = run_exact(name, truth, seed=3), run_exact(name, truth, seed=3)
    assert np.array_equal(a.estimate().wTb, b.estimate().wTb)
    d = a.diagnostics()
    assert isinstance(d, Diagnostics)
    for series in d.per_keyframe.values():
        assert series.shape == (len(truth[0]),)
    for m in d.metrics.values():
        assert isinstance(m, Metric)


@pytest.mark.parametrize("name", BACKENDS)
def test_source_use_and_supports_are_declared(name):
    cls = BACKENDS[name]
    use = cls.source_use(cls.Config())
    assert isinstance(use, SourceUse)
    assert PosePrior in cls.supports and Odometry in cls.supports
    assert cls.Config().name == name


@pytest.mark.parametrize("name", BACKENDS)
def test_marginals_are_symmetric_positive_definite_and_grow(name, truth):
    backend = run_exact(name, truth)
    last = len(truth[0]) - 1
    for k in (0, last // 2, last):
        cov = backend.marginal_covariance(k)
        assert cov.shape == (6, 6)
        np.testing.assert_allclose(cov, cov.T, atol=1e-12 * max(1.0, np.abs(cov).max()))
        assert np.linalg.eigvalsh(cov).min() > 0
    # Chaining odometry without loop closures: the end is less certain than the start.
    assert np.trace(backend.marginal_covariance(last)) > np.trace(backend.marginal_covariance(0))


def run_noisy(name, truth, landmark=None):
    """Odometry off the truth by a seeded 1 cm / 0.5 deg per step (so the estimate is not the
    truth), and, when given, bearing-range sightings of ``landmark`` (3,) at every keyframe."""
    t, wTb = truth
    rng = np.random.default_rng(5)
    backend = make_backend(backend_config(name), BackendContext(rng=np.random.default_rng(0)))
    for k in range(len(t)):
        cs = [PosePrior(0, wTb[0], COV)] if k == 0 else [
            Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k] @ planar(
                *rng.normal(0.0, 0.01, 2), rng.normal(0.0, np.deg2rad(0.5))), COV, s)
            for s in SOURCES]
        if landmark is not None:
            b_l = (inverse(wTb[k]) @ np.append(landmark, 1.0))[:3]
            cs.append(LandmarkObservation(k, "lm_a", float(np.arctan2(b_l[1], b_l[0])),
                                          float(np.linalg.norm(b_l)), np.diag([1e-4, 1e-4])))
        backend.add(Keyframe(k, float(t[k])), cs)
    return backend


def assert_poses_are_the_estimates(backend):
    """pose(k) asked before estimate() (nothing cached) equals estimate()'s pose k."""
    keys = range(len(backend.estimate().keys))
    poses = [backend.pose(k) for k in reversed(keys)][::-1]
    est = backend.estimate()
    np.testing.assert_allclose(np.array(poses), est.wTb, atol=1e-9)
    assert [backend.pose(k).tolist() for k in keys] == est.wTb.tolist()  # now from the cache


@pytest.mark.parametrize("name", BACKENDS)
def test_pose_of_one_key_is_the_estimates_and_follows_a_loop_closure(name, truth):
    backend = run_noisy(name, truth)
    last = len(truth[0]) - 1
    assert not np.allclose(backend.estimate().wTb[last], truth[1][last], atol=1e-3)
    assert_poses_are_the_estimates(backend)
    with pytest.raises(HullSlamError, match=f"no keyframe {last + 1}"):
        backend.pose(last + 1)
    assert backend.landmark("lm_a") is None  # none sighted
    if LoopClosure not in type(backend).supports:
        return
    before = backend.pose(last)
    wTb = truth[1]
    backend.extend([LoopClosure(0, last, inverse(wTb[0]) @ wTb[last], COV, 30.0)])
    assert not np.allclose(backend.pose(last), before, atol=1e-4)  # the closure moved it
    assert_poses_are_the_estimates(backend)


@pytest.mark.parametrize("name", [n for n, cls in BACKENDS.items()
                                  if LandmarkObservation in cls.supports])
def test_landmark_of_one_id_is_the_estimates(name, truth):
    wTb = truth[1]
    backend = run_noisy(name, truth, landmark=(wTb[0] @ np.array([2.0, 0.5, 0.0, 1.0]))[:3])
    backend.pose(0)  # a pose read leaves nothing cached that the landmark would reuse
    got = backend.landmark("lm_a")
    est = backend.estimate()
    assert set(est.landmarks) == {"lm_a"}
    np.testing.assert_allclose(got, est.landmarks["lm_a"], atol=1e-9)
    np.testing.assert_allclose(backend.landmark("lm_a"), est.landmarks["lm_a"], atol=0)
    assert backend.landmark("lm_b") is None


@pytest.mark.parametrize("name", BACKENDS)
def test_keys_must_increase(name, truth):
    backend = run_exact(name, truth)
    with pytest.raises(HullSlamError, match="keys must increase"):
        backend.add(Keyframe(0, 99.0), [])


@pytest.mark.parametrize("name", BACKENDS)
def test_nan_input_is_reported_and_the_run_goes_on(name, truth):
    t, wTb = truth
    backend = make_backend(backend_config(name), BackendContext(rng=np.random.default_rng(0)))
    bad = np.full((4, 4), np.nan)
    for k in range(6):
        if k == 0:
            cs = [PosePrior(0, wTb[0], COV)]
        elif k == 3:  # every source broken at keyframe 3
            cs = [Odometry(2, 3, bad, COV, s) for s in SOURCES]
        else:
            cs = [Odometry(k - 1, k, inverse(wTb[k - 1]) @ wTb[k], COV, s) for s in SOURCES]
        backend.add(Keyframe(k, float(t[k])), cs)
    est = backend.estimate()
    assert est.keys.tolist() == list(range(6))
    assert np.all(np.isfinite(est.wTb))
    assert any(w.key == 3 and "Odometry" in w.factor and "non-finite" in w.message
               for w in backend.warnings)
    assert any(w.key == 3 and w.factor == "keyframe" for w in backend.warnings)
    np.testing.assert_allclose(est.wTb[:3], wTb[:3],
                               atol=TOLERANCE.get(name, 1e-6))  # what came before is kept


def test_check_supported_names_what_would_be_dropped():
    from hullslam.constraints import HullSurfacePrior

    class Narrow(BACKENDS["isam2"]):
        supports = frozenset({PosePrior, Odometry})

    with pytest.raises(HullSlamError, match="HullSurfacePrior"):
        check_supported(Narrow, {Odometry, HullSurfacePrior})
    for cls in BACKENDS.values():
        check_supported(cls, {PosePrior, Odometry})


def test_config_union_rejects_unknown_names_and_keys():
    adapter = TypeAdapter(BackendConfig)
    with pytest.raises(ValidationError, match="isam2"):
        adapter.validate_python({"name": "ekf"})
    with pytest.raises(ValidationError, match="extra"):
        adapter.validate_python({"name": "isam2", "relinearise_threshold": 0.1})
    with pytest.raises(ValidationError, match="CHOLESKY"):
        adapter.validate_python({"name": "isam2", "factorization": "LU"})
    cfg = adapter.validate_python({"name": "isam2", "batch": True, "robust": {"kernel": "huber"}})
    assert cfg.batch and cfg.robust.kernel == "huber"
