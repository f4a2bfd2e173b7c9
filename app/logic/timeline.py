"""The span of frames a tab's timeline shows: all of them, or a zoomed part of a long recording, down to
one frame per FRAME_PIXELS pixels of the track; it pans to keep the current frame in view."""

from __future__ import annotations

import math
from dataclasses import dataclass

FRAME_PIXELS = 10  # the most a frame may be widened to on the track
ZOOM = 0.5  # one wheel step in halves the frames shown (out: doubles them)


TRACK_DIGITS = 39  # the timeline's width at 1366x768 in digits of its marks (measured: 197 px, 5 px a digit at 8.9 px)


def timeline_ticks(first: int, last: int, most: int = 7, width: float = TRACK_DIGITS) -> list[int]:
    """Frame numbers (1-based, first..last) to mark under the timeline: both ends and round steps between,
    at most `most`, so that 1..1,145 reads 1, 200, 400, ..., 1145; a mark is left out where its label
    would come within a digit of its neighbour's on a track `width` digits wide."""
    if last < first:
        return []
    if last == first:
        return [first]
    raw = (last - first) / (most - 1)
    step = next(m * 10 ** e for e in range(0, 9) for m in (1, 2, 5) if m * 10 ** e >= raw)
    between = [t for t in range((first // step + 1) * step, last, step) if t > first]

    def apart(a: int, b: int) -> bool:  # labels centred on their marks, a digit between them
        return (b - a) / (last - first) * width >= (len(str(a)) + len(str(b))) / 2 + 1

    ticks = [first]
    for t in between:
        if apart(ticks[-1], t) and apart(t, last):
            ticks.append(t)
    return ticks + [last]


@dataclass
class Span:
    """Frames first..last (0-based, inclusive) of n on the timeline."""

    n: int
    first: int = 0
    last: int = -1

    def __post_init__(self) -> None:
        if self.last < 0:
            self.last = self.n - 1

    @property
    def length(self) -> int:
        return self.last - self.first + 1

    @property
    def whole(self) -> bool:
        return self.first == 0 and self.last == self.n - 1

    def show(self, first: int, last: int) -> bool:
        """Show first..last (kept within the frames, at least one frame); True when the span changed."""
        length = max(1, min(self.n, last - first + 1))
        first = max(0, min(first, self.n - length))
        before = (self.first, self.last)
        self.first, self.last = first, first + length - 1
        return (self.first, self.last) != before

    def zoom(self, at: int, inwards: bool, track_pixels: float) -> bool:
        """One step in (or out) about frame `at`, which stays where it is on the track; in, never past
        one frame per FRAME_PIXELS pixels of a track `track_pixels` wide."""
        fewest = max(2, int(track_pixels // FRAME_PIXELS))
        length = math.ceil(self.length * ZOOM if inwards else self.length / ZOOM)  # up: out undoes in
        length = max(min(length, self.n), min(fewest, self.n))
        share = (at - self.first) / max(self.length - 1, 1)  # where `at` is along the track, 0..1
        first = int(round(at - share * (length - 1)))
        return self.show(first, first + length - 1)

    def pan(self, frames: int) -> bool:
        return self.show(self.first + frames, self.last + frames)

    def follow(self, index: int) -> bool:
        """Pan so that frame `index` is in view (stepping or playing past an end of the span)."""
        if index < self.first:
            return self.pan(index - self.first)
        if index > self.last:
            return self.pan(index - self.last)
        return False

    def ticks(self) -> list[int]:
        return timeline_ticks(self.first + 1, self.last + 1)
