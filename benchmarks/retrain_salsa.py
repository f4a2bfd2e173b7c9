"""Before/after of retraining on a few dozen corrected frames of real data (SALSA).

    python benchmarks/retrain_salsa.py [--frames 60] [--epochs 20]

The use case: new data with no labels and a model trained elsewhere (the shipped Cocktail Party
model, head orientation only, as the paper's demo used). SALSA's features are loaded without their
labels; a reviewer "corrects" a few dozen frames spread over the recording (their answers are SALSA's
published labels); then DANTE is retrained on the corrected frames, fine-tuned and from scratch. The
scores are T=1 / T=2/3 F1 on the held-out corrected frames only (every fifth block of ten), which
neither the new model nor the Cocktail Party model trained on.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import torch

from annotators.dante_model import dante_annotator
from annotators.human.retraining import retrain
from annotators.human.store import ProjectLabels
from dante import load_dante_folder
from dante.data import registry
from dante.errors import DataWarning
from dante.provenance import machine


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=60, help="how many frames the reviewer corrects")
    p.add_argument("--epochs", type=int, default=20)
    args = p.parse_args()
    torch.set_num_threads(1)
    warnings.simplefilter("ignore", DataWarning)
    folder = registry.fetch("salsa")
    truth = load_dante_folder(folder, name="salsa")
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(folder / "features.txt", Path(tmp) / "features.txt")
        unlabelled = load_dante_folder(tmp, name="salsa-unlabelled")
        store = ProjectLabels(Path(tmp) / "corrections.sqlite", unlabelled, user="benchmark")
        step = len(truth.frames) // args.frames
        picked = [f for f in truth.frames[::step] if f.labelled][: args.frames]
        for f in picked:
            store.set(unlabelled.frames[unlabelled.index_of(f.key)], f.groups, "corrected")
        current = dante_annotator(unlabelled)  # the Cocktail Party demo model: no SALSA frame seen
        print(f"machine: {machine()}; {len(store.edited_keys())} corrected "
              f"SALSA frames; current model: shipped Cocktail Party all.pt ({current.fallback.config.angles} angles)")
        for from_scratch in (False, True):
            start = time.perf_counter()
            outcome = retrain(unlabelled, store, current.fallback, lambda f: current.annotate(f).groups,
                              from_scratch=from_scratch, epochs=args.epochs)
            s = outcome.split
            print(f"{'from scratch' if from_scratch else 'fine-tuned  '}: trained on {s['train']['frames']}, "
                  f"validated on {s['val']['frames']}, scored on {s['held_out']['frames']} held-out frames: "
                  f"T=1 F1 {outcome.before['T=1']['f1']:.3f} -> {outcome.after['T=1']['f1']:.3f}, "
                  f"T=2/3 {outcome.before['T=2/3']['f1']:.3f} -> {outcome.after['T=2/3']['f1']:.3f} "
                  f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
