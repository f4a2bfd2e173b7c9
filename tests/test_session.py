"""The page's state without a browser: suggestions carried forward, review navigation, undo, colours."""

from __future__ import annotations

import dataclasses
import itertools
import json
import random

import numpy as np
import pytest

from annotators.base import Annotation
from annotators.human.edits import fewest_edits, join_group, make_alone, new_group
from annotators.human.labels import ProjectLabels
from annotators.human.suggestions import MAX_CARRY
from annotators.human.tracks import track
from app.logic.session import Session
from app.logic.workspace import LABELS, SUGGESTED, Workspace
from dante.frames import Frame, canonical_groups, same_partition, singletons

from helpers import Fixed, partitions, scene

IDS = ("a", "b", "c", "d", "e", "f")
TRUTH = (("a", "b", "c"), ("d", "e"), ("f",))


def still_scene(n_frames: int = 30, groups=None) -> list[Frame]:
    """People standing still in two circles, one frame a second, unlabelled."""
    xy = np.array([[0, 0], [0.8, 0], [0.4, 0.7], [4, 0], [4.8, 0], [8, 8]], float)
    return [Frame(f"{t:.1f}", float(t), IDS, xy, np.zeros((6, 1)), groups) for t in range(n_frames)]


def workspace(tmp_path, frames, model_groups=TRUTH, carry=True):
    from dante import Dataset

    ds = Dataset("still", frames, sha256={"still": "x"})
    store = ProjectLabels(tmp_path / "c.sqlite", ds, user="tester")
    return Workspace(ds, {"DANTE": Fixed(model_groups)}, store, carry=carry)


def test_an_edit_carries_forward_and_accept_takes_it(tmp_path):
    """An edit at frame 0 is suggested on the frames after it (marked carried) up to MAX_CARRY frames
    on; Accept makes it a frame's labels."""
    ws = workspace(tmp_path, still_scene(MAX_CARRY + 10))
    s = Session(ws)
    s.select(["f"])
    s.arm_join()
    s.click("d")  # f joins d and e
    wanted = (("a", "b", "c"), ("d", "e", "f"))
    assert same_partition(s.shown(), wanted) and s.reviewed()
    s.step(1)
    assert ws.store.carried(s.frame.key) is not None and same_partition(s.shown(), wanted)
    assert s.accept() and s.reviewed() and same_partition(ws.store.correction(s.frame.key), wanted)
    frames = ws.dataset.frames
    assert ws.store.carried(frames[1 + MAX_CARRY].key) is not None and ws.store.entry(frames[2 + MAX_CARRY].key) is None
    assert same_partition(ws.groups(SUGGESTED, frames[2 + MAX_CARRY]), TRUTH)  # beyond it: the model


def test_carrying_stops_at_a_newer_correction_and_a_gap_in_time(tmp_path):
    """A correction carries up to the next reviewed frame, and never across a pause in the recording."""
    frames = still_scene(20)
    frames = frames[:12] + [dataclasses.replace(f, time=f.time + 100) for f in frames[12:]]
    ws = workspace(tmp_path, frames)
    s = Session(ws)
    s.go(6)
    s.accept()  # frame 6 keeps the model's groups
    s.go(0)
    s.select(["a", "b", "c"])
    s.alone()
    carried = [k for k in range(20) if ws.store.carried(frames[k].key) is not None]
    assert carried == [1, 2, 3, 4, 5] + [7, 8, 9, 10, 11]  # frame 6's own review carries it to the pause
    assert same_partition(ws.store.entry(frames[3].key).groups, (("a",), ("b",), ("c",), ("d", "e"), ("f",)))
    assert same_partition(ws.store.entry(frames[8].key).groups, TRUTH)


