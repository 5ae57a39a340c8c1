"""Phase-correlation registration: sign convention, sub-pixel accuracy, thesis formulas,
rotation on polar fans, default vs thesis, covariance calibration."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from pydantic import ValidationError
from scipy import ndimage

from hullslam import HullSlamError
from hullslam.config import load_config
from hullslam.config.base import updated
from hullslam.config.frontend import psr_threshold
from hullslam.frontend.registration import PRESETS, correlator, register, register_sonar
from hullslam.frontend.registration import common as pc
from hullslam.frontend.registration import thesis as th
from hullslam.frontend.sonar_odometry import sonar_motion
from hullslam.geometry import se3
from hullslam.geometry.sonar import (
    SonarGeometry,
    cartesian_maps,
    sonar_up,
    surface_ranges,
    waterline_mask,
)
from hullslam.pipeline import FrontendConfig


def texture(rng: np.random.Generator, shape: tuple[int, int], sigma: float = 3.0,
            contrast: float = 0.8) -> np.ndarray:
    """Smooth log-normal random texture, mean about 1."""
    f = ndimage.gaussian_filter(rng.standard_normal(shape), sigma, mode="wrap")
    return np.exp(contrast * f / f.std())


def fourier_shift(img: np.ndarray, tx: float, ty: float) -> np.ndarray:
    """I2(row, col) = I1(row - ty, col - tx), circularly, exact for band-limited images."""
    return np.real(np.fft.ifft2(ndimage.fourier_shift(np.fft.fft2(img), (ty, tx))))


def speckle(rng: np.random.Generator, img: np.ndarray, looks: float = 1.0) -> np.ndarray:
    return img * rng.gamma(looks, 1.0 / looks, img.shape)


def fan_pair(rng: np.random.Generator, shape=(160, 320), shift_max=4.0, looks=1.0):
    """Cartesian-fan-like pair: content shifted, independent speckle, the same fixed fan."""
    geom = SonarGeometry(fov_deg=130.0, n_beams=64, n_range_bins=64)
    map_col, _, _ = cartesian_maps(geom, shape[1])
    fan = cv2.resize((map_col >= 0).astype(np.uint8), shape[::-1],
                     interpolation=cv2.INTER_NEAREST).astype(bool)
    tex = texture(rng, (shape[0] + 64, shape[1] + 64))
    tx, ty = rng.uniform(-shift_max, shift_max, 2)
    a = speckle(rng, tex, looks)[32:-32, 32:-32] * fan
    b = speckle(rng, fourier_shift(tex, tx, ty), looks)[32:-32, 32:-32] * fan
    return a, b, (tx, ty)


# --- sign convention and accuracy ----------------------------------------------------------


@pytest.mark.parametrize("preset", ["default", "thesis"])
@pytest.mark.parametrize("tx, ty", [(3, -2), (-5, 4), (0, 7)])
def test_integer_shift_sign_convention(preset, tx, ty):
    rng = np.random.default_rng(1)
    i1 = texture(rng, (128, 256))
    i2 = np.roll(i1, (ty, tx), axis=(0, 1))  # I2(row, col) = I1(row - ty, col - tx)
    r = register(i1, i2, polar=True, preset=preset)
    assert (round(r.tx_px), round(r.ty_px)) == (tx, ty)
    if preset == "default":
        assert abs(r.tx_px - tx) < 0.05 and abs(r.ty_px - ty) < 0.05


@pytest.mark.parametrize("tx, ty", [(0.3, -1.7), (2.45, 0.8), (-3.6, -0.25)])
def test_subpixel_shift_clean_and_speckled(tx, ty):
    rng = np.random.default_rng(2)
    tex = texture(rng, (192, 320))
    shifted = fourier_shift(tex, tx, ty)
    clean = register(tex.astype(np.float32), shifted.astype(np.float32), polar=True)
    assert abs(clean.tx_px - tx) < 0.05 and abs(clean.ty_px - ty) < 0.05
    noisy = register(speckle(rng, tex, 4.0), speckle(rng, shifted, 4.0), polar=True)
    assert abs(noisy.tx_px - tx) < 0.1 and abs(noisy.ty_px - ty) < 0.1
    assert noisy.psr < clean.psr
    assert noisy.cov.shape == (2, 2) and np.all(np.linalg.eigvalsh(noisy.cov) > 0)


def test_uint8_input_and_errors():
    rng = np.random.default_rng(3)
    tex = texture(rng, (96, 128))
    a = np.clip(tex * 60, 0, 255).astype(np.uint8)
    b = np.roll(a, 2, axis=1)
    assert abs(register(a, b, polar=True).tx_px - 2.0) < 0.1
    with pytest.raises(HullSlamError, match="default.*thesis|thesis.*default"):
        register(a, b, polar=True, preset="nope")
    with pytest.raises(HullSlamError, match="shape"):
        register(a, b[:, :-1], polar=True)
    assert set(PRESETS) == {"default", "thesis"}


def test_preset_variant_and_fixed_cutoff():
    """A preset object is used as given (parameter studies); a fixed cut-off replaces the
    flood fill's and is reported as fc."""
    rng = np.random.default_rng(4)
    tex = texture(rng, (128, 256))
    a, b = tex.astype(np.float32), np.roll(tex, (1, 3), axis=(0, 1)).astype(np.float32)
    thesis = PRESETS["thesis"]
    by_object = register(a, b, polar=True, preset=thesis)
    by_name = register(a, b, polar=True, preset="thesis")
    assert (by_object.tx_px, by_object.ty_px, by_object.fc) == (by_name.tx_px, by_name.ty_px,
                                                                by_name.fc)
    fixed = updated(thesis, polar=updated(thesis.polar, cutoff=0.1))
    r = register(a, b, polar=True, preset=fixed)
    assert r.fc == 0.1 and (round(r.tx_px), round(r.ty_px)) == (3, 1)
    assert register(a, b, polar=True, preset="thesis").fc != 0.1
    # Table 6-5 goes to S_med = 15 (OpenCV's float median stops at 5): the same median
    # above 5 (scipy) and the same result as OpenCV's where both apply.
    big = updated(thesis, polar=updated(thesis.polar, median_px=7))
    assert round(register(a, b, polar=True, preset=big).tx_px) == 3
    np.testing.assert_array_equal(th.median(a, 5), ndimage.median_filter(a, 5, mode="nearest"))
    with pytest.raises(ValidationError, match="odd"):
        updated(thesis.polar, median_px=4)


