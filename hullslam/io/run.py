"""Run folders (contract in ARCHITECTURE.md): every run writes one, every analysis reads them.

```
RUN/ config.yaml run.json trajectory_est.tum trajectory_gt.tum metrics.json
     registrations.csv loop_candidates.csv plots/*.png report.html
```
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from hullslam import __version__
from hullslam.io.atomic import AtomicFolder

LIBRARIES = ("numpy", "scipy", "opencv-python-headless", "scikit-image", "gtsam", "pydantic")


def git_commit() -> str:
    """The commit of the hullslam source tree, or "unknown" outside a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def library_versions() -> dict[str, str]:
    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def peak_memory_mb() -> float:
    """Peak resident memory of this process so far (ru_maxrss), MB (10^6 bytes)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes.
    return float(rss if sys.platform == "darwin" else rss * 1024) / 1e6


def machine_load() -> dict[str, float | int | None]:
    """The 1-minute load average and the number of CPUs, to judge timings by."""
    try:
        load = round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):  # not on every platform
        load = None
    return {"load_average_1min": load, "cpu_count": os.cpu_count()}


class RunWriter(AtomicFolder):
    """Writes a run folder; it appears only when :meth:`commit` is called (see AtomicFolder)."""

    def write_run_json(self, seed: int | None, timings_s: dict[str, float], **extra) -> None:
        """run.json: versions, host, seed, stage timings (s), the process's peak memory so far
        (MB, so call it last), the machine load the timings were measured under and ``extra``
        fields; ``recovered`` when an earlier run into the same folder had not finished."""
        info = {"hullslam": __version__, "git_commit": git_commit(),
                "libraries": library_versions(), "python": platform.python_version(),
                "host": platform.node(), "seed": seed, "stage_timings_s": timings_s,
                "peak_memory_mb": round(peak_memory_mb(), 1), **machine_load(), **extra}
        if self.recovered is not None:
            info["recovered"] = self.recovered
        self.path("run.json").write_text(json.dumps(info, indent=1) + "\n")
