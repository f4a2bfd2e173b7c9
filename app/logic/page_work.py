"""What a viewer does for its pages beside them, without viser: annotating every frame with every layer
(the warm-up), learning from the reviews while the person annotates (annotators/human/online.py), reading
other viewers' actions on the project, scoring each layer over the labelled frames, retraining.

Pages hear of it through one callback, `redraw(what)`: "panel" (a layer is ready, a fit ended), "scores"
(more frames annotated, a score known) or "retrain" (the retraining moved on).
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotator
from annotators.cache import AnnotationCache
from annotators.human.labels import ProjectLabels
from annotators.human.online import EVERY, PREQUENTIAL, Learnt, OnlineLearner
from annotators.names import MODEL
from app.logic.deferred import FIRST_DRAW_WAIT, Deferred
from app.logic.retrainer import Retrainer
from app.logic.review import LayerScores
from app.logic.workspace import Workspace
from dante.frames import Dataset

if TYPE_CHECKING:
    from annotators.transition_suggestions import TransitionSuggestions

POLL_SECONDS = 0.5  # how often the project is read for other viewers' actions
PAUSE_SECONDS = 8.0  # without an action for this long, the person has paused: the model may learn


class PageWork:
    """The shared state behind every tab of a viewer (the workspace, the learner, the scores, the
    retrainer) and the threads that keep it current; `start()` runs them."""

    def __init__(self, dataset: Dataset, layers: dict[str, Annotator], store: ProjectLabels,
                 redraw: Callable[[str], None], transition: TransitionSuggestions | None = None):
        self.dataset, self.store, self.redraw = dataset, store, redraw
        self.ws = Workspace(dataset, layers, store, disk=AnnotationCache(), transition=transition)
        self.warmed: set[str] = set()  # layers annotated on every frame
        # scored on what is known (the warm-up annotates every frame), never computing a model for it
        self.scores = LayerScores(dataset, store.reference, lambda layer, f: self.ws.groups(layer, f, compute=False),
                                  lambda: store.version, self.trained_on)
        self._scored: dict[str, Deferred] = {}  # layer -> its (scores text, F1 curve), computed off the page
        self.learner: OnlineLearner | None = None
        self.learning = threading.Lock()  # one fit at a time
        self.last_action = time.monotonic()
        if MODEL in self.ws.layers:
            self._learn_on(self.ws.layers[MODEL])
        self.retrainer = Retrainer(self) if MODEL in self.ws.layers else None
        self.ws.listeners.append(lambda keys: self.on_action() if keys else None)  # not a redraw alone

    def start(self) -> None:
        threading.Thread(target=self._first_warm_up, daemon=True, name="warm-up").start()
        threading.Thread(target=self._watch_pauses, daemon=True, name="pauses").start()
        threading.Thread(target=self._watch_project, daemon=True, name="project").start()

    # -- learning while the person annotates --------------------------------------------------------

    def _learn_on(self, model: Annotator) -> None:
        """Recalibrate this network from the reviews from now on (a new version starts afresh)."""
        self.learner = OnlineLearner(self.dataset, self.store, model, lambda f: self.ws.annotation_by(model, f),
                                     suggester=self.ws.carrying())

    def on_action(self) -> None:
        self.last_action = time.monotonic()
        learner = self.learner
        if learner is not None and learner.observe() and learner is self.learner:  # a candidate judged
            self.replace_layer(MODEL, learner.annotator())
        self.learn()

    def _watch_project(self) -> None:
        """Other viewers' actions on the project reach every tab within POLL_SECONDS."""
        due = time.monotonic()
        while True:
            due += POLL_SECONDS  # from one poll's start to the next: a slow poll does not push the rest back
            time.sleep(max(0.0, due - time.monotonic()))
            due = max(due, time.monotonic() - POLL_SECONDS)  # after a stall, on from now, not a burst to catch up
            try:
                self.ws.poll()
                self.store.fold_when_idle()  # a burst of actions ended: the .sqlite alone holds them
            except Exception:
                traceback.print_exc(file=sys.stderr)

    def _watch_pauses(self) -> None:
        while True:
            time.sleep(2.0)
            if time.monotonic() - self.last_action > PAUSE_SECONDS:
                self.learn(pausing=True)

    def learn(self, pausing: bool = False) -> None:
        """A fit in the background once enough reviews came in (or the person paused); adopted by its gate."""
        learner = self.learner
        if learner is None or not learner.due(pausing) or not self.learning.acquire(blocking=False):
            return

        def work():
            try:
                learner.fit()  # its candidates are judged on the reviews that follow (on_action)
            except Exception:
                traceback.print_exc(file=sys.stderr)
            finally:
                self.learning.release()
                self.redraw("panel")

        threading.Thread(target=work, daemon=True, name="learning").start()

    def learning_status(self) -> str:
        learner = self.learner
        if learner is None or not learner.history:
            return (f"The model learns from your reviews after every {EVERY} of them (or when you pause): a "
                    f"recalibration and a retrained network, each kept only where it needs fewer edits than the "
                    f"model in use on the next {PREQUENTIAL} frames you review.")
        kept = sum(c.adopted for c in learner.history)
        return (f"The model learnt from your reviews {len(learner.history)} time(s), {kept} kept; the last: "
                f"{learner.history[-1].line()}.")

    def replace_layer(self, name: str, annotator: Annotator) -> None:
        """Swap the annotator behind a layer (a new model version), then annotate every frame again."""
        if name == MODEL and not isinstance(annotator, Learnt):
            self._learn_on(annotator)
        self.scores.forget(name)
        self._scored.pop(name, None)
        self.warmed.discard(name)
        self.ws.replace_layer(name, annotator)
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    # -- every frame, every layer -------------------------------------------------------------------

    def _first_warm_up(self) -> None:
        """On a large input, the warm-up (every layer on every frame, holding the interpreter and the cores)
        waits until a page has drawn its first frame, so that the first frame goes out at once."""
        if not self.ws.inline:
            self.ws.page_drew.wait(FIRST_DRAW_WAIT)  # at most as long as the answers about every frame wait
        self._warm_up()

    def _warm_up(self) -> None:
        """Annotate every frame with every layer in the background (read back from the disk cache where
        it can be), then show dataset scores; the model layer first."""
        done = threading.Event()

        def tick():  # the count of frames annotated so far, once a second
            while not done.wait(1.0):
                self.redraw("scores")

        threading.Thread(target=tick, daemon=True, name="warm-up progress").start()
        try:
            names = sorted(self.ws.layers, key=lambda name: name != self.ws.model)
            for name in names:
                self.ws.warm(name)
                self.warmed.add(name)
                self.redraw("panel")
                if name == self.ws.model:
                    self.ws.warm_uncertainty()
        except Exception:
            traceback.print_exc(file=sys.stderr)
        finally:
            done.set()
            self.redraw("scores")  # the background line goes

    def background_status(self) -> str:
        """What the warm-up still has to do, one part per job ("" once nothing is left): each layer not yet
        known on every frame (how far it is, or waiting its turn) and the model's uncertainty."""
        total = len(self.dataset)
        parts = []
        for name in sorted(self.ws.layers, key=lambda name: name != self.ws.model):
            if name in self.warmed or self.ws.layers[name].live:
                continue
            done = self.ws.progress.get(name, (None, total))[0]
            parts.append(f"{name} waiting" if done is None else f"{name} {_percent(done, total)} of {total:,} frames")
        if self.ws.model in self.ws.layers and not self.ws.uncertainty_ready:
            parts.append(f"the model's certainty {_percent(self.ws.uncertainty_known(), total)} of {total:,} frames")
        return " · ".join(parts)  # whole percents: the panel's line changes at most a hundred times a job

    def trained_on(self, layer: str, frame) -> bool:
        return layer in self.ws.layers and self.ws.layers[layer].trained_on(frame)

    def ready(self, layer: str) -> bool:
        """True once a layer is known on every frame (the labels and suggestions always are)."""
        return layer not in self.ws.layers or layer in self.warmed

    # -- scores over the labelled frames ------------------------------------------------------------

    def _scores_of(self, layer: str) -> tuple[str, np.ndarray] | None:
        """(the layer's scores over every labelled frame, its T=1 F1 per frame) as of the last change
        they are known for; computed in the background on a long recording."""
        scored = self._scored.get(layer)
        if scored is None:
            scored = self._scored[layer] = Deferred(
                lambda _key: (self.scores.text(layer), self.scores.curve(layer)),
                inline=self.ws.inline, name=f"scores of {layer}", on_ready=lambda: self.redraw("scores"),
                first_draw=self.ws.page_drew)
        model = self.ws.model
        return scored.get((self.store.version, id(self.ws.layers.get(layer)), model and self.ready(model)))

    def f1_curve(self, layer: str) -> np.ndarray | None:
        """Per frame, the T=1 F1 of a layer against the labels (NaN without labels); None until the
        layer is computed on every frame."""
        known = self._scores_of(layer) if self.ready(layer) else None
        return known[1] if known is not None else None

    def dataset_score(self, layer: str) -> str:
        if not self.ready(layer):
            done, total = self.ws.progress.get(layer, (0, len(self.dataset)))
            return f"All frames: computing… {done} of {total} frames"
        known = self._scores_of(layer)
        return known[0] if known is not None else f"All {len(self.dataset)} frames: scoring…"


def _percent(done: int, total: int) -> str:
    return f"{100 * done // max(total, 1)}%"