def test_preset_is_a_config_section(tmp_path):
    """The preset by its short name or as a section; a domain given in part keeps its own
    defaults; --set reaches every parameter; bad values name their path."""
    path = tmp_path / "frontend.yaml"
    path.write_text("sonar_odometry: {registration: thesis}\n")
    cfg = load_config(FrontendConfig, path).sonar_odometry
    assert cfg.registration == PRESETS["thesis"] and psr_threshold(cfg) == 40.0
    assert load_config(FrontendConfig).sonar_odometry.registration == PRESETS["default"]
    cfg = load_config(FrontendConfig, path, [
        "sonar_odometry.registration.polar.median_px=7",
        "sonar_odometry.registration.cartesian.cutoff=0.1"]).sonar_odometry
    assert cfg.registration.polar.median_px == 7
    assert cfg.registration.polar.flood_tolerance == 0.20  # polar's, not the Cartesian 0.24
    assert cfg.registration.cartesian.cutoff == 0.1
    cfg = load_config(FrontendConfig, None, [
        "sonar_odometry.registration.name=default",
        "sonar_odometry.registration.polar.peak_sigma_px=2.5"]).sonar_odometry
    assert cfg.registration.polar.peak_sigma_px == 2.5
    assert cfg.registration.polar.remove_fixed_pattern  # polar default kept
    assert cfg.registration.cartesian == PRESETS["default"].cartesian
    with pytest.raises(HullSlamError, match=r"registration\.name: must be one of"):
        load_config(FrontendConfig, None, ["sonar_odometry.registration=nope"])
    with pytest.raises(HullSlamError, match=r"registration\.polar\.median_px=4: must be odd"):
        load_config(FrontendConfig, path, ["sonar_odometry.registration.polar.median_px=4"])
    with pytest.raises(HullSlamError, match=r"registration\.cartesian\.peak_sigma_px"):
        load_config(FrontendConfig, None,
                    ["sonar_odometry.registration.cartesian.peak_sigma_px=-1"])


