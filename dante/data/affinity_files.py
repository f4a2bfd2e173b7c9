"""Affinity matrices by frame key, written one frame at a time (`dante predict --affinities`): .npz
(arrays f{k}_key, f{k}_ids and f{k}_affinity per frame, as numpy's savez_compressed lays them out) or
JSON ({key: {"ids": [...], "affinity": [[...]]}}), streamed so that a long recording's matrices are
never all in memory. The file appears whole when the last frame is written (dante/data/fileio.py)."""

from __future__ import annotations

import contextlib
import json
import zipfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np

from dante.data.fileio import atomic_file

JSON_DIGITS = 5  # decimals of each affinity in the JSON layout


class AffinityWriter(Protocol):
    def add(self, key: str, ids: Sequence[str], affinity: np.ndarray) -> None: ...


class NpzWriter:
    def __init__(self, f: BinaryIO):
        self.zip = zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED)
        self.count = 0

    def add(self, key: str, ids: Sequence[str], affinity: np.ndarray) -> None:
        k = self.count
        for name, array in ((f"f{k}_key", np.array(key)), (f"f{k}_ids", np.array(ids)),
                            (f"f{k}_affinity", affinity)):
            with self.zip.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
        self.count += 1


class JsonWriter:
    def __init__(self, f: BinaryIO):
        self.f, self.count = f, 0
        f.write(b"{")

    def add(self, key: str, ids: Sequence[str], affinity: np.ndarray) -> None:
        entry = {"ids": list(ids), "affinity": np.round(affinity, JSON_DIGITS).tolist()}
        self.f.write(((", " if self.count else "") + f"{json.dumps(key)}: {json.dumps(entry)}").encode("utf-8"))
        self.count += 1


@contextlib.contextmanager
def affinity_writer(path: str | Path) -> Iterator[AffinityWriter]:
    """A writer whose `add` appends one frame's matrix to `path` (.npz, else JSON)."""
    with atomic_file(path) as f:
        if str(path).endswith(".npz"):
            writer = NpzWriter(f)
            try:
                yield writer
            finally:
                writer.zip.close()
        else:
            json_writer = JsonWriter(f)
            yield json_writer
            f.write(b"}")
