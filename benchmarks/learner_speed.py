"""How long one fit of the page's learner takes (annotators/human/online.py: a recalibration and a
retrained network), on N reviewed frames.

    python benchmarks/learner_speed.py [--dataset salsa] [--frames 200] [--repeats 3]

The frames are the dataset's first N labelled ones, reviewed with their published labels; the layer is
the model trained on all Cocktail Party frames (as for SALSA across datasets). One torch thread, as the
viewer's background learner runs.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import torch

from annotators.dante_model import dante_annotator
from annotators.human.labels import ProjectLabels
from annotators.human.online import OnlineLearner
from dante import Dataset, load_dataset
from dante.provenance import machine

HERE = Path(__file__).resolve().parent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", default="salsa")
    p.add_argument("--frames", type=int, default=200, help="reviewed frames the fit learns from")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        truth = load_dataset(args.dataset)
    blind = Dataset(truth.name, [f.with_groups(None) for f in truth.frames], sha256=truth.sha256)
    labelled = [(b, t) for b, t in zip(blind.frames, truth.frames) if t.labelled][:args.frames]
    model = dante_annotator(blind, HERE.parent / "models" / "cocktail" / "all.pt")
    seconds, kinds = [], []
    with tempfile.TemporaryDirectory() as tmp:
        store = ProjectLabels(Path(tmp) / "reviews.sqlite", blind, user="learner speed")
        for b, t in labelled:
            store.set(b, t.truth)
        for _ in range(args.repeats):
            learner = OnlineLearner(blind, store, model, model.annotate)
            start = time.perf_counter()
            made = learner.fit()
            seconds.append(time.perf_counter() - start)
            kinds.append(", ".join(c.kind for c in made))
    print(f"machine: {machine()}")
    print(f"{args.dataset}: one fit on {len(labelled)} reviewed frames ({kinds[-1]}): "
          f"{statistics.median(seconds):.1f} s median of {len(seconds)} ({', '.join(f'{s:.1f}' for s in seconds)})")


if __name__ == "__main__":
    main()
