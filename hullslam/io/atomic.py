"""Output folders that appear only when complete, and never overwrite the user's data."""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from pathlib import Path

from hullslam import HullSlamError

OWNER_FILE = ".owner"  # in the partial folder: who is writing it (pid, host, start time)


def partial_path(out: Path | str) -> Path:
    """The hidden sibling ``.NAME.partial`` a folder NAME is written into."""
    out = Path(out)
    return out.parent / f".{out.name}.partial"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def unfinished(out: Path | str) -> str | None:
    """A note on an earlier writer of ``out`` that did not finish (killed: its partial folder
    is left and its process is gone), or None. Raises HullSlamError when the writer is still
    running on this host."""
    tmp = partial_path(out)
    if not tmp.exists():
        return None
    try:
        owner = json.loads((tmp / OWNER_FILE).read_text())
    except (OSError, ValueError):
        owner = {}
    pid, host = owner.get("pid"), owner.get("host")
    if isinstance(pid, int) and host == platform.node() and pid != os.getpid() and _alive(pid):
        raise HullSlamError(f"{out}: another hullslam process (pid {pid}) is writing it; wait "
                            f"for it to finish or choose another --out")
    started = owner.get("started")
    when = f", started {started}" if started else ""
    by = f" (pid {pid} on {host}{when})" if pid is not None else ""
    return (f"{out}: an earlier run into it did not finish{by}; its partial output {tmp} is "
            f"removed and this run starts clean")


class AtomicFolder:
    """Writes into a hidden sibling ``.NAME.partial`` and renames it to NAME on :meth:`commit`.

    An existing non-empty NAME is refused up front; a failure inside ``with`` removes the
    partial folder, so a half-written result never looks finished. A partial folder left by
    a killed writer (SIGKILL, power loss) is removed, and ``recovered`` says so; one whose
    writer still runs on this host is refused.
    """

    def __init__(self, out: Path | str):
        self.out = Path(out)
        if self.out.exists() and (not self.out.is_dir() or any(self.out.iterdir())):
            raise HullSlamError(f"{self.out}: already exists and is not empty; choose another "
                                f"--out or remove it")
        self.tmp = partial_path(self.out)
        self.recovered = unfinished(self.out)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir(parents=True)
        (self.tmp / OWNER_FILE).write_text(json.dumps({
            "pid": os.getpid(), "host": platform.node(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S")}))

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and self.tmp.exists():
            shutil.rmtree(self.tmp)

    def path(self, name: str) -> Path:
        """Where to write ``name`` (may contain sub-folders) inside the partial folder."""
        p = self.tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def commit(self) -> Path:
        """Move the finished folder into place."""
        (self.tmp / OWNER_FILE).unlink()
        if self.out.exists():
            self.out.rmdir()  # empty: checked at start
        self.tmp.rename(self.out)
        return self.out
