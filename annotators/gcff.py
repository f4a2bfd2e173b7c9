"""GCFF (Setti et al. 2015): F-formations by graph cuts on proposed o-space centres.

Every person proposes an o-space centre `stride` metres in front of them. A labelling assigns each
person to a centre; it costs the squared distance from the person's proposal to the assigned centre,
a large penalty when a third person stands between the person and that centre (visibility), and `mdl`
per centre in use (minimum description length), so people share a centre only when it pays. The
labelling is found by alpha-expansion with label costs, each move one s-t minimum cut (PyMaxflow);
centres are re-estimated as the mean of their members' proposals between rounds. The candidate
centres are the proposals, the midpoints of nearby pairs of proposals and the current centres (a
deterministic stand-in for the original's sampling around each proposal). A person alone on a centre
is alone.

Parameters are in metres; the public settings (centimetres) of Cocktail Party, D = 70 and
MDL = 30000 cm², are stride 0.7 m and mdl 3.0 m².
"""

from __future__ import annotations

from dataclasses import dataclass

import maxflow
import numpy as np

from dante.clustering import _relabel
from dante.frames import Frame, labels_to_groups

from .base import Annotation, Annotator

INFINITY = 1e9


@dataclass(frozen=True)
class GCFFParams:
    stride: float = 0.7  # D: metres in front of a person where they propose the o-space centre
    mdl: float = 3.0  # cost of each centre in use, square metres
    occlusion: float = 0.25  # metres: a third person this close to the line from a person to a centre hides it
    rounds: int = 10  # alternations of alpha-expansion and centre re-estimation
    angle: int = 0  # the orientation used: 0 head, 1 body (where the data has it)
    pair_range: float = 2.0  # metres: proposals this close also offer their midpoint as a candidate centre


def proposals(positions: np.ndarray, heads: np.ndarray, stride: float) -> np.ndarray:
    """(N, 2) o-space centres the people propose."""
    return positions + stride * np.c_[np.cos(heads), np.sin(heads)]


def hidden(positions: np.ndarray, centres: np.ndarray, radius: float) -> np.ndarray:
    """(N, L) True where another person stands within `radius` of the segment from person i to centre l
    (the o-space centre itself included: an F-formation's o-space is empty)."""
    p = positions[:, None, None, :]  # i
    c = centres[None, :, None, :]  # l
    k = positions[None, None, :, :]  # blocker
    seg = c - p
    length2 = np.maximum((seg ** 2).sum(-1), 1e-12)
    t = ((k - p) * seg).sum(-1) / length2  # (N, L, N) where along the segment the blocker projects
    distance = np.linalg.norm(p + np.clip(t, 0, 1)[..., None] * seg - k, axis=-1)
    between = (t > 0.05) & (distance < radius)  # on the way to the centre, or standing in the o-space
    n = len(positions)
    between[np.arange(n), :, np.arange(n)] = False  # nobody hides a centre from themselves
    return between.any(-1)


def unary(positions, props, centres, params: GCFFParams) -> np.ndarray:
    """(N, L) cost of assigning each person to each centre."""
    cost = ((props[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    return cost + np.where(hidden(positions, centres, params.occlusion), 10 * params.mdl + 100, 0.0)


def energy(U: np.ndarray, labels: np.ndarray, mdl: float) -> float:
    return float(U[np.arange(len(labels)), labels].sum() + mdl * len(np.unique(labels)))


def expansion_move(U: np.ndarray, labels: np.ndarray, alpha: int, mdl: float) -> np.ndarray:
    """The best labelling in which everyone keeps their label or takes `alpha` (one minimum cut)."""
    n = len(labels)
    g = maxflow.Graph[float](n + U.shape[1], 2 * n)
    nodes = g.add_nodes(n)  # sink side (1) = switch to alpha
    for i in range(n):
        if labels[i] == alpha:
            g.add_tedge(nodes[i], INFINITY, 0.0)  # already alpha: stays (switching is the same)
        else:
            g.add_tedge(nodes[i], U[i, alpha], U[i, labels[i]])
    if not (labels == alpha).any():
        # paying mdl once if anyone switches to the new label alpha: a = 1 when alpha is used
        a = g.add_nodes(1)[0]
        g.add_tedge(a, mdl, 0.0)
        for i in range(n):
            g.add_edge(a, nodes[i], INFINITY, 0.0)  # i switches (sink) while a stays 0: forbidden
    for beta in np.unique(labels):
        if beta == alpha:
            continue
        members = np.flatnonzero(labels == beta)
        # saving mdl when every member of beta leaves it: b = 1 when beta becomes unused
        b = g.add_nodes(1)[0]
        g.add_tedge(b, 0.0, mdl)
        for i in members:
            g.add_edge(nodes[i], b, INFINITY, 0.0)  # i keeps beta (source) while b says unused: forbidden
    g.maxflow()
    switch = np.array([g.get_segment(nodes[i]) == 1 for i in range(n)])
    return np.where(switch, alpha, labels)


def alpha_expansion(U: np.ndarray, labels: np.ndarray, mdl: float, cycles: int = 10) -> np.ndarray:
    """Local minimum of energy(U, labels, mdl) under expansion moves."""
    best = energy(U, labels, mdl)
    for _ in range(cycles):
        improved = False
        current = U[np.arange(len(labels)), labels]
        for alpha in range(U.shape[1]):
            if not (U[:, alpha] < current + mdl).any():
                continue  # nobody could gain by moving to alpha, not even by freeing their label
            proposal = expansion_move(U, labels, alpha, mdl)
            value = energy(U, proposal, mdl)
            if value < best - 1e-9:
                labels, best, improved = proposal, value, True
                current = U[np.arange(len(labels)), labels]
        if not improved:
            break
    return labels


def gcff_labels(positions: np.ndarray, heads: np.ndarray, params: GCFFParams) -> np.ndarray:
    """(N,) group labels of one frame."""
    n = len(positions)
    if n < 2:
        return np.arange(n)
    props = proposals(positions, heads, params.stride)
    labels = np.arange(n)
    near = np.argwhere(np.triu(np.linalg.norm(props[:, None] - props[None], axis=-1) < params.pair_range, 1))
    midpoints = (props[near[:, 0]] + props[near[:, 1]]) / 2  # where two people could share a centre
    for _ in range(params.rounds):
        used = np.unique(labels)
        candidates = np.r_[np.array([props[labels == u].mean(0) for u in used]), props, midpoints]
        start = np.searchsorted(used, labels)  # everyone starts on their group's re-estimated centre
        U = unary(positions, props, candidates, params)
        own = len(used) + np.arange(n)
        U[np.arange(n), own] = 0.0  # standing alone on one's own proposal is always possible
        new = _relabel(alpha_expansion(U, start, params.mdl))
        if np.array_equal(new, _relabel(labels)):
            break  # the same groups: their centres are already the means of their proposals
        labels = new
    return _relabel(labels)


class GCFF(Annotator):
    name = "GCFF"

    def __init__(self, params: GCFFParams = GCFFParams()):
        self.params = params

    def annotate(self, frame: Frame) -> Annotation:
        labels = gcff_labels(frame.positions, frame.angles[:, min(self.params.angle, frame.angles.shape[1] - 1)],
                             self.params)
        return Annotation(labels_to_groups(frame.ids, labels))
