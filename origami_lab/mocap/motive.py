"""OptiTrack Motive CSV exports: :func:`read_motive_csv` and :func:`write_motive_csv`.

Positions and marker errors come out in metres, converted from the file's Length Units
(columns kept in ``MotiveTake.extra`` stay in the file's units). The layout read and
written is described in the :mod:`origami_lab.mocap` package docstring.
:class:`MocapFileError` is shared with :mod:`origami_lab.mocap.tracker`.
"""

from __future__ import annotations

import codecs
import csv
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Metres per Motive ``Length Units`` value.
LENGTH_UNITS = {"Millimeters": 1e-3, "Centimeters": 1e-2, "Meters": 1.0}


_HEADER_LABELS = ("Type", "Name", "ID", "Parent")
_META_ORDER = (
    "Format Version",
    "Take Name",
    "Take Notes",
    "Capture Frame Rate",
    "Export Frame Rate",
    "Capture Start Time",
    "Capture Start Frame",
    "Total Frames in Take",
    "Total Exported Frames",
    "Rotation Type",
    "Length Units",
    "Coordinate Space",
)
_ERROR_NAMES = ("Mean Marker Error", "Error Per Marker")


class MocapFileError(ValueError):
    """A motion-capture file that cannot be read; names the file and the row (1-based)."""

    def __init__(self, path, row: int | None, message: str):
        self.path = str(path)
        self.row = row
        where = f"{self.path}: row {row}: " if row is not None else f"{self.path}: "
        super().__init__(where + message)


# --------------------------------------------------------------------------- data objects


