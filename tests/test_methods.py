"""One registry of methods: a method declared once is offered by the command line, scored by the
comparison table and shown as a layer of the page; an unknown name is an error naming the known ones."""

from __future__ import annotations

import pytest

from annotators.base import Annotation, Annotator
from annotators.comparison import method_table
from annotators.methods import (
    REGISTRY,
    Method,
    layer_titles,
    method,
    page_layers,
    register,
    side_by_side_title,
)
from dante.errors import InputError
from dante.learn.folds import fold_split
from dante.metrics import evaluate_groups, fold_row, fold_table

from helpers import scene, subcommand_actions


class LastFrame(Annotator):
    """The groups the data gives the frame before (everyone alone on the first)."""

    name = "Same as the last frame"

    def __init__(self, dataset):
        self.before = {f.key: p.groups for p, f in zip(dataset.frames, dataset.frames[1:])}

    def annotate(self, frame):
        from annotators.human.suggestions import carried

        groups = self.before.get(frame.key)
        return Annotation(carried(groups, frame) if groups else tuple((p,) for p in frame.ids))


def last_frame_scores(dataset, _model, _log):
    annotator, frames = LastFrame(dataset), dataset.labelled_frames
    rows = []
    for k in range(5):
        test = [frames[i] for i in fold_split(len(frames), k).test]
        rows.append(fold_row(k, evaluate_groups(test, [annotator.annotate(f).groups for f in test])))
    return fold_table(rows)


@pytest.fixture
def last_frame():
    added = register(Method("last-frame", LastFrame.name, lambda ds, _model: LastFrame(ds), last_frame_scores,
                            help="the groups of the frame before"))
    yield added
    REGISTRY.pop("last-frame")


@pytest.mark.usefixtures("last_frame")
def test_a_method_added_in_one_place_is_in_the_cli_the_table_and_the_page():
    """Registering `last-frame` puts it among `dante evaluate --method` choices (with its help) and
    `dante compare --methods`, the comparison table scores it with its own scores, and the page has it."""
    from app.cli.dante import build_parser

    parser = build_parser()
    evaluate = next(a for a in subcommand_actions(parser, "evaluate") if "--method" in a.option_strings)
    assert "last-frame" in evaluate.choices and "the groups of the frame before" in evaluate.help
    compare = next(a for a in subcommand_actions(parser, "compare") if "--methods" in a.option_strings)
    assert "last-frame" in compare.default
    data = scene(6, 40, seed=2)
    table = method_table(data, "last-frame")
    assert len(table["folds"]) == 5 and 0 <= table["overall"]["T=1 f1"] <= 1
    assert isinstance(page_layers(data)[LastFrame.name], LastFrame)
    render = next(a for a in subcommand_actions(build_parser(), "render") if "--layer" in a.option_strings)
    assert LastFrame.name in render.help  # `dante render --layer` names it too


def test_the_side_by_side_view_shows_the_method_that_asks_for_it_beside_the_model():
    """GCFF asks to be shown first beside the model; a method registered after it asking too does not
    take its place."""
    assert side_by_side_title() == "GCFF"
    register(Method("last-frame", LastFrame.name, lambda ds, _model: LastFrame(ds), side_by_side=True))
    try:
        assert side_by_side_title() == "GCFF" and LastFrame.name in layer_titles()
    finally:
        REGISTRY.pop("last-frame")


def test_an_unknown_method_is_an_error_naming_the_known_ones():
    with pytest.raises(InputError, match="unknown method 'last-frame'; expected one of dante, dante-nocontext"):
        method("last-frame")
    with pytest.raises(InputError, match="unknown method"):
        method_table(scene(6, 40), "last-frame")  # never scored as DANTE


def test_the_page_layers_are_the_registered_ones_in_order():
    assert list(page_layers(scene(6, 4, seed=1))) == ["DANTE", "Ground truth", "GCFF", "DS heuristic", "Proximity"]
