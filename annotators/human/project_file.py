"""The annotation project as a file: opening or creating it (made by the first save), the checks that it
is a project for this data, its mode and label set, folding its journal, closing it, and importing an
old JSON corrections file into a new one. It knows nothing of the labels: a `ProjectLabels`
(annotators/human/labels.py) holds one and saves its actions through it; who is to review which frames is
annotators/human/assignments.py's; paths, checks and SQLite set-up, annotators/human/sqlite_file.py's.
"""

from __future__ import annotations

import atexit
import contextlib
import getpass
import json
import os
import sqlite3
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

from dante.errors import DataFormatError, DataWarning, InputError, UserError
from dante.frames import Dataset
from dante.provenance import now

from .entries import parse_entry, write_first_action
from .file_marks import Watched
from .rescue import abandon
from .sqlite_file import (
    DAMAGED_ADVICE,
    FORMAT,
    INDEPENDENT,
    MODES,
    SCHEMA,
    SHARED,
    check_file,
    check_is_project,
    check_local,
    connect,
    damaged,
    first_meta,
    fold,
    open_project,
    project_path,
    read_project,
)


@contextlib.contextmanager
def read_as_project(path: Path) -> Iterator[None]:
    """What reading a project's tables raises, as one line naming the file: it is damaged."""
    try:
        yield
    except (sqlite3.DatabaseError, ValueError, KeyError, TypeError, AttributeError) as e:
        if isinstance(e, UserError):
            raise
        raise damaged(path, e) from None


class ProjectFile:
    """An open annotation project (thread-safe through `lock`); `mode` and `label_set` say how it works and
    which set of labels is edited through it."""

    def __init__(self, path: str | Path | None, dataset: Dataset, user: str | None = None, retarget: bool = False,
                 mode: str | None = None, label_set: str | None = None, readonly: bool = False):
        """`path` None: no file, the dataset's own labels only (nothing can be saved). `mode`: how a new
        project works (default shared); given for an existing one, it must match. `label_set`: which set
        is edited (default: ``shared``, or the user's own in an independent project). `readonly`: for
        reports (export, render, agree, training): the file is opened read-only, never created or
        changed, and refused unless it is a project (an old JSON file is imported in memory)."""
        self.dataset = dataset
        self.readonly = readonly
        self.user = user or getpass.getuser()
        self.retarget = retarget  # accept a project made for other data (its frames must still match)
        self.lock = threading.RLock()
        self._depth = 0  # how deeply `holding` is entered: nothing is folded meanwhile
        if mode is not None and mode not in MODES:
            raise InputError(f"--mode must be one of {', '.join(MODES)}, not {mode!r}")
        self._mode_wanted = mode
        self.pending_create = False  # a new project's file is made by its first save (or claim)
        self.files: Watched | None = None  # the files opened: an action checks they still are
        self._unfolded = 0.0  # when the first action not yet folded into the file was committed (0: none)
        self.in_memory = path is None
        reads_file = False  # a report reading the project file itself (read-only, its tables as they are)
        if path is None:
            self.path, self.imported = Path(os.devnull), None
            self.conn = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
        else:
            self.path, self.imported = project_path(path)
            check_file(self.path)
            reads_file = readonly and self.path.exists()  # else it reads an old JSON file, or nothing
            if reads_file:
                self.conn = read_project(self.path)
            elif readonly:  # nothing on disk to read but an old file, imported below
                self.conn = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
                self.in_memory = self.imported is None
            elif self.path.exists() or self.imported is not None:
                self._open_file()
            else:
                self.conn = sqlite3.connect(":memory:", check_same_thread=False, isolation_level=None)
                self.pending_create = True
        self._label_set_wanted = label_set
        with read_as_project(self.path):
            if not reads_file:
                self.conn.executescript(SCHEMA)
            if readonly and not reads_file and self.imported is not None:
                self._import(self.imported)
            self._settle_mode()
            self._check_dataset()
        atexit.register(self.release)

    def _open_file(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        check_local(self.path.parent)
        created = not self.path.exists()
        try:
            self.conn = connect(self.path) if created else open_project(self.path)
            check_is_project(self.path, self.conn, new_allowed=True)
            self.conn.executescript(SCHEMA)
        except sqlite3.DatabaseError as e:
            raise self.failure(e, "could not be opened") from None
        self.files = Watched.of(self.path)
        if self.files is None:
            raise UserError(f"{self.path} is gone just after it was opened; open it again")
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

    def in_transaction(self) -> bool:
        """Whether a transaction is open (False on a connection already closed by a stop)."""
        try:
            return self.conn.in_transaction
        except sqlite3.ProgrammingError:
            return False

    def failure(self, e: Exception, what: str) -> UserError:
        """One line naming the file, what failed and what to do, from an SQLite error."""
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
        if self.readonly:
            raise UserError(f"{self.path} was opened read-only (for a report); nothing can be saved to it here")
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
        if self.pending_create:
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
            raise self.failure(e, "could not be created") from None
        memory.close()
        self.pending_create = False
        self._settle_mode()  # another writer may have made the project meanwhile: its mode counts

    def release(self, wait: float = 2.0) -> None:
        """Fold the journal into the project file and close it; a store another thread holds for longer
        than `wait` seconds is left open (its actions are committed: nothing is lost)."""
        if not self.lock.acquire(timeout=wait):
            return
        try:
            if self._unfolded:
                self.fold_now()
            with contextlib.suppress(sqlite3.Error):
                self.conn.close()
            if self.files is not None:
                self.files.release()
        finally:
            self.lock.release()

    @contextlib.contextmanager
    def holding(self, begin: Callable[[], None]) -> Iterator[None]:
        """Hold the file for writing (the lock taken; `begin` called on the way in, not when nested): the
        journal is never folded meanwhile, and a transaction left open on the way out is rolled back."""
        with self.lock:
            if self._depth == 0:
                begin()
            self._depth += 1
            try:
                yield
            finally:
                self._depth -= 1
                if self._depth == 0 and self.in_transaction():
                    self.conn.rollback()

    @property
    def held(self) -> bool:
        return self._depth > 0

    def committed(self) -> None:
        """An action was committed: the journal is to be folded once the burst of actions ends."""
        self._unfolded = self._unfolded or time.monotonic()

    def move_to(self, path: Path, conn: sqlite3.Connection) -> None:
        """Save nothing more to this file (it changed under the store): its connection is abandoned, never
        closed, and everything from now on goes to `path` through `conn`."""
        abandon(self.conn)
        if self.files is not None:
            self.files.release()
        self.path, self.conn, self.files = path, conn, Watched.of(path)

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
        if self.in_memory or self.pending_create or self.held:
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
                self.conn.executemany("INSERT OR IGNORE INTO meta VALUES (?, ?)",
                                      first_meta(self.dataset, self.mode, now()))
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
        entries = {key: parse_entry(self.dataset, key, entry, *old.origins[key]) for key, entry in old.frames.items()}
        mode = self._mode_wanted or SHARED
        label_set = self.user if mode == INDEPENDENT else SHARED
        stamp = now()
        with self.conn:
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.executemany("INSERT OR IGNORE INTO meta VALUES (?, ?)", first_meta(self.dataset, mode, stamp) + [
                ("imported_from", json.dumps({"path": str(source), "sha256": old.sha256}))])
            write_first_action(self.conn, label_set, self.user, stamp, "import", entries, list(entries))
