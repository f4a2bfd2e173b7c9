"""The annotation project as a file: where it is, what it must be, and keeping it one sound file.

A project is one SQLite file (WAL journal, synchronous FULL). This module knows the file and nothing of
the labels in it (annotators/human/labels.py): its default place and the old JSON files beside it, the
file systems SQLite cannot lock on, the connection, the check that it is a sound project (opening runs
SQLite's full integrity check; a damaged file is refused in one line), folding the journal into the
file (`fold`: the .sqlite alone then holds every action), a consistent copy while viewers run
(`backup`, SQLite's online backup), and read-only views for reports. Whether the files are still the
ones a store wrote: annotators/human/file_marks.py.
"""

from __future__ import annotations

import json
import os
import sqlite3
import stat
import warnings
from pathlib import Path

from dante.errors import DataFormatError, DataWarning, InputError, UserError
from dante.frames import Dataset
from dante.provenance import DatasetRef
from dante.resources import user_data_dir

from .file_marks import SQLITE_HEADER, read_head

FORMAT = "dante-project/1"
SUFFIX = ".sqlite"
SHARED, INDEPENDENT = "shared", "independent"  # the two ways a team works on a project
MODES = (SHARED, INDEPENDENT)
CONSENSUS = "consensus"  # the label set adjudication writes
BUSY_SECONDS = 10.0  # how long a write waits for another process's write to finish
NETWORK_FILESYSTEMS = {"nfs", "nfs4", "cifs", "smb3", "smbfs", "afs", "9p", "ceph", "glusterfs", "lustre", "gpfs",
                       "fuse.sshfs", "fuse.glusterfs", "fuse.davfs2", "davfs", "fuse.rclone"}

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS actions (
    number INTEGER PRIMARY KEY, label_set TEXT NOT NULL, by TEXT NOT NULL, at TEXT NOT NULL,
    kind TEXT NOT NULL, frame TEXT NOT NULL, groups TEXT, carried TEXT NOT NULL, reverts INTEGER);
CREATE TABLE IF NOT EXISTS changes (
    action INTEGER NOT NULL REFERENCES actions(number), frame TEXT NOT NULL, before TEXT, after TEXT,
    PRIMARY KEY (action, frame));
CREATE TABLE IF NOT EXISTS labels (
    label_set TEXT NOT NULL, frame TEXT NOT NULL, groups TEXT NOT NULL, state TEXT NOT NULL, by TEXT NOT NULL,
    at TEXT NOT NULL, action INTEGER NOT NULL, PRIMARY KEY (label_set, frame));
CREATE TABLE IF NOT EXISTS assignments (
    annotator TEXT NOT NULL, first INTEGER NOT NULL, last INTEGER NOT NULL, PRIMARY KEY (annotator, first));
"""


def first_meta(dataset: Dataset, mode: str, created: str) -> list[tuple[str, str]]:
    """The meta rows a new project starts with: its format, mode, when it was made and its data."""
    return [("format", FORMAT), ("mode", mode), ("created", created),
            ("dataset", json.dumps(DatasetRef.of(dataset).to_dict()))]


def default_annotations_path(dataset: Dataset, source: str) -> Path:
    """Next to the user's own data; for registered and synthetic data, in the user data folder."""
    path = Path(source).expanduser()
    if path.is_dir():
        return path / f"corrections{SUFFIX}"
    if path.is_file():
        return path.with_name(path.name + f".corrections{SUFFIX}")
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in dataset.name)
    return user_data_dir() / "annotations" / f"{safe}{SUFFIX}"


def project_path(path: str | Path) -> tuple[Path, Path | None]:
    """(the project file, the old JSON corrections file to import into it or None). A ``.json`` path
    names an old file: its project is the ``.sqlite`` beside it. A JSON file that merely sits beside a
    project is never imported: only one the user names."""
    path = Path(path).expanduser()
    path = path.resolve() if path.is_symlink() else path  # a link is followed: its target is the file
    if path.is_dir():
        raise InputError(f"{path} is a folder; expected an annotation project file (e.g. "
                         f"{path / ('corrections' + SUFFIX)})")
    if path.suffix == ".json":
        if not path.exists():
            raise InputError(f"{path} does not exist; a .json file is an old corrections file to import, and a new "
                             f"project is a {SUFFIX} file (e.g. {path.with_suffix(SUFFIX)})")
        return path.with_suffix(SUFFIX), path
    return path, None


def filesystem_type(folder: Path, mounts: str | None = None) -> str:
    """The file system type of the mount holding `folder` (from /proc/mounts; '' where unknown)."""
    if mounts is None:
        try:
            mounts = Path("/proc/mounts").read_text()
        except OSError:
            return ""
    best, kind = "", ""
    target = str(folder.resolve()) if folder.exists() else str(folder.absolute())
    for line in mounts.splitlines():
        parts = line.split()
        if len(parts) < 3:
            continue
        point = parts[1].replace("\\040", " ")
        inside = target == point or target.startswith(point.rstrip("/") + "/")
        if inside and len(point) >= len(best):
            best, kind = point, parts[2]
    return kind


