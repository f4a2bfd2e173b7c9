"""GCFF and the Dominant Sets heuristic on clear F-formations and on Cocktail Party."""

from __future__ import annotations

import numpy as np
import pytest

from annotators.baselines import HeldOutBaseline, cross_validate_baseline, tune
from annotators.gcff import GCFF, GCFFParams, expansion_move, visibility
from annotators.heuristic import DSHeuristic

from conftest import needs_data
from helpers import annotated, frame_of, ring, scene


def partition(groups):
    return sorted(sorted(g) for g in groups)


SCENES: dict[str, tuple[list, list[list[str]]]] = {
    "circle of five": (ring(0, 0, 5), [["p0", "p1", "p2", "p3", "p4"]]),
    "vis-a-vis": ([(0, 0, 0), (1.2, 0, 180)], [["p0", "p1"]]),
    "L-shape": ([(0, 0, 0), (0.6, -0.6, 90)], [["p0", "p1"]]),
    "two groups side by side": (ring(0, 0, 3) + ring(3.0, 0, 4), [["p0", "p1", "p2"], ["p3", "p4", "p5", "p6"]]),
    "back to back": ([(0, 0, 180), (0.6, 0, 0)], [["p0"], ["p1"]]),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_gcff_finds_clear_f_formations(name):
    """GCFF (stride 0.7 m as published for Cocktail Party, MDL 0.5 m²) groups textbook formations correctly."""
    people, truth = SCENES[name]
    found = GCFF(GCFFParams(stride=0.7, mdl=0.5)).annotate(frame_of(people)).groups
    expected = partition(truth + [[f"p{k}"] for k in range(len(people)) if not any(f"p{k}" in g for g in truth)])
    assert partition(found) == expected


def test_published_visibility_charges_the_person_behind():
    """Seen from a centre, k straight behind j at twice j's distance pays 100^(1 * 2) cm² = 1 m²; j pays
    nothing, nor does anyone whose proposal is too far from the centre to count."""
    positions = np.array([[0.5, 0.0], [1.0, 0.0], [0.0, 3.0]])
    props = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 2.0]])
    cost = visibility(positions, props, np.zeros((1, 2)), mdl=1.0)[:, 0]
    assert cost == pytest.approx([0.0, 1.0, 0.0])


def test_an_expansion_move_pays_label_costs():
    """Moving everyone onto one centre is chosen only when it saves more MDL than it costs."""
    U = np.array([[0.0, 0.5], [0.5, 0.0]])
    assert expansion_move(U, np.array([0, 1]), 0, mdl=2.0).tolist() == [0, 0]
    assert expansion_move(U, np.array([0, 1]), 0, mdl=0.2).tolist() == [0, 1]


@pytest.mark.parametrize("name", ["circle of five", "vis-a-vis", "two groups side by side"])
def test_ds_heuristic_finds_clear_f_formations(name):
    """The hand-made affinities with Dominant Sets group the clear formations too."""
    people, truth = SCENES[name]
    assert partition(DSHeuristic().annotate(frame_of(people)).groups) == partition(truth)


@needs_data
@pytest.mark.slow
@pytest.mark.parametrize("method", ["gcff", "ds-heuristic"])
def test_baselines_cross_validate_on_cocktail(cocktail, method):
    """Both baselines tune per fold and score all five folds of Cocktail Party within the test budget."""
    result = cross_validate_baseline(cocktail, method, log=lambda m: None)
    assert len(result["folds"]) == 5 and 0.5 < result["overall"]["T=1 f1"] < 1.0
    held_out = HeldOutBaseline(method, result)
    first_test = result["tuned"][0]["test_keys"][0]
    f = cocktail.frames[cocktail.index_of(first_test)]
    assert held_out.by_key[first_test] is not held_out.fallback and annotated(held_out, f)


@pytest.mark.slow  # tunes on a dataset
def test_tuning_improves_on_the_default():
    """The coordinate search never ends worse than the published default on its own frames."""
    from annotators.baselines import f1_of

    frames = scene(10, 30, seed=3).frames
    params, f1 = tune("gcff", frames, n_angles=2)
    assert f1 >= f1_of("gcff", GCFFParams(), frames) - 1e-12
