"""Correcting at the speed of change: the data's own labels as a rule, accept and play, a range of the
timeline, the model recalibrated from the reviews, the learning curve."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import pytest
import torch

from annotators.base import Annotation
from annotators.human.labels import ProjectLabels
from annotators.human.online import Calibration, OnlineLearner
from app.logic.playback import PageClock, Player, PlaySettings
from app.logic.session import Session
from app.logic.workspace import SUGGESTED, Workspace
from dante import Dataset, Frame
from dante.frames import same_partition

from conftest import needs_data
from helpers import Fixed, annotated

IDS = ("a", "b", "c", "d", "e", "f")
TRUTH = (("a", "b", "c"), ("d", "e"), ("f",))
LATER = (("a", "b"), ("c",), ("d", "e", "f"))  # the groups after the change
XY = np.array([[0, 0], [0.8, 0], [0.4, 0.7], [4, 0], [4.8, 0], [8, 8]], float)


def frames_of(groups_by_frame) -> list[Frame]:
    return [Frame(f"{t:.1f}", float(t), IDS, XY, np.zeros((6, 1)), g) for t, g in enumerate(groups_by_frame)]


def workspace(tmp_path, frames, model_groups=TRUTH) -> Workspace:
    ds = Dataset("still", frames, sha256={"still": "x"})
    return Workspace(ds, {"DANTE": Fixed(model_groups)}, ProjectLabels(tmp_path / "c.sqlite", ds, user="tester"))


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def played(tmp_path, frames: int):
    """Accept and play from frame 0 of 20 unlabelled frames at 5 frames/s, `frames` frames on (no pause)."""
    ws = workspace(tmp_path, frames_of([None] * 20))
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(rate=5.0, margin=0.4), clock)
    player.start()
    for _ in range(frames):
        clock.now += 0.2
        assert player.advance() is None
    return ws, s, clock, player


def test_an_accept_never_replaces_the_data_own_labels_with_carried_ones(tmp_path):
    """Frames that came with labels keep suggesting them after an accept on the frame before (the labels
    rule starts first), so Enter on the next frame saves that frame's own labels."""
    own = [TRUTH] * 5 + [LATER] * 5
    ws = workspace(tmp_path, frames_of(own))
    s = Session(ws)
    s.accept()
    assert all(ws.store.carried(f.key) is None for f in ws.dataset.frames)
    s.go(6)
    assert same_partition(s.shown(), LATER)
    s.accept()
    assert same_partition(ws.store.correction(ws.dataset.frames[6].key), LATER)
    assert ws.suggester.rule(labelled=True) == "labels"


def test_carrying_takes_over_labelled_frames_once_their_labels_need_more_edits(tmp_path):
    """Where the data's labels are wrong (everyone alone) and the reviews keep the same groups, the rule
    learnt on labelled frames turns to carrying, and a correction then carries into them."""
    wrong = tuple((p,) for p in IDS)
    ws = workspace(tmp_path, frames_of([wrong] * 30), model_groups=wrong)
    s = Session(ws)
    for k in range(3):  # the annotator fixes three frames in a row
        s.go(k)
        s.select(["a", "b", "c"])
        s.new_group()
        s.select(["d", "e"])
        s.new_group()
    assert ws.suggester.rule(labelled=True) == "carry"
    assert same_partition(ws.groups(SUGGESTED, ws.dataset.frames[3]), TRUTH)


def test_accept_and_play_accepts_what_passed_and_one_undo_reverts_it(tmp_path):
    """Playing from frame 0 and stopping at frame 6 accepts the frames shown before the reaction margin,
    in one action; the view goes back to the first frame not accepted; one undo takes it all back."""
    ws, s, clock, player = played(tmp_path, 6)
    clock.now += 0.1  # half a frame into frame 6
    assert player.stop() == 5  # frames 0-4; frame 5 was shown 0.3 s before the stop, 6 at it
    reviewed = [k for k, f in enumerate(ws.dataset.frames) if ws.store.is_reviewed(f.key)]
    assert reviewed == [0, 1, 2, 3, 4] and s.index == 5 and ws.store.actions == 1
    assert ws.store.undo() is not None
    assert not any(ws.store.is_reviewed(f.key) for f in ws.dataset.frames)


