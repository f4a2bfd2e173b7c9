"""One-press fixes: for a person whose group looks wrong, the few groups they most likely belong to, each
one key in the page ("1 with A, B", "2 alone", "3 with C").

A fix names the person's whole group after it (the person included): its other members leave their
groups to join it, and the person's old group keeps everyone else, so one fix can undo a whole wrong
merge or split around that person. The candidates are: alone; joining each group shown; and the person's
group in the model's groups and in the reviewed frames just before and after (people absent here left
out). They are ranked by how likely the whole frame's grouping after the fix is, pair by pair: each pair's
chance of being together is the mean of the model's affinity and, for each reviewed neighbouring frame,
whether the two were together there; a candidate's score is the sum of the log-odds of the pairs whose
togetherness it changes. With no affinities and no reviewed neighbours, nearer groups come first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from annotators.human.edits import new_group
from dante.frames import Groups, group_of, same_group_matrix, singletons
from dante.learn.clustering import logit

OFFERED = 3  # fixes shown at once: keys 1..3
CLIP = 0.01  # pair chances are kept within [CLIP, 1 - CLIP]: one source never makes a change impossible
MOST_NAMED = 3  # a fix's label names at most this many people, then "+k"


@dataclass(frozen=True)
class Fix:
    person: str
    members: tuple[str, ...]  # the person's group after the fix, the person included, in frame order
    groups: Groups  # the frame's groups after the fix
    score: float  # log-odds gained over the groups shown (higher: more likely)

    def label(self) -> str:
        others = [p for p in self.members if p != self.person]
        if not others:
            return "alone"
        named = ", ".join(others[:MOST_NAMED])
        return f"with {named}" + (f" +{len(others) - MOST_NAMED}" if len(others) > MOST_NAMED else "")


def ranked_fixes(ids: Sequence[str], shown: Groups | None, person: str, affinities: np.ndarray | None = None,
                 model: Groups | None = None, neighbours: Sequence[Groups] = (),
                 positions: np.ndarray | None = None, limit: int = OFFERED) -> list[Fix]:
    """The `limit` most likely fixes for `person` on a frame of `ids` showing `shown` (None: everyone
    alone), most likely first. `affinities`: the model's (N, N) in frame order; `model`: its groups;
    `neighbours`: the reviewed labels of the frames around (people absent here are ignored)."""
    if person not in ids:
        return []
    shown = shown or singletons(ids)
    here = set(ids)
    current = group_of(shown)[person]
    candidates: list[frozenset] = [frozenset({person})]
    candidates += [frozenset(g) | {person} for g in shown if person not in g]
    for source in (model, *neighbours):
        theirs = group_of(source).get(person) if source else None
        if theirs is not None:
            candidates.append(frozenset(p for p in theirs if p in here) | {person})
    chance = _pair_chances(ids, affinities, neighbours)
    now = same_group_matrix(ids, shown)
    order = {p: k for k, p in enumerate(ids)}
    fixes: dict[frozenset, Fix] = {}
    for members in candidates:
        if members == current or members in fixes:
            continue
        groups = new_group(ids, shown, members)
        score = _gain(chance, now, same_group_matrix(ids, groups)) if chance is not None else 0.0
        fixes[members] = Fix(person, tuple(sorted(members, key=order.__getitem__)), groups, score)
    distance = _distance_to(ids, person, positions)
    ranked = sorted(fixes.values(), key=lambda f: (-f.score, distance(f.members), f.members))
    return ranked[:limit]


def _pair_chances(ids: Sequence[str], affinities: np.ndarray | None,
                  neighbours: Sequence[Groups]) -> np.ndarray | None:
    """(N, N) chance each pair is together: the mean of the model's affinity and each neighbour's
    together (1) or apart (0), over the pairs that neighbour has (None: no evidence at all)."""
    n = len(ids)
    total, count = np.zeros((n, n)), np.zeros((n, n))
    if affinities is not None and affinities.shape == (n, n):
        total += affinities
        count += 1
    for groups in neighbours:
        theirs = group_of(groups)
        known = [p for p in ids if p in theirs]
        idx = np.flatnonzero([p in theirs for p in ids])
        kept = set(known)
        restricted = tuple(g for g in (tuple(p for p in group if p in kept) for group in groups) if g)
        total[np.ix_(idx, idx)] += same_group_matrix(known, restricted)
        count[np.ix_(idx, idx)] += 1
    if not count.any():
        return None
    return np.clip(np.divide(total, np.maximum(count, 1)), CLIP, 1 - CLIP) * (count > 0) + 0.5 * (count == 0)


def _gain(chance: np.ndarray, before: np.ndarray, after: np.ndarray) -> float:
    """Log-odds gained by the pairs whose togetherness changes (each unordered pair once)."""
    odds = logit(chance)
    changed = np.triu(before != after, 1)
    return float(np.sum(np.where(after, odds, -odds)[changed]))


def _distance_to(ids: Sequence[str], person: str, positions: np.ndarray | None):
    """members -> how far the person stands from the nearest other member (0 without positions; alone:
    after every group within reach)."""
    if positions is None:
        return lambda _members: 0.0
    where = dict(zip(ids, np.asarray(positions, float)))
    me = where[person]

    def distance(members: Sequence[str]) -> float:
        others = [where[p] for p in members if p != person]
        return min(float(np.linalg.norm(me - q)) for q in others) if others else float("inf")

    return distance
