"""What a registration returns, and the input checks both pipelines share."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from hullslam import HullSlamError


@dataclass(frozen=True)
class Registration:
    """Translation between two images of the same shape (see the package's sign convention)."""

    tx_px: float  # content motion along columns (right +), px (beams for polar images)
    ty_px: float  # content motion along rows (down +), px (range bins for polar images)
    psr: float  # peak-to-sidelobe ratio of the correlation surface (eq. 6-17)
    fc: float | None  # Butterworth cut-off used (cycles/px), None when no Butterworth filter
    cov: np.ndarray  # (2, 2) covariance of (tx_px, ty_px), px^2
    time_ms: float  # wall time of the registration
    # Second-highest maximum of the correlation surface outside the main lobe over the main
    # peak, in [0, 1] (NaN if not computed): near 1 means an ambiguous (repetitive) pair.
    peak_ratio: float = float("nan")


@dataclass(frozen=True)
class SonarRegistration:
    """Rigid motion of the sonar between two polar frames (frame 2 expressed in frame 1).

    dtheta_rad is the rotation of the sonar from frame 1 to frame 2, counter-clockwise
    positive (about the sonar z, left turn +). Scene content then moves towards higher polar
    column indices (lower bearings): a point at bearing b in frame 1 is at b - dtheta in
    frame 2. (x_m, y_m) is the origin of sonar frame 2 in sonar frame 1 (x forward, y left),
    from the translation between frame 1's Cartesian fan and frame 2's fan rotated back by
    dtheta about the sonar origin.
    """

    dtheta_rad: float
    x_m: float
    y_m: float
    cov: np.ndarray  # (3, 3) covariance of (x_m, y_m, dtheta_rad), m^2 / m rad / rad^2
    # Polar registration: tx in columns, ty in range rows of the polar grid used (thesis:
    # the sonar's beams and bins; default: the grid about the robot's centre of rotation,
    # same size as the sonar image, see ``geometry.sonar_warps.robot_polar_grid``; with
    # ``forward_warp`` frame 2's image has the forward motion taken out, so ty is only what
    # is left of it).
    rotation: Registration
    translation: Registration  # Cartesian fan registration, px of the fan image
    resolution_m: float  # metres per Cartesian fan pixel
    time_ms: float
    # True when the rigid (rotation + translation) ECC refinement was used (``default``);
    # rotation / translation then hold the phase-correlation start, translation's shift
    # replaced by the refined one.
    refined: bool = False


def sonar_registration(rot: Registration, trans: Registration, dtheta_rad: float,
                       dtheta_per_column_rad: float, resolution_m: float, refined: bool,
                       t0: float) -> SonarRegistration:
    """The sonar motion from a rotation (polar) and a translation (fan) registration.

    Content moving down (rows +) means the sonar moved forward (x +); content moving right
    (columns +, towards -y) means it moved left (y +). Rotation and translation come from
    separate correlations; their correlation is ignored. t0: ``time.perf_counter()`` at the
    start.
    """
    res = resolution_m
    x_m, y_m = trans.ty_px * res, trans.tx_px * res
    cov = np.zeros((3, 3))
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    cov[:2, :2] = swap @ trans.cov @ swap.T * res**2
    cov[2, 2] = rot.cov[0, 0] * dtheta_per_column_rad**2
    return SonarRegistration(dtheta_rad=dtheta_rad, x_m=x_m, y_m=y_m, cov=cov, rotation=rot,
                             translation=trans, resolution_m=res,
                             time_ms=(time.perf_counter() - t0) * 1e3, refined=refined)


def as_pair(img1: np.ndarray, img2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two 2-D images of one shape as contiguous float32; HullSlamError otherwise."""
    a = np.asarray(img1)
    b = np.asarray(img2)
    if a.ndim != 2 or b.ndim != 2:
        raise HullSlamError(f"registration needs 2-D images, got shapes {a.shape} and {b.shape}")
    if a.shape != b.shape:
        raise HullSlamError(f"registration needs images of one shape, got {a.shape} and {b.shape}")
    return (np.ascontiguousarray(a, dtype=np.float32), np.ascontiguousarray(b, dtype=np.float32))


def with_time(r: Registration, t0: float) -> Registration:
    return replace(r, time_ms=(time.perf_counter() - t0) * 1e3)
