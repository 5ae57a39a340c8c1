"""Figures as a reader meets them: every map names its axes alike and has a legend entry for
each kind of object drawn; histogram counts are whole numbers."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from test_compare_report import COMMON, make_run, simulated_recording

from hullslam.config.schema import HullConfig
from hullslam.evaluation.compare import compare_runs, shared_map
from hullslam.hull.objects import HullObject
from hullslam.io import open_recording
from hullslam.io.recording import HullFile
from hullslam.trajectory import Trajectory, planar_quat
from hullslam.viz.chart import CHART_AXES, PLATE_AXES
from hullslam.viz.compare import plot_trajectories
from hullslam.viz.run import plot_plate_trajectory, plot_timing_histograms
from hullslam.viz.show import show_frame


@pytest.fixture
def saved(monkeypatch) -> list[Figure]:
    """The figures saved while the test runs (their axes stay readable after saving)."""
    figures: list[Figure] = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def legend_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_show_chart_has_a_legend_entry_per_object_type(tiny_recording, tmp_path, saved):
    rec = open_recording(tiny_recording)
    show_frame(rec, 5, tmp_path / "f.png")
    chart = saved[0].axes[2]
    assert (chart.get_xlabel(), chart.get_ylabel()) == CHART_AXES
    labels = legend_labels(chart)
    assert {"ground truth", "start", "robot", "sonar view"} <= set(labels)
    seams = [o for o in rec.objects if o.type == "weld_seam" and abs(o.g_m - 6.0) < 3.0]
    assert seams and "weld seam" in labels  # a seam lies within the chart's view


def test_maps_name_their_axes_alike(tmp_path, saved):
    x = np.linspace(0.0, 3.0, 30)
    gt = Trajectory(np.arange(30.0), np.column_stack([100 + x, np.full(30, 6.0), 0 * x]),
                    planar_quat(0 * x))
    hull = HullFile(hull=HullConfig())
    objects = [HullObject("anode_1", "anode", 101.0, 6.5, 0.5, 0.15, 0.08)]
    plot_plate_trajectory(gt, gt, "a", tmp_path / "chart.png", hull=hull, objects=objects)
    plot_plate_trajectory(gt, gt, "a", tmp_path / "plate.png")
    chart, plate = saved[0].axes[0], saved[1].axes[0]
    assert (chart.get_xlabel(), chart.get_ylabel()) == CHART_AXES
    assert "anode" in legend_labels(chart)
    assert (plate.get_xlabel(), plate.get_ylabel()) == PLATE_AXES


def test_the_comparison_map_names_its_axes_as_a_runs_own(tmp_path, saved):
    rec = simulated_recording(tmp_path / "rec")
    runs = [make_run(tmp_path / "a", COMMON, recording=rec),
            make_run(tmp_path / "b", COMMON, drift_m=0.2, recording=rec)]
    c = compare_runs(runs)
    plot_trajectories(c, tmp_path / "chart.png", *shared_map(c))
    plot_trajectories(c, tmp_path / "plate.png")
    top, *magnified = saved[0].axes
    assert (top.get_xlabel(), top.get_ylabel()) == CHART_AXES
    assert "anode" in legend_labels(top)
    assert [ax.get_title() for ax in magnified] == ["a: errors × 50", "b: errors × 2"]
    assert (saved[1].axes[0].get_xlabel(), saved[1].axes[0].get_ylabel()) == PLATE_AXES


def test_histogram_counts_are_whole_numbers(tmp_path, saved):
    plot_timing_histograms({"back-end update": np.array([1.0, 1.2, 1.3, 2.0, 5.0])},
                           tmp_path / "t.png")
    ticks = saved[0].axes[0].get_yticks()
    assert len(ticks) >= 2 and np.all(ticks == np.round(ticks))
