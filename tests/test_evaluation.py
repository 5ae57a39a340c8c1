"""Trajectory metrics on known answers, and a cross-check of our ATE against evo's ``evo_ape``.

evo is GPL: it is never imported, only run as an external program. The cross-check finds
``evo_ape`` from $HULLSLAM_EVO_APE, else on PATH, else skips.
"""

import json
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hullslam import HullSlamError
from hullslam.evaluation.metrics import (
    Metric,
    describe_metric,
    read_metrics,
    relative_errors,
    rigid_alignment,
    trajectory_errors,
    write_metrics,
)
from hullslam.io.run import peak_memory_mb
from hullslam.trajectory import Trajectory, planar_quat, read_tum, write_tum


def planar(xy: np.ndarray, yaw: np.ndarray, z: np.ndarray | None = None) -> Trajectory:
    n = len(xy)
    z = np.zeros(n) if z is None else z
    return Trajectory(np.arange(n) * 0.1, np.column_stack([xy, z]), planar_quat(yaw))


def straight(n: int = 101, step_m: float = 0.1) -> Trajectory:
    """Along +x, heading 0, ``step_m`` between poses: (n - 1) * step_m metres."""
    x = np.arange(n) * step_m
    return planar(np.column_stack([x, np.zeros(n)]), np.zeros(n))


def curve(n: int = 200) -> Trajectory:
    """A lane with a 90 deg turn: heading follows the path tangent."""
    u = np.linspace(0.0, 1.0, n)
    yaw = np.deg2rad(90.0) * np.clip((u - 0.3) / 0.4, 0.0, 1.0)
    step = 6.0 / (n - 1)
    xy = np.cumsum(np.column_stack([np.cos(yaw), np.sin(yaw)]) * step, axis=0)
    return planar(xy - xy[0], yaw)


