"""Group labels people give, in an SQLite annotation project: saved at every action, with undo and redo,
shared by every viewer and process that opens the project.

A project is one SQLite file (WAL journal, synchronous FULL) for one dataset. It holds label sets: the
team's ``shared`` one (shared mode: everyone edits one set, e.g. split by frame ranges), each
annotator's own (independent mode: an annotator sees only their own labels, for an agreement study)
and the adjudicated ``consensus``. A frame's label in a set is *reviewed* (someone accepted or edited
it) or *carried* (suggested from an earlier reviewed frame by annotators/suggestions.py), with who set
it and by which action. One user action (an edit or an accept, with whatever it carried forward) is
one row of ``actions`` and one row of ``changes`` per frame it changed (before and after), committed
in one transaction before it counts: a kill at any moment loses no acknowledged action and a failed
commit changes nothing. A `CorrectionStore` is one label set of a project as one page edits it; it sees
other processes' actions when it next writes or polls (the viewer polls every half second).

The reference label of a frame is its reviewed label, else the label it came with, else its carried
label. Old JSON corrections files (``NAME.json`` and ``NAME.json.log``) are imported into
``NAME.sqlite`` when given, never written.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import getpass
import hashlib
import json
import os
import sqlite3
import threading
import time
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from dante.errors import DataFormatError, DataWarning, InputError, UserError
from dante.frames import Dataset, Frame, Groups, canonical_groups, partition_problem
from dante.provenance import DatasetRef, now

from .project_file import (
    DAMAGED_ADVICE,
    FORMAT,
    INDEPENDENT,
    MODES,
    SCHEMA,
    SHARED,
    FileIdentity,
    check_file,
    check_local,
    connect,
    damaged,
    fold,
    journal_of,
    open_project,
    project_path,
)

RESTORED = "restored"  # the undo history a restart found (a tab takes it back once its own is empty)
RESTORED_DEPTH = 200  # actions of it kept: a long history would cost the start for steps nobody takes back

REVIEWED, CARRIED = "reviewed", "carried"


@dataclass(frozen=True)
class Entry:
    """A frame's saved labels in one label set."""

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


def _dumps(entry: Entry | None) -> str | None:
    return None if entry is None else json.dumps(entry.to_dict())


