"""What every viewer page shares: one Tab per browser tab (its own controls, scene and camera), errors
as notifications, the layers folder, the views and the camera.

The server-wide App keeps what tabs share and makes a Tab for each client that connects, so each tab
has its own frame, selection and layers (viser's client.gui and client.scene), while changes to the
shared data reach every tab.
"""

from __future__ import annotations

import functools
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from annotators.base import Annotation, Annotator
from annotators.human.labels import ProjectLabels
from annotators.names import MODEL
from app.logic.palette import group_colours
from app.logic.text import plain
from app.page.icons import share_icon_zip
from app.page.overlays import PAGE_HTML, ScaleBar
from app.page.scene import Drawing, SceneView, configure_lights
from dante.errors import UserError
from dante.frames import Frame, Groups

NO_EDGES = "None"
VIEWS = ("Top-down", "3D")
TOP_DOWN_FOV = np.deg2rad(6)  # a far camera with a narrow field: nearly orthographic
STRIP_ROOM = 0.3  # metres below the people kept in view (the scale bar sits over the lower left)
TOP_DOWN_MARGIN = 1.2  # metres around the people in the top-down view
PANEL_SHIFT = 0.22  # of the framed width: moves the people left, out from under the control panel
def camera_pose(lo: np.ndarray, hi: np.ndarray, mode: str):
    """Position, look-at and vertical field of view that frame the box lo..hi left of the control panel.
    Top-down: from far above with a narrow field, so people away from the centre stay upright discs."""
    lo = np.array([lo[0], lo[1] - STRIP_ROOM])
    centre = (lo + hi) / 2
    width, depth = float(hi[0] - lo[0]) + 2 * TOP_DOWN_MARGIN, float(hi[1] - lo[1]) + 2 * TOP_DOWN_MARGIN
    size = max(width * (1 + 2 * PANEL_SHIFT) / 1.5, depth, 3.0)  # a canvas about 1.5 times wider than tall
    x = centre[0] + PANEL_SHIFT * width
    if mode == "Top-down":
        height = size / (2 * np.tan(TOP_DOWN_FOV / 2))
        return (x, centre[1] - 1e-3, height), (x, centre[1], 0.0), TOP_DOWN_FOV
    return (x, centre[1] - 0.95 * size, 0.7 * size), (x, centre[1] + 0.1 * size, 0.4), np.deg2rad(45)


