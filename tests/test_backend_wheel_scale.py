"""The wheel-scale (creep) state of the iSAM2 back-end: the factor's Jacobians, the pairing of
its covariance with the wheel front-end's floor, and on a synthetic graph with a known 6 %
over-read: recovered against an unbiased relative-pose source, held at its prior without one,
the same in batch LM."""

import math

import gtsam
import numpy as np
import pytest
from test_backend_factors import EPS, numerical  # central differences on Pose3's retraction

from hullslam import HullSlamError
from hullslam.backend import factors
from hullslam.backend.isam2 import Isam2Backend
from hullslam.config.backend import Isam2Config, WheelScaleConfig
from hullslam.constraints import Keyframe, Odometry, PosePrior, planar_covariance
from hullslam.frontend.wheel_odometry import BodyRates, WheelModel, integrate, to_odometry
from hullslam.geometry.se3 import planar

CREEP = 0.06  # the wheels over-read by 6 %, the simulator's mean creep
DT_S = 1.0  # between keyframes


def scaled(T1: np.ndarray, T2: np.ndarray, zeta: np.ndarray, ratio: float):
    return factors.scaled_between_error(gtsam.Pose3(T1), gtsam.Pose3(T2), zeta, ratio)


def test_scaled_between_jacobians_and_reduction_to_between():
    rng = np.random.default_rng(3)
    T1 = gtsam.Pose3.Expmap(rng.normal(size=6)).matrix()
    T2 = T1 @ gtsam.Pose3.Expmap(np.array([0.02, -0.01, 0.15, 0.25, 0.04, 0.01])).matrix()
    zeta = np.array([0.01, -0.02, 0.17, 0.27, 0.05, 0.0])
    r = 1.0 / 1.06
    err, J1, J2, Jr = scaled(T1, T2, zeta, r)
    np.testing.assert_allclose(J1, numerical(
        lambda P: scaled(P, T2, zeta, r)[0], T1), atol=1e-8)
    np.testing.assert_allclose(J2, numerical(
        lambda P: scaled(T1, P, zeta, r)[0], T2), atol=1e-8)
    num_r = (scaled(T1, T2, zeta, r + EPS)[0]
             - scaled(T1, T2, zeta, r - EPS)[0]) / (2 * EPS)
    np.testing.assert_allclose(Jr[:, 0], num_r, atol=1e-8)
    # At ratio 1 it is GTSAM's BetweenFactorPose3 residual.
    between = gtsam.BetweenFactorPose3(1, 2, gtsam.Pose3.Expmap(zeta),
                                       gtsam.noiseModel.Unit.Create(6))
    values = gtsam.Values()
    values.insert(1, gtsam.Pose3(T1))
    values.insert(2, gtsam.Pose3(T2))
    np.testing.assert_allclose(scaled(T1, T2, zeta, 1.0)[0],
                               between.unwhitenedError(values), atol=1e-12)
    # An increment read (1 + s) long is explained exactly by the ratio 1 / (1 + s).
    true = np.array([0.0, 0.0, 0.1, 0.2, 0.0, 0.0])
    T2 = T1 @ gtsam.Pose3.Expmap(true).matrix()
    np.testing.assert_allclose(scaled(T1, T2, true * 1.06, 1.0 / 1.06)[0], 0.0,
                               atol=1e-12)


def test_interval_error_is_a_hinge():
    for x, expect in ((0.9, 0.0), (0.8, -0.03), (1.3, 0.05)):
        err, J = factors.interval_error(x, 0.83, 1.25)
        assert err[0] == pytest.approx(expect)
        num = (factors.interval_error(x + EPS, 0.83, 1.25)[0]
               - factors.interval_error(x - EPS, 0.83, 1.25)[0]) / (2 * EPS)
        np.testing.assert_allclose(J[:, 0], num, atol=1e-8)


def values_at(T1: np.ndarray, T2: np.ndarray, r: float) -> gtsam.Values:
    values = gtsam.Values()
    values.insert(1, gtsam.Pose3(T1))
    values.insert(2, gtsam.Pose3(T2))
    values.insert(3, np.array([r]))
    return values


