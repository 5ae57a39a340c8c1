"""Cramér-Rao bound of the translation between two speckled sonar frames (the benchmark's pairs).

The benchmark's fan pairs (``bench_registration.make_pair``) come from polar images
y_k(i) = T_k(i) n_k(i): T_k the noise-free polar image of the scene seen from pose k, n_k
independent Gamma(L, 1/L) speckle per polar bin, then resampled onto the Cartesian fan. The fan
is a function of the polar bins, so no estimator working on it can beat the bound of the bins.

For one bin, the Fisher information about log T is L (the location information of the log of
a Gamma(L) variate; log + least squares would get 1 / trigamma(L) = 0.61 L at L = 1). The
scene is unknown: each bin of frame 2 sees a scene point that frame 1 saw too, its log
intensity s is a nuisance, and eliminating it halves the information (u1 = s + e1,
u2 = s + g.t + e2 with Fisher L on each: J_tt - J_ts J_ss^-1 J_st = L / 2 per bin). So

    J = L / 2 * sum_i g_i g_i',   g_i = d log T_2(i) / d(tx, ty)   (fan px),

and cov >= J^-1 for any unbiased estimator of (tx, ty). "Known scene" (the scene given to
the estimator, J = L sum g g') is the floor below that. The gradients are numerical (central
differences of the noise-free polar image over a +-0.25 px pose change); bins within 3 % of
the fan edge are left out (their partner may be outside the other frame). The bound's mean
error norm, comparable with the benchmark's "mean err px", is E|e| for e ~ N(0, J^-1) (Monte
Carlo, 200000 draws). A fixed known glare adds nothing (y - G = T n): the `hard` case's bound
is its `low contrast` one.

    OMP_NUM_THREADS=1 python benchmarks/registration/bound.py [--pairs 20] [--seed 1] [--native]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_registration import CASES, scene_texture, sonar_polar  # noqa: E402

from hullslam.geometry.sonar import SonarGeometry, cartesian_maps  # noqa: E402

STEP_PX = 0.25  # central-difference step of the pose, fan px
EDGE_FRACTION = 0.03  # bins this close to the fan's edges (share of bins / beams) left out


def information(geometry: SonarGeometry, width_px: int, looks: float, contrast: float,
                rng: np.random.Generator) -> np.ndarray:
    """Fisher information (2, 2) about the content motion (tx, ty) in fan px, unknown scene,
    for one benchmark pair (texture and start pose drawn as ``make_pair`` draws them)."""
    _, _, res = cartesian_maps(geometry, width_px)
    tex_res = res / 2.0
    tex = scene_texture(rng, int(2.6 * geometry.range_max_m / tex_res), contrast)
    rng.uniform(-6.0, 6.0, size=2)  # the pair's shift: same draws as make_pair
    x0, y0 = -geometry.range_max_m / 2, 0.0

    def log_t(dx_px: float, dy_px: float) -> np.ndarray:
        # Content motion (tx, ty) px = the sonar moving left by tx res and forward by ty res.
        return np.log(sonar_polar(tex, tex_res, geometry, (x0 + dy_px * res, y0 + dx_px * res,
                                                           0.0)))

    g_tx = (log_t(STEP_PX, 0.0) - log_t(-STEP_PX, 0.0)) / (2 * STEP_PX)
    g_ty = (log_t(0.0, STEP_PX) - log_t(0.0, -STEP_PX)) / (2 * STEP_PX)
    n_r, n_b = geometry.shape
    er, eb = int(np.ceil(EDGE_FRACTION * n_r)), int(np.ceil(EDGE_FRACTION * n_b))
    g = np.stack([g_tx[er:n_r - er, eb:n_b - eb].ravel(), g_ty[er:n_r - er, eb:n_b - eb].ravel()])
    if np.isfinite(looks):  # make_pair's speckle draws, so the next pair is the benchmark's
        for _ in range(2):
            rng.gamma(looks, 1.0 / looks, geometry.shape)
    return 0.5 * looks * (g @ g.T)


def mean_norm(cov: np.ndarray, rng: np.random.Generator, n: int = 200_000) -> float:
    """E|e| for e ~ N(0, cov) (2-D)."""
    e = rng.multivariate_normal(np.zeros(2), cov, size=n)
    return float(np.mean(np.hypot(e[:, 0], e[:, 1])))


def rows(geometry: SonarGeometry, width_px: int, n_pairs: int, seed: int) -> list[str]:
    out = []
    shape = cartesian_maps(geometry, width_px)[0].shape
    for case in CASES:
        rng = np.random.default_rng(seed)
        covs = [np.linalg.inv(information(geometry, width_px, case.looks, case.contrast, rng))
                for _ in range(n_pairs)]
        mrng = np.random.default_rng(0)
        norms = [mean_norm(c, mrng) for c in covs]
        known = [mean_norm(c / 2.0, mrng) for c in covs]
        sd = np.sqrt(np.mean([np.diag(c) for c in covs], axis=0))
        out.append(f"| {shape[0]}x{shape[1]} | {case.name} | {np.mean(norms):.4f} | "
                   f"{sd[0]:.4f}, {sd[1]:.4f} | {np.mean(known):.4f} | {n_pairs} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--native", action="store_true", help="also 768 beams x 1666 bins")
    args = ap.parse_args()
    lines = ["| fan (HxW) | case | bound: mean err px | bound: sd tx, ty px | known scene: "
             "mean err px | pairs |", "|---|---|---|---|---|---|"]
    geom = SonarGeometry(fov_deg=130.0, n_beams=256, n_range_bins=512, range_max_m=10.0)
    lines += rows(geom, 1024, args.pairs, args.seed)
    if args.native:
        native = SonarGeometry(fov_deg=130.0, n_beams=768, n_range_bins=1666, range_max_m=10.0)
        lines += rows(native, 2048, max(args.pairs // 4, 5), args.seed)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
