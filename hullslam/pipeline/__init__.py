"""Runs: a dataset -> the online loop of front-ends and back-ends -> evaluation -> a run folder.

The staged API, each step usable on its own from Python::

    config = load_config(ExperimentConfig, "configs/experiments/quickstart_isam2.yaml")
    members = sources.members(config)                       # start-up checks, no data read
    dataset = open_dataset(config.dataset, config.sources, config.seed)   # folder or stream
    frontends = {"wheels": WheelsFrontend.create(None, dataset.frontend_context(config.sources))}
    events = keyframe_events(dataset.recording, frontends, EveryNthFrame(3))  # a generator
    run = BackendRun("isam2", make_backend(config.backend, dataset.backend_context(rng)),
                     ("wheels",))
    run_backends(events, [run], dataset.start_prior)       # online: each keyframe as it comes
    run.backend.estimate()

``run_experiment`` (``hullslam run``) and ``run_odometry`` (``hullslam odometry``) put these
together and write the run folders (``output.write_backend_run``).
"""

from hullslam.pipeline import sources
from hullslam.pipeline.config import DatasetConfig, ExperimentConfig, FrontendConfig
from hullslam.pipeline.dataset import Dataset, open_dataset
from hullslam.pipeline.frames import plate_to_ship, ship_to_plate
from hullslam.pipeline.loop import (
    BackendRun,
    EveryNthFrame,
    KeyframeEvent,
    Progress,
    keyframe_events,
    run_backends,
)
from hullslam.pipeline.output import experiment_metrics, write_backend_run, write_report
from hullslam.pipeline.register import register_images
from hullslam.pipeline.run import keyframer, run_experiment, run_odometry, threads
from hullslam.pipeline.sources import check_experiment

__all__ = ["BackendRun", "Dataset", "DatasetConfig", "EveryNthFrame", "ExperimentConfig",
           "FrontendConfig", "KeyframeEvent", "Progress", "check_experiment",
           "experiment_metrics", "keyframe_events", "keyframer", "open_dataset",
           "plate_to_ship", "register_images", "run_backends", "run_experiment", "run_odometry",
           "ship_to_plate", "sources", "threads", "write_backend_run", "write_report"]
