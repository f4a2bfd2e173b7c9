"""The transition model over the five folds: train one per fold (dante/learn/transition.py; validation
choosing its epochs and bias, the test fold never read), score it on its test fold, and write the
checkpoints beside a results.json.

Scores, on the test frames whose frame before is labelled:
- *from reviewed*: each frame's groups given the frame before reviewed with its true labels (what the
  page suggests just after a review): T=1 / T=2/3 F1, and the share of frames exactly right where the
  true groups change from the frame before (carrying is wrong there by definition) and where they do not;
- *chain*: each frame's groups given the model's own groups of the frame before (no person at all; the
  fold's first frame from its groups alone as a carried start: everyone alone), as live mode runs it.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from dante.data.fileio import atomic_write_text
from dante.errors import MissingFileError
from dante.frames import Dataset, Frame, Groups, same_partition, singletons
from dante.learn.folds import fold_split
from dante.learn.transition import (
    Indices,
    TransitionConfig,
    TransitionModel,
    carried,
    review_steps,
    train_transition,
)
from dante.metrics import evaluate_groups, fold_row
from dante.provenance import cpu_capability, machine, now, plain

FOLDS = 5


def change_mask(frames: Sequence[Frame], indices: Indices) -> list[bool]:
    """For each index (from the frame before it): whether its true groups differ from the carried ones."""
    return [not same_partition(carried(frames[t], frames[t - 1].groups), frames[t].groups)
            for t in indices]


def scored_indices(test: Indices) -> list[int]:
    """The test frames with a labelled frame before them (all but the very first labelled frame)."""
    return [int(t) for t in test if t >= 1]


def exact_rates(frames: Sequence[Frame], indices: list[int], predicted: Sequence[Groups]) -> dict:
    """Exactly right at changes, elsewhere and overall, with the counts."""
    change = change_mask(frames, indices)
    right = [same_partition(g, frames[t].groups) for t, g in zip(indices, predicted)]
    at = [r for r, c in zip(right, change) if c]
    still = [r for r, c in zip(right, change) if not c]
    return {"change_frames": len(at), "still_frames": len(still),
            "exact_at_change": float(np.mean(at)) if at else None,
            "exact_elsewhere": float(np.mean(still)) if still else None,
            "exact": float(np.mean(right)) if right else None}


def from_reviewed(model: TransitionModel, frames: Sequence[Frame], indices: Indices) -> list[Groups]:
    """Each frame's groups given the frame before reviewed with its true labels."""
    return [model.groups(f, r, g, gap) for f, r, g, gap in review_steps(frames, indices)]


def chain(model: TransitionModel, frames: Sequence[Frame], indices: Indices) -> list[Groups]:
    """Each frame's groups given the model's own groups of the frame before (causal, no person): the
    first frame starts from everyone alone, as a stream that has seen nothing."""
    out: list[Groups] = []
    previous: tuple[Frame, Groups | None] | None = None
    prev_index = -2
    for t in indices:
        f = frames[t]
        if previous is None or t - 1 != prev_index:
            ref = f.with_groups(singletons(f.ids))
            previous = (ref, ref.groups)
        groups = model.groups(f, previous[0], previous[1], 1)
        out.append(groups)
        previous, prev_index = (f, groups), t
    return out


def fold_scores(model: TransitionModel, frames: Sequence[Frame], test: Indices) -> dict:
    """The from-reviewed and chain scores of one fold's model on its test frames."""
    indices = scored_indices(test)
    reviewed = from_reviewed(model, frames, indices)
    chained = chain(model, frames, indices)
    scored = [frames[t] for t in indices]
    return {"from_reviewed": {**flat_scores(scored, reviewed), **exact_rates(frames, indices, reviewed)},
            "chain": flat_scores(scored, chained)}


def flat_scores(frames: Sequence[Frame], detections: Sequence[Groups]) -> dict:
    """T=1 and T=2/3 F1, precision, recall and micro F1 as one flat row ("T=1 f1", ...)."""
    return fold_row(None, evaluate_groups(frames, detections))


