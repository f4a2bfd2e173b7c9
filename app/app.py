"""The viewer page: a viser server showing one dataset frame by frame, with relabelling and export.

State shared by every open page (frame, layers, selection) lives here; GUI handles are server-wide, so
two tabs on one server see the same frame and each other's edits.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable

import numpy as np
import viser

from annotators.base import Annotation, Annotator
from annotators.corrections import CorrectionStore, join_group, make_alone, new_group
from annotators.export import FORMATS, export_text
from dante.frames import Dataset, Frame, Groups
from dante.metrics import EXACT, LENIENT, score

from .page import CORRECTED, Page, f1_line, mistakes
from .retrain_panel import RetrainPanel


class ViewerApp(Page):
    def __init__(self, server: viser.ViserServer, dataset: Dataset, layers: dict[str, Annotator],
                 store: CorrectionStore, title: str = "dante-viewer", robots=(), recorded_timing: bool = False):
        self.dataset = dataset
        self.store = store
        self.cache: dict[str, dict[str, Annotation | None]] = {name: {} for name in layers}  # layer -> key -> it
        self.index = 0
        self.selected: list[str] = []
        self.pending_join = False
        self.playing = False
        self.dataset_scores: dict[str, tuple[int, str]] = {}  # layer -> (store version, text)
        self.recorded_timing = recorded_timing
        self.comparing = False
        self.panels: list = []  # the two extra views of the side-by-side comparison, made when first asked for
        super().__init__(server, layers, title, robots)
        self._build_gui()
        self.start_camera()
        self.show(0)
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    # -- data -------------------------------------------------------------------------------------

    def data_extent(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.concatenate([f.positions for f in self.dataset.frames if f.n] or [np.zeros((1, 2))])
        return np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)

    def panel_width(self) -> float:
        lo, hi = self.data_extent()
        return float(max(hi[0] - lo[0], 3.0)) + 2.0

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.data_extent()
        if self.comparing:
            hi = hi + [2 * self.panel_width(), 0.0]
        return lo, hi

    @property
    def frame(self) -> Frame:
        return self.dataset.frames[self.index]

    def annotation(self, layer: str, frame: Frame) -> Annotation | None:
        if layer == CORRECTED:
            groups = self.store.reference(frame)
            return Annotation(groups) if groups is not None else None
        annotator, cache = self.layers[layer], self.cache[layer]  # read together: a layer may be swapped
        if frame.key not in cache:
            cache[frame.key] = annotator.annotate(frame)
        return cache[frame.key]

    def replace_layer(self, name: str, annotator: Annotator) -> None:
        """Swap the annotator behind a layer (a new model version) and redraw."""
        with self.lock:
            self.layers[name], self.cache[name] = annotator, {}
            self.dataset_scores.pop(name, None)
            self.draw()
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    def _warm_up(self) -> None:
        """Annotate every frame with every layer in the background, then show dataset scores."""
        try:
            for name in self.layers:
                for f in self.dataset.frames:
                    self.annotation(name, f)
            self.draw_metrics()
        except Exception:
            traceback.print_exc(file=sys.stderr)

    # -- GUI --------------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        n = len(self.dataset)

        with gui.add_folder("Frame"):
            self.gui_frame_info = gui.add_markdown("")
            self.gui_frame = gui.add_slider("Frame", 0, max(n - 1, 0), 1, 0, disabled=n < 2)

            @self.gui_frame.on_update
            def _(_):
                self.show(int(self.gui_frame.value), from_slider=True)

            self.gui_prev = gui.add_button("Previous", icon=viser.Icon.PLAYER_TRACK_PREV)
            self.gui_prev.on_click(self.guarded(lambda e: self.step(-1)))
            self.gui_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            self.gui_play.on_click(self.guarded(lambda e: self.toggle_play()))
            self.gui_next = gui.add_button("Next", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.gui_next.on_click(self.guarded(lambda e: self.step(1)))
            self.gui_speed = gui.add_slider("Speed (frames/s)", 0.5, 30.0, 0.5, 4.0)
            self.gui_timing = gui.add_checkbox("Play at recorded speed", self.recorded_timing,
                                               hint="wait between frames as long as the recording did")
            self.gui_next_mistake = gui.add_button("Next mistake", icon=viser.Icon.ALERT_TRIANGLE,
                                                   hint="next frame where the shown layer disagrees with the labels")
            self.gui_next_mistake.on_click(self.guarded(self.on_next_mistake))

        self.build_layers_gui(with_corrected=True, show_ids=self.dataset.frames[0].n <= 60 if n else True)

        with gui.add_folder("Compare", expand_by_default=False):
            names = list(self.layers) + [CORRECTED]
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
            self.gui_next_disagreement.on_click(self.guarded(self.on_next_disagreement))

        with gui.add_folder("Scores"):
            self.gui_scores = gui.add_markdown("")

        with gui.add_folder("Relabel"):
            self.gui_selection = gui.add_markdown("Click a person to select; shift-click adds more.")
            self.gui_pick = gui.add_dropdown("Select by id", ["-"] + list(self._all_ids()), initial_value="-")
            self.gui_pick.on_update(self.guarded(self.on_pick))
            self.gui_new_group = gui.add_button("New group", hint="the selected people form a new group")
            self.gui_new_group.on_click(self.guarded(self.on_new_group))
            self.gui_join = gui.add_button("Join group of next click",
                                           hint="the selected people join the group of the next person you click")
            self.gui_join.on_click(self.guarded(self.on_join))
            self.gui_alone = gui.add_button("Make alone", hint="the selected people stand alone")
            self.gui_alone.on_click(self.guarded(self.on_alone))
            self.gui_clear = gui.add_button("Clear selection")
            self.gui_clear.on_click(self.guarded(lambda e: self.select([])))
            self.gui_undo = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP)
            self.gui_undo.on_click(self.guarded(lambda e: self.on_history(self.store.undo, e)))
            self.gui_redo = gui.add_button("Redo", icon=viser.Icon.ARROW_FORWARD_UP)
            self.gui_redo.on_click(self.guarded(lambda e: self.on_history(self.store.redo, e)))
            self.gui_saved = gui.add_markdown(self._saved_text())

        if "DANTE" in self.layers:
            self.retrain_panel = RetrainPanel(self, self.layers["DANTE"])

        with gui.add_folder("Export"):
            self.gui_format = gui.add_dropdown("Format", list(FORMATS), initial_value="dante")
            self.gui_download = gui.add_button("Download corrected labels", icon=viser.Icon.DOWNLOAD)
            self.gui_download.on_click(self.guarded(self.on_download))

        for label, hotkey, handler in (
                ("Previous frame", "A", lambda e: self.step(-1)), ("Next frame", "D", lambda e: self.step(1)),
                ("Play / pause", "space", lambda e: self.toggle_play()), ("Next mistake", "M", self.on_next_mistake),
                ("Undo", "Z", lambda e: self.on_history(self.store.undo, e)),
                ("Redo", "Y", lambda e: self.on_history(self.store.redo, e))):
            gui.add_command(label, hotkey=hotkey).on_trigger(self.guarded(handler))

    def _all_ids(self) -> list[str]:
        seen: dict[str, None] = {}
        for f in self.dataset.frames:
            seen.update(dict.fromkeys(f.ids))
        return list(seen)

    def _saved_text(self) -> str:
        count = len(self.store.edited_keys())
        return f"{count} corrected frame(s), saved to `{self.store.path}`"

    # -- timeline ---------------------------------------------------------------------------------

    def show(self, index: int, from_slider: bool = False) -> None:
        with self.lock:
            index = int(np.clip(index, 0, max(len(self.dataset) - 1, 0)))
            if index != self.index:
                self.selected, self.pending_join = [], False
            self.index = index
            if not from_slider and int(self.gui_frame.value) != index:
                self.gui_frame.value = index  # runs show() again through on_update, with from_slider
                return
            self.draw()

    def step(self, delta: int) -> None:
        self.show(self.index + delta)

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.gui_play.label = "Pause" if self.playing else "Play"
        self.gui_play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        if self.playing:
            threading.Thread(target=self._play, daemon=True, name="playback").start()

    def _play(self) -> None:
        while self.playing:
            started = time.perf_counter()
            before = self.frame.time
            self.show((self.index + 1) % max(len(self.dataset), 1))
            wait = 1.0 / float(self.gui_speed.value)
            if self.gui_timing.value and self.frame.time > before:
                wait = min(self.frame.time - before, 10.0)
            time.sleep(max(0.0, wait - (time.perf_counter() - started)))

    def stop(self) -> None:
        self.playing = False

    def on_next_mistake(self, event) -> None:
        layer = self.gui_layer.value
        if layer == CORRECTED:
            self.notify(event.client, "Pick a layer", "Colour by a method (e.g. DANTE) to find its mistakes.")
            return
        n = len(self.dataset)
        for step in range(1, n + 1):
            f = self.dataset.frames[(self.index + step) % n]
            shown, ref = self.annotation(layer, f), self.store.reference(f)
            if shown is not None and ref is not None and mistakes(f.ids, shown.groups, ref).any():
                self.show((self.index + step) % n)
                return
        self.notify(event.client, "No mistakes", f"{layer} agrees with the labels on every frame.")

    # -- drawing ----------------------------------------------------------------------------------

    def draw(self) -> None:
        with self.lock:
            f = self.frame
            layer = self.gui_layer.value
            shown = self.annotation(layer, f)
            reference = self.store.reference(f) if layer != CORRECTED else None
            source = self.gui_edges.value
            edge_annotation = self.annotation(source, f) if source in self.layers else None
            self.draw_frame(f, shown.groups if shown is not None else None, reference, edge_annotation, self.selected)
            if self.comparing:
                self.draw_panels(f, self.store.reference(f), edge_annotation)
            since = f.time - self.dataset.frames[0].time
            self.gui_frame_info.content = (f"**Frame {self.index + 1} / {len(self.dataset)}** · t = {since:.1f} s · "
                                           f"{f.n} people" + (" · corrected" if self.store.correction(f.key) else ""))
            self.draw_selection()
            self.draw_metrics()

    # -- side by side ----------------------------------------------------------------------------

    def set_compare(self, on: bool) -> None:
        from .scene import SceneView

        with self.lock:
            if on and not self.panels:
                lo, hi = self.data_extent()
                for k in (1, 2):
                    panel = SceneView(self.server, self.guarded(self.on_person_click), prefix=f"/compare{k}",
                                      offset=k * self.panel_width(), title=" ")
                    panel.draw_floor(lo, hi)
                    self.panels.append(panel)
            self.comparing = on
            if on and self.gui_layer.value != CORRECTED:
                self.gui_layer.value = CORRECTED  # the paper's figure: labels | one method | another
            for panel in self.panels:
                panel.visible = on
            self.view.title.visible = on
            self.draw()
        self.set_view(self.view_mode)

    def draw_panels(self, f: Frame, reference: Groups | None, edge_annotation) -> None:
        self.view.title.text = self.gui_layer.value
        for panel, layer in zip(self.panels, (self.gui_compare_a.value, self.gui_compare_b.value)):
            a = self.annotation(layer, f)
            panel.title.text = layer
            panel.title.visible = True
            self.draw_frame(f, a.groups if a is not None else None, reference if layer != CORRECTED else None,
                            edge_annotation, self.selected, view=panel)

    def on_next_disagreement(self, event) -> None:
        a, b = self.gui_compare_a.value, self.gui_compare_b.value
        n = len(self.dataset)
        for step in range(1, n + 1):
            f = self.dataset.frames[(self.index + step) % n]
            x, y = self.annotation(a, f), self.annotation(b, f)
            if x is not None and y is not None and set(map(frozenset, x.groups)) != set(map(frozenset, y.groups)):
                self.show((self.index + step) % n)
                return
        self.notify(event.client, "No disagreement", f"{a} and {b} agree on every frame.")

    def draw_selection(self) -> None:
        if not self.selected:
            text = "Click a person to select; shift-click adds more."
        else:
            text = f"Selected: **{', '.join(self.selected)}**"
            if self.pending_join:
                text += " — now click a person whose group they join."
        self.gui_selection.content = text
        self.gui_saved.content = self._saved_text()

    def draw_metrics(self) -> None:
        layer = self.gui_layer.value
        f = self.frame
        shown, ref = self.annotation(layer, f), self.store.reference(f)
        against = "corrected labels" if self.store.edited_keys() else "ground truth"
        if layer == CORRECTED:
            text = f"Showing the reference labels ({against}); pick a method layer to score it."
        else:
            this = f1_line(ref, shown.groups) if shown is not None and ref is not None else "no label for this frame"
            text = f"**{layer} vs {against}**\n\nThis frame: {this}\n\n{self._dataset_score(layer)}"
        self.gui_scores.content = text

    def _dataset_score(self, layer: str) -> str:
        version = self.store.version
        cached = self.dataset_scores.get(layer)
        if cached and cached[0] == version:
            return cached[1]
        frames = [f for f in self.dataset.frames if self.store.reference(f) is not None]
        cache = self.cache[layer]
        if any(f.key not in cache for f in frames):
            return "All frames: computing…"
        truths = [self.store.reference(f) for f in frames]
        detections = [cache[f.key].groups for f in frames]
        s1, s2 = score(truths, detections, EXACT), score(truths, detections, LENIENT)
        text = (f"All {len(frames)} labelled frames: T=1 F1 **{s1.f1:.3f}** (P {s1.precision:.2f}, R {s1.recall:.2f})"
                f" · T=2/3 F1 **{s2.f1:.3f}**")
        trained_on = getattr(self.layers.get(layer), "trained_on", None)
        seen = sum(trained_on(f) for f in frames) if trained_on else 0
        if seen:
            text += f"\n\n({seen} of these frames were seen in training: not a held-out score)"
        self.dataset_scores[layer] = (version, text)
        return text

    # -- relabelling ------------------------------------------------------------------------------

    def select(self, ids: list[str]) -> None:
        with self.lock:
            self.selected = [p for p in self.frame.ids if p in ids]
            self.pending_join = False
            self.draw()

    def on_person_click(self, index: int, modifier: str | None) -> None:
        with self.lock:
            f = self.frame
            if not 0 <= index < f.n:
                return
            pid = f.ids[index]
            if self.pending_join and self.selected:
                self.edit(lambda g: join_group(f.ids, g, self.selected, pid), "join")
                return
            if modifier and "shift" in modifier:
                chosen = [p for p in self.selected if p != pid] if pid in self.selected else self.selected + [pid]
            else:
                chosen = [] if self.selected == [pid] else [pid]
            self.select(chosen)

    def on_pick(self, event) -> None:
        pid = self.gui_pick.value
        if pid == "-":
            return
        self.gui_pick.value = "-"
        if pid not in self.frame.ids:
            self.notify(event.client, "Not in this frame", f"{pid} is not in frame {self.index + 1}.")
            return
        if self.pending_join and self.selected:
            f = self.frame
            self.edit(lambda g: join_group(f.ids, g, self.selected, pid), "join")
        else:
            self.select(self.selected + [pid] if pid not in self.selected else self.selected)

    def _need_selection(self, event) -> bool:
        if not self.selected:
            self.notify(event.client, "Nobody selected", "Click a person first (shift-click for several).")
            return False
        return True

    def edit(self, change: Callable[[Groups], Groups], action: str) -> None:
        """Apply a change to the reference groups of this frame, save it and show the corrected labels."""
        with self.lock:
            f = self.frame
            self.store.set(f, change(self.store.base_groups(f)), action)
            self.selected, self.pending_join = [], False
            if self.gui_layer.value != CORRECTED:
                self.gui_layer.value = CORRECTED  # redraws through its on_update
            else:
                self.draw()

    def on_new_group(self, event) -> None:
        if self._need_selection(event):
            f = self.frame
            self.edit(lambda g: new_group(f.ids, g, self.selected), "new group")

    def on_join(self, event) -> None:
        if self._need_selection(event):
            with self.lock:
                self.pending_join = True
                self.draw_selection()

    def on_alone(self, event) -> None:
        if self._need_selection(event):
            f = self.frame
            self.edit(lambda g: make_alone(f.ids, g, self.selected), "alone")

    def on_history(self, action: Callable[[], str | None], event) -> None:
        with self.lock:
            key = action()
            if key is None:
                self.notify(getattr(event, "client", None), "Nothing to do", "There is no edit to undo or redo here.")
                return
            self.show(self.dataset.index_of(key))
            self.draw()

    # -- export -----------------------------------------------------------------------------------

    def on_download(self, event) -> None:
        fmt = self.gui_format.value
        text = export_text(self.dataset, self.store, fmt)
        name = f"{self.dataset.name}-{FORMATS[fmt]}"
        event.client.send_file_download(name, text.encode("utf-8"), save_immediately=True)