def check_local(folder: Path, mounts: str | None = None) -> None:
    """Warn when the project sits on a network file system, where SQLite's locking is not reliable."""
    kind = filesystem_type(folder, mounts)
    if kind in NETWORK_FILESYSTEMS:
        warnings.warn(f"{folder} is on a network file system ({kind}); SQLite cannot lock files there safely, so two "
                      "viewers may corrupt the project: keep it on a local disk and serve the team from one viewer "
                      "(--annotators)", DataWarning, stacklevel=3)



def connect(path: Path, readonly: bool = False) -> sqlite3.Connection:
    """A connection in autocommit mode (transactions are begun by hand), WAL journal, synchronous FULL."""
    if readonly:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=BUSY_SECONDS, check_same_thread=False,
                               isolation_level=None)
    else:
        conn = sqlite3.connect(path, timeout=BUSY_SECONDS, check_same_thread=False, isolation_level=None)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")
    return conn


def check_file(path: Path) -> None:
    """Refuse what is not a project, and a database file gone while its journal stays (deleting only
    the file to start over, or restoring a copy while another's journal is beside it, would mix the two)."""
    try:
        st = path.stat()
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise InputError(f"{path}: cannot be read ({e.strerror}); expected an annotation project file") from None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file (a pipe, socket or device)"
            raise InputError(f"{path} is {kind}; expected an annotation project file ({SUFFIX})")
        if st.st_size == 0 and not _holds_actions(journal_of(path)):  # a new project's are all in its journal
            raise DataFormatError(path, 0, f"expected an SQLite annotation project ({FORMAT}); this file is empty "
                                           "(0 bytes): delete it to start a new project, or restore a copy")
        head = read_head(path, len(SQLITE_HEADER))
        if head != SQLITE_HEADER and st.st_size:
            raise DataFormatError(path, 0, f"expected an SQLite annotation project ({FORMAT}); this file is not an "
                                           "SQLite database (an old JSON corrections file is imported when its name "
                                           "ends in .json)")
        return
    for journal in (journal_of(path), path.with_name(path.name + "-journal")):
        if journal.exists() and journal.stat().st_size > 0:
            raise UserError(f"{journal} is left from a project whose database {path.name} is gone; it would bring "
                            f"back that project's actions. Restore {path.name}, or delete {journal.name} (and "
                            f"{path.name}-shm) too to start afresh")


def _holds_actions(journal: Path) -> bool:
    try:
        return journal.stat().st_size > 0
    except OSError:
        return False


DAMAGED_ADVICE = ("restore a copy (`dante backup PROJECT COPY.sqlite` makes one while viewers run), or move it "
                  "away to start a new project")


def damaged(path: Path, detail: object) -> UserError:
    return UserError(f"{path} is damaged ({str(detail).splitlines()[0][:200]}); nothing was read from it: "
                     f"{DAMAGED_ADVICE}")


def integrity_problem(conn: sqlite3.Connection) -> str | None:
    """What SQLite's full integrity check finds wrong with a project (None: sound). A project holds
    thousands of actions, not millions: the full check takes milliseconds and catches what the quick
    one does not (index entries that disagree with their rows)."""
    rows = [r[0] for r in conn.execute("PRAGMA integrity_check(3)").fetchall()]
    return None if rows == ["ok"] else "; ".join(rows)


PROJECT_TABLES = {"meta", "actions", "changes", "labels", "assignments"}


def check_is_project(path: Path, conn: sqlite3.Connection, new_allowed: bool) -> None:
    """Refuse an SQLite database that is not a dante project (other tables, or no format recorded);
    an empty database is a new project where `new_allowed`."""
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    other = sorted(tables - PROJECT_TABLES)
    row = conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone() if "meta" in tables else None
    if row is not None and not other:
        return
    if not tables and new_allowed:
        return
    found = f"tables {', '.join(other or sorted(tables))}" if tables else "no tables"
    raise DataFormatError(path, 0, f"expected a dante annotation project ({FORMAT}); this SQLite database is "
                                   f"another program's ({found}), so it is neither read nor written")


def open_project(path: Path, readonly: bool = False) -> sqlite3.Connection:
    """A connection to an existing project file that passed the integrity check (else one line naming backup).
    Read-only, a project on a read-only file system opens as immutable (nobody can write it there)."""
    check_file(path)
    try:
        return _checked(path, connect(path, readonly))
    except sqlite3.OperationalError as e:
        if not writable_place(path) and readonly:
            return _immutable(path)
        if not writable_place(path):
            raise UserError(f"{path} is on a read-only file system or in a folder you cannot write to ({e}), so "
                            "no action could be saved: copy it to a writable place, or pass --annotations with "
                            "another file") from None
        raise damaged(path, e) from None
    except (sqlite3.DatabaseError, UnicodeDecodeError) as e:  # SQLite's message may quote damaged bytes
        raise damaged(path, e) from None


