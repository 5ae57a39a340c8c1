"""Output folders that appear only when complete, and never overwrite the user's data."""

from __future__ import annotations

import shutil
from pathlib import Path

from hullslam import HullSlamError


class AtomicFolder:
    """Writes into a hidden sibling ``.NAME.partial`` and renames it to NAME on :meth:`commit`.

    An existing non-empty NAME is refused up front; a failure inside ``with`` removes the
    partial folder, so a half-written result never looks finished.
    """

    def __init__(self, out: Path | str):
        self.out = Path(out)
        if self.out.exists() and (not self.out.is_dir() or any(self.out.iterdir())):
            raise HullSlamError(f"{self.out}: already exists and is not empty; choose another "
                                f"--out or remove it")
        self.tmp = self.out.parent / f".{self.out.name}.partial"
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir(parents=True)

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
        if self.out.exists():
            self.out.rmdir()  # empty: checked at start
        self.tmp.rename(self.out)
        return self.out
