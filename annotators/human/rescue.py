"""A project file beside one that changed under a running viewer, holding what the viewer knew.

When a store finds its file is no longer the one it wrote (annotators/human/file_marks.py), it saves
nothing more there: its labels as it holds them become the first action of a new project beside it
(``NAME.rescued-1.sqlite``, the first free number), and every action from then on goes there. The
rescue is a project like any other, for the same data: open it with ``dante-viewer --annotations``.
"""

from __future__ import annotations

import ctypes
import json
import sqlite3
from pathlib import Path

from dante.frames import Dataset
from dante.provenance import DatasetRef, now

from .entries import Entry, dumps_entry
from .project_file import FORMAT, SCHEMA, SUFFIX, connect


def rescue_path(path: Path) -> Path:
    """The first free ``NAME.rescued-N.sqlite`` beside a project."""
    stem = path.name[: -len(SUFFIX)] if path.name.endswith(SUFFIX) else path.name
    n = 1
    while (candidate := path.with_name(f"{stem}.rescued-{n}{SUFFIX}")).exists():
        n += 1
    return candidate


def abandon(conn: sqlite3.Connection) -> None:
    """Never close a connection to a file that changed under it: closing would fold its journal into a
    file that is no longer the one it belongs to. Its descriptors go when the process ends."""
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(conn))


def write_rescue(path: Path, dataset: Dataset, mode: str, label_set: str, user: str, entries: dict[str, Entry],
                 reason: str) -> tuple[Path, sqlite3.Connection]:
    """A new project beside `path` whose action 1 sets `entries` (every frame this store labelled);
    returns it and a connection to it."""
    out = rescue_path(path)
    conn = connect(out)
    conn.executescript(SCHEMA)
    stamp = now()
    keys = list(entries)
    with conn:
        conn.execute("BEGIN IMMEDIATE")
        conn.executemany("INSERT INTO meta VALUES (?, ?)", [
            ("format", FORMAT), ("mode", mode), ("created", stamp),
            ("dataset", json.dumps(DatasetRef.of(dataset).to_dict())),
            ("rescued_from", json.dumps({"path": str(path), "why": reason, "at": stamp}))])
        if keys:
            conn.execute("INSERT INTO actions VALUES (1, ?, ?, ?, 'rescue', ?, NULL, ?, NULL)",
                         (label_set, user, stamp, keys[0], json.dumps(keys[1:])))
            for key, e in entries.items():
                conn.execute("INSERT INTO changes VALUES (1, ?, NULL, ?)", (key, dumps_entry(e)))
                conn.execute("INSERT INTO labels VALUES (?, ?, ?, ?, ?, ?, 1)",
                             (label_set, key, json.dumps([list(g) for g in e.groups]), e.state, e.by, e.at))
    return out, conn