def stop_after(player, s, clock, reaction: float) -> int:
    """Play on from the current frame; the next frame is wrong and the person stops `reaction` s after it
    shows, then fixes it (an edit): returns that frame."""
    player.start()
    clock.now += 0.2
    player.advance()
    wrong, shown = s.index, clock.now
    while clock.now + 0.2 < shown + reaction:
        clock.now += 0.2
        player.advance()
    clock.now = shown + reaction
    player.stop()
    s.go(wrong)
    s.select(["f"])
    s.new_group()  # the edit that tells the page which frame the person reacted to
    s.go(wrong + 8)
    return wrong


@pytest.mark.parametrize("learn", [True, False])
def test_the_margin_follows_the_reactions_the_fixes_after_stops_show(tmp_path, learn):
    """Three stops 0.6, 0.9 and 0.7 s after the wrong frame showed, each followed by a fix of that frame:
    learning, the margin becomes their 90th percentile (0.9 s); not learning, it stays as set."""
    ws = workspace(tmp_path, frames_of([None] * 40))
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(rate=5.0, margin=0.4, learn_margin=learn), clock)
    assert player.margin == 0.4
    for reaction in (0.6, 0.9, 0.7):
        stop_after(player, s, clock, reaction)
    assert player.reactions.seconds == pytest.approx([0.6, 0.9, 0.7])
    assert player.margin == (pytest.approx(0.9) if learn else 0.4)


def test_an_accept_after_a_stop_teaches_the_margin_nothing(tmp_path):
    """Enter on a frame after a stop is no reaction: only the first edit after a stop counts."""
    ws = workspace(tmp_path, frames_of([None] * 20))
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(rate=5.0, margin=0.4, learn_margin=True), clock)
    player.start()
    for _ in range(4):
        clock.now += 0.2
        player.advance()
    player.stop()
    s.accept()
    player.start()
    assert player.reactions.seconds == []


def test_undo_during_playback_stops_it_and_accepts_nothing(tmp_path):
    """Undo while playing (or paused) ends playback with nothing accepted: no action is made, so the
    press is never spent accepting frames only to take them back."""
    ws, s, clock, player = played(tmp_path, 6)
    assert player.discard() == 7
    assert not player.playing and not player.paused and ws.store.actions == 0 and s.index == 6
    assert s.preview is None


def test_playback_pauses_where_people_arrive_and_playing_on_accepts_the_frames_passed(tmp_path):
    """A newcomer pauses playback on the frame they appear in, accepting nothing yet; P plays on and the
    frames passed are accepted."""
    frames = frames_of([None] * 10)
    frames[4] = Frame(frames[4].key, 4.0, IDS[:5], XY[:5], np.zeros((5, 1)))
    ws = workspace(tmp_path, frames)
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(), clock)
    player.start()
    reasons = []
    for _ in range(4):
        clock.now += 0.2
        reasons.append(player.advance())
    assert reasons == [None, None, None, "people"] and player.paused and s.index == 4
    assert ws.store.actions == 0
    player.start()
    assert [k for k, f in enumerate(frames) if ws.store.is_reviewed(f.key)] == [0, 1, 2, 3]


def test_the_play_key_within_the_margin_after_a_pause_stops_instead_of_playing_on(tmp_path):
    """P pressed 0.1 s after playback paused by itself (the person reacting to what played) stops; pressed
    after the margin it plays on."""
    frames = frames_of([None] * 10)
    frames[4] = Frame(frames[4].key, 4.0, IDS[:5], XY[:5], np.zeros((5, 1)))
    ws = workspace(tmp_path, frames)
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(margin=0.4), clock)
    player.start()
    for _ in range(4):
        clock.now += 0.2
        player.advance()
    assert player.paused
    clock.now += 0.1
    assert player.press_stops()
    clock.now += 0.4
    assert not player.press_stops()


class Changing(Fixed):
    """A model that sees TRUTH until frame 4 and LATER from then on."""

    def annotate(self, frame):
        self.groups = TRUTH if frame.time < 4 else LATER
        return super().annotate(frame)


