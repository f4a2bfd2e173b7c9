"""The viewer page: a dataset frame by frame, with suggestions, review, relabelling, retraining, export.

The state and actions live in app/logic/workspace.py and app/logic/session.py, and what is reported in
app/logic/review.py (no viser in them); this module keeps what every tab of a server shares (ViewerApp)
and builds each tab (ViewerTab): the frame above the panel, one panel class per panel tab
(app/page/*_panel.py), the keys, and the drawing. Every tab has its own frame, selection and layers; the
corrections, the suggestions and the retraining are shared, and every tab sees a change at once.
"""

from __future__ import annotations

import functools
import threading

import numpy as np
import viser
from viser._messages import GuiSliderMark

from annotators.base import Annotator
from annotators.human.labels import ProjectLabels
from app.logic.deferred import Deferred, Worker
from app.logic.page_work import PageWork
from app.logic.palette import BODY_RADIUS, legend_rows
from app.logic.review import must_move, where_each_belongs, wrong_group
from app.logic.session import Session
from app.logic.text import plain
from app.logic.timeline import Span
from app.logic.workspace import LABELS, SUGGESTED, Workspace
from app.page.base import App, Tab
from app.page.compare_panel import ComparePanel
from app.page.export_panel import ExportPanel
from app.page.guard import TIMELINE_REPORTS, tab_key
from app.page.overlays import PanelTimeline
from app.page.relabel_panel import RelabelPanel
from app.page.retrain_panel import RetrainPanel
from app.page.review_panel import PlaybackControls, ReviewPanel
from app.page.scene import SceneView, fixes_html, legend_html
from app.page.team_panel import TeamPanel
from dante.errors import UserError
from dante.frames import Dataset

DEFAULT_LAYER = SUGGESTED
DROP_REACH = 3 * BODY_RADIUS  # metres: a person let go of this near another one's centre joins their group
REDRAWS = {"panel": "draw_panel", "scores": "draw_scores"}  # what PageWork's redraw names, per tab


class ViewerApp(App):
    store: ProjectLabels  # always: the labels this page saves
    def __init__(self, server: viser.ViserServer, dataset: Dataset, layers: dict[str, Annotator],
                 store: ProjectLabels, title: str = "dante-viewer", robots=(), recorded_timing: bool = False,
                 transition=None):
        """`transition`: the transition model the suggestions and accept and play may use
        (annotators/transition_suggestions.py)."""
        from annotators.baselines import too_large

        self.dataset, self.store = dataset, store
        self._extent: tuple[np.ndarray, np.ndarray] | None = None
        self.layer_notes = list(too_large(dataset).values())  # layers left out, and why
        self.work = PageWork(dataset, layers, store, self.redraw, transition)
        self.ws = self.work.ws
        self.recorded_timing = recorded_timing
        super().__init__(server, self.ws.layers, title, robots)
        guard = getattr(server, "dante_guard", None)  # app/cli/viewer.py's bind: the page's reports come through it
        if guard is not None:
            guard.on_report = self.hear_page
        self.ws.listeners.append(lambda keys: self.each_tab(lambda tab: tab.on_data_changed(keys)))
        self.work.start()

    def redraw(self, what: str) -> None:
        """Every tab redraws what the background work changed (PageWork's "panel", "scores", "retrain")."""
        if what == "retrain":
            self.each_tab(lambda tab: tab.retrain_panel.draw())
        else:
            self.each_tab(lambda tab: getattr(tab, REDRAWS[what])())

    def data_extent(self) -> tuple[np.ndarray, np.ndarray]:
        """The box of the people's positions (1st to 99th percentile), worked out once per page."""
        if self._extent is None:
            pts = np.concatenate([f.positions for f in self.dataset.frames if f.n] or [np.zeros((1, 2))])
            self._extent = np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)
        return self._extent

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
        if kind == "drawn":
            self.ws.page_drew.set()
        origin = f"tab {tab_key}"
        for tab in list(self.tabs.values()):
            if isinstance(tab, ViewerTab) and tab.session.origin == origin:
                if kind in TIMELINE_REPORTS:  # off the server's loop: the tab redraws its panel
                    threading.Thread(target=tab.guarded(tab.on_timeline), args=(kind, frame, at), daemon=True,
                                     name="timeline").start()
                else:
                    tab.play.page.report(kind, frame - 1, at)


