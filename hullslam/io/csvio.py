"""Small, strict CSV tables of numbers: a header row, then one float per column and row.

An empty cell is a missing reading (read as NaN: an encoder that dropped out); anything else
that is not a finite number is an error naming the file, the row and the column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from hullslam import HullSlamError


def read_table(path: Path, required: tuple[str, ...], optional: tuple[str, ...] = (),
               allow_missing: tuple[str, ...] = (), increasing: str | None = "t"
               ) -> dict[str, np.ndarray]:
    """Read the named columns of a numeric CSV file.

    Args:
        path: the file.
        required: columns that must be in the header.
        optional: columns read when present.
        allow_missing: columns where an empty cell (a missing reading) is allowed.
        increasing: a column that must increase strictly from row to row.

    Returns:
        Column name -> float array (N,). Row numbers in errors count the header as row 1.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise HullSlamError(f"{path}: cannot read ({exc.strerror})") from None
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        raise HullSlamError(f"{path}: empty file, expected a header {','.join(required)}")
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise HullSlamError(f"{path}: header lacks column(s) {', '.join(missing)}; "
                            f"expected {','.join(required)}")
    wanted = [c for c in (*required, *optional) if c in header]
    idx = [header.index(c) for c in wanted]
    table = _fast_parse(text, len(header), idx, wanted)
    if table is None:
        table = _checked_parse(path, reader, header, wanted, idx, allow_missing)
    if increasing is not None and increasing in table:
        steps = np.diff(table[increasing])
        if np.any(steps <= 0):
            bad = int(np.argmax(steps <= 0)) + 3
            raise HullSlamError(f"{path}: row {bad}: {increasing} does not increase "
                                f"(non-monotonic time)")
    return table


def _fast_parse(text: str, n_columns: int, idx: list[int], wanted: list[str]
                ) -> dict[str, np.ndarray] | None:
    """numpy's parser for the common case of a clean file; None sends it to the checked path."""
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError:
        return None
    if data.shape[0] and (data.shape[1] != n_columns or not np.all(np.isfinite(data))):
        return None
    if not data.shape[0]:
        data = np.zeros((0, n_columns))
    return {name: data[:, i].copy() for name, i in zip(wanted, idx, strict=True)}


def _checked_parse(path: Path, reader, header: list[str], wanted: list[str], idx: list[int],
                   allow_missing: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Cell by cell, to accept missing readings and to name the row and column of a bad one."""
    rows = list(reader)
    cells = np.full((len(rows), len(wanted)), np.nan)
    for r, row in enumerate(rows):
        if len(row) != len(header):
            raise HullSlamError(f"{path}: row {r + 2}: {len(row)} fields, the header has "
                                f"{len(header)}")
        for c, (name, i) in enumerate(zip(wanted, idx, strict=True)):
            cell = row[i].strip()
            if cell == "" and name in allow_missing:
                continue
            try:
                value = float(cell)
            except ValueError:
                raise HullSlamError(f"{path}: row {r + 2}, column {name}: "
                                    f"'{cell}' is not a number") from None
            if not np.isfinite(value):
                raise HullSlamError(f"{path}: row {r + 2}, column {name}: {cell} is not finite")
            cells[r, c] = value
    return {name: cells[:, c] for c, name in enumerate(wanted)}


def write_table(path: Path, columns: dict[str, np.ndarray], fmt: str | list[str] = "%.9g"
                ) -> None:
    """Write columns as CSV with a header; NaN is written as an empty cell."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    buf = io.StringIO()
    if data.size:
        np.savetxt(buf, data, fmt=fmt, delimiter=",")
    body = buf.getvalue().replace("nan", "")  # only numbers here: NaN -> empty cell
    path.write_text(",".join(names) + "\n" + body, encoding="utf-8")


def write_rows(path: Path, header: list[str], rows: list[list[object]]) -> None:
    """Write a CSV of mixed text and numbers (truth tables such as object visibility)."""
    with path.open("w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)