def test_gtsam_wrappers_evaluate_the_numpy_errors_and_their_jacobians_on_the_state():
    T1 = planar(0.3, -0.2, 0.4)
    T2 = T1 @ planar(0.21, 0.01, 0.05)
    meas = planar(0.22, 0.012, 0.055)
    f = factors.scaled_between_factor(1, 2, 3, meas, gtsam.noiseModel.Unit.Create(6))
    zeta = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(meas)))
    r = 0.95
    np.testing.assert_allclose(f.unwhitenedError(values_at(T1, T2, r)),
                               scaled(T1, T2, zeta, r)[0], atol=1e-12)
    A = f.linearize(values_at(T1, T2, r)).jacobian()[0]  # columns: x1 (6), x2 (6), r (1)
    num_r = (f.unwhitenedError(values_at(T1, T2, r + EPS))
             - f.unwhitenedError(values_at(T1, T2, r - EPS))) / (2 * EPS)
    np.testing.assert_allclose(A[:, 12], num_r, atol=1e-8)
    bound = factors.interval_factor(3, 0.83, 1.25, 0.002)
    np.testing.assert_allclose(bound.unwhitenedError(values_at(T1, T2, 0.8)), [-0.03])
    assert bound.error(values_at(T1, T2, 1.0)) == 0.0


# --- the floor pairing with the wheel front-end -------------------------------------------------
def rates(v_mps: float, w_rad_s: float, n: int = 21, rate_hz: float = 20.0) -> BodyRates:
    t = np.arange(n) / rate_hz
    cov = np.tile(np.diag([0.0025 ** 2, 0.003 ** 2]), (n, 1, 1))
    return BodyRates(t, np.full(n, v_mps), np.full(n, w_rad_s), cov, np.full(n, np.nan),
                     np.zeros(n, bool), np.full(n, -1), np.ones(n, bool))


def test_defaults_pair_with_the_wheel_front_end():
    model, cfg = WheelModel(), WheelScaleConfig()
    assert cfg.frontend_floor_frac == model.floor_frac == model.floor_turn_frac


@pytest.mark.parametrize("w_rad_s", [0.0, 0.2])
def test_white_covariance_is_the_front_end_with_the_residual_floor(w_rad_s):
    """The back-end replaces the 6 % creep floor by the residual ones: the result is what the
    front-end gives with floor_frac, floor_turn_frac = the residuals (straight: exactly; on an
    arc the chord is a little shorter than the distance, so a little more stays)."""
    cfg = WheelScaleConfig()  # (the sideways skid floor is left out: not the creep's)
    full = WheelModel(floor_skid_frac=0.0)
    white = WheelModel(floor_frac=cfg.residual_floor_frac,
                       floor_turn_frac=cfg.residual_turn_floor_frac, floor_skid_frac=0.0)
    r = rates(0.2, w_rad_s)
    odo = to_odometry(integrate(r, 0.0, 1.0, full), 0, 1, full)
    expect = to_odometry(integrate(r, 0.0, 1.0, white), 0, 1, white).cov
    got = Isam2Backend(Isam2Config())._wheel_white_cov(odo)
    # On the arc the chord is sinc(turn / 2) of the distance: 0.3 % of the floor stays.
    np.testing.assert_allclose(got, expect, atol=4e-3 * np.max(np.diag(odo.cov)[3:5]),
                               rtol=1e-9)
    assert np.all(np.diag(got) >= np.diag(expect) - 1e-15)
    assert got[3, 3] < 0.2 * odo.cov[3, 3]  # the creep was most of the floor


@pytest.mark.parametrize("name", ["residual_floor_frac", "residual_turn_floor_frac"])
def test_a_residual_above_the_front_end_floor_is_refused(name):
    with pytest.raises(ValueError, match=f"{name} must not exceed frontend_floor_frac"):
        WheelScaleConfig(**{name: 0.07})


def test_a_front_end_floor_below_the_configured_one_is_an_error():
    thin = WheelModel(floor_frac=0.01, floor_turn_frac=0.01)
    odo = to_odometry(integrate(rates(0.2, 0.0), 0.0, 1.0, thin), 0, 1, thin)
    with pytest.raises(HullSlamError, match="frontend_floor_frac"):
        Isam2Backend(Isam2Config())._wheel_white_cov(odo)


# --- a synthetic mission ------------------------------------------------------------------------
def truth_increments(n: int) -> list[np.ndarray]:
    """n planar increments of ~0.2 m with a slowly swinging heading (arcs and straights)."""
    return [planar(0.2, 0.0, 0.08 * math.sin(0.15 * k)) for k in range(n)]


def wheel_constraint(k: int, true_inc: np.ndarray, model: WheelModel, over_read: float = CREEP
                     ) -> Odometry:
    """The wheel odometry of a true increment read (1 + over_read) long, with the front-end's
    covariance (encoder noise small; the floors of ``model``)."""
    xi = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(true_inc))) * (1.0 + over_read)
    meas = gtsam.Pose3.Expmap(xi).matrix()
    d, turn = float(np.linalg.norm(meas[:2, 3])), abs(float(xi[2]))
    cov3 = np.diag([0.001 ** 2 + (model.floor_frac * d) ** 2,
                    0.001 ** 2 + (model.floor_frac * d) ** 2,
                    (model.floor_yaw_rad_per_m * d) ** 2 + (model.floor_turn_frac * turn) ** 2])
    return Odometry(k - 1, k, meas, planar_covariance(cov3, (0.1, 0.1, 0.03)), "wheels")


