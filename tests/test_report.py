"""report.html: a static page with the metrics table and the figures, checked as written and as
a real headless browser (Chromium) renders it.

The browser test skips when no Chromium is installed (Debian: apt-get install chromium).
"""

import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from hullslam import HullSlamError
from hullslam.config.schema import HullConfig
from hullslam.evaluation.metrics import Metric, trajectory_errors
from hullslam.hull.objects import HullObject
from hullslam.io.recording import HullFile, PlateOrigin
from hullslam.pipeline import write_report
from hullslam.trajectory import Trajectory, planar_quat
from hullslam.viz.report import ReportSection, write_html_report
from hullslam.viz.run import (
    plot_error_vs_distance,
    plot_plate_trajectory,
    plot_timing_histograms,
)

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")
CHROMIUM_TIMEOUT_S = 20


class Page(HTMLParser):
    """What a test needs from a page: body attributes, images, table cells, section headings."""

    def __init__(self, text: str):
        super().__init__()
        self.body: dict[str, str | None] = {}
        self.images: list[dict[str, str | None]] = []
        self.cells: list[str] = []
        self.headings: list[str] = []
        self._into: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        if tag == "body":
            self.body = dict(attrs)
        elif tag == "img":
            self.images.append(dict(attrs))
        elif tag in ("td", "th"):
            self.cells.append("")
            self._into = self.cells
        elif tag == "h2":
            self.headings.append("")
            self._into = self.headings

    def handle_endtag(self, tag):
        if tag in ("td", "th", "h2"):
            self._into = None

    def handle_data(self, data):
        if self._into is not None:
            self._into[-1] += data


def png(path: Path) -> Path:
    """A tiny valid PNG (1 x 1, grey)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes.fromhex(
        "89504e470d0a1a0a0000000d4948445200000001000000010800000000"
        "3a7e9b550000000a49444154789c63680000000201014d8ecd5f0000000049454e44ae426082"))
    return path


def test_text_is_escaped_and_figures_are_linked_relative_to_the_report(tmp_path):
    fig = png(tmp_path / "run" / "plots" / "error_vs_distance.png")
    spaced = png(tmp_path / "run" / "plots" / "run #2.png")
    outside = png(tmp_path / "elsewhere" / "other.png")
    report = write_html_report(
        tmp_path / "run" / "report.html", "a <b>bold</b> & title",
        [ReportSection("metrics", ("metric", "value"), (("ate_rmse_m", "<0.1>"),),
                       figures=(fig, outside, spaced), notes=("x < y",))])
    page = Page(report.read_text())
    assert "<b>" not in report.read_text() and "&lt;b&gt;bold&lt;/b&gt; &amp; title" in \
        report.read_text()
    assert page.cells == ["metric", "value", "ate_rmse_m", "<0.1>"]
    assert [i["src"] for i in page.images] == ["plots/error_vs_distance.png",
                                               "../elsewhere/other.png", "plots/run%20%232.png"]
    assert page.images[0]["alt"] == "error vs distance"
    assert "http" not in report.read_text()  # nothing from the network


def test_bad_sections_are_refused(tmp_path):
    with pytest.raises(HullSlamError, match="report figure not found: .*missing.png"):
        write_html_report(tmp_path / "r.html", "t",
                          [ReportSection("figs", figures=(tmp_path / "missing.png",))])
    with pytest.raises(HullSlamError, match=r"section 'm': rows\[1\] has 1 cells, expected 2"):
        write_html_report(tmp_path / "r.html", "t",
                          [ReportSection("m", ("a", "b"), (("1", "2"), ("3",)))])


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A run folder's report: a drifting estimate on a hull chart with objects and a loop
    closure, its error and timing figures, written by pipeline.write_report."""
    run = tmp_path_factory.mktemp("report") / "run"
    (run / "plots").mkdir(parents=True)
    n = 120
    x = np.linspace(0.0, 6.0, n)
    gt = Trajectory(np.arange(n) * 0.5, np.column_stack([x, np.zeros(n), np.zeros(n)]),
                    planar_quat(np.zeros(n)))
    yaw = np.deg2rad(2.0) * x / 6.0
    est = Trajectory(gt.t, np.column_stack([1.01 * x, 0.02 * x ** 2 / 6.0, np.zeros(n)]),
                     planar_quat(yaw))
    hull = HullFile(hull=HullConfig(), plate_origin=PlateOrigin(s_m=100.0, g_m=6.0))
    objects = [HullObject("anode_1", "anode", 103.0, 7.0, 0.5, 0.15, 0.08),
               HullObject("grating_1", "sea_chest_grating", 105.0, 4.8, 1.6, 1.0),
               HullObject("butt_008", "weld_butt", 104.0, 27.0, 0.025, 54.0, 0.004),
               HullObject("seam_02", "weld_seam", 100.0, 5.0, 200.0, 0.025, 0.004)]
    rng = np.random.default_rng(2)
    plots = [plot_plate_trajectory(est, gt, "isam2", run / "plots" / "trajectory.png",
                                   hull=hull, objects=objects,
                                   loop_closures=np.array([[10, 100]])),
             plot_error_vs_distance(est, gt, run / "plots" / "error.png"),
             plot_timing_histograms({"back-end update": rng.gamma(4.0, 2.0, 200)},
                                    run / "plots" / "timing.png")]
    metrics = trajectory_errors(est, gt, alignments=("se3",))
    metrics["backend_update_ms_p95"] = Metric(12.5, "ms")
    write_report(run / "report.html", "isam2 on a <test> hull", metrics, plots,
                 ("errors are against the known start pose",))
    return run