@dataclass(frozen=True, eq=False)
class RigidBody:
    """One rigid body of a take; N frames.

    Attributes
    ----------
    position : ndarray
        Pivot position [m], shape (N, 3); NaN rows where it was not tracked.
    rotation : ndarray
        Orientation quaternion (x, y, z, w), shape (N, 4), scalar last as in
        :meth:`scipy.spatial.transform.Rotation.from_quat`.
    mean_marker_error : ndarray or None
        Mean distance between the body's markers and their expected places [m], shape (N,);
        None when the export had no quality statistics. Assumption: the file gives it in
        its Length Units, like the positions (Motive's documentation does not say).
    markers : dict of str to ndarray
        Rigid Body Marker columns: where the body expects each marker [m], (N, 3).
    marker_quality : dict of str to ndarray
        Marker Quality of each rigid body marker, 0 (unstable) to 1, shape (N,).
    """

    position: np.ndarray
    rotation: np.ndarray
    mean_marker_error: np.ndarray | None = None
    markers: Mapping[str, np.ndarray] = field(default_factory=dict)
    marker_quality: Mapping[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class MotiveTake:
    """A Motive take: N frames of rigid bodies and markers, every length in metres.

    Attributes
    ----------
    time : ndarray
        Time of each frame from the start of the take [s], shape (N,).
    frame : ndarray
        Frame number, integers, shape (N,).
    frame_rate : float
        Export frame rate [Hz].
    rigid_bodies : dict of str to RigidBody
    markers : dict of str to ndarray
        Marker positions [m], shape (N, 3), NaN where occluded.
    meta : dict of str to str
        The key/value first row as written (``"Length Units": "Millimeters"``, …).
    ids : dict of (str, str) to str
        The ID row, by (type, name).
    extra : dict of (str, str, str) to ndarray
        Columns the take has no field for, by (type, name, quantity), shape (N, k), in the
        file's own units (not converted). Not written back by :func:`write_motive_csv`.
    path : str or None
        The file it was read from.
    """

    time: np.ndarray
    frame: np.ndarray
    frame_rate: float
    rigid_bodies: Mapping[str, RigidBody] = field(default_factory=dict)
    markers: Mapping[str, np.ndarray] = field(default_factory=dict)
    meta: Mapping[str, str] = field(default_factory=dict)
    ids: Mapping[tuple[str, str], str] = field(default_factory=dict)
    extra: Mapping[tuple[str, str, str], np.ndarray] = field(default_factory=dict)
    path: str | None = None

    def __len__(self) -> int:
        return len(self.time)


# --------------------------------------------------------------------------- file helpers


def _read_text(path: Path) -> str:
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise MocapFileError(path, None, "is a folder, not a file") from None
    except OSError as e:
        raise MocapFileError(path, None, f"cannot read it ({e.strerror or e})") from None
    if data[:2] in (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE):  # Excel's "Unicode text"
        return data.decode("utf-16")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")


def _to_float(cells: list[list[str]], rows: list[int], labels: list[str], path) -> np.ndarray:
    """Cells (blank = NaN) to a float array; a bad cell raises naming its row and column."""
    table = np.array(cells, dtype=str).reshape(len(cells), len(labels))
    table = np.char.strip(table)
    blank = table == ""
    table = np.where(blank, "nan", table)  # a new array: "nan" may not fit the old width
    try:
        values = table.astype(float)
    except ValueError:
        values = None
    if values is not None:
        bad = np.argwhere(~np.isfinite(values) & ~blank)  # "inf" or "nan" written out
        if not bad.size:
            return values
        r, c = bad[0]
        raise MocapFileError(path, rows[r], f"{str(table[r, c])!r} in column {c + 1} ({labels[c]}) "
                             "is not a finite number (leave a cell blank for a gap)")  # fmt: skip
    for r, row in enumerate(table):
        for c, cell in enumerate(row):
            try:
                float(cell)
            except ValueError:
                raise MocapFileError(
                    path, rows[r], f"{str(cell)!r} in column {c + 1} ({labels[c]}) is not a number"
                ) from None
    raise AssertionError("unreachable: astype failed but every cell parsed")  # pragma: no cover


# --------------------------------------------------------------------------- Motive reader


def _parse_meta(cells: list[str], path, row: int) -> dict[str, str]:
    if not cells or cells[0].strip() != "Format Version":
        got = cells[0] if cells else ""
        raise MocapFileError(
            path,
            row,
            f"expected the key/value row starting with 'Format Version', got {got!r} (not a "
            "Motive CSV export; a Tracker data file is read by read_tracker)",
        )
    cells = [c.strip() for c in cells] + [""]
    return {k: v for k, v in zip(cells[0:-1:2], cells[1::2], strict=False) if k}


def _meta_number(meta: dict[str, str], key: str, path, row: int) -> float:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        raise MocapFileError(
            path, row, f"'{key}' should be a number, got {meta.get(key)!r}"
        ) from None


#: Rows read, at most, before the 'Frame,Time (Seconds)' row (a take has about 8).
_MAX_HEADER_ROWS = 64
#: Data rows converted at a time: the text of only so many rows is held as Python strings.
_BLOCK_ROWS = 1024


def _csv_records(text: str, path):
    """(line number, cells) of each CSV record of ``text``, one at a time."""

    def lines():
        start, n = 0, len(text)
        while start < n:
            end = text.find("\n", start)
            end = n if end < 0 else end + 1
            yield text[start:end]
            start = end

    reader = csv.reader(lines())
    try:
        for cells in reader:
            yield reader.line_num, cells
    except csv.Error as err:
        raise MocapFileError(path, reader.line_num, f"not a CSV file ({err})") from None


def _data_rows(records, width: int, labels: list[str], path) -> tuple[np.ndarray, np.ndarray]:
    """The non-blank data rows of ``records`` as floats (N, width), block by block, and
    their line numbers (N,); a short or long row raises naming it."""
    blocks, numbers = [], []
    cells: list[list[str]] = []
    rows: list[int] = []

    def convert():
        blocks.append(_to_float(cells, rows, labels, path).reshape(len(rows), width))
        numbers.append(np.array(rows, dtype=np.int64))
        cells.clear()
        rows.clear()

    for r, row in records:
        if not any(x.strip() for x in row):
            continue
        if len(row) < width:
            raise MocapFileError(path, r, f"short row: {len(row)} cells, expected {width}")
        if any(x.strip() for x in row[width:]):
            raise MocapFileError(path, r, f"long row: {len(row)} cells, expected {width}")
        cells.append(row[:width])
        rows.append(r)
        if len(rows) == _BLOCK_ROWS:
            convert()
    if rows or not blocks:
        convert()
    if len(blocks) == 1:
        return blocks[0], numbers[0]
    return np.concatenate(blocks), np.concatenate(numbers)


def _find_headers(records, start: int, path, version: str):
    """Scan the header rows after the key/value row; return (labelled rows, quantity, axis).

    Two layouts: from format 1.23 on, ``,Type``, ``,Name``, ``,ID`` (``,Parent``) rows
    labelled in their second cell and one unlabelled quantity row; in format 1.21 all four
    (type, name, ID, quantity) unlabelled, in that order.
    """
    labelled: dict[str, list[str]] = {}
    unlabelled: list[list[str]] = []
    for i in range(start, len(records)):
        row, cells = records[i]
        first = cells[0].strip() if cells else ""
        second = cells[1].strip() if len(cells) > 1 else ""
        if not any(c.strip() for c in cells):
            continue
        if first == "Frame":
            if second not in ("Time (Seconds)", "Time"):  # Motive's only unit (1.21: "Time")
                raise MocapFileError(
                    path, row, f"expected 'Time (Seconds)' after 'Frame', got {second!r}"
                )
            if not labelled and len(unlabelled) == 4:  # format 1.21
                labelled = dict(zip(("Type", "Name", "ID"), unlabelled, strict=False))
                unlabelled = unlabelled[3:]
            if len(unlabelled) > 1 or (not labelled and unlabelled):
                raise MocapFileError(
                    path, row, f"{len(unlabelled)} header rows starting ',,' before it, in "
                    f"format {version or '?'}: not a layout this reader knows (format 1.21: "
                    "four, for type, name, ID and quantity; 1.23 and later: one, for the "
                    "quantity, after ',Type', ',Name', ',ID' rows)",
                )  # fmt: skip
            for label in ("Type", "Name"):
                if label not in labelled:
                    raise MocapFileError(
                        path, row, f"missing the ',{label},…' header row before it"
                    )
            if not unlabelled:
                raise MocapFileError(
                    path, row, "missing the ',,Rotation/Position,…' header row before it"
                )
            return labelled, unlabelled[0], cells, i
        if first == "" and second in _HEADER_LABELS:
            if second in labelled:
                raise MocapFileError(path, row, f"a second ',{second},…' header row")
            labelled[second] = cells
        elif first == "" and second == "":
            unlabelled.append(cells)
        else:
            raise MocapFileError(
                path,
                row,
                f"unexpected header row starting {first!r}, {second!r}; expected ',Type', "
                "',Name', ',ID', ',Parent', ',,Rotation/Position' or 'Frame,Time (Seconds)'",
            )
    last = records[-1][0] if records else 1
    raise MocapFileError(path, last, "no 'Frame,Time (Seconds),…' header row in the file")


def _group_columns(types, names, quantities, axes):
    """Columns 2… grouped by (type, name, quantity) → list of (column, axis)."""
    groups: dict[tuple[str, str, str], list[tuple[int, str]]] = {}
    for c in range(2, len(types)):
        key = (types[c].strip(), names[c].strip(), quantities[c].strip())
        if key == ("", "", ""):
            continue
        groups.setdefault(key, []).append((c, axes[c].strip()))
    return groups


def _axes(values, cols, want, what, path, row):
    found = dict((axis, c) for c, axis in cols)
    missing = [a for a in want if a not in found]
    if missing:
        raise MocapFileError(path, row, f"{what} has no column for axis {', '.join(missing)}")
    return values[:, [found[a] for a in want]]


def read_motive_csv(path) -> MotiveTake:
    """Read an OptiTrack Motive CSV export (format 1.21, or 1.23 and later; header
    information on).

    Parameters
    ----------
    path : str or Path
        The ``.csv`` file.

    Returns
    -------
    MotiveTake
        Times [s], frames, rigid bodies (position [m], quaternion x y z w, mean marker
        error [m]), markers [m]; blank cells (occlusions) are NaN.

    Raises
    ------
    MocapFileError
        A ``ValueError`` naming the file and the row: missing header rows, a short row, a
        cell that is not a number, unknown length units, a rotation type other than
        Quaternion.

    Notes
    -----
    The data rows are converted a block at a time, so reading takes about 3 times the
    file's size in memory (the text and the arrays; it was 21 times when every cell was
    first held as a Python string).
    """
    path = Path(path)
    stream = _csv_records(_read_text(path), path)
    records, filled = [], 0  # the rows down to the 'Frame' row; the data rows stream below
    for record in stream:
        records.append(record)
        filled += any(x.strip() for x in record[1])
        if (record[1] and record[1][0].strip() == "Frame") or filled > _MAX_HEADER_ROWS:
            break
    start = next((i for i, (_, c) in enumerate(records) if any(x.strip() for x in c)), None)
    if start is None:
        raise MocapFileError(path, None, "the file is empty")
    meta_row = records[start][0]
    meta = _parse_meta(records[start][1], path, meta_row)
    units = meta.get("Length Units", "")
    if units not in LENGTH_UNITS:
        raise MocapFileError(
            path, meta_row, f"unknown Length Units {units!r}, expected one of {list(LENGTH_UNITS)}"
        )
    if meta.get("Rotation Type", "").lower() != "quaternion":
        raise MocapFileError(
            path,
            meta_row,
            f"Rotation Type {meta.get('Rotation Type')!r} is not supported; export with "
            "Rotation Type Quaternion",
        )
    rate_key = "Export Frame Rate" if "Export Frame Rate" in meta else "Capture Frame Rate"
    frame_rate = _meta_number(meta, rate_key, path, meta_row)
    if not 0 < frame_rate < np.inf:
        raise MocapFileError(path, meta_row, f"'{rate_key}' must be > 0 Hz, got {frame_rate:g}")

    version = meta.get("Format Version", "")
    labelled, quantity, axis_row, axis_index = _find_headers(records, start + 1, path, version)
    header = [labelled["Type"], labelled["Name"], labelled.get("ID", []), quantity, axis_row]
    width = max(len(h) for h in header)
    types, names, ids, quantities, axes = (h + [""] * (width - len(h)) for h in header)

    labels = ["Frame", "Time"] + [
        f"{names[c]} {quantities[c]} {axes[c]}".strip() for c in range(2, width)
    ]
    values, rows = _data_rows(stream, width, labels, path)
    if not len(rows):
        raise MocapFileError(path, records[axis_index][0], "no data rows after this header row")
    for col, what in ((0, "frame number"), (1, "time")):
        bad = np.flatnonzero(~np.isfinite(values[:, col]))
        if bad.size:
            raise MocapFileError(path, rows[bad[0]], f"the {what} is blank")
    frame = values[:, 0]
    bad = np.flatnonzero(frame != np.round(frame))
    if bad.size:
        raise MocapFileError(path, rows[bad[0]], f"frame number {frame[bad[0]]} is not an integer")
    bad = np.flatnonzero(np.diff(values[:, 1]) <= 0)
    if bad.size:
        i = bad[0]
        raise MocapFileError(path, rows[i + 1], f"time {values[i + 1, 1]:g} s is not after row "
                             f"{rows[i]}'s {values[i, 1]:g} s")  # fmt: skip
    total = meta.get("Total Exported Frames", "")
    if total.isdigit() and (len(total) > 18 or int(total) != len(rows)):
        warnings.warn(f"{path}: {len(rows)} data rows, but the header says Total Exported "
                      f"Frames = {total}: the file may be cut short", stacklevel=2)  # fmt: skip

    axis_row_number = records[axis_index][0]
    take = _assemble(
        values,
        _group_columns(types, names, quantities, axes),
        LENGTH_UNITS[units],
        path,
        axis_row_number,
    )
    id_of = {(types[c].strip(), names[c].strip()): ids[c].strip() for c in range(2, width)}
    return MotiveTake(
        time=values[:, 1].copy(),
        frame=frame.astype(np.int64),
        frame_rate=frame_rate,
        meta=meta,
        ids=id_of,
        path=str(path),
        **take,
    )


def _assemble(values, groups, metres, path, row) -> dict:
    """Sort the column groups into rigid bodies, their markers, free markers and extras."""
    bodies: dict[str, dict] = {}
    markers: dict[str, np.ndarray] = {}
    extra: dict[tuple[str, str, str], np.ndarray] = {}
    body_order: list[str] = []

    def body(name):
        if name not in bodies:
            bodies[name] = {"markers": {}, "marker_quality": {}}
            body_order.append(name)
        return bodies[name]

    def owner(marker_name):
        prefix = marker_name.split(":")[0]
        if prefix in bodies:
            return bodies[prefix]
        if not body_order:
            raise MocapFileError(path, row, f"Rigid Body Marker {marker_name!r} has no rigid body")
        return bodies[body_order[-1]]

    for (kind, name, qty), cols in groups.items():
        what = f"{kind} {name!r} {qty}"
        if kind == "Rigid Body" and qty == "Rotation":
            body(name)["rotation"] = _axes(values, cols, "XYZW", what, path, row)
        elif kind == "Rigid Body" and qty == "Position":
            body(name)["position"] = _axes(values, cols, "XYZ", what, path, row) * metres
        elif kind == "Rigid Body" and qty in _ERROR_NAMES:
            body(name)["mean_marker_error"] = values[:, cols[0][0]] * metres
        elif kind == "Rigid Body Marker" and qty == "Position":
            owner(name)["markers"][name] = _axes(values, cols, "XYZ", what, path, row) * metres
        elif kind == "Rigid Body Marker" and qty == "Marker Quality":
            owner(name)["marker_quality"][name] = values[:, cols[0][0]]
        elif kind == "Marker" and qty == "Position":
            markers[name] = _axes(values, cols, "XYZ", what, path, row) * metres
        else:
            extra[(kind, name, qty)] = values[:, [c for c, _ in cols]]
    rigid = {}
    for name in body_order:
        parts = bodies[name]
        for need in ("rotation", "position"):
            if need not in parts:
                raise MocapFileError(path, row, f"Rigid Body {name!r} has no {need} columns")
        rigid[name] = RigidBody(**parts)
    return {"rigid_bodies": rigid, "markers": markers, "extra": extra}


# --------------------------------------------------------------------------- Motive writer


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in re.findall(r"\d+", text)) or (0,)


