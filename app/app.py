"""The viewer page: a viser server showing one dataset frame by frame, with relabelling and export.

State shared by every open page (frame, layers, selection) lives here; GUI handles are server-wide, so
two tabs on one server see the same frame and each other's edits.
"""

from __future__ import annotations

import functools
import sys
import threading
import time
import traceback
from typing import Callable

import numpy as np
import viser

from annotators.base import Annotation, Annotator
from annotators.corrections import CorrectionStore, join_group, make_alone, new_group
from annotators.export import FORMATS, export_text
from dante.frames import Dataset, Frame, Groups
from dante.metrics import EXACT, LENIENT, frame_counts, precision_recall, score

from .scene import Drawing, SceneView, group_colours

CORRECTED = "Corrected labels"
NO_EDGES = "None"
VIEWS = ("Top-down", "3D")
TOP_DOWN_FOV = np.deg2rad(20)
PANEL_SHIFT = 0.25  # of the data's size: moves the data left, out from under the control panel


def group_of(groups: Groups | None) -> dict[str, frozenset]:
    return {p: frozenset(g) for g in groups or () for p in g}


def mistakes(ids, shown: Groups | None, reference: Groups | None) -> np.ndarray:
    """(N,) True where a person's group in `shown` is not their group in `reference`."""
    if shown is None or reference is None:
        return np.zeros(len(ids), bool)
    a, b = group_of(shown), group_of(reference)
    return np.array([a.get(p) != b.get(p) for p in ids])


def f1_line(truth: Groups, detected: Groups) -> str:
    out = []
    for name, T in (("T=1", EXACT), ("T=2/3", LENIENT)):
        p, r = precision_recall(*frame_counts(truth, detected, T))
        out.append(f"{name} F1 {2 * p * r / (p + r) if p * r else 0:.2f}")
    return " · ".join(out)


