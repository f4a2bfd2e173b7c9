"""Human corrections of group labels, saved at every action, with undo and redo.

Edits are pure operations on a partition (new group, join, alone); `fewest_edits` plans the fewest of
them that turn one partition into another. A `CorrectionStore` keeps, per frame, labels that are either
*reviewed* (the user accepted or edited them) or *carried* (suggested from an earlier reviewed frame by
annotators/suggestions.py), who set them and by which action. One user action (an edit or an accept,
with whatever it carried forward) is one entry of an append-only log and one step of undo.

The reference label of a frame is its reviewed label, else the label it came with, else its carried
label. ``NAME.json.log`` is the log, one JSON line per action with every entry it changed, appended and
made durable before the action counts: saving costs the same after ten actions or ten thousand.
``NAME.json`` is a snapshot of every frame's labels up to the action it names, rewritten atomically
every SNAPSHOT_ACTIONS actions, at the first action SNAPSHOT_SECONDS after the last rewrite, and when
the writer exits; reading replays the log's later actions onto it, so a kill at any moment loses no
acknowledged action.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import getpass
import json
import os
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from dante.data.fileio import append_lines, atomic_write_text, read_text, sha256_file
from dante.errors import DataFormatError, InputError, UserError
from dante.frames import Dataset, Frame, Groups, canonical_groups, partition_problem
from dante.provenance import DatasetRef, now
from dante.resources import user_data_dir

FORMAT = "dante-corrections/3"  # 3: the snapshot may lag the log, whose actions carry their entries
FORMATS_READ = ("dante-corrections/1", "dante-corrections/2", FORMAT)
SNAPSHOT_ACTIONS = 100  # the snapshot is rewritten once the log holds this many actions beyond it
SNAPSHOT_SECONDS = 30.0  # ... or at the first action this long after the last rewrite
def default_annotations_path(dataset: Dataset, source: str) -> Path:
    """Next to the user's own data; for registered and synthetic data, in the user data folder."""
    path = Path(source).expanduser()
    if path.is_dir():
        return path / "corrections.json"
    if path.is_file():
        return path.with_name(path.name + ".corrections.json")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in dataset.name)
    return user_data_dir() / "annotations" / f"{safe}.json"


REVIEWED, CARRIED = "reviewed", "carried"


@dataclass(frozen=True)
class Entry:
    """A frame's saved labels."""

    groups: Groups
    state: str  # REVIEWED or CARRIED
    by: str = ""
    at: str = ""
    action: int = 0  # the action that set it

    def to_dict(self) -> dict:
        return {"groups": [list(g) for g in self.groups], "state": self.state, "by": self.by, "at": self.at,
                "action": self.action}


@dataclass
class Action:
    """One user action: the entries it changed, before and after (None: no entry)."""

    number: int
    kind: str
    key: str  # the frame the user acted on
    before: dict[str, Entry | None]
    after: dict[str, Entry | None]


def later_actions(log_path: Path, after: int) -> Iterable[tuple[int, dict]]:
    """(line number, record) of each logged action numbered above `after` that carries its entries."""
    lines = read_text(log_path).splitlines() if log_path.exists() else []
    for number, line in enumerate(lines, 1):
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines):
                return  # cut short by a crash while being written: that action never counted
            raise DataFormatError(log_path, number, "expected one JSON action per line") from None
        if not isinstance(record, dict) or not isinstance(record.get("action"), int):
            raise DataFormatError(log_path, number, "expected a JSON object with an action number")
        if record["action"] > after and isinstance(record.get("entries"), dict):
            yield number, record  # (version-2 logs never lag their snapshot and carry no entries)


def saved_frames(path: str | Path) -> dict[str, dict]:
    """Every frame's saved entry in a corrections file, as plain JSON, with the log replayed: what a
    script reading the file should use, since the snapshot may lag the log."""
    path = Path(path)
    if not path.exists():
        return {}
    data = json.loads(read_text(path))
    frames = dict(data.get("frames", {}))
    for _, record in later_actions(path.with_name(path.name + ".log"), int(data.get("actions", 0))):
        for key, entry in record["entries"].items():
            if entry is None:
                frames.pop(key, None)
            else:
                frames[key] = entry
    return frames


