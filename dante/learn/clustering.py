"""From an affinity matrix to mutually exclusive groups.

Three clusterers, each ``f(A, threshold) -> labels`` for a symmetric (N, N) affinity matrix with
values in [0, 1]; people with a label of their own are alone. All are deterministic and work for
N = 0, 1, 2.

- ``dominant-sets``: Dominant Sets as in the DANTE paper (Pavan & Pelillo; Hung & Kröse 2011):
  replicator dynamics from the barycentre find the most coherent set, which is peeled off; peeling
  stops when the set is not dominant or its coherence is below the threshold. Coherence is
  x'Ax / (1 - x'x), the weighted mean affinity between different members, so that a group whose
  members all share affinity a has coherence a whatever its size.
- ``average-linkage``: agglomerative clustering merging while the mean affinity between two groups is
  at least the threshold.
- ``log-odds``: correlation clustering. With w_ij = logit(a_ij) - logit(t), find the partition that
  maximises the sum of w inside groups: exactly for up to 8 people, else by greedy merges followed
  by single-person moves.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from dante.frames import Groups, labels_to_groups


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0, 1, ... in order of first appearance."""
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    return rank[inverse]


def replicator(A: np.ndarray, tol: float = 1e-7, max_iter: int = 2000) -> np.ndarray:
    """The local maximiser x of x'Ax on the simplex reached from (next to) the barycentre.

    The start leans by 0.1% towards earlier people, deterministically, so that exactly symmetric
    affinities (two identical groups) leave the saddle point at the barycentre.
    """
    x = 1.0 + 1e-3 * np.linspace(1, 0, len(A))
    x /= x.sum()
    for _ in range(max_iter):
        ax = A @ x
        value = x @ ax
        if value <= 0:
            break
        nxt = x * ax / value
        if np.abs(nxt - x).sum() < tol:
            return nxt
        x = nxt
    return x


def _peels(A: np.ndarray, support: float = 1e-4) -> list[tuple[np.ndarray, float]]:
    """The sets Dominant Sets peels off A in turn, with their coherence, whatever the threshold: the
    threshold only decides where peeling stops. Ends where the next set is not dominant or too small."""
    A = np.array(A, dtype=np.float64)
    np.fill_diagonal(A, 0.0)
    remaining, peels = np.arange(len(A)), []
    while len(remaining) >= 2:
        sub = A[np.ix_(remaining, remaining)]
        x = replicator(sub)
        members = x > support * x.max()
        value = x @ sub @ x
        outside = ~members
        # a dominant set: everyone outside would lower x'Ax by joining ((Ax)_k < x'Ax)
        if members.sum() < 2 or (outside.any() and (sub[outside] @ x >= value - 1e-12).any()):
            break
        peels.append((remaining[members], value / max(1.0 - x @ x, 1e-12)))
        remaining = remaining[outside]
    return peels


def _labels_from_peels(n: int, peels: list[tuple[np.ndarray, float]], threshold: float) -> np.ndarray:
    labels = np.arange(n)
    for members, coherence in peels:
        if coherence < threshold:
            break
        labels[members] = members[0]
    return _relabel(labels)


def dominant_sets(A: np.ndarray, threshold: float, support: float = 1e-4) -> np.ndarray:
    return _labels_from_peels(len(A), _peels(A, support), threshold)


def _average_tree(A: np.ndarray) -> np.ndarray | None:
    if len(A) < 2:
        return None
    distance = 1.0 - np.clip((A + A.T) / 2, 0.0, 1.0)
    np.fill_diagonal(distance, 0.0)
    return linkage(squareform(distance, checks=False), method="average")


def _cut(tree: np.ndarray | None, n: int, threshold: float) -> np.ndarray:
    return np.arange(n) if tree is None else _relabel(fcluster(tree, t=1.0 - threshold, criterion="distance"))


def average_linkage(A: np.ndarray, threshold: float) -> np.ndarray:
    return _cut(_average_tree(A), len(A), threshold)


