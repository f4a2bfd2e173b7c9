"""The viewer page: a dataset frame by frame, with suggestions, review, relabelling, retraining, export.

The state and actions live in app/session.py and what is reported in app/review.py (no viser in
either); this module keeps what every tab of a server shares (ViewerApp) and builds each tab
(ViewerTab): the frame above the panel, one panel class per panel tab (app/*_panel.py), the keys, and
the drawing. Every tab has its own frame, selection and layers; the corrections, the suggestions and the
retraining are shared, and every tab sees a change at once.
"""

from __future__ import annotations

import functools
import sys
import threading
import time
import traceback

import numpy as np
import viser

from annotators.base import Annotator
from annotators.cache import AnnotationCache
from annotators.human.online import EVERY, Calibrated, OnlineLearner
from annotators.human.store import CorrectionStore
from annotators.names import MODEL
from dante.frames import Dataset

from .compare_panel import ComparePanel
from .deferred import Deferred
from .export_panel import ExportPanel
from .guard import tab_key
from .overlays import PanelTimeline, timeline_ticks
from .page import App, Tab
from .palette import legend_rows
from .relabel_panel import RelabelPanel
from .retrain_panel import RetrainPanel
from .retrainer import Retrainer
from .review import LayerScores, must_move, where_each_belongs, wrong_group
from .review_panel import PlaybackControls, ReviewPanel
from .scene import legend_html
from .session import LABELS, SUGGESTED, Session, Workspace
from .team_panel import TeamPanel

DEFAULT_LAYER = SUGGESTED
POLL_SECONDS = 0.5  # how often the project is read for other viewers' actions
PAUSE_SECONDS = 8.0  # without an action for this long, the person has paused: the model may learn


