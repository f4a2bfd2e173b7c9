"""A team on one annotation project: each annotator's labels, their progress, their agreement (with the
model beside them), label files of other tools read as annotators, and the layers adjudication shows.

In an independent project each annotator's label set is theirs; in a shared one everyone edits one
set, so a frame has one label and agreement needs an independent project (or label files).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from datetime import datetime
from pathlib import Path

from annotators.base import Annotation, Annotator
from dante.agreement import BOOTSTRAP_RESAMPLES, disagreement, overall_report, pair_report
from dante.data.fileio import read_text
from dante.errors import DataFormatError, InputError
from dante.frames import Dataset, Frame, Groups, canonical_groups
from dante.metrics import EXACT, LENIENT, score

from .labels import REVIEWED, ProjectLabels
from .sqlite_file import CONSENSUS, INDEPENDENT, SHARED, history, label_sets, project_meta

IDLE_SECONDS = 120.0  # a gap between one annotator's actions longer than this counts as this long: a break

Labels = dict[str, Groups]  # frame key -> groups


def reviewed_labels(path: str | Path, dataset: Dataset) -> dict[str, Labels]:
    """Each annotator's reviewed labels in a project: an independent project's label sets (but the
    consensus), or in a shared one the frames each annotator reviewed last."""
    sets = label_sets(path)
    mode = project_meta(path).get("mode", SHARED)
    out: dict[str, Labels] = {}
    known = {f.key: f for f in dataset.frames}
    for name, entries in sets.items():
        if name == CONSENSUS or (mode == SHARED and name != SHARED):
            continue
        for key, e in entries.items():
            if e["state"] == REVIEWED and key in known:
                who = name if mode == INDEPENDENT else e["by"]
                out.setdefault(who, {})[key] = canonical_groups(known[key].ids, e["groups"])
    return out


def time_spent(stamps: Sequence[str]) -> float:
    """Seconds between one annotator's actions, each gap counted up to IDLE_SECONDS."""
    times = sorted(datetime.fromisoformat(s).timestamp() for s in stamps)
    return float(sum(min(b - a, IDLE_SECONDS) for a, b in zip(times, times[1:])))


def progress(store: ProjectLabels) -> list[dict]:
    """Per annotator: frames assigned, reviewed (of those assigned, and in all), actions, time spent."""
    actions = history(store.path) if store.path.exists() else []
    reviewed = reviewed_labels(store.path, store.dataset) if store.path.exists() else {}
    assigned = store.team.ranges()
    names = sorted(set(assigned) | {a["by"] for a in actions if a["label_set"] != CONSENSUS} | set(reviewed))
    keys = [f.key for f in store.dataset.frames]
    rows = []
    for name in names:
        frames = {keys[k] for first, last in assigned.get(name, []) for k in range(first, last + 1)}
        theirs = reviewed.get(name, {})
        stamps = [a["at"] for a in actions if a["by"] == name]
        rows.append({"annotator": name, "assigned": len(frames),
                     "reviewed_assigned": sum(k in theirs for k in frames), "reviewed": len(theirs),
                     "actions": len(stamps), "seconds": round(time_spent(stamps), 1)})
    return rows


def agreement(dataset: Dataset, labels: Mapping[str, Labels], model: Callable[[Sequence[Frame]], Labels] | None = None,
              resamples: int = BOOTSTRAP_RESAMPLES) -> dict:
    """Per pair of annotators on the frames both labelled: their group F1 (T=1, T=2/3), alpha with its
    block bootstrap interval, and the model's F1 against each of the two on those frames; alpha over
    every annotator; and per frame the disagreement (one minus the lowest F1 between two annotators)."""
    order = [f.key for f in dataset.frames]
    ids_of = {f.key: f.ids for f in dataset.frames}
    names = sorted(labels)
    overlap = {k for i, a in enumerate(names) for b in names[i + 1:] for k in labels[a] if k in labels[b]}
    frames = [f for f in dataset.frames if f.key in overlap]
    predicted = model(frames) if model is not None and frames else {}
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            row = {"a": a, "b": b, **pair_report(ids_of, labels[a], labels[b], order, resamples)}
            both = [k for k in order if k in labels[a] and k in labels[b] and k in predicted]
            if both:
                for who in (a, b):
                    truths, detected = [labels[who][k] for k in both], [predicted[k] for k in both]
                    row[f"model_vs_{who}"] = {"T=1 f1": score(truths, detected, EXACT).f1,
                                              "T=2/3 f1": score(truths, detected, LENIENT).f1}
            pairs.append(row)
    per_frame = {k: disagreement([labels[n][k] for n in names if k in labels[n]]) for k in order}
    return {"annotators": {n: len(labels[n]) for n in names}, "pairs": pairs,
            "overall": overall_report(ids_of, labels, order, resamples),
            "disagreement": {k: v for k, v in per_frame.items() if v is not None}}


def read_label_file(path: str | Path, dataset: Dataset) -> Labels:
    """One annotator's labels from a file the project reads or exports: group_names.txt (DANTE layout),
    CSV with a group column, or a dante-viewer JSON export; frames must be the dataset's."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such label file")
    known = {f.key: f for f in dataset.frames}
    written: Mapping[str, Sequence[Sequence[str]]]
    if path.suffix == ".csv":
        from dante.data.csv_format import load_csv

        written = {f.key: f.groups for f in load_csv(path).frames if f.groups is not None}
    elif path.suffix == ".json":
        written = _json_labels(path)
    else:
        from dante.data.dante_format import read_group_names

        written = {key: groups for key, (_, groups) in read_group_names(path).items()}
    out = {}
    for key, groups in written.items():
        if key not in known:
            raise DataFormatError(path, 0, f"frame {key!r} is not in {dataset.name}; expected labels of its frames")
        out[key] = canonical_groups(known[key].ids, [g for g in groups if set(g) & set(known[key].ids)])
    return out


def _json_labels(path: Path) -> dict[str, list[list[str]]]:
    try:
        data = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise DataFormatError(path, e.lineno, f"expected a dante-viewer JSON export ({e.msg})") from None
    frames = data.get("frames") if isinstance(data, dict) else None
    if not isinstance(frames, list) or not all(isinstance(r, dict) and "key" in r for r in frames):
        raise DataFormatError(path, 0, 'expected a dante-viewer JSON export: {"frames": [{"key", "groups"}, ...]}')
    return {r["key"]: r["groups"] for r in frames if r.get("groups") is not None}


class AnnotatorLayer(Annotator):
    """One annotator's reviewed labels in a project, as a layer of the adjudication page (read afresh
    on every poll, so it follows their work)."""

    live = True  # not cached by the page: the annotator may still be working
    store: ProjectLabels  # always: the labels it shows

    def __init__(self, store: ProjectLabels):
        self.store = store
        self.name = store.label_set

    def annotate(self, frame: Frame) -> Annotation | None:
        groups = self.store.correction(frame.key)
        return Annotation(groups) if groups is not None else None


def annotator_layers(path: Path, dataset: Dataset, retarget: bool = False) -> dict[str, AnnotatorLayer]:
    """A layer per annotator of an independent project (its label sets but the consensus)."""
    if project_meta(path).get("mode") != INDEPENDENT:
        raise InputError(f"{path} is a shared project: everyone edits one label set, so there is nothing to "
                         "adjudicate; adjudication needs a project made with --mode independent")
    names = sorted(n for n in label_sets(path) if n != CONSENSUS)
    return {n: AnnotatorLayer(ProjectLabels(path, dataset, user=n, retarget=retarget, label_set=n)) for n in names}