def logit(p: np.ndarray | float, clip: float = 1e-6) -> np.ndarray:
    """log(p / (1 - p)), with p kept `clip` away from 0 and 1."""
    p = np.clip(p, clip, 1 - clip)
    return np.log(p) - np.log1p(-p)


EXACT_UP_TO = 8  # people; Bell(8) = 4140 partitions are scored at once


@cache
def _all_partitions(n: int) -> np.ndarray:
    """(Bell(n), n) labels of every partition of n people (restricted growth strings)."""
    rows: list[list[int]] = [[]]
    for _ in range(n):
        rows = [r + [k] for r in rows for k in range(max(r, default=-1) + 2)]
    return np.array(rows, dtype=np.int64).reshape(len(rows), n)


def _greedy_merges(W: np.ndarray) -> np.ndarray:
    """Merge the two groups with the largest positive total weight between them, until none is left."""
    n = len(W)
    labels = np.arange(n)
    between = W.copy()  # (K, K) total weight between groups; starts with one group per person
    np.fill_diagonal(between, -np.inf)
    alive = np.ones(n, bool)
    while alive.sum() > 1:
        a, b = np.unravel_index(np.argmax(between), between.shape)
        if between[a, b] <= 0:
            break
        labels[labels == b] = a
        between[a] += between[b]
        between[:, a] += between[:, b]
        between[a, a] = -np.inf
        between[b, :] = between[:, b] = -np.inf
        alive[b] = False
    return labels


def log_odds(A: np.ndarray, threshold: float, max_rounds: int = 50) -> np.ndarray:
    n = len(A)
    if n < 2:
        return np.arange(n)
    W = logit((A + A.T) / 2) - logit(threshold)
    np.fill_diagonal(W, 0.0)
    if n <= EXACT_UP_TO:  # small frames: the exact optimum
        parts = _all_partitions(n)
        same = parts[:, :, None] == parts[:, None, :]  # (B, N, N)
        return _relabel(parts[int(np.argmax((same * W).sum(axis=(1, 2))))])
    labels = _greedy_merges(W)
    # single-person moves (to another group or alone) while one raises the objective
    for _ in range(max_rounds):
        moved = False
        for i in range(n):
            # weight from i to each label; an unused label (there is one unless everyone is alone) means alone
            gain = np.bincount(labels, weights=W[i], minlength=n)
            own = gain[labels[i]]
            gain[labels[i]] = -np.inf
            best = int(np.argmax(gain))
            if gain[best] > own + 1e-9:
                labels[i] = best
                moved = True
        if not moved:
            break
    return _relabel(labels)


CLUSTERERS: dict[str, Callable[[np.ndarray, float], np.ndarray]] = {
    "dominant-sets": dominant_sets,
    "average-linkage": average_linkage,
    "log-odds": log_odds,
}


def cluster(A: np.ndarray, method: str = "log-odds", threshold: float = 0.5) -> np.ndarray:
    """(N,) group labels of the people of affinity matrix A."""
    if method not in CLUSTERERS:
        raise ValueError(f"unknown clusterer {method!r}; expected one of {', '.join(CLUSTERERS)}")
    return CLUSTERERS[method](np.asarray(A, dtype=np.float64), threshold)


def cluster_thresholds(A: np.ndarray, method: str, thresholds: Sequence[float]) -> list[np.ndarray]:
    """cluster(A, method, t) for every t, sharing the work that does not depend on the threshold (the
    peeling of Dominant Sets, the tree of average linkage)."""
    A = np.asarray(A, dtype=np.float64)
    if method == "dominant-sets":
        peels = _peels(A)
        return [_labels_from_peels(len(A), peels, t) for t in thresholds]
    if method == "average-linkage":
        tree = _average_tree(A)
        return [_cut(tree, len(A), t) for t in thresholds]
    return [cluster(A, method, t) for t in thresholds]


def cluster_groups(ids, A: np.ndarray, method: str = "log-odds", threshold: float = 0.5) -> Groups:
    """The partition of `ids` that the clusterer finds in A."""
    return labels_to_groups(ids, cluster(A, method, threshold))
