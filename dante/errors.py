"""The errors and warnings that reach users, each saying what was expected.

A `UserError` is something the user can fix: a file, an option, a name, a missing device or download.
The command line shows it as one line. Any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

from pathlib import Path


class UserError(Exception):
    """Something the user can fix; the message says what was expected, what was found and what to do."""


class InputError(UserError, ValueError):
    """A value, an option or a name that cannot be used as given."""


class MissingFileError(UserError, FileNotFoundError):
    """A file or folder the user named (or that a default points at) is not there."""


class DataFormatError(InputError):
    """A data file does not hold what its layout promises.

    The message names the file, the line (1-based; 0 when the problem is the whole file) and what
    was expected, e.g. ``features.txt, line 12: expected 3 numbers after 'ID_004' (x y angle), found 2``.
    """

    def __init__(self, path: str | Path, line: int, message: str):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}, line {line}" if line else self.path
        super().__init__(f"{where}: {message}")


class DatasetUnavailableError(UserError, RuntimeError):
    """A registered dataset is neither cached nor downloadable; the message says where to put it."""


class DataWarning(UserWarning):
    """Input that loaded, repaired or with lines skipped; one summary warning per kind of problem."""


class BadLines:
    """Raises at the first bad line, or with ``skip=True`` collects them for one summary warning."""

    def __init__(self, path: str | Path, skip: bool):
        self.path = Path(path)
        self.skip = skip
        self.skipped: list[DataFormatError] = []

    def report(self, line: int, message: str) -> None:
        error = DataFormatError(self.path, line, message)
        if not self.skip:
            raise error
        self.skipped.append(error)

    def summary(self) -> str | None:
        """One sentence about what was skipped, or None."""
        if not self.skipped:
            return None
        first = self.skipped[0]
        return (f"{self.path.name}: skipped {len(self.skipped)} bad line(s); "
                f"the first, line {first.line}: {first.reason}")
