"""Annotations of whole datasets kept on disk: a layer computed once for a model and a dataset is read
back at the next launch, or when the user switches back to that model version.

A file holds one layer's annotations of every frame, named by the digests of the annotator (its weights
and settings) and of the frames as loaded (not of the files: the same file read in other units, with a
robot added or another floor gives other frames), so a change to either makes another file and nothing
stale is read.
Files are written atomically in the user cache folder ($DANTE_CACHE_DIR or the platform's).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from annotators.base import Annotation, Annotator
from dante.data.fileio import atomic_write_bytes
from dante.data.registry import cache_dir
from dante.frames import Dataset, groups_to_labels, labels_to_groups

FORMAT = 2  # 2: named by the frames as loaded


class AnnotationCache:
    def __init__(self, folder: str | Path | None = None):
        self.folder = Path(folder) if folder is not None else cache_dir() / "annotations"

    def path(self, annotator: Annotator, dataset: Dataset) -> Path | None:
        digest = annotator.digest()
        if digest is None:
            return None
        return self.folder / f"v{FORMAT}-{digest[:24]}-{dataset.frames_digest()[:24]}.npz"

    def load(self, annotator: Annotator, dataset: Dataset) -> dict[str, Annotation | None] | None:
        """Every frame's annotation, or None when they were never saved (or the file is unreadable)."""
        path = self.path(annotator, dataset)
        if path is None or not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                keys, has, sizes = list(data["keys"]), data["has"], data["sizes"]
                labels, affinities, has_affinities = data["labels"], data["affinities"], bool(data["has_affinities"])
        except (OSError, ValueError, KeyError):
            return None
        if keys != [f.key for f in dataset.frames]:
            return None
        out: dict[str, Annotation | None] = {}
        at, at_a = 0, 0
        for f, present, n in zip(dataset.frames, has, sizes):
            if not present:
                out[f.key] = None
                continue
            groups = labels_to_groups(f.ids, labels[at:at + n])
            A = affinities[at_a:at_a + n * n].reshape(n, n) if has_affinities else None
            out[f.key] = Annotation(groups, A)
            at += n
            at_a += n * n if has_affinities else 0
        return out

    def save(self, annotator: Annotator, dataset: Dataset, annotations: dict[str, Annotation | None]) -> None:
        path = self.path(annotator, dataset)
        if path is None:
            return
        frames = dataset.frames
        present = [annotations.get(f.key) is not None for f in frames]
        got = [(f, a) for f in frames if (a := annotations.get(f.key)) is not None]
        matrices = [a.affinities for _, a in got]
        with_affinities = bool(got) and all(A is not None for A in matrices)
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer, keys=np.array([f.key for f in frames]), has=np.array(present),
            sizes=np.array([f.n for f in frames]), has_affinities=np.array(with_affinities),
            labels=np.concatenate([groups_to_labels(f.ids, a.groups) for f, a in got] or [np.zeros(0, np.int64)]),
            affinities=np.concatenate([A.ravel().astype(np.float64) for A in matrices if A is not None]
                                      or [np.zeros(0, np.float64)]) if with_affinities else np.zeros(0, np.float64))
        atomic_write_bytes(path, buffer.getvalue())
