"""Sweep config (``hullslam sweep SWEEP.yaml``): a base experiment, a grid of overrides, seeds.

```yaml
name: backend_vs_nf
base: ../experiments/quickstart_isam2.yaml    # an experiment YAML, relative to this file
grid:                                         # dotted experiment keys -> the values to try
  backend.name: [isam2, dead_reckoning]
  frontend.sonar_odometry.n_f: [1, 2, 3]
seeds: {range: 20}                            # 0..19; or {range: 20, start: 100}; or [0, 1, 5]
```

The cells are the Cartesian product of the grid values and the seeds (grid keys in file
order, seeds last); a seed sets the experiment's ``seed``. A grid value may be a whole section
(``backend: [{name: isam2}, {name: odometry_only, source: wheels}]``). Each cell's experiment is
validated by ``hullslam.sweep`` against ``ExperimentConfig``; this schema checks the shape.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from hullslam.config.base import StrictModel

DOTTED_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
SEED_MAX = 2**32 - 1  # ExperimentConfig.seed's bound


def overlaps(a: str, b: str) -> bool:
    """Whether setting dotted key ``a`` and ``b`` touch the same value (equal, or one is a
    section holding the other: ``backend`` and ``backend.name``)."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


class SeedRange(StrictModel):
    """``range`` consecutive seeds from ``start``."""

    range: int = Field(ge=1, le=100_000)
    start: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _bounded(self) -> SeedRange:
        if self.start + self.range - 1 > SEED_MAX:
            raise ValueError(f"the last seed must be at most {SEED_MAX}")
        return self


class SweepConfig(StrictModel):
    """A base experiment times a grid of dotted overrides times seeds."""

    name: str = Field("sweep", min_length=1, max_length=100)
    base: Path  # the experiment YAML, relative to the sweep file's folder
    grid: dict[str, list[Any]] = {}
    seeds: list[int] | SeedRange | None = None

    @field_validator("grid")
    @classmethod
    def _grid(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        keys = list(grid)
        for i, key in enumerate(keys):
            if not DOTTED_KEY.match(key):
                raise ValueError(f"'{key}' is not a dotted key like frontend.sonar_odometry.n_f")
            values = grid[key]
            if not values:
                raise ValueError(f"{key}: give at least one value")
            texts = [json.dumps(v, sort_keys=True, default=str) for v in values]
            if len(set(texts)) < len(texts):
                raise ValueError(f"{key}: a value is listed twice")
            for other in keys[:i]:
                if overlaps(key, other):
                    raise ValueError(f"{key} and {other} set the same value; keep one")
        return grid

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, seeds: list[int] | SeedRange | None) -> list[int] | SeedRange | None:
        if isinstance(seeds, list):
            if not seeds:
                raise ValueError("give at least one seed, or leave seeds out")
            if len(set(seeds)) < len(seeds):
                raise ValueError("a seed is listed twice")
            if min(seeds) < 0 or max(seeds) > SEED_MAX:
                raise ValueError(f"seeds must be within 0..{SEED_MAX}")
        return seeds

    @model_validator(mode="after")
    def _seed_once(self) -> SweepConfig:
        if self.seeds is not None and any(overlaps(k, "seed") for k in self.grid):
            raise ValueError("grid.seed: the seeds are set by 'seeds'; keep one of the two")
        return self

    def seed_values(self) -> list[int] | None:
        """The seeds in order, or None when the sweep sets none."""
        if isinstance(self.seeds, SeedRange):
            return list(range(self.seeds.start, self.seeds.start + self.seeds.range))
        return self.seeds
