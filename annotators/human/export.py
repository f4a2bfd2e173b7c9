"""The annotations of every frame (reviewed where reviewed, the original label elsewhere, else carried),
with a group id that follows each group over time (dante/group_tracks.py)."""

from __future__ import annotations

import json
from pathlib import Path

from annotators.human.store import ProjectLabels
from annotators.human.tracks import track
from dante.data.csv_format import dumps_csv, relabel_csv
from dante.data.dante_format import format_group_line
from dante.data.fileio import atomic_write_bytes, read_text, sha256_file
from dante.data.gcff_format import groundtruth_bytes
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.provenance import DatasetRef, now

FORMATS = {"dante": "group_names.txt", "csv": "annotations.csv", "json": "annotations.json",
           "gcff": "groundtruth.mat"}  # each format's file name; the last one binary: GCFF's MATLAB layout
FORMAT_HELP = {"dante": "DANTE's group_names.txt layout", "csv": "CSV, one row per person and frame, with group ids "
               "that follow each group over time", "json": "JSON, each frame's groups and state",
               "gcff": "GCFF's groundtruth.mat (MATLAB), numeric person ids"}


def label_state(store: ProjectLabels, frame: Frame) -> str | None:
    """Where a frame's exported label comes from: reviewed, original, carried, or None (no label)."""
    entry = store.entry(frame.key)
    if entry is not None and entry.state == "reviewed":
        return "reviewed"
    if frame.groups is not None:
        return "original"
    return "carried" if entry is not None else None


def users_csv(dataset: Dataset) -> str | None:
    """The text of the CSV file the dataset was loaded from, while it is unchanged (else None)."""
    path = Path(dataset.source)
    if path.suffix.lower() != ".csv" or not path.is_file() or dataset.sha256.get(path.name) != sha256_file(path):
        return None
    return read_text(path)


def export_text(dataset: Dataset, store: ProjectLabels, fmt: str) -> str:
    """The annotations as text in the DANTE group_names.txt layout, CSV or JSON."""
    if fmt not in FORMATS or fmt == "gcff":
        raise InputError(f"expected a text format among {', '.join(f for f in FORMATS if f != 'gcff')}, found {fmt!r}")
    frames = store.corrected_dataset().frames
    if fmt == "dante":
        return "".join(format_group_line(f.key, f.groups) + "\n" for f in frames if f.groups is not None)
    tracks = track([f.groups for f in frames], palette=1)
    if fmt == "csv":
        own = users_csv(dataset)
        if own is not None:  # the user's file: only the corrected frames' groups change
            return relabel_csv(own, {k: store.entries[k].groups for k in store.edited_keys()})
        return dumps_csv(frames, dataset.angle_names, group_ids=tracks.id_of)
    edited = set(store.edited_keys())
    rows = []
    for k, (f, original) in enumerate(zip(frames, dataset.frames)):
        entry = store.entry(f.key)
        groups = f.groups
        row = {"key": f.key, "time": f.time, "groups": [list(g) for g in groups] if groups is not None else None,
               "group_ids": [tracks.ids[k].get(frozenset(g)) for g in groups] if groups is not None else None,
               "state": label_state(store, original), "edited": f.key in edited}
        if entry is not None and entry.state == "reviewed":  # carried labels were nobody's edit
            row.update(edited_by=entry.by, edited_at=entry.at)
        rows.append(row)
    return json.dumps({
        "format": "dante-annotations/2",
        "dataset": DatasetRef.of(dataset).to_dict(),
        "exported": now(),
        "corrections_file": None if store.in_memory else str(store.path),
        "label_set": None if store.in_memory else store.label_set,
        "changed_frames": [f.key for f in dataset.frames if f.key in edited],
        "reviewed_frames": len(store.reviewed_keys()),
        "frames": rows,
    }, indent=1) + "\n"


def export_bytes(dataset: Dataset, store: ProjectLabels, fmt: str) -> bytes:
    """The annotations as a file's bytes in any of FORMATS."""
    if fmt == "gcff":
        return groundtruth_bytes(store.corrected_dataset().frames)
    return export_text(dataset, store, fmt).encode("utf-8")


def export_file(path: str | Path, dataset: Dataset, store: ProjectLabels, fmt: str) -> None:
    atomic_write_bytes(path, export_bytes(dataset, store, fmt))