class CorrectionStore:
    """Corrections of one dataset, shared by every page of the viewer (thread-safe)."""

    def __init__(self, path: str | Path | None, dataset: Dataset, user: str | None = None, retarget: bool = False):
        """`path` None: no file, the dataset's own labels only (nothing can be saved)."""
        path = Path(path) if path is not None else Path(os.devnull).with_name(".dante-no-corrections.json")
        self.in_memory = path.name == ".dante-no-corrections.json"
        self.path = path.resolve() if path.is_symlink() else path  # a link is followed: its target is the file
        if self.path.is_dir():
            raise InputError(f"{path} is a folder; expected a corrections file (e.g. {path / 'corrections.json'})")
        self.log_path = self.path.with_name(self.path.name + ".log")
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self.retarget = retarget  # accept a file made for other data (its frames must still match)
        self._lock_fd: int | None = None
        self._seen: tuple[int, int] | None = None  # (mtime, size) of the file as last read or written
        self.dataset = dataset
        self.user = user or getpass.getuser()
        self.lock = threading.RLock()
        self.entries: dict[str, Entry] = {}
        self.extra: dict = {}  # fields of the file this version does not know, kept as they were
        self.actions = 0  # numbered from 1
        self.undo_stack: list[Action] = []
        self.replayed: set[str] = set()  # the frames the last undo or redo changed
        self.redo_stack: list[Action] = []
        self.version = 0  # bumped at every change, so readers can cache
        self.legacy_log: list[dict] = []  # a version-1 file's log, moved to the log file at the first save
        self.snapshot_actions = 0  # the last action the snapshot file holds
        self._snapshot_at = time.monotonic()
        if self.path.exists():
            self._load()
            self._replay_log()
        self._seen = self._stamp()

    # -- one writer at a time ---------------------------------------------------------------------

    def _stamp(self) -> tuple:
        """What tells whether anyone else wrote the snapshot or the log: their times and sizes."""
        def of(path: Path):
            try:
                st = path.stat()
            except FileNotFoundError:
                return None
            return st.st_mtime_ns, st.st_size
        return of(self.path), of(self.log_path)

    def claim(self) -> None:
        """Become the one writer of the file (before the first save, or at once from the viewer to fail
        early): its folder and the file must be writable, no other process may hold it (the lock goes
        with the process, however it ends), and temporary files a crash left behind are removed."""
        if self._lock_fd is not None:
            return
        if self.in_memory:
            raise UserError("these labels have no corrections file to save to; pass --annotations FILE")
        import fcntl
        import socket
        import time

        folder = self.path.parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"cannot create {folder} for the corrections ({e.strerror}); pass --annotations "
                            "with a writable place") from None
        if not os.access(folder, os.W_OK):
            raise UserError(f"{folder} is not writable, so corrections could not be saved; pass --annotations "
                            "with a writable place")
        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise UserError(f"{self.path} is read-only; make it writable or pass --annotations with another file")
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 500).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise UserError(f"{self.path} is open for writing by {holder}; close that viewer (or wait for it) "
                            "before changing the same corrections here") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"process {os.getpid()} of {self.user} on {socket.gethostname()}, since "
                     f"{time.strftime('%Y-%m-%d %H:%M:%S')}".encode())
        self._lock_fd = fd
        for stale in folder.glob(f".{self.path.name}.*.tmp"):  # only a crashed writer leaves these
            stale.unlink(missing_ok=True)
        untouched = self._stamp() == self._seen
        self._trim_log()
        if untouched:  # else a hand edit since reading stays noticed
            self._seen = self._stamp()
        atexit.register(self.release)

    def release(self) -> None:
        """Write the snapshot and let go of the file (also at exit; a kill leaves it to the log)."""
        if self._lock_fd is not None:
            self.snapshot()
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- reading ----------------------------------------------------------------------------------

    def _load(self) -> None:
        try:
            data = json.loads(read_text(self.path))
        except json.JSONDecodeError as e:
            raise DataFormatError(self.path, e.lineno, f"expected a JSON corrections file ({e.msg})") from None
        if not isinstance(data, dict) or data.get("format") not in FORMATS_READ:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise DataFormatError(self.path, 0, f"expected a {FORMAT} file, found format {found!r}")
        made_for = data.get("dataset", {}) if isinstance(data.get("dataset"), dict) else {}
        if made_for.get("digest") not in (None, self.dataset.digest()) and not self.retarget:
            raise DataFormatError(self.path, 0, f"expected corrections of {self.dataset.name} as loaded now, but it "
                                                f"was made for other data ({made_for.get('name', '?')}, digest "
                                                f"{str(made_for.get('digest'))[:12]}...); pass --retarget-annotations "
                                                "to use it for this data anyway")
        frames = data.get("frames", {})
        if not isinstance(frames, dict):
            raise DataFormatError(self.path, 0, f"expected 'frames' to map frame keys to labels, found "
                                                f"{type(frames).__name__}")
        for key, entry in frames.items():
            self.entries[key] = self._entry(key, entry)
        log = data.get("log", [])
        if not isinstance(log, list):
            raise DataFormatError(self.path, 0, f"expected 'log' to be a list of edits, found {type(log).__name__}")
        self.legacy_log = log
        self.actions = int(data.get("actions", len(log)))
        self.extra = {k: v for k, v in data.items() if k not in ("format", "dataset", "saved", "frames", "log",
                                                                 "actions")}

    def _replay_log(self) -> None:
        """Apply the log's actions beyond the snapshot (a writer that was killed had not rewritten it)."""
        self.snapshot_actions = self.actions
        for line, record in later_actions(self.log_path, self.actions):
            for key, entry in record["entries"].items():
                if entry is None:
                    self.entries.pop(key, None)
                else:
                    self.entries[key] = self._entry(key, entry, self.log_path, line)
            self.actions = record["action"]

    def _trim_log(self) -> None:
        """Drop a last line that a crash cut short, so the next action starts a line of its own."""
        if not self.log_path.exists():
            return
        data = self.log_path.read_bytes()
        if data and not data.endswith(b"\n"):
            os.truncate(self.log_path, data.rfind(b"\n") + 1)

    def _entry(self, key: str, entry, source: Path | None = None, line: int = 0) -> Entry:
        where = source or self.path
        try:
            frame = self.dataset.frames[self.dataset.index_of(key)]
        except KeyError:
            raise DataFormatError(where, line, f"frame {key!r} is not in dataset {self.dataset.name!r}; "
                                                "expected corrections made for this dataset") from None
        if not isinstance(entry, dict) or not isinstance(entry.get("groups"), list):
            raise DataFormatError(where, line, f"frame {key!r}: expected {{\"groups\": [[id, ...], ...]}}, "
                                                f"found {json.dumps(entry)[:60]}")
        groups = entry["groups"]
        if not all(isinstance(g, list) and all(isinstance(p, str) for p in g) for g in groups):
            raise DataFormatError(where, line, f"frame {key!r}: expected groups as lists of person ids")
        problem = partition_problem(frame.ids, groups)
        if problem:
            raise DataFormatError(where, line, f"frame {key!r}: expected a partition of its people; {problem}")
        state = entry.get("state", REVIEWED)
        if state not in (REVIEWED, CARRIED):
            raise DataFormatError(where, line, f"frame {key!r}: expected state {REVIEWED} or {CARRIED}, found "
                                                f"{state!r}")
        return Entry(canonical_groups(frame.ids, groups), state, str(entry.get("by", "")), str(entry.get("at", "")),
                     int(entry.get("action", 0)))

    def entry(self, key: str) -> Entry | None:
        with self.lock:
            return self.entries.get(key)

    def action_of(self, key: str) -> int:
        """The number of the action that set a frame's labels (0: none)."""
        e = self.entry(key)
        return 0 if e is None else e.action

    def correction(self, key: str) -> Groups | None:
        """The reviewed labels of a frame (None: not reviewed)."""
        e = self.entry(key)
        return e.groups if e is not None and e.state == REVIEWED else None

    def carried(self, key: str) -> Groups | None:
        e = self.entry(key)
        return e.groups if e is not None and e.state == CARRIED else None

    def is_reviewed(self, key: str) -> bool:
        e = self.entry(key)
        return e is not None and e.state == REVIEWED

    def reference(self, frame: Frame) -> Groups | None:
        """The frame's reviewed labels, else the labels it came with, else its carried labels."""
        e = self.entry(frame.key)
        if e is not None and e.state == REVIEWED:
            return e.groups
        return frame.groups or (e.groups if e is not None else None)

    def reviewed_keys(self) -> list[str]:
        with self.lock:
            return [f.key for f in self.dataset.frames if self.is_reviewed(f.key)]

    def edited_keys(self) -> list[str]:
        """Reviewed frames whose labels differ from those they came with (the corrected frames)."""
        with self.lock:
            return [f.key for f in self.dataset.frames if self.is_reviewed(f.key)
                    and self.entries[f.key].groups != f.groups]

    def corrected_dataset(self) -> Dataset:
        """The dataset with every frame's reference label; the corrections file counts among its files."""
        frames = [f.with_groups(self.reference(f)) for f in self.dataset.frames]
        notes = self.dataset.notes + [f"{len(self.edited_keys())} frame(s) corrected in {self.path}"]
        sha = {**self.dataset.sha256, **self.file_digests()}
        return dataclasses.replace(self.dataset, frames=frames, sha256=sha, notes=notes)

    # -- writing ----------------------------------------------------------------------------------

    def to_json(self) -> dict:
        with self.lock:
            return {**self.extra, "format": FORMAT, "dataset": DatasetRef.of(self.dataset).to_dict(), "saved": now(),
                    "actions": self.actions, "frames": {k: e.to_dict() for k, e in self.entries.items()}}

    def _save(self, record: dict) -> None:
        """The action is saved once its log line is durable; the snapshot follows now and then. Files
        changed by anyone else since they were read are never written."""
        self.claim()
        if self._stamp() != self._seen:
            raise UserError(f"{self.path} was changed outside this viewer since it was read, so it is not "
                            "overwritten; this action was not saved. Restart the viewer to load the file as it is now")
        size = self.log_path.stat().st_size if self.log_path.exists() else 0
        try:
            append_lines(self.log_path, [json.dumps(r) for r in self.legacy_log] + [json.dumps(record)])
        except OSError:
            with contextlib.suppress(OSError):  # a line half written would hide the next one
                os.truncate(self.log_path, size)
            self._seen = self._stamp()  # as it was, but for the time stamp of our own truncation
            raise
        self.legacy_log = []
        self._seen = self._stamp()
        if (not self.path.exists() or self.actions - self.snapshot_actions >= SNAPSHOT_ACTIONS
                or time.monotonic() - self._snapshot_at >= SNAPSHOT_SECONDS):
            self.snapshot()

    def snapshot(self) -> None:
        """Rewrite the snapshot with every action so far (the log already holds them all). A failure is
        no loss: the next action tries again."""
        with self.lock:
            if self._lock_fd is None or self.snapshot_actions == self.actions:
                return
            if self._stamp() != self._seen:
                return  # changed by hand: never overwritten (the next action says so)
            try:
                atomic_write_text(self.path, json.dumps(self.to_json(), indent=1) + "\n")
            except OSError:
                return
            self.snapshot_actions, self._snapshot_at = self.actions, time.monotonic()
            self._seen = self._stamp()

    def file_digests(self) -> dict[str, str]:
        """sha256 of the files that hold these corrections, up to date (the snapshot written first)."""
        self.snapshot()
        return {p.name: sha256_file(p) for p in (self.path, self.log_path) if not self.in_memory and p.exists()}

    def _commit(self, kind: str, key: str, after: dict[str, Entry | None]) -> Action:
        before = {k: self.entries.get(k) for k in after}
        for k, e in after.items():
            if e is None:
                self.entries.pop(k, None)
            else:
                self.entries[k] = e
        self.actions += 1
        self.version += 1
        carried = [k for k, e in after.items() if k != key]
        record = {"action": self.actions, "at": now(), "by": self.user, "kind": kind, "frame": key,
                  "groups": None if (done := after.get(key)) is None else [list(g) for g in done.groups],
                  "carried": carried, "entries": {k: None if e is None else e.to_dict() for k, e in after.items()}}
        try:
            self._save(record)
        except (OSError, UserError):
            for k, e in before.items():  # the page stays as the file is
                if e is None:
                    self.entries.pop(k, None)
                else:
                    self.entries[k] = e
            self.actions -= 1
            raise
        return Action(self.actions, kind, key, before, after)

    def act(self, frame: Frame, groups: Groups, kind: str = "edit", carry: Iterable[tuple[str, Groups]] = (),
            clear: Iterable[str] = ()) -> bool:
        """One user action: the frame's labels become `groups`, reviewed; the frames of `carry` get carried
        labels and those of `clear` lose theirs (never touching reviewed frames). Saved before returning;
        False (nothing saved) when it changes nothing."""
        return self.act_span([(frame, groups)], kind, carry, clear)

    def act_span(self, reviewed: Sequence[tuple[Frame, Groups]], kind: str, carry: Iterable[tuple[str, Groups]] = (),
                 clear: Iterable[str] = ()) -> bool:
        """One user action over several frames (a span accepted by playback, a range): each frame's labels
        become its groups, reviewed, with `carry` and `clear` as in `act`; one entry of the log and one
        step of undo. The action is on the last frame."""
        if not reviewed:
            return False
        with self.lock:
            stamp, number = now(), self.actions + 1
            after: dict[str, Entry | None] = {k: None for k in clear if self.carried(k) is not None}
            for k, g in carry:
                if not self.is_reviewed(k):
                    after[k] = Entry(g, CARRIED, self.user, stamp, number)
            for frame, groups in reviewed:
                after[frame.key] = Entry(canonical_groups(frame.ids, groups), REVIEWED, self.user, stamp, number)
            if all(self._same(self.entries.get(k), e) for k, e in after.items()):
                return False
            self.undo_stack.append(self._commit(kind, reviewed[-1][0].key, after))
            self.redo_stack.clear()
            return True

    @staticmethod
    def _same(a: Entry | None, b: Entry | None) -> bool:
        if a is None or b is None:
            return a is b
        return (a.groups, a.state) == (b.groups, b.state)

    def set(self, frame: Frame, groups: Groups, action: str = "edit") -> bool:
        """Make `groups` the frame's reviewed labels, carrying nothing (see `act`)."""
        return self.act(frame, groups, action)

    def _replay(self, source: list[Action], target: list[Action], undo: bool) -> str | None:
        with self.lock:
            if not source:
                return None
            action = source[-1]
            done = self._commit("undo" if undo else "redo", action.key, action.before if undo else action.after)
            source.pop()  # only once it is saved: a failed save leaves it to be undone (or redone) again
            target.append(Action(done.number, action.kind, action.key, action.before, action.after))
            self.replayed = set(action.after)
            return action.key

    def undo(self) -> str | None:
        """Undo the last action with everything it carried; returns the frame key it was on (None: none)."""
        return self._replay(self.undo_stack, self.redo_stack, undo=True)

    def redo(self) -> str | None:
        """Redo the last undone action; returns the frame key it was on (None: nothing to redo)."""
        return self._replay(self.redo_stack, self.undo_stack, undo=False)
