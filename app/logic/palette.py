"""How people look in the page: their colours, their size and the legend as data, shared by the viser
scene (app/page/scene.py) and `dante render` (app/logic/render.py); importing this loads neither viser nor OpenCV."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dante.frames import Groups, real_groups

BODY_RADIUS = 0.18  # metres: a person's disc, in the page and in `dante render`

# Group colours: six of the Okabe-Ito palette (distinct under the common colour-vision deficiencies:
# all but its black and vermillion) and four of Paul Tol's muted ones (wine, olive, indigo, teal); none is
# grey (alone) or vermillion (the wrong-group mark). The strongest come first, since a frame's first groups
# take them; the light sky blue and yellow come last. All are sRGB: app/page/scene.py converts them for three.js.
PALETTE = np.array([(230, 159, 0), (0, 114, 178), (0, 158, 115), (204, 121, 167), (136, 34, 85),
                    (153, 153, 51), (51, 34, 136), (68, 170, 153), (86, 180, 233), (240, 228, 66)], np.uint8)
ALONE = (160, 160, 160)  # a neutral grey no group colour resembles
ROBOT = (40, 40, 40)
HEAD = (25, 25, 25)  # head arrows: a dark tone that stands out on every group colour
BODY = (110, 110, 110)  # body arrows: lighter and lower than the head's
MISTAKE = (213, 94, 0)  # vermillion, kept out of the palette: people whose group is wrong
SELECTED = (20, 20, 20)
EDGE = (70, 70, 70)  # an edge of affinity 1; weaker ones are thinner and more transparent
SCALE_BAR = (30, 30, 30)
GRID_MINOR, GRID_MAJOR = (225, 225, 225), (195, 195, 195)  # floor lines every half metre, every metre
STRIP = {"unreviewed": (215, 215, 215), "carried": (150, 200, 175), "reviewed": (0, 120, 80),
         "disagrees": MISTAKE, "current": (20, 20, 20)}
EDGE_LOW = (200, 200, 200)  # how a weak edge looks in the legend


def group_colours(ids: Sequence[str], groups, palette_index: dict[frozenset, int] | None = None) -> np.ndarray:
    """(N, 3) colours: grey for people alone, else the palette colour of their group (given by
    `palette_index`, else in the order of the groups)."""
    colours = np.tile(np.array(ALONE, np.uint8), (len(ids), 1))
    index = {pid: k for k, pid in enumerate(ids)}
    real = real_groups(groups)
    for k, g in enumerate(real):
        c = palette_index.get(frozenset(g), k) if palette_index is not None else k
        colours[[index[p] for p in g]] = PALETTE[c % len(PALETTE)]
    return colours


LABEL_DISTANCE = 0.42  # metres from a person's centre to their id's centre
LABEL_DIRECTIONS = 12  # candidate directions around a person for their id


def label_positions(positions: np.ndarray, heads: np.ndarray) -> np.ndarray:
    """(N, 2) floor positions for the people's ids, each around its person on the side farthest from
    the other people, the ids placed before it and its own head arrow (greedy, the most crowded first),
    so that in dense scenes ids neither overlap each other nor hide a person."""
    n = len(positions)
    out = np.zeros((n, 2))
    if n == 0:
        return out
    turns = np.linspace(0, 2 * np.pi, LABEL_DIRECTIONS, endpoint=False)
    directions = np.c_[np.cos(turns), np.sin(turns)]  # (K, 2)
    gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.eye(n) * 1e9
    order = np.argsort(gaps.min(axis=1))  # the most crowded person first: they have the fewest good sides
    for i, k in enumerate(order):
        spots = positions[k] + LABEL_DISTANCE * directions  # (K, 2)
        near_people = _nearest(spots, np.delete(positions, k, axis=0))
        near_ids = _nearest(spots, out[order[:i]])  # the ids placed so far
        facing = directions @ np.array([np.cos(heads[k]), np.sin(heads[k])])  # 1: on the head arrow
        score = np.minimum(near_people - BODY_RADIUS, near_ids / 2) - 0.15 * np.maximum(facing, 0)
        out[k] = spots[int(np.argmax(score))]
    return out


def _nearest(spots: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K,) distance from each spot to the nearest of `points` (far where there are none)."""
    if not len(points):
        return np.full(len(spots), 9.0)
    return np.linalg.norm(spots[:, None] - points[None], axis=-1).min(axis=1)


@dataclass(frozen=True)
class LegendRow:
    kind: str  # "swatch" (a group colour), "ring" (a mark), "arrow" or "edges"
    text: str
    rgb: tuple[int, int, int]  # sRGB


def legend_rows(groups: Groups | None, palette_index: dict[frozenset, int], has_body: bool,
                group_ids: dict[frozenset, int] | None = None) -> list[LegendRow]:
    """The legend of a frame's picture: its groups (their colours, their ids as the exports give them
    where `group_ids` knows them, and sizes), alone, the wrong-group mark, the arrows (the body's only
    where the data has body angles) and the edges."""
    rows = []
    real = real_groups(groups)

    def order(g) -> tuple[int, int]:  # the strongest colours first; in a crowd (more groups than colours) by group
        c = palette_index.get(frozenset(g), 0)  # id, whose colours vary from one to the next (not colour 0's first)
        return (c, 0) if len(real) <= len(PALETTE) else ((group_ids or {}).get(frozenset(g), 1 << 30), c)

    for g in sorted(real, key=order):
        c = palette_index.get(frozenset(g))
        if c is not None:
            known = (group_ids or {}).get(frozenset(g))
            name = f"group {known}: {len(g)} people" if known is not None else f"group of {len(g)}"
            rows.append(LegendRow("swatch", name, rgb(PALETTE[c % len(PALETTE)])))
    rows += [LegendRow("swatch", "alone", ALONE), LegendRow("ring", "wrong group", MISTAKE),
             LegendRow("arrow", "head", HEAD)]
    if has_body:
        rows.append(LegendRow("arrow", "body", BODY))
    rows.append(LegendRow("edges", "affinity low / high", EDGE))
    return rows


def rgb(values: Sequence[int]) -> tuple[int, int, int]:
    r, g, b = (int(v) for v in values)
    return (r, g, b)
