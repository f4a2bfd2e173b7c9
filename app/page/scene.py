"""The 3D scene of the viewer: floor, people, orientation arrows, ids, marks and affinity edges (what
stays on screen whatever the camera does is app/page/overlays.py).

A SceneView draws into one scene (a tab's own, or the server's shared one for every tab); people,
marks and edges are batched meshes (one draw call each, flat Python cost with crowd size), arrows are
one node per kind, ids a pool of labels.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from app.logic.palette import (
    BODY,
    BODY_RADIUS,
    EDGE,
    EDGE_LOW,
    GRID_MAJOR,
    GRID_MINOR,
    HEAD,
    MISTAKE,
    ROBOT,
    SELECTED,
    LegendRow,
    label_positions,
)

BODY_HEIGHT = 1.2
HEAD_Z = 1.45  # where the head arrow starts
BODY_Z = 0.85  # where the body arrow starts
EDGE_Z = 1.0
def scene_rgb(rgb) -> np.ndarray:
    """uint8 values to hand viser for the sRGB colours `rgb` (..., 3). three.js takes a scene colour as
    linear light and encodes it to sRGB on screen, so an sRGB value handed over as it is comes out lighter
    and shifted in hue (vermillion turned gold, beside the palette's orange); the legend and `dante
    render` use the sRGB values themselves."""
    v = np.asarray(rgb, float) / 255
    linear = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return np.round(linear * 255).astype(np.uint8)


def cylinder_mesh(radius: float, height: float, segments: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder standing on z = 0."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.c_[radius * np.cos(a), radius * np.sin(a)]
    vertices = np.r_[np.c_[ring, np.zeros(segments)], np.c_[ring, np.full(segments, height)],
                     [[0, 0, 0], [0, 0, height]]].astype(np.float32)
    k = np.arange(segments)
    nxt = (k + 1) % segments
    bottom, top = 2 * segments, 2 * segments + 1
    faces = np.r_[np.c_[k, nxt, k + segments], np.c_[nxt, nxt + segments, k + segments],
                  np.c_[np.full(segments, bottom), nxt, k], np.c_[np.full(segments, top), k + segments, nxt + segments]]
    return vertices, faces.astype(np.int32)


def ray_meets_body(origin, direction, positions: np.ndarray, size: float = 1.0, margin: float = 0.05) -> bool:
    """Whether a ray (world frame) meets one of the upright bodies standing at `positions` (N, 2), each
    BODY_RADIUS wide and BODY_HEIGHT tall times `size`, give or take `margin` metres: it does exactly
    when the part of the ray between the bodies' top and the floor passes that close to a centre."""
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    if not len(positions):
        return False
    top = BODY_HEIGHT * size
    if abs(d[2]) > 1e-9:
        t = np.sort([(top - o[2]) / d[2], -o[2] / d[2]])
    else:  # level: the whole ray where it runs at body height, else nowhere
        t = np.array([0.0, 1e4]) if 0 <= o[2] <= top else np.array([-1.0, -1.0])
    t = np.clip(t, 0.0, None)
    a, b = o[:2] + t[0] * d[:2], o[:2] + t[1] * d[:2]  # the ray's stretch at body height, seen from above
    ab = b - a
    along = np.clip((positions - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    nearest = a + along[:, None] * ab
    return bool((np.linalg.norm(positions - nearest, axis=1) <= BODY_RADIUS * size + margin).any())


def ring_mesh(inner: float, outer: float, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A flat annulus on z = 0, visible from above."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    vertices = np.r_[np.c_[inner * np.cos(a), inner * np.sin(a)], np.c_[outer * np.cos(a), outer * np.sin(a)]]
    vertices = np.c_[vertices, np.zeros(2 * segments)].astype(np.float32)
    k = np.arange(segments)
    nxt = (k + 1) % segments
    faces = np.r_[np.c_[k, k + segments, nxt], np.c_[nxt, k + segments, nxt + segments]]
    return vertices, faces.astype(np.int32)


def box_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A unit box centred on the origin."""
    v = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int32)
    return v, f


def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(N, 4) wxyz rotations about +z."""
    return np.c_[np.cos(yaw / 2), np.zeros((len(yaw), 2)), np.sin(yaw / 2)]


@dataclass
class Drawing:
    """Everything the scene shows for one frame."""

    positions: np.ndarray  # (N, 2)
    angles: np.ndarray  # (N, A) head, then body
    ids: Sequence[str]
    colours: np.ndarray  # (N, 3) uint8
    mistakes: np.ndarray  # (N,) bool
    selected: np.ndarray  # (N,) bool
    edges: np.ndarray  # (E, 3): i, j, affinity
    robots: np.ndarray | None = None  # (N,) bool: agents drawn as robots
    show_ids: bool = True
    show_body: bool = True
    marker: float = 1.0  # the people's discs and rings, times their usual size


def configure_lights(server: viser.ViserServer) -> None:
    server.scene.configure_environment_map(None)  # the HDRI map stalls software-GL browsers for seconds
    server.scene.configure_default_lights(cast_shadow=False)  # shadows halve the frame rate of software GL
    server.scene.add_light_hemisphere("/light", sky_color=(200, 200, 200), ground_color=(90, 90, 90),
                                      intensity=0.9)


class SceneView:
    """Owns the nodes of one view under `prefix` in the scene of `target` (a client, or the server for
    all clients), shifted by `offset` (x, y) metres, and redraws them from a Drawing. Several views side
    by side compare methods on one frame."""

    def __init__(self, target, on_person_click: Callable[[int, str | None], None], prefix: str = "/main",
                 offset: tuple[float, float] = (0.0, 0.0), title: str = "",
                 on_floor_click: Callable[[], None] | None = None,
                 on_person_drop: Callable[[int, tuple[float, float]], None] | None = None,
                 peers: Callable[[], Sequence[SceneView]] = tuple):
        self.target = target
        self.offset = offset
        self.scene = target.scene
        self.prefix = prefix
        self.on_person_click = on_person_click
        self.on_floor_click = on_floor_click  # a click that hits nobody (clears the selection)
        self.on_person_drop = on_person_drop  # a person dragged and let go: their index, where on the floor
        self.peers = peers  # the other views on this canvas (side by side): a click on their people is no floor click
        self.n = -1
        self.n_edges = -1
        self.labels: list = []
        # the batched meshes, made for the first frame drawn and whenever the number of people changes
        self.bodies: Any = None
        self.marks: Any = None
        self.selection: Any = None
        self.edges: Any = None
        self.drawn = (np.zeros((0, 2)), 1.0)  # the people's floor positions in this view and their size, as drawn
        if on_floor_click is not None:  # a click on the canvas that meets nobody's body is a click on the floor
            self.scene.on_click()(self._clicked)
        self.root = self.scene.add_frame(prefix, show_axes=False, position=(offset[0], offset[1], 0.0))
        self.heads = self.scene.add_arrows(f"{prefix}/people/heads", np.zeros((0, 2, 3)), scene_rgb(HEAD),
                                           shaft_radius=0.03, head_radius=0.075, head_length=0.14)
        self.torsos = self.scene.add_arrows(f"{prefix}/people/bodies", np.zeros((0, 2, 3)), scene_rgb(BODY),
                                            shaft_radius=0.02, head_radius=0.05, head_length=0.1)
        self.title = self.scene.add_label(f"{prefix}/title", title, anchor="bottom-center", font_screen_scale=1.6,
                                          visible=bool(title))

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = value

    def draw_floor(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Floor lines every half metre (darker every metre) around the people: plain line segments, which
        software-GL browsers draw in a fraction of the time of a shader grid."""
        centre, size = (lo + hi) / 2, np.maximum(hi - lo, 4.0) * 3
        x0, y0 = np.floor(centre - size / 2)
        x1, y1 = np.ceil(centre + size / 2)
        for step, colour, name in ((0.5, GRID_MINOR, "minor"), (1.0, GRID_MAJOR, "major")):
            xs, ys = np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step)
            if step < 1.0:  # the major lines are drawn on their own
                xs, ys = xs[np.abs(xs % 1.0) > 1e-9], ys[np.abs(ys % 1.0) > 1e-9]
            lines = [[(x, y0, 0.0), (x, y1, 0.0)] for x in xs] + [[(x0, y, 0.0), (x1, y, 0.0)] for y in ys]
            self.scene.add_line_segments(f"{self.prefix}/floor/{name}", np.array(lines, np.float32),
                                         colour,  # lines take sRGB as it is (meshes need scene_rgb)
                                         thickness=1.5 if step == 1.0 else 1.0, thickness_units="screen")
        self.title.position = (float(centre[0]), float(hi[1]) + 0.8, 0.0)

    def _clicked(self, event) -> None:
        """Any plain click on the canvas (viser sends it after a person's own click): the floor's where the
        pointer's ray passes by every body. (A transparent plane under the people used to catch these:
        software GL shaded it over the whole canvas at every render, most of each frame's cost.)"""
        views = [self, *self.peers()]
        if self.on_floor_click is not None and not any(v.meets(event.ray_origin, event.ray_direction) for v in views):
            self.on_floor_click()

    def meets(self, origin, direction) -> bool:
        """Whether a ray (world frame) meets one of the bodies this view shows."""
        positions, size = self.drawn
        return self.visible and ray_meets_body(origin, direction, positions + np.asarray(self.offset), size)

    def _dragged(self, event) -> None:
        """A person let go of after a drag: where the pointer's ray meets the floor plane at the grab point's
        height (viser gives the pointer on a plane facing the camera, which tilts away in the 3D view)."""
        if event.phase != "end" or event.instance_index is None or self.on_person_drop is None:
            return
        camera = np.asarray(event.client.camera.position, float)
        grab, end = np.asarray(event.start_position, float), np.asarray(event.end_position, float)
        ray = end - camera
        if abs(ray[2]) < 1e-9:
            return
        floor = camera + (grab[2] - camera[2]) / ray[2] * ray
        self.on_person_drop(int(event.instance_index), (float(floor[0] - self.offset[0]),
                                                         float(floor[1] - self.offset[1])))

    def _rebuild(self, n: int) -> None:
        """(Re)create the per-person batched meshes for n people (names keep their place in the tree)."""
        zeros, ident = np.zeros((n, 3), np.float32), np.tile([1.0, 0, 0, 0], (n, 1))
        v, f = cylinder_mesh(BODY_RADIUS, BODY_HEIGHT)
        self.bodies = self.scene.add_batched_meshes_simple(f"{self.prefix}/people/body", v, f, ident, zeros,
                                                           batched_colors=np.zeros((n, 3), np.uint8), lod="off")
        for modifier in (None, "shift"):  # a callback only hears clicks with its own modifier
            self.bodies.on_click(lambda e: self.on_person_click(int(e.instance_index), e.modifier), modifier=modifier)
        if self.on_person_drop is not None:
            self.bodies.on_drag("left")(self._dragged)
        v, f = ring_mesh(BODY_RADIUS + 0.05, BODY_RADIUS + 0.15)
        self.marks = self.scene.add_batched_meshes_simple(f"{self.prefix}/people/mistakes", v, f, ident, zeros,
                                                          batched_scales=np.zeros(n), batched_colors=scene_rgb(MISTAKE),
                                                          lod="off", cast_shadow=False, receive_shadow=False)
        v, f = ring_mesh(BODY_RADIUS + 0.17, BODY_RADIUS + 0.25)
        self.selection = self.scene.add_batched_meshes_simple(
            f"{self.prefix}/people/selected", v, f, ident, zeros, batched_scales=np.zeros(n),
            batched_colors=scene_rgb(SELECTED), lod="off", cast_shadow=False, receive_shadow=False)
        self.n = n

    def draw_people(self, d: Drawing) -> None:
        n = len(d.ids)
        if n != self.n:
            self._rebuild(n)
        self.drawn = (np.asarray(d.positions, float).copy(), float(d.marker))
        z = np.zeros((n, 1), np.float32)
        self.bodies.batched_positions = np.c_[d.positions, z].astype(np.float32)
        self.bodies.batched_scales = np.full(n, d.marker, np.float32)
        colours = d.colours.copy()
        if d.robots is not None:
            colours[d.robots] = ROBOT
        self.bodies.batched_colors = scene_rgb(colours)
        self.marks.batched_positions = np.c_[d.positions, z + 0.01].astype(np.float32)
        self.marks.batched_scales = d.mistakes.astype(np.float32) * d.marker
        self.selection.batched_positions = np.c_[d.positions, z + 0.02].astype(np.float32)
        self.selection.batched_scales = d.selected.astype(np.float32) * d.marker
        self.draw_arrows(d)
        self.draw_ids(d)

    def draw_arrows(self, d: Drawing) -> None:
        def arrows(angle: np.ndarray, z: float, length: float) -> np.ndarray:
            start = np.c_[d.positions, np.full(len(angle), z)]
            end = start + np.c_[np.cos(angle), np.sin(angle), np.zeros(len(angle))] * length
            return np.stack([start, end], axis=1).astype(np.float32)

        self.heads.points = arrows(d.angles[:, 0], HEAD_Z, 0.55)
        has_body = d.show_body and d.angles.shape[1] > 1  # d.angles: (N, 1 or 2), as Frame.has_body reads them
        self.torsos.visible = has_body
        if has_body:
            self.torsos.points = arrows(d.angles[:, 1], BODY_Z, 0.45)

    def draw_ids(self, d: Drawing) -> None:
        for k in range(len(self.labels), len(d.ids)):
            self.labels.append(self.scene.add_label(f"{self.prefix}/ids/{k}", "", anchor="center-center",
                                                    font_screen_scale=0.7))
        spots = label_positions(d.positions, d.angles[:, 0]) if d.show_ids else None
        for k, label in enumerate(self.labels):
            show = spots is not None and k < len(d.ids)
            label.visible = show
            if spots is not None and show:  # on the side of the person farthest from the others and their ids
                label.text = d.ids[k]
                label.position = (float(spots[k, 0]), float(spots[k, 1]), BODY_HEIGHT + 0.3)

    def draw_edges(self, edges: np.ndarray, positions: np.ndarray) -> None:
        """Edges (E, 3) of (i, j, affinity) as bars whose width and opacity follow the affinity."""
        e = len(edges)
        if e != self.n_edges:
            if self.edges is not None:
                self.edges.remove()
            v, f = box_mesh()
            self.edges = self.scene.add_batched_meshes_simple(
                f"{self.prefix}/edges", v, f, np.tile([1.0, 0, 0, 0], (e, 1)), np.zeros((e, 3)),
                batched_colors=scene_rgb(EDGE), batched_opacities=np.ones(e), lod="off", cast_shadow=False,
                receive_shadow=False)
            self.n_edges = e
        if e == 0:
            return
        i, j, a = edges[:, 0].astype(int), edges[:, 1].astype(int), edges[:, 2]
        p, q = positions[i], positions[j]
        mid, delta = (p + q) / 2, q - p
        length = np.maximum(np.linalg.norm(delta, axis=1) - 2 * BODY_RADIUS, 0.01)
        self.edges.batched_positions = np.c_[mid, np.full(e, EDGE_Z)].astype(np.float32)
        self.edges.batched_wxyzs = yaw_quaternions(np.arctan2(delta[:, 1], delta[:, 0])).astype(np.float32)
        self.edges.batched_scales = np.c_[length, 0.015 + 0.07 * a, 0.015 + 0.07 * a].astype(np.float32)
        self.edges.batched_opacities = np.clip(0.15 + 0.85 * a, 0, 1).astype(np.float32)

    def draw(self, d: Drawing) -> None:
        with self.target.atomic():
            self.draw_people(d)
            self.draw_edges(d.edges, d.positions)


def legend_html(rows: Sequence[LegendRow]) -> str:
    """The legend's rows (app/logic/palette.py) as compact HTML for the panel."""
    def dot(rgb, ring=False):
        fill = "transparent" if ring else f"rgb{tuple(int(v) for v in rgb)}"
        edge = f"rgb{tuple(int(v) for v in rgb)}" if ring else "#333"
        return (f'<span style="display:inline-block;width:11px;height:11px;border-radius:6px;background:{fill};'
                f'border:{3 if ring else 1}px solid {edge};vertical-align:-1px"></span>')

    def bar(rgb, height):
        return (f'<span style="display:inline-block;width:16px;height:{height}px;background:rgb{tuple(rgb)};'
                'vertical-align:middle"></span>')

    marks = {"swatch": lambda r: dot(r.rgb), "ring": lambda r: dot(r.rgb, ring=True),
             "arrow": lambda r: f"{bar(r.rgb, 3 if r.rgb == HEAD else 2)}&#9656;",
             "edges": lambda r: f"{bar(EDGE_LOW, 2)}{bar(r.rgb, 5)}"}
    items = [f'<span style="white-space:nowrap">{marks[r.kind](r)} {r.text}</span>' for r in rows]  # never split
    return '<div class="dante-legend" style="font-size:12px;line-height:1.5">' + " &nbsp; ".join(items) + "</div>"


def fixes_html(selected: Sequence[str], fixes: Sequence) -> str:
    """The selected person's likeliest fixes on one line of the panel, whichever tab is open: "ID_3: 1 with
    A, B · 2 alone · 3 with C" (keys), or how to get them."""
    if len(selected) == 1 and fixes:
        text = f"{selected[0]}: " + " · ".join(f"{k} {f.label()}" for k, f in enumerate(fixes, 1))
        shown = (f"<b>{html.escape(selected[0])}</b>: "
                 + " · ".join(f"<b>{k}</b> {html.escape(f.label())}" for k, f in enumerate(fixes, 1)))
    else:
        text = (f"{len(selected)} selected: G new group, J join, X alone" if len(selected) > 1 else
                "Click a person for fixes (1–3); drag onto another to join")
        shown = html.escape(text) if selected else f'<span style="color:#777">{html.escape(text)}</span>'
    return f'<div class="dante-fixes" title="{html.escape(text)}">{shown}</div>'
