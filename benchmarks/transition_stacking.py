"""Does DANTE's affinity add to the transition model? A stacked variant, measured against the model alone.

    python benchmarks/transition_stacking.py NAME [--model DIR] [--transition-model DIR] [--folds 0,1,2,3,4] [--json]

For each fold: the transition model's chances (given the frame before, reviewed with its true labels) and
the affinity of DANTE's fold model of the same split (trained on that fold's training frames, early-stopped
on its validation frames, so on them its affinities are out of sample, as on the test frames) are combined
per pair by a logistic regression (inputs: both log-odds, whether the pair was together before, and each
log-odds times that) fitted on the fold's *validation* frames only, which also choose the decision bias;
the groups are then decoded from the carried partition as the transition model decodes its own chances.
The test fold is read once, to score both. Prints, per fold and on average, the share of frames exactly
right at changes and elsewhere for the stacked variant and for the transition model alone, and the machine.
A variant compared on test: whatever it shows is reported as such, never as a headline.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Sequence

import numpy as np
import torch

from dante.data.loading import load_dataset
from dante.frames import Frame, groups_to_labels
from dante.learn.checkpoint import DanteModel, ModelFamily
from dante.learn.folds import fold_split
from dante.learn.transition import BIASES, Step, TransitionModel, carried, exact_shares_of, review_steps
from dante.learn.transition_cv import exact_rates, scored_indices
from dante.provenance import cpu_capability, machine

Inputs = tuple[np.ndarray, np.ndarray, np.ndarray]  # (N, N) transition chances, DANTE affinity, together before


def logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-4, 1 - 1e-4)
    return np.log(p / (1 - p))


def pair_inputs(transition: TransitionModel, dante: DanteModel, steps: Sequence[Step]) -> list[Inputs]:
    out = []
    for frame, ref, groups, gap in steps:
        labels = groups_to_labels(frame.ids, carried(frame, groups))
        before = (labels[:, None] == labels[None, :]).astype(float)
        out.append((transition.chances(frame, ref, groups, gap), dante.affinity_matrix(frame), before))
    return out


def design(inputs: Inputs) -> np.ndarray:
    """(pairs, 5) the stacker's inputs of one frame's unordered pairs."""
    chances, affinity, before = inputs
    upper = np.triu_indices(len(chances), 1)
    t, d, b = logit(chances)[upper], logit(affinity)[upper], before[upper]
    return np.stack([t, d, b, t * b, d * b], axis=1)


def together(frame: Frame) -> np.ndarray:
    labels = groups_to_labels(frame.ids, frame.groups or ())
    return (labels[:, None] == labels[None, :])[np.triu_indices(frame.n, 1)].astype(float)


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1.0) -> np.ndarray:
    """Weights (inputs..., intercept) of an L2-penalised logistic regression, by L-BFGS."""
    xt, yt = torch.tensor(x, dtype=torch.float64), torch.tensor(y, dtype=torch.float64)
    w = torch.zeros(x.shape[1] + 1, dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.LBFGS([w], max_iter=500)

    def closure() -> torch.Tensor:
        optimiser.zero_grad()
        z = xt @ w[:-1] + w[-1]
        fit = torch.nn.functional.binary_cross_entropy_with_logits(z, yt, reduction="sum")
        loss = fit + 0.5 * l2 * (w[:-1] ** 2).sum()
        loss.backward()
        return loss

    optimiser.step(closure)
    return w.detach().numpy()


def stacked_chances(weights: np.ndarray, inputs: Inputs) -> np.ndarray:
    n = len(inputs[0])
    p = np.zeros((n, n))
    if n > 1:
        p[np.triu_indices(n, 1)] = 1 / (1 + np.exp(-(design(inputs) @ weights[:-1] + weights[-1])))
    return p + p.T


def one_fold(frames: Sequence[Frame], fold: int, transition: TransitionModel, dante: DanteModel) -> dict:
    split = fold_split(len(frames), fold)
    val_steps = [s for s in review_steps(frames, split.val, list(split.train) + list(split.val)) if s[0].n > 1]
    val_inputs = pair_inputs(transition, dante, val_steps)
    weights = fit_logistic(np.concatenate([design(v) for v in val_inputs]),
                           np.concatenate([together(s[0]) for s in val_steps]))
    shares = exact_shares_of(transition, val_steps, [stacked_chances(weights, v) for v in val_inputs], BIASES)
    bias = max(shares, key=lambda b: (shares[b], -abs(b)))
    indices = scored_indices(split.test)
    test_steps = review_steps(frames, indices)
    test_inputs = pair_inputs(transition, dante, test_steps)
    stacked = [transition.decoded(f, g, stacked_chances(weights, v), bias)
               for (f, _, g, _), v in zip(test_steps, test_inputs)]
    alone = [transition.decoded(f, g, v[0]) for (f, _, g, _), v in zip(test_steps, test_inputs)]
    return {"fold": fold, "weights": [round(float(w), 3) for w in weights], "bias": bias,
            "stacked": exact_rates(frames, indices, stacked), "transition": exact_rates(frames, indices, alone)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", help="dataset (cocktail, salsa, a folder)")
    parser.add_argument("--model", help="DANTE fold checkpoints (default models/NAME)")
    parser.add_argument("--transition-model", help="transition fold checkpoints (default models/NAME-transition)")
    parser.add_argument("--folds", default="0,1,2,3,4", help="folds to run, comma separated")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    frames = load_dataset(args.name).labelled_frames
    dante = ModelFamily.load(args.model or f"models/{args.name}")
    folder = args.transition_model or f"models/{args.name}-transition"
    rows = [one_fold(frames, k, TransitionModel.load(f"{folder}/fold{k}.pt"), dante.models[f"fold{k}"])
            for k in (int(v) for v in args.folds.split(","))]
    report = {"dataset": args.name, "machine": machine(), "cpu_capability": cpu_capability(),
              "folds": rows, "mean": {variant: {k: statistics.fmean(r[variant][k] for r in rows)
                                                for k in ("exact_at_change", "exact_elsewhere")}
                                      for variant in ("stacked", "transition")}}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"machine: {report['machine']} (torch CPU capability {report['cpu_capability']})")
    print("| fold | stacked at changes | stacked elsewhere | transition at changes | transition elsewhere | bias |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        s, t = r["stacked"], r["transition"]
        print(f"| {r['fold']} | {s['exact_at_change']:.2f} | {s['exact_elsewhere']:.2f} | {t['exact_at_change']:.2f} "
              f"| {t['exact_elsewhere']:.2f} | {r['bias']} |")
    m = report["mean"]
    print(f"| mean | {m['stacked']['exact_at_change']:.3f} | {m['stacked']['exact_elsewhere']:.3f} | "
          f"{m['transition']['exact_at_change']:.3f} | {m['transition']['exact_elsewhere']:.3f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