def test_an_automatic_pause_draws_what_enter_saves(tmp_path):
    """Playback from an unreviewed frame pauses where someone leaves (frame 5); the page draws the labels the
    frame will hold once the frames passed are accepted (carried from them), not the model's new groups,
    and Enter saves exactly what was drawn."""
    frames = frames_of([None] * 10)
    frames[4] = Frame(frames[4].key, 4.0, IDS[:5], XY[:5], np.zeros((5, 1)))
    ds = Dataset("still", frames, sha256={"still": "x"})
    ws = Workspace(ds, {"DANTE": Changing(TRUTH)}, ProjectLabels(tmp_path / "c.sqlite", ds, user="tester"))
    s, clock = Session(ws), Clock()
    player = Player(s, PlaySettings(), clock)
    player.start()
    for _ in range(4):
        clock.now += 0.2
        player.advance()
    drawn = s.shown()
    model = ws.model_annotation(frames[4])
    assert player.paused and s.index == 4 and model is not None and not same_partition(drawn, model.groups)
    player.settle()
    assert s.accept(drawn) and same_partition(ws.store.correction(frames[4].key), drawn)


def test_a_range_is_accepted_or_given_this_frame_groups_in_one_action(tmp_path):
    """Accept the range takes each frame's suggestion; giving it this frame's groups takes these."""
    ws = workspace(tmp_path, frames_of([None] * 12))
    s = Session(ws)
    assert s.accept_range(2, 5) and ws.store.actions == 1
    assert [k for k, f in enumerate(ws.dataset.frames) if ws.store.is_reviewed(f.key)] == [2, 3, 4, 5]
    s.go(8)
    s.select(["c"])
    s.alone()
    assert s.give_range(8, 11) and ws.store.actions == 3
    assert all(same_partition(ws.store.correction(ws.dataset.frames[k].key), s.shown()) for k in range(8, 12))


def test_the_learning_curve_scores_what_each_frame_suggested_against_the_labels_given(tmp_path):
    """Prequential: accepted suggestions score 1, a frame the person had to fix scores its suggestion."""
    ws = workspace(tmp_path, frames_of([None] * 6))
    s = Session(ws)
    s.accept()
    s.go(3)
    s.select(["d", "e", "f"])
    s.new_group()  # the suggestion {d, e} was wrong: T=1 F1 0.5 against {a,b,c},{d,e,f}
    assert ws.learning_curve() == [1.0, 0.75]


class Unsure(Fixed):
    """A model that leaves everyone alone, its affinities 0.45 within TRUTH's groups and 0.1 elsewhere:
    'apart' everywhere, which a shift of the logits the reviews teach puts right."""

    def annotate(self, frame):
        together = np.array([[any(p in g and q in g for g in TRUTH) for q in frame.ids] for p in frame.ids])
        A = np.where(together, 0.45, 0.1)
        np.fill_diagonal(A, 0)
        return Annotation(tuple((p,) for p in frame.ids), A)

    def digest(self):
        return None  # nothing of it is cached on disk


def test_a_candidate_is_adopted_by_the_edits_of_the_reviews_after_it_and_refused_when_it_saves_none(tmp_path):
    """Affinities that say 'apart' at 0.45 are fixed by a shift the reviews teach: judged on the next
    PREQUENTIAL reviewed frames it needs fewer edits, so it is adopted; for a model already right it saves
    nothing and is refused, the network kept as it came."""
    from annotators.human.online import PREQUENTIAL

    frames = frames_of([None] * 50)
    ds = Dataset("still", frames, sha256={"still": "x"})
    store = ProjectLabels(tmp_path / "c.sqlite", ds)
    for f in frames[:30]:
        store.set(f, TRUTH)
    model, right = Unsure(TRUTH), Fixed(TRUTH)
    learner, refusing = OnlineLearner(ds, store, model, model.annotate), OnlineLearner(ds, store, right, right.annotate)
    for each in (learner, refusing):
        each.observe()  # the frames it learns from are not judged
        assert [c.kind for c in each.fit()] == ["calibration"] and each.annotator() is each.base  # pending
    for f in frames[30:30 + PREQUENTIAL - 1]:
        store.set(f, TRUTH)
    assert not learner.observe() and learner.history[0].verdict == "pending"
    store.set(frames[30 + PREQUENTIAL - 1], TRUTH)
    assert learner.observe() and learner.history[0].verdict == "adopted"
    assert learner.history[0].edits_candidate < learner.history[0].edits_current
    assert same_partition(annotated(learner.annotator(), frames[45]), TRUTH)
    assert not refusing.observe() and refusing.history[0].verdict == "refused" and refusing.annotator() is right
    for f in frames[40:40 + PREQUENTIAL]:  # the scene breaks up: the network as it came is right again
        store.set(f, tuple((p,) for p in f.ids))
    assert learner.observe() and learner.history[0].verdict == "dropped" and learner.annotator() is model