def test_one_undo_reverts_an_action_with_everything_it_carried(tmp_path):
    """Undo takes back the edit and the labels it carried to later frames; redo brings both back."""
    frames = still_scene(10)
    ws = workspace(tmp_path, frames)
    s = Session(ws)
    s.select(["a"])
    s.alone()
    assert all(ws.store.entry(f.key) is not None for f in frames)
    s.step(3)
    assert s.undo() == frames[0].key and s.index == 0
    assert all(ws.store.entry(f.key) is None for f in frames)
    s.redo()
    assert all(ws.store.entry(f.key) is not None for f in frames)
    log = ws.store.conn.execute("SELECT kind, carried FROM actions ORDER BY number").fetchall()
    assert [kind for kind, _ in log] == ["alone", "undo", "redo"]
    assert json.loads(log[0][1]) == [f.key for f in frames[1:]]


def test_the_reviewed_state_survives_a_restart(tmp_path):
    """Reviewed and carried frames come back as they were from the annotation project."""
    frames = still_scene(5)
    ws = workspace(tmp_path, frames)
    s = Session(ws)
    s.go(2)
    s.accept()
    again = ProjectLabels(tmp_path / "c.sqlite", ws.dataset)
    assert again.reviewed_keys() == [frames[2].key]
    assert [getattr(again.entry(f.key), "state", None) for f in frames] == [
        None, None, "reviewed", "carried", "carried"]


def test_frame_mode_carries_nothing(tmp_path):
    """With carrying off, an edit changes its own frame only."""
    ws = workspace(tmp_path, still_scene(5), carry=False)
    s = Session(ws)
    s.select(["a"])
    s.alone()
    assert [ws.store.entry(f.key) is not None for f in ws.dataset.frames] == [True, False, False, False, False]


def test_review_navigation_counts_mistakes_and_walks_unreviewed_frames(tmp_path):
    """Next mistake and 'k of n' follow the shown layer against the labels; Next unreviewed skips reviewed."""
    frames = still_scene(6, groups=TRUTH)
    frames[2] = frames[2].with_groups((("a", "b"), ("c",), ("d", "e"), ("f",)))
    frames[4] = frames[4].with_groups((("a", "b", "c", "d", "e"), ("f",)))
    ws = workspace(tmp_path, frames)
    s = Session(ws, layer="DANTE")
    ws.warm("DANTE")  # as the page does in the background: mistakes are counted on what is annotated
    assert s.mistakes() == [2, 4] and s.mistake_position() == (0, 2)
    assert s.next_mistake() == 2 and s.mistake_position() == (1, 2)
    assert s.next_mistake() == 4 and s.next_mistake(-1) == 2
    s.layer = LABELS
    assert s.next_mistake() is None
    s.go(0)
    s.accept()
    s.go(1)
    s.accept()
    s.go(0)
    assert s.next_unreviewed() == 2


def colour_of(tracks, frame: int, group: frozenset) -> int:
    return tracks.colours[tracks.ids[frame][group]]


def test_colours_follow_groups_over_frames_and_layers():
    """A group keeps its colour when someone joins or leaves; another layer's matching group takes it."""
    frames = [(("a", "b", "c"), ("d", "e"), ("f",)), (("a", "b", "c", "f"), ("d", "e")),
              (("a", "b"), ("c", "f"), ("d", "e"))]
    tracks = track(frames, palette=10)
    abc = colour_of(tracks, 0, frozenset("abc"))
    assert colour_of(tracks, 1, frozenset("abcf")) == abc  # f joined: still the same group
    assert tracks.ids[1][frozenset("abcf")] == tracks.ids[0][frozenset("abc")]
    assert tracks.ids[2][frozenset("ab")] not in tracks.ids[1].values()  # it split in halves: new groups
    assert colour_of(tracks, 2, frozenset("de")) == colour_of(tracks, 0, frozenset("de")) != abc
    from annotators.human.tracks import layer_colours

    other = layer_colours(tracks, 0, (("a", "b", "c", "d"), ("e", "f")), palette=10)
    de = colour_of(tracks, 0, frozenset("de"))
    assert other[frozenset("abcd")] == abc and other[frozenset("ef")] not in (abc, de)


def breadth_first(ids, start, goal) -> int:
    """The fewest new group / join / alone edits from start to goal, by search."""
    start, goal = canonical_groups(ids, start), canonical_groups(ids, goal)
    frontier, seen, d = {start}, {start}, 0
    while goal not in frontier:
        d += 1
        nxt = set()
        for g in frontier:
            for r in range(1, len(ids) + 1):
                for people in itertools.combinations(ids, r):
                    nxt |= {new_group(ids, g, people), make_alone(ids, g, people)}
                    nxt |= {join_group(ids, g, people, t) for t in ids if t not in people}
        frontier = nxt - seen
        seen |= frontier
    return d


