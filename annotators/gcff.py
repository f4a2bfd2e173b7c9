"""GCFF (Setti et al. 2015): F-formations by graph cuts on proposed o-space centres.

Every person proposes an o-space centre `stride` metres in front of them. A labelling assigns each
person to a centre; it costs the squared distance from the person's proposal to the centre, a
visibility term, and `mdl` per centre in use (minimum description length), so people share a centre
only when it pays. The labelling is found by alpha-expansion with label costs, each move one s-t
minimum cut (PyMaxflow); between rounds every centre moves to the mean of its members' proposals and
unused centres are dropped, until the labelling no longer changes (at most `rounds` rounds).

It follows the released code (gc.m): the candidate centres start as the proposals; the visibility
term of a centre c is paid by person k when another person j stands between k and c in about the same
direction (cos > 0.75 between their directions from c, j nearer), 100^(cos * d_k / d_j) square
centimetres, among the people whose distance cost to c is under MDL. A person alone on a centre is
alone.

Parameters are in metres; the public settings (centimetres) of Cocktail Party, D = 70 and
MDL = 30000 cm², are stride 0.7 m and mdl 3.0 m².
"""

from __future__ import annotations

from dataclasses import dataclass

import maxflow
import numpy as np

from annotators.base import Annotation, Annotator
from dante.frames import Frame, labels_to_groups
from dante.learn.clustering import _relabel

INFINITY = 1e9


CM2 = 1e-4  # square metres per square centimetre: the released code's visibility term is in cm²
VISIBLE_COS = 0.75  # directions from a centre this close (cosine) put one person behind the other
MOST_COST = 1e12  # a cap on the visibility term, which grows without bound when a person stands on a centre


@dataclass(frozen=True)
class GCFFParams:
    stride: float = 0.7  # D: metres in front of a person where they propose the o-space centre
    mdl: float = 3.0  # cost of each centre in use, square metres
    rounds: int = 10  # alternations of alpha-expansion and centre re-estimation
    angle: int = 0  # the orientation used: 0 head, 1 body (where the data has it)


def proposals(positions: np.ndarray, heads: np.ndarray, stride: float) -> np.ndarray:
    """(N, 2) o-space centres the people propose."""
    return positions + stride * np.c_[np.cos(heads), np.sin(heads)]


def visibility(positions: np.ndarray, props: np.ndarray, centres: np.ndarray, mdl: float) -> np.ndarray:
    """(N, L) the released code's visibility term, in square metres (see the module's docstring)."""
    cost = np.zeros((len(positions), len(centres)))
    reach = ((props[:, None, :] - centres[None, :, :]) ** 2).sum(-1) < mdl  # (N, L)
    for c in range(len(centres)):
        who = np.flatnonzero(reach[:, c])
        if len(who) < 2:
            continue
        disp = positions[who] - centres[c]  # (M, 2)
        d = np.maximum(np.linalg.norm(disp, axis=1), 1e-9)
        cos = (disp @ disp.T) / np.outer(d, d)  # (M, M): rows k, columns j
        behind = (d[:, None] > d[None, :]) & (cos > VISIBLE_COS)  # k is behind j, seen from the centre
        with np.errstate(over="ignore"):
            term = np.where(behind, np.power(100.0, cos * d[:, None] / d[None, :]), 0.0)
        cost[who, c] = np.minimum(term.sum(axis=1) * CM2, MOST_COST)
    return cost


def unary(positions, props, centres, params: GCFFParams) -> np.ndarray:
    """(N, L) cost of assigning each person to each centre."""
    cost = ((props[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    return cost + visibility(positions, props, centres, params.mdl)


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
        b = int(g.add_nodes(1)[0])
        g.add_tedge(b, 0.0, mdl)
        for member in members:
            g.add_edge(nodes[member], b, INFINITY, 0.0)  # i keeps beta (source) while b says unused: forbidden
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
    labels, centres = np.arange(n), props
    for _ in range(params.rounds):
        new = _relabel(alpha_expansion(unary(positions, props, centres, params), labels, params.mdl))
        centres = np.array([props[new == u].mean(0) for u in range(new.max() + 1)])
        if np.array_equal(new, labels):
            break
        labels = new
    return labels


class GCFF(Annotator):
    name = "GCFF"  # its title in the page and the tables (annotators/methods.py)

    def __init__(self, params: GCFFParams = GCFFParams()):
        self.params = params

    def annotate(self, frame: Frame) -> Annotation:
        labels = gcff_labels(frame.positions, frame.angles[:, min(self.params.angle, frame.angles.shape[1] - 1)],
                             self.params)
        return Annotation(labels_to_groups(frame.ids, labels))
