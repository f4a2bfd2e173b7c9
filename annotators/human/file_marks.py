"""Whether a project's files are still the ones a store wrote, read from SQLite's own markers.

A viewer holds its project open for hours; meanwhile someone may copy an old version over it in place,
truncate or delete its -wal or -shm, or change it with another program. SQLite notices none of that
and would go on writing (its next checkpoint then mixes two files into one unreadable one). So before
each action, holding the write lock, a store compares the files' markers with those it saw last:

- the -shm's wal-index (its salts and frame count) must describe the -wal on disk: a -wal shorter than
  its frames, or with other salts, was truncated or replaced;
- neither -wal nor -shm may be deleted or replaced while the project is open (SQLite keeps both until
  the last connection closes);
- between checkpoints (same salts and backfill count in the wal-index) SQLite never writes the .sqlite
  itself, so its bytes must be exactly as before: different bytes are a copy put over it;
- a checkpoint, or another connection's commit (``PRAGMA data_version``), is legitimate but may hide a
  change: the store then checks what the file holds against what it knows (annotators/human/labels.py).

Timestamps play no part: a copy keeps them (``cp -p``) and clocks move.

The .sqlite and -shm are read through descriptors held open for as long as a store has the project
(`Watched`): closing any descriptor of a file drops every POSIX lock the process holds on it, SQLite's
included, so a plain open-read-close would let another process take SQLite's locks from under it.
"""

from __future__ import annotations

import hashlib
import os
import sqlite3
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path

VERIFY = "verify"  # a legitimate change that may hide another: compare the file's content with the store's
WAL_HEADER = 32  # bytes before the -wal's first frame
FRAME_HEADER = 24  # bytes before each frame's page
SHM_HEADER = 136  # the wal-index header (two copies) and the checkpoint information
SQLITE_HEADER = b"SQLite format 3\x00"

Key = tuple[int, int]  # a file's device and inode

_held: dict[Key, list[int]] = {}  # key -> [descriptor, holders]: one per file for the whole process
_held_lock = threading.Lock()


def _stat(path: Path) -> os.stat_result | None:
    try:
        return os.stat(path)
    except OSError:
        return None


def hold(path: Path) -> Key | None:
    """A descriptor for reading a file, shared by the process and kept until its last holder lets go."""
    with _held_lock:
        st = _stat(path)
        if st is not None and (st.st_dev, st.st_ino) in _held:
            _held[(st.st_dev, st.st_ino)][1] += 1
            return st.st_dev, st.st_ino
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError:
            return None
        st = os.fstat(fd)
        key = (st.st_dev, st.st_ino)
        if key in _held:  # replaced between the two looks by a file already held: keep this one too (closing it
            _held[key][1] += 1  # would drop SQLite's locks on that file)
            _spare.append(fd)
        else:
            _held[key] = [fd, 1]
        return key


_spare: list[int] = []  # descriptors never closed (see `hold`)


def read_head(path: Path, size: int) -> bytes:
    """The first bytes of a file, through the held descriptor where the process holds one."""
    st = _stat(path)
    key = None if st is None else (st.st_dev, st.st_ino)
    if key in _held:
        return _read_held(key, size)
    with open(path, "rb") as f:
        return f.read(size)


def let_go(key: Key | None) -> None:
    with _held_lock:
        entry = _held.get(key) if key is not None else None
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            del _held[key]  # type: ignore[arg-type]
            os.close(entry[0])


def _read_held(key: Key, size: int, offset: int = 0) -> bytes:
    with _held_lock:
        fd = _held[key][0]
        return os.pread(fd, size, offset)


def _digest_held(key: Key) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    offset = 0
    while chunk := _read_held(key, 1 << 20, offset):
        h.update(chunk)
        offset += len(chunk)
    return h.digest()


def _identity(st: os.stat_result | None) -> tuple[int, int, int] | None:
    return None if st is None else (st.st_dev, st.st_ino, st.st_size)


@dataclass
class Watched:
    """The .sqlite and -shm a store has open, with descriptors held for reading them (see `hold`)."""

    path: Path
    db: Key
    shm: Key | None = None  # held once SQLite made it
    released: bool = field(default=False)

    @classmethod
    def of(cls, path: Path) -> Watched | None:
        """None when the file is gone just after it was opened."""
        db = hold(path)
        return None if db is None else cls(path, db)

    @property
    def shm_path(self) -> Path:
        return self.path.with_name(self.path.name + "-shm")

    @property
    def wal_path(self) -> Path:
        return self.path.with_name(self.path.name + "-wal")

    def problem(self) -> str | None:
        """Why the .sqlite is no longer the file opened (None: it is, or the store closed it)."""
        if self.released:
            return None
        st = _stat(self.path)
        if st is None or (st.st_dev, st.st_ino) != self.db:
            return f"{self.path} was deleted, moved or replaced since this viewer opened it"
        head = _read_held(self.db, 100)
        if len(head) < 100 or not head.startswith(SQLITE_HEADER):
            return f"{self.path} was truncated or overwritten since this viewer opened it"
        return None

    def release(self) -> None:
        if not self.released:
            self.released = True
            let_go(self.db)
            let_go(self.shm)


