"""Group identity over time: a group keeps its id (and its colour) from frame to frame.

Groups of two or more people in consecutive frames are the same group when they share more than half
of the larger of the two; matches are made greedily, the largest overlaps first, so when a group
splits the part that keeps most of it keeps its id, and when two merge the larger one's id goes on.
A new group takes a new id and the first colour that no other group of its frame shows. Groups of
another labelling (a method's layer) take the id of the reference group they share most with under
the same rule, so a correctly found group has the reference group's colour.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from dante.frames import Groups, real_groups


def _real(groups: Groups | None) -> list[frozenset]:
    return [frozenset(g) for g in real_groups(groups)]


def same_group(a: frozenset, b: frozenset) -> bool:
    """Two groups are one group seen twice when they share more than half of the larger one."""
    return 2 * len(a & b) > max(len(a), len(b))


def match(previous: dict[frozenset, int], groups: Groups | None) -> dict[frozenset, int]:
    """Ids of `groups` taken from the `previous` groups they continue (greedily, largest overlap first);
    groups that continue none are left out."""
    olds, news = list(previous), _real(groups)
    where = {p: i for i, a in enumerate(olds) for p in a}  # only groups sharing someone can continue each other
    pairs = sorted(((len(olds[i] & b), -abs(len(olds[i]) - len(b)), i, j) for j, b in enumerate(news)
                    for i in {where[p] for p in b if p in where} if same_group(olds[i], b)), reverse=True)
    taken, out = set(), {}
    for _, _, i, j in pairs:
        if i in taken or news[j] in out:
            continue
        taken.add(i)
        out[news[j]] = previous[olds[i]]
    return out


@dataclass
class GroupTracks:
    """Per frame, each group's id; per id, its colour (an index into a palette)."""

    ids: list[dict[frozenset, int]] = field(default_factory=list)
    colours: dict[int, int] = field(default_factory=dict)

    def id_of(self, frame: int, person: str) -> int | None:
        """The id of the group a person is in at a frame (None: alone or unlabelled)."""
        return next((t for g, t in self.ids[frame].items() if person in g), None)


def track(partitions: Sequence[Groups | None], palette: int) -> GroupTracks:
    """Ids and colours for the groups of consecutive frames (None: an unlabelled frame, which breaks
    no track: the groups after it continue those before it)."""
    out, next_id = GroupTracks(), 0
    last: dict[frozenset, int] = {}
    for groups in partitions:
        ids = match(last, groups) if groups is not None else {}
        for g in _real(groups):
            if g not in ids:
                used = {out.colours[t] for t in ids.values()}
                out.colours[next_id] = next((c for c in range(palette) if c not in used), next_id % palette)
                ids[g] = next_id
                next_id += 1
        out.ids.append(ids)
        if groups is not None:
            last = ids
    return out


def layer_colours(tracks: GroupTracks, frame: int, groups: Groups | None, palette: int) -> dict[frozenset, int]:
    """Colours for another labelling of a frame: a group continuing a reference group takes its colour,
    the others the first colours that neither the reference nor the other groups of the frame show."""
    found = match(tracks.ids[frame], groups)
    colours = {g: tracks.colours[t] for g, t in found.items()}
    used = set(colours.values()) | {tracks.colours[t] for t in tracks.ids[frame].values()}
    for g in _real(groups):
        if g not in colours:
            colours[g] = next((c for c in range(palette) if c not in used), len(colours) % palette)
            used.add(colours[g])
    return colours