def sonar_constraint(k: int, true_inc: np.ndarray, rng: np.random.Generator) -> Odometry:
    """An unbiased relative pose, 2 % of the step in x, y and 0.02 deg in yaw (1 sigma: the
    heading as held by a gyro, so that the error along the track, the scale's, shows)."""
    sig = np.array([0.004, 0.004, math.radians(0.02)])
    n = rng.normal(0.0, sig)
    meas = true_inc @ planar(n[0], n[1], n[2])
    return Odometry(k - 1, k, meas, planar_covariance(np.diag(sig ** 2), (0.01, 0.01, 0.01)),
                    "sonar")


def run_mission(config: Isam2Config, n: int = 120, sonar: bool = True, seed: int = 0
                ) -> tuple[Isam2Backend, np.ndarray]:
    """The back-end over n + 1 keyframes; returns it and the true poses (n + 1, 4, 4)."""
    rng = np.random.default_rng(seed)
    model = WheelModel()
    incs = truth_increments(n)
    wTb = [np.eye(4)]
    for inc in incs:
        wTb.append(wTb[-1] @ inc)
    be = Isam2Backend(config)
    be.add(Keyframe(0, 0.0), [PosePrior(0, np.eye(4), np.eye(6) * 1e-6)])
    for k, inc in enumerate(incs, start=1):
        cs = [wheel_constraint(k, inc, model)]
        if sonar:
            cs.append(sonar_constraint(k, inc, rng))
        be.add(Keyframe(k, k * DT_S), cs)
    return be, np.array(wTb)


def final_error_m(be: Isam2Backend, truth: np.ndarray) -> float:
    return float(np.linalg.norm(be.estimate().wTb[-1, :3, 3] - truth[-1, :3, 3]))


@pytest.mark.parametrize("walk", [0.0, 0.003])
def test_scale_is_recovered_against_an_unbiased_source_and_lowers_the_error(walk):
    """24 m with the wheels 6 % long. Without the state the fused estimate is pulled long by
    the wheels (weighted at their 6 % floor); with it the wheels are un-scaled and weighted
    at the 1 % residual. Final errors over 4 seeds: ~0.05 m with, ~0.12 m without. One
    constant scale (the default) or one per keyframe linked by a random walk."""
    err_on, err_off = [], []
    for seed in range(4):
        be, truth = run_mission(Isam2Config(wheel_scale={"random_walk_sigma_per_sqrt_s": walk}),
                                seed=seed)
        keys, s = be.wheel_scale()
        # one state per keyframe with wheel odometry, or one for the mission
        assert len(keys) == (len(truth) - 1 if walk else 1)
        assert abs(np.mean(s) - CREEP) < 0.003
        assert np.all(np.abs(s - CREEP) < 0.015)
        off, _ = run_mission(Isam2Config(wheel_scale={"estimate": False}), seed=seed)
        assert off.wheel_scale()[0].size == 0
        err_on.append(final_error_m(be, truth))
        err_off.append(final_error_m(off, truth))
    assert np.mean(err_on) < 0.6 * np.mean(err_off)
    assert np.mean(err_on) < 0.08


def test_a_constant_scale_without_walk_is_one_state():
    be, truth = run_mission(Isam2Config(wheel_scale={"random_walk_sigma_per_sqrt_s": 0.0}))
    keys, s = be.wheel_scale()
    assert keys.tolist() == [1]
    assert abs(s[0] - CREEP) < 0.003


def test_without_another_source_the_scale_stays_at_its_prior():
    for mean in (0.0, 0.05):
        cfg = Isam2Config(wheel_scale={"prior_mean": mean})
        be, _ = run_mission(cfg, n=60, sonar=False)
        _, s = be.wheel_scale()
        np.testing.assert_allclose(s, mean, atol=1e-6)
        # and the poses are the wheel increments un-scaled by the prior mean, chained
        chained = [np.eye(4)]
        for inc in truth_increments(60):
            xi = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(inc))) * (1.0 + CREEP) / (1.0 + mean)
            chained.append(chained[-1] @ gtsam.Pose3.Expmap(xi).matrix())
        np.testing.assert_allclose(be.estimate().wTb, np.array(chained), atol=1e-5)


