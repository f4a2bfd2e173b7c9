"""Human corrections of group labels, saved atomically to a JSON file at every edit.

The reference label of a frame is its correction where there is one, else its original label.
Edits are pure operations on a partition (new group, join, alone); undo and redo replay them.
The file keeps, per corrected frame, the groups, who edited it and when, and an audit log of edits.
"""

from __future__ import annotations

import dataclasses
import getpass
import json
import os
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from dante.errors import DataFormatError
from dante.fileio import atomic_write_text, read_text, sha256_file
from dante.frames import Dataset, Frame, Groups, canonical_groups, partition_problem
from dante.provenance import DatasetRef, now

FORMAT = "dante-corrections/1"
USER_DIR_ENV = "DANTE_USER_DIR"


def user_data_dir() -> Path:
    """Where per-dataset annotations go by default: $DANTE_USER_DIR or the platform's user data folder."""
    if os.environ.get(USER_DIR_ENV):
        return Path(os.environ[USER_DIR_ENV]).expanduser()
    import platformdirs

    return Path(platformdirs.user_data_dir("dante-viewer"))


def default_annotations_path(dataset: Dataset, source: str) -> Path:
    """Next to the user's own data; for registered and synthetic data, in the user data folder."""
    path = Path(source).expanduser()
    if path.is_dir():
        return path / "corrections.json"
    if path.is_file():
        return path.with_name(path.name + ".corrections.json")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in dataset.name)
    return user_data_dir() / "annotations" / f"{safe}.json"


# -- edits on a partition ---------------------------------------------------------------------------

def _without(groups: Groups, members: set[str]) -> list[list[str]]:
    return [[p for p in g if p not in members] for g in groups]


def new_group(ids: Sequence[str], groups: Groups, members: Iterable[str]) -> Groups:
    """The selected people leave their groups and form one new group."""
    members = set(members)
    return canonical_groups(ids, _without(groups, members) + [[p for p in ids if p in members]])


def join_group(ids: Sequence[str], groups: Groups, members: Iterable[str], target: str) -> Groups:
    """The selected people leave their groups and join the group of `target`."""
    members = set(members) - {target}
    rest = _without(groups, members)
    for g in rest:
        if target in g:
            g.extend(p for p in ids if p in members)
    return canonical_groups(ids, rest)


def make_alone(ids: Sequence[str], groups: Groups, members: Iterable[str]) -> Groups:
    """The selected people leave their groups and stand alone."""
    members = set(members)
    return canonical_groups(ids, _without(groups, members) + [[p] for p in ids if p in members])


def alone_groups(ids: Sequence[str]) -> Groups:
    return tuple((p,) for p in ids)


@dataclass
class Edit:
    key: str
    before: Groups | None  # the correction before (None: there was none)
    after: Groups | None