# --- thesis formulas on known answers ------------------------------------------------------


def test_ren_estimator_known_values():
    s = np.zeros((9, 11))
    s[4, 5] = 1.0
    s[4, 6], s[4, 4] = 0.5, 0.1  # D_x = 0.4 -> 0.4 / 1.4
    s[5, 5], s[3, 5] = 0.2, 0.6  # D_y = -0.4 -> -0.4 / 1.4
    row, col, peak = th.ren_subpixel_peak(s)
    assert peak == 1.0
    assert col == pytest.approx(5 + 0.4 / 1.4) and row == pytest.approx(4 - 0.4 / 1.4)
    # Symmetric neighbours: no sub-pixel offset; peak on the edge wraps around.
    e = np.zeros((8, 8))
    e[0, 3], e[7, 3], e[1, 3] = 1.0, 0.3, 0.3
    assert th.ren_subpixel_peak(e)[:2] == pytest.approx((0.0, 3.0))


def test_ren_estimator_on_sinc_peak():
    # Ideal phase-correlation peak (eq. 6-6) at a known sub-pixel position: Ren is exact at 0
    # and +-0.5 and biased in between, by less than 0.1 px for a pure sinc.
    for t in (0.0, 0.2, 0.5):
        x = np.arange(-8, 9)
        s = np.sinc(x[None, :] - t) * np.sinc(x[:, None] - 0.0)
        row, col, _ = th.ren_subpixel_peak(s)
        assert abs(col - 8 - t) < 0.1 and abs(row - 8) < 1e-12


def test_butterworth_values():
    assert th.butterworth(0.0, 0.2, 2) == pytest.approx(1.0)
    # Eq. 6-11 as written has no square root: H(fc) = 1/2 (not the 1/sqrt(2) of |H| for the
    # textbook Butterworth).
    assert th.butterworth(0.2, 0.2, 2) == pytest.approx(0.5)
    assert th.butterworth(0.4, 0.2, 2) == pytest.approx(1.0 / 17.0)
    r = th.centred_frequency_radius((8, 10))
    assert r[4, 5] == 0.0 and r[4, 0] == pytest.approx(0.5) and r[0, 5] == pytest.approx(0.5)


def test_flood_fill_cutoff_on_synthetic_phase_matrix():
    rng = np.random.default_rng(4)
    h, w = 128, 160
    r = th.centred_frequency_radius((h, w))
    # Constant phase inside radius 0.15, another constant outside: the gradient is a closed
    # ring at r = 0.15 that stops the fill. (Random phase outside can leak through its
    # low-gradient pixels, the thesis method's known weakness.)
    phase = np.where(r < 0.15, 0.0, np.pi / 2)
    fc = th.flood_fill_cutoff(np.exp(1j * phase), tolerance=0.24)
    assert 0.15 - 3.0 / h < fc < 0.15 + 1.0 / h
    # Nothing coherent: the region is (about) the seed only.
    assert th.flood_fill_cutoff(np.exp(1j * rng.uniform(-np.pi, np.pi, (h, w))), 0.05) < 0.06


def test_psr_single_spike():
    n = 50 * 40
    s = np.zeros((50, 40))
    s[10, 20] = 1.0
    # mean 1/N, std (ddof 1) 1/sqrt(N)
    assert pc.peak_to_sidelobe_ratio(s, 1.0) == pytest.approx((1 - 1 / n) * np.sqrt(n))


def test_gaussian_subpixel_exact_on_gaussian_peak():
    y, x = np.mgrid[0:21, 0:21]
    s = np.exp(-((x - 10.3) ** 2 + (y - 9.8) ** 2) / (2 * 1.5**2))
    d_row, d_col, hess = pc.gaussian_subpixel_peak(s, 10, 10)
    assert d_col == pytest.approx(0.3) and d_row == pytest.approx(-0.2)
    assert hess == pytest.approx(np.diag([-1 / 1.5**2] * 2))