class ViewerApp(App):
    store: CorrectionStore  # always: the labels this page saves
    def __init__(self, server: viser.ViserServer, dataset: Dataset, layers: dict[str, Annotator],
                 store: CorrectionStore, title: str = "dante-viewer", robots=(), recorded_timing: bool = False):
        from annotators.baselines import too_large

        self.dataset, self.store = dataset, store
        self.layer_notes = list(too_large(dataset).values())  # layers left out, and why
        self.ws = Workspace(dataset, layers, store, disk=AnnotationCache())
        self.recorded_timing = recorded_timing
        self.warmed: set[str] = set()  # layers annotated on every frame
        # scored on what is known (the warm-up annotates every frame), never computing a model for it
        self.scores = LayerScores(dataset, store.reference, lambda layer, f: self.ws.groups(layer, f, compute=False),
                                  lambda: store.version, self.trained_on)
        self._scored: dict[str, Deferred] = {}  # layer -> its (scores text, F1 curve), computed off the page
        super().__init__(server, self.ws.layers, title, robots)
        self.learner: OnlineLearner | None = None
        self.learning = threading.Lock()  # one fit at a time
        self.last_action = time.monotonic()
        if MODEL in self.ws.layers:
            self._learn_on(self.ws.layers[MODEL])
        self.retrainer = Retrainer(self) if MODEL in self.ws.layers else None
        guard = getattr(server, "dante_guard", None)  # app/viewer.py's bind: the page's reports come through it
        if guard is not None:
            guard.on_report = self.hear_page
        self.ws.listeners.append(lambda keys: self.each_tab(lambda tab: tab.on_data_changed(keys)))
        self.ws.listeners.append(lambda keys: self.on_action() if keys else None)  # not a redraw alone
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()
        threading.Thread(target=self._watch_pauses, daemon=True, name="pauses").start()
        threading.Thread(target=self._watch_project, daemon=True, name="project").start()

    def data_extent(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.concatenate([f.positions for f in self.dataset.frames if f.n] or [np.zeros((1, 2))])
        return np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)

    def extent(self, tab: Tab | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The box the camera frames: the people's, and the side-by-side views' (with their titles above)
        where they show."""
        lo, hi = self.data_extent()
        if isinstance(tab, ViewerTab) and tab.compare.on:
            shifts = np.array(tab.compare.offsets)
            lo, hi = lo + np.minimum(shifts.min(axis=0), 0), hi + np.maximum(shifts.max(axis=0), 0) + [0.0, 0.6]
        return lo, hi

    def make_tab(self, client: viser.ClientHandle) -> Tab:
        return ViewerTab(self, client)

    def hear_page(self, tab_key: str, kind: str, frame: int, at: float) -> None:
        """A page reports it drew frame `frame` (1-based, as it shows it), or saw a stop pressed, at its own
        time `at` (ms): the tab whose key it is takes it for accept and play."""
        origin = f"tab {tab_key}"
        for tab in list(self.tabs.values()):
            if isinstance(tab, ViewerTab) and tab.session.origin == origin:
                tab.review.play.page.report(kind, frame - 1, at)

    # -- learning while the person annotates (annotators/human/online.py) ---------------------------

    def _learn_on(self, model: Annotator) -> None:
        """Recalibrate this network from the reviews from now on (a new version starts afresh)."""
        self.learner = OnlineLearner(self.dataset, self.store, model, lambda f: self.ws.annotation_by(model, f))

    def on_action(self) -> None:
        self.last_action = time.monotonic()
        self.learn()

    def _watch_project(self) -> None:
        """Other viewers' actions on the project reach every tab within POLL_SECONDS."""
        while True:
            time.sleep(POLL_SECONDS)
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
                fit = learner.fit()
                if fit is not None and fit.adopted and learner is self.learner:
                    self.replace_layer(MODEL, learner.annotator())
            except Exception:
                traceback.print_exc(file=sys.stderr)
            finally:
                self.learning.release()
                self.each_tab(lambda tab: tab.draw_panel())

        threading.Thread(target=work, daemon=True, name="learning").start()

    def learning_status(self) -> str:
        learner = self.learner
        if learner is None or not learner.history:
            return (f"The model learns from your reviews after every {EVERY} of them (or when you pause), and "
                    "keeps what it learns only where it needs no more edits on reviewed frames it did not learn from.")
        kept = sum(f.adopted for f in learner.history)
        last = learner.history[-1]
        verdict = (f"{'kept' if last.adopted else 'refused'} (edits on held-out reviewed frames "
                   f"{last.edits_before[1]} → {last.edits_after[1]})")
        return f"The model learnt from your reviews {len(learner.history)} time(s), {kept} kept; the last {verdict}."

    def replace_layer(self, name: str, annotator: Annotator) -> None:
        """Swap the annotator behind a layer (a new model version), then annotate every frame again."""
        if name == MODEL and not isinstance(annotator, Calibrated):
            self._learn_on(annotator)
        self.scores.forget(name)
        self._scored.pop(name, None)
        self.warmed.discard(name)
        self.ws.replace_layer(name, annotator)
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    def _warm_up(self) -> None:
        """Annotate every frame with every layer in the background (read back from the disk cache where
        it can be), then show dataset scores; the model layer first."""
        done = threading.Event()

        def tick():  # the count of frames annotated so far, once a second
            while not done.wait(1.0):
                self.each_tab(lambda tab: tab.draw_scores())

        threading.Thread(target=tick, daemon=True, name="warm-up progress").start()
        try:
            names = sorted(self.ws.layers, key=lambda name: name != self.ws.model)
            for name in names:
                self.ws.warm(name)
                self.warmed.add(name)
                self.each_tab(lambda tab: tab.draw_panel())
                if name == self.ws.model:
                    self.ws.warm_uncertainty()
        except Exception:
            traceback.print_exc(file=sys.stderr)
        finally:
            done.set()

    def trained_on(self, layer: str, frame) -> bool:
        return layer in self.ws.layers and self.ws.layers[layer].trained_on(frame)

    def ready(self, layer: str) -> bool:
        """True once a layer is known on every frame (the labels and suggestions always are)."""
        return layer not in self.ws.layers or layer in self.warmed

    def _scores_of(self, layer: str) -> tuple[str, np.ndarray] | None:
        """(the layer's scores over every labelled frame, its T=1 F1 per frame) as of the last change
        they are known for; computed in the background on a long recording."""
        scored = self._scored.get(layer)
        if scored is None:
            scored = self._scored[layer] = Deferred(
                lambda _key: (self.scores.text(layer), self.scores.curve(layer)),
                inline=self.ws.inline, name=f"scores of {layer}",
                on_ready=lambda: self.each_tab(lambda tab: tab.draw_scores()))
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


class ViewerTab(Tab):
    app: ViewerApp
    def __init__(self, app: ViewerApp, client: viser.ClientHandle):
        key = tab_key(app.server, client.client_id)  # the same after a reload: undo follows the tab
        self.session = Session(app.ws, layer=DEFAULT_LAYER, origin=f"tab {key or client.client_id}")
        # the timeline's states and the mistakes, off the page on a long recording
        self.summary: Deferred[tuple[list[str], list[int]]] = Deferred(
            lambda _key: (self.session.states(), self.session.mistakes()),
            inline=app.ws.inline, on_ready=lambda: self.draw_panel(), name="timeline")
        self.where = ""  # the fewest-edits plan on the shown frame: where each person who must move belongs
        super().__init__(app, client)
        self._build_gui()
        self.show(0)

    @property
    def ws(self) -> Workspace:
        return self.app.ws

    # -- controls ---------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui, n = self.gui, len(self.app.dataset)
        self.gui_frame_info = gui.add_html("")
        self.gui_legend = gui.add_html("")
        self.gui_frame = gui.add_slider("Frame", 1, max(n, 1), 1, 1, disabled=n < 2,
                                        marks=tuple((t, str(t)) for t in timeline_ticks(n)) or None,
                                        hint="the timeline: grey not reviewed (darker where the model is less "
                                             "sure), light green carried, dark green reviewed, orange the shown "
                                             "layer disagrees; a click goes to that frame")
        self.timeline = PanelTimeline(gui, self.gui_frame)

        @self.gui_frame.on_update
        def _(_):
            self.show(int(self.gui_frame.value) - 1, from_slider=True)

        tabs = gui.add_tab_group()
        with tabs.add_tab("Review", viser.Icon.CHECKLIST):
            self.review = ReviewPanel(self)
        with tabs.add_tab("Relabel", viser.Icon.PENCIL):
            self.relabel = RelabelPanel(self)
        with tabs.add_tab("Layers", viser.Icon.STACK):
            first = self.app.dataset.frames[0] if n else None
            self.build_layers_gui(self.ws.layer_names(), DEFAULT_LAYER, show_ids=first.n <= 60 if first else True,
                                  has_body=len(self.app.dataset.angle_names) > 1)
            self.playback = PlaybackControls(self)
        with tabs.add_tab("Compare", viser.Icon.LAYOUT_COLUMNS):
            self.compare = ComparePanel(self)
        self.retrain_panel = None
        if self.app.retrainer is not None:
            with tabs.add_tab("Retrain", viser.Icon.REFRESH):
                self.retrain_panel = RetrainPanel(self, self.app.retrainer)
        with tabs.add_tab("Export", viser.Icon.DOWNLOAD):
            self.export = ExportPanel(self)
        with tabs.add_tab("Team", viser.Icon.USERS):
            self.team = TeamPanel(self)
        self._bind_keys()

    def _bind_keys(self) -> None:
        review, relabel, s = self.review, self.relabel, self.session
        for label, hotkey, modifier, handler in (
                ("Previous frame", "B", None, lambda: self.step(-1)), ("Next frame", "N", None, lambda: self.step(1)),
                ("Accept suggestion", "enter", None, review.accept),
                ("Accept and play / stop", "P", None, review.play.toggle),
                ("Take the model's groups", "D", None, review.take_model),
                ("Range starts here", "I", None, lambda: review.play.mark(first=True)),
                ("Range ends here", "O", None, lambda: review.play.mark(first=False)),
                ("New group", "G", None, lambda: relabel.edit(s.new_group)),
                ("Join the group of the next click", "J", None, relabel.arm_join),
                ("Make alone", "X", None, lambda: relabel.edit(s.alone)),
                ("Stop playback, clear selection", "escape", None, self.escape),
                ("Undo", "Z", None, lambda: relabel.history(undo=True)),
                ("Redo", "Y", None, lambda: relabel.history(undo=False)),
                ("Undo (Ctrl+Z)", "Z", "cmd/ctrl", lambda: relabel.history(undo=True)),
                ("Redo (Ctrl+Y)", "Y", "cmd/ctrl", lambda: relabel.history(undo=False)),
                ("Redo (Ctrl+Shift+Z)", "Z", "cmd/ctrl+shift", lambda: relabel.history(undo=False)),
                ("Next mistake", "M", None, lambda: review.mistake(1)),
                ("Previous mistake", "M", "shift", lambda: review.mistake(-1)),
                ("Next unreviewed", "R", None, review.next_unreviewed),
                ("Next uncertain", "U", None, review.next_uncertain),
                ("Play / pause", "space", None, self.playback.toggle),
                ("Reset view", "home", None, lambda: self.set_view(self.view_mode)),
                *self._team_keys()):
            command = self.gui.add_command(label, hotkey=hotkey, modifier=modifier)
            command.on_trigger(self.guarded(lambda e, handler=handler: handler()))

    def _team_keys(self) -> list[tuple]:
        """K next disagreement, 1-9 adopt an annotator's labels, A adopt wherever they agree (adjudication)."""
        if not self.ws.team:
            return []
        team = self.team
        keys = [("Next disagreement", "K", None, lambda: team.disagreement(1)),
                ("Previous disagreement", "K", "shift", lambda: team.disagreement(-1)),
                ("Adopt wherever the annotators agree", "A", None, team.adopt_agreed)]
        for k, name in enumerate(self.ws.team[:9], 1):
            keys.append((f"Adopt {name}'s labels", str(k), None, functools.partial(team.adopt_by_number, k)))
        return keys

    # -- navigation -------------------------------------------------------------------------------

    def show(self, index: int, from_slider: bool = False) -> None:
        with self.lock:
            self.session.go(index)
            if not from_slider and int(self.gui_frame.value) != self.session.index + 1:
                self.gui_frame.value = self.session.index + 1  # type: ignore[misc]  # runs show() again (on_update)
                return
            self.draw()

    def go(self, index: int) -> None:
        """The person moves to a frame (stopping accept-and-play first)."""
        self.review.play.halt()
        self.show(index)

    def step(self, delta: int) -> None:
        self.go(self.session.index + delta)

    def escape(self) -> None:
        if self.review.play.player.playing or self.review.play.player.paused:
            self.review.play.halt()
        else:
            self.review.play.range = None
            self.relabel.select([])

    def seek(self, move, nothing: str) -> None:
        """Go where `move()` went (None: nowhere, and the tab says `nothing`)."""
        self.review.play.halt()
        if move() is None:
            self.notify("Nothing to go to", nothing)
            return
        self.show(self.session.index)

    def on_person_click(self, index: int, modifier: str | None) -> None:
        self.relabel.on_person_click(index, modifier)

    def on_floor_click(self) -> None:
        """A click on empty floor clears the selection (as Esc does), in video annotation tools' habit."""
        if self.session.selected or self.session.pending_join:
            self.relabel.select([])

    def on_data_changed(self, _keys: set[str]) -> None:
        """Another tab, or this one, changed labels: redraw."""
        self.draw()

    def on_layer(self) -> None:
        self.session.layer = self.gui_layer.value
        self.draw()

    # -- drawing ----------------------------------------------------------------------------------

    def edge_annotation(self, frame):
        source = self.gui_edges.value
        return self.ws.annotation(source, frame) if source in self.ws.layers else None

    def draw(self) -> None:
        with self.lock:
            s, f = self.session, self.session.frame
            s.saw()  # before what is shown is read: a change saved after it counts as unseen
            shown, reference = s.shown(), s.reference()
            movers = set() if s.layer == LABELS else must_move(f.ids, shown, reference)
            self.where = where_each_belongs(f.ids, movers, reference)
            wrong = set() if s.layer == LABELS else wrong_group(f.ids, shown, reference)
            edges = self.edge_annotation(f)
            self.draw_frame(f, shown, self.marks(f, wrong), edges, s.selected, palette=self.ws.colours(s.index, shown))
            if self.compare.on:
                self.compare.draw(f, reference, edges)
            self.draw_panel()

    def draw_scores(self) -> None:
        with self.lock:
            self.review.draw_scores()

    @staticmethod
    def marks(frame, people: set[str]) -> np.ndarray:
        """(N,) True for each of `people` (those whose group is wrong: they are ringed)."""
        return np.array([p in people for p in frame.ids], bool).reshape(frame.n)

    def draw_panel(self) -> None:
        """Everything of the panel that follows the frame and the labels (the background warm-up calls it too,
        so it holds the tab's lock: a drawing begun before an action never lands after it)."""
        with self.lock:
            s, f = self.session, self.session.frame
            n = len(self.app.dataset)
            entry = self.app.store.entry(f.key)
            state = "reviewed" if s.reviewed() else ("carried forward" if entry is not None else "not reviewed")
            known = self.summary.get(s.states_key())
            if known is None:
                mistake = "counting mistakes…"
            else:
                k, total = s.mistake_position(known[1])
                mistake = f"mistake {k} of {total}" if k else f"{total} mistake frame(s)"
            since = f.time - self.app.dataset.frames[0].time
            self.gui_frame_info.content = (f'<div class="dante-frame-info"><b>Frame {s.index + 1} / {n}</b> · '
                                           f"t = {since:.1f} s · {f.n} people · {state} · {mistake}</div>")
            shown = s.shown()
            rows = legend_rows(shown, self.ws.colours(s.index, shown), f.angles.shape[1] > 1,
                               self.ws.group_ids(s.index, shown))
            self.gui_legend.content = legend_html(rows)
            self.review.draw()
            self.relabel.draw()
            self.team.draw()
            if known is not None:
                self.timeline.draw(known[0], s.doubt(), self.review.play.range)
            if self.retrain_panel is not None:
                self.retrain_panel.draw()
