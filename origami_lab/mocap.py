r"""Motion capture: read the reference, put it on the kit's clock and frame, score the path.

The paper checks its reconstructed end-effector path against an OptiTrack motion-capture
system (Sec. III-C, Fig. 5B) and calibrates the tendons against 10 markers followed in the
Tracker video-analysis software (Sec. III-B). This module reads both kinds of file and does
the three steps a comparison needs:

1. **Files.** :func:`read_motive_csv` / :func:`write_motive_csv` for OptiTrack Motive CSV
   exports (format 1.21, and 1.23 and later), :func:`read_tracker` for Tracker (Open Source Physics)
   data exports. Motive lengths come out in metres (converted from the file's Length
   Units); a Tracker export does not say its units, so :func:`read_tracker` returns
   Tracker's own units, as set in Tracker (usually m and s): convert them yourself.
2. **Time.** :func:`align_time`: the two recordings start at different moments; the delay
   is the peak of their normalized cross-correlation, refined below one sample by a
   parabola through the peak and its two neighbours.
3. **Frame.** :func:`register`: the rigid motion (and optionally the scale) that best maps
   one point set onto the other in the least-squares sense (Kabsch / Umeyama)::

       min over R, t, s of  Σ_i ‖ s R p_i + t − q_i ‖²

   Motive's frame is Y-up; the kit's base frame is Z-up. :data:`Y_UP_TO_Z_UP` turns one
   into the other; the remaining yaw and offset are what :func:`register` finds.

Then :func:`path_errors` (RMSE, max, per axis) and :func:`plot_paths` (mm on the axes).

Motive CSV layout (as read and as written)
------------------------------------------
One key/value row (``Format Version,1.23,Take Name,…,Length Units,Millimeters,…``),
optionally a blank row, then header rows found by their first cells: ``,Type,…``,
``,Name,…``, ``,ID,…``, ``,Parent,…`` (format 1.24 and later), ``,,Rotation,…`` (the
quantity of each column), and ``Frame,Time (Seconds),X,Y,Z,W,…`` (its axis). Format 1.21
(read, not written) has the same rows without the labels: four rows starting ``,,``
(type, name, ID, quantity, in that order), and ``Frame,Time,…``. One data row per frame;
an occluded marker or an untracked rigid body leaves its cells blank (NaN here).
A rigid body has Rotation X, Y, Z, W (a quaternion, scalar last as in
:class:`scipy.spatial.transform.Rotation`), Position X, Y, Z and, with quality statistics
on, a Mean Marker Error column. Its Rigid Body Marker columns (named ``Body:Marker1``…)
are the expected marker positions, each optionally followed by a Marker Quality column;
Marker columns are markers as reconstructed.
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
from scipy.spatial.transform import Rotation

#: Metres per Motive ``Length Units`` value.
LENGTH_UNITS = {"Millimeters": 1e-3, "Centimeters": 1e-2, "Meters": 1.0}

#: Rotation taking Motive's Y-up frame (x, y up, z) to a Z-up frame: p_zup = M @ p_yup,
#: a +90° turn about x, so (x, y, z) → (x, −z, y). Which horizontal direction is which
#: depends on how the ground plane was set; :func:`register` finds that yaw.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
Y_UP_TO_Z_UP.setflags(write=False)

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


# --------------------------------------------------------------------------- Tracker reader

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


# --------------------------------------------------------------------------- time alignment


def _resample(t, x, grid):
    """x(t) linearly interpolated on ``grid``; NaN outside t and across NaN gaps."""
    out = np.full((grid.size, x.shape[1]), np.nan)
    idx = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    inside = (grid >= t[0]) & (grid <= t[-1])
    for k in range(x.shape[1]):
        ok = np.isfinite(x[:, k])
        if ok.sum() < 2:
            continue
        good = inside & ok[idx - 1] & ok[idx]
        good |= inside & np.isin(grid, t[ok])  # a sample exactly on a valid point
        out[good, k] = np.interp(grid[good], t[ok], x[ok, k])
    return out


def _as_signal(t, x, name):
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t_{name} must be 1-D with at least 3 samples, got shape {t.shape}")
    if not np.all(np.diff(t) > 0):
        raise ValueError(f"t_{name} must be strictly increasing")
    x2 = x.reshape(t.size, -1) if x.shape[:1] == t.shape else None
    if x2 is None or x.ndim > 2:
        raise ValueError(
            f"x_{name} must have shape (N,) or (N, k) with N = {t.size}, got {x.shape}"
        )
    return t, x2


def _safe_div(num, den):
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def align_time(t_a, x_a, t_b, x_b, max_lag: float, *, dt: float | None = None) -> float:
    r"""Delay of recording b behind recording a [s], by cross-correlation.

    Finds ``lag`` with :math:`x_b(t) \approx x_a(t - \text{lag})`, so ``t_b - lag`` puts b
    on a's clock. Both signals are resampled on one grid of step ``dt``, their means
    removed, and the correlation at each lag is normalized over the samples both have
    (NaN gaps count as missing, not as zero); the peak is refined below one step by a
    parabola through it and its two neighbours.

    Parameters
    ----------
    t_a, t_b : array_like
        Sample times [s], strictly increasing, shapes (N_a,), (N_b,).
    x_a, x_b : array_like
        The same quantity seen by both (a coordinate, a speed …), shape (N,) or (N, k);
        with k > 1 the correlations of the columns are summed. NaN where missing.
    max_lag : float
        Largest delay searched, either sign [s].
    dt : float, optional
        Grid step [s]; default the smaller median sample step.

    Returns
    -------
    float
        The delay [s].

    Raises
    ------
    ValueError
        Bad shapes, no overlap, or a peak at ±max_lag (the true delay may lie beyond).
    """
    t_a, x_a = _as_signal(t_a, x_a, "a")
    t_b, x_b = _as_signal(t_b, x_b, "b")
    if x_a.shape[1] != x_b.shape[1]:
        raise ValueError(
            f"x_a and x_b need the same columns, got {x_a.shape[1]} and {x_b.shape[1]}"
        )
    if not max_lag > 0:
        raise ValueError(f"max_lag must be positive, got {max_lag} s")
    step = dt or min(np.median(np.diff(t_a)), np.median(np.diff(t_b)))
    grid = np.arange(min(t_a[0], t_b[0]), max(t_a[-1], t_b[-1]) + step / 2, step)
    a, b = _resample(t_a, x_a, grid), _resample(t_b, x_b, grid)

    from scipy import signal  # here: a live kernel need not import scipy.signal

    lags = signal.correlation_lags(grid.size, grid.size)
    # Pearson correlation over the valid pairs at each lag: every sum Σ_i f(b[i]) g(a[i − lag])
    # over the pairs both have is one masked cross-correlation (gaps are left out, not zeros).
    sums = {key: np.zeros(lags.size) for key in ("n", "a", "b", "ab", "aa", "bb")}
    for k in range(a.shape[1]):
        ma, mb = np.isfinite(a[:, k]), np.isfinite(b[:, k])
        a0 = np.where(ma, a[:, k] - np.nanmean(a[:, k]), 0.0)
        b0 = np.where(mb, b[:, k] - np.nanmean(b[:, k]), 0.0)
        ma, mb = ma.astype(float), mb.astype(float)
        n = np.rint(signal.correlate(mb, ma))
        sa, sb = signal.correlate(mb, a0), signal.correlate(b0, ma)
        sums["n"] += n
        sums["ab"] += signal.correlate(b0, a0) - _safe_div(sa * sb, n)
        sums["aa"] += signal.correlate(mb, a0**2) - _safe_div(sa**2, n)
        sums["bb"] += signal.correlate(b0**2, ma) - _safe_div(sb**2, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = sums["ab"] / np.sqrt(sums["aa"] * sums["bb"])
    n_min = 0.5 * min(np.isfinite(a).sum(), np.isfinite(b).sum())
    window = np.abs(lags) <= np.ceil(max_lag / step)
    rho[~window | (sums["n"] < max(n_min, 3)) | ~np.isfinite(rho)] = -np.inf
    i = int(np.argmax(rho))
    if not np.isfinite(rho[i]):
        raise ValueError("the two recordings do not overlap enough to be aligned")
    if i == 0 or i == rho.size - 1 or not np.isfinite(rho[i - 1]) or not np.isfinite(rho[i + 1]):
        raise ValueError(
            f"correlation peak at the edge of ±max_lag = {max_lag} s; the delay may be larger"
        )
    y0, y1, y2 = rho[i - 1 : i + 2]
    delta = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return float((lags[i] + delta) * step)


# --------------------------------------------------------------------------- registration


@dataclass(frozen=True, eq=False)
class Registration:
    """A similarity transform ``q ≈ scale · R p + t`` from a source to a target frame.

    Attributes
    ----------
    rotation : ndarray
        R, shape (3, 3), a proper rotation (det +1).
    translation : ndarray
        t [m], shape (3,).
    scale : float
        s, 1 unless estimated.
    rms : float
        Root-mean-square residual over the points used [m].
    n_used : int
        Point pairs used (rows without NaN).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float = 1.0
    rms: float = 0.0
    n_used: int = 0

    def apply(self, points) -> np.ndarray:
        """Map source points (..., 3) [m] into the target frame."""
        return self.scale * np.asarray(points) @ self.rotation.T + self.translation