def test_half_spectrum_dft_matches_irfft2():
    rng = np.random.default_rng(5)
    img = rng.standard_normal((12, 10))
    spec = np.fft.rfft2(img)
    vals = correlator.half_spectrum_dft(spec, img.shape, np.array([0.0, 3.0]), np.array([1.0, 7.0]))
    assert vals == pytest.approx(img[np.ix_([0, 3], [1, 7])])


# --- sonar rotation + translation ----------------------------------------------------------


def polar_view(tex: np.ndarray, geom: SonarGeometry, x: float, y: float, yaw: float,
               res: float) -> np.ndarray:
    """Polar image of a texture (centre = origin, x along columns, y up) from a sonar pose."""
    r = geom.ranges_m[:, None]
    b = geom.bearings_rad[None, :] + yaw
    cols = tex.shape[1] / 2 + (x + r * np.cos(b)) / res
    rows = tex.shape[0] / 2 - (y + r * np.sin(b)) / res
    return cv2.remap(tex.astype(np.float32), cols.astype(np.float32), rows.astype(np.float32),
                     cv2.INTER_CUBIC)


@pytest.mark.parametrize("preset", ["default", "thesis"])
def test_rotation_sign_and_value(preset):
    # A turn about the sonar origin: the robot centre is put there (mount 0), since `default`
    # measures rotation about the robot centre (test_turn_about_robot_centre covers that).
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0, mount_x_m=0.0)
    spacing = np.deg2rad(120.0) / 255
    rng = np.random.default_rng(6)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    dtheta = 3.3 * spacing  # CCW: content moves to higher columns
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    p2 = polar_view(tex, geom, 0.0, 0.0, dtheta, 0.01)
    res = register_sonar(p1, p2, geom, preset, width_px=512)
    assert res.rotation.tx_px > 0
    tol = 0.1 if preset == "default" else 0.3  # thesis: Butterworth pulls to whole beams
    assert res.dtheta_rad == pytest.approx(dtheta, abs=tol * spacing)
    assert abs(res.x_m) < 0.01 and abs(res.y_m) < 0.01
    assert res.cov.shape == (3, 3)


def test_sonar_translation_in_metres():
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0)
    rng = np.random.default_rng(7)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    # Forward only (sideways and combined motion: test_combined_*).
    p2 = polar_view(tex, geom, 0.06, 0.0, 0.0, 0.01)  # forward 6 cm
    res = register_sonar(p1, p2, geom, width_px=512)
    assert res.x_m == pytest.approx(0.06, abs=0.003)
    assert res.y_m == pytest.approx(0.0, abs=0.003)
    assert abs(res.dtheta_rad) < np.deg2rad(0.2)


def test_polar_image_finer_than_the_fan_is_decimated_first():
    # 1.95 cm bins against 1.77 cm fan pixels (default sonar, 1024 px): none; 0.59 cm
    # (native 768 x 1666): one; capped at the fan's working level.
    default = SonarGeometry()
    native = SonarGeometry(n_beams=768, n_range_bins=1666, range_min_m=0.0)
    res = cartesian_maps(default, 1024, True)[2]
    assert correlator.sonar_levels(default, res, 1) == 0
    assert correlator.sonar_levels(native, res, 1) == 1
    assert correlator.sonar_levels(native, res, 2) == 1
    assert correlator.sonar_levels(native, 4 * res, 2) == 2
    # Decimated first, a fine sonar still gives the motion (a turn about the sonar, the
    # robot centre put there as in test_rotation_sign_and_value; 0.39 cm bins, 1.69 cm fan pixels
    # at 512 px: two levels, capped at the default fan working level, one).
    geom = SonarGeometry(fov_deg=120.0, n_beams=768, n_range_bins=1024, range_min_m=1.0,
                         range_max_m=5.0, tilt_deg=0.0, height_m=0.0, mount_x_m=0.0)
    res = cartesian_maps(geom, 512, True)[2]
    assert correlator.sonar_levels(geom, res, 2) == 2
    assert correlator.sonar_levels(geom, res, 1) == 1
    spacing = np.deg2rad(120.0) / 767
    rng = np.random.default_rng(8)
    tex = texture(rng, (1200, 1200), sigma=4.0)
    dtheta, x, y = 6.0 * spacing, 0.05, 0.0
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    p2 = polar_view(tex, geom, x, y, dtheta, 0.01)
    r = register_sonar(p1, p2, geom, width_px=512)
    # Measured: 0.07 beams, 0.1 and 0.4 mm (0.10 beams without the decimation).
    assert r.dtheta_rad == pytest.approx(dtheta, abs=0.15 * spacing)
    assert r.x_m == pytest.approx(x, abs=0.001) and abs(r.y_m) < 0.0015


