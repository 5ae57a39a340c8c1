"""The parameter-study script's own logic (experiments/thesis_reproduction/parameter_study.py):
pair sampling, the study settings, aggregation of cached results, RESULTS.md section update."""

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hullslam import HullSlamError

SCRIPT = Path(__file__).parents[1] / "experiments" / "thesis_reproduction" / "parameter_study.py"


@pytest.fixture(scope="module")
def ps():
    spec = importlib.util.spec_from_file_location("parameter_study", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["parameter_study"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules["parameter_study"]


def test_pairs_cover_the_mission_one_per_stratum(ps):
    k1 = ps.sample_pairs(1000, 10, 6, np.random.default_rng(3))
    assert len(k1) == 10
    assert np.all(np.diff(k1) > 0)
    assert k1.min() >= 0 and k1.max() + 6 <= 999
    # One first frame in each tenth of 0 .. 993.
    edges = np.linspace(0, 994, 11)
    assert np.all((k1 >= np.floor(edges[:-1])) & (k1 < np.ceil(edges[1:])))
    again = ps.sample_pairs(1000, 10, 6, np.random.default_rng(3))
    assert np.array_equal(k1, again)
    assert not np.array_equal(k1, ps.sample_pairs(1000, 10, 6, np.random.default_rng(4)))


def test_as_many_pairs_as_frames_allow(ps):
    k1 = ps.sample_pairs(8, 5, 3, np.random.default_rng(0))
    assert k1.tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(HullSlamError, match="6 pairs"):
        ps.sample_pairs(8, 6, 3, np.random.default_rng(0))


def test_settings_vary_one_parameter_and_share_the_baseline(ps):
    base = ps.TABLE_67
    flood = ps.study_variants("flood")
    off = [v for v in flood if math.isinf(v.value)]
    # "No Butterworth" fixes the cut-off at infinity (H = 1), not the tolerance.
    assert [v.domain for v in off] == ["cartesian", "polar"]
    assert math.isinf(off[0].setting.cartesian.cutoff)
    assert off[0].setting.cartesian.flood_tolerance == base.cartesian.flood_tolerance
    assert off[0].setting.polar == base.polar
    median = {v.setting.key for v in ps.study_variants("median")}
    mask = {v.setting.key for v in ps.study_variants("mask")}
    baseline = ps.Setting(3, base.cartesian, base.polar).key
    assert baseline in median and baseline in mask  # computed once, used by both
    keys = [v.setting.key for v in flood]
    # Only Table 6-7 itself (T_flood 0.24 Cartesian, 0.20 polar) appears twice.
    assert keys.count(baseline) == 2 and len(set(keys)) == len(keys) - 1
    with pytest.raises(HullSlamError, match="unknown study"):
        ps.study_variants("speckle")


def _raw(err_x_mm, err_y_mm, yaw_deg, psr_t, step_mm=40.0):
    n = len(err_x_mm)
    return {"k1": list(range(n)), "psr_t": psr_t, "psr_r": [50.0] * n, "fc_t": [0.2] * n,
            "fc_r": [0.1] * n, "err_x_m": [e / 1e3 for e in err_x_mm],
            "err_y_m": [e / 1e3 for e in err_y_mm],
            "err_yaw_rad": np.deg2rad(yaw_deg).tolist(), "step_m": [step_mm / 1e3] * n,
            "resolution_m": 0.0177, "beam_rad": np.deg2rad(0.5)}


def test_summaries_and_best_setting(ps):
    variants = ps.study_variants("mask")[:2]
    raws = {1: [_raw([3, 0], [4, 1], [0.1, -0.3], [100.0, 60.0]),
                _raw([1, 1], [0, 0], [0.0, 0.0], [40.0, 40.0])],
            2: [_raw([30, 0], [0, 0], [0.0, 0.6], [90.0, 70.0]),
                _raw([2, 0], [0, 2], [0.0, 0.0], [20.0, 30.0])]}
    result = ps.aggregate(variants, raws)
    s = result.per_dataset[1][0]
    assert s.t_err_mm == pytest.approx(3.0)  # (5 + 1) / 2
    assert s.t_med_mm == pytest.approx(3.0)
    assert s.r_err_deg == pytest.approx(0.2)
    assert s.psr == pytest.approx(80.0)
    assert s.t_err_pct == pytest.approx(100 * 6 / 80)
    assert s.x_bias_pct == pytest.approx(100 * 3 / 80)
    assert s.fail == 0
    pooled = result.pooled[0]
    # Dataset 2, first setting: one translation error over a pixel, one yaw over a beam.
    assert (pooled.n, pooled.fail) == (4, 2)
    assert pooled.t_err_mm == pytest.approx((5 + 1 + 30 + 0) / 4)
    assert pooled.t_med_mm == pytest.approx(3.0)  # median of 0, 1, 5, 30
    assert ps.best(result, [0, 1], "psr") == 0
    assert ps.best(result, [0, 1], "t_err_mm") == 1
    assert ps.best(result, [0, 1], "t_err_mm", ds=1) == 1
    assert ps.best(result, [0, 1], "psr", ds=2) == 0
    table = ps.accuracy_table(result, [0, 1], "t_err_mm")
    assert "**n_m = 1 %**" in table[3] and "2/4" in table[2]


def test_only_the_parameters_section_is_replaced(ps):
    body = ["## new", "numbers"]
    other = "# Title\n\n<!-- weld -->\nweld table\n<!-- /weld -->\n"
    added = ps.replace_section(other, body)
    assert added.startswith(other)
    assert added.endswith("<!-- parameters -->\n## new\nnumbers\n<!-- /parameters -->\n")
    old = added + "\n<!-- rotation -->\nrot\n<!-- /rotation -->\n"
    updated = ps.replace_section(old, ["## newer"])
    assert updated == old.replace("## new\nnumbers", "## newer")
    assert ps.replace_section("", body).startswith("\n<!-- parameters -->")
