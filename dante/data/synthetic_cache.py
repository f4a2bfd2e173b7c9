"""Large synthetic scenes kept in the user's cache: the simulation steps the room one time step after
another (vectorised over people: 48 people x 50,000 frames take about 20 s on a 2-core machine), so a
scene of CACHE_FROM person-frames or more is generated once, with a progress bar, and read back from an
.npz in about a second on every later launch. The file's name holds the scene's settings, the
simulation's VERSION and its source code, so a changed simulation never reads an old scene; a damaged
file is generated again."""

from __future__ import annotations

import hashlib
import io
import sys
import zipfile
from pathlib import Path

import numpy as np

from dante.data import synthetic
from dante.data.fileio import atomic_write_bytes
from dante.frames import Dataset, Frame, Groups

CACHE_FROM = 200_000  # person-frames (people x frames) from which a scene is cached


def cache_path(config: synthetic.SyntheticConfig, folder: Path) -> Path:
    code = Path(synthetic.__file__).read_bytes()
    digest = hashlib.sha256(f"{config.describe()}\0{synthetic.VERSION}\0".encode() + code).hexdigest()[:20]
    return folder / "synthetic" / f"people{config.people}-frames{config.frames}-{digest}.npz"


def synthetic_dataset(config: synthetic.SyntheticConfig, name: str = "synthetic", folder: Path | None = None,
                      progress: bool = True) -> Dataset:
    """`synthetic.generate(config)`, read from the cache where it was generated before (large scenes)."""
    if config.people * config.frames < CACHE_FROM:
        return synthetic.generate(config, name)
    if folder is None:
        from dante.data.registry import cache_dir

        folder = cache_dir()
    path = cache_path(config, folder)
    if path.exists():
        try:
            return read_scene(path, config, name)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):
            pass  # damaged or cut short: generated again below
    dataset = generate_with_bar(config, name, progress)
    try:
        write_scene(path, dataset)
    except OSError:
        pass  # a cache that cannot be written costs the next launch time, nothing else
    return dataset


def generate_with_bar(config: synthetic.SyntheticConfig, name: str, progress: bool) -> Dataset:
    from tqdm import tqdm

    with tqdm(total=config.frames, desc=f"simulating {config.people} people", unit="frame", file=sys.stderr,
              disable=None if progress else True, leave=False) as bar:
        return synthetic.generate(config, name, stepped=bar.update)


def write_scene(path: Path, dataset: Dataset) -> None:
    """The frames as arrays (uncompressed: reading is what must be quick), each frame's groups as numbers
    into a table of the distinct groups."""
    frames = dataset.frames
    ids = frames[0].ids if frames else ()
    place = {pid: i for i, pid in enumerate(ids)}
    table: dict[tuple[str, ...], int] = {}
    rows = np.full((len(frames), len(ids)), -1, np.int32)  # group numbers of each frame, in its order
    for k, f in enumerate(frames):
        numbers = [table.setdefault(g, len(table)) for g in f.groups or ()]
        rows[k, :len(numbers)] = numbers
    members = [place[pid] for g in table for pid in g]
    offsets = np.cumsum([0] + [len(g) for g in table])
    buffer = io.BytesIO()
    np.savez(buffer, ids=np.array(ids), keys=np.array([f.key for f in frames]),
             times=np.array([f.time for f in frames]), positions=np.stack([f.positions for f in frames]),
             angles=np.stack([f.angles for f in frames]),
             velocity=np.stack([np.asarray(f.velocity) for f in frames]), groups=rows,
             members=np.array(members, np.int32), offsets=offsets)
    atomic_write_bytes(path, buffer.getvalue())


def read_scene(path: Path, config: synthetic.SyntheticConfig, name: str) -> Dataset:
    with np.load(path, allow_pickle=False) as z:
        ids = tuple(str(i) for i in z["ids"])
        keys, times = [str(k) for k in z["keys"]], z["times"].tolist()
        positions, angles, velocity, rows = z["positions"], z["angles"], z["velocity"], z["groups"]
        members, offsets = z["members"].tolist(), z["offsets"].tolist()
    if len(keys) != config.frames or positions.shape != (config.frames, len(ids), 2):
        raise ValueError(f"{path}: expected {config.frames} frames")
    table = [tuple(ids[i] for i in members[a:b]) for a, b in zip(offsets[:-1], offsets[1:])]
    known: dict[bytes, Groups] = {}  # neighbouring frames often share their groups
    frames = []
    for k in range(len(keys)):
        row = rows[k]
        groups = known.get(row.tobytes())
        if groups is None:
            groups = known[row.tobytes()] = tuple(table[g] for g in row.tolist() if g >= 0)
        frames.append(Frame.unchecked(keys[k], times[k], ids, positions[k], angles[k], groups, velocity[k]))
    return synthetic.scene_dataset(config, frames, name)
