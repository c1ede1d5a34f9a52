"""Tracker (Open Source Physics) data exports: :func:`read_tracker` and :func:`write_tracker`.

Values stay in Tracker's own units (as set in Tracker, usually m and s).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from origami_lab.mocap.motive import MocapFileError, _read_text, _to_float

_NUMBER_START = re.compile(r"^\s*[-+]?(\d|[.,]\d)")


def _split(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return line.split()
    return next(csv.reader([line], delimiter=delimiter))


def read_tracker(path) -> dict[str, dict[str, np.ndarray]]:
    """Read a Tracker (Open Source Physics) data export.

    The layout Tracker writes (File ▸ Export ▸ Data): optional ``#`` lines (``#multi:``),
    a row of track names (``mass A``), a row of column names (``t``, ``x``, ``y``, …),
    then numbers. Several tracks side by side put each name above its first column;
    columns left of the first name (usually ``t``) belong to every track. The delimiter
    (tab, semicolon, comma, or spaces) is sniffed from the column-name row, and decimal
    commas (``0,033``) are read when the delimiter is not a comma.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        ``{track: {column: ndarray (N,)}}``, blank cells as NaN, values in the units set
        in Tracker (usually m and s). Without a track-name row the track is named after
        the file.

    Raises
    ------
    MocapFileError
        A ``ValueError`` naming the file and the row (short row, cell that is not a
        number, no column-name row, …).
    """
    path = Path(path)
    lines = list(enumerate(_read_text(path).splitlines(), start=1))
    content = [(r, s) for r, s in lines if s.strip() and not s.lstrip().startswith("#")]
    if content and content[0][1].lstrip('"').startswith("Format Version"):
        raise MocapFileError(path, content[0][0], "this is an OptiTrack Motive export, not a "
                             "Tracker one: read it with read_motive_csv")  # fmt: skip
    first = next((i for i, (_, s) in enumerate(content) if _NUMBER_START.match(s)), None)
    if first is None:
        raise MocapFileError(path, None, "no numeric data rows")
    if first == 0:
        raise MocapFileError(path, content[0][0], "data starts before a column-name row (t, x, …)")
    col_row, col_line = content[first - 1]
    delimiter = next((d for d in "\t;," if d in col_line), None)
    columns = _split(col_line, delimiter)
    while columns and not columns[-1].strip():
        columns.pop()
    columns = [c.strip() for c in columns]
    if "" in columns:
        raise MocapFileError(path, col_row, f"column {columns.index('') + 1} has no name")
    width = len(columns)

    starts = [(0, path.stem)]
    if first >= 2:
        starts = _track_starts(content[first - 2], delimiter, width, path)
    tracks = _assign_columns(starts, columns, path, col_row)

    data = content[first:]
    cells = []
    for r, line in data:
        row = _split(line, delimiter)
        if len(row) < width:
            raise MocapFileError(path, r, f"short row: {len(row)} cells, expected {width}")
        if any(c.strip() for c in row[width:]):
            raise MocapFileError(path, r, f"long row: {len(row)} cells, expected {width}")
        cells.append(row[:width])
    if delimiter != "," and any(re.search(r"\d,\d", c) for row in cells for c in row):
        cells = [[c.replace(",", ".") for c in row] for row in cells]
    values = _to_float(cells, [r for r, _ in data], columns, path)
    return {name: {columns[c]: values[:, c].copy() for c in cols} for name, cols in tracks.items()}


def write_tracker(path, tracks: Mapping[str, Mapping[str, np.ndarray]], t) -> None:
    """Write point tracks as a Tracker multi-track data export (tab-delimited).

    The layout :func:`read_tracker` reads and Tracker writes: ``#multi:``, a row of
    track names above each track's first column, the column names (a shared ``t``, then
    each track's own columns), then one row per frame; NaN becomes a blank cell.

    Parameters
    ----------
    path : str or Path
    tracks : mapping
        ``{track: {column: (N,) array}}``, e.g. ``{"mass A": {"x": …, "y": …}}``.
    t : (N,) array
        Frame times [s], shared by every track.
    """
    t = np.asarray(t, dtype=float)
    names, columns, blocks = [""], ["t"], [t[:, None]]
    for track, cols in tracks.items():
        if not cols:
            raise ValueError(f"track {track!r} has no columns")
        for k, (col, values) in enumerate(cols.items()):
            values = np.asarray(values, dtype=float)
            if values.shape != t.shape:
                raise ValueError(
                    f"track {track!r} column {col!r} has shape {values.shape}, expected {t.shape}"
                )
            names.append(track if k == 0 else "")
            columns.append(col)
            blocks.append(values[:, None])
    table = np.hstack(blocks)
    rows = ["#multi:", "\t".join(names), "\t".join(columns)]
    rows += ["\t".join("" if np.isnan(v) else f"{v:.9E}" for v in row) for row in table]
    Path(path).write_text("\n".join(rows) + "\n", encoding="utf-8")


def _track_starts(record, delimiter, width, path):
    row, line = record
    if delimiter is None:
        name = line.strip()
        if re.search(r"\S\s{2,}\S", name):
            raise MocapFileError(
                path,
                row,
                "several track names in a space-delimited file are ambiguous; "
                "export with tabs, commas or semicolons",
            )
        return [(0, name)]
    starts = [(c, n.strip()) for c, n in enumerate(_split(line, delimiter)) if n.strip()]
    for c, name in starts:
        if c >= width:
            raise MocapFileError(path, row, f"track name {name!r} is beyond the {width} columns")
    names = [n for _, n in starts]
    if len(set(names)) != len(names):
        raise MocapFileError(path, row, f"repeated track names in {names}")
    return starts or [(0, path.stem)]


def _assign_columns(starts, columns, path, row) -> dict[str, list[int]]:
    shared = list(range(starts[0][0]))
    bounds = [c for c, _ in starts[1:]] + [len(columns)]
    tracks = {}
    for (begin, name), end in zip(starts, bounds, strict=True):
        cols = shared + list(range(begin, end))
        names = [columns[c] for c in cols]
        twice = {n for n in names if names.count(n) > 1}
        if twice:
            raise MocapFileError(path, row, f"track {name!r} has column {sorted(twice)[0]!r} twice")
        tracks[name] = cols
    return tracks