class Near(Fixed):
    """A model that leaves everyone alone, its affinities 0.45 for people within 1.2 m and 0.1 farther:
    right, once the reviews teach a shift of its logits, whichever way the people stand."""

    def annotate(self, frame):
        d = np.linalg.norm(frame.positions[:, None] - frame.positions[None], axis=2)
        A = np.where(d < 1.2, 0.45, 0.1)
        np.fill_diagonal(A, 0)
        return Annotation(tuple((p,) for p in frame.ids), A)

    def digest(self):
        return None


XY_LATER = np.array([[0, 0], [0.8, 0], [8, -8], [4, 0], [4.8, 0], [4.4, 0.7]], float)  # LATER's groups


def judged_with_carrying(tmp_path, changing: bool):
    """A learner judging by the carried suggestion (rule: carry) on 40 reviewed frames of a scene that
    stands still (TRUTH) or switches between TRUTH and LATER on every frame; its first candidate."""
    from annotators.human.online import PREQUENTIAL
    from annotators.human.suggestions import Suggester

    layouts = [(XY, TRUTH), (XY_LATER, LATER)] if changing else [(XY, TRUTH)]
    frames = [Frame(f"{t:.1f}", float(t), IDS, layouts[t % len(layouts)][0], np.zeros((6, 1)))
              for t in range(30 + PREQUENTIAL)]
    truth = [layouts[t % len(layouts)][1] for t in range(len(frames))]
    ds = Dataset("moving" if changing else "still", frames, sha256={"x": "x"})
    store, model = ProjectLabels(tmp_path / "c.sqlite", ds), Near(TRUTH)
    learner = OnlineLearner(ds, store, model, model.annotate, networks=False,
                            suggester=Suggester(ds, store, model.annotate))
    for f, g in list(zip(frames, truth))[:30]:
        store.set(f, g)
    learner.observe()
    assert [c.kind for c in learner.fit()] == ["calibration"]
    for f, g in list(zip(frames, truth))[30:]:
        store.set(f, g)
    learner.observe()
    return learner.history[0]


def test_where_carrying_is_right_a_better_model_saves_no_edit_and_is_refused(tmp_path):
    """Judged by what the page suggests: in a still scene the carried labels need no edit with either
    model, so the calibration that puts the model right is refused."""
    c = judged_with_carrying(tmp_path, changing=False)
    assert (c.verdict, c.edits_current, c.edits_candidate) == ("refused", 0, 0)


def test_where_carrying_is_wrong_the_model_taken_with_d_judges_the_candidate(tmp_path):
    """Where the groups change on every frame the carried labels need two edits, the model as it came
    three after D, the calibrated one none after D: one edit a frame saved, so it is adopted."""
    from annotators.human.online import PREQUENTIAL

    c = judged_with_carrying(tmp_path, changing=True)
    assert (c.verdict, c.edits_current, c.edits_candidate) == ("adopted", 2 * PREQUENTIAL, PREQUENTIAL)


@needs_data
def test_a_retrained_network_is_a_candidate_of_a_dante_layer(tmp_path):
    """Where the layer is a DANTE model, a fit also retrains its networks on the reviewed frames (a way
    of NETWORK_WAYS, validation blocks choosing), judged like a calibration."""
    from annotators.dante_model import dante_annotator
    from annotators.human.online import NETWORK_WAYS
    from dante import load_dataset
    from dante.learn.checkpoint import DanteModel

    scene = load_dataset("synthetic:people=6,frames=40,seed=8")
    blind = Dataset(scene.name, [f.with_groups(None) for f in scene.frames], sha256=scene.sha256)
    store = ProjectLabels(tmp_path / "c.sqlite", blind)
    for f, t in zip(blind.frames[:24], scene.frames[:24]):
        store.set(f, t.truth)
    model = dante_annotator(blind)
    learner = OnlineLearner(blind, store, model, model.annotate)
    made = learner.fit()
    assert [c.kind for c in made][0] == "calibration" and made[1].kind in NETWORK_WAYS
    assert isinstance(made[1].learnt, DanteModel) and made[1].fitted_on == frozenset(f.key for f in blind.frames[:24])


