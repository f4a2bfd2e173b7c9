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
commit changes nothing. A `ProjectLabels` is one label set of a project as one page edits it; it sees
other processes' actions when it next writes or polls (the viewer polls every half second). Before each
action it checks the file is still the one it wrote (annotators/human/file_marks.py); if not, it saves
nothing more there and goes on in a project beside it (annotators/human/rescue.py).

The reference label of a frame is its reviewed label, else the label it came with, else its carried
label. Old JSON corrections files (``NAME.json`` and ``NAME.json.log``) are imported into
``NAME.sqlite`` when given, never written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import sqlite3
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from dante.errors import UserError
from dante.frames import Dataset, Frame, Groups, canonical_groups
from dante.provenance import now

from .assignments import Assignments
from .entries import CARRIED, REVIEWED, Action, Entry, dumps_entry, dumps_groups, parse_entry
from .file_marks import VERIFY, FileMarks, Watched
from .project_file import ProjectFile, read_as_project
from .rescue import write_rescue
from .sqlite_file import SHARED, damaged
from .undo_history import restored_history

__all__ = ["CARRIED", "REVIEWED", "Action", "ProjectLabels", "Entry"]

RESTORED = "restored"  # the undo history a restart found (a tab takes it back once its own is empty)


def new_ledger():
    """An empty digest of action rows (a store's, or one read afresh to compare with it)."""
    return hashlib.blake2b(digest_size=16)


