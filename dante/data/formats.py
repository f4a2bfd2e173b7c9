"""The one registry of file formats: what each is called, the files it is made of, whether it is read (how a
path is recognised, how it loads) and written (the file an export makes, whether it is several files).

Loading (dante/data/loading.py) tries the readable formats in order; `dante export --format`, the page's
Export tab and the README's command table name the writable ones; annotators/human/export.py writes each
of those (it checks it writes exactly these).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dante.frames import Dataset


@dataclass(frozen=True)
class LoadOptions:
    """What a user may say about their own files (`dante.load_dataset`'s keywords)."""

    skip_bad_lines: bool = False
    units: str = "m"
    angle_units: str = "rad"
    floor: Any = None  # a Kinect floor frame (dante/data/kinect_body.py FloorFrame)
    up: tuple[float, float, float] | None = None
    px_per_m: float | None = None


@dataclass(frozen=True)
class Format:
    name: str  # as --format and the Export tab name it
    help: str  # one phrase: what it is
    reads: Callable[[Path], bool] | None = None  # whether a path given to load is in this format (None: not read)
    load: Callable[[Path, LoadOptions], Dataset] | None = None
    export_name: str | None = None  # the file an export makes, as the page downloads it (None: not written)
    several_files: bool = False  # an export of several files (zipped for a download)


def _dante(path: Path, o: LoadOptions) -> Dataset:
    from dante.data.dante_format import load_dante_folder

    return load_dante_folder(path, units=o.units, skip_bad_lines=o.skip_bad_lines, angle_units=o.angle_units,
                             px_per_m=o.px_per_m)


def _gcff(path: Path, o: LoadOptions) -> Dataset:
    from dante.data.fileio import metres_per
    from dante.data.gcff_format import load_gcff_folder

    return load_gcff_folder(path, scale=metres_per(o.units, o.px_per_m), angle_units=o.angle_units)


def _csv(path: Path, o: LoadOptions) -> Dataset:
    from dante.data.csv_format import load_csv

    return load_csv(path, units=o.units, skip_bad_lines=o.skip_bad_lines, angle_units=o.angle_units,
                    px_per_m=o.px_per_m)


def _recording(path: Path, _o: LoadOptions) -> Dataset:
    from dante.data.recording import load_recording

    return load_recording(path)


def _kinect(path: Path, o: LoadOptions) -> Dataset:
    from dante.data.kinect_body import load_offline_json

    return load_offline_json(path, o.floor, o.up)


def _is_gcff(path: Path) -> bool:
    from dante.data.gcff_format import is_gcff_folder

    return path.is_dir() and is_gcff_folder(path)


def _suffix(suffix: str) -> Callable[[Path], bool]:
    return lambda path: path.is_file() and path.suffix.lower() == suffix


FORMATS: dict[str, Format] = {f.name: f for f in (
    # a GCFF segment is a folder too: recognised before the DANTE layout
    Format("gcff", "GCFF's MATLAB segment: groundtruth.mat at --out, features.mat and timestamps.mat beside it, "
                   "and ids.csv when person ids are not numbers (they are numbered; it loads back with its ids)",
           _is_gcff, _gcff, "gcff.zip", several_files=True),
    Format("dante", "DANTE's group_names.txt layout", Path.is_dir, _dante, "group_names.txt"),
    Format("csv", "CSV, one row per person and frame, with group ids that follow each group over time",
           _suffix(".csv"), _csv, "annotations.csv"),
    Format("json", "JSON, each frame's groups and state", export_name="annotations.json"),
    Format("recording", "a recording of a live stream, a frame per line", _suffix(".jsonl"), _recording),
    Format("kinect", "the Azure Kinect Body Tracking SDK's offline_processor output", _suffix(".json"), _kinect),
)}
EXPORTS = ("dante", "csv", "json", "gcff")  # the order --format and the Export tab offer them in


def writable() -> list[Format]:
    return [FORMATS[name] for name in EXPORTS]


def readable() -> list[Format]:
    return [f for f in FORMATS.values() if f.reads is not None]
