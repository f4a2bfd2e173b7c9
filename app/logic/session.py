"""What one tab of a viewer page knows and does, without viser: its frame, selection, shown layer and
actions (Session), over the Workspace every tab shares (app/logic/workspace.py).

The viser page (app/page/viewer_page.py) builds controls that call a Session's actions and draws what it reports;
the tests and benchmarks/correction_effort.py drive Sessions directly. Every user action (an edit, an
accept, an undo) goes through the ProjectLabels as one saved action; every tab sees it at once.
"""

from __future__ import annotations

import bisect
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from annotators.human.edits import join_group, make_alone, new_group
from annotators.human.fixes import Fix, ranked_fixes
from annotators.human.suggestions import carried
from dante.errors import UserError
from dante.frames import Frame, Groups, same_partition, singletons

if TYPE_CHECKING:
    pass

from app.logic.workspace import ALTERNATIVES, LABELS, SUGGESTED, Workspace


@dataclass
class Session:
    """One tab: its frame, selection and shown layer, and the actions its buttons and keys call."""

    ws: Workspace
    layer: str = SUGGESTED
    origin: str = ""  # whose actions this tab's undo takes back
    index: int = 0
    selected: list[str] = field(default_factory=list)
    pending_join: bool = False
    preview: Groups | None = None  # what playback shows on the current frame (app/logic/playback.py)
    # per-frame answers kept until what they depend on changes: (that version, the answer)
    _mistakes: tuple[tuple, list[int]] | None = field(default=None, init=False, repr=False)
    _states: tuple[tuple, list[str]] | None = field(default=None, init=False, repr=False)
    _uncertainty: tuple[tuple | None, list[float]] | None = field(default=None, init=False, repr=False)
    # frame index -> the saved action behind its labels when this tab last drew it (`saw`)
    seen: dict[int, int] = field(default_factory=dict, init=False, repr=False)
    drawn_pending: int | None = field(default=None, init=False, repr=False)  # frame last drawn without its groups
    # told the frame index of each edit before it is made (playback learns the person's reactions from it)
    on_edit: Callable[[int], None] = field(default_factory=lambda: lambda index: None, init=False, repr=False)

    def __post_init__(self):
        self.lock = threading.RLock()

    @property
    def frame(self) -> Frame:
        return self.ws.dataset.frames[self.index]

    def __len__(self) -> int:
        return len(self.ws.dataset)

    # -- what is shown ----------------------------------------------------------------------------

    def shown(self, index: int | None = None, compute: bool | None = None) -> Groups | None:
        """What a frame shows: the playback's preview on the current frame while it plays, else the shown
        layer's groups (`compute` False: None where its model has not annotated the frame yet; None: False
        on a crowd too large to annotate inside a handler, Workspace.waits_for)."""
        if self.preview is not None and index in (None, self.index):
            return self.preview
        f = self.ws.dataset.frames[self.index if index is None else index]
        return self.ws.groups(self.layer, f, self.ws.waits_for(f) if compute is None else compute)

    def pending(self) -> bool:
        """The current frame is drawn without its shown layer's groups: a model is still annotating it."""
        return self.preview is None and self.ws.computing(self.layer, self.frame)

    def reference(self, index: int | None = None) -> Groups | None:
        return self.ws.store.reference(self.ws.dataset.frames[self.index if index is None else index])

    def disagrees(self, index: int) -> bool:
        """The shown layer differs from the labels on a frame, as far as it is known (views of every frame
        never wait for a model: app/page/viewer_page.py annotates in the background)."""
        shown, ref = self.shown(index, compute=False), self.reference(index)
        return shown is not None and ref is not None and not same_partition(shown, ref)

    def _version(self, layer: str) -> tuple:
        """What a layer's labels over all frames depend on: the corrections, and for a method layer its
        annotator and how many frames it has annotated so far (cached results stay valid until it moves)."""
        ws = self.ws
        source = ws.model if layer == SUGGESTED else layer  # the suggestion falls back on the model
        if source is None:  # the suggestion of a page without a model
            return (layer, ws.store.version, None, 0)
        return (layer, ws.store.version, id(ws.layers.get(source)), len(ws.cache.get(source, ())))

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

    def reviewed(self, index: int | None = None) -> bool:
        return self.ws.store.is_reviewed(self.ws.dataset.frames[self.index if index is None else index].key)

    # -- navigation -------------------------------------------------------------------------------

    def go(self, index: int) -> None:
        with self.lock:
            index = int(np.clip(index, 0, max(len(self) - 1, 0)))
            if index != self.index:
                self.selected, self.pending_join, self.preview = [], False, None
            self.index = index

    def step(self, delta: int) -> None:
        self.go(self.index + delta)

    def seek_where(self, wanted: Callable[[int], bool], direction: int = 1) -> int | None:
        """The nearest frame after (or before) this one, wrapping around, for which `wanted` holds."""
        n = len(self)
        for step in range(1, n + 1):
            k = (self.index + direction * step) % n
            if wanted(k):
                self.go(k)
                return k
        return None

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

    # -- selection --------------------------------------------------------------------------------

    def click(self, pid: str, shift: bool = False) -> str:
        """A click on a person: completes a pending join, else selects (shift: adds or removes)."""
        with self.lock:
            if pid not in self.frame.ids:
                return "not in this frame"
            if self.pending_join and self.selected and pid not in self.selected:
                self.join(pid)
                return "joined"
            if shift and pid in self.selected:
                self.selected = [p for p in self.selected if p != pid]
            elif shift:
                self.selected = self.selected + [pid]
            else:
                self.selected = [] if self.selected == [pid] else [pid]
            self.pending_join = False
            return "selected"

    def select(self, ids: Sequence[str]) -> None:
        with self.lock:
            self.selected = [p for p in self.frame.ids if p in set(ids)]
            self.pending_join = False

    def arm_join(self) -> bool:
        """The next person clicked is whose group the selection joins."""
        with self.lock:
            self.pending_join = bool(self.selected)
            return self.pending_join

    # -- actions: each one is one saved user action ------------------------------------------------

    def _edit(self, change: Callable[[Sequence[str], Groups], Groups], kind: str) -> bool:
        self.on_edit(self.index)
        with self.lock, self.ws.store.writing():  # the base as saved now, with any other writer's last action
            f = self.frame
            base = self.shown() or singletons(f.ids)  # an edit starts from what the person sees
            done = self.ws.act(self.index, change(f.ids, base), kind, shown=base, origin=self.origin)
            self.selected, self.pending_join = [], False
            return done

    def new_group(self) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: new_group(ids, g, people), "new group")

    def join(self, target: str) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: join_group(ids, g, people, target), "join")

    def alone(self) -> bool:
        people = list(self.selected)
        return bool(people) and self._edit(lambda ids, g: make_alone(ids, g, people), "alone")

    def fixes(self) -> list[Fix]:
        """With one person selected, the few most likely fixes of their group (the page's keys 1..3):
        ranked by the model's affinities and groups (where the model has annotated the frame) and the
        reviewed frames just before and after."""
        with self.lock:
            if len(self.selected) != 1:
                return []
            f, frames, store = self.frame, self.ws.dataset.frames, self.ws.store
            model = self.ws.model_annotation(f, compute=False)  # never computed under the page's lock
            neighbours = [store.correction(frames[k].key) for k in (self.index - 1, self.index + 1)
                          if 0 <= k < len(frames) and store.is_reviewed(frames[k].key)]
            return ranked_fixes(f.ids, self.shown(), self.selected[0],
                                model.affinities if model is not None else None,
                                model.groups if model is not None else None,
                                [g for g in neighbours if g is not None], f.positions)

    def apply_fix(self, number: int) -> bool:
        """Fix `number` (1: the most likely) of the selected person's group: one saved action."""
        offered = self.fixes()
        if not 1 <= number <= len(offered):
            return False
        members = offered[number - 1].members
        return self._edit(lambda ids, g: new_group(ids, g, members), "fix")

    def drag_join(self, person: str, onto: str) -> bool:
        """A person dragged onto another joins that one's group: one saved action."""
        with self.lock:
            if person == onto or {person, onto} - set(self.frame.ids):
                return False
            return self._edit(lambda ids, g: join_group(ids, g, [person], onto), "join")

    def note_drawn(self, pending: bool = False) -> None:
        """The page drew the current frame: what it showed rests on the frame's labels as saved now
        (`pending`: drawn without its groups, which a model is still computing)."""
        self.seen[self.index] = self.ws.store.action_of(self.frame.key)
        self.drawn_pending = self.index if pending else None

    def _check_unchanged_since_seen(self) -> None:
        """Refuse to save what the page showed when someone else changed the frame's labels after it was
        drawn (their edit, arrived with the last poll, would be replaced unseen). Inside `writing`, so the
        labels are as saved now."""
        store, key = self.ws.store, self.frame.key
        drawn, now = self.seen.get(self.index), store.action_of(key)
        own = {a.number for a in store.undo_stacks.get(self.origin, [])}
        if drawn is not None and now != drawn and now not in own:
            e = store.entry(key)
            who = f"{e.by} (action {e.action})" if e is not None else "someone"
            raise UserError(f"frame {self.index + 1} was changed by {who} after this page showed it; nothing "
                            "changed: look at it again, then accept")

    def accept(self, drawn: Groups | None = None) -> bool:
        """What the frame shows becomes its reviewed labels (everyone alone where it shows no groups): never
        anything the person was not shown, nor over a change someone made after it was shown. `drawn`:
        what the page showed when the key was pressed (playback's paused frame, before the frames it
        passed were accepted), default what it shows now."""
        with self.lock, self.ws.store.writing():
            self._check_unchanged_since_seen()
            if self.drawn_pending == self.index or (drawn is None and self.pending()):
                raise UserError(f"the {self.layer} groups of frame {self.index + 1} ({self.frame.n} people) are still "
                                "being computed; nothing accepted: accept once they are drawn")
            shown = drawn or self.shown() or singletons(self.frame.ids)
            self.selected, self.pending_join = [], False
            return self.ws.act(self.index, shown, "accept", shown=shown, origin=self.origin)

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

    def take_model(self) -> bool:
        """The model's groups become the frame's reviewed labels (its edges show them beside the
        suggestion's colours): one key where they need fewer edits than what is shown."""
        self.on_edit(self.index)
        with self.lock, self.ws.store.writing():
            self._check_unchanged_since_seen()
            f, model = self.frame, self.ws.model
            if model is not None and self.ws.computing(model, f):
                raise UserError(f"the {model} groups of frame {self.index + 1} ({f.n} people) are still being "
                                "computed; nothing changed: take them once they are drawn")
            a = self.ws.model_annotation(f)
            if a is None:
                return False
            shown = self.shown()
            self.selected, self.pending_join = [], False
            return self.ws.act(self.index, a.groups, "take the model's groups", shown=shown, origin=self.origin)

    # -- adjudication: a consensus from the annotators' labels ----------------------------------------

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

    def undo(self) -> str | None:
        key = self.ws.replay(undo=True, origin=self.origin)
        if key is not None:
            self.go(self.ws.dataset.index_of(key))
        return key

    def redo(self) -> str | None:
        key = self.ws.replay(undo=False, origin=self.origin)
        if key is not None:
            self.go(self.ws.dataset.index_of(key))
        return key
