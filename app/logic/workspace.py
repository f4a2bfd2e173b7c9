"""What every tab of a viewer page shares, without viser: the data, its layers and their annotations,
the labels and their suggestions, group tracks and colours, uncertainty, and the actions every tab
saves through (Workspace). One tab's frame, selection and actions: app/logic/session.py.
"""

from __future__ import annotations

import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotation, Annotator
from annotators.cache import AnnotationCache
from annotators.human.labels import ProjectLabels
from annotators.human.suggestions import TRANSITION, Suggester
from annotators.human.team import AnnotatorLayer
from annotators.human.tracks import GroupTracks, layer_colours, match, track
from annotators.names import MODEL
from app.logic.deferred import Deferred, Worker, small
from app.logic.palette import PALETTE
from dante.frames import Dataset, Frame, Groups, same_partition
from dante.learn.clustering import cluster_groups
from dante.metrics import frame_f1

if TYPE_CHECKING:
    from annotators.transition_suggestions import TransitionSuggestions


SUGGESTED = "Suggested"  # reviewed, else carried, else the frame's own, else the model's labels
LABELS = "Labels"  # reviewed, else the frame's own, else carried labels: what layers are scored against
PALETTE_SIZE = len(PALETTE)  # group colours the page can tell apart
LEARNING_WINDOW = 50  # reviews the learning curve averages over
FRAME_INLINE_PEOPLE = 1000  # frames of up to this many people are annotated inside a handler (DANTE ~0.3 s
# here); a larger frame is drawn at once and its model's answer follows from the tab's background worker
ALTERNATIVES = (("log-odds", 0.5), ("average-linkage", 0.5), ("dominant-sets", 0.6), ("log-odds", 0.3),
                ("log-odds", 0.7))  # other clusterings of a frame's affinities, for its uncertainty