class ProjectLabels:
    """One label set of an annotation project, as one viewer edits it (thread-safe): its labels, the
    actions that save them, catching up with other writers, and per-tab undo. The project's file is
    `file` (a ProjectFile: opening, checks, mode, folding, closing), which it writes through."""

    def __init__(self, path: str | Path | None, dataset: Dataset, user: str | None = None, retarget: bool = False,
                 mode: str | None = None, label_set: str | None = None, readonly: bool = False):
        """As ProjectFile: `path` None keeps no file; `mode`, `label_set` and `readonly` as a project is
        opened."""
        self.entries: dict[str, Entry] = {}
        self.actions = 0  # the project's last action number this store has seen (numbered from 1)
        self.undo_stacks: dict[str, list[Action]] = {}  # per origin (a page's tab): its own actions
        self.redo_stacks: dict[str, list[Action]] = {}
        self.replayed: set[str] = set()  # the frames the last undo or redo changed
        self.version = 0  # bumped at every change, so readers can cache
        self._others: set[str] = set()  # frames other writers changed since the last poll
        self.team = Assignments(self)
        self._ledger = new_ledger()  # every action row this store has seen, in order
        self._marks: FileMarks | None = None  # the files as this store last held them for writing
        self.rescued_from: Path | None = None  # the project this store stopped saving to (see _rescue)
        self.lost: str | None = None  # why nothing more is saved there (it changed under this store)
        self.notice = ""  # why, and where its actions go now (shown by the page)
        self.file = ProjectFile(path, dataset, user, retarget, mode, label_set, readonly)
        self.dataset, self.user, self.readonly, self.lock = dataset, self.file.user, readonly, self.file.lock
        with read_as_project(self.path):
            self._load()
        self._opened_at = self.actions  # the last run's history ends here (restored at the first undo or redo)
        self._restored = False

    # -- the file, as its ProjectFile holds it ---------------------------------------------------------

    @property
    def path(self) -> Path:
        return self.file.path

    @property
    def conn(self) -> sqlite3.Connection:
        return self.file.conn

    @property
    def files(self) -> Watched | None:
        return self.file.files

    @property
    def in_memory(self) -> bool:
        return self.file.in_memory

    @property
    def imported(self) -> Path | None:
        return self.file.imported

    @property
    def mode(self) -> str:
        return self.file.mode

    @property
    def label_set(self) -> str:
        return self.file.label_set

    def claim(self) -> None:
        self.file.claim()

    def release(self, wait: float = 2.0) -> None:
        self.file.release(wait)

    def fold_when_idle(self) -> bool:
        return self.file.fold_when_idle()

    def fold_now(self) -> bool:
        return self.file.fold_now()

    def _load(self) -> None:
        self._catch_up()
        if self.files is not None:  # its labels are what its actions made (a flipped bit in a label row is
            problem = self._content_differs()  # damage the integrity check does not see), and the files as
            if problem is not None:  # they are now are what later actions are checked against
                raise damaged(self.path, problem)
            with self.writing():
                pass

    ACTION_COLUMNS = "number, label_set, by, at, kind, frame, groups, carried, reverts"

    def _chain(self, rows: Iterable[tuple], ledger=None):
        """`ledger` (default: this store's, of every action row it has seen) updated with `rows` in order."""
        ledger = self._ledger if ledger is None else ledger
        for row in rows:
            ledger.update(repr(tuple(row)).encode())
        return ledger

    # -- reading ----------------------------------------------------------------------------------

    def _catch_up(self) -> set[str]:
        """Apply the actions committed since this store last looked (its own and other writers')."""
        last = self.conn.execute("SELECT COALESCE(MAX(number), 0) FROM actions").fetchone()[0]
        if last <= self.actions:
            return set()
        self._chain(self.conn.execute(f"SELECT {self.ACTION_COLUMNS} FROM actions WHERE number > ? AND number <= ? "
                                      "ORDER BY number", (self.actions, last)))
        rows = self.conn.execute(
            "SELECT c.frame, c.after FROM changes c JOIN actions a ON a.number = c.action "
            "WHERE c.action > ? AND a.label_set = ? ORDER BY c.action", (self.actions, self.label_set)).fetchall()
        keys = set()
        for key, after in rows:
            if after is None:
                self.entries.pop(key, None)
            else:
                self.entries[key] = parse_entry(self.dataset, key, json.loads(after), self.path)
            keys.add(key)
        self.actions = last
        if keys:
            self.version += 1
            self._others |= keys
        return keys

    def _restore_undo(self) -> None:
        """This annotator's history up to when the store opened, read once, at the first undo or redo."""
        self._restored = True
        undo, redo = restored_history(self.conn, self.dataset, self.path, self.label_set, self.user, self._opened_at)
        self.undo_stacks[RESTORED], self.redo_stacks[RESTORED] = undo, redo

    def poll(self) -> set[str]:
        """The frames other writers changed since the last poll (their actions applied here)."""
        with self.lock:
            if not self.file.held and not self.file.pending_create:
                try:
                    self._catch_up()
                except sqlite3.Error:
                    return set()  # busy or gone for a moment: the next poll tries again
            keys, self._others = self._others, set()
            self.team.forget()  # another viewer may have assigned frames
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
        return self.training_labels(frame, with_carried=True)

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

    def training_labels(self, frame: Frame, with_carried: bool = False) -> Groups | None:
        """What training may learn from: the frame's reviewed labels, else the labels it came with; its
        carried labels (a suggestion nobody reviewed) only `with_carried`."""
        e = self.entry(frame.key)
        if e is not None and e.state == REVIEWED:
            return e.groups
        return frame.groups or (e.groups if with_carried and e is not None else None)

    def carried_count(self) -> int:
        """Frames whose only labels are carried ones (left out of training unless asked for)."""
        with self.lock:
            return sum(e.state != REVIEWED and not self.dataset.frames[self.dataset.index_of(k)].labelled
                       for k, e in self.entries.items())

    def corrected_dataset(self, with_carried: bool = False) -> Dataset:
        """The dataset with the labels training may learn from (`training_labels`); the label set counts
        among its files."""
        with self.lock:
            frames = [f.with_groups(self.training_labels(f, with_carried)) for f in self.dataset.frames]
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
        with self.file.holding(self._begin):
            yield

    def _begin(self) -> None:
        if self.in_memory:
            raise UserError("these labels have no project to save to; pass --annotations FILE")
        if self.file.pending_create:
            self.claim()
        if self.lost is None and self.files is not None and (gone := self.files.problem()) is not None:
            self._rescue(gone)
        try:
            self.conn.execute("BEGIN IMMEDIATE")
            if self.lost is None and (changed := self._files_changed()) is not None:
                self.conn.rollback()
                self._rescue(changed)
                self.conn.execute("BEGIN IMMEDIATE")
            self._catch_up()
        except sqlite3.Error as e:
            if self.file.in_transaction():
                self.conn.rollback()
            raise self.file.failure(e, "this action was not saved") from None

    # -- a file changed under this store ------------------------------------------------------------

    def _files_changed(self) -> str | None:
        """Why the project's files are no longer the ones this store wrote (None: they are), holding the
        write lock: SQLite's markers first (annotators/human/file_marks.py), then, where they show a
        legitimate change that may hide another, what the file holds against what this store knows."""
        if self.files is None:
            return None
        now = FileMarks.of(self.files, self.conn)
        before, self._marks = self._marks, now
        if before is None:  # the first look (its content was checked as it opened): the baseline
            return None
        change = before.change(now)
        return self._content_differs() if change == VERIFY else change

    def _content_differs(self) -> str | None:
        """Every action this store saw is in the file as it saw it, and its label set there is what it holds
        (another program's writes change labels without an action). Read afresh: this store's connection
        may hold pages of the file as it was before a copy was put over it."""
        fresh = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, isolation_level=None)
        try:
            ledger = self._chain(fresh.execute(f"SELECT {self.ACTION_COLUMNS} FROM actions WHERE number <= ? "
                                               "ORDER BY number", (self.actions,)), new_ledger())
            if ledger.digest() != self._ledger.digest():
                return "the project file no longer holds the actions this viewer saved (an older copy put over it?)"
            self._catch_up()
            saved = {k: (json.loads(g), s) for k, g, s in fresh.execute(
                "SELECT frame, groups, state FROM labels WHERE label_set = ?", (self.label_set,))}
        except sqlite3.DatabaseError as e:
            return f"the project file can no longer be read as it was ({e})"
        finally:
            fresh.close()
        held = {k: ([list(g) for g in e.groups], e.state) for k, e in self.entries.items()}
        return None if saved == held else "the project's labels were changed without an action (by another program?)"

    def _rescue(self, why: str) -> None:
        """Save nothing more to a file that changed under this store: its labels as it holds them, and every
        action from now on, go to a new project beside it (annotators/human/rescue.py)."""
        self.entries = {k: dataclasses.replace(e, action=1) for k, e in self.entries.items()}
        out, conn = write_rescue(self.path, self.dataset, self.mode, self.label_set, self.user, self.entries, why)
        self.rescued_from, self.lost = self.path, why
        self.notice = (f"{self.path}: {why}. Nothing more is saved to it: the {len(self.entries)} frame(s) this "
                       f"viewer had labelled, and every action from now on, are saved in {out}")
        self.file.move_to(out, conn)
        self.actions, self._restored = 1 if self.entries else 0, True
        self._ledger = new_ledger()
        self._chain(conn.execute(f"SELECT {self.ACTION_COLUMNS} FROM actions ORDER BY number"))
        self._marks = None  # taken at the next action, holding the rescue's write lock
        self.version += 1

    def _commit(self, kind: str, key: str, after: dict[str, Entry | None], reverts: int | None = None) -> Action:
        """Save one action (inside `writing`); the entries change here only once it is committed."""
        if not self.file.in_transaction():
            self._begin()
        number = self.actions + 1
        after = {k: None if e is None else dataclasses.replace(e, action=number) for k, e in after.items()}
        before = {k: self.entries.get(k) for k in after}
        done = after.get(key)
        try:
            row = (number, self.label_set, self.user, now(), kind, key,
                   None if done is None else dumps_groups(done.groups),
                   json.dumps([k for k in after if k != key]), reverts)
            self.conn.execute("INSERT INTO actions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)", row)
            self.conn.executemany("INSERT INTO changes VALUES (?, ?, ?, ?)",
                                  [(number, k, dumps_entry(before[k]), dumps_entry(e)) for k, e in after.items()])
            for k, e in after.items():
                if e is None:
                    self.conn.execute("DELETE FROM labels WHERE label_set = ? AND frame = ?", (self.label_set, k))
                else:
                    self.conn.execute("INSERT OR REPLACE INTO labels VALUES (?, ?, ?, ?, ?, ?, ?)", (
                        self.label_set, k, dumps_groups(e.groups), e.state, e.by, e.at, number))
            self.conn.commit()
        except sqlite3.Error as error:
            if self.file.in_transaction():
                self.conn.rollback()
            raise self.file.failure(error, "this action was not saved") from None
        self.file.committed()
        self._chain([row])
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
