"""Canonical pair frames: every ordered pair (i, j) of a frame, with everyone seen from the pair.

For the pair (i, j) the origin is the midpoint of i and j and the x axis points from i to j. Each
person becomes (x, y, cos θ, sin θ) for each angle used, plus optionally their velocity
(vx, vy), rotated into the pair frame and normalised to unit length (zero when standing).
The person axis of the result holds i first, j second, then the N - 2 others in frame order.
"""

from __future__ import annotations

import numpy as np


def ordered_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(P,) i and (P,) j indices of the n (n - 1) ordered pairs, i-major."""
    i, j = np.nonzero(~np.eye(n, dtype=bool))
    return i, j


def _person_order(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(P, n) indices: i, j, then everyone else in frame order."""
    others = np.broadcast_to(np.arange(n), (len(i), n))
    keep = (others != i[:, None]) & (others != j[:, None])
    rest = others[keep].reshape(len(i), n - 2)
    return np.concatenate([i[:, None], j[:, None], rest], axis=1)


def feature_size(n_angles: int, velocity: bool) -> int:
    return 2 + 2 * n_angles + 2 * velocity


def pair_features(positions: np.ndarray, angles: np.ndarray, velocity: np.ndarray | None = None,
                  pairs: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(P, N, F) float32 features of everyone in the canonical frame of each ordered pair.

    positions (N, 2) metres, angles (N, A) radians, velocity (N, 2) or None. Per person:
    (x, y), (cos θ, sin θ) per angle, and (vx, vy) normalised if velocity is given: F = 2 + 2A (+ 2).
    Features come in (x-like, y-like) pairs, so mirroring flips every second one.
    """
    n = len(positions)
    i, j = pairs if pairs is not None else ordered_pairs(n)
    if n < 2 or len(i) == 0:
        return np.zeros((0, n, feature_size(angles.shape[1], velocity is not None)), np.float32)
    return features_seen_by_pairs(positions, angles, velocity, _person_order(n, i, j))


def near_pairs(positions: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(P,) i and (P,) j of the ordered pairs closer than `radius`, i-major: a k-d tree finds them without
    an (N, N) matrix."""
    from scipy.spatial import cKDTree

    found = cKDTree(positions).query_pairs(radius, output_type="ndarray")  # (Q, 2), i < j, distance <= radius
    closer = np.hypot(*(positions[found[:, 0]] - positions[found[:, 1]]).T) < radius  # strictly, as documented
    a, b = found[closer, 0], found[closer, 1]
    i, j = np.concatenate([a, b]), np.concatenate([b, a])
    order = np.lexsort((j, i))
    return i[order].astype(np.int64), j[order].astype(np.int64)


def nearest_context(positions: np.ndarray, pairs: tuple[np.ndarray, np.ndarray], k: int) -> np.ndarray:
    """(P, 2 + k) people of each pair: i, j, then the k others nearest to the pair's midpoint (-1 where
    the frame has fewer), nearest first. A k-d tree gives each midpoint's k + 2 nearest people, i and j
    among them or not, so a crowd of thousands needs no (P, N) matrix."""
    from scipy.spatial import cKDTree

    i, j = pairs
    n = len(positions)
    k_eff = min(k, n - 2)
    pad = np.full((len(i), k - k_eff), -1, np.int64)
    if k_eff <= 0 or not len(i):
        return np.concatenate([i[:, None], j[:, None], np.zeros((len(i), max(k_eff, 0)), np.int64), pad], axis=1)
    mid = (positions[i] + positions[j]) / 2  # (P, 2)
    _, near = cKDTree(positions).query(mid, k=k_eff + 2)  # (P, k + 2) nearest first
    near = near.reshape(len(i), k_eff + 2).astype(np.int64)
    others = (near != i[:, None]) & (near != j[:, None])
    rank = np.cumsum(others, axis=1)  # the kth other person of each row sits where rank reaches k
    keep = others & (rank <= k_eff)
    context = near[keep].reshape(len(i), k_eff)  # at least k of the k + 2 are neither i nor j
    return np.concatenate([i[:, None], j[:, None], context, pad], axis=1)


def features_seen_by_pairs(positions: np.ndarray, angles: np.ndarray, velocity: np.ndarray | None,
                           order: np.ndarray) -> np.ndarray:
    """(P, M, F) float32 features of the people order[p] (i, j first; -1: nobody, all zeros) in the
    canonical frame of each pair p = (order[p, 0], order[p, 1])."""
    i, j = order[:, 0], order[:, 1]
    absent = order < 0
    order = np.where(absent, 0, order)
    axis = positions[j] - positions[i]  # (P, 2)
    phi = np.arctan2(axis[:, 1], axis[:, 0])  # (P,); 0 for coincident people
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]  # (P, 1)
    rel = positions[order] - ((positions[i] + positions[j]) / 2)[:, None, :]  # (P, M, 2)
    x = c * rel[..., 0] + s * rel[..., 1]
    y = -s * rel[..., 0] + c * rel[..., 1]
    theta = angles[order] - phi[:, None, None]  # (P, M, A)
    trig = np.stack([np.cos(theta), np.sin(theta)], axis=-1).reshape(*theta.shape[:2], -1)  # (P, M, 2A)
    parts = [x[..., None], y[..., None], trig]
    if velocity is not None:
        v = velocity[order]  # (P, M, 2)
        vx = c * v[..., 0] + s * v[..., 1]
        vy = -s * v[..., 0] + c * v[..., 1]
        speed = np.hypot(vx, vy)
        scale = np.where(speed > 1e-6, 1.0 / np.maximum(speed, 1e-6), 0.0)
        parts += [(vx * scale)[..., None], (vy * scale)[..., None]]
    out = np.concatenate(parts, axis=-1).astype(np.float32)
    out[absent] = 0.0
    return out


def mirror_signs(n_features: int) -> np.ndarray:
    """(F,) +1/-1 that mirror features (y -> -y, θ -> -θ): the y-like half of every pair flips."""
    flip = np.ones(n_features, dtype=np.float32)
    flip[1::2] = -1
    return flip


def symmetric_affinities(n: int, a: np.ndarray, pairs: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, N) A_ij = (a_ij + a_ji) / 2 from the (P,) directed affinities of `pairs` (default: all
    ordered_pairs(n)); a direction not among the pairs counts as 0."""
    i, j = pairs if pairs is not None else ordered_pairs(n)
    directed = np.zeros((n, n))
    directed[i, j] = a
    return (directed + directed.T) / 2


def same_group_labels(ids, groups, pairs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(P,) 1.0 where i and j share a group of two or more, else 0.0."""
    from dante.frames import same_group_matrix

    same = same_group_matrix(ids, groups)
    return same[pairs[0], pairs[1]].astype(np.float32)
