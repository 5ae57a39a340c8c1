"""Sonar renderer: geometry conventions, beam, shadows, curvature, defects, cleaning, truth."""

from __future__ import annotations

import numpy as np
import pytest

from hullslam.config.schema import SonarConfig, WorldConfig
from hullslam.hull.surface import Hull
from hullslam.sim.appearance import Appearance
from hullslam.sim.objects import build_objects
from hullslam.sim.sonar import SonarRenderer

HULL = Hull()
# Plain side plate: no weld in view of a robot at (100, 5) heading +s, no bilge keel.
PLAIN = dict(butt_spacing_m=50.0, butt_offset_m=25.0, seam_spacing_m=20.0, bilge_keel=False,
             fouling={"contrast": 0.0})
QUIET = dict(speckle_looks=100.0, insonification_contrast=0.0, beam_stripe_contrast=0.0,
             noise_floor=0.0, waterline={"enabled": False}, gain=1.0)


def make(objects=(), sonar=None, path=None, seed=0, **world):
    cfg = WorldConfig(**{**PLAIN, **world, "objects": list(objects)})
    objs = build_objects(cfg, HULL)
    app = Appearance(cfg, HULL, objs, path=path, rng=np.random.default_rng(seed))
    son = SonarConfig(**{**QUIET, **(sonar or {})})
    return SonarRenderer(son, HULL, objs, app, rng=np.random.default_rng(seed + 1))


def anode(s, g, size=0.1, height=0.05, id_="a1"):
    return {"id": id_, "type": "anode", "s_m": s, "g_m": g, "length_m": size, "width_m": size,
            "height_m": height}


def render(ren, s, g, yaw=0.0, t=0.0, seed=5):
    fr = ren.render(s, g, yaw, t, np.random.default_rng(seed))
    return fr.image.astype(float), fr.visible_ids


def sonar_pose(ren, s, g, yaw):
    """Ship-frame rotation and position of the sonar, by hand from the mount description."""
    sRb, st = HULL.pose(s, g, yaw)
    t = np.deg2rad(ren.sonar.tilt_deg)
    bRs = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    mount = np.array([ren.sonar.mount_x_m, ren.sonar.mount_y_m, ren.sonar.height_m])
    return sRb @ bRs, st + sRb @ mount


def expected_bin(ren, p_ship, s, g, yaw):
    """(row, column) where a ship-frame point should appear, by hand."""
    sRs, ts = sonar_pose(ren, s, g, yaw)
    p = sRs.T @ (p_ship - ts)
    geo = ren.sonar.geometry()
    r, th = np.linalg.norm(p), np.arctan2(p[1], p[0])
    return (r - geo.range_min_m) / geo.range_resolution_m, float(geo.column_of_bearing(th))


def peak(diff):
    """Row and column of the strongest difference, smoothed over 3 x 3 bins."""
    from scipy.ndimage import uniform_filter
    sm = uniform_filter(diff, 3)
    return np.unravel_index(np.argmax(sm), sm.shape)


def test_left_object_low_column_and_range_by_hand():
    s0, g0, mx = 100.0, 5.0, 1.141
    base = make()
    ref, _ = render(base, s0, g0)
    rows = []
    for dx in (3.0, 6.0):
        ren = make([anode(s0 + mx + dx, g0 + 1.5)])  # +g is left when heading +s on port
        img, vis = render(ren, s0, g0)
        assert "a1" in vis
        row, col = peak(img - ref)
        # The front face (towards the sonar) at half height is the strongest return.
        front = HULL.point(s0 + mx + dx - 0.04, g0 + 1.5) + np.array([0.0, 0.025, 0.0])
        r_exp, c_exp = expected_bin(ren, front, s0, g0, 0.0)
        assert col < ren.nb / 2 - 10  # left of the robot = low column index
        assert abs(col - c_exp) <= 2
        assert abs(row - r_exp) <= 2
        rows.append(row)
    assert rows[1] > rows[0] + 100  # farther -> higher rows


def test_right_object_high_column():
    s0, g0 = 100.0, 5.0
    img, _ = render(make([anode(s0 + 4.0, g0 - 1.5)]), s0, g0)
    ref, _ = render(make(), s0, g0)
    _, col = peak(img - ref)
    assert col > 128 + 10


@pytest.mark.parametrize("looks", [1.0, 4.0])
def test_speckle_statistics_match_looks(looks):
    ren = make(sonar={"speckle_looks": looks, "gain": 4.0})
    img, _ = render(ren, 60.0, 30.0)  # flat bottom, nothing in view
    block = img[150:400, 100:156]
    x = block / block.mean(axis=1, keepdims=True)  # remove the slow range dependence
    ratio = x.mean() ** 2 / x.var()
    assert ratio == pytest.approx(looks, rel=0.15)


