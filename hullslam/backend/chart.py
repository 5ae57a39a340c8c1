"""The surface a crawler lives on, as a chart state (s, g, heading), vectorised (numpy only).

A magnetic crawler stays on the hull, so its pose has three degrees of freedom: the chart
coordinates (s, g) of its body origin and its heading psi in the tangent plane (0 along +s,
+90 deg along +g). The midbody hull is developable, so the chart is an isometry: planar motion
in the body's tangent plane is planar motion in (s, g), and a weighted mean of chart points is
a point of the hull. Two surfaces:

- ``HullChart``: the ship hull (``hull.surface.Hull``); the world is the ship frame.
- ``PlaneChart``: the plane through a reference pose wT0 (its body z the normal), for missions
  without a hull model (a plate-frame recording, a planar robot): (s, g) are the x, y of the
  body origin in the reference frame, psi its yaw there (``PlaneChart.through`` picks the
  world's x-y plane for a body lying in it).

Both map states x (..., 3) = (s m, g m, psi rad) to body poses (``lift``), poses back to the
closest state (``project``), chart points (..., 2) to world points, and give the body twist
per unit change of the state (``twist_jacobian``, GTSAM's right perturbation wTb Exp(xi),
xi = (omega, v) rotation first), which the measurement Jacobians chain.
"""

from __future__ import annotations

import numpy as np

from hullslam.geometry.se3 import skew, wrap_angle
from hullslam.hull.surface import Hull


