"""Corrected annotations of every frame (corrected where edited, the original label elsewhere)."""

from __future__ import annotations

import json
from pathlib import Path

from dante.csv_format import dumps_csv
from dante.dante_format import format_group_line
from dante.errors import InputError
from dante.fileio import atomic_write_text
from dante.frames import Dataset
from dante.provenance import DatasetRef, now

from .corrections import CorrectionStore

FORMATS = {"dante": "group_names.txt", "csv": "annotations.csv", "json": "annotations.json"}


def export_text(dataset: Dataset, store: CorrectionStore, fmt: str) -> str:
    """The corrected annotations as text in the DANTE group_names.txt layout, CSV or JSON."""
    if fmt not in FORMATS:
        raise InputError(f"expected a format among {', '.join(FORMATS)}, found {fmt!r}")
    frames = store.corrected_dataset().frames
    if fmt == "dante":
        return "".join(format_group_line(f.key, f.groups) + "\n" for f in frames if f.labelled)
    if fmt == "csv":
        return dumps_csv(frames, dataset.angle_names)
    with store.lock:
        edits = dict(store.corrected)
    return json.dumps({
        "format": "dante-annotations/1",
        "dataset": DatasetRef.of(dataset).to_dict(),
        "exported": now(),
        "corrections_file": str(store.path),
        "changed_frames": [f.key for f in dataset.frames if f.key in edits],
        "frames": [{"key": f.key, "time": f.time,
                    "groups": [list(g) for g in f.groups] if f.labelled else None,
                    "edited": f.key in edits,
                    **({"edited_by": edits[f.key]["by"], "edited_at": edits[f.key]["at"]} if f.key in edits else {})}
                   for f in frames],
    }, indent=1) + "\n"


def export_file(path: str | Path, dataset: Dataset, store: CorrectionStore, fmt: str) -> None:
    atomic_write_text(path, export_text(dataset, store, fmt))
