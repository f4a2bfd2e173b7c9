"""The 3D scene of the viewer: floor, people, orientation arrows, ids, marks and affinity edges.

People, marks and edges are batched meshes (one draw call each, flat Python cost with crowd size);
orientation arrows are one node per kind; ids are a pool of labels.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import viser

BODY_RADIUS = 0.18  # metres
BODY_HEIGHT = 1.2
HEAD_Z = 1.45  # where the head arrow starts
BODY_Z = 0.85  # where the body arrow starts
EDGE_Z = 1.0
ALONE = (175, 175, 175)
ROBOT = (40, 40, 40)
MISTAKE = (230, 30, 30)
SELECTED = (255, 200, 0)
PALETTE = np.array([  # group colours; no reds, which mark mistakes
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194),
    (23, 190, 207), (188, 189, 34), (57, 59, 121), (99, 121, 57), (140, 109, 49), (123, 65, 115),
    (82, 84, 163), (0, 128, 128), (255, 187, 120), (152, 223, 138)], dtype=np.uint8)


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


def group_colours(ids: Sequence[str], groups) -> np.ndarray:
    """(N, 3) colours: grey for people alone, else a colour that follows the group's first member id."""
    colours = np.tile(np.array(ALONE, np.uint8), (len(ids), 1))
    if groups is None:
        return colours
    index = {pid: k for k, pid in enumerate(ids)}
    for g in groups:
        if len(g) > 1:
            colours[[index[p] for p in g]] = PALETTE[zlib.crc32(min(g).encode()) % len(PALETTE)]
    return colours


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


def configure_lights(server: viser.ViserServer) -> None:
    server.scene.configure_environment_map(None)  # the HDRI map stalls software-GL browsers for seconds
    server.scene.add_light_hemisphere("/light", sky_color=(255, 255, 255), ground_color=(120, 120, 120),
                                      intensity=2.2)


