"""The Team tab: who this page is and how the project works, the frames assigned to each annotator and
their progress; on an adjudication page also the annotators' agreement (DANTE beside them), their
disagreements one key away, and keys that adopt one annotator's labels into the consensus."""

from __future__ import annotations

import threading
import time

import viser

from annotators.human.sqlite_file import CONSENSUS, INDEPENDENT
from annotators.human.team import agreement, progress
from annotators.names import MODEL
from app.logic.text import plain

REFRESH_SECONDS = 3.0  # the progress and agreement tables are read from the project at most this often
PAGE_RESAMPLES = 200  # bootstrap resamples on the page (`dante agree` takes 1000)


def ranges_text(ranges: list[tuple[int, int]]) -> str:
    return ", ".join(f"{a + 1}–{b + 1}" for a, b in ranges)


class TeamPanel:
    def __init__(self, tab):
        self.tab, self.session = tab, tab.session
        gui, guarded = tab.gui, tab.guarded
        self._drawn_at = 0.0
        self._catching_up = False  # a redraw of the tables is due once REFRESH_SECONDS have passed
        self.gui_who = gui.add_markdown("")
        self.gui_mine = gui.add_button("Next unreviewed of my frames", icon=viser.Icon.ARROW_RIGHT,
                                       hint="the next frame assigned to you that you have not reviewed (R)")
        self.gui_mine.on_click(guarded(lambda _: tab.next_unreviewed()))
        self.adopt_buttons: dict[str, viser.GuiButtonHandle] = {}
        if tab.ws.team:
            self.gui_next = gui.add_button("Next disagreement", icon=viser.Icon.ARROWS_SPLIT,
                                           hint="the next frame where the annotators' labels differ (K)")
            self.gui_next.on_click(guarded(lambda _: self.disagreement(1)))
            for k, name in enumerate(tab.ws.team[:9], 1):
                button = gui.add_button(f"Adopt {name}'s labels",
                                        hint=f"this frame, or the range picked with I and O ({k})")
                button.on_click(guarded(lambda _, name=name: self.adopt(name)))
                self.adopt_buttons[name] = button
            self.gui_agreed = gui.add_button("Adopt wherever they agree", icon=viser.Icon.CHECKS,
                                             hint="every frame whose annotators gave the same labels: one action (A)")
            self.gui_agreed.on_click(guarded(lambda _: self.adopt_agreed()))
            self.gui_agreement = gui.add_markdown("")
        self.gui_progress = gui.add_markdown("")
        self.gui_refresh = gui.add_button("Refresh the tables")
        self.gui_refresh.on_click(guarded(lambda _: self.draw(force=True)))

    def _catch_up(self) -> None:
        self._catching_up = False
        with self.tab.lock:
            self.tab.guarded(self.draw)(force=True)

    # -- actions ----------------------------------------------------------------------------------

    def disagreement(self, direction: int) -> None:
        self.tab.seek(lambda: self.session.next_disagreement(direction),
                      "Every frame where the annotators differ is settled in the consensus.")

    def adopt(self, name: str) -> None:
        picked = self.tab.play.range
        if picked is not None:
            self.tab.play.range = None
        first, last = picked or (None, None)
        self.tab.act(lambda: self.session.adopt(name, first, last))

    def adopt_by_number(self, k: int) -> None:
        team = self.tab.ws.team
        if k <= len(team):
            self.adopt(team[k - 1])

    def adopt_agreed(self) -> None:
        self.tab.act(self.session.adopt_agreed)

    # -- drawing ----------------------------------------------------------------------------------

    def who_text(self) -> str:
        store = self.tab.app.store
        if store.label_set == CONSENSUS:
            how = ("you are **adjudicating**: your accepts, edits and adoptions make the consensus; "
                   f"{len(self.tab.ws.team)} annotators' labels are layers")
        elif store.mode == INDEPENDENT:
            how = "independent project: your labels are your own, hidden from the other annotators"
        else:
            how = "shared project: everyone edits one label set"
        mine = store.team.ranges().get(store.user)
        assigned = (f" · your frames: {ranges_text(mine)}, {self.session.assigned_reviewed()} of "
                    f"{len(self.session.assigned_frames())} reviewed" if mine else "")
        return f"**{plain(store.user)}** · {how}{assigned}"

    def progress_text(self) -> str:
        rows = progress(self.tab.app.store)
        if not rows:
            return "No annotator has acted yet."
        assigned = self.tab.app.store.team.ranges()
        lines = ["| annotator | assigned | reviewed there | reviewed | actions | time |", "|---|---|---|---|---|---|"]
        for r in rows:
            where = ranges_text(assigned.get(r["annotator"], [])) or "–"
            lines.append(f"| {plain(r['annotator'])} | {where} ({r['assigned']}) | {r['reviewed_assigned']} | "
                         f"{r['reviewed']} | {r['actions']} | {r['seconds'] / 60:.0f} min |")
        return "\n".join(lines)

    def agreement_text(self) -> str:
        ws, app = self.tab.ws, self.tab.app
        frames = app.dataset.frames
        labels = {name: {f.key: g for f in frames if (g := ws.team_store(name).correction(f.key)) is not None}
                  for name in ws.team}
        model = None
        if ws.model is not None and app.work.ready(MODEL):
            def model(chosen):
                return {f.key: a.groups for f in chosen if (a := ws.annotation(MODEL, f)) is not None}
        report = agreement(app.dataset, labels, model, PAGE_RESAMPLES)
        lines = [f"**Agreement** ({sum(v > 0 for v in report['disagreement'].values())} frames differ, "
                 f"{len(self.session.open_disagreements())} not yet settled)"]
        for r in report["pairs"]:
            if not r["frames"]:
                lines.append(f"- {plain(r['a'])} / {plain(r['b'])}: no frame reviewed by both")
                continue
            ci = r["alpha_ci"]
            alpha = "n/a" if r["alpha"] is None else f"{r['alpha']:.2f}" + (f" ({ci[0]:.2f}–{ci[1]:.2f})" if ci else "")
            beside = ", ".join(f"DANTE vs {plain(w)} {r[f'model_vs_{w}']['T=1 f1']:.2f}" for w in (r["a"], r["b"])
                               if f"model_vs_{w}" in r)
            lines.append(f"- {plain(r['a'])} / {plain(r['b'])} on {r['frames']} frames: F1 {r['T=1 f1']:.2f} (T=1), "
                         f"{r['T=2/3 f1']:.2f} (T=2/3), alpha {alpha}" + (f"; {beside}" if beside else ""))
        return "\n".join(lines)

    def draw(self, force: bool = False) -> None:
        """The tables at most every REFRESH_SECONDS; a change within that time is drawn once it has passed
        (never left stale until the next click)."""
        self.gui_who.content = self.who_text()
        wait = REFRESH_SECONDS - (time.monotonic() - self._drawn_at)
        if not force and wait > 0:
            if not self._catching_up:
                self._catching_up = True
                timer = threading.Timer(wait, self._catch_up)
                timer.daemon = True  # never holds up a stopping viewer
                timer.start()
            return
        self._drawn_at = time.monotonic()
        self.gui_progress.content = self.progress_text()
        if self.tab.ws.team:
            self.gui_agreement.content = self.agreement_text()