def write_motive_csv(
    path,
    take: MotiveTake,
    *,
    length_units: str | None = None,
    float_format: str = "%.6f",
    format_version: str | None = None,
) -> None:
    """Write a take as a Motive CSV export that :func:`read_motive_csv` (and Motive's own
    readers) accept; the single writer of the kit, used by the rig simulator too.

    Parameters
    ----------
    path : str or Path
    take : MotiveTake
        Lengths in metres; NaN is written as a blank cell (an occlusion).
    length_units : {"Millimeters", "Centimeters", "Meters"}, optional
        Units in the file; default the take's ``meta["Length Units"]``, else Meters.
    float_format : str
        printf format of every number but the frame; ``"%.6f"`` as Motive writes,
        ``"%.17g"`` for an exact round trip.
    format_version : str, optional
        Default the take's ``meta["Format Version"]``, else ``"1.23"``; from 1.24 on a
        ``,Parent,…`` row (blank) is written after the ID row.

    Raises
    ------
    ValueError
        Arrays of the wrong shape, unknown length units.
    """
    units = length_units or take.meta.get("Length Units", "Meters")
    if units not in LENGTH_UNITS:
        raise ValueError(f"length_units must be one of {list(LENGTH_UNITS)}, got {units!r}")
    version = format_version or take.meta.get("Format Version", "1.23")
    n = _check_take(take)
    scale = 1.0 / LENGTH_UNITS[units]

    header: list[tuple[str, str, str, str, str]] = []
    blocks: list[np.ndarray] = []

    def add(kind, name, qty, axes, block):
        ident = take.ids.get((kind, name), default_ids.get((kind, name), ""))
        header.extend((kind, name, ident, qty, a) for a in axes)
        blocks.append(np.asarray(block, dtype=float).reshape(n, len(axes)))

    default_ids = {}
    for i, (name, rb) in enumerate(take.rigid_bodies.items()):
        default_ids[("Rigid Body", name)] = str(i + 1)
        for k, marker in enumerate(rb.markers):
            default_ids[("Rigid Body Marker", marker)] = f"{i + 1}:{k + 1}"
    for k, name in enumerate(take.markers):
        default_ids[("Marker", name)] = str(k + 1)

    for name, rb in take.rigid_bodies.items():
        add("Rigid Body", name, "Rotation", "XYZW", rb.rotation)
        add("Rigid Body", name, "Position", "XYZ", np.asarray(rb.position) * scale)
        if rb.mean_marker_error is not None:
            error = np.asarray(rb.mean_marker_error) * scale
            add("Rigid Body", name, "Mean Marker Error", [""], error)
        for marker, xyz in rb.markers.items():
            add("Rigid Body Marker", marker, "Position", "XYZ", np.asarray(xyz) * scale)
            if marker in rb.marker_quality:
                add("Rigid Body Marker", marker, "Marker Quality", [""], rb.marker_quality[marker])
    for name, xyz in take.markers.items():
        add("Marker", name, "Position", "XYZ", np.asarray(xyz) * scale)

    values = np.hstack([np.asarray(take.time, float)[:, None], *blocks])
    text = np.char.mod(float_format, values)
    text[np.isnan(values)] = ""
    frames = np.asarray(take.frame).astype(np.int64).astype(str)

    meta = _meta_row(take, n, units, version)
    kinds, names, ids, qtys, axes = ([h[i] for h in header] for i in range(5))
    rows = [
        meta,
        [],
        ["", "Type", *kinds],
        ["", "Name", *names],
        ["", "ID", *ids],
    ]
    if _version(version) >= (1, 24):
        rows.append(["", "Parent", *[""] * len(kinds)])
    rows += [["", "", *qtys], ["Frame", "Time (Seconds)", *axes]]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerows(rows)
        writer.writerows([fr, *cells] for fr, cells in zip(frames, text.tolist(), strict=True))