def register(points_src, points_dst, scale: bool = False) -> Registration:
    """Least-squares rotation, translation (and scale) mapping src onto dst.

    Kabsch's rotation (via :meth:`scipy.spatial.transform.Rotation.align_vectors`) of the
    centred point sets, Umeyama's scale ``s = Σ q'·R p' / Σ |p'|²`` when asked, then the
    translation of the centroids. Rows with a NaN in either set are left out.

    Parameters
    ----------
    points_src, points_dst : array_like
        Corresponding points [m], shape (N, 3).
    scale : bool
        Estimate a scale factor too (Umeyama); default a rigid motion (Kabsch).

    Returns
    -------
    Registration

    Raises
    ------
    ValueError
        Shapes differ or are not (N, 3); fewer than 3 valid pairs; collinear points.
    """
    p = np.asarray(points_src, dtype=float)
    q = np.asarray(points_dst, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must both be (N, 3), got {p.shape} and {q.shape}")
    ok = np.isfinite(p).all(1) & np.isfinite(q).all(1)
    p, q = p[ok], q[ok]
    if len(p) < 3:
        raise ValueError(f"need at least 3 point pairs without NaN, got {len(p)}")
    pc, qc = p - p.mean(0), q - q.mean(0)
    spread = np.linalg.svd(pc, compute_uv=False)
    if spread[1] <= 1e-9 * spread[0]:
        raise ValueError(
            "the source points are collinear; the rotation about their line is unknown"
        )
    rot = Rotation.align_vectors(qc, pc)[0].as_matrix()
    s = float(np.sum(qc * (pc @ rot.T)) / np.sum(pc**2)) if scale else 1.0
    t = q.mean(0) - s * rot @ p.mean(0)
    residual = s * p @ rot.T + t - q
    rms = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    return Registration(rotation=rot, translation=t, scale=s, rms=rms, n_used=int(ok.sum()))


def y_up_to_z_up(points) -> np.ndarray:
    """Points (..., 3) from Motive's Y-up frame to a Z-up frame with :data:`Y_UP_TO_Z_UP`."""
    return np.asarray(points, dtype=float) @ Y_UP_TO_Z_UP.T


# --------------------------------------------------------------------------- error metrics


@dataclass(frozen=True, eq=False)
class PathErrors:
    """Distances between an estimated path and the truth, over the rows both have.

    Attributes
    ----------
    rmse : float
        √(mean ‖e‖²) [m].
    max : float
        Largest ‖e‖ [m].
    rmse_axis : ndarray
        √(mean e_j²) per axis [m], shape (k,).
    n_valid : int
        Rows used (no NaN in either path).
    """

    rmse: float
    max: float
    rmse_axis: np.ndarray
    n_valid: int

    def as_dict(self) -> dict:
        """Plain numbers for a JSON report [m]."""
        return {
            "rmse_m": self.rmse,
            "max_m": self.max,
            "rmse_axis_m": [float(v) for v in self.rmse_axis],
            "n_valid": self.n_valid,
        }

    def __str__(self) -> str:
        axes = ", ".join(f"{v * 1e3:.2f}" for v in self.rmse_axis)
        return (
            f"RMSE {self.rmse * 1e3:.2f} mm, max {self.max * 1e3:.2f} mm, "
            f"per axis ({axes}) mm over {self.n_valid} samples"
        )


def path_errors(estimate, truth) -> PathErrors:
    """RMSE, max and per-axis RMSE of ``estimate − truth`` [m], ignoring rows with NaN.

    Parameters
    ----------
    estimate, truth : array_like
        Paths on the same clock and in the same frame [m], shape (N, k).

    Raises
    ------
    ValueError
        Shapes differ or no row is valid in both.
    """
    e = np.asarray(estimate, dtype=float)
    r = np.asarray(truth, dtype=float)
    if e.shape != r.shape or e.ndim != 2:
        raise ValueError(f"estimate and truth must both be (N, k), got {e.shape} and {r.shape}")
    ok = np.isfinite(e).all(1) & np.isfinite(r).all(1)
    if not ok.any():
        raise ValueError("no sample is valid (free of NaN) in both paths")
    d = e[ok] - r[ok]
    norm = np.linalg.norm(d, axis=1)
    return PathErrors(
        rmse=float(np.sqrt(np.mean(norm**2))),
        max=float(norm.max()),
        rmse_axis=np.sqrt(np.mean(d**2, axis=0)),
        n_valid=int(ok.sum()),
    )


# --------------------------------------------------------------------------- plots

_STYLES = ({"ls": "-", "lw": 2.0}, {"ls": "--", "lw": 1.5}, {"ls": ":", "lw": 1.5})


def plot_paths(paths: Mapping[str, np.ndarray], *, ax=None, plane: str | None = None):
    """Draw paths [m] in mm: in 3D, or projected on ``plane`` ("xy", "xz", "yz").

    Parameters
    ----------
    paths : dict of str to ndarray
        Label → points (N, 3) [m]; NaN rows leave gaps.
    ax : matplotlib Axes, optional
        3D axes when ``plane`` is None; a new figure when not given.
    plane : str, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if plane is not None and (len(plane) != 2 or set(plane) - set("xyz")):
        raise ValueError(f"plane must be two of x, y, z such as 'xy', got {plane!r}")
    if ax is None:
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d" if plane is None else None)
    for i, (label, points) in enumerate(paths.items()):
        mm = np.asarray(points, dtype=float) * 1e3
        if mm.ndim != 2 or mm.shape[1] != 3:
            raise ValueError(f"path {label!r} must be (N, 3), got {mm.shape}")
        cols = [0, 1, 2] if plane is None else ["xyz".index(c) for c in plane]
        ax.plot(*(mm[:, c] for c in cols), label=label, **_STYLES[i % len(_STYLES)])
    names = "xyz" if plane is None else plane
    ax.set_xlabel(f"{names[0]} [mm]")
    ax.set_ylabel(f"{names[1]} [mm]")
    if plane is None:
        ax.set_zlabel(f"{names[2]} [mm]")
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    return ax


# ------------------------------------------------------------------------ comparison


@dataclass(frozen=True)
class Comparison:
    """A motion-capture take set beside a reconstructed tip path.

    Attributes
    ----------
    lag : float
        Take clock minus the estimate's clock [s], found by cross-correlation.
    registration : Registration
        Maps the take's (Y-up) frame onto the estimate's base frame.
    errors : PathErrors
        Estimate against the registered take, where the take saw the body.
    t : (M,) array
        The take's frame times on the estimate's clock [s].
    path : (M, 3) array
        The take's positions in the base frame [m] (NaN where occluded).
    """

    lag: float
    registration: Registration
    errors: PathErrors
    t: np.ndarray
    path: np.ndarray


def frame_from_body(body: RigidBody) -> Registration:
    """The transform from the tracker's frame into a rigid body's own frame.

    With a rigid body on the rig's base plate, its pivot set in Motive at the centre of
    the tube's base and its axes along the rig's x, y and up, this maps the take into
    the kit's base frame without fitting anything to the estimate. The pose is averaged
    over the frames where the body was seen.
    """
    seen = np.isfinite(body.position).all(axis=1) & np.isfinite(body.rotation).all(axis=1)
    if not seen.any():
        raise ValueError("the base rigid body is never seen in the take")
    pose = Rotation.from_quat(body.rotation[seen]).mean()  # body frame → tracker frame
    origin = body.position[seen].mean(axis=0)
    inverse = pose.inv().as_matrix()
    return Registration(inverse, -inverse @ origin, n_used=int(seen.sum()))


def compare_with_take(
    t,
    tip,
    take: MotiveTake,
    *,
    body: str | None = None,
    base: str | None = "base",
    max_lag: float = 2.0,
) -> Comparison:
    """Align, register and score a Motive take against a reconstructed tip path.

    1. The clocks are aligned on the vertical coordinate, the one axis both frames share
       whatever the rig's pose: the estimate's z against the take's Y (up).
    2. The take is put into the base frame. With a ``base`` rigid body in the take, its
       pose does it (:func:`frame_from_body`): nothing is fitted to the estimate, so
       every error of the estimate shows, a turned bending direction included. Without
       one, the take is registered onto the estimate (:func:`register`, Kabsch); that
       absorbs any error that is a rigid motion of the whole path, so the score is then
       optimistic (``Comparison.registration.rms`` says so).
    3. :func:`path_errors` scores the estimate, interpolated at the take's frames.

    Parameters
    ----------
    t : (N,) times of the estimate [s]
    tip : (N, 3) estimated tip [m] in the base frame (z up)
    take : MotiveTake
    body : str, optional
        The tip's rigid body; the first one that is not ``base`` by default.
    base : str or None
        Name of the base plate's rigid body; ``None`` (or absent) to fit the frame.
    max_lag : float
        Largest clock offset searched [s].
    """
    t = np.asarray(t, dtype=float)
    tip = np.asarray(tip, dtype=float)
    tips = [name for name in take.rigid_bodies if name != base]
    if not tips:
        raise ValueError("the take has no rigid body on the tip to compare with")
    name = tips[0] if body is None else body
    if name not in take.rigid_bodies:
        raise ValueError(f"no rigid body {name!r} in the take; it has {list(take.rigid_bodies)}")
    position = take.rigid_bodies[name].position
    lag = align_time(t, tip[:, 2], take.time, position[:, 1], max_lag)
    t_take = take.time - lag
    seen = np.isfinite(position).all(axis=1)
    during = seen & (t_take >= t[0]) & (t_take <= t[-1])
    estimate = np.stack([np.interp(t_take[during], t, tip[:, k]) for k in range(3)], -1)
    if base is not None and base in take.rigid_bodies:
        fit = frame_from_body(take.rigid_bodies[base])
    else:
        fit = register(position[during], estimate)
    path = np.full(position.shape, np.nan)
    path[seen] = fit.apply(position[seen])
    return Comparison(float(lag), fit, path_errors(estimate, path[during]), t_take, path)
