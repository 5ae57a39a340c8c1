"""The online loop: the stream's order, stages that read the estimate and extend the graph,
streamed simulation, recorded events replayed."""

import json
from typing import ClassVar

import gtsam
import numpy as np
import pytest

from hullslam.backend import make_backend
from hullslam.config.backend import Isam2Config
from hullslam.config.base import validate
from hullslam.constraints import Keyframe, LoopClosure
from hullslam.frontend import FRONTENDS, FrontendSummary
from hullslam.geometry import se3
from hullslam.io import open_recording
from hullslam.measurements import DepthSeries, SonarFrame, WheelSeries, aligned, interleave
from hullslam.pipeline import (
    BackendRun,
    ExperimentConfig,
    keyframe_events,
    keyframer,
    open_dataset,
    plate_to_ship,
    run_backends,
    run_experiment,
)
from hullslam.pipeline.config import SourcesConfig

SOURCES = ("wheels", "imu", "depth", "hull_surface")


def test_aligned_holds_each_frame_until_every_series_has_reached_it():
    """Wheels at 20 Hz and depth at 3 Hz (ending early) around frames at 10 Hz: each frame
    comes after a sample at or after its time of every series, or after the series' end."""
    wheels = WheelSeries(*(np.arange(0.0, 2.0, 0.05),) * 5)
    depth = DepthSeries(np.arange(0.01, 1.2, 1 / 3), np.zeros(4))
    frame_t = np.arange(0.0, 2.0, 0.1)
    out = list(aligned(interleave(frame_t, lambda k: np.zeros((2, 2)), (wheels, depth)),
                       {"wheels": wheels.t[-1], "depth": depth.t[-1]}))
    frames = [m for m in out if isinstance(m, SonarFrame)]
    assert [f.index for f in frames] == list(range(len(frame_t)))
    seen = {"wheels": -np.inf, "depth": -np.inf}
    held_back = 0
    for m in out:
        if isinstance(m, SonarFrame):
            assert seen["wheels"] >= m.t
            assert seen["depth"] >= min(m.t, depth.t[-1])
            held_back += seen["wheels"] > m.t
        else:
            seen["wheels" if isinstance(m, WheelSeries) else "depth"] = m.t[-1]
    assert held_back > 0  # some frames did wait for a later chunk
    # Nothing is lost or repeated.
    assert np.array_equal(np.concatenate([m.t for m in out if isinstance(m, WheelSeries)]),
                          wheels.t)


def _experiment(root, **extra):
    return validate(ExperimentConfig, {"name": "online", "dataset": {"recording": str(root)},
                                       "sources": {s: True for s in SOURCES} | {"sonar": False},
                                       **extra})


def _runs(config, dataset, *stages, backend=None):
    """Shared front-ends of SOURCES and one iSAM2 run with ``stages``."""
    ctx = dataset.frontend_context(config.sources)
    shared = {n: FRONTENDS[n].create(None, ctx) for n in SOURCES}
    backend = backend or make_backend(Isam2Config(), dataset.backend_context(
        np.random.default_rng(0)))
    run = BackendRun("isam2", backend, SOURCES, {f"stage{i}": s for i, s in enumerate(stages)})
    events = keyframe_events(dataset.recording, shared, keyframer(config, dataset, False),
                             list(stages))
    return events, run


class _Stage:
    """A per-back-end stage for the tests: ``react(event, view)`` decides what to add."""

    name: ClassVar[str] = "test_stage"
    produces: ClassVar[frozenset] = frozenset({LoopClosure})
    needs: ClassVar[frozenset] = frozenset()
    Config = None
    config_key = None
    switch = False
    per_backend = True

    def __init__(self, react):
        self.react, self.pushed = react, 0

    def push(self, m):
        self.pushed += 1

    def constraints(self, keyframe):
        return []

    def after(self, event, view):
        return self.react(event, view)

    def summary(self):
        return FrontendSummary()


def test_a_stage_reads_the_current_marginal_covariance(tiny_recording):
    """At every keyframe the stage's view gives what gtsam.Marginals of the back-end's graph
    at its linearisation point gives, for the newest keyframe and the first one."""
    config = _experiment(tiny_recording)
    dataset = open_dataset(config.dataset, config.sources)
    backend = make_backend(Isam2Config(), dataset.backend_context(np.random.default_rng(0)))
    checked = []

    def react(event, view):
        k = event.keyframe.key
        direct = gtsam.Marginals(backend.graph, backend.linearization_point)
        for key in {0, k}:
            got, want = view.marginal_covariance(key), direct.marginalCovariance(gtsam.symbol(
                "x", key))
            np.testing.assert_allclose(got, want, rtol=2e-3, atol=1e-5 * np.abs(want).max())
        checked.append(k)
        assert view.estimate().keys[-1] == k
        return []

    stage = _Stage(react)
    events, run = _runs(config, dataset, stage, backend=backend)
    n = run_backends(events, [run], dataset.start_prior)
    assert checked == list(range(n)) and n > 5
    assert stage.pushed > n  # it saw the stream, not only the keyframes


