"""A tab's actions over many frames (app/logic/tab_core.py): a range accepted or given one frame's
groups, and a consensus adopted from a team's labels; each one saved action."""

from __future__ import annotations

from annotators.human.suggestions import carried
from app.logic.tab_core import TabCore
from dante.frames import Groups, singletons


class Ranges(TabCore):
    """A tab's range and adjudication actions."""

    def range_suggestions(self, first: int, last: int) -> list[tuple[int, Groups]]:
        """Each frame of first..last with what playback would show on it: the first frame's suggestion,
        and each next one's as if the frames before it had been accepted."""
        frames, s = self.ws.dataset.frames, self.ws.suggester
        groups = self.ws.suggestion(frames[first]) or singletons(frames[first].ids)
        out = [(first, groups)]
        for k in range(first + 1, last + 1):
            groups = s.follow(frames[k - 1], groups, frames[k])
            out.append((k, groups))
        return out

    def accept_range(self, first: int, last: int) -> bool:
        """Accept every frame of first..last not yet reviewed as playback would show it: one action."""
        first, last = sorted((first, last))
        todo = [(k, g) for k, g in self.range_suggestions(first, last)
                if not self.ws.store.is_reviewed(self.ws.dataset.frames[k].key)]
        return self.ws.act_span(todo, "accept range", [g for _, g in todo], self.origin)

    def give_range(self, first: int, last: int) -> bool:
        """Give every frame of first..last the current frame's groups (people absent there dropped, others
        alone): one action."""
        first, last = sorted((first, last))
        here = self.shown() or singletons(self.frame.ids)
        frames = self.ws.dataset.frames
        items = [(k, carried(here, frames[k])) for k in range(first, last + 1)]
        before = [self.ws.suggestion(frames[k]) for k, _ in items]
        return self.ws.act_span(items, "this frame's groups over a range", before, self.origin)

    def adopt(self, layer: str, first: int | None = None, last: int | None = None) -> bool:
        """An annotator's labels become the consensus of this frame (or of first..last, where they reviewed
        them): one action."""
        first, last = sorted((self.index if first is None else first, self.index if last is None else last))
        frames = self.ws.dataset.frames
        items = [(k, a.groups) for k in range(first, last + 1) if (a := self.ws.annotation(layer, frames[k]))]
        return self.ws.act_span(items, f"adopt {layer}", [self.ws.suggestion(frames[k]) for k, _ in items],
                                self.origin)

    def adopt_agreed(self) -> bool:
        """Every frame not yet in the consensus whose annotators (one or more) all gave the same labels
        takes them: one action."""
        frames, out = self.ws.dataset.frames, []
        for k, f in enumerate(frames):
            given = set(self.ws.team_labels(f).values())
            if len(given) == 1 and not self.ws.store.is_reviewed(f.key):
                out.append((k, given.pop()))
        shown = [self.ws.suggestion(frames[k]) for k, _ in out]
        return self.ws.act_span(out, "adopt where the annotators agree", shown, self.origin)