@pytest.mark.parametrize("ground", [True, False])
def test_forward_removed_polar_is_the_moved_mount_remap(ground):
    # The per-pair maps from cached rays equal the direct ones of the mount moved by the
    # translation (robot_polar_maps), in the cells used and in the image.
    from dataclasses import replace

    from hullslam.geometry import sonar_warps as sw

    geom = SonarGeometry()
    grid = sw.robot_polar_grid(geom, 1, ground)
    img = np.random.default_rng(4).random((256, 128)).astype(np.float32)
    for f, left in [(0.04, 0.001), (0.12, -0.02), (-0.03, 0.0)]:
        moved = replace(geom, mount_x_m=geom.mount_x_m + f, mount_y_m=geom.mount_y_m + left)
        map_col, map_row = sw.robot_polar_maps(moved, 1, grid.rho_m, grid.phi_rad, ground)
        direct = cv2.remap(img, map_col, map_row, cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT)
        image, inside = sw.forward_removed_polar(img, geom, 1, ground, f, left)
        assert np.array_equal(inside, map_col >= 0)
        assert np.abs(image - direct).max() < 1e-4  # measured 2-3e-5


def test_forward_motion_does_not_read_as_rotation_on_one_sided_content():
    # Driving forward moves content at bearing phi about the robot centre by d sin(phi) / rho
    # in bearing: with texture on the left only, the polar column shift reads as a right
    # turn. The default preset takes the forward motion out of frame 2's polar image first.
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0, tilt_deg=0.0, height_m=0.0)  # plate = slant fan
    spacing = np.deg2rad(120.0) / 255
    rng = np.random.default_rng(21)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    world_y = (700 - np.arange(1400))[:, None] * 0.01  # polar_view: row 700 at y = 0
    tex = np.where(world_y > 0.0, tex, 1.0)  # plain plate on the right
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    p2 = polar_view(tex, geom, 0.05, 0.0, 0.0, 0.01)  # 5 cm straight ahead
    before = register_sonar(p1, p2, geom, updated(PRESETS["default"], forward_warp=False),
                            width_px=512)
    res = register_sonar(p1, p2, geom, width_px=512)
    # Measured: -0.46 beams without, -0.08 with (the rest: the coarse forward estimate is
    # itself pulled 7 mm short by the coarse rotation's bias here).
    assert before.dtheta_rad < -0.3 * spacing
    assert abs(res.dtheta_rad) < 0.15 * spacing
    assert res.x_m == pytest.approx(0.05, abs=0.003)
    assert abs(res.y_m) < 0.005 < abs(before.y_m)


# --- default vs thesis, covariance calibration ---------------------------------------------


def test_default_beats_thesis_on_speckled_fans():
    rng = np.random.default_rng(8)
    err = {"default": [], "thesis": []}
    for _ in range(6):
        a, b, (tx, ty) = fan_pair(rng)
        for preset in err:
            r = register(a, b, polar=False, preset=preset)
            err[preset].append(np.hypot(r.tx_px - tx, r.ty_px - ty))
    assert np.mean(err["default"]) < 0.5 * np.mean(err["thesis"])
    assert np.mean(err["default"]) < 0.15


