"""Small value types shared across layers."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """One number with its unit, as written to metrics.json."""

    value: float | int | None
    unit: str