def _checked(path: Path, conn: sqlite3.Connection) -> sqlite3.Connection:
    """`conn` once SQLite's integrity check passes; closed and refused in one line otherwise."""
    problem = integrity_problem(conn)
    if problem is not None:
        conn.close()
        raise damaged(path, problem)
    return conn


def writable_place(path: Path) -> bool:
    """Whether SQLite can write beside a project (its journal) and the file itself."""
    return os.access(path.parent, os.W_OK) and os.access(path, os.W_OK) and not _read_only_mount(path)


def _read_only_mount(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def _immutable(path: Path) -> sqlite3.Connection:
    try:
        return _checked(path, sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True, check_same_thread=False,
                                              isolation_level=None))
    except sqlite3.DatabaseError as e:
        raise damaged(path, e) from None


def journal_of(path: Path) -> Path:
    return path.with_name(path.name + "-wal")


def fold(conn: sqlite3.Connection) -> bool:
    """Fold the journal's committed actions into the project file and empty the journal, so that the
    .sqlite alone holds them (True: all of them; False: another viewer was reading, try again later)."""
    busy, _, _ = conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()
    return busy == 0


def backup(source: str | Path, out: str | Path) -> dict:
    """A consistent copy of a project, safe while viewers write to it (SQLite's online backup), written
    whole or not at all; the copy is one file (no journal)."""
    source, out = Path(source).expanduser(), Path(out).expanduser()
    if not source.exists():
        raise InputError(f"{source} does not exist; expected an annotation project ({SUFFIX}) the viewer made")
    if out.exists() and out.resolve() == source.resolve():
        raise InputError(f"{out} is the project itself; name another file for the copy")
    if out.is_dir():
        raise InputError(f"{out} is a folder; expected the copy's file name (e.g. {out / source.name})")
    if out.exists():
        raise InputError(f"{out} exists; the copy is never written over a file (move it away or name another)")
    conn = read_project(source)
    partial = out.with_name(f".{out.name}.partial")
    try:
        target = sqlite3.connect(partial, isolation_level=None)
        try:
            conn.backup(target)
            target.execute("PRAGMA journal_mode=DELETE")
            actions = target.execute("SELECT COALESCE(MAX(number), 0) FROM actions").fetchone()[0]
            problem = integrity_problem(target)
        finally:
            target.close()
        if problem is not None:
            raise damaged(source, problem)
        os.replace(partial, out)
    except sqlite3.Error as e:
        raise UserError(f"{out}: the copy could not be written ({e}); nothing was written") from None
    except OSError as e:
        raise UserError(f"{out}: the copy could not be written ({e.strerror}); nothing was written") from None
    finally:
        conn.close()
        partial.unlink(missing_ok=True)
    return {"project": str(source), "copy": str(out), "actions": actions, "bytes": out.stat().st_size}


def read_project(path: str | Path) -> sqlite3.Connection:
    """A read-only connection to an existing project (for reports and scripts), refused unless it is one."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist; expected an annotation project ({SUFFIX}) the viewer made")
    conn = open_project(path, readonly=True)
    try:
        check_is_project(path, conn, new_allowed=False)
    except (UserError, sqlite3.DatabaseError, UnicodeDecodeError) as e:
        conn.close()
        raise e if isinstance(e, UserError) else damaged(path, e) from None
    return conn


def label_sets(path: str | Path) -> dict[str, dict[str, dict]]:
    """Every label set of a project: name -> frame key -> entry (as plain JSON)."""
    conn = read_project(path)
    try:
        out: dict[str, dict[str, dict]] = {}
        for label_set, frame, groups, state, by, at, action in conn.execute(
                "SELECT label_set, frame, groups, state, by, at, action FROM labels ORDER BY label_set"):
            out.setdefault(label_set, {})[frame] = {"groups": json.loads(groups), "state": state, "by": by, "at": at,
                                                    "action": action}
        return out
    except (sqlite3.DatabaseError, ValueError, TypeError) as e:
        raise damaged(Path(path), e) from None
    finally:
        conn.close()


def saved_frames(path: str | Path, label_set: str = SHARED) -> dict[str, dict]:
    """Every frame's saved entry in one label set of a project (default: the shared one), as plain JSON."""
    path = Path(path).with_suffix(SUFFIX) if Path(path).suffix == ".json" else Path(path)
    if not path.exists():
        return {}
    return label_sets(path).get(label_set, {})


def history(path: str | Path) -> list[dict]:
    """Every action of a project in order: number, label set, by, at, kind, frame."""
    conn = read_project(path)
    try:
        keys = ("number", "label_set", "by", "at", "kind", "frame")
        return [dict(zip(keys, row)) for row in conn.execute(
            "SELECT number, label_set, by, at, kind, frame FROM actions ORDER BY number")]
    finally:
        conn.close()


def project_meta(path: str | Path) -> dict[str, str]:
    conn = read_project(path)
    try:
        return dict(conn.execute("SELECT key, value FROM meta").fetchall())
    finally:
        conn.close()

