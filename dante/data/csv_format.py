"""A plain CSV layout for users' own data: one row per person per frame.

Columns: ``frame, id, x, y, theta`` (metres, radians), optionally ``theta_body``, ``time`` (seconds),
``vx, vy`` and ``group``. People of a frame who share a ``group`` value are a group; a value nobody else
in the frame has means alone; a frame whose group cells are all empty is unlabelled.

Reading checks every row with the line it came from (the csv module keeps line numbers, which pandas'
parser does not report), then pandas groups the checked rows into frames; writing goes through pandas.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from dante.errors import BadLines, DataFormatError, DataWarning
from dante.frames import Dataset, Frame, Groups, as_groups, groups_to_labels, wrap_angle

from .fileio import angle_spread, atomic_write_text, metres_per, parse_number, radians_per, read_text, sha256_file

REQUIRED = ("frame", "id", "x", "y", "theta")
OPTIONAL = ("theta_body", "time", "vx", "vy", "group")


def _float(row: dict, column: str) -> float:
    text = row[column].strip()
    value = parse_number(text)
    if value is None:
        raise ValueError(f"expected a number in column {column!r}, found {text!r}")
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number in column {column!r}, found {text!r}")
    return value


def _check_header(path: Path, header: Sequence[str] | None) -> list[str]:
    if not header:
        raise DataFormatError(path, 1, f"expected a header row with {', '.join(REQUIRED)}; the file is empty")
    columns = [c.strip() for c in header]
    if not any(c in REQUIRED or c in OPTIONAL for c in columns) and any(parse_number(c) is not None for c in columns):
        raise DataFormatError(path, 1, f"expected a header row naming the columns ({', '.join(REQUIRED)}); the first "
                                       f"row holds data ({','.join(columns[:4])}...): add the header line")
    twice = sorted({c for c in columns if columns.count(c) > 1})
    if twice:
        raise DataFormatError(path, 1, f"expected each column once; {', '.join(map(repr, twice))} appears twice")
    missing = [c for c in REQUIRED if c not in columns]
    if missing:
        raise DataFormatError(path, 1, f"expected columns {', '.join(REQUIRED)} (optional: "
                                       f"{', '.join(OPTIONAL)}); missing {', '.join(missing)}")
    return columns


def _records(path: Path, text: str):
    """(first line, cells) of each record; a quote left open, which would swallow the lines after it
    into one field, is reported with the line where it opened."""
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    while True:
        start = reader.line_num + 1
        try:
            cells = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise DataFormatError(path, start, f"expected a closing quote (\") for the field opened on this line "
                                               f"({e})") from None
        if reader.line_num > start:
            raise DataFormatError(path, start, f"expected one row per line; a quoted field runs from line {start} "
                                               f"to {reader.line_num}: is a quote (\") left open?")
        yield start, cells


def load_csv(path: str | Path, *, name: str | None = None, units: str = "m",
             skip_bad_lines: bool = False, angle_units: str = "rad", px_per_m: float | None = None) -> Dataset:
    """A Dataset from a CSV file in the layout above."""
    path = Path(path)
    bad = BadLines(path, skip_bad_lines)
    scale, turn = metres_per(units, px_per_m), radians_per(angle_units)
    text = read_text(path)
    first_line = text[:text.find("\n") + 1] if "\n" in text else text
    columns = _check_header(path, next(_records(path, first_line), (1, None))[1])
    has_body, has_time = "theta_body" in columns, "time" in columns
    has_velocity = "vx" in columns and "vy" in columns
    numbers = ["x", "y", "theta"] + ["theta_body"] * has_body + ["vx", "vy"] * has_velocity
    table = _clean_table(text, columns, numbers + ["time"] * has_time) if '"' not in text else None
    if table is None:  # something to report (or quoted cells): row by row, naming each problem
        records = _records(path, text)
        next(records)  # the header, checked above
        table = _checked_table(records, columns, numbers, has_time, bad)
    frames = []
    angle_columns = ["theta"] + ["theta_body"] * has_body
    table[angle_columns] = table[angle_columns] * turn
    raw_angles = angle_spread(table[angle_columns].to_numpy().ravel())  # in radians, before wrapping
    columns_of = _Columns.of(table, angle_columns, has_velocity, has_time)
    for ordinal, (key, rows_of) in enumerate(table.groupby("frame", sort=False).indices.items()):
        try:
            frames.append(columns_of.frame(key, ordinal, rows_of, scale))
        except ValueError as e:
            bad.report(int(columns_of.line[rows_of[0]]), f"frame {key!r}: {e}")
    if not frames and not bad.skipped:
        raise DataFormatError(path, 0, f"expected at least one row of data below the header ({','.join(columns)})")
    notes = [s for s in [bad.summary()] if s]
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=2)
    return Dataset(name=name or path.stem, frames=frames, angle_names=("head", "body")[:1 + has_body],
                   units="m", source=str(path), sha256={path.name: sha256_file(path)}, notes=notes,
                   raw_angles=raw_angles)


def _clean_table(text: str, columns: list[str], numbers: list[str]) -> pd.DataFrame | None:
    """The rows of a file with nothing to report, parsed by pandas' C reader (a 1e6-row file in seconds);
    None at anything the row-by-row reader must name (a bad number, an empty id, a person twice in a
    frame, a row of another width)."""
    types = {c: (np.float64 if c in numbers else str) for c in columns}
    try:
        df = pd.read_csv(io.StringIO(text), dtype=types, keep_default_na=False, na_filter=False, header=0,
                         names=columns, engine="c", on_bad_lines="error")
    except (ValueError, TypeError, pd.errors.ParserError):
        return None  # '1_000', an empty cell, a row of another width ...
    values = df[numbers].to_numpy(np.float64)
    if not np.isfinite(values).all():
        return None
    padded = " " in text or "\t" in text  # else no cell has white space to strip (a fast scan of the text)

    def cells(name: str) -> pd.Series:
        return df[name].str.strip() if padded else df[name]

    out = pd.DataFrame({"line": np.arange(2, len(df) + 2), "frame": cells("frame"), "id": cells("id"),
                        "group": cells("group") if "group" in df else ""})
    if (out["frame"] == "").any() or (out["id"] == "").any() or out.duplicated(["frame", "id"]).any():
        return None
    for k, c in enumerate(numbers):
        out[c] = values[:, k]
    if "\n\n" in text.replace("\r", ""):  # blank lines: the rows' own line numbers
        out["line"] = [k for k, line in enumerate(text.splitlines(), 1) if line.strip()][1:len(out) + 1]
    return out


def _checked_table(records, columns: list[str], numbers: list[str], has_time: bool, bad: BadLines) -> pd.DataFrame:
    """The rows read one by one, each problem reported with its line (or skipped with --skip-bad-lines)."""
    rows, seen = [], set()
    for line, cells in records:
        if not any(c.strip() for c in cells):
            continue
        if len(cells) != len(columns):
            bad.report(line, f"expected {len(columns)} fields ({','.join(columns)}), found {len(cells)}")
            continue
        row = dict(zip(columns, cells))
        key, pid = row["frame"].strip(), row["id"].strip()
        try:
            if not key or not pid:
                raise ValueError("expected a frame and a person id, found an empty cell")
            values = {c: _float(row, c) for c in numbers + ["time"] * has_time}
        except ValueError as e:
            bad.report(line, str(e))
            continue
        if (key, pid) in seen:
            bad.report(line, f"expected each person once per frame; {pid!r} is already in frame {key!r}")
            continue
        seen.add((key, pid))
        rows.append({"line": line, "frame": key, "id": pid, "group": row.get("group", "").strip(), **values})
    return pd.DataFrame(rows, columns=["line", "frame", "id", "group", *numbers, *["time"] * has_time])


@dataclass
class _Columns:
    """The table's columns as arrays, so that each frame is a slice of them (pandas per group is slow:
    a 1e6-row file took minutes)."""

    line: np.ndarray
    ids: np.ndarray
    groups: np.ndarray
    xy: np.ndarray
    angles: np.ndarray
    velocity: np.ndarray | None
    time: np.ndarray | None

    @classmethod
    def of(cls, table: pd.DataFrame, angles: list[str], has_velocity: bool, has_time: bool) -> "_Columns":
        """The columns, checked and converted for the whole file at once (finite numbers: both readers
        refuse others; angles wrapped here), so that each frame is built unchecked."""
        return cls(table["line"].to_numpy(), table["id"].to_numpy(object), table["group"].to_numpy(object),
                   np.ascontiguousarray(table[["x", "y"]].to_numpy(np.float64)),
                   np.ascontiguousarray(wrap_angle(table[angles].to_numpy(np.float64))),
                   np.ascontiguousarray(table[["vx", "vy"]].to_numpy(np.float64)) if has_velocity else None,
                   table["time"].to_numpy(np.float64) if has_time else None)

    def frame(self, key: str, ordinal: int, rows: np.ndarray, scale: float) -> Frame:
        first, last = int(rows[0]), int(rows[-1])
        if last - first + 1 == len(rows):  # a frame's rows together, as files have them: a slice is faster
            rows = slice(first, last + 1)  # type: ignore[assignment]
        ids = tuple(self.ids[rows].tolist())
        labels = self.groups[rows].tolist()
        groups = None
        if any(labels):
            if not all(labels):
                raise ValueError("expected a group value for every person of a labelled frame, or none at all")
            members: dict[str, list[str]] = {}
            for pid, label in zip(ids, labels):
                members.setdefault(label, []).append(pid)
            groups = list(members.values())
        if self.time is not None:
            times = self.time[rows]
            if (times != times[0]).any():
                found = pd.unique(times)
                raise ValueError(f"expected one time per frame, found {', '.join(f'{t:g}' for t in found[:3])}")
            time = float(times[0])
        else:
            try:
                time = float(key)
            except ValueError:  # keys that are not times: frames one second apart
                time = float(ordinal)
        velocity = self.velocity[rows].copy() if self.velocity is not None else None
        # each person once per frame (both readers refuse a second row), groups in frame order by first member
        return Frame.unchecked(key, time, ids, self.xy[rows] * scale, self.angles[rows].copy(), as_groups(groups),
                               velocity)


CSV_CHUNK = 2000  # frames per piece of a streamed CSV


def dumps_csv(frames: Iterable[Frame], angle_names: Sequence[str] = ("head",),
              group_ids: Callable[[int, str], int | None] | None = None) -> str:
    """The CSV text of frames; groups as small integers per frame, empty for unlabelled frames; with
    `group_ids(frame index, person)`, a group_id column that follows groups over time (empty: alone)."""
    return "".join(piece for piece, _ in csv_chunks(list(frames), angle_names, group_ids))


def csv_chunks(frames: Sequence[Frame], angle_names: Sequence[str] = ("head",),
               group_ids: Callable[[int, str], int | None] | None = None,
               groups: Sequence[Groups | None] | None = None) -> Iterator[tuple[str, int]]:
    """`dumps_csv`'s text in pieces of CSV_CHUNK frames (the header with the first), each with the count
    of frames written so far, so that a long recording is written without its whole table in memory;
    `groups` in place of the frames' own."""
    has_body = len(angle_names) > 1 and all(f.has_body for f in frames)
    has_velocity = bool(frames) and all(f.velocity is not None for f in frames)
    columns = ["frame", "time", "id", "x", "y", "theta"] + ["theta_body"] * has_body + ["vx", "vy"] * has_velocity
    labels = ["group"] + ["group_id"] * (group_ids is not None)
    floats = [c for c in columns if c not in ("frame", "id")]
    if not frames:
        yield pd.DataFrame(columns=columns + labels).to_csv(index=False, lineterminator="\n"), 0
    for lo in range(0, len(frames), CSV_CHUNK):
        parts = []
        for k in range(lo, min(lo + CSV_CHUNK, len(frames))):
            f = frames[k]
            own = f.groups if groups is None else groups[k]
            part = {"frame": f.key, "time": f.time, "id": list(f.ids), "x": f.positions[:, 0],
                    "y": f.positions[:, 1], "theta": f.angles[:, 0]}
            if has_body:
                part["theta_body"] = f.angles[:, 1]
            if has_velocity and f.velocity is not None:
                part["vx"], part["vy"] = f.velocity[:, 0], f.velocity[:, 1]
            part["group"] = [str(g) for g in groups_to_labels(f.ids, own)] if own is not None else [""] * f.n
            if group_ids is not None:
                part["group_id"] = [_text(group_ids(k, pid)) for pid in f.ids]
            parts.append(pd.DataFrame(part))
        table = pd.concat(parts, ignore_index=True)
        table[floats] = table[floats].astype(object).map(lambda v: repr(float(v)))  # every digit, read back exactly
        yield table.to_csv(index=False, header=lo == 0, lineterminator="\n"), min(lo + CSV_CHUNK, len(frames))


