"""Does loaded data look like people on a floor in metres and radians? Checks that refuse the nonsense
a file can hold without being malformed: lengths in centimetres or millimetres, angles in degrees,
absurd coordinates, times out of order.

Each check names what it found and the option that says the data is right after all: --units,
--angle-units, or --no-checks to accept it as it is (with a warning).
"""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np

from dante.errors import DataWarning, InputError
from dante.frames import Dataset

FARTHEST = 1e4  # metres: no floor of people is this large
# The typical distance from a person to the nearest other person, in metres, is 0.5 to 2; the same data
# in centimetres or millimetres reads 50 to 200 or 500 to 2000.
NEAREST_IN_METRES = (0.05, 15.0)
# Unwrapped angles in radians pass 2 pi now and then (a third of SALSA's do); angles in degrees almost all
# exceed it (all but those within 6.3 degrees of zero).
DEGREES_SHARE = 0.8


@dataclass(frozen=True)
class Problem:
    message: str  # what was found, and what it looks like
    remedy: str  # the option that says what the data is


def nearest_distance(dataset: Dataset) -> float | None:
    """The median over people and frames of the distance to the nearest other person (None: nobody
    ever has company)."""
    found = []
    for f in dataset.frames[:: max(1, len(dataset.frames) // 300)]:  # a few hundred frames tell
        if f.n < 2:
            continue
        d = np.linalg.norm(f.positions[:, None] - f.positions[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        found.append(d.min(axis=1))
    return float(np.median(np.concatenate(found))) if found else None


def problems(dataset: Dataset) -> list[Problem]:
    """What looks wrong with loaded data."""
    out = []
    points = np.concatenate([f.positions for f in dataset.frames if f.n] or [np.zeros((0, 2))])
    if len(points) and np.abs(points).max() > FARTHEST:
        out.append(Problem(f"a position {np.abs(points).max():.3g} m from the origin; expected people within "
                           f"{FARTHEST:g} m", "check the file's columns and --units"))
    nearest = nearest_distance(dataset) if not out else None
    if nearest is not None and not NEAREST_IN_METRES[0] <= nearest <= NEAREST_IN_METRES[1]:
        guess = "centimetres (--units cm), or image pixels" if nearest < 250 else "millimetres (--units mm), or pixels"
        if nearest < NEAREST_IN_METRES[0]:
            guess = "another unit, or scaled coordinates"
        out.append(Problem(f"people stand a median {nearest:.3g} m from their nearest neighbour; expected 0.5 to 2 m "
                           f"in metres, so the lengths look like {guess}",
                           "--units cm, --units mm, or --units px --px-per-m F for image coordinates"))
    if dataset.raw_angles is not None:
        share, largest = dataset.raw_angles
        if share > DEGREES_SHARE:  # radians beyond 2 pi are turns now and then; degrees (unwrapped too) mostly are
            out.append(Problem(f"{share:.0%} of the angles exceed 2 pi (up to {largest:.4g}); expected radians, so "
                               "they look like degrees", "--angle-units deg"))
    keys = Counter(f.key for f in dataset.frames)
    twice = [k for k, n in keys.items() if n > 1]
    if twice:
        out.append(Problem(f"{len(twice)} frame key(s) appear more than once (first {twice[0]!r}, {keys[twice[0]]} "
                           "times); expected one frame per key, or labels would go to the wrong frame",
                           "give each frame its own key"))
    times = np.array([f.time for f in dataset.frames])
    steps = np.diff(times)
    back = np.flatnonzero(steps < 0)
    if len(back) > max(1, len(times) // 100):  # time starting again once marks a new session; often, disorder
        k = int(back[0]) + 1
        out.append(Problem(f"time goes back {len(back)} times, first at frame {dataset.frames[k].key!r} "
                           f"({times[k]:g} s after {times[k - 1]:g} s); expected frames in time order",
                           "sort the file by time"))
    elif (steps == 0).any():
        k = int(np.argmax(steps == 0)) + 1
        out.append(Problem(f"frames {dataset.frames[k - 1].key!r} and {dataset.frames[k].key!r} have the same "
                           f"time ({times[k]:g} s); expected one frame per instant", "give each frame its own time"))
    return out


def notices(dataset: Dataset) -> list[str]:
    """What is worth a warning though the data loads: a few frames out of time order (more are refused)."""
    times = np.array([f.time for f in dataset.frames])
    back = np.flatnonzero(np.diff(times) < 0)
    if len(back) > max(1, len(times) // 100):
        return []  # refused by `problems`
    # time starting again (a new session) carries on from the lower time; a swapped pair of frames jumps back ahead
    k = int(back[0]) + 1 if len(back) else 0
    restart = len(back) == 1 and (k + 1 == len(times) or times[k + 1] < times[k - 1])
    if len(back) and not restart:
        k = int(back[0]) + 1
        return [f"time goes back {len(back)} times, first at frame {dataset.frames[k].key!r} ({times[k]:g} s after "
                f"{times[k - 1]:g} s); the frames are shown in the file's order: sort the file by time if they should "
                "not be"]
    return []


def check(dataset: Dataset, enforce: bool = True) -> None:
    """Refuse data that looks wrong (InputError naming what and the option to pass), or with `enforce`
    False only warn; warn about what loads but may surprise."""
    where = dataset.source or dataset.name
    for note in notices(dataset):
        warnings.warn(f"{where}: {note}", DataWarning, stacklevel=2)
    found = problems(dataset)
    if not found:
        return
    text = "; ".join(f"{p.message} (if that is right: {p.remedy})" for p in found)
    if enforce:
        raise InputError(f"{where}: {text}. Pass --no-checks to load it as it is")
    warnings.warn(f"{where}: {text}", DataWarning, stacklevel=2)