def test_a_stage_extends_the_graph_among_added_keyframes(tiny_recording):
    """Loop closures of the true relative pose to keyframe 0, found after each keyframe is
    added, go into the graph (extend) and pull the estimate onto the truth."""
    config = _experiment(tiny_recording)
    dataset = open_dataset(config.dataset, config.sources)
    rec = dataset.recording
    truth = {}

    def ship_pose(t):
        return plate_to_ship(rec.hull, dataset.hull, rec.groundtruth.at(np.array([t])))[0]

    def closing(close):
        def react(event, view):
            k = event.keyframe.key
            truth[k] = ship_pose(event.keyframe.t_s)
            if not close or k == 0 or k % 4:
                return []
            return [LoopClosure(0, k, se3.inverse(truth[0]) @ truth[k], np.eye(6) * 1e-8, 1.0)]
        return _Stage(react)

    def final_error(stage):
        events, run = _runs(config, dataset, stage)
        run_backends(events, [run], dataset.start_prior)
        est = run.backend.estimate()
        return run.backend, max(np.linalg.norm(est.wTb[k, :3, 3] - truth[k][:3, 3])
                                for k in truth if k % 4 == 0)

    closed, err = final_error(closing(True))
    _, open_err = final_error(closing(False))
    assert err < 1e-3 < open_err
    assert closed.warnings == []


@pytest.fixture(scope="module")
def scenario_runs(tmp_path_factory, tiny_world):
    """The tiny scenario with sonar, written into RUN/recording/ and streamed."""
    root = tiny_world(tmp_path_factory.mktemp("online"))
    out = {}
    for stream in (False, True):
        config = validate(ExperimentConfig, {
            "name": f"stream_{stream}", "dataset": {"scenario": "tiny.yaml", "stream": stream},
            "frontend": {"sonar_odometry": {"width_px": 256}}})
        out[stream] = root / f"out_{stream}"
        run_experiment(config, out[stream], base_dir=root)
    return out


def test_a_streamed_scenario_runs_as_the_written_one_without_writing_frames(scenario_runs):
    written, streamed = scenario_runs[False], scenario_runs[True]
    assert (written / "recording" / "frames").is_dir()
    assert not (streamed / "recording").exists()
    a, b = (json.loads((r / "metrics.json").read_text()) for r in (written, streamed))
    assert a["n_keyframes"] == b["n_keyframes"]
    assert a["sonar_accepted_pct"] == b["sonar_accepted_pct"]
    # The same images, so the same registrations (but for their time_ms column) where the
    # waterline mask is the same: the sensor series differ by the CSVs' rounding (9 digits),
    # which can move the mask's depth across one of its 5 cm steps (sonar_odometry) ...
    rows = [[line.split(",") for line in (r / "registrations.csv").read_text().splitlines()]
            for r in (written, streamed)]
    same_mask = [a[14] == b[14] for a, b in zip(*rows, strict=True)]
    assert sum(same_mask) > 0.9 * len(same_mask)
    for row_w, row_s, same in zip(*rows, same_mask, strict=True):
        if same:
            assert row_w[:6] + row_w[7:] == row_s[:6] + row_s[7:]
    # ... and iSAM2's relinearisation points: measured 0.3 % of the ATE on this mission.
    assert b["ate_rmse_m"]["value"] == pytest.approx(a["ate_rmse_m"]["value"], rel=0.01)
    assert "streamed" in json.loads((streamed / "run.json").read_text())["recording"]


def test_recorded_events_replay_into_a_back_end_as_online(tiny_recording):
    config = _experiment(tiny_recording)
    dataset = open_dataset(config.dataset, config.sources)
    events, online = _runs(config, dataset)
    recorded = []
    run_backends((recorded.append(e) or e for e in events), [online], dataset.start_prior)
    _, replay = _runs(config, dataset)
    run_backends(recorded, [replay], dataset.start_prior)
    assert np.array_equal(online.backend.estimate().wTb, replay.backend.estimate().wTb)
    assert [e.keyframe for e in recorded][:2] == [Keyframe(0, recorded[0].keyframe.t_s),
                                                  Keyframe(1, recorded[1].keyframe.t_s)]


def test_sources_schema_has_a_switch_per_registered_front_end():
    switches = {n for n, cls in FRONTENDS.items() if cls.switch}
    assert switches <= set(SourcesConfig.model_fields)
    assert "dead_reckoning" not in SourcesConfig.model_fields  # a back-end asks for it
    with pytest.raises(Exception, match="sonnar: unknown key"):
        validate(SourcesConfig, {"sonnar": True})


def test_streamed_frames_are_rendered_in_order(tmp_path, tiny_world):
    root = tiny_world(tmp_path)
    config = validate(ExperimentConfig, {"dataset": {"scenario": str(root / "tiny.yaml"),
                                                     "stream": True}})
    rec = open_dataset(config.dataset, config.sources).recording
    written = open_recording(root / "rec")
    assert np.array_equal(rec.frame(0), written.frame(0))
    assert np.array_equal(rec.frame(1), written.frame(1))
    with pytest.raises(Exception, match="in order"):
        rec.frame(5)
    assert np.array_equal(rec.frame(0), written.frame(0))  # a new pass starts over
    with pytest.raises(Exception, match="stream renders a scenario"):
        validate(ExperimentConfig, {"dataset": {"recording": "rec", "stream": True}})
