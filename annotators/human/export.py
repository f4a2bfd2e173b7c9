"""The annotations of every frame (reviewed where reviewed, the original label elsewhere, else carried),
with a group id that follows each group over time (dante/group_tracks.py)."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from annotators.human.entries import Entry
from annotators.human.labels import ProjectLabels
from annotators.human.tracks import track
from dante.data.csv_format import csv_chunks, relabel_csv
from dante.data.dante_format import format_group_line
from dante.data.fileio import atomic_file, atomic_write_bytes, read_text, sha256_file
from dante.data.formats import writable
from dante.data.gcff_format import GROUNDTRUTH_MAT, segment_files
from dante.errors import InputError
from dante.frames import Dataset, Frame
from dante.provenance import DatasetRef, now

WRITABLE = {f.name: f for f in writable()}
FORMATS = {name: f.export_name for name, f in WRITABLE.items()}  # each format's file name as the page downloads it
FORMAT_HELP = {name: f.help for name, f in WRITABLE.items()}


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


def read_labels(dataset: Dataset, store: ProjectLabels) -> Read:
    """Every frame's labels as one moment holds them, even while others edit (read all at once)."""
    frames = dataset.frames
    with store.lock:
        return Read([store.reference(f) for f in frames], [store.entry(f.key) for f in frames],
                    set(store.edited_keys()), len(store.reviewed_keys()))


def export_chunks(dataset: Dataset, store: ProjectLabels, fmt: str, read: Read | None = None
                  ) -> Iterator[tuple[str, int]]:
    """The annotations as text in the DANTE group_names.txt layout, CSV or JSON, piece by piece, each
    with the count of frames written so far: a long recording is written without its whole text (or a
    corrected copy of its frames) in memory. The labels are `read` (default: read now, all at once)."""
    if fmt not in TEXT_WRITERS:
        raise InputError(f"expected a text format among {', '.join(TEXT_WRITERS)}, found {fmt!r}")
    yield from TEXT_WRITERS[fmt](dataset, store, read if read is not None else read_labels(dataset, store))


@dataclass
class Read:
    """The labels of every frame as one moment held them."""

    labels: list
    entries: list
    edited: set[str]
    reviewed: int

    def frames_held(self, fmt: str) -> int:
        """How many frames an export in `fmt` of these labels holds: every frame, but only the labelled
        ones in the DANTE group_names.txt layout (a line per labelled frame)."""
        return sum(groups is not None for groups in self.labels) if fmt == "dante" else len(self.labels)


def _dante_chunks(dataset: Dataset, _store: ProjectLabels, read: Read) -> Iterator[tuple[str, int]]:
    for k, (f, groups) in enumerate(zip(dataset.frames, read.labels)):
        if groups is not None:
            yield format_group_line(f.key, groups) + "\n", k + 1


def _csv_chunks(dataset: Dataset, store: ProjectLabels, read: Read) -> Iterator[tuple[str, int]]:
    own = users_csv(dataset)
    if own is not None:  # the user's file: only the corrected frames' groups change
        yield relabel_csv(own, {k: store.entries[k].groups for k in read.edited}), len(dataset.frames)
        return
    tracks = track(read.labels, palette=1)
    yield from csv_chunks(dataset.frames, dataset.angle_names, group_ids=tracks.id_of, groups=read.labels)


def _json_chunks(dataset: Dataset, store: ProjectLabels, read: Read) -> Iterator[tuple[str, int]]:
    frames = dataset.frames
    tracks = track(read.labels, palette=1)
    head = json.dumps({
        "format": "dante-annotations/2",
        "dataset": DatasetRef.of(dataset).to_dict(),
        "exported": now(),
        "corrections_file": None if store.in_memory else str(store.path),
        "label_set": None if store.in_memory else store.label_set,
        "changed_frames": [f.key for f in frames if f.key in read.edited],
        "reviewed_frames": read.reviewed,
    }, indent=1)
    yield head[:-2] + ',\n "frames": [\n', 0
    for k, (f, groups, entry) in enumerate(zip(frames, read.labels, read.entries)):
        row = {"key": f.key, "time": f.time, "groups": [list(g) for g in groups] if groups is not None else None,
               "group_ids": [tracks.ids[k].get(frozenset(g)) for g in groups] if groups is not None else None,
               "state": label_state(entry, f), "edited": f.key in read.edited}
        if entry is not None and entry.state == "reviewed":  # carried labels were nobody's edit
            row.update(edited_by=entry.by, edited_at=entry.at)
        yield ("  " if k == 0 else ",\n  ") + json.dumps(row), k + 1
    yield "\n ]\n}\n", len(frames)


# the writable formats of one file, written piece by piece (dante/data/formats.py); GCFF's several files below
TEXT_WRITERS: dict[str, Callable[[Dataset, ProjectLabels, Read], Iterator[tuple[str, int]]]] = {
    "dante": _dante_chunks, "csv": _csv_chunks, "json": _json_chunks}


def export_text(dataset: Dataset, store: ProjectLabels, fmt: str) -> str:
    """The annotations as text in the DANTE group_names.txt layout, CSV or JSON."""
    return "".join(piece for piece, _ in export_chunks(dataset, store, fmt))


def gcff_segment(store: ProjectLabels) -> dict[str, bytes]:
    """The labelled data as a GCFF segment (dante/data/gcff_format.py): file name -> bytes."""
    return segment_files(store.corrected_dataset(with_carried=True).frames)


def several_files(fmt: str) -> bool:
    """Whether the writable format `fmt` is several files (else one, of TEXT_WRITERS)."""
    if fmt not in FORMATS:
        raise InputError(f"expected a format among {', '.join(FORMATS)}, found {fmt!r}")
    return WRITABLE[fmt].several_files


def export_bytes(dataset: Dataset, store: ProjectLabels, fmt: str) -> bytes:
    """The annotations as a file's bytes in any of FORMATS (GCFF's segment as a zip of its files)."""
    if several_files(fmt):  # GCFF's segment: one zip
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in gcff_segment(store).items():
                z.writestr(name, data)
        return buffer.getvalue()
    return export_text(dataset, store, fmt).encode("utf-8")


def export_file(path: str | Path, dataset: Dataset, store: ProjectLabels, fmt: str,
                progress: Callable[[int], None] = lambda done: None, read: Read | None = None) -> None:
    """The annotations written to `path` as they are made (atomically: whole or not at all); `progress`
    hears the count of frames written; a text format writes the labels `read` (default: read now)."""
    if several_files(fmt):  # GCFF's segment: groundtruth.mat at `path`, its other files beside it
        for name, data in gcff_segment(store).items():
            atomic_write_bytes(path if name == GROUNDTRUTH_MAT else Path(path).with_name(name), data)
        progress(len(dataset.frames))
        return
    with atomic_file(path) as f:
        for piece, done in export_chunks(dataset, store, fmt, read):
            f.write(piece.encode("utf-8"))
            progress(done)