def test_calibration_rescales_logits():
    """scale and shift act on the logit: the identity leaves affinities as they were."""
    A = np.array([[0, 0.2], [0.2, 0]])
    assert np.allclose(Calibration().affinities(A), A)
    assert Calibration(shift=2.0).affinities(A)[0, 1] > 0.5


@needs_data
@pytest.mark.slow
def test_on_cocktail_party_accept_and_play_needs_fewer_presses_than_frame_by_frame(tmp_path):
    """The simulated annotator of the benchmark, on the real data: every frame ends equal to its truth
    with one log entry per action, and playing costs far fewer presses and less time."""
    from correction_effort import annotate, scenario

    sc = scenario("cocktail", None)
    frame = annotate(sc, tmp_path / "frame.sqlite", "frame")
    play = annotate(sc, tmp_path / "play.sqlite", "play")
    assert frame["frames"] == play["frames"] == 320
    assert play["presses"] < 0.6 * frame["presses"] and play["estimated_seconds"] < 0.7 * frame["estimated_seconds"]


def test_a_stop_accepts_only_frames_the_page_drew_long_enough_before_it(tmp_path):
    """With the page reporting on its own clock: frames drawn more than the margin before the stop press are
    accepted, a frame the page never drew is not (nor any after it), whatever the server's clock says."""
    ws = workspace(tmp_path, frames_of([None] * 20))
    s, page, player = play_on_a_page(ws, 7, undrawn={5})  # the page never drew frame 5 (it fell behind)
    page.report("stop", 0, 1000.0 + 200 * 7 + 100)
    assert player.stop() == 5 and [k for k, f in enumerate(ws.dataset.frames) if ws.store.is_reviewed(f.key)] == \
        [0, 1, 2, 3, 4]
    assert s.index == 5  # back to the first frame not accepted


def play_on_a_page(ws, steps: int, undrawn: set[int]):
    """Accept and play from frame 0 at 5 frames/s, margin 0.4 s, `steps` frames on, on a page that reports
    drawing each frame 200 ms after the one before (frame 0 at 1000 ms), except those in `undrawn`."""
    s, clock, page = Session(ws), Clock(), PageClock()
    player = Player(s, PlaySettings(rate=5.0, margin=0.4), clock, page)
    page.report("drawn", 0, 1000.0)
    player.start()
    for k in range(1, steps + 1):
        clock.now += 0.2
        player.advance()
        if k not in undrawn:
            page.report("drawn", k, 1000.0 + 200 * k)
    return s, page, player


def paused_with_page(tmp_path, undrawn: set[int]):
    """Playback from frame 0 on a page reporting what it draws (but not `undrawn`), paused by itself at
    frame 4 where a newcomer appears; the page draws the pause (unless 4 is undrawn)."""
    frames = frames_of([None] * 10)
    frames[4] = Frame(frames[4].key, 4.0, IDS[:5], XY[:5], np.zeros((5, 1)))
    ws = workspace(tmp_path, frames)
    s, page, player = play_on_a_page(ws, 4, undrawn)
    assert player.paused and s.index == 4
    return ws, s, page, player


def test_playing_on_after_a_pause_accepts_only_the_frames_the_page_drew(tmp_path):
    """Frame 2 never drawn (the page fell behind): acting on the pause accepts frames 0-1 only and goes back
    to frame 2, which was never shown."""
    ws, s, page, player = paused_with_page(tmp_path, undrawn={2})
    assert player.settle() == 2
    assert [k for k, f in enumerate(ws.dataset.frames) if ws.store.is_reviewed(f.key)] == [0, 1] and s.index == 2


@pytest.mark.parametrize(("undrawn", "after_ms", "stops"), [(set(), 300, True), (set(), 600, False),
                                                             ({4}, 300, True), ({4}, 5000, True)])
