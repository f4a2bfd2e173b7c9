"""A tab's selection and its actions on one frame (app/logic/tab_core.py): each edit, accept, fix or
undo is one saved user action through the Workspace, never over what the person was not shown."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from annotators.human.edits import join_group, make_alone, new_group
from annotators.human.fixes import Fix, ranked_fixes
from app.logic.tab_core import TabCore
from dante.errors import UserError
from dante.frames import Groups, singletons


class Editing(TabCore):
    """A tab's clicks, selection, edits, accepts and undo."""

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