def _yaw_matrix(psi: np.ndarray) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros((*np.shape(psi), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


class _Chart:
    """What both surfaces share: the local frame F(s, g) (columns e_s, e_g, outward normal)
    and the curvature of the g lines; subclasses give ``frame``, ``point``, ``curvature``,
    ``chart`` (closest (s, g) of world points) and ``bounds``."""

    def frame(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def point(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def curvature(self, g: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def chart(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    bounds: tuple[tuple[float, float], tuple[float, float]]

    def lift(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body rotations wRb (..., 3, 3) and positions wt (..., 3) of states x (..., 3)."""
        x = np.asarray(x, dtype=float)
        return (self.frame(x[..., 0], x[..., 1]) @ _yaw_matrix(x[..., 2]),
                self.point(x[..., 0], x[..., 1]))

    def project(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The state (..., 3) closest to poses (R, t): the chart of the origin, the heading of
        body x in the tangent plane there."""
        s, g = self.chart(t)
        F = self.frame(s, g)
        d = R[..., :, 0]
        psi = np.arctan2(np.einsum("...i,...i->...", d, F[..., :, 1]),
                         np.einsum("...i,...i->...", d, F[..., :, 0]))
        return np.stack([s, g, psi], axis=-1)

    def clip(self, x: np.ndarray) -> np.ndarray:
        """States kept inside the chart's domain (s, g within ``bounds``), heading wrapped."""
        (s0, s1), (g0, g1) = self.bounds
        return np.stack([np.clip(x[..., 0], s0, s1), np.clip(x[..., 1], g0, g1),
                         wrap_angle(x[..., 2])], axis=-1)

    def lift_points(self, sg: np.ndarray) -> np.ndarray:
        """World points (..., 3) of chart points sg (..., 2)."""
        return self.point(sg[..., 0], sg[..., 1])

    def point_axes(self, sg: np.ndarray) -> np.ndarray:
        """d point / d (s, g) (..., 3, 2) at chart points sg (..., 2): e_s and e_g."""
        return self.frame(sg[..., 0], sg[..., 1])[..., :, :2]

    def twist_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Body twist (omega, v) per unit (ds, dg, dpsi) at states x: (..., 6, 3).

        The body moves by F (ds, dg, 0), so v = Rz(psi)^T (ds, dg, 0); a step dg along a
        curved girth turns the local frame about e_s by -kappa dg (kappa = 1 / bilge radius
        there), omega = Rz(psi)^T (-kappa dg, 0, 0); dpsi turns about body z.
        """
        x = np.asarray(x, dtype=float)
        c, s = np.cos(x[..., 2]), np.sin(x[..., 2])
        kappa = self.curvature(x[..., 1])
        J = np.zeros((*x.shape[:-1], 6, 3))
        J[..., 3, 0], J[..., 4, 0] = c, -s
        J[..., 3, 1], J[..., 4, 1] = s, c
        J[..., 0, 1], J[..., 1, 1] = -kappa * c, kappa * s
        J[..., 2, 2] = 1.0
        return J


class HullChart(_Chart):
    """The ship hull's chart (hull/surface.py): s along the ship, g the girth."""

    def __init__(self, hull: Hull) -> None:
        self.hull = hull
        self.bounds = ((0.0, hull.length_m), (0.0, float(hull.girth_total_m)))
        br = hull.girth_breaks_m
        self._bilges = ((br[1], br[2]), (br[3], br[4]))

    def frame(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self.hull.frame(s, g)

    def point(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self.hull.point(s, g)

    def curvature(self, g: np.ndarray) -> np.ndarray:
        g = np.asarray(g, dtype=float)
        on = np.zeros(g.shape, dtype=bool)
        for lo, hi in self._bilges:
            on |= (g > lo) & (g < hi)
        return np.where(on, 1.0 / self.hull.bilge_radius_m, 0.0)

    def chart(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, g, _ = self.hull.chart(p)
        return s, g


class PlaneChart(_Chart):
    """The plane through the reference pose wT0 (4, 4): s, g along its body x, y."""

    @classmethod
    def through(cls, wTb: np.ndarray) -> PlaneChart:
        """The plane of a body pose: the world's x-y plane (at the body's z) when the body's z
        is the world's (a plate-frame recording: then s, g are the plate's x, y, where its
        objects.yaml lies), else the plane of the body's own x, y."""
        wTb = np.asarray(wTb, dtype=float)
        if abs(wTb[2, 2]) > 1.0 - 1e-9 and wTb[2, 2] > 0.0:
            ref = np.eye(4)
            ref[2, 3] = wTb[2, 3]
            return cls(ref)
        return cls(wTb)

    def __init__(self, wT0: np.ndarray) -> None:
        self.R0 = np.asarray(wT0, dtype=float)[:3, :3]
        self.t0 = np.asarray(wT0, dtype=float)[:3, 3]
        self.bounds = ((-np.inf, np.inf), (-np.inf, np.inf))

    def frame(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.R0, (*np.shape(s), 3, 3))

    def lift(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        c, s = np.cos(x[..., 2])[..., None], np.sin(x[..., 2])[..., None]
        e1, e2 = self.R0[:, 0], self.R0[:, 1]
        R = np.stack([c * e1 + s * e2, c * e2 - s * e1,
                      np.broadcast_to(self.R0[:, 2], c.shape[:-1] + (3,))], axis=-1)
        return R, self.t0 + x[..., :1] * e1 + x[..., 1:2] * e2

    def project(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        s, g = self.chart(t)
        d = R[..., :, 0] @ self.R0[:, :2]
        return np.stack([s, g, np.arctan2(d[..., 1], d[..., 0])], axis=-1)

    def point(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        s, g = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(g, dtype=float))
        return self.t0 + s[..., None] * self.R0[:, 0] + g[..., None] * self.R0[:, 1]

    def curvature(self, g: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(g))

    def chart(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        local = (np.asarray(p, dtype=float) - self.t0) @ self.R0
        return local[..., 0], local[..., 1]


def sonar_bearing_range(R: np.ndarray, t: np.ndarray, bTs: np.ndarray, p_w: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bearing (rad, left +, about sonar z) and slant range (m) of world points from bodies.

    R (..., 3, 3), t (..., 3): body poses; bTs (4, 4): the sonar in the body; p_w (..., 3).
    Returns z (..., 2) = (bearing, range), d z / d xi (..., 2, 6) for the body twist
    xi = (omega, v) (right perturbation), and d z / d p_w (..., 2, 3).
    """
    Rbs, tbs = bTs[:3, :3], bTs[:3, 3]
    p_b = np.einsum("...ji,...j->...i", R, p_w - t)
    p_s = (p_b - tbs) @ Rbs
    rho2 = np.maximum(p_s[..., 0] ** 2 + p_s[..., 1] ** 2, 1e-12)
    r = np.maximum(np.linalg.norm(p_s, axis=-1), 1e-9)
    z = np.stack([np.arctan2(p_s[..., 1], p_s[..., 0]), r], axis=-1)
    D = np.zeros((*p_s.shape[:-1], 2, 3))  # d (bearing, range) / d p_s
    D[..., 0, 0], D[..., 0, 1] = -p_s[..., 1] / rho2, p_s[..., 0] / rho2
    D[..., 1, :] = p_s / r[..., None]
    A = D @ Rbs.T  # d z / d p_b
    # p_b of the point after wTb Exp(xi): p_b + p_b x omega... = p_b + skew(p_b) omega - v
    H_xi = np.concatenate([A @ skew(p_b), -A], axis=-1)
    H_p = A @ np.swapaxes(R, -1, -2)
    return z, H_xi, H_p
