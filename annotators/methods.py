"""Every method of finding groups the project knows, declared once: its name on the command line, its
title in the page and the tables, how it becomes a layer of the page for a dataset, how it is scored on
the five folds, and whether (and how) its parameters are tuned.

`dante evaluate --method` and `dante compare --methods` offer the methods with scores, the comparison
table and the benchmarks score them through `scores`, the page (and `dante render`) shows the layers
`page_layers` builds, in the order registered. A new method is one `register` call.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

from annotators.base import Annotator
from annotators.baselines import TUNINGS, Tuning, cross_validate_baseline, held_out_layer, too_large
from annotators.gcff import GCFF
from annotators.heuristic import DSHeuristic
from annotators.names import GROUND_TRUTH, MODEL, PROXIMITY
from dante.errors import DataWarning, InputError
from dante.frames import Dataset

Log = Callable[[str], None]


@dataclass(frozen=True)
class Method:
    """One method: `layer(dataset, model_path)` builds its page layer (None: not one for this data),
    `scores(dataset, model_path, log)` its per-fold and overall test scores; either may be absent."""

    name: str  # on the command line: dante evaluate --method NAME
    title: str  # in the page, the tables and `dante render --layer`
    layer: Callable[[Dataset | None, str | None], Annotator | None] | None = None
    scores: Callable[[Dataset, str | None, Log], dict] | None = None
    tuning: Tuning | None = None
    help: str = field(default="", compare=False)  # one line for the command line's help
    side_by_side: bool = False  # the page's Side by side view shows its layer first, beside the model's


REGISTRY: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Add a method (a name already known is replaced: a test, or a variant with the same name)."""
    REGISTRY[method.name] = method
    return method


def method(name: str) -> Method:
    """The method of that name; an error naming the known ones otherwise."""
    if name not in REGISTRY:
        raise InputError(f"unknown method {name!r}; expected one of {', '.join(REGISTRY)}")
    return REGISTRY[name]


def scored() -> list[str]:
    """The names of the methods with scores on the folds (`dante evaluate`, `dante compare`)."""
    return [m.name for m in REGISTRY.values() if m.scores is not None]


def tuned() -> list[Method]:
    """The methods whose parameters are tuned per fold (the baselines)."""
    return [m for m in REGISTRY.values() if m.tuning is not None]


def title(name: str) -> str:
    """A method's title by its name."""
    return method(name).title


def layer_titles() -> list[str]:
    """The titles of the methods that can be a page layer, in the order registered."""
    return [m.title for m in REGISTRY.values() if m.layer is not None]


def side_by_side_title() -> str | None:
    """The layer the page's Side by side view shows first beside the model's (None: no method asks)."""
    return next((m.title for m in REGISTRY.values() if m.side_by_side and m.layer is not None), None)


def page_layers(dataset: Dataset | None, model_path: str | None = None) -> dict[str, Annotator]:
    """Every method's layer for this dataset (None: a live stream), by title, in the order registered."""
    layers = {}
    for m in REGISTRY.values():
        if m.layer is not None:
            annotator = m.layer(dataset, model_path)
            if annotator is not None:
                layers[m.title] = annotator
    return layers


# -- the layers -------------------------------------------------------------------------------------

def _dante_layer(dataset: Dataset | None, model_path: str | None) -> Annotator | None:
    from annotators.dante_model import dante_annotator

    try:
        return dante_annotator(dataset, model_path)
    except FileNotFoundError as e:
        if model_path:
            raise
        warnings.warn(f"no DANTE layer: {e}", DataWarning, stacklevel=3)
        return None


def _ground_truth_layer(dataset: Dataset | None, _model_path: str | None) -> Annotator | None:
    from annotators.ground_truth import GroundTruth

    return GroundTruth() if dataset is None or dataset.labelled_frames else None  # a stream may carry labels


def _baseline_layer(name: str) -> Callable[[Dataset | None, str | None], Annotator | None]:
    def build(dataset: Dataset | None, _model_path: str | None) -> Annotator | None:
        why = too_large(dataset).get(title(name))
        if why is not None:
            warnings.warn(why, DataWarning, stacklevel=3)
            return None
        return held_out_layer(dataset, name)
    return build


def _proximity_layer(_dataset: Dataset | None, _model_path: str | None) -> Annotator:
    from annotators.proximity import Proximity

    return Proximity()


# -- the scores -------------------------------------------------------------------------------------

def _model_scores(no_context: bool) -> Callable[[Dataset, str | None, Log], dict]:
    def scores(dataset: Dataset, model_path: str | None, _log: Log) -> dict:
        from annotators.model_scores import model_scores

        return model_scores(dataset, no_context, model_path)
    return scores


def _baseline_scores(name: str) -> Callable[[Dataset, str | None, Log], dict]:
    def scores(dataset: Dataset, _model_path: str | None, log: Log) -> dict:
        return cross_validate_baseline(dataset, name, log=log)
    return scores


def _transition_scores(dataset: Dataset, model_path: str | None, log: Log) -> dict:
    from annotators.from_reviewed import transition_scores

    return transition_scores(dataset, model_path, log)


register(Method("dante", MODEL, _dante_layer, _model_scores(no_context=False),
                help="the trained fold checkpoints (shipped, or --model DIR)"))
register(Method("dante-nocontext", "DANTE-NoContext", None, _model_scores(no_context=True),
                help="DANTE without the context network"))
register(Method("transition", "Transition", None, _transition_scores,
                help="the transition model (dante train --transition): each frame given the frame before reviewed "
                     "with its true labels (shipped, or --model DIR)"))
register(Method("ground-truth", GROUND_TRUTH, _ground_truth_layer))
register(Method("gcff", GCFF.name, _baseline_layer("gcff"), _baseline_scores("gcff"),
                TUNINGS["gcff"],
                help="graph cuts for F-formations, tuned per fold", side_by_side=True))
register(Method("ds-heuristic", DSHeuristic.name, _baseline_layer("ds-heuristic"), _baseline_scores("ds-heuristic"),
                TUNINGS["ds-heuristic"],
                help="dominant sets on a hand-made affinity, tuned per fold"))
register(Method("proximity", PROXIMITY, _proximity_layer))
