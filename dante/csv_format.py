"""A plain CSV layout for users' own data: one row per person per frame.

Columns: ``frame, id, x, y, theta`` (metres, radians), optionally ``theta_body``, ``time`` (seconds),
``vx, vy`` and ``group``. People of a frame who share a ``group`` value are a group; a value nobody else
in the frame has means alone; a frame whose group cells are all empty is unlabelled.
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from .errors import BadLines, DataFormatError, DataWarning
from .fileio import atomic_write_text, metres_per, sha256_file
from .frames import Dataset, Frame, groups_to_labels

REQUIRED = ("frame", "id", "x", "y", "theta")
OPTIONAL = ("theta_body", "time", "vx", "vy", "group")


def _float(row: dict, column: str) -> float:
    text = row[column].strip()
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number in column {column!r}, found {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number in column {column!r}, found {text!r}")
    return value


def _check_header(path: Path, header: Sequence[str] | None) -> list[str]:
    if not header:
        raise DataFormatError(path, 1, f"expected a header row with {', '.join(REQUIRED)}; the file is empty")
    columns = [c.strip() for c in header]
    missing = [c for c in REQUIRED if c not in columns]
    if missing:
        raise DataFormatError(path, 1, f"expected columns {', '.join(REQUIRED)} (optional: "
                                       f"{', '.join(OPTIONAL)}); missing {', '.join(missing)}")
    return columns


class _FrameRows:
    """Rows of one frame as they are read."""

    def __init__(self, key: str, line: int):
        self.key, self.line = key, line
        self.ids: list[str] = []
        self.values: list[list[float]] = []
        self.groups: list[str] = []
        self.time: float | None = None

    def to_frame(self, ordinal: int, has_body: bool, has_velocity: bool) -> Frame:
        values = np.array(self.values, dtype=np.float64).reshape(len(self.ids), -1)
        n_angles = 2 if has_body else 1
        labelled = any(self.groups)
        if labelled and not all(self.groups):
            raise ValueError("expected a group value for every person of a labelled frame, or none at all")
        groups = None
        if labelled:
            by_label: dict[str, list[str]] = {}
            for pid, label in zip(self.ids, self.groups):
                by_label.setdefault(label, []).append(pid)
            groups = list(by_label.values())
        time = self.time
        if time is None:
            try:
                time = float(self.key)
            except ValueError:  # keys that are not times: frames one second apart
                time = float(ordinal)
        velocity = values[:, 2 + n_angles:4 + n_angles] if has_velocity else None
        return Frame(self.key, time, tuple(self.ids), values[:, :2], values[:, 2:2 + n_angles], groups, velocity)


def load_csv(path: str | Path, *, name: str | None = None, units: str = "m",
             skip_bad_lines: bool = False) -> Dataset:
    """A Dataset from a CSV file in the layout above."""
    path = Path(path)
    bad = BadLines(path, skip_bad_lines)
    scale = metres_per(units)
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        columns = _check_header(path, next(reader, None))
        has_body = "theta_body" in columns
        has_velocity = "vx" in columns and "vy" in columns
        has_time = "time" in columns
        number_columns = ["x", "y", "theta"] + ["theta_body"] * has_body + ["vx", "vy"] * has_velocity
        frames: dict[str, _FrameRows] = {}
        for cells in reader:
            line = reader.line_num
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
                values = [_float(row, c) for c in number_columns]
                time = _float(row, "time") if has_time else None
            except ValueError as e:
                bad.report(line, str(e))
                continue
            rows = frames.setdefault(key, _FrameRows(key, line))
            if pid in rows.ids:
                bad.report(line, f"expected each person once per frame; {pid!r} is already in frame {key!r}")
                continue
            values[0] *= scale
            values[1] *= scale
            rows.ids.append(pid)
            rows.values.append(values)
            rows.groups.append(row.get("group", "").strip())
            rows.time = time if rows.time is None else rows.time
    result = []
    for ordinal, rows in enumerate(frames.values()):
        try:
            result.append(rows.to_frame(ordinal, has_body, has_velocity))
        except ValueError as e:
            bad.report(rows.line, f"frame {rows.key!r}: {e}")
    if not result and not bad.skipped:
        raise DataFormatError(path, 0, f"expected at least one row of data below the header ({','.join(columns)})")
    notes = [s for s in [bad.summary()] if s]
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=2)
    return Dataset(name=name or path.stem, frames=result, angle_names=("head", "body")[:1 + has_body],
                   units="m", source=str(path), sha256={path.name: sha256_file(path)}, notes=notes)


def dumps_csv(frames: Iterable[Frame], angle_names: Sequence[str] = ("head",)) -> str:
    """The CSV text of frames; groups as small integers per frame, empty for unlabelled frames."""
    frames = list(frames)
    has_body = len(angle_names) > 1 and all(f.angles.shape[1] > 1 for f in frames)
    has_velocity = bool(frames) and all(f.velocity is not None for f in frames)
    header = ["frame", "time", "id", "x", "y", "theta"] + ["theta_body"] * has_body + ["vx", "vy"] * has_velocity
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header + ["group"])
    for f in frames:
        labels = groups_to_labels(f.ids, f.groups) if f.labelled else None
        for k, pid in enumerate(f.ids):
            row = [f.key, repr(float(f.time)), pid, repr(float(f.positions[k, 0])), repr(float(f.positions[k, 1])),
                   repr(float(f.angles[k, 0]))]
            row += [repr(float(f.angles[k, 1]))] * has_body
            row += [repr(float(v)) for v in f.velocity[k]] if has_velocity else []
            row.append("" if labels is None else str(labels[k]))
            writer.writerow(row)
    return out.getvalue()


def write_csv(path: str | Path, frames: Iterable[Frame], angle_names: Sequence[str] = ("head",)) -> None:
    atomic_write_text(path, dumps_csv(frames, angle_names))
