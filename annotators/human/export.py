"""The annotations of every frame (reviewed where reviewed, the original label elsewhere, else carried),
with a group id that follows each group over time (dante/group_tracks.py)."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

from annotators.human.entries import Entry
from annotators.human.store import ProjectLabels
from annotators.human.tracks import track
from dante.data.csv_format import csv_chunks, relabel_csv
from dante.data.dante_format import format_group_line
from dante.data.fileio import atomic_file, atomic_write_bytes, read_text, sha256_file
from dante.data.gcff_format import GROUNDTRUTH_MAT, segment_files
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.provenance import DatasetRef, now

FORMATS = {"dante": "group_names.txt", "csv": "annotations.csv", "json": "annotations.json",
           "gcff": "gcff.zip"}  # each format's file name as the page downloads it; the last: GCFF's MATLAB segment
FORMAT_HELP = {"dante": "DANTE's group_names.txt layout", "csv": "CSV, one row per person and frame, with group ids "
               "that follow each group over time", "json": "JSON, each frame's groups and state",
               "gcff": "GCFF's MATLAB segment: groundtruth.mat at --out, features.mat and timestamps.mat beside it, "
                       "and ids.csv when person ids are not numbers (they are numbered; it loads back with its ids)"}


def label_state(entry: Entry | None, frame: Frame) -> str | None:
    """Where a frame's exported label comes from (`entry`: its entry in the project): reviewed, original,
    carried, or None (no label)."""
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


def export_chunks(dataset: Dataset, store: ProjectLabels, fmt: str) -> Iterator[tuple[str, int]]:
    """The annotations as text in the DANTE group_names.txt layout, CSV or JSON, piece by piece, each
    with the count of frames written so far: a long recording is written without its whole text (or a
    corrected copy of its frames) in memory. The labels are read at the start, all at once."""
    if fmt not in FORMATS or fmt == "gcff":
        raise InputError(f"expected a text format among {', '.join(f for f in FORMATS if f != 'gcff')}, found {fmt!r}")
    frames = dataset.frames
    with store.lock:  # one moment's labels, even while others edit
        labels = [store.reference(f) for f in frames]
        entries = [store.entry(f.key) for f in frames]
        edited = set(store.edited_keys())
        reviewed = len(store.reviewed_keys())
    if fmt == "dante":
        for k, (f, groups) in enumerate(zip(frames, labels)):
            if groups is not None:
                yield format_group_line(f.key, groups) + "\n", k + 1
        return
    if fmt == "csv":
        own = users_csv(dataset)
        if own is not None:  # the user's file: only the corrected frames' groups change
            yield relabel_csv(own, {k: store.entries[k].groups for k in edited}), len(frames)
            return
        tracks = track(labels, palette=1)
        yield from csv_chunks(frames, dataset.angle_names, group_ids=tracks.id_of, groups=labels)
        return
    tracks = track(labels, palette=1)
    head = json.dumps({
        "format": "dante-annotations/2",
        "dataset": DatasetRef.of(dataset).to_dict(),
        "exported": now(),
        "corrections_file": None if store.in_memory else str(store.path),
        "label_set": None if store.in_memory else store.label_set,
        "changed_frames": [f.key for f in frames if f.key in edited],
        "reviewed_frames": reviewed,
    }, indent=1)
    yield head[:-2] + ',\n "frames": [\n', 0
    for k, (f, groups, entry) in enumerate(zip(frames, labels, entries)):
        row = {"key": f.key, "time": f.time, "groups": [list(g) for g in groups] if groups is not None else None,
               "group_ids": [tracks.ids[k].get(frozenset(g)) for g in groups] if groups is not None else None,
               "state": label_state(entry, f), "edited": f.key in edited}
        if entry is not None and entry.state == "reviewed":  # carried labels were nobody's edit
            row.update(edited_by=entry.by, edited_at=entry.at)
        yield ("  " if k == 0 else ",\n  ") + json.dumps(row), k + 1
    yield "\n ]\n}\n", len(frames)


def export_text(dataset: Dataset, store: ProjectLabels, fmt: str) -> str:
    """The annotations as text in the DANTE group_names.txt layout, CSV or JSON."""
    return "".join(piece for piece, _ in export_chunks(dataset, store, fmt))


def gcff_segment(store: ProjectLabels) -> dict[str, bytes]:
    """The labelled data as a GCFF segment (dante/data/gcff_format.py): file name -> bytes."""
    return segment_files(store.corrected_dataset(with_carried=True).frames)


def export_bytes(dataset: Dataset, store: ProjectLabels, fmt: str) -> bytes:
    """The annotations as a file's bytes in any of FORMATS (GCFF's segment as a zip of its files)."""
    if fmt == "gcff":
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in gcff_segment(store).items():
                z.writestr(name, data)
        return buffer.getvalue()
    return export_text(dataset, store, fmt).encode("utf-8")


def export_file(path: str | Path, dataset: Dataset, store: ProjectLabels, fmt: str,
                progress: Callable[[int], None] = lambda done: None) -> None:
    """The annotations written to `path` as they are made (atomically: whole or not at all); `progress`
    hears the count of frames written."""
    if fmt == "gcff":  # groundtruth.mat at `path`, the segment's other files beside it
        for name, data in gcff_segment(store).items():
            atomic_write_bytes(path if name == GROUNDTRUTH_MAT else Path(path).with_name(name), data)
        progress(len(dataset.frames))
        return
    with atomic_file(path) as f:
        for piece, done in export_chunks(dataset, store, fmt):
            f.write(piece.encode("utf-8"))
            progress(done)