class ViewerTab(Tab):
    app: ViewerApp
    def __init__(self, app: ViewerApp, client: viser.ClientHandle):
        key = tab_key(app.server, client.client_id)  # the same after a reload: undo follows the tab
        self.session = Session(app.ws, layer=DEFAULT_LAYER, origin=f"tab {key or client.client_id}")
        # the timeline's states and the mistakes, off the page on a long recording
        self.summary: Deferred[tuple[list[str], list[int]]] = Deferred(
            lambda _key: (self.session.states(), self.session.mistakes()),
            inline=app.ws.inline, on_ready=lambda: self.draw_panel(), name="timeline", first_draw=app.ws.page_drew)
        self.where = ""  # the fewest-edits plan on the shown frame: where each person who must move belongs
        self._annotator: Worker[int] = Worker(self._annotate_shown, "frame")  # crowds too large for a handler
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
        self.span = Span(n)  # the frames the timeline shows (zoomed by the wheel over it)
        self.gui_frame = gui.add_slider("Frame", 1, max(n, 1), 1, 1, disabled=n < 2,
                                        marks=tuple((t, str(t)) for t in self.span.ticks()) or None,
                                        hint="the timeline: grey not reviewed (darker where the model is less "
                                             "sure), light green carried, dark green reviewed, vermillion the shown "
                                             "layer disagrees; a click goes to that frame; the wheel zooms, "
                                             "shift+wheel pans, shift+drag zooms to a span, a double click "
                                             "shows every frame")
        self.timeline = PanelTimeline(gui, self.gui_frame)

        @self.gui_frame.on_update
        def _(_):
            self.show(int(self.gui_frame.value) - 1, from_slider=True)

        tabs = gui.add_tab_group()
        with tabs.add_tab("Review", viser.Icon.CHECKLIST):
            self.review = ReviewPanel(self)
            self.play = self.review.play  # accept and play: the tab's keys and every panel's actions use it
        with tabs.add_tab("Relabel", viser.Icon.PENCIL):
            self.relabel = RelabelPanel(self)
        with tabs.add_tab("Layers", viser.Icon.STACK):
            first = self.app.dataset.frames[0] if n else None
            self.build_layers_gui(self.ws.layer_names(), DEFAULT_LAYER, show_ids=first.n <= 60 if first else True,
                                  has_body=self.app.dataset.has_body)
            self.playback = PlaybackControls(self)
        with tabs.add_tab("Compare", viser.Icon.LAYOUT_COLUMNS):
            self.compare = ComparePanel(self)
        self.retrain_panel = None
        if self.app.work.retrainer is not None:
            with tabs.add_tab("Retrain", viser.Icon.REFRESH):
                self.retrain_panel = RetrainPanel(self, self.app.work.retrainer)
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
                ("Accept and play / stop", "P", None, lambda: self.play.toggle(key=True)),
                ("Take the model's groups", "D", None, review.take_model),
                ("Range starts here", "I", None, lambda: self.play.mark(first=True)),
                ("Range ends here", "O", None, lambda: self.play.mark(first=False)),
                ("New group", "G", None, lambda: relabel.edit(s.new_group)),
                ("Join the group of the next click", "J", None, relabel.arm_join),
                ("Make alone", "X", None, lambda: relabel.edit(s.alone)),
                ("Stop playback, clear selection", "escape", None, self.escape),
                ("Undo", "Z", None, lambda: self.history(undo=True)),
                ("Redo", "Y", None, lambda: self.history(undo=False)),
                ("Undo (Ctrl+Z)", "Z", "cmd/ctrl", lambda: self.history(undo=True)),
                ("Redo (Ctrl+Y)", "Y", "cmd/ctrl", lambda: self.history(undo=False)),
                ("Redo (Ctrl+Shift+Z)", "Z", "cmd/ctrl+shift", lambda: self.history(undo=False)),
                ("Next mistake", "M", None, lambda: review.mistake(1)),
                ("Previous mistake", "M", "shift", lambda: review.mistake(-1)),
                ("Next unreviewed", "R", None, self.next_unreviewed),
                ("Next uncertain", "U", None, review.next_uncertain),
                ("Play / pause", "space", None, self.playback.toggle),
                ("Reset view", "home", None, lambda: self.set_view(self.view_mode)),
                *self._digit_keys(), *self._team_keys()):
            command = self.gui.add_command(label, hotkey=hotkey, modifier=modifier)
            command.on_trigger(self.guarded(lambda e, handler=handler: handler()))

    def _digit_keys(self) -> list[tuple]:
        """1..9: the selected person's fix of that number where one is offered, else (adjudicating) adopt
        that annotator's labels."""
        most = max(len(self.ws.team[:9]), self.relabel.offered_most)
        return [(f"Fix {k} of the selected person, or adopt annotator {k}'s labels" if self.ws.team else
                 f"Fix {k} of the selected person", str(k), None, functools.partial(self.digit, k))
                for k in range(1, most + 1)]

    def digit(self, k: int) -> None:
        if self.session.selected and k <= len(self.relabel.offered):
            self.relabel.fix(k)
        elif self.ws.team and k <= len(self.ws.team[:9]):
            self.team.adopt_by_number(k)

    def _team_keys(self) -> list[tuple]:
        """K next disagreement, A adopt wherever they agree (adjudication; 1-9 adopt one annotator's labels:
        `digit`)."""
        if not self.ws.team:
            return []
        team = self.team
        return [("Next disagreement", "K", None, lambda: team.disagreement(1)),
                ("Previous disagreement", "K", "shift", lambda: team.disagreement(-1)),
                ("Adopt wherever the annotators agree", "A", None, team.adopt_agreed)]

    # -- actions: every saving action of every panel goes through here ------------------------------

    def act(self, action) -> None:
        """Run one saving action (after what accept-and-play passed is settled); a failed save says why and
        leaves everything as it was."""
        self.play.settle()
        notice = self.app.store.notice
        try:
            action()
        except (OSError, UserError) as e:  # the store left everything as it was on disk
            self.not_saved(e)
        self.tell_if_rescued(notice)
        self.draw()  # this tab at once (the others redraw on the change; this one may not be listed yet)

    def history(self, undo: bool) -> None:
        if undo and self.play.discard():  # the press takes back what playback would accept
            return
        self.play.halt()
        notice = self.app.store.notice
        try:
            key = self.session.undo() if undo else self.session.redo()
        except (OSError, UserError) as e:
            self.not_saved(e)
            return
        self.tell_if_rescued(notice)
        if key is None:
            self.notify("Nothing to do", f"There is no action to {'undo' if undo else 'redo'}.")
            return
        self.show(self.session.index)

    def tell_if_rescued(self, notice_before: str) -> None:
        """The project changed under this viewer during the action: say where its actions go now (the
        panel's saved line keeps saying it)."""
        if self.app.store.notice != notice_before:
            self.notify("The project changed under this viewer", self.app.store.notice, "red", stays=True)

    def not_saved(self, e: Exception) -> None:
        self.notify("Not saved", str(e) if "nothing changed" in str(e) else f"{e} — nothing changed.", "red")

    def next_unreviewed(self) -> None:
        self.seek(self.session.next_unreviewed, "Every frame is reviewed.")

    # -- navigation -------------------------------------------------------------------------------

    def show(self, index: int, from_slider: bool = False) -> None:
        with self.lock:
            self.session.go(index)
            if self.span.follow(self.session.index):  # stepped or played past an end of the zoomed span
                self.draw_span()
            if not from_slider and int(self.gui_frame.value) != self.session.index + 1:
                self.gui_frame.value = self.session.index + 1  # type: ignore[misc]  # runs show() again (on_update)
                return
            self.draw()

    def go(self, index: int) -> None:
        """The person moves to a frame (stopping accept-and-play first)."""
        self.play.halt()
        self.show(index)

    def step(self, delta: int) -> None:
        self.go(self.session.index + delta)

    def escape(self) -> None:
        if self.play.player.playing or self.play.player.paused:
            self.play.halt()
        else:
            self.play.range = None
            self.relabel.select([])

    def seek(self, move, nothing: str) -> None:
        """Go where `move()` went (None: nowhere, and the tab says `nothing`)."""
        self.play.halt()
        if move() is None:
            self.notify("Nothing to go to", nothing)
            return
        self.show(self.session.index)

    def on_timeline(self, kind: str, frame: int, at: float) -> None:
        """The page's wheel, shift+drag or double click over the timeline (PAGE_SCRIPT): "zoom" about frame
        `frame` (1-based) in where `at` > 0, out where < 0 (|at|: the track's pixels), "pan" by `frame`
        frames, "span" frames `frame`..`at`, "whole" every frame."""
        span = self.span
        with self.lock:
            if kind == "zoom":
                changed = span.zoom(frame - 1, at > 0, abs(at))
            elif kind == "pan":
                changed = span.pan(frame)
            elif kind == "span":
                a, b = sorted((frame - 1, int(at) - 1))
                changed = span.show(a, b)
            else:
                changed = span.show(0, span.n - 1)
            if changed:
                self.draw_span()
                self.draw_panel()

    def draw_span(self) -> None:
        """The slider's ends and marks for the span shown (the painted states follow in draw_panel)."""
        span = self.span
        with self.client.atomic():
            self.gui_frame.min, self.gui_frame.max = span.first + 1, max(span.last + 1, span.first + 2)
            # viser 1.1.1 keeps the marks as a private prop of GuiSliderMark (add_slider builds them the same way)
            self.gui_frame._marks = tuple(GuiSliderMark(value=float(t), label=str(t)) for t in span.ticks()) or None

    def on_person_click(self, index: int, modifier: str | None) -> None:
        self.relabel.on_person_click(index, modifier)

    takes_drops = True

    def on_person_drop(self, index: int, where: tuple[float, float]) -> None:
        """A person dragged onto another joins that one's group; let go elsewhere, nothing changes."""
        f = self.session.frame
        if not 0 <= index < f.n:
            return
        distance = np.linalg.norm(f.positions - np.asarray(where), axis=1)
        distance[index] = np.inf
        onto = int(np.argmin(distance)) if f.n > 1 else None
        if onto is None or distance[onto] > DROP_REACH:
            self.notify("Nothing changed", f"Let go of {f.ids[index]} on another person to join their group.")
            return
        self.act(lambda: self.session.drag_join(f.ids[index], f.ids[onto]))

    def side_views(self) -> list[SceneView]:
        compare = getattr(self, "compare", None)  # made after the main view
        return compare.views if compare is not None and compare.on else []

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
        return self.ws.edge_annotation(source, frame, self.ws.waits_for(frame)) if source in self.ws.layers else None

    def drawn_layers(self) -> list[str]:
        """The layers whose groups or affinities the shown frame is drawn with."""
        compared = [self.compare.gui_compare_a.value, self.compare.gui_compare_b.value] if self.compare.on else []
        return [self.session.layer, self.gui_edges.value, *compared]

    def annotate_later(self, f) -> None:
        """A crowd too large to annotate inside a handler: the worker annotates it with the layers it is
        drawn with, then the frame is drawn again (the page shows it meanwhile without them)."""
        if any(self.ws.computing(layer, f) for layer in self.drawn_layers()):
            self._annotator.put(self.session.index)

    def _annotate_shown(self, wanted: list[int]) -> None:
        index = wanted[-1]  # the frame shown last: frames passed meanwhile are not annotated for it
        if index != self.session.index:
            return
        f = self.app.dataset.frames[index]
        for layer in self.drawn_layers():
            if layer in self.ws.layers:
                self.ws.annotation(layer, f)
            elif layer == SUGGESTED:
                self.ws.suggestion(f)
        if self.session.index == index:
            self.draw()

    def draw(self) -> None:
        with self.lock:
            s, f = self.session, self.session.frame
            s.note_drawn(s.pending())  # before what is shown is read: a change saved after it counts as unseen
            shown, reference = s.shown(), s.reference()
            movers = set() if s.layer == LABELS else must_move(f.ids, shown, reference)
            self.where = where_each_belongs(f.ids, movers, reference)
            wrong = set() if s.layer == LABELS else wrong_group(f.ids, shown, reference)
            edges = self.edge_annotation(f)
            self.annotate_later(f)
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
                mistake = f"mistake {k} of {total}" if k else f"{total} mistake frame{'' if total == 1 else 's'}"
            since = f.time - self.app.dataset.frames[0].time
            waiting = f" · computing {plain(s.layer)}'s groups…" if s.drawn_pending == s.index else ""
            parts = [f"t = {since:.1f} s", f"{f.n} people", state, mistake]  # the lines break between parts only
            self.gui_frame_info.content = (f'<div class="dante-frame-info"><b>Frame {s.index + 1} / {n}</b> · '
                                           + " · ".join(f'<span style="white-space:nowrap">{x}</span>' for x in parts)
                                           + f"{waiting}</div>")
            shown = s.shown()
            rows = legend_rows(shown, self.ws.colours(s.index, shown), f.has_body,
                               self.ws.group_ids(s.index, shown))
            self.relabel.offer()  # the selected person's likeliest fixes, keys 1..3: under the legend, every tab
            self.gui_legend.content = legend_html(rows) + fixes_html(s.selected, self.relabel.offered)
            self.review.draw()
            self.relabel.draw()
            self.team.draw()
            if known is not None:
                self.timeline.draw(known[0], s.frame_uncertainty(), self.play.range, (self.span.first, self.span.last))
            if self.retrain_panel is not None:
                self.retrain_panel.draw()