class ViewerApp:
    def __init__(self, server: viser.ViserServer, dataset: Dataset, layers: dict[str, Annotator],
                 store: CorrectionStore, title: str = "dante-viewer"):
        self.server = server
        self.dataset = dataset
        self.layers = layers  # name -> annotator (the corrected labels come from the store)
        self.store = store
        self.lock = threading.RLock()
        self.cache: dict[tuple[str, str], Annotation | None] = {}
        self.index = 0
        self.selected: list[str] = []
        self.pending_join = False
        self.playing = False
        self.view_mode = VIEWS[0]
        self.dataset_scores: dict[str, tuple[int, str]] = {}  # layer -> (store version, text)
        self.view = SceneView(server, self.guarded(self.on_person_click))
        lo, hi = self.extent()
        self.view.draw_floor(lo, hi)
        server.gui.configure_theme(control_width="large")
        server.gui.set_panel_label(title)
        self._build_gui()
        server.on_client_connect(self._on_connect)
        self._set_initial_camera()
        self.show(0)
        threading.Thread(target=self._warm_up, daemon=True, name="warm-up").start()

    # -- errors never reach the page as tracebacks ------------------------------------------------

    def notify(self, client, title: str, body: str, color: str = "blue") -> None:
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            c.add_notification(title, body, auto_close_seconds=6.0, color=color)

    def guarded(self, fn: Callable) -> Callable:
        """Wrap a callback: any error becomes a notification naming it; the server keeps running."""
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except Exception as e:  # shown to the user, logged in full for the developer
                traceback.print_exc(file=sys.stderr)
                event = args[0] if args else None
                self.notify(getattr(event, "client", None), "That did not work", f"{e.__class__.__name__}: {e}", "red")
        return wrapper

    # -- data -------------------------------------------------------------------------------------

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.concatenate([f.positions for f in self.dataset.frames if f.n] or [np.zeros((1, 2))])
        return np.percentile(pts, 1, axis=0), np.percentile(pts, 99, axis=0)

    @property
    def frame(self) -> Frame:
        return self.dataset.frames[self.index]

    def annotation(self, layer: str, frame: Frame) -> Annotation | None:
        if layer == CORRECTED:
            groups = self.store.reference(frame)
            return Annotation(groups) if groups is not None else None
        key = (layer, frame.key)
        if key not in self.cache:
            self.cache[key] = self.layers[layer].annotate(frame)
        return self.cache[key]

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
        layer_names = list(self.layers) + [CORRECTED]
        edge_names = [name for name, a in self.layers.items() if a.has_affinities] + [NO_EDGES]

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
            self.gui_next_mistake = gui.add_button("Next mistake", icon=viser.Icon.ALERT_TRIANGLE,
                                                   hint="next frame where the shown layer disagrees with the labels")
            self.gui_next_mistake.on_click(self.guarded(self.on_next_mistake))

        with gui.add_folder("Layers"):
            default = "DANTE" if "DANTE" in self.layers else layer_names[0]
            self.gui_layer = gui.add_dropdown("Colour by", layer_names, initial_value=default)
            self.gui_layer.on_update(self.guarded(lambda e: self.draw()))
            self.gui_edges = gui.add_dropdown("Edges from", edge_names,
                                              initial_value=default if default in edge_names else edge_names[0])
            self.gui_edges.on_update(self.guarded(lambda e: self.draw()))
            self.gui_min_affinity = gui.add_slider("Hide edges below", 0.0, 1.0, 0.05, 0.3)
            self.gui_min_affinity.on_update(self.guarded(lambda e: self.draw()))
            self.gui_ids = gui.add_checkbox("Show ids", self.dataset.frames[0].n <= 60 if n else True)
            self.gui_ids.on_update(self.guarded(lambda e: self.draw()))
            self.gui_body = gui.add_checkbox("Show body orientation", True)
            self.gui_body.on_update(self.guarded(lambda e: self.draw()))
            self.gui_view = gui.add_button_group("View", list(VIEWS))
            self.gui_view.on_click(self.guarded(lambda e: self.set_view(e.target.value)))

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

    # -- camera -----------------------------------------------------------------------------------

    def _camera_pose(self, mode: str):
        """Position, look-at and vertical field of view that frame the data left of the control panel."""
        lo, hi = self.extent()
        centre, size = (lo + hi) / 2, float(max(np.max(hi - lo), 3.0)) + 2.0
        if mode == "Top-down":
            fov = TOP_DOWN_FOV
            height = size / (2 * np.tan(fov / 2))
            x = centre[0] + PANEL_SHIFT * size
            return (x, centre[1] - 1e-3, height), (x, centre[1], 0.0), fov
        return (centre[0] + PANEL_SHIFT * size, centre[1] - 1.1 * size, 0.75 * size), (centre[0] + PANEL_SHIFT * size, centre[1], 0.6), np.deg2rad(50)

    def _set_initial_camera(self) -> None:
        position, look_at, fov = self._camera_pose(self.view_mode)
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.fov = position, look_at, fov
        cam.up = (0.0, 0.0, 1.0)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        self._apply_view(client)

    def _apply_view(self, client: viser.ClientHandle) -> None:
        position, look_at, fov = self._camera_pose(self.view_mode)
        with client.atomic():
            client.camera.fov = fov
            client.camera.position = position
            client.camera.look_at = look_at

    def set_view(self, mode: str) -> None:
        self.view_mode = mode
        self._set_initial_camera()
        for client in self.server.get_clients().values():
            self._apply_view(client)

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
            self.show((self.index + 1) % max(len(self.dataset), 1))
            time.sleep(max(0.0, 1.0 / float(self.gui_speed.value) - (time.perf_counter() - started)))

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
            reference = self.store.reference(f)
            groups = shown.groups if shown is not None else None
            wrong = mistakes(f.ids, groups, reference) if layer != CORRECTED else np.zeros(f.n, bool)
            self.view.draw(Drawing(
                positions=f.positions, angles=f.angles, ids=f.ids, colours=group_colours(f.ids, groups),
                mistakes=wrong, selected=np.array([p in self.selected for p in f.ids], bool).reshape(f.n),
                edges=self.edges(f), show_ids=bool(self.gui_ids.value), show_body=bool(self.gui_body.value)))
            since = f.time - self.dataset.frames[0].time
            self.gui_frame_info.content = (f"**Frame {self.index + 1} / {len(self.dataset)}** · t = {since:.1f} s · "
                                           f"{f.n} people" + (" · corrected" if self.store.correction(f.key) else ""))
            self.draw_selection()
            self.draw_metrics()

    def edges(self, f: Frame) -> np.ndarray:
        """(E, 3) pairs i < j with their affinity, those at least the slider's value."""
        source = self.gui_edges.value
        if source == NO_EDGES or f.n < 2:
            return np.zeros((0, 3))
        a = self.annotation(source, f)
        if a is None or a.affinities is None:
            return np.zeros((0, 3))
        i, j = np.triu_indices(f.n, 1)
        w = a.affinities[i, j]
        keep = w >= float(self.gui_min_affinity.value)
        return np.c_[i[keep], j[keep], w[keep]]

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
        if any((layer, f.key) not in self.cache for f in frames):
            return "All frames: computing…"
        truths = [self.store.reference(f) for f in frames]
        detections = [self.cache[(layer, f.key)].groups for f in frames]
        s1, s2 = score(truths, detections, EXACT), score(truths, detections, LENIENT)
        text = (f"All {len(frames)} labelled frames: T=1 F1 **{s1.f1:.3f}** (P {s1.precision:.2f}, R {s1.recall:.2f})"
                f" · T=2/3 F1 **{s2.f1:.3f}**")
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
