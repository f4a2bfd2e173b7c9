"""Files as the data formats read and write them: atomic writes and appends (a crash or a full disk
never leaves half a file behind), sha256 of a file, text read with a clear error for bytes that are not
UTF-8, numbers parsed strictly, and the unit factors and angle checks of the user's files."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from dante.errors import InputError, UserError


def is_stream(path: Path) -> bool:
    """True for a FIFO or a character device (/dev/stdout, /dev/null, a named pipe): written into as it is,
    never replaced by a regular file."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file in the same folder and an atomic rename; a
    symbolic link is followed (its target is replaced) and an existing file keeps its permissions. A FIFO
    or a character device is written into. A failure (a full or read-only disk, a place no file can be
    made) is a UserError naming the file, and nothing is left behind."""
    with atomic_file(path) as f:
        f.write(data)


@contextlib.contextmanager
def atomic_file(path: str | Path) -> Iterator[BinaryIO]:
    """A binary file to write `path` through piece by piece (a long output streamed), replaced at once
    when the block ends without an error, as `atomic_write_bytes` does; an error leaves nothing behind."""
    path = Path(path)
    if is_stream(path):
        try:
            with open(path, "wb") as f:
                yield f
        except OSError as e:
            raise UserError(f"{path}: could not write ({e.strerror})") from None
        return
    if path.is_symlink():
        path = path.resolve()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise UserError(f"{path}: cannot be written ({e.strerror}); expected a place where files can be made") from None
    umask = os.umask(0)
    os.umask(umask)
    try:
        mode = path.stat().st_mode & 0o777 if path.exists() else 0o666 & ~umask
        os.chmod(tmp, mode)  # mkstemp makes 0600
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise UserError(f"{path}: could not be written ({e.strerror}); nothing was written"
                        + (": free some space" if e.errno == errno.ENOSPC else "")) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


def fsync_folder(folder: Path) -> None:
    """Make a rename or a new file in `folder` durable (where the system allows opening folders)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001}
"""Metres per unit of the lengths a file may be written in."""


ANGLE_SCALE = {"rad": 1.0, "deg": 3.141592653589793 / 180}
"""Radians per unit of the angles a file may be written in."""


def radians_per(units: str) -> float:
    if units not in ANGLE_SCALE:
        raise InputError(f"angle units must be one of {', '.join(ANGLE_SCALE)}, not {units!r}")
    return ANGLE_SCALE[units]


def angle_spread(values) -> tuple[float, float] | None:
    """(share of |angle| above 2 pi, largest |angle|) of angles as a file wrote them (None: no angles)."""
    import numpy as np

    a = np.abs(np.asarray(values, dtype=np.float64))
    return (float((a > 2 * 3.141592653589793).mean()), float(a.max())) if a.size else None


def metres_per(units: str, px_per_m: float | None = None) -> float:
    """Metres per unit of a file's lengths: m, cm, mm, or px (image coordinates) with `px_per_m`."""
    if units == "px":
        if px_per_m is None or not px_per_m > 0:
            raise InputError("--units px: give the scale with --px-per-m F (pixels per metre of the floor)")
        return 1.0 / px_per_m
    if px_per_m is not None:
        raise InputError(f"--px-per-m is for --units px; the lengths are in {units}")
    if units not in UNIT_SCALE:
        raise InputError(f"units must be one of {', '.join(UNIT_SCALE)} or px, not {units!r}")
    return UNIT_SCALE[units]


def read_text(path: str | Path) -> str:
    """The text of a UTF-8 file (a byte-order mark is dropped); DataFormatError naming the line and the
    byte offset where it is not UTF-8 text (a binary file, or another encoding such as Latin-1)."""
    from dante.errors import DataFormatError

    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise DataFormatError(path, line, f"expected UTF-8 text; byte {e.start} (0x{data[e.start]:02x}) is not "
                                          "UTF-8: save the file as UTF-8, or check it is the file you meant") from None


def parse_number(text: str) -> float | None:
    """A plain decimal number (123, -1.5, 2e-3), or None: unlike float(), no digit separators ('1_000')
    and no spaces. 'nan' and 'inf' parse, for the caller to refuse as not finite."""
    text = text.strip()
    if "_" in text or " " in text:
        return None
    try:
        return float(text)  # what float() takes beyond a plain number is only '_' separators (refused above)
    except ValueError:
        return None