def test_covariance_calibration():
    rng = np.random.default_rng(9)
    z = []
    for _ in range(30):
        a, b, (tx, ty) = fan_pair(rng)
        r = register(a, b, polar=False)
        e = np.array([r.tx_px - tx, r.ty_px - ty])
        z.append(e @ np.linalg.solve(r.cov, e) / 2.0)  # per-axis normalised variance
    assert 0.5 <= np.mean(z) <= 2.0


def test_turn_about_robot_centre_is_a_column_shift():
    # The sonar sits mount_x_m ahead of the robot's centre: a turn on the spot moves it
    # sideways too. On the robot-centred polar grid (App. C-1-3) that is a pure column shift.
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0)
    spacing = np.deg2rad(120.0) / 255
    rng = np.random.default_rng(12)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    dtheta = 3.0 * spacing
    m = np.array([geom.mount_x_m, 0.0])
    rot = np.array([[np.cos(dtheta), -np.sin(dtheta)], [np.sin(dtheta), np.cos(dtheta)]])
    x, y = rot @ m - m  # sonar 2 in sonar 1
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    p2 = polar_view(tex, geom, x, y, dtheta, 0.01)
    res = register_sonar(p1, p2, geom, width_px=512, refine=False)
    thesis = register_sonar(p1, p2, geom, "thesis", width_px=512)
    assert res.dtheta_rad == pytest.approx(dtheta, abs=0.1 * spacing)
    assert abs(res.rotation.ty_px) < 0.1  # no range shift on the grid
    assert abs(thesis.dtheta_rad - dtheta) > 0.3 * spacing  # sonar-centred: biased
    assert res.x_m == pytest.approx(x, abs=0.003) and res.y_m == pytest.approx(y, abs=0.003)
    # Either preset on either centre: the robot-centred grid removes the lever-arm bias
    # (measured: 0.04 beams for thesis on it, 0.89 beams for default on the sonar's).
    thesis_robot = register_sonar(p1, p2, geom, "thesis", width_px=512, centre="robot")
    default_sonar = register_sonar(p1, p2, geom, width_px=512, refine=False, centre="sonar")
    assert abs(thesis_robot.dtheta_rad - dtheta) < 0.15 * spacing
    assert abs(default_sonar.dtheta_rad - dtheta) > 0.5 * spacing
    with pytest.raises(HullSlamError, match="rotation centre"):
        register_sonar(p1, p2, geom, width_px=512, centre="bow")


def test_combined_rotation_lateral_forward_planar():
    # A sideways move shifts bearings like a turn; the rigid refinement separates the two.
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0)
    spacing = np.deg2rad(120.0) / 255
    rng = np.random.default_rng(10)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    dtheta, x, y = 2.0 * spacing, 0.03, 0.04  # sonar frame 2 in frame 1
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01)
    p2 = polar_view(tex, geom, x, y, dtheta, 0.01)
    plain = register_sonar(p1, p2, geom, width_px=512, refine=False)
    res = register_sonar(p1, p2, geom, width_px=512, refine=True)
    assert res.refined
    assert res.dtheta_rad == pytest.approx(dtheta, abs=0.1 * spacing)
    assert abs(plain.dtheta_rad - dtheta) > 3 * abs(res.dtheta_rad - dtheta)
    assert res.x_m == pytest.approx(x, abs=0.003) and res.y_m == pytest.approx(y, abs=0.003)


