"""Accuracy and speed of sonar image registration methods on simulated fan pairs.

Speckled, sonar-like Cartesian fan pairs with known sub-pixel shifts: a smooth log-normal
scene texture with a few weld-line-like bright bands is sampled in the polar domain for two
sonar poses (pure translation), multiplied by independent gamma speckle per frame, optionally
given a fixed near-range glare, and resampled onto the Cartesian fan with
``hullslam.geometry.sonar.polar_to_cartesian``. The true content motion in fan pixels is
(tx, ty) = (dy / res, dx / res) for a sonar motion (dx forward, dy left).

Compared: skimage.registration.phase_cross_correlation (upsample 1, 10, 100),
cv2.phaseCorrelate (with and without cv2.createHanningWindow), hullslam ``thesis`` and
``default``. One core.

``--sonar``: rotation + translation (``register_sonar``) on frames of the real renderer
(``hullslam.sim.sonar``, default scenario config: hull, world, sonar with speckle looks 1 and
persistence 0.7), robot on the flat port side, random small motions (forward 0..6 cm,
sideways +-4 cm, yaw +-1.2 deg) between two frames. At g = 6 m the water surface is in view
(the renderer's waterline reflections); "default, waterline mask" masks the bins that can
see it (``geometry.sonar.waterline_mask``, as sonar odometry does from depth and IMU).

Usage (from the repository root):
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
        python benchmarks/registration/bench_registration.py [--pairs 40] \
        [--native] [--calibrate] [--sonar]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from skimage.registration import phase_cross_correlation  # noqa: E402

from hullslam.config.base import updated  # noqa: E402
from hullslam.frontend.registration import PRESETS, register, register_sonar  # noqa: E402
from hullslam.frontend.sonar_odometry import sonar_motion  # noqa: E402
from hullslam.geometry import se3  # noqa: E402
from hullslam.geometry.sonar import (  # noqa: E402
    SonarGeometry,
    cartesian_maps,
    polar_to_cartesian,
    waterline_mask,
)

cv2.setNumThreads(1)


@dataclass(frozen=True)
class Case:
    name: str
    contrast: float  # std of the log scene texture
    looks: float  # gamma speckle shape (1 = fully developed speckle); inf = no speckle
    glare: float  # near-range glare amplitude relative to the mean scene intensity


CASES = (
    Case("speckle", contrast=0.8, looks=1.0, glare=0.0),
    Case("low contrast", contrast=0.3, looks=1.0, glare=0.0),
    Case("hard: low contrast + glare", contrast=0.3, looks=1.0, glare=4.0),
)


def scene_texture(rng: np.random.Generator, size_px: int, contrast: float) -> np.ndarray:
    """Log-normal smooth random texture (size_px, size_px), mean about 1, with bright bands."""
    field = np.zeros((size_px, size_px), np.float32)
    for sigma, amp in ((2.0, 0.5), (6.0, 1.0), (20.0, 1.0)):
        f = cv2.GaussianBlur(rng.standard_normal((size_px, size_px)).astype(np.float32),
                             (0, 0), sigma)
        field += amp * f / f.std()
    field *= contrast / field.std()
    yy = np.arange(size_px, dtype=np.float32)[:, None]
    for _ in range(3):  # weld-line-like bright bands at random angles
        ang = rng.uniform(0, np.pi)
        off = rng.uniform(0.2, 0.8) * size_px
        xx = np.arange(size_px, dtype=np.float32)[None, :]
        d = xx * np.cos(ang) + yy * np.sin(ang) - off
        field += 2.0 * contrast * np.exp(-0.5 * (d / 3.0) ** 2)
    return np.exp(field - field.mean())


def sonar_polar(texture: np.ndarray, tex_res_m: float, geometry: SonarGeometry,
                pose: tuple[float, float, float], oversample: int = 4) -> np.ndarray:
    """Noise-free polar image of the texture seen from pose (x, y, yaw) in the texture frame.

    Each polar cell integrates the scene over its beam width and range bin (Gaussian beam of
    std 0.5 beam spacing, box range bin), sampled ``oversample`` times per cell and axis, so
    that the sonar, like a real one, does not alias scene detail finer than its cells. The
    texture's centre pixel is the world origin; texture x is along columns, y along -rows.
    """
    n_r, n_b = geometry.shape
    sub = (np.arange(oversample) + 0.5) / oversample - 0.5  # cell fractions in [-0.5, 0.5)
    r = (geometry.ranges_m[:, None] + geometry.range_resolution_m * sub[None, :]).reshape(-1, 1)
    spacing = float(np.mean(-np.diff(geometry.bearings_rad)))
    beam_sub = np.linspace(-1.0, 1.0, 2 * oversample + 1)  # +-1 spacing
    b = (geometry.bearings_rad[:, None] + spacing * beam_sub[None, :]).reshape(1, -1)
    x0, y0, yaw = pose
    xw = x0 + r * np.cos(b + yaw)
    yw = y0 + r * np.sin(b + yaw)
    c = texture.shape[1] / 2 + xw / tex_res_m
    rr = texture.shape[0] / 2 - yw / tex_res_m
    fine = cv2.remap(texture, c.astype(np.float32), rr.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)
    beam = np.exp(-0.5 * (beam_sub / 0.5) ** 2)
    beam /= beam.sum()
    fine = fine.reshape(n_r, oversample, n_b, beam_sub.size)
    return np.einsum("iajk,k->ij", fine, beam.astype(np.float32)) / oversample


def make_pair(rng: np.random.Generator, geometry: SonarGeometry, width_px: int, case: Case,
              max_shift_px: float = 6.0) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """One Cartesian fan pair and its true content motion (tx, ty) in fan pixels."""
    _, _, res = cartesian_maps(geometry, width_px)
    tex_res = res / 2.0  # texture finer than the fan so the fan sees the sonar's blur
    size = int(2.6 * geometry.range_max_m / tex_res)
    tex = scene_texture(rng, size, case.contrast)
    tx, ty = rng.uniform(-max_shift_px, max_shift_px, size=2)
    start = (-geometry.range_max_m / 2, 0.0, 0.0)
    # Sonar moves forward by ty * res and left by tx * res.
    end = (start[0] + ty * res, start[1] + tx * res, 0.0)
    glare = case.glare * np.exp(-(geometry.ranges_m - geometry.range_min_m) / 0.4)[:, None]
    fans = []
    for pose in (start, end):
        polar = sonar_polar(tex, tex_res, geometry, pose)
        if np.isfinite(case.looks):
            polar = polar * rng.gamma(case.looks, 1.0 / case.looks, polar.shape)
        polar = polar + glare.astype(np.float32)
        fans.append(polar_to_cartesian(polar.astype(np.float32), geometry, width_px)[0])
    return fans[0], fans[1], (float(tx), float(ty))


def methods() -> dict[str, Callable[[np.ndarray, np.ndarray], tuple[float, float]]]:
    """Name -> function(img1, img2) returning the content motion (tx, ty) in px."""
    hann: dict[tuple[int, int], np.ndarray] = {}

    def skimage_pcc(up: int):
        def f(a, b):
            shift, _, _ = phase_cross_correlation(b, a, upsample_factor=up)  # (row, col)
            return float(-shift[1]), float(-shift[0])
        return f

    def cv2_pc(window: bool):
        def f(a, b):
            win = None
            if window:
                if a.shape not in hann:
                    hann[a.shape] = cv2.createHanningWindow(a.shape[::-1], cv2.CV_32F)
                win = hann[a.shape]
            (dx, dy), _ = cv2.phaseCorrelate(a, b, win)
            return float(dx), float(dy)
        return f

    def ours(preset: str):
        def f(a, b):
            r = register(a, b, polar=False, preset=preset)
            return r.tx_px, r.ty_px
        return f

    return {
        "skimage pcc, upsample 1": skimage_pcc(1),
        "skimage pcc, upsample 10": skimage_pcc(10),
        "skimage pcc, upsample 100": skimage_pcc(100),
        "cv2.phaseCorrelate": cv2_pc(False),
        "cv2.phaseCorrelate + Hanning": cv2_pc(True),
        "hullslam thesis": ours("thesis"),
        "hullslam default": ours("default"),
    }


def run(geometry: SonarGeometry, width_px: int, n_pairs: int, seed: int,
        only: set[str] | None = None) -> list[str]:
    """Markdown table rows for every case and method."""
    rows = []
    meths = {k: v for k, v in methods().items() if only is None or k in only}
    for case in CASES:
        rng = np.random.default_rng(seed)
        pairs = [make_pair(rng, geometry, width_px, case) for _ in range(n_pairs)]
        shape = pairs[0][0].shape
        for name, f in meths.items():
            errs, times = [], []
            for a, b, truth in pairs:
                t0 = time.perf_counter()
                est = f(a, b)
                times.append(time.perf_counter() - t0)
                errs.append(np.hypot(est[0] - truth[0], est[1] - truth[1]))
            errs_a = np.asarray(errs)
            ok = errs_a <= 1.0
            mean_ok = float(errs_a[ok].mean()) if ok.any() else float("nan")
            rows.append(f"| {shape[0]}x{shape[1]} | {case.name} | {name} | "
                        f"{errs_a.mean():.3f} | {mean_ok:.3f} | {100 * (1 - ok.mean()):.0f} % | "
                        f"{1e3 * np.median(times):.1f} |")
    return rows


def calibrate(geometry: SonarGeometry, width_px: int, n_pairs: int, seed: int) -> list[str]:
    """Variance of covariance-normalised errors (should be 1 per axis) per case and preset."""
    out = []
    for case in CASES:
        rng = np.random.default_rng(seed + 1)
        for preset in ("default", "thesis"):
            z = []
            for _ in range(n_pairs):
                a, b, (tx, ty) = make_pair(rng, geometry, width_px, case)
                r = register(a, b, polar=False, preset=preset)
                e = np.array([r.tx_px - tx, r.ty_px - ty])
                if np.hypot(*e) > 1.0:
                    continue
                z.append(float(e @ np.linalg.solve(r.cov, e)) / 2.0)
            out.append(f"| {case.name} | {preset} | {np.mean(z):.2f} | {len(z)} |")
    return out


def sonar_run(n_pairs: int, seed: int, poses: tuple[tuple[float, float], ...] = ((100.0, 6.0),
              (150.0, 12.0))) -> list[str]:
    """Markdown rows: register_sonar errors on rendered frame pairs per start pose and method."""
    from hullslam.config.schema import ScenarioConfig
    from hullslam.sim.appearance import Appearance
    from hullslam.sim.objects import build_objects
    from hullslam.sim.sonar import SonarRenderer

    cfg = ScenarioConfig()
    hull = cfg.hull.build()
    objs = build_objects(cfg.world, hull)
    app = Appearance(cfg.world, hull, objs, rng=np.random.default_rng(seed))
    ren = SonarRenderer(cfg.sonar, hull, objs, app, rng=np.random.default_rng(seed + 1))
    geom = cfg.sonar.geometry()
    mount = np.array([geom.mount_x_m, geom.mount_y_m])
    default = PRESETS["default"]
    # The two changes of issue 3's heading-drift fix, each undone, and both (`default` before).
    sigma3 = updated(default, polar=updated(default.polar, peak_sigma_px=3.0))
    variants = {"thesis": dict(preset="thesis"), "default, no refine": dict(refine=False),
                "default": dict(),
                "default, no forward warp": dict(preset=updated(default, forward_warp=False)),
                "default, polar sigma 3": dict(preset=sigma3),
                "default, neither (before issue 3's fix)":
                dict(preset=updated(sigma3, forward_warp=False))}
    rows = []
    rng = np.random.default_rng(seed)
    for s0, g0 in poses:
        pairs = []
        for _ in range(n_pairs):
            dx, dy = rng.uniform(0.0, 0.06), rng.uniform(-0.04, 0.04)
            dth = np.deg2rad(rng.uniform(-1.2, 1.2))
            f1 = ren.render(s0, g0, 0.0, 0.0, rng).image
            f2 = ren.render(s0 + dx, g0 + dy, dth, 0.1, rng).image
            truth = np.r_[sonar_motion(se3.planar(dx, dy, dth), mount)[:2, 3], dth]
            pairs.append((f1, f2, truth))
        # Heading +s on the port flat side: up is the body's -y, the depth is g.
        mask = waterline_mask(geom, np.array([0.0, -1.0, 0.0]), g0, 0.5,
                              np.deg2rad(geom.elevation_width_deg))
        for name, kw in (variants | {"default, waterline mask": dict(mask=mask)}).items():
            e_th, e_t, z_th, z_t, times = [], [], [], [], []
            for f1, f2, truth in pairs:
                t0 = time.perf_counter()
                r = register_sonar(f1, f2, geom, **kw)
                times.append(time.perf_counter() - t0)
                e = np.array([r.x_m, r.y_m, r.dtheta_rad]) - truth
                e_th.append(abs(e[2]))
                e_t.append(np.hypot(e[0], e[1]))
                z_th.append(e[2] ** 2 / r.cov[2, 2])
                z_t.append(float(e[:2] @ np.linalg.solve(r.cov[:2, :2], e[:2])) / 2.0)
            rows.append(f"| s {s0:.0f}, g {g0:.0f} | {name} | {np.rad2deg(np.mean(e_th)):.3f} | "
                        f"{np.rad2deg(np.max(e_th)):.3f} | {100 * np.mean(e_t):.2f} | "
                        f"{100 * np.max(e_t):.2f} | {np.mean(z_th):.2g} | {np.mean(z_t):.2g} | "
                        f"{1e3 * np.median(times):.1f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--native", action="store_true", help="also Cartesian 1024 x 2048")
    ap.add_argument("--calibrate", action="store_true", help="covariance calibration table")
    ap.add_argument("--sonar", action="store_true", help="register_sonar on rendered frames")
    ap.add_argument("--no-fans", action="store_true", help="skip the fan-pair tables")
    args = ap.parse_args()
    header = ["| fan (HxW) | case | method | mean err px | mean err px (ok) | failures > 1 px "
              "| median ms |", "|---|---|---|---|---|---|---|"]
    geom = SonarGeometry(fov_deg=130.0, n_beams=256, n_range_bins=512, range_max_m=10.0)
    if not args.no_fans:
        lines = header + run(geom, 1024, args.pairs, args.seed)
        if args.native:
            native = SonarGeometry(fov_deg=130.0, n_beams=768, n_range_bins=1666,
                                   range_max_m=10.0)
            lines += run(native, 2048, max(args.pairs // 4, 5), args.seed)
        print("\n".join(lines))
    if args.calibrate:
        print("\n| case | preset | mean(e' inv(cov) e / 2) | pairs |\n|---|---|---|---|")
        print("\n".join(calibrate(geom, 1024, args.pairs, args.seed)))
    if args.sonar:
        print("\n| start pose | method | mean rot err deg | max rot err deg | mean trans err cm "
              "| max trans err cm | mean z rot | mean z trans / 2 | median ms |\n"
              "|---|---|---|---|---|---|---|---|---|")
        print("\n".join(sonar_run(args.pairs, args.seed)))


if __name__ == "__main__":
    main()
