"""Accept and play, without viser: from the current frame, frames follow one another at a rate the
person sets, each showing its suggestion as if the frames before it had been accepted (app/logic/session.py's
preview); the frames passed are accepted in one action.

The person stops it (the play key or Esc): the frames shown within a reaction margin before the stop and
the frame shown at the stop are not accepted (a person stops a little late, so a wrong frame just passed
is never accepted), and the view goes back to the first frame not accepted. Playback also pauses by
itself where a change is likely (the reasons in STOPS), showing that frame: the frames passed wait; the
person's next act on it (play on, accept, an edit) accepts them, while a stop instead treats the pause
as the moment of stopping, margin and all. The clock is a parameter, so a simulated annotator plays in
simulated time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from annotators.human.suggestions import carried
from app.logic.pause_memory import PauseMemory
from app.logic.session import Session
from app.logic.workspace import SUGGESTED
from dante.frames import Groups, same_partition, singletons

# The keystroke-level model the effort benchmark counts time with (benchmarks/correction_effort.py), fixed
# and never tuned: seconds per key press, per person clicked, per decision (a frame looked at, an edit).
KEY, PERSON, DECISION = 0.28, 1.3, 1.35
# A pause where only the model sees a change costs the person a look and a key when nothing changed, and
# when something did it saves the stop key and the reaction the stop needed (the frames shown within the
# margin, shown again once playback goes on): it pays while the share of such pauses that find a frame to
# fix stays at model_precision(margin) or above (0.56 at a margin of 1 s). The page counts, over the last
# MODEL_WINDOW of them, how many did, and pauses for the model only while the share stays there.
MODEL_WINDOW = 20



def model_precision(margin: float) -> float:
    """The least share of pauses for the model that must find a frame to fix for them to save time."""
    cost, saving = DECISION + KEY, KEY + margin
    return cost / (cost + saving)


STOPS = {
    "break": "a break in time",
    "people": "people arrived or left",
    "change": "the transition model sees a change the suggestion does not",
    "model": "the model sees a change the suggestion does not",
    "end": "the last frame",
}


@dataclass(frozen=True)
class PlaySettings:
    rate: float = 5.0  # frames per second
    margin: float = 1.0  # seconds before a stop whose frames are not accepted: a person's reaction (the page's
    # box sets it per tab)
    stops: frozenset[str] = frozenset({"break", "people", "change", "model"})  # where playback stops by itself
    learn_margin: bool = False  # the margin follows the person's reactions (see Reactions) once it knows a few


class Reactions:
    """A person's reaction times, learnt from their stops: after a stop the first frame they fix is the
    wrong frame they reacted to, so the time from its showing to the stop is one reaction. The margin
    that follows them is about the 90th percentile of the last WINDOW (a stop after a slower reaction
    accepts a wrong frame, which they step back to)."""

    WINDOW, LEAST, SHARE = 10, 3, 0.9  # reactions kept; needed before the margin follows; the percentile
    LONGEST = 5.0  # seconds: a longer gap between showing and stop is not a reaction (they looked away)

    def __init__(self) -> None:
        self.seconds: list[float] = []
        self._last_stop: tuple[float, dict[int, float]] | None = None  # when, and when each frame was shown

    def stopped(self, at: float, shown: dict[int, float]) -> None:
        self._last_stop = (at, shown)

    def fixed(self, index: int) -> None:
        """The person fixes frame `index`: the first fix after a stop of a frame it showed is a reaction."""
        if self._last_stop is None:
            return
        at, shown = self._last_stop
        self._last_stop = None
        if index in shown and 0.0 <= at - shown[index] <= self.LONGEST:
            self.seconds.append(at - shown[index])

    def forget_stop(self) -> None:
        self._last_stop = None

    def margin(self, otherwise: float) -> float:
        """The margin that follows the person (`otherwise` until they stopped LEAST times)."""
        recent = sorted(self.seconds[-self.WINDOW:])
        if len(recent) < self.LEAST:
            return otherwise
        return recent[min(len(recent) - 1, int(self.SHARE * len(recent)))]


class PageClock:
    """What the page itself reported (app/page/overlays.py's script): when it drew each frame and when a stop
    key or button was pressed, in the page's own milliseconds. A stop then accepts only frames the page
    drew, and only those drawn more than the margin before the press, counted on the page's clock."""

    def __init__(self) -> None:
        self.lock = threading.Condition()
        self.drawn: dict[int, float] = {}  # frame index -> when the page last drew it (ms)
        self.stops: list[float] = []  # when the page saw a stop pressed (ms)

    def report(self, kind: str, index: int, at: float) -> None:
        with self.lock:
            if kind == "drawn":
                self.drawn[index] = at  # the latest time it was drawn (the page reports each change of frame)
            else:
                self.stops.append(at)
            self.lock.notify_all()

    @property
    def reporting(self) -> bool:
        """Whether the page reports what it draws (a browser does; a script driving a Session does not)."""
        with self.lock:
            return bool(self.drawn)

    def wait_drawn(self, index: int, timeout: float) -> bool:
        with self.lock:
            return self.lock.wait_for(lambda: index in self.drawn, timeout)

    def stop_time(self, after: float, timeout: float) -> float | None:
        """When the page saw the stop pressed after `after` (waiting up to `timeout` s for its report: it
        may come after the key reached the server), else the last frame it drew; None when it reported
        nothing."""
        with self.lock:
            self.lock.wait_for(lambda: any(t > after for t in self.stops), timeout)
            later = [t for t in self.stops if t > after]
            if later:
                return later[0]
            return max(self.drawn.values()) if self.drawn else None

    def pressed_after(self, after: float, timeout: float) -> float | None:
        """When the page saw a stop pressed after `after` (waiting up to `timeout` s for its report), else None."""
        with self.lock:
            self.lock.wait_for(lambda: any(t > after for t in self.stops), timeout)
            return next((t for t in self.stops if t > after), None)

    def drawn_times(self) -> dict[int, float]:
        """A copy of when each frame was last drawn (reports keep arriving on the server's own thread)."""
        with self.lock:
            return dict(self.drawn)

    def drawn_rate(self, last: int = 10) -> float | None:
        """Frames drawn per second over the last `last` frames the page drew."""
        with self.lock:
            times = sorted(self.drawn.values())[-last:]
        return frames_per_second(times)


def frames_per_second(times: Sequence[float]) -> float | None:
    """Frames per second of frames drawn at `times` (the page's clock, ms, in order; None: too few to say)."""
    return (len(times) - 1) / ((times[-1] - times[0]) / 1000) if len(times) > 2 and times[-1] > times[0] else None


@dataclass
class Passed:
    index: int
    groups: Groups  # what it showed
    shown_at: float  # clock time


class Player:
    """One tab's accept-and-play: idle, playing, or paused where a change is likely."""

    def __init__(self, session: Session, settings: PlaySettings = PlaySettings(),
                 clock: Callable[[], float] = time.monotonic, page: PageClock | None = None,
                 memory: PauseMemory | None = None):
        self.session, self.settings, self.clock = session, settings, clock
        self.page = page  # what the browser drew and when (None: only the server's clock)
        self.passed: list[Passed] = []  # playing: every frame shown, the current one last; paused: those before it
        self.paused_at: float | None = None  # when it paused by itself
        self.stopped_by: str | None = None  # why it paused, last time
        # pauses for a model not judged yet (their frame not reviewed yet): where, what it showed, which model
        # ... and per model, per pause judged: was the frame fixed? (Kept per project and annotator by `memory`.)
        self.memory = memory or PauseMemory(None)
        self.model_pauses, self.paused_on = self.memory.load(("model", "change"))
        self.reactions = Reactions()
        session.on_edit = self.reactions.fixed

    @property
    def margin(self) -> float:
        """Seconds before a stop whose frames are not accepted: the setting, or what the person's reactions
        say where the margin learns them."""
        return self.reactions.margin(self.settings.margin) if self.settings.learn_margin else self.settings.margin

    @property
    def playing(self) -> bool:
        return bool(self.passed) and self.paused_at is None

    @property
    def paused(self) -> bool:
        return self.paused_at is not None

    def start(self) -> None:
        """Play from the current frame, which shows its suggestion (after a pause: the frames passed are
        accepted first)."""
        self.settle()
        self.reactions.forget_stop()
        s = self.session
        s.layer, s.preview = SUGGESTED, None
        shown = s.shown() or singletons(s.frame.ids)
        s.preview, self.stopped_by = shown, None
        self.passed = [Passed(s.index, shown, self.clock())]

    def press_stops(self) -> bool:
        """Whether the play key, pressed now, stops: while playing, and within the reaction margin after
        playback paused by itself (the person meant to stop what they saw playing, not to play on). Where
        the page reports what it draws, the margin starts when it drew the pause (on its clock; a pause
        it has not drawn yet is one the person cannot have seen: the press stops)."""
        if self.playing:
            return True
        if self.paused_at is None:
            return False
        drawn = self._drawn_in_this_playback()
        if drawn is not None:
            shown = drawn.get(self.session.index)
            if shown is None:
                return True
            pressed = self.page.pressed_after(shown, timeout=0.5)  # type: ignore[union-attr]
            return pressed is None or pressed - shown < 1000 * self.margin
        return self.clock() - self.paused_at < self.margin

    def _drawn_in_this_playback(self) -> dict[int, float] | None:
        """When the page drew each frame since this playback's first (page ms); None where it reports nothing."""
        page = self.page
        if page is None or not page.reporting or not self.passed:
            return None
        drawn = page.drawn_times()
        start = drawn.get(self.passed[0].index, 0.0)
        return {k: t for k, t in drawn.items() if t >= start}

    def change(self, index: int, groups: Groups) -> str | None:
        """Why frame `index`, about to show `groups` after the frame before it, is where a change is likely."""
        ws, stops = self.session.ws, self.settings.stops
        frames, runs = ws.dataset.frames, ws.suggester.runs
        if index >= len(frames):
            return "end"
        if "break" in stops and runs[index] != runs[index - 1]:
            return "break"
        if "people" in stops and set(frames[index].ids) != set(frames[index - 1].ids):
            return "people"
        transition = ws.suggester.transition
        if "change" in stops and transition is not None and self.model_pauses_pay("change"):
            previous = self.passed[-1]
            expected = transition.annotate(frames[previous.index], previous.groups, frames[index]).groups
            if not same_partition(expected, groups) and not same_partition(expected, carried(previous.groups,
                                                                                                  frames[index])):
                return "change"
        if "model" in stops and self.model_pauses_pay("model"):
            now, before = ws.model_annotation(frames[index]), ws.model_annotation(frames[index - 1])
            if (now is not None and before is not None and not same_partition(now.groups, groups)
                    and not same_partition(now.groups, before.groups)):
                return "model"
        return None

    def advance(self) -> str | None:
        """Show the next frame, or pause where a change is likely (returning why; None: still playing)."""
        if not self.playing:
            return None
        s, last = self.session, self.passed[-1]
        frames = s.ws.dataset.frames
        index = last.index + 1
        groups = (s.ws.suggester.follow(frames[last.index], last.groups, frames[index])
                  if index < len(frames) else last.groups)
        reason = self.change(index, groups)
        if reason is not None:
            self.stopped_by, self.paused_at = reason, self.clock()
            if reason in self.model_pauses:
                self.paused_on.append((index, groups, reason))
                self.memory.save(self.model_pauses, self.paused_on)
            if index >= len(frames):  # the last frame stays shown, waiting with the others
                index = self.passed.pop().index
            s.go(index)
            s.preview = groups  # what the frame will hold once the frames passed are accepted: drawn as saved
            return reason
        s.go(index)
        s.preview = groups
        self.passed.append(Passed(index, groups, self.clock()))
        return None

    def model_pauses_pay(self, reason: str = "model") -> bool:
        """Pausing where only a model (DANTE: "model"; the transition model: "change") sees a change has
        found frames to fix often enough lately; each model's pauses are judged on their own."""
        self._judge_model_pauses()
        recent = self.model_pauses[reason][-MODEL_WINDOW:]
        return len(recent) < 5 or sum(recent) >= model_precision(self.margin) * len(recent)

    def _judge_model_pauses(self) -> None:
        """Each pause for a model whose frame is reviewed now: did the person fix what it showed? (Judged
        once the frame is reviewed, whenever: after a stop the person may come back to it later.)"""
        store, frames = self.session.ws.store, self.session.ws.dataset.frames
        waiting = []
        for index, shown, reason in self.paused_on:
            given = store.correction(frames[index].key) if index < len(frames) else None
            if given is None:
                waiting.append((index, shown, reason))
            else:
                self.model_pauses[reason].append(not same_partition(given, shown))
        judged = len(waiting) < len(self.paused_on)
        self.paused_on = waiting[-MODEL_WINDOW:]
        if judged:
            self.memory.save(self.model_pauses, self.paused_on)

    def settle(self) -> int:
        """After a pause, the person acts on the frame it shows: the frames passed are accepted, up to the
        first the page never drew (where it reports what it draws); the view then goes back to that one."""
        if not self.paused:
            return 0
        drawn = self._drawn_in_this_playback()
        kept = self.passed
        if drawn is not None:
            kept = self.passed[:next((k for k, p in enumerate(self.passed) if p.index not in drawn), len(self.passed))]
        first = self.passed[len(kept)].index if len(kept) < len(self.passed) else None
        accepted = self._accept(kept)
        if first is not None:
            self.session.go(first)
        return accepted

    def stop(self) -> int:
        """The person stopped: accept what was passed before the reaction margin (never the frame shown
        at the stop), go back to the first frame not accepted; returns how many frames were accepted."""
        if not self.passed:
            self.paused_at = None
            return 0
        before = self.passed if self.paused else self.passed[:-1]
        kept = self._seen_long_enough(before)
        first = self.passed[len(kept)].index if len(kept) < len(self.passed) else self.session.index
        accepted = self._accept(kept)
        self.session.go(first)
        return accepted

    def _seen_long_enough(self, before: list[Passed]) -> list[Passed]:
        """The frames passed that the person saw for longer than the margin before stopping, in order up to
        the first that was not: on the page's clock where the page reports what it drew (a frame it never
        drew is never accepted), else on the server's."""
        page, margin = self.page, self.margin
        stop = None
        if page is not None and page.reporting and len(self.passed) > 1:  # a stop pressed once playback moved on
            stop = page.stop_time(after=page.drawn_times().get(self.passed[1].index, 0.0), timeout=1.0)
        drawn = self._drawn_in_this_playback() if stop is not None else None
        if stop is not None and drawn:
            at = stop if self.paused_at is None else min(stop, max(drawn.values()))
            # drawn in this playback (not on an earlier visit), and long enough before the stop
            ok = [p for p in before if (t := drawn.get(p.index)) is not None and t <= at - 1000 * margin]
            if self.paused_at is None:  # a stop after a pause says when the pause came, not the reaction
                self.reactions.stopped(at / 1000, {p.index: drawn[p.index] / 1000 for p in self.passed
                                                   if p.index in drawn})
        else:
            at = self.paused_at if self.paused_at is not None else self.clock()
            ok = [p for p in before if p.shown_at <= at - margin]
            if self.paused_at is None:
                self.reactions.stopped(at, {p.index: p.shown_at for p in self.passed})
        kept = []
        for p, q in zip(before, ok + [None] * len(before)):
            if p is not q:
                break
            kept.append(p)
        return kept

    def discard(self) -> int:
        """Undo pressed while playing or paused: playback ends and accepts nothing of what it passed (the
        view stays); returns how many frames were passed."""
        passed = len(self.passed)
        self.passed, self.paused_at = [], None
        self.session.preview = None
        return passed

    def _accept(self, passed: list[Passed]) -> int:
        """The passed frames not yet reviewed, accepted as shown in one action; playback ends."""
        s = self.session
        todo = [p for p in passed if not s.ws.store.is_reviewed(s.ws.dataset.frames[p.index].key)]
        self.passed, self.paused_at = [], None
        s.preview = None
        if todo:
            s.ws.act_span([(p.index, p.groups) for p in todo], "accept and play", [p.groups for p in todo], s.origin)
        return len(todo)
