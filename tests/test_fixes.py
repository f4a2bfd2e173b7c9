"""One-press fixes: the likeliest groups for one person, ranked by the model and the reviewed frames around."""

from __future__ import annotations

import numpy as np
from test_session import IDS, TRUTH, still_scene, workspace

from annotators.human.fixes import OFFERED, ranked_fixes
from app.logic.session import Session
from dante import load_dataset
from dante.frames import group_of, same_partition

from conftest import needs_data

SHOWN = (("a", "b"), ("c", "d", "e"), ("f",))  # c is with d and e; the truth has c with a and b


def affinities(groups, ids=IDS, high=0.9, low=0.1) -> np.ndarray:
    together = np.array([[any(p in g and q in g for g in groups) for q in ids] for p in ids])
    return np.where(together, high, low)


def test_the_models_group_comes_first_and_is_one_whole_group():
    """With the model's affinities, c's first fix puts c with a and b (its true group), leaving d and e."""
    fixes = ranked_fixes(IDS, SHOWN, "c", affinities(TRUTH), TRUTH)
    assert fixes[0].members == ("a", "b", "c") and fixes[0].label() == "with a, b"
    assert same_partition(fixes[0].groups, TRUTH)


def test_the_group_shown_is_never_offered_and_alone_always_is():
    """No fix leaves the person where they are; 'alone' is among the candidates (ranked last here)."""
    fixes = ranked_fixes(IDS, SHOWN, "c", affinities(TRUTH), TRUTH, limit=10)
    assert ("c", "d", "e") not in [f.members for f in fixes]
    assert ("c",) in [f.members for f in fixes] and len({f.members for f in fixes}) == len(fixes)
    assert len(ranked_fixes(IDS, SHOWN, "c", affinities(TRUTH), TRUTH)) == OFFERED


def test_a_model_sure_the_person_stands_alone_ranks_alone_first():
    """Where every affinity of c is low, 'alone' is the first fix."""
    alone = (("a", "b"), ("c",), ("d", "e"), ("f",))
    fixes = ranked_fixes(IDS, SHOWN, "c", affinities(alone), alone)
    assert fixes[0].label() == "alone"


def test_a_reviewed_neighbour_ranks_its_group_first_without_a_model():
    """With no affinities, the group c had in the reviewed frame after (absent people ignored) comes first."""
    after = (("a", "c", "z"), ("b",), ("d", "e", "f"))
    fixes = ranked_fixes(IDS, SHOWN, "c", neighbours=[after])
    assert fixes[0].members == ("a", "c")


def test_without_evidence_nearer_groups_come_first():
    """No affinities nor neighbours: the group whose nearest member stands closest to the person first."""
    xy = np.array([[0, 0], [0.8, 0], [0.4, 0.7], [4, 0], [4.8, 0], [8, 8]], float)
    fixes = ranked_fixes(IDS, (("a", "b"), ("c",), ("d", "e"), ("f",)), "c", positions=xy)
    assert fixes[0].members == ("a", "b", "c") and fixes[-1].members != ("c",)


def test_a_fix_is_one_saved_action_and_undo_takes_it_back(tmp_path):
    """Session.apply_fix saves the offered groups in one action; one undo restores what was shown."""
    ws = workspace(tmp_path, still_scene(3), model_groups=TRUTH)
    s = Session(ws)
    s.select(["c"])
    s.alone()  # c stands alone: the model still says a, b, c
    before = ws.store.actions
    s.select(["c"])
    assert s.fixes()[0].members == ("a", "b", "c")
    assert s.apply_fix(1) and ws.store.actions == before + 1
    assert same_partition(ws.store.correction(s.frame.key), TRUTH)
    s.undo()
    assert group_of(ws.store.correction(s.frame.key))["c"] == {"c"}
    assert not s.apply_fix(OFFERED + 1)  # nobody selected, or no such fix: nothing happens


def test_dragging_a_person_onto_another_joins_their_group(tmp_path):
    """Session.drag_join: f joins d's group in one action; onto oneself, nothing."""
    ws = workspace(tmp_path, still_scene(2))
    s = Session(ws)
    assert not s.drag_join("f", "f")
    assert s.drag_join("f", "d")
    assert group_of(ws.store.correction(s.frame.key))["f"] == {"d", "e", "f"}


@needs_data
def test_on_cocktail_the_model_offers_a_fix_most_wrong_people_need():
    """On Cocktail Party's first frames, with everyone alone shown, the shipped model's first three fixes
    for a grouped person hold their true group for most of them."""
    from annotators.dante_model import dante_annotator

    data = load_dataset("cocktail")
    model = dante_annotator(data)
    hits = tried = 0
    for frame in data.frames[:40:4]:
        a = model.annotate(frame)
        for g in (g for g in frame.truth if len(g) > 1):
            person = g[0]
            offered = ranked_fixes(frame.ids, None, person, a.affinities, a.groups, positions=frame.positions)
            hits += frozenset(g) in {frozenset(f.members) for f in offered}
            tried += 1
    assert tried >= 10 and hits >= 0.6 * tried, (hits, tried)
