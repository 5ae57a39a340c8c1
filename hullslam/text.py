"""Small helpers for the text users read: counts with the right plural."""

from __future__ import annotations


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``1 run``, ``2 runs``, ``0 runs``; ``plural`` for nouns that do not take an s."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"