def slipping_mission(config: Isam2Config) -> tuple[np.ndarray, float]:
    """All wheels slipping (reading 5x the motion for 95 of 120 keyframes, from the start,
    before s is known), then creep again: the scale states and the final error."""
    slipping = range(5, 100)
    rng = np.random.default_rng(0)
    model, incs = WheelModel(), truth_increments(120)
    wTb = [np.eye(4)]
    be = Isam2Backend(config)
    be.add(Keyframe(0, 0.0), [PosePrior(0, np.eye(4), np.eye(6) * 1e-6)])
    for k, inc in enumerate(incs, start=1):
        wTb.append(wTb[-1] @ inc)
        wheel = wheel_constraint(k, inc, model, 4.0 if k in slipping else CREEP)
        be.add(Keyframe(k, k * DT_S), [wheel, sonar_constraint(k, inc, rng)])
    return be.wheel_scale()[1], final_error_m(be, np.array(wTb))


def test_the_bound_leaves_slip_to_the_robust_kernel():
    """Gross slip looks like a scale too, and the Cauchy kernel's cost (log) still falls as a
    scale shrinks a gross residual, so the slipping increments pull s up. The bound stops it
    at creep size; once the slip ends the walk brings s back to the creep. With a bound of
    0.5, s is still 0.2 at the end: the slip has corrupted the scale."""
    bound = WheelScaleConfig().bound
    s, err = slipping_mission(Isam2Config())
    assert np.all((s > 0.0) & (s < bound + 0.002))
    assert abs(s[-1] - CREEP) < 0.02
    assert err < 0.15
    s_loose, _ = slipping_mission(Isam2Config(wheel_scale={"bound": 0.5}))
    assert s_loose[-1] > 0.15


def test_extra_updates_converge():
    """Gauss-Newton on the scaled wheel factors settles: further updates relinearise nothing
    and do not raise the error (a cycle would relinearise the same variables every time)."""
    be, _ = run_mission(Isam2Config(), n=60)
    errors, relinearised = [be.graph_error()], []
    for _ in range(4):
        relinearised.append(be.iterate())
        errors.append(be.graph_error())
    assert relinearised[-1] == 0
    # With one scale for the mission (linked to every wheel factor) the first extra update
    # relinearises the last poses against it and moves the error by ~1e-6 of itself
    # (measured +1.4e-6); then nothing changes.
    assert errors[-1] <= errors[0] * (1.0 + 1e-5)
    assert max(errors[1:]) - min(errors[1:]) <= 1e-9 * errors[0]
    assert Isam2Backend(Isam2Config(batch=True)).iterate() == 0


def test_batch_lm_uses_the_same_factors():
    inc, batch = run_mission(Isam2Config(), n=60), run_mission(Isam2Config(batch=True), n=60)
    keys_i, s_i = inc[0].wheel_scale()
    keys_b, s_b = batch[0].wheel_scale()
    assert keys_i.tolist() == keys_b.tolist()
    np.testing.assert_allclose(s_b, s_i, atol=2e-3)
    np.testing.assert_allclose(batch[0].estimate().wTb[:, :3, 3], inc[0].estimate().wTb[:, :3, 3],
                               atol=5e-3)
    assert abs(np.mean(s_b) - CREEP) < 0.01
    n_scaled = sum(1 for i in range(batch[0].graph.size())
                   if len(batch[0].graph.at(i).keys()) == 3)
    assert n_scaled == 60  # every wheel factor has the scale key


def test_batch_lm_is_gtsams_optimize():
    """The batch mode runs LM's loop itself (to hold the values pybind11 would copy): the
    same optimum as GTSAM's own optimize() with the same parameters."""
    be, _ = run_mission(Isam2Config(batch=True), n=40)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    params.setRelativeErrorTol(1e-10)
    params.setAbsoluteErrorTol(1e-12)
    ref = gtsam.LevenbergMarquardtOptimizer(be.graph, be._initial, params).optimize()
    assert be.graph_error() == pytest.approx(be.graph.error(ref), rel=1e-12)
    np.testing.assert_allclose(be.estimate().wTb[-1],
                               ref.atPose3(gtsam.symbol("x", 40)).matrix(), atol=1e-9)


def test_no_scale_state_without_wheel_odometry():
    rng = np.random.default_rng(1)
    be = Isam2Backend(Isam2Config())
    be.add(Keyframe(0, 0.0), [PosePrior(0, np.eye(4), np.eye(6) * 1e-6)])
    for k, inc in enumerate(truth_increments(10), start=1):
        be.add(Keyframe(k, float(k)), [sonar_constraint(k, inc, rng)])
    assert be.wheel_scale()[0].size == 0
    assert not any(gtsam.Symbol(key).chr() == ord("s") for key in be._values().keys())