class CorrectionStore:
    """One label set of an annotation project, as one viewer edits it (thread-safe)."""

    def __init__(self, path: str | Path | None, dataset: Dataset, user: str | None = None, retarget: bool = False,
                 mode: str | None = None, label_set: str | None = None):
        """`path` None: no file, the dataset's own labels only (nothing can be saved). `mode`: how a new
        project works (default shared); given for an existing one, it must match. `label_set`: which set
        this store edits (default: ``shared``, or the user's own in an independent project)."""
        self.dataset = dataset
        self.user = user or getpass.getuser()
        self.retarget = retarget  # accept a project made for other data (its frames must still match)
        self.lock = threading.RLock()
        self.entries: dict[str, Entry] = {}
        self.actions = 0  # the project's last action number this store has seen (numbered from 1)
        self.undo_stacks: dict[str, list[Action]] = {}  # per origin (a page's tab): its own actions
        self.redo_stacks: dict[str, list[Action]] = {}
        self.replayed: set[str] = set()  # the frames the last undo or redo changed
        self.version = 0  # bumped at every change, so readers can cache
        self._others: set[str] = set()  # frames other writers changed since the last poll
        self._depth = 0
        if mode is not None and mode not in MODES:
            raise InputError(f"--mode must be one of {', '.join(MODES)}, not {mode!r}")
        self._mode_wanted = mode
        self._pending_create = False  # a new project's file is made by its first save (or claim)
        self.identity: FileIdentity | None = None  # the files opened: an action checks they still are
        self.lost: str | None = None  # why this store takes no more actions (its file went away)
        self._unfolded = 0.0  # when the first action not yet folded into the file was committed (0: none)
        self.in_memory = path is None
        if path is None:
            self.path, self.imported = Path(os.devnull), None
            self.conn = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
        else:
            self.path, self.imported = project_path(path)
            check_file(self.path)
            if self.path.exists() or self.imported is not None:
                self._open_file()
            else:
                self.conn = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
                self._pending_create = True
        self._label_set_wanted = label_set
        try:
            self.conn.executescript(SCHEMA)
            self._settle_mode()
            self._check_dataset()
            self._catch_up()
        except (sqlite3.DatabaseError, ValueError, KeyError, TypeError, AttributeError) as e:
            if isinstance(e, UserError):
                raise
            raise damaged(self.path, e) from None
        self._opened_at = self.actions  # the last run's history ends here (restored at the first undo or redo)
        self._restored = False
        self._assignments: dict[str, list[tuple[int, int]]] | None = None  # read again at each poll
        atexit.register(self.release)

    # -- the file ---------------------------------------------------------------------------------

    def _open_file(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        check_local(self.path.parent)
        created = not self.path.exists()
        try:
            self.conn = connect(self.path) if created else open_project(self.path)
            self.conn.executescript(SCHEMA)
        except sqlite3.DatabaseError as e:
            raise self._failure(e, "could not be opened") from None
        self.identity = FileIdentity.of(self.path)
        if self.imported is None:
            return
        if self._meta("format") is not None:
            self._check_imported(self.imported)
            return
        try:
            self._import(self.imported)
        except BaseException:
            if created:  # a failed import leaves no project behind
                self.conn.close()
                for p in (self.path, *(self.path.with_name(self.path.name + s) for s in ("-wal", "-shm"))):
                    p.unlink(missing_ok=True)
            raise

    def _check_imported(self, source: Path) -> None:
        """Warn when an old file changed after it was imported (the project is what counts now)."""
        from .legacy_json import legacy_digests

        before = json.loads(self._meta("imported_from") or "{}").get("sha256")
        if before is not None and before != legacy_digests(source):
            warnings.warn(f"{source} changed since it was imported into {self.path.name}; the project is used as "
                          f"it is (to import the file again, move {self.path.name} away)", DataWarning, stacklevel=4)

    def _in_transaction(self) -> bool:
        """Whether a transaction is open (False on a connection already closed by a stop)."""
        try:
            return self.conn.in_transaction
        except sqlite3.ProgrammingError:
            return False

    def _failure(self, e: Exception, what: str) -> UserError:
        text = str(e)
        hint = {"readonly": "the file, its folder or its file system is read-only; make it writable or pass "
                            "--annotations with another file",
                "read-only file system": "the file system is read-only; pass --annotations with a file elsewhere",
                "unable to open": "the file or its folder cannot be opened for writing (a read-only file system, "
                                  "or permissions); pass --annotations with a file elsewhere",
                "full": "the disk is full; free some space and act again",
                "locked": "another viewer held the project for too long; act again",
                "closed database": "the viewer is stopping; this action came too late to be saved",
                "not a database": f"the file is damaged or not a project: {DAMAGED_ADVICE}",
                "malformed": f"the file is damaged: {DAMAGED_ADVICE}",
                "disk i/o": "the disk failed to read or write; check it is still there and act again"}
        advice = next((h for k, h in hint.items() if k in text.lower()), "check the disk and act again")
        return UserError(f"{self.path}: {what} ({text}); nothing changed: {advice}")

    def claim(self) -> None:
        """Make sure this store can save (its file made, its folder writable), from the viewer to fail
        early. Several processes may hold one project."""
        if self.in_memory:
            raise UserError("these labels have no project to save to; pass --annotations FILE")
        folder = self.path.parent
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UserError(f"cannot create {folder} for the annotations ({e.strerror}); pass --annotations "
                            "with a writable place") from None
        if not os.access(folder, os.W_OK):
            raise UserError(f"{folder} is not writable, so labels could not be saved; pass --annotations "
                            "with a writable place")
        if self.path.exists() and not os.access(self.path, os.W_OK):
            raise UserError(f"{self.path} is read-only; make it writable or pass --annotations with another file")
        if self._pending_create:
            self._create_file()

    def _create_file(self) -> None:
        """Write the project file (what this store set up in memory goes with it)."""
        memory = self.conn
        self._open_file()
        try:
            with self.conn:
                self.conn.execute("BEGIN IMMEDIATE")
                for key, value in memory.execute("SELECT key, value FROM meta"):
                    self.conn.execute("INSERT OR IGNORE INTO meta VALUES (?, ?)", (key, value))
        except sqlite3.DatabaseError as e:
            self.conn.close()
            self.path.unlink(missing_ok=True)
            self.conn = memory
            raise self._failure(e, "could not be created") from None
        memory.close()
        self._pending_create = False
        self._settle_mode()  # another writer may have made the project meanwhile: its mode counts

    def release(self, wait: float = 2.0) -> None:
        """Fold the journal into the project file and close it; a store another thread holds for longer
        than `wait` seconds is left open (its actions are committed: nothing is lost)."""
        if not self.lock.acquire(timeout=wait):
            return
        try:
            if self._unfolded and self.lost is None:
                self.fold_now()
            with contextlib.suppress(sqlite3.Error):
                self.conn.close()
        finally:
            self.lock.release()

    FOLD_AFTER = 2.0  # seconds without an action after which the journal is folded into the file

    def fold_when_idle(self) -> bool:
        """Once a burst of actions has ended (none for FOLD_AFTER seconds), fold them into the project
        file, so that a copy of the .sqlite alone holds every action (the viewer calls it as it polls).
        True when something was folded."""
        if not self._unfolded or time.monotonic() - self._unfolded < self.FOLD_AFTER:
            return False
        with self.lock:
            return self.fold_now()

    def fold_now(self) -> bool:
        if self.in_memory or self._pending_create or self.lost is not None or self._depth:
            return False
        try:
            if fold(self.conn):
                self._unfolded = 0.0
                return True
        except sqlite3.Error:
            pass  # busy: the next poll tries again
        return False

    def _settle_mode(self) -> None:
        """The project's mode (a new one takes the mode asked for) and so the label set this store edits."""
        mode = self._mode_wanted
        self.mode = self._meta("mode") or (mode or SHARED)
        if mode is not None and self.mode != mode:
            raise UserError(f"{self.path} is a {self.mode} project; it cannot be opened as {mode} (start a new "
                            "project for another way of working)")
        self.label_set = self._label_set_wanted or (self.user if self.mode == INDEPENDENT else SHARED)

    def _meta(self, key: str) -> str | None:
        row = self.conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return row[0] if row else None

    def _check_dataset(self) -> None:
        """A new project records its data; an existing one must be for this data (or retargeted)."""
        if self._meta("format") is None:
            with self.conn:
                self.conn.execute("BEGIN IMMEDIATE")
                self.conn.executemany("INSERT OR IGNORE INTO meta VALUES (?, ?)", [
                    ("format", FORMAT), ("mode", self.mode), ("created", now()),
                    ("dataset", json.dumps(DatasetRef.of(self.dataset).to_dict()))])
            return
        if self._meta("format") != FORMAT:
            raise DataFormatError(self.path, 0, f"expected a {FORMAT} project, found {self._meta('format')!r}")
        made_for = json.loads(self._meta("dataset") or "{}")
        if made_for.get("digest") not in (None, self.dataset.digest()) and not self.retarget:
            raise DataFormatError(self.path, 0, f"expected labels of {self.dataset.name} as loaded now, but the "
                                                f"project was made for other data ({made_for.get('name', '?')}, digest "
                                                f"{str(made_for.get('digest'))[:12]}...); pass --retarget-annotations "
                                                "to use it for this data anyway")

    def _import(self, source: Path) -> None:
        """A new project from an old JSON corrections file (the file is only read)."""
        from .legacy_json import read_legacy

        old = read_legacy(source)
        if old.made_for.get("digest") not in (None, self.dataset.digest()) and not self.retarget:
            raise DataFormatError(source, 0, f"expected corrections of {self.dataset.name} as loaded now, but it was "
                                             f"made for other data ({old.made_for.get('name', '?')}); pass "
                                             "--retarget-annotations to use it for this data anyway")
        entries = {key: self._entry(key, entry, *old.origins[key]) for key, entry in old.frames.items()}
        mode = self._mode_wanted or SHARED
        label_set = self.user if mode == INDEPENDENT else SHARED
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.executemany("INSERT OR IGNORE INTO meta VALUES (?, ?)", [
                ("format", FORMAT), ("mode", mode), ("created", now()),
                ("dataset", json.dumps(DatasetRef.of(self.dataset).to_dict())),
                ("imported_from", json.dumps({"path": str(source), "sha256": old.sha256}))])
            if entries:
                first = next(iter(entries))
                self.conn.execute("INSERT INTO actions VALUES (1, ?, ?, ?, 'import', ?, NULL, ?, NULL)",
                                  (label_set, self.user, now(), first, json.dumps(list(entries))))
                for key, e in entries.items():
                    e = dataclasses.replace(e, action=1)
                    self.conn.execute("INSERT INTO changes VALUES (1, ?, NULL, ?)", (key, _dumps(e)))
                    self.conn.execute("INSERT INTO labels VALUES (?, ?, ?, ?, ?, ?, ?)",
                                      (label_set, key, json.dumps([list(g) for g in e.groups]), e.state, e.by, e.at, 1))

    # -- reading ----------------------------------------------------------------------------------

    def _entry(self, key: str, entry, source: Path | None = None, line: int = 0) -> Entry:
        where = source or self.path
        try:
            frame = self.dataset.frames[self.dataset.index_of(key)]
        except KeyError:
            raise DataFormatError(where, line, f"frame {key!r} is not in dataset {self.dataset.name!r}; "
                                            "expected labels made for this dataset") from None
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
            raise DataFormatError(where, line, f"frame {key!r}: expected state {REVIEWED} or {CARRIED}, "
                                               f"found {state!r}")
        action = entry.get("action", 0)
        return Entry(canonical_groups(frame.ids, groups), state, str(entry.get("by", "")), str(entry.get("at", "")),
                     action if isinstance(action, int) else 0)

    def _catch_up(self) -> set[str]:
        """Apply the actions committed since this store last looked (its own and other writers')."""
        last = self.conn.execute("SELECT COALESCE(MAX(number), 0) FROM actions").fetchone()[0]
        if last <= self.actions:
            return set()
        rows = self.conn.execute(
            "SELECT c.frame, c.after FROM changes c JOIN actions a ON a.number = c.action "
            "WHERE c.action > ? AND a.label_set = ? ORDER BY c.action", (self.actions, self.label_set)).fetchall()
        keys = set()
        for key, after in rows:
            if after is None:
                self.entries.pop(key, None)
            else:
                self.entries[key] = self._entry(key, json.loads(after))
            keys.add(key)
        self.actions = last
        if keys:
            self.version += 1
            self._others |= keys
        return keys

    def _restore_undo(self) -> None:
        """This annotator's undo and redo history of this label set up to when the store opened (taken back
        by a tab whose own history is empty); read once, at the first undo or redo. Each undo and redo
        names the action it took back or redid (`reverts`), so tabs that interleaved their actions and
        undos leave exactly the actions not taken back, in order."""
        self._restored = True
        stack: list[int] = []
        redo: list[int] = []
        for number, kind, reverts in self.conn.execute(
                "SELECT number, kind, reverts FROM actions WHERE label_set = ? AND by = ? AND number <= ? "
                "ORDER BY number", (self.label_set, self.user, self._opened_at)):
            if kind == "undo" and reverts in stack:
                stack.remove(reverts)
                redo.append(reverts)
            elif kind == "redo" and reverts in redo:
                redo.remove(reverts)
                stack.append(reverts)
            elif kind not in ("undo", "redo", "import"):
                stack.append(number)
                redo.clear()
        self.undo_stacks[RESTORED] = [self._saved_action(n) for n in stack[-RESTORED_DEPTH:]]
        self.redo_stacks[RESTORED] = [self._saved_action(n) for n in redo[-RESTORED_DEPTH:]]

    def _saved_action(self, number: int) -> Action:
        kind, key = self.conn.execute("SELECT kind, frame FROM actions WHERE number = ?", (number,)).fetchone()
        before: dict[str, Entry | None] = {}
        after: dict[str, Entry | None] = {}
        for frame, was, now_ in self.conn.execute("SELECT frame, before, after FROM changes WHERE action = ?",
                                                  (number,)):
            before[frame] = None if was is None else self._entry(frame, json.loads(was))
            after[frame] = None if now_ is None else self._entry(frame, json.loads(now_))
        return Action(number, kind, key, before, after)

    def poll(self) -> set[str]:
        """The frames other writers changed since the last poll (their actions applied here)."""
        with self.lock:
            if self._depth == 0 and not self._pending_create:
                try:
                    self._catch_up()
                except sqlite3.Error:
                    return set()  # busy or gone for a moment: the next poll tries again
            keys, self._others = self._others, set()
            self._assignments = None  # another viewer may have assigned frames
            return keys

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
        """The reviewed frames in time order (from the entries: a long recording's frames are not walked)."""
        with self.lock:
            keys = [k for k, e in self.entries.items() if e.state == REVIEWED]
        return sorted(keys, key=self.dataset.index_of)

    def edited_keys(self) -> list[str]:
        """Reviewed frames whose labels differ from those they came with (the corrected frames)."""
        frames, index_of = self.dataset.frames, self.dataset.index_of
        with self.lock:
            return [k for k in self.reviewed_keys() if self.entries[k].groups != frames[index_of(k)].groups]

    def labels_digest(self) -> str:
        """sha256 of this label set as it is now (each frame's groups and state)."""
        with self.lock:
            rows = sorted((k, [list(g) for g in e.groups], e.state) for k, e in self.entries.items())
        return hashlib.sha256(json.dumps(rows).encode()).hexdigest()

    def describe(self) -> str:
        """Where these labels are: the project and, unless it is the shared one, the label set."""
        return str(self.path) if self.label_set == SHARED else f"{self.path} ({self.label_set}'s labels)"

    def corrected_dataset(self) -> Dataset:
        """The dataset with every frame's reference label; the label set counts among its files."""
        with self.lock:
            frames = [f.with_groups(self.reference(f)) for f in self.dataset.frames]
            notes = self.dataset.notes + [f"{len(self.edited_keys())} frame(s) corrected in {self.describe()}"]
            sha = dict(self.dataset.sha256)
            if not self.in_memory:
                sha[f"{self.path.name}#{self.label_set}"] = self.labels_digest()
        return dataclasses.replace(self.dataset, frames=frames, sha256=sha, notes=notes)

    # -- writing ----------------------------------------------------------------------------------

    @contextlib.contextmanager
    def writing(self) -> Iterator[None]:
        """Hold the project for writing: other writers wait, and what they committed is applied first,
        so an edit computed inside starts from the labels as they are now. The actions inside commit as
        they are made."""
        with self.lock:
            if self._depth == 0:
                self._begin()
            self._depth += 1
            try:
                yield
            finally:
                self._depth -= 1
                if self._depth == 0 and self._in_transaction():
                    self.conn.rollback()

    def _begin(self) -> None:
        if self.in_memory:
            raise UserError("these labels have no project to save to; pass --annotations FILE")
        if self._pending_create:
            self.claim()
        self._check_still_open()
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            self._catch_up()
        except sqlite3.Error as e:
            if self._in_transaction():
                self.conn.rollback()
            raise self._failure(e, "this action was not saved") from None

    def _check_still_open(self) -> None:
        """Refuse to act on a project whose files are no longer the ones opened: an action committed to a
        deleted or replaced file would be acknowledged and never reloaded."""
        if self.lost is None and self.identity is not None:
            self.lost = self.identity.problem()
        if self.lost is not None:
            raise UserError(f"{self.lost}; this action was not saved, nor will any more be: put the file back, or "
                            "restart the viewer on the project (every action acknowledged before is in it, or in "
                            "a copy made with `dante backup`)")

    def _commit(self, kind: str, key: str, after: dict[str, Entry | None], reverts: int | None = None) -> Action:
        """Save one action (inside `writing`); the entries change here only once it is committed."""
        if not self._in_transaction():
            self._begin()
        number = self.actions + 1
        after = {k: None if e is None else dataclasses.replace(e, action=number) for k, e in after.items()}
        before = {k: self.entries.get(k) for k in after}
        done = after.get(key)
        try:
            self.conn.execute("INSERT INTO actions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", (
                number, self.label_set, self.user, now(), kind, key,
                None if done is None else json.dumps([list(g) for g in done.groups]),
                json.dumps([k for k in after if k != key]), reverts))
            self.conn.executemany("INSERT INTO changes VALUES (?, ?, ?, ?)",
                                  [(number, k, _dumps(before[k]), _dumps(e)) for k, e in after.items()])
            for k, e in after.items():
                if e is None:
                    self.conn.execute("DELETE FROM labels WHERE label_set = ? AND frame = ?", (self.label_set, k))
                else:
                    self.conn.execute("INSERT OR REPLACE INTO labels VALUES (?, ?, ?, ?, ?, ?, ?)", (
                        self.label_set, k, json.dumps([list(g) for g in e.groups]), e.state, e.by, e.at, number))
            self.conn.commit()
        except sqlite3.Error as error:
            if self._in_transaction():
                self.conn.rollback()
            raise self._failure(error, "this action was not saved") from None
        self._unfolded = self._unfolded or time.monotonic()
        if self.identity is not None and not journal_of(self.path).exists():  # deleted under this viewer: SQLite
            with contextlib.suppress(sqlite3.Error):  # still holds it open, so its actions go into the file now
                fold(self.conn)
        for k, e in after.items():
            if e is None:
                self.entries.pop(k, None)
            else:
                self.entries[k] = e
        self.actions = number
        self.version += 1
        return Action(number, kind, key, before, after)

    def act(self, frame: Frame, groups: Groups, kind: str = "edit", carry: Iterable[tuple[str, Groups]] = (),
            clear: Iterable[str] = (), origin: str = "") -> bool:
        """One user action: the frame's labels become `groups`, reviewed; the frames of `carry` get carried
        labels and those of `clear` lose theirs (never touching reviewed frames). Saved before returning;
        False (nothing saved) when it changes nothing."""
        return self.act_span([(frame, groups)], kind, carry, clear, origin)

    def act_span(self, reviewed: Sequence[tuple[Frame, Groups]], kind: str, carry: Iterable[tuple[str, Groups]] = (),
                 clear: Iterable[str] = (), origin: str = "") -> bool:
        """One user action over several frames (a span accepted by playback, a range): each frame's labels
        become its groups, reviewed, with `carry` and `clear` as in `act`; one action and one step of
        undo for `origin` (a page's tab). The action is on the last frame."""
        if not reviewed:
            return False
        with self.writing():
            stamp = now()
            after: dict[str, Entry | None] = {k: None for k in clear if self.carried(k) is not None}
            for k, g in carry:
                if not self.is_reviewed(k):
                    after[k] = Entry(g, CARRIED, self.user, stamp)
            for frame, groups in reviewed:
                after[frame.key] = Entry(canonical_groups(frame.ids, groups), REVIEWED, self.user, stamp)
            if all(self._same(self.entries.get(k), e) for k, e in after.items()):
                return False
            self.undo_stacks.setdefault(origin, []).append(self._commit(kind, reviewed[-1][0].key, after))
            self.redo_stacks.pop(origin, None)
            return True

    @staticmethod
    def _same(a: Entry | None, b: Entry | None) -> bool:
        if a is None or b is None:
            return a is b
        return (a.groups, a.state) == (b.groups, b.state)

    def set(self, frame: Frame, groups: Groups, action: str = "edit") -> bool:
        """Make `groups` the frame's reviewed labels, carrying nothing (see `act`)."""
        return self.act(frame, groups, action)

    def _replay(self, origin: str, undo: bool) -> str | None:
        if not self._restored:
            with self.lock:
                self._restore_undo()
        stacks = self.undo_stacks if undo else self.redo_stacks
        if not stacks.get(origin) and stacks.get(RESTORED):  # a tab with no history of its own: the last run's
            origin = RESTORED
        source = stacks.setdefault(origin, [])
        target = (self.redo_stacks if undo else self.undo_stacks).setdefault(origin, [])
        with self.writing():
            if not source:
                return None
            action = source[-1]
            now_expected, restore = (action.after, action.before) if undo else (action.before, action.after)
            moved = {k for k in restore if not self._same(self.entries.get(k), now_expected[k])}
            if action.key in moved:
                e = self.entries.get(action.key)
                who = f"{e.by} (action {e.action})" if e is not None else "someone"
                raise UserError(f"frame {action.key} was changed by {who} since; {'undoing' if undo else 'redoing'} "
                                "would overwrite that, so nothing changed")
            done = self._commit("undo" if undo else "redo", action.key,
                                {k: e for k, e in restore.items() if k not in moved}, reverts=action.number)
            source.pop()  # only once it is saved: a failed save leaves it to be undone (or redone) again
            target.append(Action(done.number, action.kind, action.key, action.before, action.after))
            self.replayed = set(done.after)
            return action.key

    def undo(self, origin: str = "") -> str | None:
        """Undo `origin`'s last action with everything it carried; returns the frame key it was on (None:
        nothing to undo). Frames someone changed since keep their change."""
        return self._replay(origin, undo=True)

    def redo(self, origin: str = "") -> str | None:
        """Redo `origin`'s last undone action; returns the frame key it was on (None: nothing to redo)."""
        return self._replay(origin, undo=False)

    # -- the team -----------------------------------------------------------------------------------

    def assign(self, annotator: str, ranges: Sequence[tuple[int, int]]) -> None:
        """The frame ranges (first, last index, inclusive) an annotator is to review, replacing theirs."""
        n = len(self.dataset)
        for first, last in ranges:
            if not 0 <= first <= last < n:
                raise InputError(f"frames {first}-{last} for {annotator}: expected a range within 0-{n - 1}")
        with self.writing():
            self.conn.execute("DELETE FROM assignments WHERE annotator = ?", (annotator,))
            self.conn.executemany("INSERT INTO assignments VALUES (?, ?, ?)", [(annotator, a, b) for a, b in ranges])
            self.conn.commit()
            self._assignments = None

    def assignments(self) -> dict[str, list[tuple[int, int]]]:
        """Each annotator's frame ranges (read from the project once per poll: the page asks at every draw)."""
        with self.lock:
            if self._assignments is None:
                rows = self.conn.execute("SELECT annotator, first, last FROM assignments ORDER BY annotator, first")
                self._assignments = {}
                for who, first, last in rows:
                    self._assignments.setdefault(who, []).append((first, last))
            return {who: list(ranges) for who, ranges in self._assignments.items()}