def test_combined_motion_on_rendered_hull_frames():
    from hullslam.config.schema import ScenarioConfig
    from hullslam.sim.appearance import Appearance
    from hullslam.sim.objects import build_objects
    from hullslam.sim.sonar import SonarRenderer

    cfg = ScenarioConfig()
    hull = cfg.hull.build()
    objs = build_objects(cfg.world, hull)
    app = Appearance(cfg.world, hull, objs, rng=np.random.default_rng(0))
    ren = SonarRenderer(cfg.sonar, hull, objs, app, rng=np.random.default_rng(1))
    geom = cfg.sonar.geometry()
    mount = np.array([geom.mount_x_m, geom.mount_y_m])
    # Robot on the flat port side heading +s (+g is left): forward 4 cm, left 3 cm, 0.8 deg.
    dx, dy, dtheta = 0.04, 0.03, np.deg2rad(0.8)
    f1 = ren.render(100.0, 6.0, 0.0, 0.0, np.random.default_rng(2)).image
    f2 = ren.render(100.0 + dx, 6.0 + dy, dtheta, 0.1, np.random.default_rng(3)).image
    x_s, y_s = sonar_motion(se3.planar(dx, dy, dtheta), mount)[:2, 3]  # sonar 2 in sonar 1
    res = register_sonar(f1, f2, geom)
    thesis = register_sonar(f1, f2, geom, "thesis")
    # Measured (current renderer): default 0.37 deg / 3.1 cm, nearly all of it along the
    # weakly observable "sideways vs turn about a point ~5 m ahead" mode (0.31 deg / 2.7 cm
    # with the earlier polar sigma 3 and no forward warp), thesis 0.8 deg / 3 cm.
    assert abs(res.dtheta_rad - dtheta) < np.deg2rad(0.45)
    assert abs(res.dtheta_rad - dtheta) < abs(thesis.dtheta_rad - dtheta)
    assert np.hypot(res.x_m - x_s, res.y_m - y_s) < 0.035


@pytest.mark.parametrize("preset", ["default", "thesis"])
def test_peak_ratio_flags_repetitive_scenes(preset):
    rng = np.random.default_rng(11)
    tex = texture(rng, (128, 256))
    tile = np.tile(texture(rng, (32, 32), sigma=2.0, contrast=1.5), (4, 8))  # period 32 px
    # With independent speckle only the tile's harmonics stay coherent: the surface repeats
    # every 32 px (damped by the window's overlap), well above a random scene's sidelobes.
    pairs = [(speckle(rng, x, 4.0), speckle(rng, np.roll(x, (2, 3), axis=(0, 1)), 4.0))
             for x in (tex, tile)]
    plain, periodic = (register(a, b, polar=True, preset=preset) for a, b in pairs)
    assert 0.0 <= plain.peak_ratio < 0.5 * periodic.peak_ratio


# --- waterline: bins that see the water surface --------------------------------------------


def test_surface_ranges_on_a_vertical_side():
    # Up is the sonar's left (body y): a beam of bearing b climbs sin(b) per metre at zero
    # elevation, whatever the tilt (a rotation about y), and beams to the right never climb.
    geom = SonarGeometry(fov_deg=120.0, n_beams=121, tilt_deg=10.0)
    up = sonar_up(geom, np.array([0.0, 2.0, 0.0]))
    np.testing.assert_allclose(up, [0.0, 1.0, 0.0], atol=1e-12)
    r = surface_ranges(geom, up, 6.5, np.deg2rad(20.0))
    b = geom.bearings_rad
    np.testing.assert_allclose(r[b > 0], 6.5 / np.sin(b[b > 0]))
    assert np.all(np.isinf(r[b <= 0]))


def test_surface_ranges_looking_along_the_surface():
    # Surface straight above a level sonar (body z up, no tilt): the top of the elevation
    # beam reaches it first, at depth / sin(e) on every beam. Tilted down by t, the beam of
    # bearing b climbs cos(t) sin(e) - sin(t) cos(b) cos(e): the centre beam the slowest.
    level = SonarGeometry(fov_deg=90.0, n_beams=31, tilt_deg=0.0)
    e = np.deg2rad(15.0)
    r = surface_ranges(level, sonar_up(level, np.array([0.0, 0.0, 1.0])), 2.0, e)
    np.testing.assert_allclose(r, 2.0 / np.sin(e))
    tilted = SonarGeometry(fov_deg=90.0, n_beams=31, tilt_deg=10.0)
    r = surface_ranges(tilted, sonar_up(tilted, np.array([0.0, 0.0, 1.0])), 2.0, e)
    t, b = np.deg2rad(10.0), tilted.bearings_rad
    np.testing.assert_allclose(r, 2.0 / (np.cos(t) * np.sin(e) - np.sin(t) * np.cos(b)
                                         * np.cos(e)))
    assert r[15] == pytest.approx(2.0 / np.sin(e - t)) and r[15] == r.max()
    with pytest.raises(HullSlamError, match="up_body"):
        sonar_up(level, np.zeros(3))


