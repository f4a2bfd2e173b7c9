"""One entry point from a name or a path to a Dataset."""

from __future__ import annotations

from pathlib import Path

from dante.data import plausibility, registry
from dante.data.dante_format import FEATURES, load_dante_folder
from dante.data.formats import LoadOptions, readable
from dante.data.gcff_format import FEATURES_MAT
from dante.data.kinect_body import FloorFrame
from dante.data.synthetic import SyntheticConfig, is_synthetic_spec
from dante.data.synthetic_cache import synthetic_dataset
from dante.errors import InputError, MissingFileError
from dante.frames import Dataset


def describe_sources() -> str:
    return (f"a registered dataset ({', '.join(registry.registered())}), synthetic[:key=value,...], "
            f"a folder holding {FEATURES} (or GCFF's {FEATURES_MAT}), a .csv file, a recording (.jsonl) or "
            "Kinect offline_processor JSON")


def load_dataset(name: str | Path, *, skip_bad_lines: bool = False, units: str = "m", angle_units: str = "rad",
                 progress: bool = True, floor: FloorFrame | None = None, up: tuple[float, float, float] | None = None,
                 checks: bool = True, px_per_m: float | None = None) -> Dataset:
    """The dataset a user names: registered (downloaded if needed), synthetic, or their own files.

    Own files: a DANTE-layout folder, a CSV file, a recording (.jsonl) or the Kinect SDK's
    offline_processor output (.json; `floor` places the camera, else the floor is fitted to the feet:
    with `up`, in camera coordinates, as the vertical, or without it the whole floor plane). Loaded
    data must look like metres and radians (dante/plausibility.py); `checks` False only warns. `units`
    "px" (image coordinates) needs `px_per_m`.
    """
    text = str(name)
    if is_synthetic_spec(text):
        return synthetic_dataset(SyntheticConfig.parse(text), name="synthetic", progress=progress)
    if text in registry.registered():
        m = registry.manifest(text)
        folder = registry.fetch(text, progress=progress)
        dataset = load_dante_folder(folder, name=text, units=m["units"], angle_names=m["angles"],
                                    skip_bad_lines=skip_bad_lines, source=m["base_url"])
    else:
        dataset = _load_file(text, skip_bad_lines, units, angle_units, floor, up, px_per_m)
    plausibility.check(dataset, enforce=checks)
    return dataset


def _load_file(text: str, skip_bad_lines: bool, units: str, angle_units: str, floor, up,
               px_per_m: float | None = None) -> Dataset:
    path = Path(text).expanduser()
    if path.is_file() and path.name == FEATURES:
        path = path.parent
    options = LoadOptions(skip_bad_lines, units, angle_units, floor, up, px_per_m)
    for fmt in readable():  # the registry's order: the first that recognises the path reads it
        if fmt.reads is not None and fmt.load is not None and fmt.reads(path):
            return fmt.load(path, options)
    if path.is_file():
        raise InputError(f"{path}: expected {describe_sources()}; this file is neither")
    if path.suffix or len(path.parts) > 1:
        raise MissingFileError(f"{text}: no such file or folder; expected {describe_sources()}")
    raise MissingFileError(f"no dataset {text!r}: expected {describe_sources()}")
