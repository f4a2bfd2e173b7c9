"""A simple baseline: people close to each other are together."""

from __future__ import annotations

import numpy as np

from annotators.base import Annotation, Annotator
from dante.frames import Frame
from dante.learn.clustering import cluster_groups


class Proximity(Annotator):
    """Affinity exp(-(d / scale)^2) of the distance d between two people, log-odds clustered at 0.5."""

    name = "Proximity"
    has_affinities = True

    def __init__(self, scale: float = 1.6):
        self.scale = scale  # metres at which the affinity is 1/e

    def digest(self) -> str:
        return f"proximity-{self.scale!r}"

    def annotate(self, frame: Frame) -> Annotation:
        d = np.linalg.norm(frame.positions[:, None] - frame.positions[None], axis=-1)
        A = np.exp(-(d / self.scale) ** 2)
        np.fill_diagonal(A, 0.0)
        return Annotation(cluster_groups(frame.ids, A, "log-odds", 0.5), A)
