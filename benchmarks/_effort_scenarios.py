"""The scenarios of the correction-effort benchmark (benchmarks/correction_effort.py): what the page
loads, what the simulated annotator knows, and the model the page uses."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from annotators.base import Annotation, Annotator
from annotators.baselines import held_out_layer
from annotators.dante_model import dante_annotator
from annotators.names import MODEL
from annotators.transition_suggestions import TransitionSuggestions
from dante import Dataset, load_dataset
from dante.frames import Frame, same_group_matrix

HERE = Path(__file__).resolve().parent


@dataclass
class Scenario:
    name: str
    truth: Dataset  # the annotator's knowledge
    shown: Dataset  # what the page loads: no labels, or another tool's
    model: Annotator
    notes: list[str] = field(default_factory=list)
    transition: TransitionSuggestions | None = None  # what the page's transition rule and pauses use

    def with_transition(self, folder: Path | None = None) -> Scenario:
        """This scenario with the transition model the page would load for its data (or `folder`'s)."""
        found = TransitionSuggestions.for_dataset(self.shown, folder)
        note = [f"transition model {found.describe()}"] if found is not None else []
        return dataclasses.replace(self, transition=found, notes=self.notes + note)


def quietly(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


def blind(truth: Dataset) -> Dataset:
    return dataclasses.replace(truth, frames=[f.with_groups(None) for f in truth.frames])


def imported(truth: Dataset) -> Dataset:
    """The data with GCFF's held-out groups as its own labels (per-fold parameters tuned without the frame)."""
    gcff = held_out_layer(truth, "gcff")
    def held_out(f):
        a = gcff.annotate(f)
        return None if a is None else a.groups

    return dataclasses.replace(truth, frames=[f.with_groups(held_out(f)) for f in truth.frames])


class PerfectModel(Annotator):
    """The true groups as the model's, each pair's affinity 1 within a group and 0 across."""

    name, has_affinities = MODEL, True

    def __init__(self, truth: Dataset):
        self.truth = {f.key: f.groups for f in truth.frames}

    def annotate(self, frame: Frame) -> Annotation | None:
        groups = self.truth.get(frame.key)
        if groups is None:
            return None
        return Annotation(groups, same_group_matrix(frame.ids, groups).astype(float))  # its diagonal is 0


def scenario(name: str, salsa_head: str | None) -> Scenario:
    """A scenario by name: NAME (in domain), NAME@imported, salsa@cocktail-model, cocktail@salsa-head,
    synthetic-recording, or any dataset NAME the loader takes (in domain: the shipped or demo models)."""
    if name == "synthetic-recording":
        truth = quietly(load_dataset, "synthetic:people=14,frames=300,seed=2024,fps=2")
        shown = blind(truth)
        return Scenario(name, truth, shown, dante_annotator(shown),
                        ["demo model (all Cocktail Party frames)"]).with_transition()
    if name == "salsa@cocktail-model":
        truth = quietly(load_dataset, "salsa")
        shown = blind(truth)
        return Scenario(name, truth, shown, dante_annotator(shown, HERE.parent / "models" / "cocktail" / "all.pt"),
                        ["the model trained on all Cocktail Party frames"]).with_transition(
            HERE.parent / "models" / "cocktail-transition")
    if name == "cocktail@salsa-head":
        if not salsa_head:
            raise SystemExit("cocktail@salsa-head needs --salsa-head-model (a SALSA model on head angles: "
                             "dante train salsa --angles head ...)")
        truth = quietly(load_dataset, "cocktail")
        shown = blind(truth)
        return Scenario(name, truth, shown, dante_annotator(shown, salsa_head),
                        [f"SALSA head-angle model {salsa_head}"]).with_transition(HERE.parent / "models" /
                                                                                   "salsa-transition")
    if name.endswith("@perfect-model"):
        truth = quietly(load_dataset, name.split("@")[0])
        shown = blind(truth)
        return Scenario(name, truth, shown, PerfectModel(truth), ["the true groups as the model's (a bound)"])
    if name.endswith("@imported"):
        truth = quietly(load_dataset, name.split("@")[0])
        shown = imported(truth)
        return Scenario(name, truth, shown, dante_annotator(shown),
                        ["the data's labels are GCFF's held-out groups"]).with_transition()
    truth = quietly(load_dataset, name)
    shown = blind(truth)
    return Scenario(name, truth, shown, dante_annotator(shown),
                    ["held-out fold models where shipped for the data"]).with_transition()


ALL_SCENARIOS = ("cocktail", "salsa", "salsa@cocktail-model", "cocktail@salsa-head", "cocktail@imported",
                 "salsa@imported", "synthetic-recording")
