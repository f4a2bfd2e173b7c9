"""Who is to review which frames of a shared annotation project: each annotator's frame ranges, kept in
the project's ``assignments`` table (set with `dante-viewer --assign`, shown on the page's Team tab)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from dante.errors import InputError

if TYPE_CHECKING:
    from .labels import ProjectLabels


class Assignments:
    """The assignments of the project a store has open (`store.team`); read once per poll."""

    def __init__(self, store: ProjectLabels):
        self.store = store
        self._known: dict[str, list[tuple[int, int]]] | None = None

    def forget(self) -> None:
        """Read them again at the next ask (another viewer may have assigned frames)."""
        self._known = None

    def assign(self, annotator: str, ranges: Sequence[tuple[int, int]]) -> None:
        """The frame ranges (first, last index, inclusive) an annotator is to review, replacing theirs."""
        store, n = self.store, len(self.store.dataset)
        for first, last in ranges:
            if not 0 <= first <= last < n:
                raise InputError(f"frames {first}-{last} for {annotator}: expected a range within 0-{n - 1}")
        with store.writing():
            store.conn.execute("DELETE FROM assignments WHERE annotator = ?", (annotator,))
            store.conn.executemany("INSERT INTO assignments VALUES (?, ?, ?)", [(annotator, a, b) for a, b in ranges])
            store.conn.commit()
            self._known = None

    def ranges(self) -> dict[str, list[tuple[int, int]]]:
        """Each annotator's frame ranges (the page asks at every draw: read from the project once per poll)."""
        with self.store.lock:
            if self._known is None:
                rows = self.store.conn.execute("SELECT annotator, first, last FROM assignments "
                                               "ORDER BY annotator, first")
                self._known = {}
                for who, first, last in rows:
                    self._known.setdefault(who, []).append((first, last))
            return {who: list(ranges) for who, ranges in self._known.items()}