def test_run_report_has_the_metrics_table_with_units_and_definitions(run_folder):
    page = Page((run_folder / "report.html").read_text())
    assert page.headings == ["metrics", "notes", "figures"]
    assert page.cells[:4] == ["metric", "value", "unit", "definition"]
    row = page.cells.index("ate_rmse_m")
    assert page.cells[row + 2] == "m" and "no alignment" in page.cells[row + 3]
    assert float(page.cells[row + 1]) > 0.01
    assert "heading_ebu_pct" in page.cells and "n/a" in page.cells  # a straight run: no turn
    assert [i["src"] for i in page.images] == ["plots/trajectory.png", "plots/error.png",
                                               "plots/timing.png"]


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.skip("no chromium on PATH: apt-get install chromium (Debian) to run the browser "
                    "check of report.html")
    return found


def render(browser: str, page: Path, profile: Path) -> Page:
    """The DOM of ``page`` after Chromium has loaded it (and every image), headless."""
    try:
        result = subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                                 "--dump-dom", page.resolve().as_uri()],
                                capture_output=True, text=True, timeout=CHROMIUM_TIMEOUT_S,
                                env={**os.environ, "HOME": str(profile)})
    except subprocess.TimeoutExpired:
        pytest.fail(f"chromium did not render {page} within {CHROMIUM_TIMEOUT_S} s")
    assert result.returncode == 0, result.stderr[-2000:]
    return Page(result.stdout)


def test_report_renders_in_a_headless_browser_with_every_figure(run_folder, tmp_path):
    browser = chromium()
    page = render(browser, run_folder / "report.html", tmp_path / "profile")
    # The page's own script counts the images that loaded with a width > 0.
    assert page.body.get("data-images-loaded") == "3/3"
    assert "ate_rmse_m" in page.cells and "rpe_1m_trans_rmse_pct" in page.cells
    # The same check sees a figure that is missing.
    broken = tmp_path / "broken"
    shutil.copytree(run_folder, broken)
    (broken / "plots" / "error.png").unlink()
    assert render(browser, broken / "report.html", tmp_path / "profile2"
                  ).body.get("data-images-loaded") == "2/3"