def test_the_margin_after_a_pause_starts_when_the_page_drew_it(tmp_path, undrawn, after_ms, stops):
    """P within the margin (0.4 s) of the page drawing the pause stops, after it plays on; a pause the page
    has not drawn yet cannot have been seen, so P stops whenever it comes."""
    ws, s, page, player = paused_with_page(tmp_path, undrawn)
    drawn_pause = page.drawn_times().get(4, 1000.0 + 200 * 3)
    page.report("stop", 0, drawn_pause + after_ms)
    assert player.press_stops() is stops


def test_replay_waits_as_long_as_the_recording_did():
    """At recorded speed the wait between frames is their time apart (at most 10 s); otherwise, and when
    playback wraps to the start, one frame at the chosen rate."""
    from app.page.review_panel import frame_wait

    assert frame_wait(1.0, 1.2, speed=4.0, recorded=True) == pytest.approx(0.2)
    assert frame_wait(1.0, 61.0, speed=4.0, recorded=True) == 10.0
    assert frame_wait(9.0, 0.0, speed=4.0, recorded=True) == 0.25
    assert frame_wait(1.0, 1.2, speed=4.0, recorded=False) == 0.25


@pytest.mark.slow
@pytest.mark.parametrize("rate", [1.0, 2.0, 5.0])
@pytest.mark.parametrize("reaction", [0.3, 1.0, 1.5])
def test_the_effort_benchmark_ends_on_the_truth_at_any_rate_and_reaction(tmp_path, rate, reaction):
    """The simulated annotator stops `reaction` s after a wrong frame, steps back to what a late stop
    accepted and fixes it: every frame ends on its truth (the benchmark checks), every press counted."""
    from correction_effort import annotate, scenario

    sc = scenario("synthetic:people=14,frames=60,seed=2024,fps=2", None)  # the demo model errs on a few frames
    r = annotate(sc, tmp_path / "play.sqlite", "play", PlaySettings(rate=rate, margin=1.0), reaction)
    assert (r["reaction"], r["margin"], r["rate"]) == (reaction, 1.0, rate) and r["edits"] > 0
    assert r["true_changes"] >= r["changes_caught"] >= 0
    if reaction <= 1.0:
        assert r["wrong_accepted"] == 0  # within the margin: a wrong frame is never accepted
    else:  # slower than the margin: each late stop accepted the wrong frame, and it was stepped back to
        assert r["wrong_accepted"] > 0 and r["stepped_back"] >= r["wrong_accepted"]


def test_the_effort_benchmark_draws_reactions_within_the_spread_and_ends_on_the_truth(tmp_path):
    """`--reaction-spread 0.4 --learn-margin`: the reactions drawn vary (seeded: the same twice), the run
    ends on the truth, and the margin at the end is one the person's reactions gave."""
    from correction_effort import annotate, scenario

    sc = scenario("synthetic:people=14,frames=60,seed=2024,fps=2", None)
    settings = PlaySettings(rate=5.0, margin=1.0, learn_margin=True)
    runs = [annotate(sc, tmp_path / f"p{k}.sqlite", "play", settings, 1.0, 0.4, seed=3) for k in range(2)]
    assert runs[0]["reactions_drawn"] > 0 and runs[0]["reaction_spread"] == 0.4
    assert {k: v for k, v in runs[0].items() if k not in ("annotations", "seconds")} == {
        k: v for k, v in runs[1].items() if k not in ("annotations", "seconds")}
    assert 0.6 <= runs[0]["margin_at_end"] <= 1.4


