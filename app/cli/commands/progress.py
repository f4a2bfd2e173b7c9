"""Progress bars of the long commands: epochs of each fold's training, and tasks done in worker processes."""

from __future__ import annotations

import sys
from typing import Any


class EpochBars:
    """One tqdm bar per model being trained, on stderr."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.bars: dict = {}

    def __call__(self, label: str, record: dict) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(label)
        if bar is None:
            for old in self.bars.values():
                old.close()
            self.bars = {label: tqdm(total=record["epochs"], desc=label, unit="epoch", leave=False, file=sys.stderr)}
            bar = self.bars[label]
        epoch_done(bar, record)

    def close(self):
        for bar in self.bars.values():
            bar.close()


def epoch_done(bar, record: dict) -> None:
    """One more epoch on a model's bar, with its losses and best epoch so far."""
    bar.update(1)
    bar.set_postfix(loss=f"{record['train_loss']:.3f}", val=f"{record.get('val_loss', float('nan')):.3f}",
                    best=record["best_epoch"])


class TaskBars:
    """On a cluster: a bar counting the folds trained, and one line per running task (a fold, or the
    all-frames model) with its current network's epochs, on stderr."""

    def __init__(self, enabled: bool, folds: int):
        from tqdm import tqdm

        self.enabled = enabled
        self.lines: dict[str, Any] = {}
        self.folds = tqdm(total=folds, desc="folds trained", unit="fold", position=0, file=sys.stderr,
                          disable=not enabled)

    def __call__(self, label: str, record: dict) -> None:
        from dante.learn.crossval import FOLDS_DONE

        if label == FOLDS_DONE:
            self.folds.update(record["done"] - self.folds.n)
            return
        if not self.enabled:
            return
        from tqdm import tqdm

        task = label.partition(": ")[0]
        bar = self.lines.get(task)
        if bar is None:
            bar = self.lines[task] = tqdm(total=record["epochs"], desc=label, unit="epoch", leave=False,
                                          position=len(self.lines) + 1, file=sys.stderr)
        if bar.desc != label:
            bar.reset(total=record["epochs"])
            bar.set_description(label)
        epoch_done(bar, record)

    def close(self):
        for bar in (*self.lines.values(), self.folds):
            bar.close()