@pytest.mark.parametrize("persistence", [0.0, 0.7, 1.0])
def test_speckle_persistence_is_the_frame_to_frame_correlation(persistence):
    ren = make(sonar={"speckle_looks": 1.0, "gain": 4.0, "speckle_persistence": persistence})
    a, _ = render(ren, 60.0, 30.0, seed=1)
    b, _ = render(ren, 60.0, 30.0, seed=2)  # same place, another frame
    block = (slice(150, 400), slice(100, 156))
    x = a[block] / a[block].mean(axis=1, keepdims=True)  # remove the slow range dependence
    y = b[block] / b[block].mean(axis=1, keepdims=True)
    assert np.corrcoef(x.ravel(), y.ravel())[0, 1] == pytest.approx(persistence, abs=0.06)
    assert x.mean() ** 2 / x.var() == pytest.approx(1.0, rel=0.15)  # still 1 look


def test_persistent_speckle_moves_with_the_hull():
    # Driving 10 range bins straight ahead on the flat bottom: the hull-fixed speckle reappears
    # 10 rows nearer in the centre beams.
    ren = make(sonar={"speckle_looks": 1.0, "gain": 4.0, "speckle_persistence": 1.0})
    dr = ren.sonar.geometry().range_resolution_m
    a, _ = render(ren, 60.0, 30.0, seed=1)
    b, _ = render(ren, 60.0 + 10 * dr, 30.0, seed=2)
    rows, cols = slice(250, 400), slice(124, 132)
    moved = np.corrcoef(a[rows, cols].ravel(), b[250 - 10:400 - 10, cols].ravel())[0, 1]
    still = np.corrcoef(a[rows, cols].ravel(), b[rows, cols].ravel())[0, 1]
    assert moved > 0.5 and abs(still) < 0.2


def test_anode_casts_shadow():
    s0, g0 = 100.0, 5.0
    ren = make([anode(s0 + 1.141 + 3.0, g0, size=0.4, height=0.1)])
    img, _ = render(ren, s0, g0)
    r_back, c = expected_bin(ren, HULL.point(s0 + 1.141 + 3.2, g0), s0, g0, 0.0)
    rows = slice(int(r_back) + 5, int(r_back) + 25)
    c = int(round(c))
    behind = img[rows, c - 2:c + 3].mean()
    beside = np.concatenate([img[rows, c - 25:c - 15], img[rows, c + 15:c + 25]], axis=1).mean()
    assert behind < 0.3 * beside


def test_near_range_dark_before_beam_reaches_hull():
    img, _ = render(make(), 100.0, 5.0)
    geo = make().sonar.geometry()
    r = geo.ranges_m
    near = img[r < 0.45].mean()
    mid = img[(r > 1.2) & (r < 2.5)].mean()
    assert near < 0.05 * mid


def test_flat_plate_far_range_lit_by_upper_beam_edge_only():
    """Intensity falls off at far range (grazing, upper beam edge) but stays above zero."""
    img, _ = render(make(), 60.0, 30.0)
    r = make().sonar.geometry().ranges_m
    mid = img[(r > 1.2) & (r < 2.5)].mean()
    far = img[r > 9.0].mean()
    assert 0.02 * mid < far < 0.5 * mid


def butt_diff(s0, g0, ahead=3.0):
    """Image of a weld butt ``ahead`` m in front of the sonar foot, minus the image without."""
    ren = make(butt_offset_m=s0 + 1.141 + ahead, sonar={"gain": 0.5})
    ref = make(butt_offset_m=s0 + 20.0, sonar={"gain": 0.5})
    img, vis = render(ren, s0, g0)
    img0, _ = render(ref, s0, g0)
    return ren, img - img0, vis


def test_bilge_returns_at_exact_ranges():
    """A weld butt seen from the bilge lies on the curved section: rows follow 3-D ranges."""
    s0, g0 = 100.0, 10.0 + np.pi / 2  # middle of the port bilge, heading +s
    ren, diff, vis = butt_diff(s0, g0)
    assert any(v.startswith("butt_") for v in vis)
    s_b = s0 + 1.141 + 3.0
    g = np.linspace(g0 - 6, g0 + 6, 4001)
    sRs, ts = sonar_pose(ren, s0, g0, 0.0)
    p = (HULL.point(s_b, g) - ts) @ sRs
    r_exp = np.linalg.norm(p, axis=1)
    geo = ren.sonar.geometry()
    col_exp = geo.column_of_bearing(np.arctan2(p[:, 1], p[:, 0]))
    lit = [c for c in range(ren.nb) if diff[:, c].max() > 0.2 * diff.max()]
    for c in lit[::4]:
        k = np.nanargmin(np.abs(col_exp - c))
        row_exp = (r_exp[k] - geo.range_min_m) / geo.range_resolution_m
        assert abs(int(np.argmax(diff[:, c])) - row_exp) <= 2
    # The bilge curves away: the butt is seen over fewer beams than on the flat bottom.
    _, diff_flat, _ = butt_diff(s0, 30.0)
    lit_flat = [c for c in range(ren.nb) if diff_flat[:, c].max() > 0.2 * diff_flat.max()]
    assert 12 <= len(lit) < 0.7 * len(lit_flat)


