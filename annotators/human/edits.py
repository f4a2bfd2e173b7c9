"""Edits on a partition, as a person makes them in the page (new group, join, alone), and the fewest
of them that turn one partition into another: how corrections are counted and who must move."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from dante.frames import Groups, canonical_groups, group_of, real_groups, same_partition


def _without(groups: Groups, members: set[str]) -> list[list[str]]:
    return [[p for p in g if p not in members] for g in groups]


def new_group(ids: Sequence[str], groups: Groups, members: Iterable[str]) -> Groups:
    """The selected people leave their groups and form one new group."""
    members = set(members)
    return canonical_groups(ids, _without(groups, members) + [[p for p in ids if p in members]])


def join_group(ids: Sequence[str], groups: Groups, members: Iterable[str], target: str) -> Groups:
    """The selected people leave their groups and join the group of `target`."""
    members = set(members) - {target}
    rest = _without(groups, members)
    for g in rest:
        if target in g:
            g.extend(p for p in ids if p in members)
    return canonical_groups(ids, rest)


def make_alone(ids: Sequence[str], groups: Groups, members: Iterable[str]) -> Groups:
    """The selected people leave their groups and stand alone."""
    members = set(members)
    return canonical_groups(ids, _without(groups, members) + [[p] for p in ids if p in members])


@dataclass(frozen=True)
class PlannedEdit:
    kind: str  # "new group", "join" or "alone"
    people: tuple[str, ...]  # who is selected
    target: str | None = None  # join: whose group they join

    def apply(self, ids: Sequence[str], groups: Groups) -> Groups:
        """The groups after this edit, as the page makes it."""
        if self.kind == "new group":
            return new_group(ids, groups, self.people)
        if self.kind == "join":
            assert self.target is not None
            return join_group(ids, groups, self.people, self.target)
        return make_alone(ids, groups, self.people)

    @property
    def clicks(self) -> int:
        """Clicks to make it: each person selected, the button, and for a join the person joined."""
        return len(self.people) + 1 + (self.target is not None)


def fewest_edits(ids: Sequence[str], shown: Groups, truth: Groups) -> list[PlannedEdit]:
    """The fewest edits that turn `shown` into `truth` (ties: the fewest clicks), in an order that works.

    A true group costs nothing when it already stands inside one shown group and keeps it (at most one
    true group keeps each shown group); otherwise one join (its other members join the part of it that
    stays) or one new group. One 'alone' edit frees every truly alone person who would otherwise stay
    with others; without it, a true group may not keep a shown group that holds truly alone people.
    """
    shown_of = group_of(shown)
    truly_alone = {g[0] for g in truth if len(g) == 1}
    true_groups = sorted(map(frozenset, real_groups(truth)), key=lambda g: (-len(g), sorted(g)))
    if same_partition(shown, truth):
        return []
    plans = [_plan(ids, shown_of, true_groups, truly_alone, use_alone) for use_alone in (False, True)]
    return min((p for p in plans if p is not None), key=lambda plan: (len(plan), sum(e.clicks for e in plan)))


def _plan(ids, shown_of, true_groups, truly_alone, use_alone: bool) -> list[PlannedEdit] | None:
    order = {p: k for k, p in enumerate(ids)}

    def may_keep(g: frozenset) -> bool:  # without an 'alone' edit its truly alone people would stay in it
        return use_alone or not (g & truly_alone)

    kept: dict[frozenset, frozenset] = {}  # shown group -> the part of a true group that stays in it
    for t in true_groups:  # a true group already whole inside a shown group costs nothing
        g = shown_of[next(iter(t))]
        if t <= g and g not in kept and may_keep(g):
            kept[g] = t
    whole = set(kept.values())
    edits: list[PlannedEdit] = []
    for t in true_groups:
        if t in whole:
            continue
        part = max((shown_of[p] & t for p in t), key=lambda s: (len(s), -min(order[p] for p in s)))
        home = shown_of[next(iter(part))]
        if len(part) > 1 and home not in kept and may_keep(home):  # the rest join the part that stays
            kept[home] = part
            edits.append(PlannedEdit("join", tuple(sorted(t - part, key=order.__getitem__)),
                                     min(part, key=order.__getitem__)))
        else:
            edits.append(PlannedEdit("new group", tuple(sorted(t, key=order.__getitem__))))
    lonely = [p for g in set(shown_of.values()) if len(kept.get(g, frozenset()) | (g & truly_alone)) > 1
              for p in g & truly_alone]
    if lonely:
        if not use_alone:
            return None
        edits.append(PlannedEdit("alone", tuple(sorted(lonely, key=order.__getitem__))))
    return edits
