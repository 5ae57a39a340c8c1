"""A back-end's estimate against the truth or a reference: landmark maps (landmarks.csv),
NEES of its pose covariances, data-association precision and recall (numpy only).

``landmarks.csv`` (run folder): one row per landmark, ``id, x, y, z`` in m in the world frame
of the estimate and the upper triangle of its 3 x 3 covariance in m^2 (``cov_xx, cov_xy,
cov_xz, cov_yy, cov_yz, cov_zz``; empty when the back-end gives none).

NEES (normalised estimation error squared) of a pose: e^T P^-1 e for the error e of the
estimate in its own body frame, e = Log(est^-1 truth) (GTSAM's tangent convention, as the
marginal covariance P), restricted to the planar components (x, y, yaw) by default, which a
crawler's three degrees of freedom span. A consistent estimator's NEES is chi-square with
3 degrees of freedom: mean 3, 95 % of the values below 7.81; a mean of 3 s means the
covariance is s times too small (over-confident).
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from hullslam import HullSlamError
from hullslam.geometry.se3 import PLANAR, inverse
from hullslam.types import Metric

LANDMARK_COLUMNS = ("id", "x", "y", "z", "cov_xx", "cov_xy", "cov_xz", "cov_yy", "cov_yz",
                    "cov_zz")
UPPER = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]


def write_landmarks_csv(path: Path | str, landmarks: dict[str, np.ndarray],
                        covariances: dict[str, np.ndarray] | None = None) -> None:
    """Write ``landmarks.csv`` (format in the module docstring), rows sorted by id."""
    covariances = covariances or {}
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(LANDMARK_COLUMNS)
        for lid in sorted(landmarks):
            p = np.asarray(landmarks[lid], dtype=float).reshape(3)
            cov = covariances.get(lid)
            cells = ([""] * 6 if cov is None else
                     [f"{float(np.asarray(cov)[i, j]):.9g}" for i, j in UPPER])
            out.writerow([lid, *(f"{v:.9g}" for v in p), *cells])


def read_landmarks_csv(path: Path | str
                       ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Landmarks id -> (3,) and the covariances id -> (3, 3) that the file gives.

    Raises:
        HullSlamError: naming the file and the row (missing columns, unparsable numbers).
    """
    landmarks, covariances = {}, {}
    with open(path, newline="", encoding="utf-8") as f:
        rows = csv.reader(f)
        header = next(rows, None)
        if header is None or tuple(header) != LANDMARK_COLUMNS:
            raise HullSlamError(f"{path}: expected the header {','.join(LANDMARK_COLUMNS)}")
        for row_no, row in enumerate(rows, start=2):
            try:
                if len(row) != len(LANDMARK_COLUMNS):
                    raise ValueError(f"{len(row)} fields, expected {len(LANDMARK_COLUMNS)}")
                landmarks[row[0]] = np.array([float(v) for v in row[1:4]])
                if any(row[4:]):
                    cov = np.zeros((3, 3))
                    for (i, j), v in zip(UPPER, row[4:], strict=True):
                        cov[i, j] = cov[j, i] = float(v)
                    covariances[row[0]] = cov
            except ValueError as exc:
                raise HullSlamError(f"{path}: row {row_no}: {exc}") from None
    return landmarks, covariances


def landmark_errors(estimate: dict[str, np.ndarray], reference: dict[str, np.ndarray],
                    dims: int = 3) -> dict[str, Metric]:
    """RMSE and worst distance (m) of the estimate's landmarks to the reference's of the same
    id, over the first ``dims`` coordinates, and how many of the reference's it has."""
    common = sorted(set(estimate) & set(reference))
    d = np.array([np.linalg.norm(np.asarray(estimate[i])[:dims] - np.asarray(reference[i])[:dims])
                  for i in common])
    return {"landmark_rmse_m": Metric(float(np.sqrt(np.mean(d ** 2))) if d.size else None, "m"),
            "landmark_max_m": Metric(float(d.max()) if d.size else None, "m"),
            "n_landmarks_matched": Metric(len(common), "")}


def pose_nees(est_wTb: np.ndarray, true_wTb: np.ndarray, covariances: np.ndarray,
              components: Sequence[int] = PLANAR) -> np.ndarray:
    """NEES (K,) of estimates (K, 4, 4) with marginal covariances (K, 6, 6) (rotation first,
    body frame) against the truth (K, 4, 4), over the tangent ``components``.

    The error is the rotation vector and the translation of est^-1 truth (first order in the
    error, as the covariance is).
    """
    E = inverse(np.asarray(est_wTb, dtype=float)) @ np.asarray(true_wTb, dtype=float)
    R = E[:, :3, :3]
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                     R[:, 1, 0] - R[:, 0, 1]], axis=1)
    scale = np.where(angle > 1e-12, angle / np.maximum(2.0 * np.sin(angle), 1e-300), 0.5)
    err = np.concatenate([axis * scale[:, None], E[:, :3, 3]], axis=1)[:, list(components)]
    P = np.asarray(covariances, dtype=float)[:, list(components)][:, :, list(components)]
    return np.einsum("ki,kij,kj->k", err, np.linalg.inv(P), err)


def nees_metrics(nees: np.ndarray, dof: int = 3, prefix: str = "nees") -> dict[str, Metric]:
    """Mean NEES, its ratio to the consistent value ``dof``, and the share of keyframes within
    the chi-square 95 % bound (95 % when consistent)."""
    nees = np.asarray(nees, dtype=float)
    bound = float(chi2.ppf(0.95, dof))
    return {f"{prefix}_mean": Metric(float(nees.mean()), ""),
            f"{prefix}_mean_over_dof": Metric(float(nees.mean() / dof), ""),
            f"{prefix}_within_95_pct": Metric(float(100.0 * np.mean(nees <= bound)), "%")}


def association_scores(true_ids: Sequence[str], assigned: Sequence[object]
                       ) -> dict[str, Metric]:
    """Pairwise precision and recall of a data association: of the observation pairs the
    estimate gives one landmark, the share that truly are one (precision); of the pairs that
    truly are one, the share the estimate gives one (recall). ``assigned`` labels (any
    hashable; None: the observation was not associated, which pairs with nothing)."""
    if len(true_ids) != len(assigned):
        raise HullSlamError(f"association: {len(true_ids)} true ids but {len(assigned)} "
                            "assignments")
    kept = [(t, a) for t, a in zip(true_ids, assigned, strict=True) if a is not None]

    def pairs(counts: Counter) -> int:
        return sum(v * (v - 1) // 2 for v in counts.values())

    together = pairs(Counter(kept))
    estimated = pairs(Counter(a for _, a in kept))
    truth = pairs(Counter(true_ids))
    return {"association_precision": Metric(together / estimated if estimated else None, ""),
            "association_recall": Metric(together / truth if truth else None, ""),
            "n_observations": Metric(len(true_ids), ""),
            "n_landmarks_true": Metric(len(set(true_ids)), ""),
            "n_landmarks_est": Metric(len({a for _, a in kept}), "")}