def test_waterline_shallow_not_deep_and_moves_with_time():
    wl = {"enabled": True, "strength": 1.0}
    on = make(sonar={"waterline": wl, "speckle_looks": 1.0, "gain": 0.35})
    off = make(sonar={"speckle_looks": 1.0, "gain": 0.35})
    shallow_on, _ = render(on, 100.0, 4.0)
    shallow_off, _ = render(off, 100.0, 4.0)
    right = slice(170, 256)  # right = up (towards the waterline) when heading +s on port
    assert shallow_on[:, right].mean() > 1.3 * shallow_off[:, right].mean()
    deep_on, _ = render(on, 100.0, 9.6)
    deep_off, _ = render(off, 100.0, 9.6)
    np.testing.assert_array_equal(deep_on, deep_off)
    later, _ = render(on, 100.0, 4.0, t=1.0)
    d = np.abs(later - shallow_on)
    assert d[:, right].mean() > 5 * d[:, :60].mean()
    assert d[:, right].mean() > 0


def test_cleaned_area_darker_after_robot_passed():
    t = np.linspace(0.0, 400.0, 401)
    path = (t, 50.0 + 0.125 * t, np.full_like(t, 5.0))  # along s at g = 5, s 50 -> 100
    ren = make(path=path)
    before, _ = render(ren, 60.0, 5.0, t=0.0)
    after, _ = render(ren, 60.0, 5.0, t=1000.0)
    rows = slice(100, 400)
    centre = slice(118, 139)  # the cleaned strip straight ahead
    assert after[rows, centre].mean() < 0.75 * before[rows, centre].mean()
    side = slice(20, 60)
    assert after[rows, side].mean() == pytest.approx(before[rows, side].mean(), rel=0.05)


def test_visible_ids_front_vs_behind():
    s0, g0 = 100.0, 5.0
    ren = make([anode(s0 + 5.0, g0, id_="front"), anode(s0 - 4.0, g0, id_="behind")])
    _, vis = render(ren, s0, g0)
    assert "front" in vis and "behind" not in vis
    _, vis = render(ren, s0, g0, yaw=np.pi)
    assert "behind" in vis and "front" not in vis


def test_grating_openings_and_hole_return_nothing():
    s0, g0 = 100.0, 5.0
    hole = {"id": "h1", "type": "hole", "s_m": s0 + 4.0, "g_m": g0, "length_m": 0.6,
            "width_m": 0.6}
    img, vis = render(make([hole]), s0, g0)
    ref, _ = render(make(), s0, g0)
    r, c = expected_bin(make(), HULL.point(s0 + 4.0, g0), s0, g0, 0.0)
    r, c = int(r), int(round(c))
    assert "h1" in vis
    assert img[r - 3:r + 3, c - 1:c + 2].mean() < 0.05 * ref[r - 3:r + 3, c - 1:c + 2].mean()


def test_determinism_same_seed():
    objs = [anode(104.0, 5.0)]
    a, va = render(make(objs, sonar={"speckle_looks": 1.0}), 100.0, 5.0, seed=3)
    b, vb = render(make(objs, sonar={"speckle_looks": 1.0}), 100.0, 5.0, seed=3)
    c, _ = render(make(objs, sonar={"speckle_looks": 1.0}), 100.0, 5.0, seed=4)
    np.testing.assert_array_equal(a, b)
    assert va == vb
    assert not np.array_equal(a, c)


def test_image_contract_and_native_size():
    ren = make(sonar={"n_beams": 768, "n_range_bins": 1666, "range_min_m": 0.0,
                      "bit_depth": 8})
    fr = ren.render(100.0, 5.0, 0.0, 0.0, np.random.default_rng(0))
    assert fr.image.shape == (1666, 768) and fr.image.dtype == np.uint8
    assert fr.image.max() > 0


RESOLUTION_CELL = {"speckle_model": "resolution_cell"}


def speckle(ren, s, g, seed=0):
    """The renderer's speckle alone at a robot pose heading +s (no image formation)."""
    return ren._speckle(s, g, 1.0, 0.0, np.random.default_rng(seed))