class CorrectionStore:
    """Corrections of one dataset, shared by every page of the viewer (thread-safe)."""

    def __init__(self, path: str | Path, dataset: Dataset, user: str | None = None):
        self.path = Path(path)
        self.dataset = dataset
        self.user = user or getpass.getuser()
        self.lock = threading.RLock()
        self.corrected: dict[str, dict] = {}  # key -> {"groups": Groups, "by": str, "at": str}
        self.log: list[dict] = []
        self.undo_stack: list[Edit] = []
        self.redo_stack: list[Edit] = []
        self.version = 0  # bumped at every change, so readers can cache
        if self.path.exists():
            self._load()

    # -- reading ----------------------------------------------------------------------------------

    def _load(self) -> None:
        try:
            data = json.loads(read_text(self.path))
        except json.JSONDecodeError as e:
            raise DataFormatError(self.path, e.lineno, f"expected a JSON corrections file ({e.msg})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise DataFormatError(self.path, 0, f"expected a {FORMAT} file, found format {found!r}")
        for key, entry in data.get("frames", {}).items():
            try:
                frame = self.dataset.frames[self.dataset.index_of(key)]
            except KeyError:
                raise DataFormatError(self.path, 0, f"frame {key!r} is not in dataset {self.dataset.name!r}; "
                                                    "expected corrections made for this dataset") from None
            groups = entry.get("groups")
            problem = partition_problem(frame.ids, groups or [])
            if problem:
                raise DataFormatError(self.path, 0, f"frame {key!r}: expected a partition of its people; {problem}")
            self.corrected[key] = {"groups": canonical_groups(frame.ids, groups), "by": entry.get("by", ""),
                                   "at": entry.get("at", "")}
        self.log = list(data.get("log", []))

    def correction(self, key: str) -> Groups | None:
        with self.lock:
            entry = self.corrected.get(key)
            return entry["groups"] if entry else None

    def reference(self, frame: Frame) -> Groups | None:
        """The corrected groups of the frame where there are some, else its original label."""
        return self.correction(frame.key) or frame.groups

    def edited_keys(self) -> list[str]:
        with self.lock:
            return [f.key for f in self.dataset.frames if f.key in self.corrected]

    def corrected_dataset(self) -> Dataset:
        """The dataset with every frame's reference label; the corrections file counts among its files."""
        frames = [f.with_groups(self.reference(f)) for f in self.dataset.frames]
        notes = self.dataset.notes + [f"{len(self.edited_keys())} frame(s) corrected in {self.path}"]
        sha = dict(self.dataset.sha256)
        if self.path.exists():
            sha[self.path.name] = sha256_file(self.path)
        return dataclasses.replace(self.dataset, frames=frames, sha256=sha, notes=notes)

    # -- writing ----------------------------------------------------------------------------------

    def to_json(self) -> dict:
        with self.lock:
            return {"format": FORMAT,
                    "dataset": DatasetRef.of(self.dataset).to_dict(),
                    "saved": now(),
                    "frames": {k: {"groups": [list(g) for g in v["groups"]], "by": v["by"], "at": v["at"]}
                               for k, v in self.corrected.items()},
                    "log": self.log}

    def _save(self) -> None:
        atomic_write_text(self.path, json.dumps(self.to_json(), indent=1) + "\n")

    def _apply(self, key: str, groups: Groups | None, action: str) -> None:
        frame = self.dataset.frames[self.dataset.index_of(key)]
        if groups is not None and groups == frame.groups:
            groups = None  # back to the original label: no correction
        if groups is None:
            self.corrected.pop(key, None)
        else:
            self.corrected[key] = {"groups": groups, "by": self.user, "at": now()}
        self.log.append({"at": now(), "by": self.user, "frame": key, "action": action,
                         "groups": None if groups is None else [list(g) for g in groups]})
        self.version += 1
        self._save()

    def set(self, frame: Frame, groups: Groups, action: str = "edit") -> bool:
        """Make `groups` the reference of the frame; saved before returning. False if nothing changed."""
        groups = canonical_groups(frame.ids, groups)
        with self.lock:
            before = self.correction(frame.key)
            if groups == (before or frame.groups):
                return False
            self._apply(frame.key, groups, action)
            self.undo_stack.append(Edit(frame.key, before, self.correction(frame.key)))
            self.redo_stack.clear()
            return True

    def base_groups(self, frame: Frame) -> Groups:
        """What an edit starts from: the reference, or everyone alone for an unlabelled frame."""
        return self.reference(frame) or alone_groups(frame.ids)

    def _replay(self, source: list[Edit], target: list[Edit], undo: bool) -> str | None:
        with self.lock:
            if not source:
                return None
            edit = source.pop()
            self._apply(edit.key, edit.before if undo else edit.after, "undo" if undo else "redo")
            target.append(edit)
            return edit.key

    def undo(self) -> str | None:
        """Undo the last edit; returns the frame key it touched (None: nothing to undo)."""
        return self._replay(self.undo_stack, self.redo_stack, undo=True)

    def redo(self) -> str | None:
        """Redo the last undone edit; returns the frame key it touched (None: nothing to redo)."""
        return self._replay(self.redo_stack, self.undo_stack, undo=False)