def test_the_pages_actions_judge_the_learners_candidates_and_swap_the_layer(tmp_path):
    """PageWork (app/logic/page_work.py): a fit runs in the background once enough frames are reviewed;
    the reviews after it judge its candidates, and the adopted one becomes the model layer (every other
    frame reviewed: nothing carries into them, so each is judged by the model's groups alone)."""
    from annotators.human.online import EVERY, PREQUENTIAL, Learnt
    from annotators.names import MODEL
    from app.logic.page_work import PageWork

    from _page_driver import wait_for

    frames = frames_of([None] * (2 * (EVERY + PREQUENTIAL) + 5))
    ds = Dataset("still", frames, sha256={"still": "x"})
    work = PageWork(ds, {MODEL: Unsure(TRUTH)}, ProjectLabels(tmp_path / "c.sqlite", ds), lambda what: None)
    for k in range(0, 2 * EVERY, 2):
        work.ws.act(k, TRUTH, "accept")
    learner = work.learner
    assert learner is not None
    wait_for(lambda: learner.history and not work.learning.locked(), timeout=30)
    assert learner.history[0].verdict == "pending"
    for k in range(2 * EVERY, 2 * (EVERY + PREQUENTIAL), 2):
        work.ws.act(k, TRUTH, "accept")
    wait_for(lambda: learner.history[0].verdict != "pending" and not work.learning.locked(), timeout=30)
    assert learner.history[0].verdict == "adopted" and isinstance(work.ws.layers[MODEL], Learnt)
    assert same_partition(work.ws.groups(MODEL, frames[-1]), TRUTH)


def test_the_background_line_names_each_job_left_and_goes_once_the_warm_up_ends(tmp_path):
    """Before the warm-up every layer waits its turn, the model's first, and its uncertainty is to come;
    once every frame is annotated the line is empty (the panel hides it)."""
    from annotators.names import MODEL
    from app.logic.page_work import PageWork

    frames = frames_of([None] * 12)
    ds = Dataset("still", frames, sha256={"still": "x"})
    redraws: list[str] = []
    work = PageWork(ds, {"Other": Fixed(TRUTH), MODEL: Unsure(TRUTH)}, ProjectLabels(tmp_path / "c.sqlite", ds),
                    redraws.append)
    assert work.background_status() == "DANTE waiting · Other waiting · the model's certainty 0% of 12 frames"
    work.ws.progress[MODEL] = (6, 12)
    assert work.background_status().startswith("DANTE 50% of 12 frames · Other waiting")
    work._warm_up()
    assert work.background_status() == "" and redraws[-1] == "scores"


class ChangesAt:
    """A transition model that predicts LATER from frame `at` on and carries elsewhere (chances: its groups)."""

    def __init__(self, at: int):
        self.at = at

    def annotate(self, _previous, labels, frame):
        from annotators.human.suggestions import carried

        groups = LATER if float(frame.key) >= self.at else carried(labels, frame)
        A = np.array([[float(any(p in g and q in g for g in groups)) for q in frame.ids] for p in frame.ids])
        np.fill_diagonal(A, 0)
        return Annotation(groups, A)

    def observe(self, *_example):
        """It learns nothing from the reviews."""


def transition_workspace(tmp_path, frames, at: int) -> Workspace:
    ds = Dataset("still", frames, sha256={"still": "x"})
    return Workspace(ds, {"DANTE": Fixed(TRUTH)}, ProjectLabels(tmp_path / "c.sqlite", ds, user="tester"),
                     transition=cast(Any, ChangesAt(at)))  # stands in for TransitionSuggestions


def test_the_transition_rule_carries_where_it_learnt_to_and_its_chances_become_the_edges(tmp_path):
    """Reviews where the groups change at frame 5 as the transition model says: it becomes the rule (its
    suggestions needed no edit), its groups are what a review carries, and the model layer's edges on a
    frame it carries to are its chances given the frame before."""
    frames = frames_of([TRUTH] * 5 + [LATER] * 15)
    frames = [f.with_groups(None) for f in frames]
    ws = transition_workspace(tmp_path, frames, at=5)
    s = Session(ws)
    for k in range(8):
        s.go(k)
        ws.store.set(frames[k], TRUTH if k < 5 else LATER)
        ws.suggester.learn(k)
    assert "transition" in ws.suggester.rules and ws.suggester.rule() == "transition"
    assert ws.suggester.propose("transition", frames[4], TRUTH, frames[5]) == LATER
    edges = ws.edge_annotation("DANTE", frames[9])
    assert edges is not None and edges.groups == LATER
    assert edges.affinities is not None and edges.affinities[0, 1] == 1.0