def range_lag(a, b, rows=slice(150, 400), cols=slice(100, 156)):
    """Sub-bin lag (rows) of b against a along range: the equiangular (V-shaped) fit through
    the correlation peak and its neighbours."""
    x, y = np.log(a), np.log(b)
    c = [np.corrcoef(x[rows, cols].ravel(),
                     y[rows.start - k:rows.stop - k, cols].ravel())[0, 1] for k in (-1, 0, 1, 2)]
    k = int(np.argmax(c[1:3])) + 1
    return k - 1 + (c[k + 1] - c[k - 1]) / (2 * (c[k] - min(c[k - 1], c[k + 1])))


def test_hull_fixed_speckle_translates_by_sub_bin_motion():
    # 0.3 range bin straight ahead on the flat bottom: the hull-fixed speckle of the centre
    # beams moves 0.3 rows nearer. The "cells" model (one Gamma value per hull cell of one
    # bin, looked up at the bin centre) keeps 70 % of the bins and moves 30 % by a whole bin:
    # lag 0.23 at 0.3 bin, the lock that biases the sonar odometry's scale.
    lags = {}
    for model in ("resolution_cell", "cells"):
        ren = make(sonar={"speckle_model": model, "speckle_looks": 1.0,
                          "speckle_persistence": 1.0})
        dr = ren.sonar.geometry().range_resolution_m
        a = speckle(ren, 60.0, 30.0)
        lags[model] = [range_lag(a, speckle(ren, 60.0 + f * dr, 30.0))
                       for f in (0.3, 0.7, 1.0, 1.3)]
    assert lags["resolution_cell"] == pytest.approx([0.3, 0.7, 1.0, 1.3], abs=0.04)
    assert abs(lags["cells"][0] - 0.3) > 0.05


def test_speckle_is_gamma_of_looks_with_unit_mean_at_every_range():
    for looks, keep in ((1.0, 0.7), (1.0, 1.0), (4.0, 0.5), (2.0, 0.0)):
        ren = make(sonar={**RESOLUTION_CELL, "speckle_looks": looks, "speckle_persistence": keep})
        x = np.stack([speckle(ren, 60.0 + 0.37 * k, 30.0, seed=k) for k in range(6)])
        x = x[:, 20:, 10:-10]  # rows beyond where the beams meet the hull
        assert x.mean() == pytest.approx(1.0, abs=0.03)
        assert x.var() == pytest.approx(1.0 / looks, rel=0.08)
        bands = x.reshape(6, 4, -1, x.shape[2]).mean(axis=(0, 2, 3))  # four range bands
        assert bands == pytest.approx(1.0, abs=0.06)


def test_neighbouring_beams_are_correlated_like_the_beam_overlap():
    # Intensity correlation of a Gaussian beam pattern (amplitude sigma = sqrt 2 x the
    # intensity's) at one beam spacing: exp(-d^2 / (2 sigma^2)); the default 256 beams over
    # 130 deg, 1 deg beams: 0.70.
    sig = np.sqrt(2.0) * 1.0 / 2.3548
    d = 130.0 / 255
    expect = np.exp(-(d * d) / (2 * sig * sig))
    ren = make(sonar={**RESOLUTION_CELL, "speckle_looks": 1.0, "speckle_persistence": 0.0})
    x = speckle(ren, 60.0, 30.0)[50:, 20:-20]
    assert np.corrcoef(x[:, :-1].ravel(), x[:, 1:].ravel())[0, 1] == pytest.approx(expect,
                                                                                  abs=0.03)
    assert np.corrcoef(x[:, :-3].ravel(), x[:, 3:].ravel())[0, 1] < 0.1
    fixed = make(sonar={**RESOLUTION_CELL, "speckle_looks": 1.0, "speckle_persistence": 1.0})
    y = speckle(fixed, 60.0, 30.0)[250:, 20:-20]  # far range: beams wider than the field
    assert np.corrcoef(y[:, :-1].ravel(), y[:, 1:].ravel())[0, 1] == pytest.approx(expect,
                                                                                  abs=0.1)


def test_speckle_is_seeded():
    a = make(sonar={**RESOLUTION_CELL, "speckle_looks": 1.0})
    b = make(sonar={**RESOLUTION_CELL, "speckle_looks": 1.0})
    other = make(sonar={**RESOLUTION_CELL, "speckle_looks": 1.0}, seed=7)
    np.testing.assert_array_equal(speckle(a, 60.0, 30.0, 3), speckle(b, 60.0, 30.0, 3))
    assert not np.array_equal(speckle(a, 60.0, 30.0, 3), speckle(a, 60.0, 30.0, 4))
    assert not np.array_equal(speckle(a, 60.0, 30.0, 3), speckle(other, 60.0, 30.0, 3))
