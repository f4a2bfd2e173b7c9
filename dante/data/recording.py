"""Recordings of live streams: one JSON line per frame, replayable and labellable like a dataset.

The first line is a header ``{"format": "dante-recording/1", "angles": [...], "source": ..., "started": ...}``;
each further line is a frame ``{"key", "t", "ids", "x", "y", "angles", "groups"?}`` (metres, radians,
seconds). Floats are written with Python's repr, so a replay gives back exactly the recorded numbers.
Lines are flushed as they are written: a crash loses at most the frame being written, and a torn last
line is skipped with a warning on load.
"""

from __future__ import annotations

import json
import threading
import warnings
from pathlib import Path

import numpy as np

from dante.data.fileio import read_text, sha256_file
from dante.errors import DataFormatError, DataWarning
from dante.frames import Dataset, Frame
from dante.provenance import now

FORMAT = "dante-recording/1"


def frame_to_record(frame: Frame) -> dict:
    record = {"key": frame.key, "t": float(frame.time), "ids": list(frame.ids),
              "x": frame.positions[:, 0].tolist(), "y": frame.positions[:, 1].tolist(),
              "angles": frame.angles.tolist()}
    if frame.groups is not None:
        record["groups"] = [list(g) for g in frame.groups]
    return record


def record_to_frame(record: dict) -> Frame:
    n = len(record["ids"])
    angles = np.asarray(record["angles"], dtype=np.float64).reshape(n, -1) if n else np.zeros((0, 1))
    return Frame(str(record["key"]), float(record["t"]), tuple(record["ids"]),
                 np.c_[record["x"], record["y"]].reshape(n, 2), angles, record.get("groups"))


class Recorder:
    """Appends frames to a recording file, thread-safe, one flushed line per frame."""

    def __init__(self, path: str | Path, angle_names=("head",), source: str = ""):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.lock = threading.Lock()
        self.frames = 0
        self.angle_names = tuple(angle_names)
        self.file = open(self.path, "w", encoding="utf-8")
        header = {"format": FORMAT, "angles": list(angle_names), "source": source, "started": now()}
        self.file.write(json.dumps(header) + "\n")
        self.file.flush()

    def write(self, frame: Frame) -> None:
        if frame.n and frame.angles.shape[1] != len(self.angle_names):  # a recording loads only if they agree
            raise ValueError(f"a frame of {frame.angles.shape[1]} angle(s) per person, in a recording of "
                             f"{', '.join(self.angle_names)}")
        with self.lock:
            if self.file.closed:
                return
            self.file.write(json.dumps(frame_to_record(frame)) + "\n")
            self.file.flush()
            self.frames += 1

    def close(self) -> None:
        with self.lock:
            self.file.close()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def load_recording(path: str | Path) -> Dataset:
    path = Path(path)
    text = read_text(path).rstrip("\n")
    lines = text.split("\n") if text else []
    if not lines:
        raise DataFormatError(path, 1, f"expected a {FORMAT} header line; the file is empty")
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise DataFormatError(path, 1, f"expected a header line with format {FORMAT}")
    angle_names = header.get("angles", ["head"])
    if not isinstance(angle_names, list) or not angle_names:
        raise DataFormatError(path, 1, f"expected 'angles' in the header to name the angles, e.g. [\"head\"], found "
                                       f"{json.dumps(angle_names)[:40]}")
    frames, torn = [], 0
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            frame = record_to_frame(json.loads(line))
        except json.JSONDecodeError:
            if number == len(lines):  # a torn last line: the recorder stopped while writing it
                torn += 1
                continue
            raise DataFormatError(path, number, "expected one JSON object per frame") from None
        except (KeyError, TypeError, ValueError) as e:
            raise DataFormatError(path, number, f"expected key, t, ids, x, y and angles ({e})") from None
        if frame.n and frame.angles.shape[1] != len(angle_names):
            raise DataFormatError(path, number, f"expected {len(angle_names)} angle(s) per person "
                                                f"({', '.join(map(str, angle_names))}, as the header says), found "
                                                f"{frame.angles.shape[1]}")
        frames.append(frame)
    notes = [f"{path.name}: skipped a torn last line"] if torn else []
    for note in notes:
        warnings.warn(note, DataWarning, stacklevel=2)
    return Dataset(name=path.stem, frames=frames, angle_names=tuple(angle_names), units="m",
                   source=header.get("source") or str(path), sha256={path.name: sha256_file(path)}, notes=notes)
