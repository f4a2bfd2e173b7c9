"""The Review tab: accept the suggestion, accept and play, a range of the timeline accepted or given this
frame's groups, step and seek (unreviewed, uncertain, mistakes), the scores of the shown layer against
the labels, its F1 frame by frame and the learning curve of the suggestions; and the plain playback
controls of the Layers tab."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import viser
import viser.uplot

from app.logic.pause_memory import PauseMemory
from app.logic.playback import STOPS, PageClock, Player, PlaySettings
from app.logic.review import f1_line
from app.logic.text import plain
from app.logic.workspace import LABELS

KEYS_HELP = ("B / N previous / next frame · Enter accept · P accept and play (P or Esc stops) · "
             "D take the model's groups · G new group · J join the group of the next click · X alone · "
             "Esc clear selection · Z (or Ctrl+Z) undo · Y (Ctrl+Y, Ctrl+Shift+Z) redo · "
             "M next mistake (Shift+M previous) · R next unreviewed · U next uncertain · Space play · "
             "Home reset view · I / O a range's first / last frame")


class ReviewPanel:
    def __init__(self, tab):
        self.tab, self.session = tab, tab.session
        gui, guarded, n = tab.gui, tab.guarded, len(tab.app.dataset)
        self._curve = None  # the per-frame F1 drawn last
        self.gui_accept = gui.add_button("Accept suggestion", icon=viser.Icon.CHECK, color="green",
                                         hint="the suggested labels become this frame's labels (Enter)")
        self.gui_accept.on_click(guarded(lambda _: self.accept()))
        self.play = AcceptAndPlay(tab, self.take_model)
        moves = {"Previous frame": lambda: tab.step(-1), "Next frame": lambda: tab.step(1),
                 "Next unreviewed": tab.next_unreviewed, "Next uncertain": self.next_uncertain,
                 "Previous mistake": lambda: self.mistake(-1), "Next mistake": lambda: self.mistake(1)}
        for label, options, hint in (
                ("Step", ("Previous frame", "Next frame"), "B / N"),
                ("Find", ("Next unreviewed", "Next uncertain"),
                 "R: the next frame nobody reviewed · U: the unreviewed frame the model is least sure of"),
                ("Mistake", ("Previous mistake", "Next mistake"),
                 "Shift+M / M: where the shown layer disagrees with the labels")):
            group = gui.add_button_group(label, options, hint=hint)
            group.on_click(guarded(lambda e: moves[e.target.value]()))
        with gui.add_folder("Keys", expand_by_default=False):
            gui.add_markdown(KEYS_HELP)
        self.gui_review = gui.add_markdown("")
        self.gui_background = gui.add_markdown("", visible=False)
        self.gui_scores = gui.add_markdown("")
        with gui.add_folder("Plots"):
            self.gui_f1 = gui.add_uplot(
                (np.arange(1, n + 1, dtype=float), np.full(n, np.nan)),
                (viser.uplot.Series(label="frame"), viser.uplot.Series(label="T=1 F1", stroke="#0072b2", width=1.5)),
                scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(range=(0.0, 1.0))},
                title="T=1 F1 of the shown layer, frame by frame", aspect=2.4)
            self.gui_learning = gui.add_markdown("")
            self.gui_learning_curve = gui.add_uplot(
                (np.zeros(1), np.full(1, np.nan)),
                (viser.uplot.Series(label="review"),
                 viser.uplot.Series(label="T=1 F1", stroke="#009e73", width=1.5)),
                scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(range=(0.0, 1.0))},
                title="Suggestion vs your labels, last 50 reviews", aspect=2.4)
        self.play.add_margin_learning(gui)

    # -- actions ----------------------------------------------------------------------------------

    def accept(self) -> None:
        drawn = self.session.shown()  # before a pause's frames passed are accepted (which carries onto this one)
        self.tab.act(lambda: self.session.accept(drawn))

    def take_model(self) -> None:
        if self.session.ws.model is None:
            self.tab.notify("No model", "This page has no model layer.")
            return
        self.tab.act(self.session.take_model)

    def next_uncertain(self) -> None:
        self.tab.seek(self.session.next_uncertain, "Every frame is reviewed.")

    def mistake(self, direction: int) -> None:
        if self.session.layer == LABELS:
            self.tab.notify("Pick a layer", "Colour by the suggestions or a method (e.g. DANTE) to find its mistakes.")
            return
        self.tab.seek(lambda: self.session.next_mistake(direction),
                      f"{self.session.layer} agrees with the labels on every frame.")

    # -- drawing ----------------------------------------------------------------------------------

    def draw(self) -> None:
        app, s = self.tab.app, self.session
        reviewed = len(app.store.reviewed_keys())
        self.gui_review.content = (f"{reviewed} of {len(app.dataset)} frames reviewed · suggestions carried by the "
                                   f"**{app.ws.suggester.rule()}** rule (learnt from your reviews)")
        self.draw_scores()
        curve = app.work.f1_curve(s.layer)
        if curve is not None and curve is not self._curve:
            self._curve = curve
            self.gui_f1.data = (np.arange(1, len(app.dataset) + 1, dtype=float), curve)
        self.play.draw()
        self.draw_learning()

    def draw_learning(self) -> None:
        """The prequential learning curve and what the model learnt from the reviews."""
        app = self.tab.app
        learnt = app.ws.learning_curve()
        if learnt and len(learnt) != len(self.gui_learning_curve.data[0]):
            self.gui_learning_curve.data = (np.arange(1, len(learnt) + 1, dtype=float), np.array(learnt))
        self.gui_learning.content = app.work.learning_status()

    def draw_scores(self) -> None:
        working = self.tab.app.work.background_status()
        self.gui_background.visible = bool(working)
        if working:
            self.gui_background.content = f"Working in the background (the page answers meanwhile): {plain(working)}"
        s = self.session
        if s.layer == LABELS:
            self.gui_scores.content = "Showing the labels themselves; pick another layer to score it against them."
            return
        shown, ref = s.shown(), s.reference()
        this = f1_line(ref, shown) if shown is not None and ref is not None else "no label for this frame"
        where = plain(self.tab.where) + "\n\n" if self.tab.where else ""
        self.gui_scores.content = (f"**{plain(s.layer)} vs the labels**\n\nThis frame: {this}\n\n"
                                   f"{where}{self.tab.app.work.dataset_score(s.layer)}")


RANGE_MARKS = {"Starts here (I)": True, "Ends here (O)": False}
DRAW_WAIT = 3.0  # seconds playback waits for the page to draw a frame before it goes on regardless


class AcceptAndPlay:
    """Accept and play (app/logic/playback.py), and a range of the timeline accepted or given this frame's groups."""

    def __init__(self, tab, take_model: Callable[[], None]):
        self.tab = tab
        gui, guarded = tab.gui, tab.guarded
        self.page = PageClock()  # what this tab's page reports it drew (ViewerApp.hear_page)
        store = tab.session.ws.store  # what this person's pauses found, kept for the project and them
        memory = PauseMemory.of(None if store.in_memory else store.path, store.user)
        self.player = Player(tab.session, page=self.page, memory=memory)
        self.gui_play = gui.add_button("Accept and play", icon=viser.Icon.PLAYER_PLAY, color="green",
                                       hint="play from here, accepting the frames passed; P or Esc stops (P)")
        self.gui_play.on_click(guarded(lambda _: self.toggle()))
        self.gui_rate = gui.add_number("Accept and play rate (frames/s)", PlaySettings.rate, min=1.0, max=30.0,
                                       step=1.0)
        self.gui_margin = gui.add_number("Reaction margin (s)", PlaySettings.margin, min=0.0, max=5.0, step=0.1,
                                         hint="frames shown this long before a stop are not accepted")
        self.gui_drawn = gui.add_markdown("", visible=False)  # the rate the page actually drew
        self.gui_take_model = gui.add_button("Take the model's groups", hint="for this frame (D)")
        self.gui_take_model.on_click(guarded(lambda _: take_model()))
        self.gui_mark = gui.add_button_group("Range", list(RANGE_MARKS),
                                             hint="a range of frames: this frame starts (I) or ends (O) it; a "
                                                  "blue band over the timeline shows it")
        self.gui_mark.on_click(guarded(lambda e: self.mark(first=RANGE_MARKS[e.target.value])))
        self.gui_range = gui.add_markdown("", visible=False)
        self.gui_accept_range = gui.add_button("Accept the range", visible=False)
        self.gui_accept_range.on_click(guarded(lambda _: self.on_range(accept=True)))
        self.gui_give_range = gui.add_button("Give the range this frame's groups", visible=False)
        self.gui_give_range.on_click(guarded(lambda _: self.on_range(accept=False)))
        self.range: tuple[int, int] | None = None

    def add_margin_learning(self, gui) -> None:
        """The margin that follows the person (below the plots: the review tools keep their place)."""
        self.gui_learn_margin = gui.add_checkbox("Margin follows my reactions", PlaySettings.learn_margin,
                                                 hint="after each stop, the first frame you fix tells how long you "
                                                      "took to react; the margin becomes about the 90th percentile "
                                                      "of your last 10 reactions")
        self.gui_learnt = gui.add_markdown("", visible=False)  # the margin as learnt

    def toggle(self, key: bool = False) -> None:
        """P (`key`) or the button: start (or play on after a pause), or stop. The key pressed just after
        playback paused by itself stops it (the person reacted to what was playing); a click on the button,
        which then reads "Play on", plays on."""
        with self.tab.lock:
            if self.player.press_stops() if key else self.player.playing:
                self.halt()
                return
            self.player.settings = PlaySettings(rate=float(self.gui_rate.value), margin=float(self.gui_margin.value),
                                                learn_margin=bool(self.gui_learn_margin.value))
            self.player.start()
        threading.Thread(target=self._run, daemon=True, name="accept-and-play").start()
        self.tab.draw()

    def halt(self) -> None:
        """The person stops playback (or acts elsewhere): the margin keeps what they may have missed."""
        with self.tab.lock:
            if self.player.playing or self.player.paused:
                accepted = self.player.stop()
                self.tab.notify("Playback stopped", f"{accepted} frame(s) accepted; this is the first frame not "
                                                    "accepted.")
                self.tab.show(self.tab.session.index)

    def discard(self) -> bool:
        """Undo during playback: it stops and accepts nothing (True), else nothing to do here (False)."""
        with self.tab.lock:
            if not (self.player.playing or self.player.paused):
                return False
            passed = self.player.discard()
            self.tab.notify("Playback stopped", f"None of the {passed} frame(s) it passed were accepted; Undo "
                                                "again takes back your last action.")
        self.tab.show(self.tab.session.index)
        return True

    def settle(self) -> None:
        """The person acts on the frame playback paused at: the frames passed before it are accepted."""
        with self.tab.lock:
            if self.player.playing:
                self.halt()
            elif self.player.paused:
                self.player.settle()

    def _run(self) -> None:
        tab, player = self.tab, self.player
        while player.playing and tab.client.client_id in tab.app.tabs:
            started = time.perf_counter()
            with tab.lock:
                if not player.playing:
                    break
                reason = player.advance()
                tab.show(tab.session.index)
                shown = tab.session.index
            if self.page.reporting:  # never ahead of the page: the next frame once this one is drawn
                self.page.wait_drawn(shown, timeout=DRAW_WAIT)
            if reason is not None:
                tab.notify("Paused", f"{STOPS[reason].capitalize()}: look, then P plays on (accepting the frames "
                                     "passed), Esc stops.")
                break
            time.sleep(max(0.0, 1.0 / player.settings.rate - (time.perf_counter() - started)))
        tab.draw()

    def mark(self, first: bool) -> None:
        """I or O, as in video editors: the current frame starts (or ends) the range; the other end stays
        where it was if the range still runs forward, else it moves here too."""
        here = self.tab.session.index
        a, b = self.range or (here, here)
        a, b = (here, max(b, here)) if first else (min(a, here), here)
        self.range = (a, b)
        self.tab.draw()

    def on_range(self, accept: bool) -> None:
        if self.range is None:
            return
        s, (a, b) = self.tab.session, self.range
        self.settle()
        self.tab.act(lambda: s.accept_range(a, b) if accept else s.give_range(a, b))
        self.range = None
        self.draw()

    def draw(self) -> None:
        p = self.player
        self.gui_play.label = "Stop (P)" if p.playing else ("Play on (P)" if p.paused else "Accept and play")
        self.gui_play.icon = viser.Icon.PLAYER_STOP if p.playing else viser.Icon.PLAYER_PLAY
        rate = self.page.drawn_rate() if p.playing else None
        self.gui_drawn.visible = rate is not None
        if rate is not None:
            self.gui_drawn.content = (f"Drawn at {rate:.1f} frames/s (asked {p.settings.rate:g}); only frames "
                                      "drawn are accepted")
        known, set_margin = p.reactions.seconds[-p.reactions.WINDOW:], float(self.gui_margin.value)
        self.gui_learnt.visible = bool(self.gui_learn_margin.value)
        self.gui_learnt.content = (f"Margin **{p.reactions.margin(set_margin):.2f} s** from your last {len(known)} "
                                   f"reactions ({min(known):.2f}–{max(known):.2f} s)" if len(known) >= p.reactions.LEAST
                                   else f"Margin {set_margin:g} s until {p.reactions.LEAST} stops are known "
                                        f"({len(known)} so far)")
        if self.range is not None:
            self.gui_range.content = f"Range: frames **{self.range[0] + 1}–{self.range[1] + 1}** (Esc forgets it)"
        self.gui_range.visible = self.gui_accept_range.visible = self.gui_give_range.visible = self.range is not None