class SceneView:
    """Owns the nodes of one view of the scene under `prefix`, shifted by `offset` metres along x, and
    redraws them from a Drawing. Several views side by side compare methods on one frame."""

    def __init__(self, server: viser.ViserServer, on_person_click: Callable[[int, str | None], None],
                 prefix: str = "/main", offset: float = 0.0, title: str = ""):
        self.server = server
        self.scene = server.scene
        self.prefix = prefix
        self.on_person_click = on_person_click
        self.n = -1
        self.n_edges = -1
        self.labels: list = []
        self.bodies = self.marks = self.selection = self.edges = None
        self.root = self.scene.add_frame(prefix, show_axes=False, position=(offset, 0.0, 0.0))
        self.heads = self.scene.add_arrows(f"{prefix}/people/heads", np.zeros((0, 2, 3)), (0, 0, 0),
                                           shaft_radius=0.025, head_radius=0.06, head_length=0.12)
        self.torsos = self.scene.add_arrows(f"{prefix}/people/bodies", np.zeros((0, 2, 3)), (90, 90, 90),
                                            shaft_radius=0.02, head_radius=0.05, head_length=0.1)
        self.title = self.scene.add_label(f"{prefix}/title", title, anchor="bottom-center", font_screen_scale=1.4,
                                          visible=bool(title))
        self.grid = None

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = value

    def draw_floor(self, lo: np.ndarray, hi: np.ndarray) -> None:
        centre, size = (lo + hi) / 2, np.maximum(hi - lo, 4.0) * 3
        self.grid = self.scene.add_grid(f"{self.prefix}/floor", width=float(np.ceil(size[0])),
                                        height=float(np.ceil(size[1])), cell_size=0.5, section_size=1.0,
                                        position=(*centre, 0.0), shadow_opacity=0.0)
        self.title.position = (float(centre[0]), float(hi[1]) + 0.8, 0.0)

    def _rebuild(self, n: int) -> None:
        """(Re)create the per-person batched meshes for n people (names keep their place in the tree)."""
        zeros, ident = np.zeros((n, 3), np.float32), np.tile([1.0, 0, 0, 0], (n, 1))
        v, f = cylinder_mesh(BODY_RADIUS, BODY_HEIGHT)
        self.bodies = self.scene.add_batched_meshes_simple(f"{self.prefix}/people/body", v, f, ident, zeros,
                                                           batched_colors=np.zeros((n, 3), np.uint8), lod="off")
        for modifier in (None, "shift"):  # a callback only hears clicks with its own modifier
            self.bodies.on_click(lambda e: self.on_person_click(int(e.instance_index), e.modifier), modifier=modifier)
        v, f = ring_mesh(BODY_RADIUS + 0.05, BODY_RADIUS + 0.13)
        self.marks = self.scene.add_batched_meshes_simple(f"{self.prefix}/people/mistakes", v, f, ident, zeros,
                                                          batched_scales=np.zeros(n), batched_colors=MISTAKE,
                                                          lod="off", cast_shadow=False, receive_shadow=False)
        v, f = ring_mesh(BODY_RADIUS + 0.15, BODY_RADIUS + 0.24)
        self.selection = self.scene.add_batched_meshes_simple(f"{self.prefix}/people/selected", v, f, ident, zeros,
                                                              batched_scales=np.zeros(n), batched_colors=SELECTED,
                                                              lod="off", cast_shadow=False, receive_shadow=False)
        self.n = n

    def draw_people(self, d: Drawing) -> None:
        n = len(d.ids)
        if n != self.n:
            self._rebuild(n)
        z = np.zeros((n, 1), np.float32)
        self.bodies.batched_positions = np.c_[d.positions, z].astype(np.float32)
        colours = d.colours.copy()
        if d.robots is not None:
            colours[d.robots] = ROBOT
        self.bodies.batched_colors = colours
        self.marks.batched_positions = np.c_[d.positions, z + 0.01].astype(np.float32)
        self.marks.batched_scales = d.mistakes.astype(np.float32)
        self.selection.batched_positions = np.c_[d.positions, z + 0.02].astype(np.float32)
        self.selection.batched_scales = d.selected.astype(np.float32)
        self.draw_arrows(d)
        self.draw_ids(d)

    def draw_arrows(self, d: Drawing) -> None:
        def arrows(angle: np.ndarray, z: float, length: float) -> np.ndarray:
            start = np.c_[d.positions, np.full(len(angle), z)]
            end = start + np.c_[np.cos(angle), np.sin(angle), np.zeros(len(angle))] * length
            return np.stack([start, end], axis=1).astype(np.float32)

        self.heads.points = arrows(d.angles[:, 0], HEAD_Z, 0.55)
        self.heads.colors = (d.colours * 0.55).astype(np.uint8)
        has_body = d.show_body and d.angles.shape[1] > 1
        self.torsos.visible = has_body
        if has_body:
            self.torsos.points = arrows(d.angles[:, 1], BODY_Z, 0.45)

    def draw_ids(self, d: Drawing) -> None:
        for k in range(len(self.labels), len(d.ids)):
            self.labels.append(self.scene.add_label(f"{self.prefix}/ids/{k}", "", anchor="bottom-center",
                                                    font_screen_scale=0.8))
        for k, label in enumerate(self.labels):
            show = d.show_ids and k < len(d.ids)
            label.visible = show
            if show:
                label.text = d.ids[k]
                label.position = (float(d.positions[k, 0]), float(d.positions[k, 1]), BODY_HEIGHT + 0.35)

    def draw_edges(self, edges: np.ndarray, positions: np.ndarray) -> None:
        """Edges (E, 3) of (i, j, affinity) as bars whose width and opacity follow the affinity."""
        e = len(edges)
        if e != self.n_edges:
            if self.edges is not None:
                self.edges.remove()
            v, f = box_mesh()
            self.edges = self.scene.add_batched_meshes_simple(
                f"{self.prefix}/edges", v, f, np.tile([1.0, 0, 0, 0], (e, 1)), np.zeros((e, 3)),
                batched_colors=(40, 40, 40), batched_opacities=np.ones(e), lod="off", cast_shadow=False,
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
        with self.server.atomic():
            self.draw_people(d)
            self.draw_edges(d.edges, d.positions)