def summary(rows: list[dict]) -> dict:
    """Mean and spread (standard deviation over folds) of each from-reviewed and chain figure."""
    out: dict[str, dict] = {}
    for part, keys in (("from_reviewed", ("T=1 f1", "T=2/3 f1", "exact_at_change", "exact_elsewhere", "exact")),
                       ("chain", ("T=1 f1", "T=2/3 f1"))):
        out[part] = {}
        for k in keys:
            values = [r[part][k] for r in rows if r[part].get(k) is not None]
            out[part][k] = {"mean": statistics.fmean(values) if values else None,
                            "sd": statistics.stdev(values) if len(values) > 1 else 0.0}
    return out


def cross_validate_transition(ds: Dataset, config: TransitionConfig, out: Path,
                              log: Callable[[str], None] = print, command: str = "") -> dict:
    """Train and score one transition model per fold, and one on every labelled frame; write them all."""
    import torch

    frames = ds.labelled_frames
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    start = time.perf_counter()
    for fold in range(FOLDS):
        split = fold_split(len(frames), fold)
        began = time.perf_counter()
        model = train_transition(frames, split.train, split.val, config)
        scores = fold_scores(model, frames, split.test)
        model.meta.update(fold_meta(ds, fold, split, scores))
        model.save(out / f"fold{fold}.pt")
        rows.append({"fold": fold, "bias": model.bias, "seconds": time.perf_counter() - began, **scores})
        r = scores["from_reviewed"]
        log(f"fold {fold}: from reviewed T=1 F1 {r['T=1 f1']:.3f}, exact at changes {_pct(r['exact_at_change'])} "
            f"of {r['change_frames']}, elsewhere {_pct(r['exact_elsewhere'])} of {r['still_frames']}; "
            f"chain T=1 F1 {scores['chain']['T=1 f1']:.3f}")
    everything = np.arange(len(frames))
    final = train_transition(frames, everything[: int(len(frames) * 0.8)], everything[int(len(frames) * 0.8):],
                             config)
    final.meta.update({"dataset": ds.name, "digest": ds.digest(), "fold": None})
    final.save(out / "all.pt")
    results = {"dataset": ds.name, "digest": ds.digest(), "model": "transition", "config": plain(config),
               "folds": rows, "overall": summary(rows), "seconds": time.perf_counter() - start,
               "machine": machine(), "cpu_capability": cpu_capability(),
               "torch": torch.__version__, "command": command, "trained": now()}
    atomic_write_text(out / "results.json", json.dumps(plain(results), indent=2) + "\n")
    return results


def fold_meta(ds: Dataset, fold: int, split, scores: dict) -> dict:
    frames = ds.labelled_frames
    return {"dataset": ds.name, "digest": ds.digest(), "fold": fold,
            "test_keys": [frames[i].key for i in split.test], "test": scores}


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.0f}%"


class TransitionFamily:
    """A folder of transition checkpoints: the fold models (each held its test fold out) and all.pt."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.models: dict[str, TransitionModel] = {}
        for path in sorted(self.folder.glob("*.pt")):
            self.models[path.stem] = TransitionModel.load(path)
        if not self.models:
            raise MissingFileError(f"{self.folder}: no transition checkpoints; train them with `dante train NAME "
                                   "--transition --out DIR`")
        self._by_key = {key: m for m in self.models.values() for key in m.meta.get("test_keys", [])}

    def trained_on(self, digest: str) -> bool:
        return any(m.meta.get("digest") == digest for m in self.models.values())

    def model_for(self, key: str, held_out: bool) -> TransitionModel:
        """The fold model that held `key` out (with `held_out`), else all.pt (else any one)."""
        if held_out and key in self._by_key:
            return self._by_key[key]
        return self.models.get("all") or next(iter(self.models.values()))