def test_the_edit_plan_is_the_fewest_and_works():
    """Applied in order the plan gives the truth, and no shorter sequence of edits does (by search)."""
    ids = IDS[:5]
    every = [canonical_groups(ids, p) for p in partitions(list(ids))]
    rng = random.Random(1)
    for _ in range(60):
        shown, truth = rng.choice(every), rng.choice(every)
        plan = fewest_edits(ids, shown, truth)
        g = shown
        for edit in plan:
            g = edit.apply(ids, g)
        assert same_partition(g, truth)
        assert len(plan) == breadth_first(ids, shown, truth)


def test_uncertain_frames_come_first(tmp_path):
    """Frames whose affinities sit near one half are ranked before confident ones."""
    frames = still_scene(4)

    class Wavering(Fixed):
        def annotate(self, frame):
            a = super().annotate(frame)
            return Annotation(a.groups, np.full_like(a.affinities, 0.5) if frame.key == "2.0" else a.affinities)

    ws = workspace(tmp_path, frames)
    ws.replace_layer("DANTE", Wavering(TRUTH))
    assert Session(ws).uncertain_order()[0] == 2


def test_on_a_large_input_next_uncertain_ranks_only_what_the_warm_up_worked_out(tmp_path):
    """Before the background warm-up, a large input's uncertainty is not computed by the key: nothing is
    ranked; once warmed, every unreviewed frame is."""
    ws = workspace(tmp_path, still_scene(4))
    ws.inline = False  # as on data beyond INLINE_WORK person pairs
    s = Session(ws)
    assert s.uncertain_order() == [] and not ws.cache["DANTE"]
    ws.warm_uncertainty()
    assert sorted(s.uncertain_order()) == [0, 1, 2, 3]


def test_assisted_review_works_on_a_recording_and_on_a_users_csv(tmp_path):
    """Loaded as the viewer loads them, a recording and a CSV file carry an edit forward and accept it."""
    from dante import load_dataset
    from dante.data.csv_format import write_csv
    from dante.data.recording import Recorder

    frames = still_scene(5)
    with Recorder(tmp_path / "session.jsonl") as recorder:
        for f in frames:
            recorder.write(f)
    write_csv(tmp_path / "mine.csv", frames)
    for path in (tmp_path / "session.jsonl", tmp_path / "mine.csv"):
        ds = load_dataset(path)
        store = ProjectLabels(tmp_path / f"{path.stem}.sqlite", ds, user="tester")
        s = Session(Workspace(ds, {"DANTE": Fixed(TRUTH)}, store))
        s.select(["f"])
        s.arm_join()
        s.click("d")
        wanted = (("a", "b", "c"), ("d", "e", "f"))
        s.step(1)
        assert store.carried(s.frame.key) is not None and same_partition(s.shown(), wanted), path.name
        assert s.accept() and same_partition(store.correction(s.frame.key), wanted)


def test_views_of_every_frame_never_wait_for_the_model(tmp_path):
    """The timeline's states and the mistake count of a model layer annotate nothing themselves: on a
    dataset the model has not warmed, they cost no model call (a 50,000-frame CSV never showed its first
    frame while every frame's suggestion was computed inside them)."""
    ds = scene(5, 200, seed=3)
    ds.frames = [f.with_groups(None) for f in ds.frames]  # unlabelled: the suggestion falls back on the model
    calls = []

    class Counting(Fixed):
        def annotate(self, frame):
            calls.append(frame.key)
            return super().annotate(frame)

    ws = Workspace(ds, {"DANTE": Counting(singletons(ds.frames[0].ids))}, ProjectLabels(tmp_path / "c.sqlite", ds))
    s = Session(ws)
    assert s.shown() is not None and calls == [ds.frames[0].key]  # the frame on screen is computed
    assert s.states().count("unreviewed") == 200 and s.mistake_position() == (0, 0)
    assert calls == [ds.frames[0].key]
    ws.warm("DANTE")
    assert len(calls) == 200 and len(s.states()) == 200


