"""Dominant Sets on hand-made affinities (after Hung & Kröse 2011): people whose projected o-space
points are close are together; the same Dominant Sets clustering as DANTE groups them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from annotators.base import Annotation, Annotator
from dante.frames import Frame, labels_to_groups
from dante.learn.clustering import dominant_sets


@dataclass(frozen=True)
class HeuristicParams:
    stride: float = 0.6  # metres in front of each person: their o-space point
    sigma: float = 0.5  # metres: width of the Gaussian on the distance between o-space points
    threshold: float = 0.5  # Dominant Sets coherence below which the rest are alone
    angle: int = 0  # the orientation used: 0 head, 1 body (where the data has it)


def heuristic_affinities(positions: np.ndarray, angles: np.ndarray, params: HeuristicParams) -> np.ndarray:
    """(N, N) exp(-|q_i - q_j|^2 / 2 sigma^2) of the o-space points q = p + stride (cos θ, sin θ).

    Proximity and mutual facing together: two people facing each other project to nearby points,
    two people back to back or far apart do not.
    """
    q = positions + params.stride * np.c_[np.cos(angles), np.sin(angles)]
    d2 = ((q[:, None] - q[None]) ** 2).sum(-1)
    A = np.exp(-d2 / (2 * params.sigma ** 2))
    np.fill_diagonal(A, 0.0)
    return A


class DSHeuristic(Annotator):
    name = "DS heuristic"  # its title in the page and the tables (annotators/methods.py)
    has_affinities = True

    def __init__(self, params: HeuristicParams = HeuristicParams()):
        self.params = params

    def annotate(self, frame: Frame) -> Annotation:
        angles = frame.angles[:, min(self.params.angle, frame.angles.shape[1] - 1)]
        A = heuristic_affinities(frame.positions, angles, self.params)
        return Annotation(labels_to_groups(frame.ids, dominant_sets(A, self.params.threshold)), A)
