"""What every tab of a viewer page shares, without viser (Workspace): the labels and their suggestions,
and the actions every tab saves through, over its parts, one job each: layer_cache.py (the layers and
their annotations), group_colours.py (group ids and colours over time), uncertainty.py (the model's
uncertainty per frame), team_layers.py (a team's labels). One tab's frame, selection and actions:
app/logic/session.py.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotation, Annotator
from annotators.cache import AnnotationCache
from annotators.human.labels import ProjectLabels
from annotators.human.suggestions import TRANSITION, Suggester
from annotators.names import MODEL
from app.logic.deferred import Worker
from app.logic.group_colours import GroupColours
from app.logic.layer_cache import LABELS, SUGGESTED
from app.logic.team_layers import TeamLayers
from app.logic.uncertainty import Uncertainty
from dante.frames import Dataset, Frame, Groups
from dante.metrics import frame_f1

if TYPE_CHECKING:
    from annotators.transition_suggestions import TransitionSuggestions

__all__ = ["LABELS", "SUGGESTED", "Workspace"]

LEARNING_WINDOW = 50  # reviews the learning curve averages over


class Workspace(GroupColours, Uncertainty, TeamLayers):
    """One dataset, its layers, its corrections and suggestions: shared by every tab of a server."""

    def __init__(self, dataset: Dataset, layers: dict[str, Annotator], store: ProjectLabels,
                 model: str = MODEL, carry: bool = True, disk: AnnotationCache | None = None,
                 transition: TransitionSuggestions | None = None):
        """`transition`: the transition model the suggestion rules, playback's pauses and the edges may use."""
        super().__init__(dataset, layers, store, model, disk)
        self.carry = carry  # carry each action's labels forward (annotators/suggestions.py)
        self.suggester = Suggester(dataset, store, self.model_annotation, transition=transition)
        self.listeners: list[Callable[[set[str]], None]] = []
        self._start_tracks(on_ready=lambda: self.changed(set()))
        self._forget_uncertainty()
        self._learner: Worker[list[int]] = Worker(self._learn_batch, "rules")
        self._notifier: Worker[set[str]] = Worker(self._notify, "changes")
        self.first_suggestions: dict[str, Groups | None] = {}  # what each frame suggested when first reviewed

    def carrying(self) -> Suggester | None:
        """The suggester whose rules carry labels from frame to frame, where this workspace carries them
        (what the learner judges its candidates by: annotators/human/online.py)."""
        return self.suggester if self.carry else None

    def edge_annotation(self, layer: str, frame: Frame, compute: bool = True) -> Annotation | None:
        """The annotation whose affinities a layer's edges draw: the model layer's own, except where the
        frame's suggestions come from the transition rule: its chances given the frame before's labels."""
        transition, index = self.suggester.transition, self.dataset.index_of(frame.key)
        if (layer == self.model and transition is not None and index > 0 and self.suggester.follows(index)
                and self.suggester.rule_for(frame) == TRANSITION):
            previous = self.dataset.frames[index - 1]
            labels = self.suggestion(previous, compute)
            if labels is not None:
                return transition.annotate(previous, labels, frame)
        return self.annotation(layer, frame, compute)

    def suggestion(self, frame: Frame, compute: bool = True) -> Groups | None:
        entry = self.store.entry(frame.key)
        if entry is not None:
            return entry.groups
        if frame.groups is not None:
            return frame.groups
        if not compute:
            a = self.model_annotation(frame, compute=False)
            return a.groups if a is not None else None
        return self.suggester.suggestion(frame)

    def groups(self, layer: str, frame: Frame, compute: bool = True) -> Groups | None:
        """The groups a layer shows on a frame (`compute` False: None where a model has not annotated it
        yet)."""
        if layer == SUGGESTED:
            return self.suggestion(frame, compute)
        if layer == LABELS:
            return self.store.reference(frame)
        a = self.annotation(layer, frame, compute)
        return a.groups if a is not None else None

    def replace_layer(self, name: str, annotator: Annotator) -> None:
        """Swap the annotator behind a layer (a new model version); a version seen before comes back with
        its annotations."""
        with self.lock:
            self.layers[name], self.cache[name] = annotator, self._cache_for(annotator)
            self._forget_uncertainty()
        self.changed(set())

    def act(self, index: int, groups: Groups, kind: str, shown: Groups | None = None, origin: str = "") -> bool:
        """One user action on frame `index`: its labels become `groups` (reviewed) and are carried
        forward; saved before returning. False when nothing changed. `shown`: what the person was shown
        before (default: the suggestion), for the learning curve; `origin`: whose undo it is (a tab)."""
        return self.act_span([(index, groups)], kind, None if shown is None else [shown], origin)

    def act_span(self, items: Sequence[tuple[int, Groups]], kind: str,
                 shown: Sequence[Groups | None] | None = None, origin: str = "") -> bool:
        """One user action over frames in time order (a span played and accepted, a range): each one's
        labels become its groups (reviewed), the last one's are carried forward; one saved action, one
        undo for `origin`. False when nothing changed. `shown`: what each frame showed before (default:
        its suggestion)."""
        if not items:
            return False
        frames = [(self.dataset.frames[k], groups) for k, groups in items]
        before = shown if shown is not None else [self.suggestion(f) for f, _ in frames]
        suggested = {f.key: b for (f, _), b in zip(frames, before) if not self.store.is_reviewed(f.key)}
        last, labels = items[-1]
        carry, stale = self.suggester.carried_from(last, labels) if self.carry else ([], [])
        done = self.store.act_span(frames, kind, carry, stale, origin)
        if done:
            with self.lock:
                for key, groups in suggested.items():
                    self.first_suggestions.setdefault(key, groups)
            self.learn_from([k for k, _ in items])
            self.changed({f.key for f, _ in frames} | {k for k, _ in carry} | set(stale))
        return done

    def replay(self, undo: bool, origin: str = "") -> str | None:
        """Undo (or redo) `origin`'s last action; the frame key it was on (None: nothing to replay)."""
        key = self.store.undo(origin) if undo else self.store.redo(origin)
        if key is not None:
            self.relearn(set(self.store.replayed))
        return key

    def relearn(self, keys: set[str], background: bool = False) -> None:
        """Labels of these frames changed (an undo, another writer): suggestions follow, pages redraw."""
        self.learn_from(sorted(self.dataset.index_of(key) for key in keys), background)
        self.changed(keys)

    def learn_from(self, indices: Sequence[int], background: bool = False) -> None:
        """The suggester scores its rules on these frames' new labels: at once on small data, else (or
        with `background`) on the learning thread (on a crowd of thousands one frame's scoring takes
        seconds, which no key press should wait for; the next suggestions use what it has learnt by then)."""
        if self.inline and not background:
            self._learn_batch([list(indices)])
        else:
            self._learner.put(list(indices))

    def _learn_batch(self, batch: list[list[int]]) -> None:
        for indices in batch:
            for k in indices:
                self.suggester.learn(k)

    def poll(self) -> set[str]:
        """Apply what other writers of the project saved since the last poll (app/page/viewer_page.py polls), the
        annotators' whom this page adjudicates included."""
        keys = self.store.poll()
        if keys:  # learnt on the learning thread: the next poll is not held up by scoring their frames
            self.relearn(keys, background=True)
        theirs = set().union(*(self.team_store(name).poll() for name in self.team))
        if theirs:
            self.changed(theirs)
        return keys | theirs

    def learning_curve(self, last: int = LEARNING_WINDOW) -> list[float]:
        """Prequential: in the order frames were first reviewed, the mean T=1 F1 of the suggestion each was
        shown before its review against the labels the person has given it, over the `last` reviews up to it."""
        with self.lock:
            pairs = list(self.first_suggestions.items())
        scores = [frame_f1(given, shown) if shown is not None else 0.0
                  for key, shown in pairs if (given := self.store.correction(key)) is not None]
        sums = np.cumsum([0.0, *scores])
        return [(sums[k + 1] - sums[max(0, k + 1 - last)]) / min(k + 1, last) for k in range(len(scores))]

    def changed(self, keys: set[str]) -> None:
        """Tell the listeners (every tab redraws) which frames changed, from the notifier thread: an action
        holds the store's lock, and a listener that drew under it would wait for a tab's lock that
        another tab's drawing holds while it waits for the store's."""
        if self.listeners:
            self._notifier.put(set(keys))

    def _notify(self, batch: list[set[str]]) -> None:
        keys = set().union(*batch)  # a burst of changes: one redraw
        for listener in list(self.listeners):
            try:
                listener(keys)
            except Exception:
                traceback.print_exc(file=sys.stderr)