@pytest.mark.slow
def test_baselines_too_slow_for_the_crowd_are_left_out_with_a_reason():
    """Frames of 1,100 people: GCFF and the DS heuristic are off (minutes per frame), each with a note."""
    import warnings

    from annotators.baselines import too_large
    from annotators.methods import page_layers

    crowd = scene(1100, 1, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        layers = page_layers(crowd)
    assert not {"GCFF", "DS heuristic"} & set(layers) and set(too_large(crowd)) == {"GCFF", "DS heuristic"}
    assert "built for up to 300" in too_large(crowd)["GCFF"]
    assert {"GCFF", "DS heuristic"} <= set(page_layers(scene(6, 2, seed=1)))


def test_two_tabs_editing_one_frame_at_the_same_moment_keep_both_edits(tmp_path):
    """Two tabs of one page, released together by a barrier, each take a different person out of one group:
    in every trial both edits are kept (the base partition is read inside the store's write)."""
    import threading
    import time

    ds = scene(8, 2, seed=1)
    f = ds.frames[0]
    ws = Workspace(ds, {}, ProjectLabels(tmp_path / "c.sqlite", ds), carry=False)
    suggestion = ws.suggestion

    def slow_suggestion(frame, compute=True):  # a page's base read takes a moment: the race window opens
        groups = suggestion(frame, compute)
        time.sleep(0.01)
        return groups

    ws.suggestion = slow_suggestion  # type: ignore[method-assign]
    tabs = [Session(ws, origin="A"), Session(ws, origin="B")]
    for trial in range(20):
        ws.store.set(f, (tuple(f.ids),))
        barrier = threading.Barrier(2)

        def edit(s, pid, barrier):
            s.select([pid])
            barrier.wait()
            s.alone()

        threads = [threading.Thread(target=edit, args=(s, pid, barrier)) for s, pid in zip(tabs, f.ids[:2])]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        groups = ws.store.correction(f.key)
        assert groups is not None and (f.ids[0],) in groups and (f.ids[1],) in groups, (trial, groups)


def test_the_page_names_groups_with_the_ids_of_the_exports(tmp_path):
    """The legend's group ids are the JSON export's group_ids, frame by frame."""
    from annotators.human.export import export_text

    ds = scene(8, 12, seed=2)
    ws = Workspace(ds, {}, ProjectLabels(tmp_path / "c.sqlite", ds))
    exported = json.loads(export_text(ds, ws.store, "json"))["frames"]
    for k, f in enumerate(ds.frames):
        ids = ws.group_ids(k, f.groups)
        assert [ids.get(frozenset(g)) for g in f.truth] == exported[k]["group_ids"]


def test_an_accept_over_another_annotators_unseen_edit_is_refused_naming_them(tmp_path):
    """bob edits frame 1 after ann's page drew it (before her poll): ann's Enter is refused with who changed
    it and bob's labels stay; once her page draws the frame again, Enter accepts what it shows."""
    import pytest

    from dante.errors import UserError

    data = scene(6, 5, seed=2)
    path = tmp_path / "c.sqlite"
    ann = Session(Workspace(data, {}, ProjectLabels(path, data, user="ann"), carry=False), origin="tab a")
    bob = ProjectLabels(path, data, user="bob")
    f = data.frames[0]
    ann.note_drawn()
    bob.set(f, singletons(f.ids))
    with pytest.raises(UserError, match="changed by bob"):
        ann.accept()
    assert ann.ws.store.correction(f.key) == singletons(f.ids)
    ann.note_drawn()
    assert ann.accept() is False  # it shows bob's labels now: accepting them changes nothing


def test_an_accept_after_this_tabs_own_edit_is_not_refused(tmp_path):
    """The tab's own edit, not yet redrawn, is no one else's change: Enter accepts."""
    data = scene(6, 5, seed=2)
    s = Session(Workspace(data, {}, ProjectLabels(tmp_path / "c.sqlite", data, user="ann"), carry=False),
                origin="tab a")
    s.note_drawn()
    s.select([data.frames[0].ids[0]])
    assert s.alone()
    s.go(1)
    s.note_drawn()
    s.go(0)
    assert s.accept() is False  # reviewed already by the edit; nothing refused


def test_a_crowd_too_large_for_a_handler_is_shown_before_the_model_annotates_it(tmp_path, monkeypatch):
    """Beyond FRAME_INLINE_PEOPLE a frame's model groups are not computed by showing it: the frame is
    pending, and known once the model has annotated it."""
    import app.logic.layer_cache as layer_cache_module

    monkeypatch.setattr(layer_cache_module, "FRAME_INLINE_PEOPLE", 5)  # the still scene's 6 people count as a crowd
    ws = workspace(tmp_path, still_scene(3))
    s = Session(ws)
    assert s.shown() is None and s.pending() and not ws.known(SUGGESTED, s.frame)
    ws.annotation("DANTE", s.frame)  # what the tab's worker does
    assert not s.pending() and same_partition(s.shown(), TRUTH)


def test_accept_is_refused_while_a_crowds_groups_are_being_computed(tmp_path, monkeypatch):
    """An accept on a frame drawn without its groups saves nothing and says why; once drawn it saves them."""
    import app.logic.layer_cache as layer_cache_module
    from dante.errors import UserError

    monkeypatch.setattr(layer_cache_module, "FRAME_INLINE_PEOPLE", 5)
    ws = workspace(tmp_path, still_scene(3))
    s = Session(ws)
    with pytest.raises(UserError, match="still being computed"):
        s.accept(s.shown())
    assert not s.reviewed() and ws.store.version == 0
    ws.annotation("DANTE", s.frame)
    assert s.accept(s.shown()) and same_partition(ws.store.correction(s.frame.key), TRUTH)


def test_taking_the_models_groups_is_refused_while_a_crowds_are_being_computed(tmp_path, monkeypatch):
    """D on a crowd the model has not annotated yet saves nothing and says why (the page has not shown them)."""
    import app.logic.layer_cache as layer_cache_module
    from dante.errors import UserError

    monkeypatch.setattr(layer_cache_module, "FRAME_INLINE_PEOPLE", 5)
    ws = workspace(tmp_path, still_scene(3))
    s = Session(ws, layer=LABELS)
    with pytest.raises(UserError, match="still being computed"):
        s.take_model()
    assert not s.reviewed()
    ws.annotation("DANTE", s.frame)
    assert s.take_model() and same_partition(ws.store.correction(s.frame.key), TRUTH)


def test_a_crowd_within_the_limit_is_annotated_when_shown(tmp_path):
    """Up to FRAME_INLINE_PEOPLE the shown groups are computed at once: nothing is pending."""
    ws = workspace(tmp_path, still_scene(3))
    s = Session(ws)
    assert not s.pending() and same_partition(s.shown(), TRUTH)


def test_a_poll_that_finds_another_viewers_actions_does_not_wait_for_learning_from_them(tmp_path, monkeypatch):
    """The project's poll hands another writer's frames to the learning thread and returns: scoring the
    suggestion rules on them (seconds on a large frame) never holds up the next poll."""
    import threading

    from _page_driver import wait_for

    data = scene(6, 20, seed=4)
    store = ProjectLabels(tmp_path / "c.sqlite", data)
    store.claim()
    ws = Workspace(data, {}, store)
    release, learnt = threading.Event(), []

    def slow_learn(k: int) -> None:
        learnt.append(k)
        release.wait(60)

    monkeypatch.setattr(ws.suggester, "learn", slow_learn)
    other = ProjectLabels(tmp_path / "c.sqlite", data, user="other")
    frame = data.frames[3]
    assert other.act(frame, tuple((p,) for p in frame.ids))
    poll = threading.Thread(target=ws.poll, daemon=True)
    poll.start()
    poll.join(20)
    try:
        assert not poll.is_alive() and ws.store.entry(frame.key) is not None  # applied, not waiting on learning
        wait_for(lambda: learnt == [3], 20)  # ... which goes on beside it
    finally:
        release.set()
