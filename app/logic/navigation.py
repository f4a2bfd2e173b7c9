"""Where a tab goes next (app/logic/tab_core.py): the frames where its layer disagrees with the labels,
the next unreviewed, most uncertain or disputed one, and the frames assigned to its annotator."""

from __future__ import annotations

import bisect

from app.logic.tab_core import TabCore
from app.logic.uncertainty import ALTERNATIVES
from app.logic.workspace import LABELS


class Navigation(TabCore):
    """A tab's ways to the next frame worth a look."""

    def mistakes(self) -> list[int]:
        """Frames where the shown layer disagrees with the reference labels."""
        if self.layer == LABELS:
            return []
        key = self._version(self.layer)
        if self._mistakes is None or self._mistakes[0] != key:
            self._mistakes = (key, [k for k in range(len(self)) if self.disagrees(k)])
        return self._mistakes[1]

    def states(self) -> list[str]:
        """Per frame: 'disagrees' (the shown layer and the labels), else 'reviewed', 'carried' or
        'unreviewed'."""
        key = self.states_key()
        if self._states is None or self._states[0] != key:
            wrong, frames = set(self.open_disagreements() if self.ws.team else self.mistakes()), self.ws.dataset.frames
            out = []
            for k, f in enumerate(frames):
                entry = self.ws.store.entry(f.key)
                out.append("disagrees" if k in wrong else ("unreviewed" if entry is None else entry.state))
            self._states = (key, out)
        return self._states[1]

    def states_key(self) -> tuple:
        """What `states` (and `mistakes`) depend on."""
        return self._version(self.layer) + (self.ws.team_version(),)

    def next_mistake(self, direction: int = 1) -> int | None:
        if self.layer == LABELS:
            return None
        return self.seek_where(self.disagrees, direction)

    def mistake_position(self, found: list[int] | None = None) -> tuple[int, int]:
        """(k, n): this frame is the k-th of n frames with a mistake (k = 0 when it has none), among
        `found` (default: the mistakes as they are now)."""
        found = self.mistakes() if found is None else found
        k = bisect.bisect_left(found, self.index)
        return (k + 1 if k < len(found) and found[k] == self.index else 0), len(found)

    def assigned_frames(self) -> list[int]:
        """The frames assigned to this page's annotator (none assigned: every frame)."""
        store = self.ws.store
        ranges = store.team.ranges().get(store.user)
        return [k for a, b in ranges for k in range(a, b + 1)] if ranges else list(range(len(self)))

    def assigned_reviewed(self) -> int:
        return sum(self.reviewed(k) for k in self.assigned_frames())

    def next_unreviewed(self) -> int | None:
        """The next frame not reviewed, among those assigned to this annotator where there are any."""
        mine = set(self.assigned_frames())
        return self.seek_where(lambda k: k in mine and not self.reviewed(k))

    def uncertain_order(self) -> list[int]:
        """Unreviewed frames, the most uncertain first (ties: in time order); on a large input, among those
        whose uncertainty the background warm-up has worked out so far (never computed in a handler)."""
        ws, frames = self.ws, self.ws.dataset.frames
        compute = ws.inline or ws.uncertainty_ready
        known = [(u, k) for k in range(len(self)) if not self.reviewed(k)
                 and (u := ws.uncertainty(frames[k], compute)) is not None]
        return [k for _, k in sorted(known, key=lambda u: (-u[0][0], -u[0][1], u[1]))]

    def frame_uncertainty(self) -> list[float] | None:
        """Per frame, how unsure the model is, in [0, 1]: the share of other clusterings of its affinities
        that disagree with its groups (equal frames shade equally; a model sure everywhere shades none);
        None until every frame's is known (Workspace.warm_uncertainty runs in the background)."""
        ws = self.ws
        if not ws.uncertainty_ready:
            return None
        key = self._version(ws.model)[2:] if ws.model else None
        if self._uncertainty is None or self._uncertainty[0] != key:
            values = [ws.uncertainty(f)[0] / len(ALTERNATIVES) for f in ws.dataset.frames]  # type: ignore[index]
            self._uncertainty = (key, values)
        return self._uncertainty[1]

    def next_uncertain(self) -> int | None:
        order = [k for k in self.uncertain_order() if k != self.index]
        if not order:
            return None
        self.go(order[0])
        return order[0]

    def open_disagreements(self) -> list[int]:
        """Frames where the annotators differ and the consensus has no reviewed label yet."""
        frames = self.ws.dataset.frames
        return [k for k, f in enumerate(frames)
                if not self.ws.store.is_reviewed(f.key) and self.ws.annotators_differ(f)]

    def next_disagreement(self, direction: int = 1) -> int | None:
        """The nearest frame where the annotators differ and the consensus is not settled yet."""
        frames = self.ws.dataset.frames
        return self.seek_where(lambda k: not self.ws.store.is_reviewed(frames[k].key)
                               and self.ws.annotators_differ(frames[k]), direction)