class Workspace:
    """One dataset, its layers, its corrections and suggestions: shared by every tab of a server."""

    def __init__(self, dataset: Dataset, layers: dict[str, Annotator], store: ProjectLabels,
                 model: str = MODEL, carry: bool = True, disk: AnnotationCache | None = None,
                 transition: TransitionSuggestions | None = None):
        """`transition`: the transition model the suggestion rules, playback's pauses and the edges may use."""
        self.dataset, self.layers, self.store = dataset, dict(layers), store
        self.disk = disk  # annotations of whole layers kept between launches (annotators/cache.py)
        self.progress: dict[str, tuple[int, int]] = {}  # layer -> (frames annotated, frames) while warming
        self.carry = carry  # carry each action's labels forward (annotators/suggestions.py)
        self.model = model if model in layers else None
        # Locks are taken in one order: a tab's, its Session's, the store's (ProjectLabels.writing), then
        # this one or the suggester's, which are leaves (nothing else is taken under them, and nothing
        # slow runs under them). Listeners run on a thread of their own (`changed`), never under an action's locks.
        self.lock = threading.RLock()
        self._by_digest: dict[str, dict[str, Annotation | None]] = {}  # annotations of every version seen
        self._warmed: set[int] = set()  # caches (by id) that hold every frame as warm() annotates them
        self.cache: dict[str, dict[str, Annotation | None]] = {name: self._cache_for(a) for name, a in layers.items()}
        self.suggester = Suggester(dataset, store, self.model_annotation, transition=transition)
        self.listeners: list[Callable[[set[str]], None]] = []
        self.inline = small(dataset)  # answers about every frame at once (else in the background: deferred.py)
        self.page_drew = threading.Event()  # a page drew its first frame (ViewerApp.hear_page): work over
        # every frame may start
        self._tracks: Deferred[GroupTracks] = Deferred(self._track_all, inline=self.inline,
                                                       on_ready=lambda: self.changed(set()), name="group tracks",
                                                       first_draw=self.page_drew)
        self._no_tracks = GroupTracks([{}] * len(dataset))  # colours before the first tracks are known
        self._learner: Worker[list[int]] = Worker(self._learn_batch, "rules")
        self._notifier: Worker[set[str]] = Worker(self._notify, "changes")
        self._uncertainty: dict[str, tuple] = {}
        self.uncertainty_ready = False  # every frame's uncertainty is known (warm_uncertainty)
        self.first_suggestions: dict[str, Groups | None] = {}  # what each frame suggested when first reviewed

    # -- labels of frames -------------------------------------------------------------------------

    def layer_names(self) -> list[str]:
        return [SUGGESTED, LABELS] + list(self.layers)

    def annotation(self, layer: str, frame: Frame, compute: bool = True) -> Annotation | None:
        """A method layer's annotation of a frame (computed once; `compute` False: only if it is known
        already, so that whole-dataset views never wait for a model)."""
        with self.lock:
            annotator, cache = self.layers[layer], self.cache[layer]  # read together: a layer may be swapped
        if not compute and not annotator.live:
            return cache.get(frame.key)
        return self._annotate(annotator, cache, frame)

    def annotation_by(self, annotator: Annotator, frame: Frame) -> Annotation | None:
        """An annotator's annotation of a frame, whether or not it is a layer now, kept by its digest
        (the model layer's network under its adopted calibrations: annotators/human/online.py)."""
        return self._annotate(annotator, self._cache_for(annotator), frame)

    @staticmethod
    def _annotate(annotator: Annotator, cache: dict[str, Annotation | None], frame: Frame) -> Annotation | None:
        if annotator.live:  # another annotator's labels, still changing
            return annotator.annotate(frame)
        if frame.key not in cache:
            cache[frame.key] = annotator.annotate(frame)
        return cache[frame.key]

    def carrying(self) -> Suggester | None:
        """The suggester whose rules carry labels from frame to frame, where this workspace carries them
        (what the learner judges its candidates by: annotators/human/online.py)."""
        return self.suggester if self.carry else None

    def model_annotation(self, frame: Frame, compute: bool = True) -> Annotation | None:
        return self.annotation(self.model, frame, compute) if self.model else None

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

    @staticmethod
    def waits_for(frame: Frame) -> bool:
        """Whether a handler may run the models on this frame (a crowd beyond FRAME_INLINE_PEOPLE takes
        seconds: the page draws it first and a tab's worker annotates it)."""
        return frame.n <= FRAME_INLINE_PEOPLE

    def known(self, layer: str, frame: Frame) -> bool:
        """Whether a layer's groups and affinities on a frame are at hand without running a model."""
        if layer == SUGGESTED:
            return (self.store.entry(frame.key) is not None or frame.groups is not None or self.model is None
                    or self.known(self.model, frame))
        if layer not in self.layers:  # the labels
            return True
        with self.lock:
            annotator, cache = self.layers[layer], self.cache[layer]
        return annotator.live or frame.key in cache

    def computing(self, layer: str, frame: Frame) -> bool:
        """Whether a layer's answer on a crowd too large for a handler is not at hand yet (a tab's worker
        computes it: app/page/viewer_page.py annotate_later)."""
        return not self.waits_for(frame) and not self.known(layer, frame)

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
            self._uncertainty = {}  # one still being computed lands in the old model's dict
            self.uncertainty_ready = False
        self.changed(set())

    def _cache_for(self, annotator: Annotator) -> dict[str, Annotation | None]:
        digest = annotator.digest()
        return self._by_digest.setdefault(digest, {}) if digest else {}

    def warm(self, layer: str) -> None:
        """Annotate every frame with a layer: read back from disk where it was saved before, else
        computed (counting in `progress`) and saved."""
        annotator, cache = self.layers[layer], self.cache[layer]
        frames = self.dataset.frames
        sequence = annotator.whole_sequence
        if annotator.live or id(cache) in self._warmed or (
                not sequence and all(f.key in cache for f in frames)):
            return
        saved = self.disk.load(annotator, self.dataset) if self.disk is not None else None
        if saved is not None:
            cache.update(saved)
            self._warmed.add(id(cache))
            return
        # a layer whose whole-sequence answers differ from single frames (DANTE's temporal context)
        # replaces what was computed for the frames shown meanwhile
        missing = frames if sequence else [f for f in frames if f.key not in cache]
        done = [len(frames) - len(missing)]

        def each(key: str, annotation: Annotation | None) -> None:  # shown at once: playback reads it too
            cache[key] = annotation
            done[0] += 1
            self.progress[layer] = (done[0], len(frames))

        annotator.annotate_frames(self.dataset, missing, each)
        self._warmed.add(id(cache))
        if self.disk is not None:
            self.disk.save(annotator, self.dataset, {f.key: cache[f.key] for f in frames})

    # -- group identity ---------------------------------------------------------------------------

    def tracks(self) -> GroupTracks:
        """Ids and colours of the reference groups over time, as of the last change where they are known (a
        long recording's are recomputed in the background after each change; until the first are known,
        every frame's groups take the first free colours)."""
        return self._tracks.get(self.store.version) or self._no_tracks

    def exact_tracks(self) -> GroupTracks:
        """The tracks of the labels as they are now, waited for (a rendered picture must be exact)."""
        return self._track_all(self.store.version)

    def _track_all(self, _version) -> GroupTracks:
        return track([self.store.reference(f) for f in self.dataset.frames], PALETTE_SIZE)

    def group_ids(self, index: int, groups: Groups | None) -> dict[frozenset, int]:
        """The ids the exports give these groups of frame `index`: the reference group's where one
        continues it."""
        return match(self.tracks().ids[index], groups)

    def colours(self, index: int, groups: Groups | None, tracks: GroupTracks | None = None) -> dict[frozenset, int]:
        """Palette index of each group of a labelling of frame `index`: the reference group's colour
        where it continues one (a group keeps its colour over frames, layers and edits)."""
        return layer_colours(tracks or self.tracks(), index, groups, PALETTE_SIZE)

    # -- the model's uncertainty ------------------------------------------------------------------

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

    # -- acting -----------------------------------------------------------------------------------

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

    # -- a team's labels (adjudication) -------------------------------------------------------------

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