class PlaybackControls:
    """Play the frames at a chosen rate, or at the recorded speed."""

    def __init__(self, tab):
        self.tab, self.playing = tab, False
        gui = tab.gui
        self.gui_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
        self.gui_play.on_click(tab.guarded(lambda _: self.toggle()))
        self.gui_speed = gui.add_slider("Speed (frames/s)", 0.5, 30.0, 0.5, 4.0)
        self.gui_timing = gui.add_checkbox("Play at recorded speed", tab.app.recorded_timing,
                                           hint="wait between frames as long as the recording did")

    def toggle(self) -> None:
        self.playing = not self.playing
        self.gui_play.label = "Pause" if self.playing else "Play"
        self.gui_play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        if self.playing:
            threading.Thread(target=self._play, daemon=True, name="playback").start()

    def _play(self) -> None:
        tab, frames = self.tab, self.tab.app.dataset.frames
        while self.playing and tab.client.client_id in tab.app.tabs:
            started, before = time.perf_counter(), tab.session.frame.time
            tab.show((tab.session.index + 1) % max(len(frames), 1))
            wait = frame_wait(before, tab.session.frame.time, float(self.gui_speed.value), self.gui_timing.value)
            time.sleep(max(0.0, wait - (time.perf_counter() - started)))


def frame_wait(before: float, after: float, speed: float, recorded: bool, longest: float = 10.0) -> float:
    """Seconds between showing a frame taken at `before` and the next, taken at `after`: as long as the
    recording waited (`recorded`, at most `longest`; a jump back to the start waits as at `speed`), else
    one frame at `speed` frames/s."""
    if recorded and after > before:
        return min(after - before, longest)
    return 1.0 / speed


