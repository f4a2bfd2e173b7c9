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
from dante.provenance import now

from .entries import Entry, write_first_action
from .sqlite_file import SCHEMA, SUFFIX, connect, first_meta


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
    with conn:
        conn.execute("BEGIN IMMEDIATE")
        conn.executemany("INSERT INTO meta VALUES (?, ?)", first_meta(dataset, mode, stamp) + [
            ("rescued_from", json.dumps({"path": str(path), "why": reason, "at": stamp}))])
        write_first_action(conn, label_set, user, stamp, "rescue", entries, list(entries)[1:])
    return out, conn