def relabel_csv(text: str, labels: Mapping[str, Groups]) -> str:
    """The user's own CSV text with only the groups of the frames in `labels` rewritten: every other line
    as written (a file relabelled with nothing comes back byte for byte). A group keeps the name it was
    written with where its members are the same; a new group takes a name the file does not use. A file
    without a group column gets one (empty for frames not in `labels`)."""
    lines = text.splitlines(keepends=True)
    header = next(csv.reader([lines[0]])) if lines else []
    columns = [c.strip() for c in header]
    added = "group" not in columns
    if added:
        lines[0] = lines[0].rstrip("\r\n") + ",group" + _ending(lines[0])
        columns.append("group")
    at, key_at, id_at = columns.index("group"), columns.index("frame"), columns.index("id")
    rows = [(k, next(csv.reader([line]))) for k, line in enumerate(lines[1:], 1) if line.strip()]
    written: dict[str, dict[str, set[str]]] = {}  # frame -> group name -> members, as the file has them
    for _, cells in rows:
        if not added and len(cells) == len(columns) and cells[at].strip():
            written.setdefault(cells[key_at].strip(), {}).setdefault(cells[at].strip(), set()).add(cells[id_at].strip())
    used = {name for names in written.values() for name in names}
    fresh = (f"g{k}" for k in itertools.count(1) if f"g{k}" not in used)
    names: dict[str, dict[str, str]] = {}  # frame -> person -> group name
    for key, groups in labels.items():
        by_members = {frozenset(m): name for name, m in written.get(key, {}).items()}
        names[key] = {}
        for g in groups:
            names[key].update(dict.fromkeys(g, by_members.get(frozenset(g)) or next(fresh)))
    for k, cells in rows:
        key = cells[key_at].strip() if len(cells) > key_at else ""
        if key not in names and not added:
            continue
        label = names.get(key, {}).get(cells[id_at].strip(), "") if len(cells) > id_at else ""
        cells = cells + [""] * (len(columns) - len(cells)) if added else cells
        cells[at] = label
        out = io.StringIO()
        csv.writer(out, lineterminator=_ending(lines[k])).writerow(cells)
        lines[k] = out.getvalue()
    return "".join(lines)


def _ending(line: str) -> str:
    return "\r\n" if line.endswith("\r\n") else "\n"


def _text(value) -> str:
    return "" if value is None else str(value)


def write_csv(path: str | Path, frames: Iterable[Frame], angle_names: Sequence[str] = ("head",)) -> None:
    atomic_write_text(path, dumps_csv(frames, angle_names))
