"""The architecture choice of a fold's search, and the cost it weighs."""

import dataclasses

import numpy as np
import pytest

from dante.learn.config import SMALL
from dante.learn.crossval import choose_architecture
from dante.learn.model import DanteConfig
from dante.metrics import macro_f1


def rows(hits: list[bool]) -> np.ndarray:
    """Per-frame rows where a frame is either exactly right (P = R = 1) or wholly wrong (P = R = 0)."""
    return np.array([(1.0, 1.0, 1, 0, 0) if hit else (0.0, 0.0, 0, 1, 1) for hit in hits])


def candidate(hits: list[bool], multiply_adds: int, val_loss: float = 0.3) -> dict:
    r = rows(hits)
    return {"val_f1": macro_f1(r), "val_loss": val_loss, "multiply_adds": multiply_adds, "rows": r}


FRAMES = 40


def hits(n_right: int, first: int = 0) -> list[bool]:
    """Frames first .. first + n_right - 1 right, the others wrong."""
    return [first <= k < first + n_right for k in range(FRAMES)]


def test_the_cheaper_candidate_wins_when_validation_cannot_tell_them_apart():
    """One frame of forty between them, and they disagree on seven: the smaller network wins."""
    small, big = candidate(hits(30), 1000), candidate(hits(31, first=3), 4000)
    assert choose_architecture([small, big], "1se") is small
    assert 0 < small["se_vs_best"] and big["val_f1"] - small["val_f1"] < small["se_vs_best"]


def test_a_clearly_better_larger_candidate_wins():
    """Twenty frames of forty apart is far beyond a standard error: the larger network wins."""
    small, big = candidate(hits(15), 1000), candidate(hits(35), 4000)
    assert choose_architecture([small, big], "1se") is big


def test_candidates_of_equal_cost_compete_on_f1_alone():
    """Two dropouts of one size: the better validation F1 wins however close."""
    a, b = candidate(hits(30), 1000), candidate(hits(31), 1000)
    assert choose_architecture([a, b], "1se") is b


def test_rule_best_ignores_the_cost():
    """With rule "best" (the default) the highest validation F1 wins, the lower loss breaking a tie."""
    small, big = candidate(hits(30), 1000), candidate(hits(31, first=3), 4000)
    assert choose_architecture([small, big]) is big
    tied_small, tied_big = candidate(hits(30), 1000, 0.2), candidate(hits(30), 4000, 0.3)
    assert choose_architecture([tied_big, tied_small], "best") is tied_small
    with pytest.raises(ValueError, match="expected 1se or best"):
        choose_architecture([small], "fastest")


def test_multiply_adds_count_every_layer_and_the_context_people():
    """Hand count for the small network with 6 people: dyad twice, context four times, combine, output."""
    config = DanteConfig(dyad=SMALL["dyad"], context=SMALL["context"], combine=SMALL["combine"])
    dyad = 4 * 16 + 16 * 32
    context = 4 * 32 + 32 * 64
    combine = (32 + 32 + 64) * 64
    assert config.multiply_adds(6) == 2 * dyad + 4 * context + combine + 64
    nocontext = dataclasses.replace(config, use_context=False)
    assert nocontext.multiply_adds(6) == nocontext.multiply_adds(50) == 2 * dyad + 64 * 64 + 64


def test_settings_added_since_a_fold_was_recorded_take_their_defaults_at_any_depth():
    """A fold recorded before `pretraining.body_as_head` existed counts as trained with its default; a
    recorded setting that differs still differs."""
    import copy
    import json

    from dante.learn.config import CVConfig
    from dante.learn.crossval import with_defaults

    defaults = json.loads(json.dumps(CVConfig().to_dict()))
    older = copy.deepcopy(defaults)
    del older["pretraining"]["body_as_head"]
    assert with_defaults(older, defaults) == defaults
    older["pretraining"]["epochs"] += 1
    assert with_defaults(older, defaults) != defaults