@dataclass(frozen=True)
class FileMarks:
    """A project's files as SQLite left them: read while the store holds the write lock."""

    data_version: int  # changes when another connection commits
    db: tuple[int, int, int] | None  # the .sqlite's device, inode and size
    db_digest: bytes  # its bytes (SQLite writes them only at a checkpoint)
    wal: tuple[int, int, int] | None  # the -wal's device, inode and size
    wal_salts: bytes  # the -wal header's salts (b"": no header)
    shm: tuple[int, int, int] | None  # the -shm's device, inode and size
    frames: int  # the wal-index: frames in the -wal (mxFrame)
    page_size: int  # the wal-index's page size
    salts: bytes  # the wal-index's salts (those of the -wal it describes)
    backfilled: int  # the checkpoint information: frames copied into the .sqlite (nBackfill)
    attempted: int  # ... and those a checkpoint set out to copy (nBackfillAttempted, set before it writes)
    checkpointing: bool  # a checkpoint ran while these marks were read (another process may run one at any time)

    @classmethod
    def of(cls, files: Watched, conn: sqlite3.Connection) -> FileMarks:
        """Read in this order (data_version, -shm, -wal, .sqlite, the -shm's checkpoint information again):
        whatever changes between two reads then shows as a change at the next look, never as a false alarm.
        The write lock keeps other writers out, but not another process's checkpoint, which writes the
        .sqlite while it runs: one under way (nBackfillAttempted ahead of nBackfill) or begun or ended
        between the two reads of the -shm marks these as read during a checkpoint. Only the -wal is opened
        here (SQLite locks none of its bytes)."""
        version = conn.execute("PRAGMA data_version").fetchone()[0]
        shm_st = _stat(files.shm_path)
        if files.shm is None and shm_st is not None:
            files.shm = hold(files.shm_path)
        head = b""
        if shm_st is not None and (shm_st.st_dev, shm_st.st_ino) == files.shm and shm_st.st_size >= SHM_HEADER:
            head = _read_held(files.shm, SHM_HEADER)
        wal_st = _stat(files.wal_path)
        wal_salts = b""
        if wal_st is not None and wal_st.st_size >= WAL_HEADER:
            with open(files.wal_path, "rb") as f:
                wal_salts = f.read(WAL_HEADER)[16:24]
        frames = page_size = 0
        salts = b""
        if len(head) == SHM_HEADER:
            raw_page_size, frames = struct.unpack("=HI", head[14:20])
            page_size = 65536 if raw_page_size == 1 else raw_page_size
            salts = head[32:40]
        db_st = _stat(files.path)
        same_db = db_st is not None and (db_st.st_dev, db_st.st_ino) == files.db
        digest = _digest_held(files.db) if same_db else b""
        after = _read_held(files.shm, SHM_HEADER) if len(head) == SHM_HEADER and files.shm is not None else b""
        backfilled, attempted = _checkpoint_info(head)
        now = _checkpoint_info(after) if len(after) == SHM_HEADER else (backfilled, attempted)
        checkpointing = now != (backfilled, attempted) or attempted != backfilled or now[0] != now[1]
        return cls(version, _identity(db_st), digest, _identity(wal_st), wal_salts, _identity(shm_st), frames,
                   page_size, salts, now[0], now[1], checkpointing)

    def change(self, now: FileMarks) -> str | None:
        """What happened since these marks: None (nothing but this store's own actions, or other writers'
        appended), VERIFY (a checkpoint or another connection's commit), or why the files are no longer
        the ones this store wrote."""
        name = "the project"
        if now.db is None or now.db[:2] != (self.db or (0, 0))[:2]:
            return f"{name} file was deleted, moved or replaced"
        if self.shm is not None and (now.shm is None or now.shm[:2] != self.shm[:2] or now.shm[2] < self.shm[2]):
            return f"{name}'s -shm file was deleted, replaced or truncated"
        if self.wal is not None and now.wal is None:
            return f"{name}'s -wal file (its journal) was deleted"
        if self.wal is not None and now.wal is not None and now.wal[:2] != self.wal[:2]:
            return f"{name}'s -wal file (its journal) was replaced"
        if now.frames and (now.wal is None or now.wal_salts != now.salts or now.wal[2] < self._wal_needs(now)):
            return f"{name}'s -wal file (its journal) was truncated or overwritten: actions saved in it are gone"
        checkpointed = ((now.salts, now.backfilled, now.attempted) != (self.salts, self.backfilled, self.attempted)
                        or now.checkpointing or self.checkpointing)
        if not checkpointed:
            if now.db_digest != self.db_digest:
                return f"{name} file was overwritten in place (a copy put over it?)"
            if now.frames < self.frames:
                return f"{name}'s journal lost frames without a checkpoint"
        return VERIFY if checkpointed or now.data_version != self.data_version else None

    @staticmethod
    def _wal_needs(now: FileMarks) -> int:
        return WAL_HEADER + now.frames * (FRAME_HEADER + now.page_size)


def _checkpoint_info(head: bytes) -> tuple[int, int]:
    """(nBackfill, nBackfillAttempted) of a -shm's first SHM_HEADER bytes ((0, 0) without them)."""
    if len(head) < SHM_HEADER:
        return 0, 0
    return struct.unpack("=I", head[96:100])[0], struct.unpack("=I", head[128:132])[0]
