"""What every viewer page shares: the scene, the layers, the camera, and errors as notifications.

GUI handles are server-wide, so every open tab shows the same state.
"""

from __future__ import annotations

import functools
import sys
import threading
import traceback
from collections.abc import Callable, Sequence

import numpy as np
import viser

from annotators.base import Annotation, Annotator
from dante.frames import Frame, Groups
from dante.metrics import EXACT, LENIENT, frame_f1

from .scene import Drawing, SceneView, configure_lights, group_colours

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
    return np.array([a.get(p) != b.get(p) for p in ids], bool).reshape(len(ids))


def f1_line(truth: Groups, detected: Groups) -> str:
    return " · ".join(f"{name} F1 {frame_f1(truth, detected, T):.2f}"
                      for name, T in (("T=1", EXACT), ("T=2/3", LENIENT)))


class Page:
    """Base of the dataset and live pages."""

    default_layer = "DANTE"

    def __init__(self, server: viser.ViserServer, layers: dict[str, Annotator], title: str,
                 robots: Sequence[str] = ()):
        self.server = server
        self.layers = layers
        self.robots = set(robots)
        self.lock = threading.RLock()
        self.view_mode = VIEWS[0]
        configure_lights(server)
        self.view = SceneView(server, self.guarded(self.on_person_click))
        lo, hi = self.extent()
        self.view.draw_floor(lo, hi)
        server.gui.configure_theme(control_width="large")
        server.gui.set_panel_label(title)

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

    # -- to be provided ---------------------------------------------------------------------------

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def draw(self) -> None:
        raise NotImplementedError

    def on_person_click(self, index: int, modifier: str | None) -> None:
        pass

    # -- layers -----------------------------------------------------------------------------------

    def build_layers_gui(self, with_corrected: bool, show_ids: bool = True) -> None:
        gui = self.server.gui
        names = list(self.layers) + ([CORRECTED] if with_corrected else [])
        edge_names = [name for name, a in self.layers.items() if a.has_affinities] + [NO_EDGES]
        default = self.default_layer if self.default_layer in names else names[0]
        with gui.add_folder("Layers"):
            self.gui_layer = gui.add_dropdown("Colour by", names, initial_value=default)
            self.gui_layer.on_update(self.guarded(lambda e: self.draw()))
            self.gui_edges = gui.add_dropdown("Edges from", edge_names,
                                              initial_value=default if default in edge_names else edge_names[0])
            self.gui_edges.on_update(self.guarded(lambda e: self.draw()))
            self.gui_min_affinity = gui.add_slider("Hide edges below", 0.0, 1.0, 0.05, 0.3)
            self.gui_min_affinity.on_update(self.guarded(lambda e: self.draw()))
            self.gui_ids = gui.add_checkbox("Show ids", show_ids)
            self.gui_ids.on_update(self.guarded(lambda e: self.draw()))
            self.gui_body = gui.add_checkbox("Show body orientation", True)
            self.gui_body.on_update(self.guarded(lambda e: self.draw()))
            self.gui_view = gui.add_button_group("View", list(VIEWS))
            self.gui_view.on_click(self.guarded(lambda e: self.set_view(e.target.value)))

    def edges(self, frame: Frame, annotation: Annotation | None) -> np.ndarray:
        """(E, 3) pairs i < j with their affinity, those at least the slider's value."""
        if annotation is None or annotation.affinities is None or frame.n < 2:
            return np.zeros((0, 3))
        i, j = np.triu_indices(frame.n, 1)
        w = annotation.affinities[i, j]
        keep = w >= float(self.gui_min_affinity.value)
        return np.c_[i[keep], j[keep], w[keep]]

    def draw_frame(self, frame: Frame, shown: Groups | None, reference: Groups | None,
                   edge_annotation: Annotation | None, selected: Sequence[str] = (),
                   view: SceneView | None = None) -> None:
        """Redraw a view for one frame: colours from `shown`, red rings where it differs from `reference`."""
        (view or self.view).draw(Drawing(
            positions=frame.positions, angles=frame.angles, ids=frame.ids, colours=group_colours(frame.ids, shown),
            mistakes=mistakes(frame.ids, shown, reference),
            selected=np.array([p in selected for p in frame.ids], bool).reshape(frame.n),
            edges=self.edges(frame, edge_annotation),
            robots=np.array([p in self.robots for p in frame.ids], bool).reshape(frame.n),
            show_ids=bool(self.gui_ids.value), show_body=bool(self.gui_body.value)))

    # -- camera -----------------------------------------------------------------------------------

    def camera_pose(self, mode: str):
        """Position, look-at and vertical field of view that frame the data left of the control panel."""
        lo, hi = self.extent()
        centre, size = (lo + hi) / 2, float(max(np.max(hi - lo), 3.0)) + 2.0
        x = centre[0] + PANEL_SHIFT * size
        if mode == "Top-down":
            height = size / (2 * np.tan(TOP_DOWN_FOV / 2))
            return (x, centre[1] - 1e-3, height), (x, centre[1], 0.0), TOP_DOWN_FOV
        return (x, centre[1] - 1.1 * size, 0.75 * size), (x, centre[1], 0.6), np.deg2rad(50)

    def start_camera(self) -> None:
        self._set_initial_camera()
        self.server.on_client_connect(self._apply_view)

    def _set_initial_camera(self) -> None:
        position, look_at, fov = self.camera_pose(self.view_mode)
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.fov = position, look_at, fov
        cam.up = (0.0, 0.0, 1.0)

    def _apply_view(self, client: viser.ClientHandle) -> None:
        position, look_at, fov = self.camera_pose(self.view_mode)
        with client.atomic():
            client.camera.fov = fov
            client.camera.position = position
            client.camera.look_at = look_at

    def set_view(self, mode: str) -> None:
        self.view_mode = mode
        self._set_initial_camera()
        for client in self.server.get_clients().values():
            self._apply_view(client)
