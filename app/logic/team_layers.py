"""A team's labels as layers (TeamLayers over app/logic/layer_cache.py): the annotators whose reviewed
labels a page adjudicating an independent project shows, and where they differ."""

from __future__ import annotations

from annotators.human.labels import ProjectLabels
from annotators.human.team import AnnotatorLayer
from app.logic.layer_cache import LayerCache
from dante.frames import Frame, Groups


class TeamLayers(LayerCache):
    """The annotators' layers of an adjudicating page."""

    @property
    def team(self) -> list[str]:
        """The layers that are annotators' labels (a page adjudicating an independent project)."""
        return [name for name, a in self.layers.items() if isinstance(a, AnnotatorLayer)]

    def team_labels(self, frame: Frame) -> dict[str, Groups]:
        """Each annotator's reviewed labels of a frame (those who reviewed it)."""
        out = {}
        for name in self.team:
            a = self.annotation(name, frame)
            if a is not None:
                out[name] = a.groups
        return out

    def annotators_differ(self, frame: Frame) -> bool:
        return len(set(self.team_labels(frame).values())) > 1

    def team_version(self) -> tuple:
        """What the annotators' labels depend on: the actions their stores have seen."""
        return tuple(self.team_store(name).actions for name in self.team)

    def team_store(self, name: str) -> ProjectLabels:
        """The labels an annotator's layer reads."""
        store = self.layers[name].store
        assert store is not None, f"{name} is not an annotator's layer"
        return store