def test_playback_pauses_where_the_transition_model_sees_a_change_the_suggestion_does_not(tmp_path):
    """Carrying TRUTH, playback pauses at frame 4 where the transition model predicts LATER; the pause is
    judged once the frame is reviewed (fixed: it paid)."""
    ws = transition_workspace(tmp_path, frames_of([None] * 10), at=4)
    s, clock = Session(ws), Clock()
    ws.store.set(ws.dataset.frames[0], TRUTH)
    player = Player(s, PlaySettings(stops=frozenset({"change"})), clock)
    s.go(1)
    player.start()
    reasons = []
    for _ in range(3):
        clock.now += 0.2
        reasons.append(player.advance())
    assert reasons == [None, None, "change"] and s.index == 4 and s.preview == TRUTH
    ws.store.set(ws.dataset.frames[4], LATER)
    assert player.model_pauses_pay("change") and player.model_pauses["change"] == [True]


def test_what_the_pauses_found_outlives_the_tab_for_that_project_and_annotator(tmp_path):
    """A pause judged, and one not judged yet, are there for a new tab (a reload) of the same project and
    annotator, which judges the second once its frame is reviewed; another annotator starts afresh."""
    from app.logic.pause_memory import PauseMemory

    ws = transition_workspace(tmp_path, frames_of([None] * 12), at=4)
    s, clock = Session(ws), Clock()
    ws.store.set(ws.dataset.frames[0], TRUTH)
    memory = PauseMemory.of(ws.store.path, ws.store.user)
    player = Player(s, PlaySettings(stops=frozenset({"change"})), clock, memory=memory)
    s.go(1)
    player.start()
    while player.advance() is None:
        clock.now += 0.2
    ws.store.set(ws.dataset.frames[4], LATER)
    player.model_pauses_pay("change")
    player.paused_on.append((9, TRUTH, "change"))  # a later pause, its frame not reviewed yet
    player.memory.save(player.model_pauses, player.paused_on)
    again = Player(Session(ws), PlaySettings(stops=frozenset({"change"})), clock,
                   memory=PauseMemory.of(ws.store.path, ws.store.user))
    assert again.model_pauses["change"] == [True] and [p[0] for p in again.paused_on] == [9]
    ws.store.set(ws.dataset.frames[9], TRUTH)  # reviewed as shown: that pause did not pay
    again.model_pauses_pay("change")
    assert again.model_pauses["change"] == [True, False] and again.paused_on == []
    other = PauseMemory.of(ws.store.path, "someone else").load(("model", "change"))
    assert other == ({"model": [], "change": []}, [])


def test_the_transition_model_learns_a_bias_that_needs_fewer_edits_and_adopts_it_only_then():
    """Reviews where every frame keeps its groups, on a model whose own bias makes changes: a candidate
    bias is fitted after EVERY reviews, judged on the next PREQUENTIAL, and adopted for needing fewer edits."""
    from annotators import transition_suggestions as ts
    from annotators.transition_suggestions import TransitionSuggestions
    from dante.learn.transition import TransitionConfig, TransitionModel, TransitionNet

    class Family:  # one hand-set model: logit 1.5 for pairs together before, -0.5 apart; its own bias 2 splits all
        folder = "x"

        def __init__(self):
            net = TransitionNet(TransitionConfig(hidden=4))
            with torch.no_grad():
                linear = [layer for layer in net.mlp if isinstance(layer, torch.nn.Linear)]
                for layer in linear:
                    torch.nn.init.zeros_(layer.weight)
                    torch.nn.init.zeros_(layer.bias)
                linear[0].weight[0, 0] = linear[1].weight[0, 0] = 1.0  # "together before" passes through
                linear[2].weight[0, 0], linear[2].bias[0] = 2.0, -0.5
            self.model = TransitionModel(TransitionConfig(hidden=4), net, bias=2.0)

        def trained_on(self, _digest):
            return False

        def model_for(self, _key, _held_out):
            return self.model

    frames = frames_of([TRUTH] * (ts.EVERY + ts.PREQUENTIAL + 1))
    learner = TransitionSuggestions(Dataset("still", frames, sha256={"still": "x"}), cast(Any, Family()))
    assert len(learner.annotate(frames[0], TRUTH, frames[1]).groups) == 6  # its own bias leaves everyone alone
    for k in range(1, len(frames)):
        learner.observe(frames[k - 1], TRUTH, frames[k], TRUTH)
    assert learner.history == [(1.0, True)] and learner.bias == 1.0
    assert learner.annotate(frames[0], TRUTH, frames[1]).groups == TRUTH
