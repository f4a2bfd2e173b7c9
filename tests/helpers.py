"""Small builders shared by the tests: frames from a few numbers, synthetic scenes by size."""

from __future__ import annotations

import math
import re
from functools import cache
from typing import Any

import numpy as np

from annotators.base import Annotation, Annotator
from dante import Dataset, Frame, SyntheticConfig, generate
from dante.frames import Groups, canonical_groups


def frame_of(people, key: str = "0", groups=None) -> Frame:
    """A frame from (x, y, facing degrees[, body degrees]) tuples; ids p0, p1, ..."""
    ids = tuple(f"p{k}" for k in range(len(people)))
    xy = np.array([p[:2] for p in people], float).reshape(len(people), 2)
    angles = np.radians([list(p[2:]) for p in people]).reshape(len(people), -1)
    return Frame(key, float(key) if key.replace(".", "").isdigit() else 0.0, ids, xy, angles, groups)


def random_frame(n: int, seed: int = 0, angles: int = 2) -> Frame:
    """n people at random places and orientations on a 4 m square."""
    rng = np.random.default_rng(seed)
    return Frame("0", 0.0, tuple(f"p{k}" for k in range(n)), rng.uniform(0, 4, (n, 2)), rng.uniform(-3, 3, (n, angles)))


def ring(cx: float, cy: float, n: int, r: float = 0.7, start: float = 0.0) -> list[tuple[float, float, float]]:
    """n people on a circle of radius r around (cx, cy), each facing the centre: (x, y, degrees)."""
    return [(cx + r * math.cos(a), cy + r * math.sin(a), math.degrees(a) + 180)
            for a in start + np.arange(n) * 2 * math.pi / n]


@cache
def _scene(people: int, frames: int, seed: int, extra: tuple) -> Dataset:
    return generate(SyntheticConfig(people=people, frames=frames, seed=seed, **dict(extra)))


def scene(people: int, frames: int, seed: int = 0, **extra) -> Dataset:
    """A synthetic scene (made once per size and seed; treat it as read-only)."""
    return _scene(people, frames, seed, tuple(sorted(extra.items())))


def alone(frame) -> tuple:
    """Everyone of a frame alone."""
    return tuple((p,) for p in frame.ids)


def together(frame) -> tuple:
    """Everyone of a frame in one group."""
    return (tuple(frame.ids),)


def partitions(items):
    """Every partition of `items` (lists of lists), for brute-force checks on a handful of people."""
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for p in partitions(rest):
        yield [[first]] + p
        for k in range(len(p)):
            yield p[:k] + [[first] + p[k]] + p[k + 1:]


class Fixed(Annotator):
    """A model that predicts the same groups, with confident affinities, on every frame."""

    name, has_affinities = "DANTE", True

    def __init__(self, groups):
        self.groups = groups

    def annotate(self, frame: Frame) -> Annotation:
        together = np.array([[any(p in g and q in g for g in self.groups) for q in frame.ids] for p in frame.ids])
        A = np.where(together, 0.8, 0.2)
        np.fill_diagonal(A, 0)
        here = [[p for p in g if p in frame.ids] for g in self.groups]
        known = {p for g in self.groups for p in g}
        return Annotation(canonical_groups(frame.ids, here + [[p] for p in frame.ids if p not in known]), A)


def burst(store, data, n: int, start: int = 0) -> None:
    """n saved actions, each changing a frame: every frame together, then every frame alone, and so on."""
    for k in range(start, start + n):
        f = data.frames[k % len(data)]
        assert store.set(f, together(f) if (k // len(data)) % 2 == 0 else alone(f))


def found(pattern: str, text: str, group: int = 1) -> str:
    """The group of the first match of `pattern` in `text` (an AssertionError naming both where none)."""
    m = re.search(pattern, text)
    assert m is not None, (pattern, text[-500:])
    return m.group(group)


def annotated(annotator: Annotator, frame: Frame) -> Groups:
    """The groups `annotator` gives `frame` (it must give some)."""
    a = annotator.annotate(frame)
    assert a is not None, frame.key
    return a.groups


def subcommand_actions(parser, name: str) -> list[Any]:
    """The options of the sub-command `name` of an argparse parser (argparse keeps them private)."""
    return parser._subparsers._group_actions[0].choices[name]._actions


def viser_socket(url: str, origin: str | None = None):
    """A websocket to a viser server at `url` as its page opens one (its subprotocol; `origin` as sent)."""
    from websockets.sync.client import connect
    from websockets.typing import Origin, Subprotocol

    return connect(url, origin=Origin(origin) if origin else None, subprotocols=[Subprotocol("viser-v1")],
                   open_timeout=10)
