"""Runs: a dataset -> the online loop of front-ends and back-ends -> evaluation -> a run folder.

The staged API, each step usable on its own (docs/architecture.md has runnable examples):
``sources.members`` (start-up checks, no data read), ``open_dataset`` (a recording folder, or
a scenario written or streamed), ``keyframe_events`` (the front-ends over the stream, a
generator of KeyframeEvents), ``run_backends`` (each event into every back-end as it comes,
and the estimate back to the stages), ``write_backend_run`` (evaluation and the run folder).
``run_experiment`` (``hullslam run``) and ``run_odometry`` (``hullslam odometry``) put them
together.
"""

from hullslam.pipeline import sources
from hullslam.pipeline.config import (
    DatasetConfig,
    ExperimentConfig,
    FrontendConfig,
    SourcesConfig,
)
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
           "FrontendConfig", "KeyframeEvent", "Progress", "SourcesConfig", "check_experiment",
           "experiment_metrics", "keyframe_events", "keyframer", "open_dataset",
           "plate_to_ship", "register_images", "run_backends", "run_experiment", "run_odometry",
           "ship_to_plate", "sources", "threads", "write_backend_run", "write_report"]
