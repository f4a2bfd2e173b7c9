"""What a viewer page knows and does, without viser: the data and labels every tab shares (Workspace)
and one tab's frame, selection, shown layer and actions (Session).

The viser page (app/page/viewer_page.py) builds controls that call a Session's actions and draws what it reports;
the tests and benchmarks/correction_effort.py drive Sessions directly. Every user action (an edit, an
accept, an undo) goes through the ProjectLabels as one saved action; every tab sees it at once.
"""

from __future__ import annotations

import bisect
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from annotators.base import Annotation, Annotator
from annotators.cache import AnnotationCache
from annotators.human.edits import join_group, make_alone, new_group
from annotators.human.fixes import Fix, ranked_fixes
from annotators.human.store import ProjectLabels
from annotators.human.suggestions import TRANSITION, Suggester, carried
from annotators.human.team import AnnotatorLayer
from annotators.human.tracks import GroupTracks, layer_colours, match, track
from annotators.names import MODEL
from app.logic.deferred import Deferred, Worker, small
from app.logic.palette import PALETTE
from dante.errors import UserError
from dante.frames import Dataset, Frame, Groups, same_partition, singletons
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

    def relearn(self, keys: set[str]) -> None:
        """Labels of these frames changed (an undo, another writer): suggestions follow, pages redraw."""
        self.learn_from(sorted(self.dataset.index_of(key) for key in keys))
        self.changed(keys)

    def learn_from(self, indices: Sequence[int]) -> None:
        """The suggester scores its rules on these frames' new labels: at once on small data, else on the
        learning thread (on a crowd of thousands one frame's scoring takes seconds, which no key press
        should wait for; the next suggestions use what it has learnt by then)."""
        if self.inline:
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
        if keys:
            self.relearn(keys)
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


