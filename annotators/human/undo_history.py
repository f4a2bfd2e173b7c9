"""An annotator's undo and redo history read back from a project's actions, for a restarted viewer.

Each undo and redo action names the action it took back or redid (`reverts`), so tabs that interleaved
their actions and undos leave exactly the actions not taken back, in order. A tab whose own history is
empty takes this one back (annotators/human/labels.py).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from dante.frames import Dataset

from .entries import Action, Entry, parse_entry

RESTORED_DEPTH = 200  # actions kept: a long history would cost the start for steps nobody takes back


def restored_history(conn: sqlite3.Connection, dataset: Dataset, path: Path, label_set: str, user: str,
                     upto: int) -> tuple[list[Action], list[Action]]:
    """(undo stack, redo stack) of `user`'s actions on `label_set` up to action `upto`, oldest first."""
    stack: list[int] = []
    redo: list[int] = []
    for number, kind, reverts in conn.execute(
            "SELECT number, kind, reverts FROM actions WHERE label_set = ? AND by = ? AND number <= ? "
            "ORDER BY number", (label_set, user, upto)):
        if kind == "undo" and reverts in stack:
            stack.remove(reverts)
            redo.append(reverts)
        elif kind == "redo" and reverts in redo:
            redo.remove(reverts)
            stack.append(reverts)
        elif kind not in ("undo", "redo", "import"):
            stack.append(number)
            redo.clear()
    return ([saved_action(conn, dataset, path, n) for n in stack[-RESTORED_DEPTH:]],
            [saved_action(conn, dataset, path, n) for n in redo[-RESTORED_DEPTH:]])


def saved_action(conn: sqlite3.Connection, dataset: Dataset, path: Path, number: int) -> Action:
    """Action `number` as saved: its kind, frame, and every frame's entry before and after it."""
    kind, key = conn.execute("SELECT kind, frame FROM actions WHERE number = ?", (number,)).fetchone()
    before: dict[str, Entry | None] = {}
    after: dict[str, Entry | None] = {}
    for frame, was, now in conn.execute("SELECT frame, before, after FROM changes WHERE action = ?", (number,)):
        before[frame] = None if was is None else parse_entry(dataset, frame, json.loads(was), path)
        after[frame] = None if now is None else parse_entry(dataset, frame, json.loads(now), path)
    return Action(number, kind, key, before, after)
