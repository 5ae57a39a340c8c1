"""Consistency of odometry covariances against ground truth (numpy only).

Is a source's stated covariance honest? For each Odometry constraint (key1 -> key2) the planar
error of its measured motion against the true motion between the keyframes is normalised by
the constraint's own covariance. For an honest (consistent) source the normalised errors have
unit variance and the NEES (normalised estimation error squared, e^T P^-1 e) is chi-square with
3 degrees of freedom: mean 3, 95 % of the values under 7.81. A mean NEES of 3 s says the
covariance should be s times larger.

Per-step consistency is not enough when errors are correlated in time (a wheel that creeps
over-reads every step the same way): the back-end adds independent per-step covariances, so
correlated errors accumulate faster than it believes. ``lag1`` and ``window_scale`` show it.

Error convention (as GTSAM's BetweenFactor, whose covariance is in the tangent space of the
later body frame, see constraints.py): e = (x, y, yaw) of inv(true b1Tb2) @ measured b1Tb2,
i.e. measured minus true motion, translation in the true body frame at key2, yaw wrapped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from hullslam import HullSlamError
from hullslam.constraints import Odometry
from hullslam.geometry.se3 import PLANAR, wrap_angle
from hullslam.trajectory import Trajectory

AXES = ("x", "y", "yaw")
CHI2_3_95 = 7.814727903251178  # 95 % quantile of chi-square with 3 degrees of freedom


@dataclass(frozen=True)
class PlanarErrors:
    """Planar errors of N odometry constraints against ground truth.

    key1, key2: (N,) keyframe indices; error: (N, 3) measured minus true (x m, y m, yaw rad)
    in the true body frame at key2; cov: (N, 3, 3) the constraints' planar covariances
    (same order); step_m: (N,) true distance between the keyframes (chord), m; turn_rad: (N,)
    true yaw change, rad.
    """

    key1: np.ndarray
    key2: np.ndarray
    error: np.ndarray
    cov: np.ndarray
    step_m: np.ndarray
    turn_rad: np.ndarray

    def __len__(self) -> int:
        return int(self.key1.shape[0])

    def select(self, mask: np.ndarray) -> PlanarErrors:
        """The constraints where ``mask`` (N,) bool is True."""
        return PlanarErrors(self.key1[mask], self.key2[mask], self.error[mask], self.cov[mask],
                            self.step_m[mask], self.turn_rad[mask])

    @property
    def sigma(self) -> np.ndarray:
        """(N, 3) stated standard deviations per axis."""
        return np.sqrt(np.einsum("nii->ni", self.cov))

    @property
    def normalised(self) -> np.ndarray:
        """(N, 3) error / stated sigma per axis (unit variance when honest)."""
        return self.error / self.sigma


def planar_errors(constraints: Sequence[Odometry], truth: Trajectory) -> PlanarErrors:
    """Errors of odometry constraints against the true poses at the keyframes.

    Args:
        constraints: Odometry with keys into ``truth``; b1Tb2 (4, 4) and cov (6, 6) rotation
            first, of which the planar part (x, y, yaw) is used.
        truth: plate-frame poses at the keyframes, pose k = keyframe k (the chart of a
            developable hull, so planar motion in it is exact; its yaw is the heading).

    Raises:
        HullSlamError: no constraints, a key outside the truth, or a planar covariance that is
            not positive definite (naming the constraint).
    """
    if not constraints:
        raise HullSlamError("consistency: no odometry constraints to evaluate")
    k1 = np.array([c.key1 for c in constraints], dtype=int)
    k2 = np.array([c.key2 for c in constraints], dtype=int)
    n_truth = len(truth)
    bad = np.flatnonzero((k1 < 0) | (k2 >= n_truth) | (k2 <= k1))
    if len(bad):
        c = constraints[int(bad[0])]
        raise HullSlamError(f"consistency: constraint {int(bad[0])} ({c.source}, keys "
                            f"{c.key1} -> {c.key2}) is not an increasing pair of the "
                            f"{n_truth} ground-truth keyframes")
    T = np.array([c.b1Tb2 for c in constraints], dtype=float)
    cov = np.array([np.asarray(c.cov, dtype=float)[np.ix_(PLANAR, PLANAR)]
                    for c in constraints])
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        eig = np.linalg.eigvalsh(0.5 * (cov + cov.transpose(0, 2, 1))).min(axis=1)
        i = int(np.argmin(eig))
        raise HullSlamError(f"consistency: constraint {i} ({constraints[i].source}, keys "
                            f"{k1[i]} -> {k2[i]}) has a planar covariance that is not positive "
                            f"definite (smallest eigenvalue {eig[i]:.3g})") from None
    xy, yaw = truth.position[:, :2], truth.yaw
    # True motion in body 1, then the measured one relative to it (in the true body 2).
    c1, s1 = np.cos(yaw[k1]), np.sin(yaw[k1])
    d = xy[k2] - xy[k1]
    true_x, true_y = c1 * d[:, 0] + s1 * d[:, 1], -s1 * d[:, 0] + c1 * d[:, 1]
    true_yaw = wrap_angle(yaw[k2] - yaw[k1])
    meas_yaw = np.arctan2(T[:, 1, 0], T[:, 0, 0])
    ex, ey = T[:, 0, 3] - true_x, T[:, 1, 3] - true_y
    c2, s2 = np.cos(true_yaw), np.sin(true_yaw)
    error = np.column_stack([c2 * ex + s2 * ey, -s2 * ex + c2 * ey,
                             wrap_angle(meas_yaw - true_yaw)])
    return PlanarErrors(k1, k2, error, cov, np.hypot(true_x, true_y), true_yaw)


def nees(errors: PlanarErrors) -> np.ndarray:
    """(N,) e^T P^-1 e of each constraint (chi-square with 3 dof when honest)."""
    w = np.linalg.solve(errors.cov, errors.error[..., None])[..., 0]
    return np.einsum("ni,ni->n", errors.error, w)


def lag1(errors: PlanarErrors) -> tuple[np.ndarray, int]:
    """Lag-1 autocorrelation per axis (3,) of the normalised errors, about their mean, over
    the pairs of constraints that follow each other (key2 of one = key1 of the next); and
    the number of such pairs. Near 0 for white errors; NaN with fewer than 3 pairs or on an
    axis whose errors are all equal."""
    z = errors.normalised - errors.normalised.mean(axis=0)
    follows = np.flatnonzero(errors.key2[:-1] == errors.key1[1:])
    if len(follows) < 3:
        return np.full(3, np.nan), len(follows)
    num = np.sum(z[follows] * z[follows + 1], axis=0) / len(follows)
    with np.errstate(invalid="ignore", divide="ignore"):  # an axis without error: NaN
        return num / np.mean(z ** 2, axis=0), len(follows)


def window_scale(errors: PlanarErrors, m: int) -> np.ndarray:
    """Per axis (3,): mean over windows of ``m`` consecutive constraints of (sum of errors)^2 /
    (sum of stated variances), windows not overlapping and without gaps in the keys.

    Equals the per-step variance ratio when errors are independent; grows with m when they
    are positively correlated (the drift over m steps is larger than the back-end believes).
    Summing components is exact for yaw and, for x and y, when the heading changes little
    over a window (straight lanes). NaN when no window fits.
    """
    if m < 1:
        raise HullSlamError(f"consistency: window of {m} constraints, need at least 1")
    sums, variances = [], []
    i, n = 0, len(errors)
    while i + m <= n:
        keys_follow = np.all(errors.key2[i:i + m - 1] == errors.key1[i + 1:i + m])
        if keys_follow:
            sums.append(errors.error[i:i + m].sum(axis=0))
            variances.append(np.einsum("nii->ni", errors.cov[i:i + m]).sum(axis=0))
            i += m
        else:
            i += 1
    if not sums:
        return np.full(3, np.nan)
    return np.mean(np.square(sums) / np.array(variances), axis=0)


@dataclass(frozen=True)
class Consistency:
    """Consistency statistics of one source.

    n: constraints; rms: (3,) RMS error per axis (m, m, rad); bias: (3,) mean error;
    axis_scale: (3,) mean squared normalised error per axis (1 when honest); z_mean: (3,)
    mean normalised error (a bias in sigmas); mean_nees (3 when honest); median_nees (2.37
    when honest); coverage_95: share of NEES under the chi-square 95 % bound (0.95 when
    honest); scale: the covariance multiplier making the mean NEES 3 (mean_nees / 3);
    lag1: (3,) autocorrelation of the normalised errors at lag 1, n_lag1 pairs it used.
    """

    n: int
    rms: np.ndarray
    bias: np.ndarray
    axis_scale: np.ndarray
    z_mean: np.ndarray
    mean_nees: float
    median_nees: float
    coverage_95: float
    scale: float
    lag1: np.ndarray
    n_lag1: int


def consistency(errors: PlanarErrors) -> Consistency:
    """The consistency statistics of a set of planar errors."""
    q = nees(errors)
    z = errors.normalised
    rho, n_pairs = lag1(errors)
    return Consistency(
        n=len(errors), rms=np.sqrt(np.mean(errors.error ** 2, axis=0)),
        bias=errors.error.mean(axis=0), axis_scale=np.mean(z ** 2, axis=0),
        z_mean=z.mean(axis=0), mean_nees=float(q.mean()), median_nees=float(np.median(q)),
        coverage_95=float(np.mean(q <= CHI2_3_95)), scale=float(q.mean() / 3.0), lag1=rho,
        n_lag1=n_pairs)


@dataclass(frozen=True)
class Growth:
    """Fit of the squared error per axis against a covariate u: e^2 ~ a^2 + (b u)^2.

    a: (3,) the part independent of u (m, m, rad); b: (3,) per unit of u; n points used.
    Least squares on the squared errors with a^2, b^2 >= 0.
    """

    a: np.ndarray
    b: np.ndarray
    n: int


def fit_growth(errors: PlanarErrors, u: np.ndarray) -> Growth:
    """Fit e_i^2 = a_i^2 + (b_i u)^2 per axis by non-negative least squares (two unknowns).

    u: (N,) e.g. the true step length (m) or the speed; raises HullSlamError on a shape
    mismatch or fewer than 3 points.
    """
    u = np.asarray(u, dtype=float)
    if u.shape != (len(errors),):
        raise HullSlamError(f"consistency: covariate of shape {u.shape} for {len(errors)} "
                            "constraints")
    if len(errors) < 3:
        raise HullSlamError(f"consistency: {len(errors)} constraints, a growth fit needs 3")
    A = np.column_stack([np.ones_like(u), u ** 2])
    a, b = np.zeros(3), np.zeros(3)
    for i in range(3):
        y = errors.error[:, i] ** 2
        coef = np.linalg.lstsq(A, y, rcond=None)[0]
        if coef[0] < 0:  # constrained optimum on a^2 = 0
            coef = np.array([0.0, max(float(u ** 2 @ y) / float(u ** 2 @ u ** 2), 0.0)])
        elif coef[1] < 0:  # on b^2 = 0
            coef = np.array([max(float(y.mean()), 0.0), 0.0])
        a[i], b[i] = np.sqrt(coef)
    return Growth(a, b, len(errors))


@dataclass(frozen=True)
class Calibration:
    """A covariance correction: P' = D P D + diag(floor_x^2, floor_y^2, floor_yaw^2) u^2,
    D = diag(sqrt(scale_xy), sqrt(scale_xy), sqrt(scale_yaw)).

    scale_xy multiplies the translation variances, scale_yaw the yaw variance (the
    correlations follow, so P' stays positive definite); floor_x_m, floor_y_m (body x
    forward, y left) and floor_yaw_rad are standard deviations per constraint (``floor_per``
    "pair": u = 1) or per metre travelled ("metre": u = the step length, m, so they model a
    scale error: 0.05 = 5 % of the distance).
    """

    scale_xy: float
    scale_yaw: float
    floor_x_m: float
    floor_y_m: float
    floor_yaw_rad: float
    floor_per: str  # "pair" or "metre"

    @property
    def floors(self) -> np.ndarray:
        return np.array([self.floor_x_m, self.floor_y_m, self.floor_yaw_rad])

    def covariance(self, cov3: np.ndarray, step_m: np.ndarray | float) -> np.ndarray:
        """The corrected (..., 3, 3) planar covariance of (..., 3, 3) ``cov3``."""
        u = np.asarray(step_m, dtype=float)
        u = np.ones_like(u) if self.floor_per == "pair" else u
        d = np.sqrt([self.scale_xy, self.scale_xy, self.scale_yaw])
        floor = np.einsum("...,i,ij->...ij", u ** 2, self.floors ** 2, np.eye(3))
        return d[:, None] * cov3 * d[None, :] + floor


def _neg_log_likelihood(error: np.ndarray, cov: np.ndarray) -> float:
    """Gaussian negative log-likelihood, up to a constant: sum of log det P + e^T P^-1 e."""
    L = np.linalg.cholesky(cov)
    w = np.linalg.solve(L, error[..., None])[..., 0]
    return float(2.0 * np.log(np.einsum("nii->ni", L)).sum() + np.sum(w ** 2))


# Search grids of fit_calibration: the scale of the stated covariance, the floors (with 0).
_SCALES = np.logspace(-3, 6, 145)
_FLOOR_GRIDS = {"pair": (np.logspace(-5, -0.5, 73), np.logspace(-5, -0.5, 73),
                         np.logspace(-6, -1, 81)),
                "metre": (np.logspace(-4, 0, 65), np.logspace(-4, 0, 65),
                          np.logspace(-5, 0, 81))}


def fit_calibration(errors: PlanarErrors, floor_per: str = "pair", floors: bool = True,
                    scale: float | None = None, sweeps: int = 4) -> Calibration:
    """The maximum-likelihood calibration of the stated covariances (see ``Calibration``).

    Coordinate descent over the two scales and the three floors, each searched on a log grid
    (scales 1e-3 .. 1e6; floors 0 or 1e-5 .. 0.3 m and 1e-6 .. 0.1 rad per pair, 0 or
    1e-4 .. 1 m/m and 1e-5 .. 1 rad/m per metre), ``sweeps`` times. With ``floors`` False
    only the scales are fitted; with ``scale`` given both are kept at it (e.g. 1: the stated
    white-noise model is trusted and only floors are added, where an axis without errors
    would otherwise pull the scale to the bottom of its grid). Scale and floor separate only
    where the stated covariances vary between constraints. Raises HullSlamError for an unknown
    ``floor_per`` or a zero step with per-metre floors.
    """
    if floor_per not in _FLOOR_GRIDS:
        raise HullSlamError(f"consistency: floor_per '{floor_per}', use 'pair' or 'metre'")
    u = np.ones(len(errors)) if floor_per == "pair" else errors.step_m
    if floor_per == "metre" and np.any(u <= 0):
        raise HullSlamError("consistency: a per-metre floor needs steps of non-zero length "
                            "(select the moving constraints)")
    floor_unit = np.einsum("n,ij->nij", u ** 2, np.eye(3))

    def nll(x: np.ndarray) -> float:
        d = np.sqrt([x[0], x[0], x[1]])
        return _neg_log_likelihood(errors.error, d[:, None] * errors.cov * d[None, :] +
                                   floor_unit * (x[2:] ** 2)[None, None, :])

    floor_grids = ([np.concatenate([[0.0], g]) for g in _FLOOR_GRIDS[floor_per]] if floors
                   else [np.zeros(1)] * 3)
    scales = _SCALES if scale is None else np.array([scale])
    grids = [scales, scales, *floor_grids]
    x = np.array([1.0 if scale is None else scale] * 2 + [0.0] * 3)
    for _ in range(sweeps):
        before = x.copy()
        for i, grid in enumerate(grids):
            values = []
            for v in grid:
                x[i] = v
                values.append(nll(x))
            x[i] = grid[int(np.argmin(values))]
        if np.array_equal(x, before):
            break
    return Calibration(*(float(v) for v in x), floor_per)


def calibrated(errors: PlanarErrors, calibration: Calibration) -> PlanarErrors:
    """The same errors with the calibrated covariances."""
    return replace(errors, cov=calibration.covariance(errors.cov, errors.step_m))


def calibrate_constraints(constraints: Sequence[Odometry], calibration: Calibration,
                          step_m: np.ndarray | None = None) -> list[Odometry]:
    """Odometry constraints with the planar block of their covariance calibrated.

    step_m: (N,) step lengths for a per-metre floor; None: each constraint's own measured
    translation (what a front-end knows). The out-of-plane blocks are left as they are; the
    floors are in the axes of the constraint's covariance (the later body frame).
    """
    if step_m is None:
        step_m = np.array([np.hypot(c.b1Tb2[0, 3], c.b1Tb2[1, 3]) for c in constraints])
    out = []
    for c, step in zip(constraints, step_m, strict=True):
        cov = np.array(c.cov, dtype=float)
        cov3 = calibration.covariance(cov[np.ix_(PLANAR, PLANAR)], float(step))
        # Planar <-> out-of-plane correlations scale with the planar sigmas (stays SPD).
        d = np.sqrt([calibration.scale_xy, calibration.scale_xy, calibration.scale_yaw])
        other = [0, 1, 5]
        cov[np.ix_(PLANAR, other)] *= d[:, None]
        cov[np.ix_(other, PLANAR)] *= d[None, :]
        cov[np.ix_(PLANAR, PLANAR)] = cov3
        out.append(replace(c, cov=cov))
    return out


def binned(errors: PlanarErrors, u: np.ndarray, edges: Sequence[float]
           ) -> list[tuple[float, float, int, float, np.ndarray]]:
    """Consistency by bins of a covariate u (N,): per bin [lo, hi) its lower and upper edge,
    the count, the mean NEES and the RMS error per axis (3,); empty bins are left out."""
    u = np.asarray(u, dtype=float)
    if u.shape != (len(errors),):
        raise HullSlamError(f"consistency: covariate of shape {u.shape} for {len(errors)} "
                            "constraints")
    q = nees(errors)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (u >= lo) & (u < hi)
        if np.any(inside):
            rows.append((float(lo), float(hi), int(inside.sum()), float(q[inside].mean()),
                         np.sqrt(np.mean(errors.error[inside] ** 2, axis=0))))
    return rows
