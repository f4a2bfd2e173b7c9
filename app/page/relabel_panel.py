"""The Relabel tab: select people (a click, shift-click, or by id), then one of the selected person's
likeliest fixes (keys 1..3, annotators/human/fixes.py), new group, join the group of the next click, or
alone; a person dragged onto another joins their group; clear the selection; undo and redo. Each action is
saved before it shows."""

from __future__ import annotations

import functools

import viser

from annotators.human.fixes import OFFERED, Fix
from app.logic.text import plain


class RelabelPanel:
    def __init__(self, tab):
        self.tab, self.session = tab, tab.session
        gui, guarded, s = tab.gui, tab.guarded, tab.session
        self.gui_selection = gui.add_markdown("Click a person to select; shift-click adds more.")
        self.gui_pick = gui.add_dropdown("Select by id", ["-"] + self._all_ids(), initial_value="-")
        self.gui_pick.on_update(guarded(self.on_pick))
        self.offered: list[Fix] = []  # the selected person's fixes as last drawn: what keys 1..3 apply
        self.offered_most = OFFERED
        self.gui_fixes = []
        for k in range(1, OFFERED + 1):
            button = gui.add_button(f"Fix {k}", visible=False, hint=f"the selected person's fix number {k} ({k})")
            button.on_click(guarded(functools.partial(lambda k, _: self.fix(k), k)))
            self.gui_fixes.append(button)
        self.gui_new_group = gui.add_button("New group", hint="the selected people form a new group (G)")
        self.gui_new_group.on_click(guarded(lambda _: self.edit(s.new_group)))
        self.gui_join = gui.add_button("Join group of next click",
                                       hint="the selected people join the group of the next person you click (J)")
        self.gui_join.on_click(guarded(lambda _: self.arm_join()))
        self.gui_alone = gui.add_button("Make alone", hint="the selected people stand alone (X)")
        self.gui_alone.on_click(guarded(lambda _: self.edit(s.alone)))
        self.gui_clear = gui.add_button("Clear selection")
        self.gui_clear.on_click(guarded(lambda _: self.select([])))
        self.gui_undo = gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, hint="Z")
        self.gui_undo.on_click(guarded(lambda _: tab.history(undo=True)))
        self.gui_redo = gui.add_button("Redo", icon=viser.Icon.ARROW_FORWARD_UP, hint="Y")
        self.gui_redo.on_click(guarded(lambda _: tab.history(undo=False)))
        self.gui_saved = gui.add_markdown("")

    def _all_ids(self) -> list[str]:
        return list(self.tab.app.dataset.person_ids())

    # -- selection --------------------------------------------------------------------------------

    def on_person_click(self, index: int, modifier: str | None) -> None:
        f = self.session.frame
        if not 0 <= index < f.n:
            return
        self.session.click(f.ids[index], shift=bool(modifier and "shift" in modifier))
        self.tab.draw()

    def on_pick(self, _event) -> None:
        pid = self.gui_pick.value
        if pid == "-":
            return
        self.gui_pick.value = "-"
        if pid not in self.session.frame.ids:
            self.tab.notify("Not in this frame", f"{pid} is not in frame {self.session.index + 1}.")
            return
        if self.session.pending_join and self.session.selected:
            self.session.click(pid)
        else:
            self.select(self.session.selected + [pid])

    def select(self, ids) -> None:
        self.session.select(ids)
        self.tab.draw()

    def arm_join(self) -> None:
        if not self.session.arm_join():
            self.tab.notify("Nobody selected", "Click a person first (shift-click for several).")
        self.draw()

    # -- actions ----------------------------------------------------------------------------------

    def offer(self) -> None:
        """The fixes of the one selected person (none unless exactly one is), for the keys and buttons."""
        self.offered = self.session.fixes() if len(self.session.selected) == 1 else []

    def fix(self, k: int) -> None:
        """Fix number k as drawn: applied only while the page still offers that same fix."""
        drawn = self.offered[k - 1].members if k <= len(self.offered) else None
        now = self.session.fixes()
        if drawn is None or k > len(now) or now[k - 1].members != drawn:
            self.tab.notify("Nothing changed", "The fixes changed since they were drawn: look at them again.")
            self.tab.draw()
            return
        self.tab.act(lambda: self.session.apply_fix(k))

    def edit(self, action) -> None:
        if not self.session.selected:
            self.tab.notify("Nobody selected", "Click a person first (shift-click for several).")
            return
        self.tab.act(action)

    # -- drawing ----------------------------------------------------------------------------------

    def draw(self) -> None:
        s, store = self.session, self.tab.app.store
        if not s.selected:
            text = "Click a person to select; shift-click adds more."
        else:
            text = f"Selected: **{plain(', '.join(s.selected))}**"
            if s.pending_join:
                text += " — now click a person whose group they join."
        self.gui_selection.content = text
        for k, button in enumerate(self.gui_fixes):
            fix = self.offered[k] if k < len(self.offered) else None
            button.visible = fix is not None
            if fix is not None:
                button.label = f"{k + 1} · {fix.label()}"
        self.gui_saved.content = (f"{len(store.edited_keys())} corrected frame(s), "
                                  f"{len(store.reviewed_keys())} reviewed, saved to {plain(store.path)}"
                                  + (f"\n\n**Not saved to {plain(store.rescued_from)} any more:** {plain(store.lost)}"
                                     if store.rescued_from is not None else ""))
