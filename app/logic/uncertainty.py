"""How unsure the model layer is of each frame (Uncertainty over app/logic/layer_cache.py): how many
other clusterings of its affinities disagree with its groups, worked out over every frame in the
background; the page ranks frames and shades the timeline by it."""

from __future__ import annotations

import numpy as np

from app.logic.layer_cache import LayerCache
from dante.frames import Frame, same_partition
from dante.learn.clustering import cluster_groups

ALTERNATIVES = (("log-odds", 0.5), ("average-linkage", 0.5), ("dominant-sets", 0.6), ("log-odds", 0.3),
                ("log-odds", 0.7))  # other clusterings of a frame's affinities, for its uncertainty


class Uncertainty(LayerCache):
    """The model's uncertainty per frame."""

    def _forget_uncertainty(self) -> None:
        """Start over (a new model version): one still being computed lands in the old model's dict."""
        self._uncertainty: dict[str, tuple] = {}
        self.uncertainty_ready = False  # every frame's uncertainty is known (warm_uncertainty)

    def uncertainty(self, frame: Frame, compute: bool = True) -> tuple[int, float] | None:
        """(how many other clusterings of its affinities disagree with the model's groups, summed pair
        uncertainty 4a(1-a)): frames ranked by it hold more of the model's mistakes (`compute` False: None
        where it is not known yet)."""
        cache = self._uncertainty
        known = cache.get(frame.key)
        if known is None and not compute:
            return None
        a = self.model_annotation(frame)
        if a is None or a.affinities is None or frame.n < 2:
            return (0, 0.0)
        if known is None:  # clustered outside the lock: a large frame takes seconds
            others = sum(not same_partition(cluster_groups(frame.ids, a.affinities, m, t), a.groups)
                         for m, t in ALTERNATIVES)
            pairs = a.affinities[np.triu_indices(frame.n, 1)]
            known = (others, float(np.sum(4 * pairs * (1 - pairs))))
            cache[frame.key] = known
        return known

    def uncertainty_known(self) -> int:
        """How many frames' uncertainty is known."""
        return len(self._uncertainty)

    def warm_uncertainty(self) -> None:
        """Every frame's uncertainty, in the background (a model version swapped meanwhile starts it over)."""
        model = self.layers.get(self.model) if self.model else None
        for f in self.dataset.frames:
            if model is None or self.model is None or self.layers.get(self.model) is not model:
                return
            self.uncertainty(f)
        self.uncertainty_ready = True