class Tab:
    """One browser tab: its controls (client.gui), its scene (client.scene) and its camera."""

    def __init__(self, app: App, client: viser.ClientHandle):
        self.app, self.client, self.gui = app, client, client.gui
        self.lock = threading.RLock()
        self.view_mode = VIEWS[0]
        self.view = SceneView(client, self.guarded(self.on_person_click),
                              on_floor_click=self.guarded(self.on_floor_click),
                              on_person_drop=self.guarded(self.on_person_drop) if self.takes_drops else None,
                              peers=self.side_views)
        lo, hi = app.extent()
        self.view.draw_floor(lo, hi)
        self.gui.configure_theme(control_width="large")
        self.gui.set_panel_label(app.title)
        self.gui.add_html(PAGE_HTML)
        self.scale_bar = ScaleBar(client)

    # -- errors never reach the page as tracebacks ------------------------------------------------

    def notify(self, title: str, body: str, color: str = "blue", stays: bool = False) -> None:
        """A notification that closes after 6 s, or `stays` until the user closes it."""
        self.client.add_notification(title, body, auto_close_seconds=None if stays else 6.0,  # type: ignore[call-overload]
                                     color=color)

    def guarded(self, fn: Callable) -> Callable:
        """Wrap a callback: any error becomes a notification naming it; the server keeps running."""
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except UserError as e:  # the user's to fix (a format that cannot hold these ids): no traceback
                self.notify("That did not work", str(e), "red")
            except Exception as e:  # a bug: shown to the user, logged in full for the developer
                traceback.print_exc(file=sys.stderr)
                self.notify("That did not work", f"{e.__class__.__name__}: {e}", "red")
        return wrapper

    # -- to be provided ---------------------------------------------------------------------------

    def draw(self) -> None:
        raise NotImplementedError

    def on_person_click(self, index: int, modifier: str | None) -> None:
        pass

    takes_drops = False  # whether people can be dragged (a drag on a person then never turns the camera)

    def side_views(self) -> Sequence[SceneView]:
        """The views drawn beside the main one on this tab's canvas (the Compare tab's)."""
        return ()

    def on_person_drop(self, index: int, where: tuple[float, float]) -> None:
        pass

    # -- layers -----------------------------------------------------------------------------------

    def build_layers_gui(self, names: Sequence[str], default: str, show_ids: bool = True,
                         has_body: bool = True) -> None:
        gui = self.gui
        edge_names = [name for name, a in self.app.layers.items() if a.has_affinities] + [NO_EDGES]
        self.gui_layer = gui.add_dropdown("Colour by", list(names), initial_value=default)
        self.gui_layer.on_update(self.guarded(lambda _: self.on_layer()))
        default_edges = self.app.model if self.app.model in edge_names else edge_names[0]
        self.gui_edges = gui.add_dropdown("Edges from", edge_names, initial_value=default_edges)
        self.gui_edges.on_update(self.guarded(lambda _: self.draw()))
        self.gui_min_affinity = gui.add_slider("Hide edges below", 0.0, 1.0, 0.05, 0.3)
        self.gui_min_affinity.on_update(self.guarded(lambda _: self.draw()))
        self.gui_ids = gui.add_checkbox("Show ids", show_ids)
        self.gui_ids.on_update(self.guarded(lambda _: self.draw()))
        self.gui_marker = gui.add_slider("Marker size", 0.4, 2.0, 0.1, 1.0,
                                         hint="the people's discs, smaller for dense scenes")
        self.gui_marker.on_update(self.guarded(lambda _: self.draw()))
        self.gui_body = gui.add_checkbox("Show body orientation", has_body, disabled=not has_body,
                                         hint=None if has_body else "this data has head angles only")
        self.gui_body.on_update(self.guarded(lambda _: self.draw()))
        self.gui_view = gui.add_button_group("View", list(VIEWS))
        self.gui_view.on_click(self.guarded(lambda e: self.set_view(e.target.value)))
        self.gui_reset = gui.add_button("Reset view", icon=viser.Icon.FOCUS_CENTERED,
                                        hint="frame the people again, top-down or 3D as chosen (Home)")
        self.gui_reset.on_click(self.guarded(lambda _: self.set_view(self.view_mode)))
        notes = getattr(self.app, "layer_notes", [])
        if notes:
            gui.add_markdown("\n".join(f"- {plain(note)}" for note in notes))

    def on_layer(self) -> None:
        self.draw()

    def on_floor_click(self) -> None:
        """A click on empty floor (nobody hit)."""

    def edges(self, frame: Frame, annotation: Annotation | None) -> np.ndarray:
        """(E, 3) pairs i < j with their affinity, those at least the slider's value."""
        if annotation is None or annotation.affinities is None or frame.n < 2:
            return np.zeros((0, 3))
        i, j = np.triu_indices(frame.n, 1)
        w = annotation.affinities[i, j]
        keep = w >= float(self.gui_min_affinity.value)
        return np.c_[i[keep], j[keep], w[keep]]

    def draw_frame(self, frame: Frame, shown: Groups | None, wrong: np.ndarray, edge_annotation: Annotation | None,
                   selected: Sequence[str] = (), view: SceneView | None = None,
                   palette: dict[frozenset, int] | None = None) -> None:
        """Redraw a view for one frame: colours from `shown`, marks on the people whose group is wrong."""
        (view or self.view).draw(Drawing(
            positions=frame.positions, angles=frame.angles, ids=frame.ids,
            colours=group_colours(frame.ids, shown, palette), mistakes=wrong,
            selected=np.array([p in selected for p in frame.ids], bool).reshape(frame.n),
            edges=self.edges(frame, edge_annotation),
            robots=np.array([p in self.app.robots for p in frame.ids], bool).reshape(frame.n),
            show_ids=bool(self.gui_ids.value), show_body=bool(self.gui_body.value),
            marker=float(self.gui_marker.value)))

    # -- camera -----------------------------------------------------------------------------------

    def set_view(self, mode: str) -> None:
        self.view_mode = mode
        position, look_at, fov = camera_pose(*self.app.extent(self), mode)
        with self.client.atomic():
            self.client.camera.fov = fov
            self.client.camera.position = position
            self.client.camera.look_at = look_at


class App:
    """What all tabs of one server share; makes a Tab for each client that connects."""

    store: ProjectLabels | None = None  # the labels the page saves (a live page has none)

    def __init__(self, server: viser.ViserServer, layers: dict[str, Annotator], title: str,
                 robots: Sequence[str] = (), model: str = MODEL):
        share_icon_zip()  # before any button is made
        self.server, self.layers, self.title = server, layers, title
        self.robots, self.model = set(robots), model
        self.tabs: dict[int, Any] = {}  # the subclass's own Tab subclass
        self.lock = threading.RLock()
        configure_lights(server)
        self._initial_camera()
        server.on_client_connect(self._connect)
        server.on_client_disconnect(lambda client: self.tabs.pop(client.client_id, None))

    def extent(self, tab: Tab | None = None) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def make_tab(self, client: viser.ClientHandle) -> Tab:
        raise NotImplementedError

    def _initial_camera(self) -> None:
        position, look_at, fov = camera_pose(*self.extent(), VIEWS[0])
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.fov = position, look_at, fov
        cam.up = (0.0, 0.0, 1.0)

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            tab = self.make_tab(client)
        except Exception:
            traceback.print_exc(file=sys.stderr)
            client.add_notification("The page could not be built", "See the viewer's log.", color="red")
            return
        with self.lock:
            self.tabs[client.client_id] = tab
        tab.set_view(tab.view_mode)

    def each_tab(self, fn: Callable[[Any], None]) -> None:
        """fn(tab) for every open tab; one tab's failure (it may just have closed) spares the others."""
        with self.lock:
            tabs = list(self.tabs.values())
        for tab in tabs:
            try:
                fn(tab)
            except Exception:
                traceback.print_exc(file=sys.stderr)

    def stop(self) -> None:
        pass
