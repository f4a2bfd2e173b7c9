"""The one representation of people in a scene used everywhere: `Frame` and `Dataset`."""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

Groups = tuple[tuple[str, ...], ...]
"""A partition of a frame's person ids; people alone are singleton groups."""


def wrap_angle(theta: np.ndarray | float) -> np.ndarray:
    """Angles in radians mapped to [-pi, pi)."""
    return (np.asarray(theta, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def as_groups(groups: Iterable[Iterable[str]] | None) -> Groups | None:
    """Groups given as any iterables of ids, as Groups (None stays None: unlabelled)."""
    return None if groups is None else tuple(tuple(g) for g in groups)


def partition_problem(ids: Sequence[str], groups: Iterable[Iterable[str]]) -> str | None:
    """Why `groups` is not a partition of `ids` (a sentence), or None when it is one."""
    known = set(ids)
    seen: set[str] = set()
    for group in groups:
        for pid in group:
            if pid not in known:
                return f"group member {pid!r} is not a person of this frame"
            if pid in seen:
                return f"person {pid!r} is in two groups"
            seen.add(pid)
    missing = [pid for pid in ids if pid not in seen]
    if missing:
        return f"person {missing[0]!r} is in no group (list people alone as singleton groups)"
    return None


def canonical_groups(ids: Sequence[str], groups: Iterable[Iterable[str]]) -> Groups:
    """`groups` as a checked partition of `ids`: members in frame order, groups by first member."""
    groups = [tuple(g) for g in groups if len(tuple(g))]
    problem = partition_problem(ids, groups)
    if problem:
        raise ValueError(problem)
    order = {pid: k for k, pid in enumerate(ids)}
    members = [tuple(sorted(g, key=order.__getitem__)) for g in groups]
    return tuple(sorted(members, key=lambda g: order[g[0]]))


def groups_to_labels(ids: Sequence[str], groups: Groups) -> np.ndarray:
    """(N,) int group index of each person, in the order of `groups`."""
    index = {pid: k for k, group in enumerate(groups) for pid in group}
    return np.array([index[pid] for pid in ids], dtype=np.int64)


def labels_to_groups(ids: Sequence[str], labels: Sequence[int] | np.ndarray) -> Groups:
    """The partition of `ids` in which people with the same label share a group."""
    by_label: dict[int, list[str]] = {}
    for pid, label in zip(ids, labels):
        by_label.setdefault(int(label), []).append(pid)
    return canonical_groups(ids, by_label.values())


def same_group_matrix(ids: Sequence[str], groups: Groups) -> np.ndarray:
    """(N, N) bool, True where two different people share a group of two or more."""
    labels = groups_to_labels(ids, groups)
    same = labels[:, None] == labels[None, :]
    np.fill_diagonal(same, False)
    return same


def same_partition(a: Groups | None, b: Groups | None) -> bool:
    """Two labellings of a frame are the same partition (False when either is missing)."""
    return a is not None and b is not None and set(map(frozenset, a)) == set(map(frozenset, b))


def singletons(ids: Iterable[str]) -> Groups:
    """Everyone alone."""
    return tuple((p,) for p in ids)


def group_of(groups: Groups | None) -> dict[str, frozenset]:
    """Person id -> the group they are in (people alone map to a group of one)."""
    return {p: frozenset(g) for g in groups or () for p in g}


def real_groups(groups: Groups | None) -> list[tuple[str, ...]]:
    """The groups of two or more people (None: no labels, no groups)."""
    return [tuple(g) for g in groups or () if len(g) > 1]


@dataclass(frozen=True, eq=False)
class Frame:
    """People on the floor plane at one instant."""

    key: str  # frame key as the source writes it (a time stamp in the DANTE layout)
    time: float  # seconds
    ids: tuple[str, ...]  # N person ids, unique
    positions: np.ndarray  # (N, 2) metres
    angles: np.ndarray  # (N, A) radians in [-pi, pi): head, then body where the data has it
    groups: Groups | None = None  # ground truth partition of ids; None when the frame is unlabelled
    velocity: np.ndarray | None = None  # (N, 2) metres per second, where known

    def __post_init__(self):
        n = len(self.ids)
        if len(set(self.ids)) != n:
            raise ValueError("person ids of a frame must be unique")
        positions = np.asarray(self.positions, dtype=np.float64).reshape(n, 2)
        angles = np.asarray(self.angles, dtype=np.float64)
        if angles.ndim == 1:
            angles = angles[:, None]
        if angles.ndim != 2 or angles.shape[0] != n:
            raise ValueError(f"angles must have shape (N, A) with N = {n}, not {angles.shape}")
        angles = wrap_angle(angles)
        if not (np.isfinite(positions).all() and np.isfinite(angles).all()):
            raise ValueError("positions and angles must be finite numbers")
        object.__setattr__(self, "ids", tuple(self.ids))
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "angles", angles)
        if self.velocity is not None:
            object.__setattr__(self, "velocity", np.asarray(self.velocity, np.float64).reshape(n, 2))
        if self.groups is not None:
            object.__setattr__(self, "groups", canonical_groups(self.ids, self.groups))

    @classmethod
    def unchecked(cls, key: str, time: float, ids: tuple[str, ...], positions: np.ndarray, angles: np.ndarray,
                  groups: Groups | None = None, velocity: np.ndarray | None = None) -> "Frame":
        """A frame from parts a loader has already checked in bulk for the whole file: unique ids, (N, 2)
        and (N, A) float64 arrays of finite numbers, angles wrapped, groups canonical (a 1e6-row file's
        50,000 frames are built in a fraction of the time the checks per frame take)."""
        frame = object.__new__(cls)
        for name, value in (("key", key), ("time", time), ("ids", ids), ("positions", positions), ("angles", angles),
                            ("groups", groups), ("velocity", velocity)):
            object.__setattr__(frame, name, value)
        return frame

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def labelled(self) -> bool:
        return self.groups is not None

    @property
    def truth(self) -> Groups:
        """The groups of a labelled frame (a ValueError for an unlabelled one)."""
        if self.groups is None:
            raise ValueError(f"frame {self.key!r} has no labels")
        return self.groups

    @property
    def has_body(self) -> bool:
        """Whether each person has a body angle beside the head's (angles[:, 1])."""
        return self.angles.shape[1] > 1

    def with_groups(self, groups: Iterable[Iterable[str]] | None) -> "Frame":
        """This frame with other ground truth groups (None: unlabelled)."""
        return dataclasses.replace(self, groups=as_groups(groups))

    def subset(self, keep: Sequence[int]) -> "Frame":
        """The frame restricted to the people at indices `keep` (groups restricted likewise)."""
        keep = list(keep)
        ids = tuple(self.ids[k] for k in keep)
        groups = None
        if self.groups is not None:
            kept = set(ids)
            groups = tuple(tuple(p for p in g if p in kept) for g in self.groups)
        velocity = None if self.velocity is None else self.velocity[keep]
        return Frame(self.key, self.time, ids, self.positions[keep], self.angles[keep], groups, velocity)


@dataclass
class Dataset:
    """Ordered frames plus where they came from."""

    name: str
    frames: list[Frame]
    angle_names: tuple[str, ...] = ("head",)
    units: str = "m"
    source: str = ""  # a URL, a path or a generator description
    sha256: dict[str, str] = field(default_factory=dict)  # file name -> sha256 of the loaded files
    notes: list[str] = field(default_factory=list)  # repairs and skipped lines, one line per kind
    raw_angles: tuple[float, float] | None = None  # files' angles before wrapping: (share above 2 pi, max |angle|)
    params: dict[str, dict[str, float]] = field(default_factory=dict)  # method parameters the files carry, in metres

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def has_body(self) -> bool:
        """Whether the data has a body angle beside the head's (angle_names "head", "body")."""
        return len(self.angle_names) > 1

    @property
    def labelled_frames(self) -> list[Frame]:
        return [f for f in self.frames if f.labelled]

    def index_of(self, key: str) -> int:
        """Position of the frame with `key`; KeyError naming the dataset when there is none."""
        k = self.__dict__.get("_key_index", {}).get(key)
        if k is None or k >= len(self.frames) or self.frames[k].key != key:  # new, moved or replaced frames
            self.__dict__["_key_index"] = {f.key: i for i, f in enumerate(self.frames)}
            k = self.__dict__["_key_index"].get(key)
            if k is None:
                raise KeyError(f"dataset {self.name!r} has no frame {key!r}")
        return k

    def digest(self) -> str:
        """One sha256 that identifies this data: of its files where loaded from files, else of the frames."""
        if not self.sha256:
            return self.frames_digest()
        h = hashlib.sha256()
        for name in sorted(self.sha256):
            h.update(f"{name}:{self.sha256[name]}\n".encode())
        return h.hexdigest()

    def frames_digest(self) -> str:
        """sha256 of the frames as loaded (ids, positions, angles, velocities, labels): what anything
        computed from them depends on, however the files were read (units, angle units, agents added,
        the floor of a camera, load options)."""
        return self._kept("frames_digest", self._hash_frames)

    def person_ids(self) -> tuple[str, ...]:
        """Every person id of the frames, in the order they first appear."""
        def first_seen() -> tuple[str, ...]:
            seen: dict[str, None] = {}
            last = None
            for f in self.frames:
                if f.ids is not last:  # frames of one recording often share one ids tuple
                    seen.update(dict.fromkeys(f.ids))
                    last = f.ids
            return tuple(seen)
        return self._kept("person_ids", first_seen)

    def _kept(self, name: str, compute):
        """`compute()`, kept until the list holds other frames (frames are frozen: the same frame objects
        are the same data), so asking again costs a pass over the frames' identities only."""
        same = tuple(map(id, self.frames))
        kept = self.__dict__.setdefault("_kept_values", {}).get(name)
        if kept is None or kept[0] != same:
            kept = self.__dict__["_kept_values"][name] = (same, compute())
        return kept[1]

    def _hash_frames(self) -> str:
        h = hashlib.sha256()
        texts: dict[int, bytes] = {}  # groups objects shared by several frames are written out once
        for f in self.frames:
            h.update(f.key.encode())
            h.update("\x00".join(f.ids).encode())
            h.update(np.ascontiguousarray(f.positions).tobytes())
            h.update(np.ascontiguousarray(f.angles).tobytes())
            if f.velocity is not None:
                h.update(np.ascontiguousarray(f.velocity).tobytes())
            text = texts.get(id(f.groups))
            if text is None:
                text = texts[id(f.groups)] = repr(f.groups).encode()
            h.update(text)
        return h.hexdigest()

    def summary(self) -> dict:
        """The facts `dante info` prints."""
        counts = [f.n for f in self.frames]
        sizes: dict[str, int] = {}
        for f in self.labelled_frames:
            for g in f.groups or ():
                sizes[str(len(g))] = sizes.get(str(len(g)), 0) + 1
        return {
            "name": self.name,
            "frames": len(self.frames),
            "labelled_frames": len(self.labelled_frames),
            "min_people": min(counts, default=0),
            "max_people": max(counts, default=0),
            "distinct_people": len({pid for f in self.frames for pid in f.ids}),
            "angles": list(self.angle_names),
            "units": self.units,
            "group_sizes": dict(sorted(sizes.items(), key=lambda kv: int(kv[0]))),
            "source": self.source,
            "sha256": dict(self.sha256),
            "notes": list(self.notes),
        }
