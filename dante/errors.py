"""The errors and warnings that the data layer raises, each saying what was expected."""

from __future__ import annotations

from pathlib import Path


class DataFormatError(ValueError):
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


class DatasetUnavailableError(RuntimeError):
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