@dataclass
class Session:
    """One tab: its frame, selection and shown layer, and the actions its buttons and keys call."""

    ws: Workspace
    layer: str = SUGGESTED
    origin: str = ""  # whose actions this tab's undo takes back
    index: int = 0
    selected: list[str] = field(default_factory=list)
    pending_join: bool = False
    preview: Groups | None = None  # what playback shows on the current frame (app/logic/playback.py)
    # per-frame answers kept until what they depend on changes: (that version, the answer)
    _mistakes: tuple[tuple, list[int]] | None = field(default=None, init=False, repr=False)
    _states: tuple[tuple, list[str]] | None = field(default=None, init=False, repr=False)
    _doubt: tuple[tuple | None, list[float]] | None = field(default=None, init=False, repr=False)
    # frame index -> the saved action behind its labels when this tab last drew it (`saw`)
    seen: dict[int, int] = field(default_factory=dict, init=False, repr=False)
    drawn_pending: int | None = field(default=None, init=False, repr=False)  # frame last drawn without its groups
    # told the frame index of each edit before it is made (playback learns the person's reactions from it)
    on_edit: Callable[[int], None] = field(default_factory=lambda: lambda index: None, init=False, repr=False)

    def __post_init__(self):
        self.lock = threading.RLock()

    @property
    def frame(self) -> Frame:
        return self.ws.dataset.frames[self.index]

    def __len__(self) -> int:
        return len(self.ws.dataset)

    # -- what is shown ----------------------------------------------------------------------------

    def shown(self, index: int | None = None, compute: bool | None = None) -> Groups | None:
        """What a frame shows: the playback's preview on the current frame while it plays, else the shown
        layer's groups (`compute` False: None where its model has not annotated the frame yet; None: False
        on a crowd too large to annotate inside a handler, Workspace.waits_for)."""
        if self.preview is not None and index in (None, self.index):
            return self.preview
        f = self.ws.dataset.frames[self.index if index is None else index]
        return self.ws.groups(self.layer, f, self.ws.waits_for(f) if compute is None else compute)

    def pending(self) -> bool:
        """The current frame is drawn without its shown layer's groups: a model is still annotating it."""
        return self.preview is None and self.ws.computing(self.layer, self.frame)

    def reference(self, index: int | None = None) -> Groups | None:
        return self.ws.store.reference(self.ws.dataset.frames[self.index if index is None else index])

    def disagrees(self, index: int) -> bool:
        """The shown layer differs from the labels on a frame, as far as it is known (views of every frame
        never wait for a model: app/page/viewer_page.py annotates in the background)."""
        shown, ref = self.shown(index, compute=False), self.reference(index)
        return shown is not None and ref is not None and not same_partition(shown, ref)

    def _version(self, layer: str) -> tuple:
        """What a layer's labels over all frames depend on: the corrections, and for a method layer its
        annotator and how many frames it has annotated so far (cached results stay valid until it moves)."""
        ws = self.ws
        source = ws.model if layer == SUGGESTED else layer  # the suggestion falls back on the model
        if source is None:  # the suggestion of a page without a model
            return (layer, ws.store.version, None, 0)
        return (layer, ws.store.version, id(ws.layers.get(source)), len(ws.cache.get(source, ())))

    def mistakes(self) -> list[int]:
        """Frames where the shown layer disagrees with the reference labels."""
        if self.layer == LABELS:
            return []
        key = self._version(self.layer)
        if self._mistakes is None or self._mistakes[0] != key:
            self._mistakes = (key, [k for k in range(len(self)) if self.disagrees(k)])
        return self._mistakes[1]

    def states(self) -> list[str]:
        """Per frame: 'disagrees' (the shown layer and the labels), else 'reviewed', 'carried' or
        'unreviewed'."""
        key = self.states_key()
        if self._states is None or self._states[0] != key:
            wrong, frames = set(self.unsettled() if self.ws.team else self.mistakes()), self.ws.dataset.frames
            out = []
            for k, f in enumerate(frames):
                entry = self.ws.store.entry(f.key)
                out.append("disagrees" if k in wrong else ("unreviewed" if entry is None else entry.state))
            self._states = (key, out)
        return self._states[1]

    def states_key(self) -> tuple:
        """What `states` (and `mistakes`) depend on."""
        return self._version(self.layer) + (self.ws.team_version(),)

    def reviewed(self, index: int | None = None) -> bool:
        return self.ws.store.is_reviewed(self.ws.dataset.frames[self.index if index is None else index].key)

    # -- navigation -------------------------------------------------------------------------------

    def go(self, index: int) -> None:
        with self.lock:
            index = int(np.clip(index, 0, max(len(self) - 1, 0)))
            if index != self.index:
                self.selected, self.pending_join, self.preview = [], False, None
            self.index = index

    def step(self, delta: int) -> None:
        self.go(self.index + delta)

    def seek_where(self, wanted: Callable[[int], bool], direction: int = 1) -> int | None:
        """The nearest frame after (or before) this one, wrapping around, for which `wanted` holds."""
        n = len(self)
        for step in range(1, n + 1):
            k = (self.index + direction * step) % n
            if wanted(k):
                self.go(k)
                return k
        return None

    def next_mistake(self, direction: int = 1) -> int | None:
        if self.layer == LABELS:
            return None
        return self.seek_where(self.disagrees, direction)

    def mistake_position(self, found: list[int] | None = None) -> tuple[int, int]:
        """(k, n): this frame is the k-th of n frames with a mistake (k = 0 when it has none), among
        `found` (default: the mistakes as they are now)."""
        found = self.mistakes() if found is None else found
        k = bisect.bisect_left(found, self.index)
        return (k + 1 if k < len(found) and found[k] == self.index else 0), len(found)

    def mine(self) -> list[int]:
        """The frames assigned to this page's annotator (none assigned: every frame)."""
        store = self.ws.store
        ranges = store.team.ranges().get(store.user)
        return [k for a, b in ranges for k in range(a, b + 1)] if ranges else list(range(len(self)))

    def mine_reviewed(self) -> int:
        return sum(self.reviewed(k) for k in self.mine())

    def next_unreviewed(self) -> int | None:
        """The next frame not reviewed, among those assigned to this annotator where there are any."""
        mine = set(self.mine())
        return self.seek_where(lambda k: k in mine and not self.reviewed(k))

    def uncertain_order(self) -> list[int]:
        """Unreviewed frames, the most uncertain first (ties: in time order); on a large input, among those
        whose uncertainty the background warm-up has worked out so far (never computed in a handler)."""
        ws, frames = self.ws, self.ws.dataset.frames
        compute = ws.inline or ws.uncertainty_ready
        known = [(u, k) for k in range(len(self)) if not self.reviewed(k)
                 and (u := ws.uncertainty(frames[k], compute)) is not None]
        return [k for _, k in sorted(known, key=lambda u: (-u[0][0], -u[0][1], u[1]))]

    def doubt(self) -> list[float] | None:
        """Per frame, how unsure the model is, in [0, 1]: the share of other clusterings of its affinities
        that disagree with its groups (equal frames shade equally; a model sure everywhere shades none);
        None until every frame's is known (Workspace.warm_uncertainty runs in the background)."""
        ws = self.ws
        if not ws.uncertainty_ready:
            return None
        key = self._version(ws.model)[2:] if ws.model else None
        if self._doubt is None or self._doubt[0] != key:
            values = [ws.uncertainty(f)[0] / len(ALTERNATIVES) for f in ws.dataset.frames]  # type: ignore[index]
            self._doubt = (key, values)
        return self._doubt[1]

    def next_uncertain(self) -> int | None:
        order = [k for k in self.uncertain_order() if k != self.index]
        if not order:
            return None
        self.go(order[0])
        return order[0]

    # -- selection --------------------------------------------------------------------------------

    def click(self, pid: str, shift: bool = False) -> str:
        """A click on a person: completes a pending join, else selects (shift: adds or removes)."""
        with self.lock:
            if pid not in self.frame.ids:
                return "not in this frame"
            if self.pending_join and self.selected and pid not in self.selected:
                self.join(pid)
                return "joined"
            if shift and pid in self.selected:
                self.selected = [p for p in self.selected if p != pid]
            elif shift:
                self.selected = self.selected + [pid]
            else:
                self.selected = [] if self.selected == [pid] else [pid]
            self.pending_join = False
            return "selected"

    def select(self, ids: Sequence[str]) -> None:
        with self.lock:
            self.selected = [p for p in self.frame.ids if p in set(ids)]
            self.pending_join = False

    def arm_join(self) -> bool:
        """The next person clicked is whose group the selection joins."""
        with self.lock:
            self.pending_join = bool(self.selected)
            return self.pending_join

    # -- actions: each one is one saved user action ------------------------------------------------

    def _edit(self, change: Callable[[Sequence[str], Groups], Groups], kind: str) -> bool:
        self.on_edit(self.index)
        with self.lock, self.ws.store.writing():  # the base as saved now, with any other writer's last action
            f = self.frame
            base = self.shown() or singletons(f.ids)  # an edit starts from what the person sees
            done = self.ws.act(self.index, change(f.ids, base), kind, shown=base, origin=self.origin)
            self.selected, self.pending_join = [], False
            return done

    def new_group(self) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: new_group(ids, g, people), "new group")

    def join(self, target: str) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: join_group(ids, g, people, target), "join")

    def alone(self) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: make_alone(ids, g, people), "alone")

    def fixes(self) -> list[Fix]:
        """With one person selected, the few most likely fixes of their group (the page's keys 1..3):
        ranked by the model's affinities and groups (where the model has annotated the frame) and the
        reviewed frames just before and after."""
        with self.lock:
            if len(self.selected) != 1:
                return []
            f, frames, store = self.frame, self.ws.dataset.frames, self.ws.store
            model = self.ws.model_annotation(f, compute=False)  # never computed under the page's lock
            neighbours = [store.correction(frames[k].key) for k in (self.index - 1, self.index + 1)
                          if 0 <= k < len(frames) and store.is_reviewed(frames[k].key)]
            return ranked_fixes(f.ids, self.shown(), self.selected[0],
                                model.affinities if model is not None else None,
                                model.groups if model is not None else None,
                                [g for g in neighbours if g is not None], f.positions)

    def apply_fix(self, number: int) -> bool:
        """Fix `number` (1: the most likely) of the selected person's group: one saved action."""
        offered = self.fixes()
        if not 1 <= number <= len(offered):
            return False
        members = offered[number - 1].members
        return self._edit(lambda ids, g: new_group(ids, g, members), "fix")

    def drag_join(self, person: str, onto: str) -> bool:
        """A person dragged onto another joins that one's group: one saved action."""
        with self.lock:
            if person == onto or {person, onto} - set(self.frame.ids):
                return False
            return self._edit(lambda ids, g: join_group(ids, g, [person], onto), "join")

    def saw(self, pending: bool = False) -> None:
        """The page drew the current frame: what it showed rests on the frame's labels as saved now
        (`pending`: drawn without its groups, which a model is still computing)."""
        self.seen[self.index] = self.ws.store.action_of(self.frame.key)
        self.drawn_pending = self.index if pending else None

    def _check_unchanged_since_seen(self) -> None:
        """Refuse to save what the page showed when someone else changed the frame's labels after it was
        drawn (their edit, arrived with the last poll, would be replaced unseen). Inside `writing`, so the
        labels are as saved now."""
        store, key = self.ws.store, self.frame.key
        drawn, now = self.seen.get(self.index), store.action_of(key)
        own = {a.number for a in store.undo_stacks.get(self.origin, [])}
        if drawn is not None and now != drawn and now not in own:
            e = store.entry(key)
            who = f"{e.by} (action {e.action})" if e is not None else "someone"
            raise UserError(f"frame {self.index + 1} was changed by {who} after this page showed it; nothing "
                            "changed: look at it again, then accept")

    def accept(self, drawn: Groups | None = None) -> bool:
        """What the frame shows becomes its reviewed labels (everyone alone where it shows no groups): never
        anything the person was not shown, nor over a change someone made after it was shown. `drawn`:
        what the page showed when the key was pressed (playback's paused frame, before the frames it
        passed were accepted), default what it shows now."""
        with self.lock, self.ws.store.writing():
            self._check_unchanged_since_seen()
            if self.drawn_pending == self.index or (drawn is None and self.pending()):
                raise UserError(f"the {self.layer} groups of frame {self.index + 1} ({self.frame.n} people) are still "
                                "being computed; nothing accepted: accept once they are drawn")
            shown = drawn or self.shown() or singletons(self.frame.ids)
            self.selected, self.pending_join = [], False
            return self.ws.act(self.index, shown, "accept", shown=shown, origin=self.origin)

    def range_suggestions(self, first: int, last: int) -> list[tuple[int, Groups]]:
        """Each frame of first..last with what playback would show on it: the first frame's suggestion,
        and each next one's as if the frames before it had been accepted."""
        frames, s = self.ws.dataset.frames, self.ws.suggester
        groups = self.ws.suggestion(frames[first]) or singletons(frames[first].ids)
        out = [(first, groups)]
        for k in range(first + 1, last + 1):
            groups = s.follow(frames[k - 1], groups, frames[k])
            out.append((k, groups))
        return out

    def accept_range(self, first: int, last: int) -> bool:
        """Accept every frame of first..last not yet reviewed as playback would show it: one action."""
        first, last = sorted((first, last))
        todo = [(k, g) for k, g in self.range_suggestions(first, last)
                if not self.ws.store.is_reviewed(self.ws.dataset.frames[k].key)]
        return self.ws.act_span(todo, "accept range", [g for _, g in todo], self.origin)

    def give_range(self, first: int, last: int) -> bool:
        """Give every frame of first..last the current frame's groups (people absent there dropped, others
        alone): one action."""
        first, last = sorted((first, last))
        here = self.shown() or singletons(self.frame.ids)
        frames = self.ws.dataset.frames
        items = [(k, carried(here, frames[k])) for k in range(first, last + 1)]
        before = [self.ws.suggestion(frames[k]) for k, _ in items]
        return self.ws.act_span(items, "this frame's groups over a range", before, self.origin)

    def take_model(self) -> bool:
        """The model's groups become the frame's reviewed labels (its edges show them beside the
        suggestion's colours): one key where they need fewer edits than what is shown."""
        self.on_edit(self.index)
        with self.lock, self.ws.store.writing():
            self._check_unchanged_since_seen()
            f, model = self.frame, self.ws.model
            if model is not None and self.ws.computing(model, f):
                raise UserError(f"the {model} groups of frame {self.index + 1} ({f.n} people) are still being "
                                "computed; nothing changed: take them once they are drawn")
            a = self.ws.model_annotation(f)
            if a is None:
                return False
            shown = self.shown()
            self.selected, self.pending_join = [], False
            return self.ws.act(self.index, a.groups, "take the model's groups", shown=shown, origin=self.origin)

    # -- adjudication: a consensus from the annotators' labels ----------------------------------------

    def unsettled(self) -> list[int]:
        """Frames where the annotators differ and the consensus has no reviewed label yet."""
        frames = self.ws.dataset.frames
        return [k for k, f in enumerate(frames)
                if not self.ws.store.is_reviewed(f.key) and self.ws.annotators_differ(f)]

    def next_disagreement(self, direction: int = 1) -> int | None:
        """The nearest frame where the annotators differ and the consensus is not settled yet."""
        frames = self.ws.dataset.frames
        return self.seek_where(lambda k: not self.ws.store.is_reviewed(frames[k].key)
                               and self.ws.annotators_differ(frames[k]), direction)

    def adopt(self, layer: str, first: int | None = None, last: int | None = None) -> bool:
        """An annotator's labels become the consensus of this frame (or of first..last, where they reviewed
        them): one action."""
        first, last = sorted((self.index if first is None else first, self.index if last is None else last))
        frames = self.ws.dataset.frames
        items = [(k, a.groups) for k in range(first, last + 1) if (a := self.ws.annotation(layer, frames[k]))]
        return self.ws.act_span(items, f"adopt {layer}", [self.ws.suggestion(frames[k]) for k, _ in items],
                                self.origin)

    def adopt_agreed(self) -> bool:
        """Every frame not yet in the consensus whose annotators (one or more) all gave the same labels
        takes them: one action."""
        frames, out = self.ws.dataset.frames, []
        for k, f in enumerate(frames):
            given = set(self.ws.team_labels(f).values())
            if len(given) == 1 and not self.ws.store.is_reviewed(f.key):
                out.append((k, given.pop()))
        shown = [self.ws.suggestion(frames[k]) for k, _ in out]
        return self.ws.act_span(out, "adopt where the annotators agree", shown, self.origin)

    def undo(self) -> str | None:
        key = self.ws.replay(undo=True, origin=self.origin)
        if key is not None:
            self.go(self.ws.dataset.index_of(key))
        return key

    def redo(self) -> str | None:
        key = self.ws.replay(undo=False, origin=self.origin)
        if key is not None:
            self.go(self.ws.dataset.index_of(key))
        return key