def _meta_row(take: MotiveTake, n: int, units: str, version: str) -> list[str]:
    meta = {
        "Format Version": version,
        "Take Name": "origami_lab take",
        "Take Notes": "",
        "Capture Frame Rate": f"{take.frame_rate:.6f}",
        "Export Frame Rate": f"{take.frame_rate:.6f}",
        "Capture Start Time": "",
        "Capture Start Frame": str(int(take.frame[0])) if n else "0",
        "Total Frames in Take": str(n),
        "Total Exported Frames": str(n),
        "Rotation Type": "Quaternion",
        "Length Units": units,
        "Coordinate Space": "Global",
    }
    keep = ("Take Name", "Take Notes", "Capture Frame Rate", "Capture Start Time")
    keep += ("Capture Start Frame", "Total Frames in Take", "Coordinate Space")
    meta.update({k: v for k, v in take.meta.items() if k in keep})
    meta.update({k: v for k, v in take.meta.items() if k not in meta})
    return [cell for pair in meta.items() for cell in pair]


def _check_take(take: MotiveTake) -> int:
    n = len(np.asarray(take.time))
    if np.shape(take.time) != (n,) or np.shape(take.frame) != (n,):
        raise ValueError(
            f"time and frame must both have shape (N,), got {np.shape(take.time)} and "
            f"{np.shape(take.frame)}"
        )
    if not take.rigid_bodies and not take.markers:
        raise ValueError("the take has no rigid body and no marker: nothing to write")
    want = {"position": (n, 3), "rotation": (n, 4), "mean_marker_error": (n,)}
    for name, rb in take.rigid_bodies.items():
        for attr, shape in want.items():
            value = getattr(rb, attr)
            if value is not None and np.shape(value) != shape:
                raise ValueError(
                    f"rigid body {name!r}: {attr} must have shape {shape}, got {np.shape(value)}"
                )
        for marker, xyz in rb.markers.items():
            if np.shape(xyz) != (n, 3):
                raise ValueError(
                    f"rigid body marker {marker!r} must be (N, 3) = {(n, 3)}, got {np.shape(xyz)}"
                )
    for name, xyz in take.markers.items():
        if np.shape(xyz) != (n, 3):
            raise ValueError(f"marker {name!r} must have shape {(n, 3)}, got {np.shape(xyz)}")
    return n
