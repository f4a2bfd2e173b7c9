"""The viewer page: a dataset frame by frame, with suggestions, review, relabelling, retraining, export.

The state and actions live in app/session.py (no viser there); this module builds each tab's controls,
calls the session and draws what it reports. Every tab has its own frame, selection and layers; the
corrections, the suggestions and the retraining are shared, and every tab sees a change at once.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import numpy as np
import viser
import viser.uplot

from annotators.base import Annotator
from annotators.cache import AnnotationCache
from annotators.human.edits import fewest_edits
from annotators.human.export import FORMATS, export_text
from annotators.human.store import CorrectionStore
from dante.errors import UserError
from dante.frames import Dataset, Frame, Groups
from dante.metrics import EXACT, LENIENT, frame_f1, score

from .page import KEYS_HELP, App, Tab, f1_line
from .retrain_panel import Retrainer, RetrainPanel
from .scene import SceneView, TimelineStrip, add_scale_bar, legend_html
from .session import LABELS, SUGGESTED, Session, Workspace

DEFAULT_LAYER = SUGGESTED


def where_each_belongs(frame: Frame, shown: Groups | None, reference: Groups | None) -> tuple[set[str], str]:
    """Who must move (the people the fewest edits select) and a line saying where each belongs."""
    if shown is None or reference is None:
        return set(), ""
    plan = fewest_edits(frame.ids, shown, reference)
    movers = {p for edit in plan for p in edit.people}
    if not movers:
        return set(), ""
    group = {p: g for g in reference for p in g}
    parts = []
    for p in [p for p in frame.ids if p in movers]:
        mates = [q for q in group[p] if q != p]
        parts.append(f"{p} → {'with ' + ', '.join(mates) if mates else 'alone'}")
    return movers, "Must move: " + "; ".join(parts)


class ViewerApp(App):
    def __init__(self, server: viser.ViserServer, dataset: Dataset, layers: dict[str, Annotator],
                 store: CorrectionStore, title: str = "dante-viewer", robots=(), recorded_timing: bool = False):
        self.dataset, self.store = dataset, store
        self.ws = Workspace(dataset, layers, store, disk=AnnotationCache())
        self.recorded_timing = recorded_timing
        self.dataset_scores: dict[str, tuple[int, str]] = {}  # layer -> (store version, text)
        self.warmed: set[str] = set()  # layers annotated on every frame
        self._curves: dict[str, tuple] = {}  # layer -> ((layer, store version), per-frame F1)
        super().__init__(server, self.ws.layers, title, robots)
        self.retrainer = Retrainer(self) if "DANTE" in self.ws.layers else None
        self.ws.listeners.append(lambda keys: self.each_tab(lambda tab: tab.on_data_changed(keys)))
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    def data_extent(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.concatenate([f.positions for f in self.dataset.frames if f.n] or [np.zeros((1, 2))])
        return np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)

    def panel_width(self) -> float:
        lo, hi = self.data_extent()
        return float(max(hi[0] - lo[0], 3.0)) + 2.0

    def extent(self, tab: Tab | None = None) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.data_extent()
        if tab is not None and getattr(tab, "comparing", False):
            hi = hi + [2 * self.panel_width(), 0.0]
        return lo, hi

    def make_tab(self, client: viser.ClientHandle) -> Tab:
        return ViewerTab(self, client)

    def replace_layer(self, name: str, annotator: Annotator) -> None:
        """Swap the annotator behind a layer (a new model version), then annotate every frame again."""
        self.dataset_scores.pop(name, None)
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
        except Exception:
            traceback.print_exc(file=sys.stderr)
        finally:
            done.set()

    def f1_curve(self, layer: str) -> np.ndarray | None:
        """Per frame, the T=1 F1 of a layer against the labels (NaN without labels); None until the
        layer is computed on every frame."""
        if layer in self.ws.layers and layer not in self.warmed:
            return None
        key = (layer, self.store.version)
        if self._curves.get(layer, (None,))[0] != key:
            values = []
            for f in self.dataset.frames:
                ref, shown = self.store.reference(f), self.ws.groups(layer, f)
                values.append(frame_f1(ref, shown) if ref is not None and shown is not None else np.nan)
            self._curves[layer] = (key, np.array(values))
        return self._curves[layer][1]

    def dataset_score(self, layer: str) -> str:
        version = self.store.version
        cached = self.dataset_scores.get(layer)
        if cached and cached[0] == version:
            return cached[1]
        if layer in self.ws.layers and layer not in self.warmed:
            done, total = self.ws.progress.get(layer, (0, len(self.dataset)))
            return f"All frames: computing… {done} of {total} frames"
        frames = [f for f in self.dataset.frames if self.store.reference(f) is not None]
        if not frames:
            return "All frames: no labels yet"
        truths = [self.store.reference(f) for f in frames]
        detections = [self.ws.groups(layer, f) or tuple((p,) for p in f.ids) for f in frames]
        s1, s2 = score(truths, detections, EXACT), score(truths, detections, LENIENT)
        text = (f"All {len(frames)} labelled frames: T=1 F1 **{s1.f1:.3f}** (P {s1.precision:.2f}, R {s1.recall:.2f})"
                f" · T=2/3 F1 **{s2.f1:.3f}**")
        trained_on = getattr(self.ws.layers.get(layer), "trained_on", None)
        seen = sum(trained_on(f) for f in frames) if trained_on else 0
        if seen:
            text += f"\n\n({seen} of these frames were seen in training: not a held-out score)"
        self.dataset_scores[layer] = (version, text)
        return text


class ViewerTab(Tab):
    def __init__(self, app: ViewerApp, client: viser.ClientHandle):
        self.session = Session(app.ws, layer=DEFAULT_LAYER)
        self._curve = None  # the per-frame F1 drawn last
        self.playing = False
        self.comparing = False
        self.panels: list[SceneView] = []
        super().__init__(app, client)
        lo, hi = app.data_extent()
        self.strip = TimelineStrip(client, lo, hi, len(app.dataset), self.guarded(self.show))
        add_scale_bar(client, lo)
        self._build_gui()
        self.show(0)

    @property
    def ws(self) -> Workspace:
        return self.app.ws

    # -- controls ---------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui, n = self.gui, len(self.app.dataset)
        self.gui_frame_info = gui.add_markdown("")
        self.gui_legend = gui.add_html("")
        self.gui_frame = gui.add_slider("Frame", 1, max(n, 1), 1, 1, disabled=n < 2)

        @self.gui_frame.on_update
        def _(_):
            self.show(int(self.gui_frame.value) - 1, from_slider=True)

        tabs = gui.add_tab_group()
        with tabs.add_tab("Review", viser.Icon.CHECKLIST):
            self.gui_accept = gui.add_button("Accept suggestion", icon=viser.Icon.CHECK, color="green",
                                             hint="the suggested labels become this frame's labels (Enter)")
            self.gui_accept.on_click(self.guarded(lambda e: self.accept()))
            self.gui_prev = gui.add_button("Previous frame", icon=viser.Icon.PLAYER_TRACK_PREV)
            self.gui_prev.on_click(self.guarded(lambda e: self.step(-1)))
            self.gui_next = gui.add_button("Next frame", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.gui_next.on_click(self.guarded(lambda e: self.step(1)))
            self.gui_next_unreviewed = gui.add_button("Next unreviewed", icon=viser.Icon.ARROW_RIGHT)
            self.gui_next_unreviewed.on_click(self.guarded(lambda e: self.next_unreviewed()))
            self.gui_next_uncertain = gui.add_button("Next uncertain", icon=viser.Icon.QUESTION_MARK,
                                                     hint="the unreviewed frame the model is least sure of")
            self.gui_next_uncertain.on_click(self.guarded(lambda e: self.next_uncertain()))
            self.gui_next_mistake = gui.add_button("Next mistake", icon=viser.Icon.ALERT_TRIANGLE,
                                                   hint="next frame where the shown layer disagrees with the labels")
            self.gui_next_mistake.on_click(self.guarded(lambda e: self.mistake(1)))
            self.gui_prev_mistake = gui.add_button("Previous mistake")
            self.gui_prev_mistake.on_click(self.guarded(lambda e: self.mistake(-1)))
            self.gui_review = gui.add_markdown("")
            self.gui_scores = gui.add_markdown("")
            self.gui_f1 = gui.add_uplot(
                (np.arange(1, n + 1, dtype=float), np.full(n, np.nan)),
                (viser.uplot.Series(label="frame"), viser.uplot.Series(label="T=1 F1", stroke="#0072b2", width=1.5)),
                scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(range=(0.0, 1.0))},
                title="T=1 F1 of the shown layer, frame by frame", aspect=2.4)
            gui.add_markdown(KEYS_HELP)
        with tabs.add_tab("Relabel", viser.Icon.PENCIL):
            self.gui_selection = gui.add_markdown("Click a person to select; shift-click adds more.")
            self.gui_pick = gui.add_dropdown("Select by id", ["-"] + list(self._all_ids()), initial_value="-")
            self.gui_pick.on_update(self.guarded(self.on_pick))
            self.gui_new_group = gui.add_button("New group", hint="the selected people form a new group (G)")
            self.gui_new_group.on_click(self.guarded(lambda e: self.edit(self.session.new_group)))
            self.gui_join = gui.add_button("Join group of next click",
                                           hint="the selected people join the group of the next person you click (J)")
            self.gui_join.on_click(self.guarded(lambda e: self.arm_join()))
            self.gui_alone = gui.add_button("Make alone", hint="the selected people stand alone (X)")
            self.gui_alone.on_click(self.guarded(lambda e: self.edit(self.session.alone)))
            self.gui_clear = gui.add_button("Clear selection")
            self.gui_clear.on_click(self.guarded(lambda e: self.select([])))
            self.gui_undo = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, hint="Z")
            self.gui_undo.on_click(self.guarded(lambda e: self.history(undo=True)))
            self.gui_redo = gui.add_button("Redo", icon=viser.Icon.ARROW_FORWARD_UP, hint="Y")
            self.gui_redo.on_click(self.guarded(lambda e: self.history(undo=False)))
            self.gui_saved = gui.add_markdown("")
        with tabs.add_tab("Layers", viser.Icon.STACK):
            first = self.app.dataset.frames[0] if n else None
            self.build_layers_gui(self.ws.layer_names(), DEFAULT_LAYER, show_ids=first.n <= 60 if first else True)
            self.gui_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.gui_play.on_click(self.guarded(lambda e: self.toggle_play()))
            self.gui_speed = gui.add_slider("Speed (frames/s)", 0.5, 30.0, 0.5, 4.0)
            self.gui_timing = gui.add_checkbox("Play at recorded speed", self.app.recorded_timing,
                                               hint="wait between frames as long as the recording did")
        with tabs.add_tab("Compare", viser.Icon.LAYOUT_COLUMNS):
            names = self.ws.layer_names()
            self.gui_compare = gui.add_checkbox("Side by side", False,
                                                hint="the same frame in three views: the one above, then two more")
            self.gui_compare.on_update(self.guarded(lambda e: self.set_compare(bool(self.gui_compare.value))))
            self.gui_compare_a = gui.add_dropdown("Middle", names,
                                                  initial_value="GCFF" if "GCFF" in names else names[0])
            self.gui_compare_a.on_update(self.guarded(lambda e: self.draw()))
            self.gui_compare_b = gui.add_dropdown("Right", names,
                                                  initial_value="DANTE" if "DANTE" in names else names[-1])
            self.gui_compare_b.on_update(self.guarded(lambda e: self.draw()))
            self.gui_next_disagreement = gui.add_button("Next frame where they disagree")
            self.gui_next_disagreement.on_click(self.guarded(lambda e: self.next_disagreement()))
        if self.app.retrainer is not None:
            with tabs.add_tab("Retrain", viser.Icon.REFRESH):
                self.retrain_panel = RetrainPanel(self, self.app.retrainer)
        with tabs.add_tab("Export", viser.Icon.DOWNLOAD):
            self.gui_format = gui.add_dropdown("Format", list(FORMATS), initial_value="dante")
            self.gui_download = gui.add_button("Download labels", icon=viser.Icon.DOWNLOAD)
            self.gui_download.on_click(self.guarded(self.on_download))

        for label, hotkey, modifier, handler in (
                ("Previous frame", "B", None, lambda: self.step(-1)), ("Next frame", "N", None, lambda: self.step(1)),
                ("Accept suggestion", "enter", None, self.accept),
                ("New group", "G", None, lambda: self.edit(self.session.new_group)),
                ("Join the group of the next click", "J", None, self.arm_join),
                ("Make alone", "X", None, lambda: self.edit(self.session.alone)),
                ("Clear selection", "escape", None, lambda: self.select([])),
                ("Undo", "Z", None, lambda: self.history(undo=True)),
                ("Redo", "Y", None, lambda: self.history(undo=False)),
                ("Next mistake", "M", None, lambda: self.mistake(1)),
                ("Previous mistake", "M", "shift", lambda: self.mistake(-1)),
                ("Next unreviewed", "R", None, self.next_unreviewed),
                ("Next uncertain", "U", None, self.next_uncertain),
                ("Play / pause", "space", None, self.toggle_play),
                ("Reset view", "home", None, lambda: self.set_view(self.view_mode))):
            command = gui.add_command(label, hotkey=hotkey, modifier=modifier)
            command.on_trigger(self.guarded(lambda e, handler=handler: handler()))

    def _all_ids(self) -> list[str]:
        seen: dict[str, None] = {}
        for f in self.app.dataset.frames:
            seen.update(dict.fromkeys(f.ids))
        return list(seen)

    # -- navigation -------------------------------------------------------------------------------

    def show(self, index: int, from_slider: bool = False) -> None:
        with self.lock:
            self.session.go(index)
            if not from_slider and int(self.gui_frame.value) != self.session.index + 1:
                self.gui_frame.value = self.session.index + 1  # runs show() again through on_update
                return
            self.draw()

    def step(self, delta: int) -> None:
        self.show(self.session.index + delta)

    def seek(self, move, nothing: str) -> None:
        if move() is None:
            self.notify("Nothing to go to", nothing)
            return
        self.show(self.session.index)

    def next_unreviewed(self) -> None:
        self.seek(self.session.next_unreviewed, "Every frame is reviewed.")

    def next_uncertain(self) -> None:
        self.seek(self.session.next_uncertain, "Every frame is reviewed.")

    def mistake(self, direction: int) -> None:
        if self.session.layer == LABELS:
            self.notify("Pick a layer", "Colour by the suggestions or a method (e.g. DANTE) to find its mistakes.")
            return
        self.seek(lambda: self.session.next_mistake(direction),
                  f"{self.session.layer} agrees with the labels on every frame.")

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.gui_play.label = "Pause" if self.playing else "Play"
        self.gui_play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        if self.playing:
            threading.Thread(target=self._play, daemon=True, name="playback").start()

    def _play(self) -> None:
        frames = self.app.dataset.frames
        while self.playing and self.client.client_id in self.app.tabs:
            started, before = time.perf_counter(), self.session.frame.time
            self.show((self.session.index + 1) % max(len(frames), 1))
            wait = 1.0 / float(self.gui_speed.value)
            if self.gui_timing.value and self.session.frame.time > before:
                wait = min(self.session.frame.time - before, 10.0)
            time.sleep(max(0.0, wait - (time.perf_counter() - started)))

    # -- relabelling ------------------------------------------------------------------------------

    def on_person_click(self, index: int, modifier: str | None) -> None:
        f = self.session.frame
        if not 0 <= index < f.n:
            return
        self.session.click(f.ids[index], shift=bool(modifier and "shift" in modifier))
        self.draw()

    def on_pick(self, event) -> None:
        pid = self.gui_pick.value
        if pid == "-":
            return
        self.gui_pick.value = "-"
        if pid not in self.session.frame.ids:
            self.notify("Not in this frame", f"{pid} is not in frame {self.session.index + 1}.")
            return
        if self.session.pending_join and self.session.selected:
            self.session.click(pid)
        else:
            self.select(self.session.selected + [pid])

    def select(self, ids) -> None:
        self.session.select(ids)
        self.draw()

    def arm_join(self) -> None:
        if not self.session.arm_join():
            self.notify("Nobody selected", "Click a person first (shift-click for several).")
        self.draw_selection()

    def edit(self, action) -> None:
        if not self.session.selected:
            self.notify("Nobody selected", "Click a person first (shift-click for several).")
            return
        self._act(action)

    def accept(self) -> None:
        self._act(self.session.accept)

    def _act(self, action) -> None:
        try:
            action()
        except (OSError, UserError) as e:  # the store left everything as it was on disk
            self.notify("Not saved", f"{e} — nothing changed.", "red")
        self.draw()  # this tab at once (the others redraw on the change; this one may not be listed yet)

    def history(self, undo: bool) -> None:
        try:
            key = self.session.undo() if undo else self.session.redo()
        except (OSError, UserError) as e:
            self.notify("Not saved", f"{e} — nothing changed.", "red")
            return
        if key is None:
            self.notify("Nothing to do", f"There is no action to {'undo' if undo else 'redo'}.")
            return
        self.show(self.session.index)

    def on_data_changed(self, keys: set[str]) -> None:
        """Another tab, or this one, changed labels: redraw."""
        self.draw()

    def on_layer(self) -> None:
        self.session.layer = self.gui_layer.value
        self.draw()

    # -- drawing ----------------------------------------------------------------------------------

    def draw(self) -> None:
        with self.lock:
            s, f = self.session, self.session.frame
            shown, reference = s.shown(), s.reference()
            movers, self.where = (set(), "") if s.layer == LABELS else where_each_belongs(f, shown, reference)
            wrong = np.array([p in movers for p in f.ids], bool).reshape(f.n)
            source = self.gui_edges.value
            edge_annotation = self.ws.annotation(source, f) if source in self.ws.layers else None
            self.draw_frame(f, shown, wrong, edge_annotation, s.selected, palette=self.ws.colours(s.index, shown))
            if self.comparing:
                self.draw_panels(f, reference, edge_annotation)
            self.draw_panel()

    def draw_panel(self) -> None:
        s, f = self.session, self.session.frame
        n = len(self.app.dataset)
        entry = self.app.store.entry(f.key)
        state = "reviewed" if s.reviewed() else ("carried forward" if entry is not None else "not reviewed")
        k, total = s.mistake_position()
        mistake = f"mistake {k} of {total}" if k else f"{total} mistake frame(s)"
        since = f.time - self.app.dataset.frames[0].time
        self.gui_frame_info.content = (f"**Frame {s.index + 1} / {n}** · t = {since:.1f} s · {f.n} people · "
                                       f"{state} · {mistake}")
        reviewed = len(self.app.store.reviewed_keys())
        self.gui_review.content = (f"{reviewed} of {n} frames reviewed · suggestions carried by the "
                                   f"**{self.ws.suggester.rule()}** rule (learnt from your reviews)")
        self.draw_scores()
        self.draw_selection()
        self.gui_legend.content = legend_html(s.shown(), self.ws.colours(s.index, s.shown()), f.angles.shape[1] > 1)
        curve = self.app.f1_curve(s.layer)
        if curve is not None and curve is not self._curve:
            self._curve = curve
            self.gui_f1.data = (np.arange(1, n + 1, dtype=float), curve)
        doubt = s.doubt() if self.ws.model in self.app.warmed else None
        self.strip.draw(s.states(), s.index, doubt)
        if self.app.retrainer is not None:
            self.retrain_panel.draw()

    def draw_scores(self) -> None:
        s = self.session
        layer = s.layer
        if layer == LABELS:
            self.gui_scores.content = "Showing the labels themselves; pick another layer to score it against them."
            return
        shown, ref = s.shown(), s.reference()
        this = f1_line(ref, shown) if shown is not None and ref is not None else "no label for this frame"
        self.gui_scores.content = (f"**{layer} vs the labels**\n\nThis frame: {this}\n\n"
                                   f"{self.where + chr(10) * 2 if self.where else ''}{self.app.dataset_score(layer)}")

    def draw_selection(self) -> None:
        s = self.session
        if not s.selected:
            text = "Click a person to select; shift-click adds more."
        else:
            text = f"Selected: **{', '.join(s.selected)}**"
            if s.pending_join:
                text += " — now click a person whose group they join."
        self.gui_selection.content = text
        self.gui_saved.content = (f"{len(self.app.store.edited_keys())} corrected frame(s), "
                                  f"{len(self.app.store.reviewed_keys())} reviewed, saved to `{self.app.store.path}`")

    # -- side by side ----------------------------------------------------------------------------

    def set_compare(self, on: bool) -> None:
        with self.lock:
            if on and not self.panels:
                lo, hi = self.app.data_extent()
                for k in (1, 2):
                    panel = SceneView(self.client, self.guarded(self.on_person_click), prefix=f"/compare{k}",
                                      offset=k * self.app.panel_width(), title=" ")
                    panel.draw_floor(lo, hi)
                    self.panels.append(panel)
            self.comparing = on
            if on and self.gui_layer.value != LABELS:
                self.gui_layer.value = LABELS  # the paper's figure: labels | one method | another
            for panel in self.panels:
                panel.visible = on
            self.view.title.visible = on
            self.draw()
        self.set_view(self.view_mode)

    def draw_panels(self, f: Frame, reference: Groups | None, edge_annotation) -> None:
        self.view.title.text = self.gui_layer.value
        for panel, layer in zip(self.panels, (self.gui_compare_a.value, self.gui_compare_b.value)):
            groups = self.ws.groups(layer, f)
            panel.title.text = layer
            panel.title.visible = True
            movers = set() if layer == LABELS else where_each_belongs(f, groups, reference)[0]
            self.draw_frame(f, groups, np.array([p in movers for p in f.ids], bool).reshape(f.n), edge_annotation,
                            self.session.selected, view=panel, palette=self.ws.colours(self.session.index, groups))

    def next_disagreement(self) -> None:
        a, b = self.gui_compare_a.value, self.gui_compare_b.value
        frames = self.app.dataset.frames

        def differ(k: int) -> bool:
            x, y = self.ws.groups(a, frames[k]), self.ws.groups(b, frames[k])
            return x is not None and y is not None and set(map(frozenset, x)) != set(map(frozenset, y))

        self.seek(lambda: self.session.seek_where(differ), f"{a} and {b} agree on every frame.")

    # -- export -----------------------------------------------------------------------------------

    def on_download(self, event) -> None:
        fmt = self.gui_format.value
        text = export_text(self.app.dataset, self.app.store, fmt)
        name = f"{self.app.dataset.name}-{FORMATS[fmt]}"
        self.client.send_file_download(name, text.encode("utf-8"), save_immediately=True)