def moved(traj: Trajectory, yaw_rad: float, shift: tuple[float, float]) -> Trajectory:
    """The whole trajectory moved rigidly in the plate: rotated about z, then shifted."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    xy = traj.position[:, :2] @ np.array([[c, -s], [s, c]]).T + np.asarray(shift)
    return planar(xy, traj.yaw + yaw_rad, traj.position[:, 2])


def values(metrics: dict[str, Metric]) -> dict[str, float | None]:
    return {k: m.value for k, m in metrics.items()}


def test_constant_offset_is_its_own_ate_and_leaves_rpe_at_zero():
    gt = straight()  # 10 m
    est = planar(gt.position[:, :2] + [0.03, -0.04], gt.yaw)
    m = values(trajectory_errors(est, gt, alignments=("se2", "se3"), ebu_at_m=(2.0, 50.0)))
    assert m["distance_true_m"] == pytest.approx(10.0)
    assert m["ate_rmse_m"] == pytest.approx(0.05) and m["ate_max_m"] == pytest.approx(0.05)
    assert m["ebu_final_pct"] == pytest.approx(0.5)  # 5 cm over 10 m
    assert m["ebu_midway_pct"] == pytest.approx(1.0)  # 5 cm over 5 m
    assert m["ebu_at_2m_pct"] == pytest.approx(2.5)
    assert m["ebu_at_50m_pct"] is None  # the run is shorter than the marker
    assert m["rpe_1m_trans_rmse_pct"] == pytest.approx(0.0, abs=1e-12)
    assert m["rpe_1m_yaw_rmse_deg_per_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["ate_se2_rmse_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["ate_se3_max_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["heading_error_final_deg"] == 0.0 and m["heading_ebu_pct"] is None


def test_rigidly_moved_copy_is_removed_exactly_by_alignment():
    gt = curve()
    est = moved(gt, np.deg2rad(7.0), (0.4, -0.25))
    m = values(trajectory_errors(est, gt, alignments=("se2", "se3")))
    assert m["ate_rmse_m"] > 0.3  # without alignment the whole displacement counts
    assert m["ate_se2_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["ate_se3_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    # Relative motion does not see a rigid move of the whole trajectory.
    assert m["rpe_1m_trans_rmse_pct"] == pytest.approx(0.0, abs=1e-9)
    assert m["rpe_1m_yaw_rmse_deg_per_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["heading_error_final_deg"] == pytest.approx(7.0)
    assert m["heading_ebu_pct"] == pytest.approx(0.0, abs=1e-9)  # it turned 90 deg, both


def test_se3_alignment_removes_a_tilt_that_se2_cannot():
    rng = np.random.default_rng(5)
    gt_xyz = rng.normal(size=(60, 3)) * [3.0, 2.0, 0.5]
    R = Rotation.from_euler("xyz", [12.0, -8.0, 30.0], degrees=True).as_matrix()
    t = np.array([0.5, -1.0, 0.2])
    est_xyz = (gt_xyz - t) @ R  # so that gt = R @ est + t
    R_fit, t_fit = rigid_alignment(est_xyz, gt_xyz)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, t, atol=1e-12)
    yaw = np.zeros(len(gt_xyz))
    gt = planar(gt_xyz[:, :2], yaw, gt_xyz[:, 2])
    est = planar(est_xyz[:, :2], yaw, est_xyz[:, 2])
    m = values(trajectory_errors(est, gt, alignments=("se2", "se3")))
    assert m["ate_se3_rmse_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["ate_se2_rmse_m"] > 0.1


def test_rpe_of_a_known_scale_drift_and_heading_drift():
    gt = straight(n=201, step_m=0.05)  # 10 m
    # 3 % too long: every segment's translation is 3 % of its length off.
    long = planar(gt.position[:, :2] * 1.03, gt.yaw)
    m = values(trajectory_errors(long, gt, rpe_segment_m=1.0))
    assert m["rpe_1m_trans_rmse_pct"] == pytest.approx(3.0, rel=1e-9)
    assert m["rpe_1m_yaw_rmse_deg_per_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["ebu_final_pct"] == pytest.approx(3.0)
    # A heading that drifts by 0.5 deg per metre travelled, positions exact.
    drift = planar(gt.position[:, :2], np.deg2rad(0.5) * gt.distance)
    m = values(trajectory_errors(drift, gt, rpe_segment_m=2.0))
    assert m["rpe_2m_yaw_rmse_deg_per_m"] == pytest.approx(0.5, rel=1e-9)
    assert m["heading_error_final_deg"] == pytest.approx(5.0)
    # A run shorter than one segment has no RPE.
    assert values(trajectory_errors(long, gt, rpe_segment_m=20.0))["rpe_20m_trans_rmse_pct"] \
        is None


def test_rpe_segments_end_at_the_first_pose_a_segment_length_away():
    gt = straight(n=11, step_m=0.3)  # poses every 0.3 m over 3 m
    rel = relative_errors(gt.position[:, :2], gt.yaw, gt.position[:, :2], gt.yaw, 1.0)
    np.testing.assert_array_equal(rel.i, np.arange(7))  # from 2.1 m on, 1 m is not left
    np.testing.assert_array_equal(rel.j - rel.i, 4)  # 4 steps = 1.2 m >= 1 m
    np.testing.assert_allclose(rel.length_m, 1.2)
    with pytest.raises(HullSlamError, match="segment length must be > 0"):
        relative_errors(gt.position[:, :2], gt.yaw, gt.position[:, :2], gt.yaw, 0.0)


def test_heading_error_build_up_is_a_share_of_the_true_turn():
    gt = curve()  # turns 90 deg
    est = planar(gt.position[:, :2], gt.yaw * 1.1)  # turns 99 deg
    m = values(trajectory_errors(est, gt))
    assert m["heading_ebu_pct"] == pytest.approx(10.0)
    assert m["heading_error_final_deg"] == pytest.approx(9.0)


def test_bad_input_is_refused_with_a_clear_message():
    gt = straight()
    with pytest.raises(HullSlamError, match="the estimate has 50 poses, the truth 101"):
        trajectory_errors(planar(gt.position[:50, :2], gt.yaw[:50]), gt)
    late = Trajectory(gt.t + np.where(np.arange(len(gt)) == 7, 0.01, 0.0), gt.position, gt.quat)
    with pytest.raises(HullSlamError, match="pose 7: stamps differ by 0.01 s"):
        trajectory_errors(late, gt)
    with pytest.raises(HullSlamError, match="alignment 'sim3'"):
        trajectory_errors(gt, gt, alignments=("sim3",))


def test_every_trajectory_metric_is_described_and_round_trips(tmp_path):
    gt = curve()
    m = trajectory_errors(moved(gt, 0.02, (0.01, 0.0)), gt, alignments=("se2", "se3"),
                          ebu_at_m=(3.0,))
    m["peak_memory_mb"] = Metric(peak_memory_mb(), "MB")
    m["broken"] = Metric(float("nan"), "m")
    for name, metric in m.items():
        assert name == "broken" or describe_metric(name, metric.unit), name
    write_metrics(tmp_path / "metrics.json", m)
    back = read_metrics(tmp_path / "metrics.json")
    assert back["broken"].value is None
    assert back["ate_se3_rmse_m"] == m["ate_se3_rmse_m"]
    (tmp_path / "bad.json").write_text(json.dumps({"ate_rmse_m": 0.1}))
    with pytest.raises(HullSlamError, match="bad.json: entry 'ate_rmse_m'"):
        read_metrics(tmp_path / "bad.json")


def test_peak_memory_is_the_high_water_mark_of_the_process():
    status = Path("/proc/self/status")
    if not status.exists():
        pytest.skip("no /proc/self/status on this platform")
    before = peak_memory_mb()
    block = np.ones(40_000_000 // 8)  # 40 MB, touched
    hwm_kb = next(int(line.split()[1]) for line in status.read_text().splitlines()
                  if line.startswith("VmHWM:"))
    assert peak_memory_mb() == pytest.approx(hwm_kb * 1024 / 1e6, rel=0.02)
    assert peak_memory_mb() >= before
    del block


# --- evo cross-check -------------------------------------------------------------------------
def evo_ape() -> str:
    """The evo_ape program: $HULLSLAM_EVO_APE, else on PATH; skip when neither."""
    given = os.environ.get("HULLSLAM_EVO_APE")
    if given:
        if not Path(given).is_file():
            pytest.fail(f"HULLSLAM_EVO_APE={given}: no such file")
        return given
    found = shutil.which("evo_ape")
    if found is None:
        pytest.skip("evo is not installed: install it into its own venv (it is GPL, never into "
                    "hullslam's), e.g. python -m venv evo-venv && evo-venv/bin/pip install evo, "
                    "then set HULLSLAM_EVO_APE=evo-venv/bin/evo_ape")
    return found


def run_evo(program: str, gt: Path, est: Path, out: Path, *flags: str) -> dict[str, float]:
    """``evo_ape tum gt est FLAGS``; its statistics from the --save_results zip."""
    home = out.parent / "evo_home"  # evo keeps its settings in $HOME/.evo: not the user's
    home.mkdir(exist_ok=True)
    result = subprocess.run([program, "tum", str(gt), str(est), *flags, "--save_results",
                             str(out), "--no_warnings"], capture_output=True, text=True,
                            timeout=120, env={**os.environ, "HOME": str(home),
                                              "MPLBACKEND": "Agg"})
    assert result.returncode == 0, result.stdout + result.stderr
    with zipfile.ZipFile(out) as z:
        return json.loads(z.read("stats.json"))


def test_ate_matches_evo_ape_on_a_run_folder(tmp_path):
    program = evo_ape()
    rng = np.random.default_rng(11)
    gt = curve(300)
    n = len(gt)
    # Truth off the plane by a few mm (the hull is not flat); the estimate drifts in scale and
    # heading, carries noise, and its height is off: a non-trivial error in all three axes.
    gt = planar(gt.position[:, :2], gt.yaw, 0.004 * np.sin(np.linspace(0, 9, n)))
    drift = np.deg2rad(1.5) * gt.distance / gt.distance[-1]
    c, s = np.cos(drift), np.sin(drift)
    xy = 1.02 * gt.position[:, :2]
    xy = np.column_stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]])
    est = planar(xy + rng.normal(scale=0.01, size=(n, 2)), gt.yaw + drift,
                 gt.position[:, 2] + rng.normal(scale=0.003, size=n))

    run = tmp_path / "run"
    run.mkdir()
    write_tum(run / "trajectory_est.tum", est)
    write_tum(run / "trajectory_gt.tum", gt)
    # As any analysis does: the metrics from the run folder's files.
    ours = trajectory_errors(read_tum(run / "trajectory_est.tum"),
                             read_tum(run / "trajectory_gt.tum"), alignments=("se3",))
    write_metrics(run / "metrics.json", ours)
    m = {k: v.value for k, v in read_metrics(run / "metrics.json").items()}
    assert 0.05 < m["ate_rmse_m"] < 0.5 and m["ate_se3_rmse_m"] < 0.5 * m["ate_rmse_m"]

    plain = run_evo(program, run / "trajectory_gt.tum", run / "trajectory_est.tum",
                    tmp_path / "plain.zip", "--project_to_plane", "xy")
    assert m["ate_rmse_m"] == pytest.approx(plain["rmse"], rel=1e-6)
    assert m["ate_max_m"] == pytest.approx(plain["max"], rel=1e-6)
    aligned = run_evo(program, run / "trajectory_gt.tum", run / "trajectory_est.tum",
                      tmp_path / "se3.zip", "-a")
    assert m["ate_se3_rmse_m"] == pytest.approx(aligned["rmse"], rel=1e-6)
    assert m["ate_se3_max_m"] == pytest.approx(aligned["max"], rel=1e-6)


def test_se2_alignment_matches_evo_on_a_planar_pair(tmp_path):
    """In the plane, evo's SE(3) Umeyama fit is a rotation about z: our se2 must equal it."""
    program = evo_ape()
    rng = np.random.default_rng(12)
    gt = curve(150)
    est = moved(gt, np.deg2rad(4.0), (0.2, 0.1))
    est = planar(est.position[:, :2] + rng.normal(scale=0.02, size=(len(gt), 2)), est.yaw)
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", est)
    m = values(trajectory_errors(read_tum(tmp_path / "est.tum"), read_tum(tmp_path / "gt.tum"),
                                 alignments=("se2",)))
    aligned = run_evo(program, tmp_path / "gt.tum", tmp_path / "est.tum", tmp_path / "a.zip",
                      "-a")
    assert m["ate_se2_rmse_m"] == pytest.approx(aligned["rmse"], rel=1e-6)
    assert m["ate_se2_max_m"] == pytest.approx(aligned["max"], rel=1e-6)
    assert m["ate_se2_rmse_m"] < 0.5 * m["ate_rmse_m"]
