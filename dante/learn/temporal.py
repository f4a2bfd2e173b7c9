"""Temporal context: a frame's groups from its own affinities and those of its neighbours in time.

Frames of a recording are not independent: groups change little from one frame to the next. Two
variants, each over a window of `window` frames on either side (or only before, `causal`, as live
input allows):

- ``mean``: the affinity matrices of the window are averaged pair by pair, then clustered;
- ``vote``: each frame of the window is clustered on its own, and two people share a group when they
  share one in more than half of the window's frames (co-membership voting).

Only observations and predictions of the window's frames are read, never their labels. A window never
crosses a break in the sequence: a gap in the frame order (frames of another split) or in time (more
than GAP_FACTOR times the usual step). People are matched between frames by id, so people coming and
going are handled: a pair counts the frames where both are present.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dante.frames import Frame, Groups, same_group_matrix
from dante.learn.clustering import cluster_groups

KINDS = ("none", "mean", "vote")
WINDOWS = (1, 2, 3, 5)  # frames on either side, the options offered to validation
GAP_FACTOR = 3.0  # a time step this many times the median step breaks the sequence


@dataclass(frozen=True)
class Temporal:
    kind: str = "none"  # one of KINDS
    window: int = 0  # frames on either side (before only, when causal)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown temporal variant {self.kind!r}; expected one of {', '.join(KINDS)}")
        if (self.kind == "none") != (self.window == 0) or self.window < 0:
            needs = "0" if self.kind == "none" else "1 or more"
            raise ValueError(f"temporal variant {self.kind!r} needs a window of {needs} frames, not {self.window}")

    @property
    def label(self) -> str:
        return "none" if self.kind == "none" else f"{self.kind} ±{self.window}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "window": self.window}

    @classmethod
    def from_dict(cls, d: dict | None) -> "Temporal":
        return cls(**d) if d else cls()


NONE = Temporal()
OPTIONS = (NONE, *(Temporal(kind, w) for kind in ("mean", "vote") for w in WINDOWS))


def sequence_runs(frames: Sequence[Frame], order: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
    """(F,) run number of each frame: a new run starts where `order` (the frames' places in their
    dataset; default consecutive) jumps, or where the time step exceeds GAP_FACTOR median steps."""
    n = len(frames)
    if n == 0:
        return np.zeros(0, np.int64)
    places = np.arange(n) if order is None else np.asarray(order)
    steps = np.diff([f.time for f in frames])
    adjacent = np.diff(places) == 1
    usual = np.median(steps[adjacent & (steps > 0)]) if (adjacent & (steps > 0)).any() else np.inf
    breaks = ~adjacent | (steps > GAP_FACTOR * usual) | (steps < 0)
    return np.r_[0, np.cumsum(breaks)]


def _window(k: int, runs: np.ndarray, window: int, causal: bool) -> list[int]:
    """Indices of frame k's window: up to `window` frames before it (and after, unless causal), same run."""
    last = k if causal else min(len(runs) - 1, k + window)
    return [j for j in range(max(0, k - window), last + 1) if runs[j] == runs[k]]


def window_mean(frames: Sequence[Frame], matrices: Sequence[np.ndarray], runs: np.ndarray, window: int,
                causal: bool = False) -> list[np.ndarray]:
    """Per frame, the (N, N) mean over its window of the matrices, matched by person id."""
    out = []
    for k, frame in enumerate(frames):
        total, count = np.zeros((frame.n, frame.n)), np.zeros((frame.n, frame.n))
        place = {pid: i for i, pid in enumerate(frame.ids)}
        for j in _window(k, runs, window, causal):
            if frames[j].ids == frame.ids:
                total += matrices[j]
                count += 1
                continue
            mine = [(place[p], a) for a, p in enumerate(frames[j].ids) if p in place]
            if mine:
                here, there = map(list, zip(*mine))
                total[np.ix_(here, here)] += matrices[j][np.ix_(there, there)]
                count[np.ix_(here, here)] += 1
        out.append(total / np.maximum(count, 1))
    return out


def smoothed_groups(frames: Sequence[Frame], matrices: Sequence[np.ndarray], temporal: Temporal, method: str,
                    threshold: float, runs: np.ndarray | None = None, causal: bool = False) -> list[Groups]:
    """Each frame's groups under a temporal variant; (method, threshold) cluster the averaged matrices
    ("mean"), or each frame before the vote ("vote"), or each frame alone ("none")."""
    runs = sequence_runs(frames) if runs is None else runs
    if temporal.kind == "mean":
        matrices = window_mean(frames, matrices, runs, temporal.window, causal)
    alone = [cluster_groups(f.ids, A, method, threshold) for f, A in zip(frames, matrices)]
    if temporal.kind != "vote":
        return alone
    together = [same_group_matrix(f.ids, g).astype(np.float64) for f, g in zip(frames, alone)]
    shares = window_mean(frames, together, runs, temporal.window, causal)
    return vote(frames, shares)


def vote(frames: Sequence[Frame], shares: Sequence[np.ndarray]) -> list[Groups]:
    """The partition that best agrees with each pair's share of co-membership (a majority: log-odds
    clustering at one half)."""
    return [cluster_groups(f.ids, S, "log-odds", 0.5) for f, S in zip(frames, shares)]


class CausalSmoother:
    """The causal variant for a live stream: remembers the last `window` frames, their matrices and their
    own groups, and gives each new frame its groups from them and itself."""

    def __init__(self, temporal: Temporal, method: str, threshold: float):
        self.temporal, self.method, self.threshold = temporal, method, threshold
        self.history: list[tuple[Frame, np.ndarray, np.ndarray]] = []  # frame, affinities, co-membership

    def groups(self, frame: Frame, affinities: np.ndarray) -> Groups:
        own = cluster_groups(frame.ids, affinities, self.method, self.threshold)
        if self.temporal.kind == "none":
            return own
        if self.history and not frame.time > self.history[-1][0].time:
            self.history = []  # time went back: another stream
        together = same_group_matrix(frame.ids, own).astype(np.float64)
        self.history = (self.history + [(frame, affinities, together)])[-(self.temporal.window + 1):]
        frames = [h[0] for h in self.history]
        runs = np.zeros(len(frames), np.int64)
        if self.temporal.kind == "mean":
            mean = window_mean(frames, [h[1] for h in self.history], runs, self.temporal.window, causal=True)[-1]
            return cluster_groups(frame.ids, mean, self.method, self.threshold)
        shares = window_mean(frames, [h[2] for h in self.history], runs, self.temporal.window, causal=True)[-1]
        return vote([frame], [shares])[0]