def test_waterline_mask_starts_at_the_margin():
    geom = SonarGeometry(fov_deg=130.0, n_beams=64, n_range_bins=128, tilt_deg=0.0)
    mask = waterline_mask(geom, np.array([0.0, 1.0, 0.0]), 6.5, 0.5, np.deg2rad(20.0))
    start = 6.0 / np.sin(geom.bearings_rad)
    expected = np.where(geom.bearings_rad > 0, geom.ranges_m[:, None] < start[None, :], True)
    np.testing.assert_array_equal(mask, expected)
    assert 0 < (~mask).sum() < mask.size // 4  # far left corner only


@pytest.mark.parametrize("preset", ["default", "thesis"])
def test_mask_removes_sonar_fixed_glare(preset):
    # Bright content fixed to the sonar beyond the surface range (like the surface return,
    # thesis Fig. 7-5) pulls the shift towards zero; masked, the hull's motion is recovered.
    geom = SonarGeometry(fov_deg=120.0, n_beams=256, n_range_bins=256, range_min_m=1.0,
                         range_max_m=6.0)
    rng = np.random.default_rng(7)
    tex = texture(rng, (1400, 1400), sigma=4.0)
    mask = waterline_mask(geom, np.array([0.0, 1.0, 0.0]), 2.5, 0.0, np.deg2rad(20.0))
    glare = 20.0 * texture(rng, geom.shape, sigma=2.0, contrast=1.5) * ~mask
    p1 = polar_view(tex, geom, 0.0, 0.0, 0.0, 0.01) + glare
    p2 = polar_view(tex, geom, 0.06, 0.0, 0.0, 0.01) + glare  # forward 6 cm
    plain = register_sonar(p1, p2, geom, preset, width_px=512)
    masked = register_sonar(p1, p2, geom, preset, width_px=512, mask=mask)
    # Measured: plain x 3.0 cm (default) and 0.0 cm (thesis); masked 5.97 / 5.91 cm.
    assert plain.x_m < 0.045
    assert masked.x_m == pytest.approx(0.06, abs=0.002)
    assert abs(masked.y_m) < 0.008 and abs(masked.dtheta_rad) < np.deg2rad(0.2)
    with pytest.raises(HullSlamError, match="mask has shape"):
        register_sonar(p1, p2, geom, preset, width_px=512, mask=mask[:-1])
    with pytest.raises(HullSlamError, match="every bin is masked"):
        register_sonar(p1, p2, geom, preset, width_px=512, mask=np.zeros_like(mask))


def test_distance_to_invalid_is_exact():
    """The taper windows' and masks' distances are exact Euclidean distances (sqrt of an
    integer), the same in every process: OpenCV's last bit varied with its buffers' layout."""
    rng = np.random.default_rng(5)
    mask = (ndimage.gaussian_filter(rng.standard_normal((90, 140)), 4) > -0.1).astype(np.uint8)
    d = pc.distance_to_invalid(mask)
    assert d.dtype == np.float32
    np.testing.assert_array_equal(d, ndimage.distance_transform_edt(mask).astype(np.float32))



def test_column_of_bearing_uniform_and_listed():
    """The uniform linear map and the listed-bearings interpolation agree: beam centres give
    their column, half a spacing gives the half column, outside the fan gives NaN."""
    uniform = SonarGeometry(fov_deg=130.0, n_beams=256)
    listed = SonarGeometry(fov_deg=130.0, n_beams=256,
                           bearings_deg=tuple(np.rad2deg(uniform.bearings_rad)))
    spacing = np.deg2rad(130.0) / 255
    b = np.r_[uniform.bearings_rad, uniform.bearings_rad[:-1] - spacing / 2,
              np.deg2rad([65.01, -65.01, 90.0])]
    expected = np.r_[np.arange(256), np.arange(255) + 0.5, [np.nan] * 3]
    for g in (uniform, listed):
        np.testing.assert_allclose(g.column_of_bearing(b), expected, atol=1e-9)
