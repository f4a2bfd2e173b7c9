"""The server's one retraining, without viser: retrain the model layer on the labels in the
background, follow its loss, compare before/after on held-out frames, keep or discard, and switch
between model versions. Each tab's RetrainPanel (app/page/retrain_panel.py) shows it; what one tab does,
every tab sees.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import numpy as np

from annotators.dante_model import DanteAnnotator
from annotators.human.retraining import FROM_CURRENT, RetrainJob, Versions, retrain
from annotators.names import MODEL
from app.logic.text import plain
from dante.learn.checkpoint import DanteModel, ModelFamily

SHIPPED = "shipped"


def scores_line(scores: dict) -> str:
    return f"T=1 F1 {scores['T=1']['f1']:.3f} · T=2/3 F1 {scores['T=2/3']['f1']:.3f}"


def early_stop_note(history: list[dict], epochs: int) -> str:
    """Says so when training stopped before the epochs asked for (validation loss no longer improving)."""
    ran: dict[int, int] = {}
    for record in history:
        ran[record.get("member", 0)] = max(ran.get(record.get("member", 0), 0), record["epoch"])
    if not ran or min(ran.values()) >= epochs:
        return ""
    best = {record.get("member", 0): record.get("best_epoch") for record in history}
    runs = ", ".join(f"{ran[m]} (best {best[m]})" for m in sorted(ran))
    return (f"\n\nStopped early: {runs} of the {epochs} epochs asked for, as the validation loss had stopped "
            "improving; the best epoch's weights are kept.")


class Retrainer:
    """The server's one retraining: its job, the loss so far, the outcome waiting for Keep or Discard."""

    def __init__(self, work):
        self.work = work  # app/logic/page_work.py: the dataset, store, workspace and redraw
        self.shipped = work.ws.layers[MODEL]
        self.versions = Versions(work.store.path)
        self.job = RetrainJob()
        self.outcome = None
        self.curve: list[tuple[float, float, float]] = []  # (epoch, train loss, val loss)
        self.progress = 0.0  # percent
        self.status = "Correct some frames, then retrain."
        self.started = 0.0
        self.lock = threading.Lock()
        if (current := self.versions.current()) is not None:
            self.use_version(current)

    def changed(self) -> None:
        self.work.redraw("retrain")

    def use_version(self, name: str) -> None:
        if name == SHIPPED:
            annotator = self.shipped
        else:
            model = DanteModel.load(self.versions.path(name))
            annotator = DanteAnnotator(ModelFamily({"all": model}), self.work.dataset.digest(), name=MODEL)
        self.versions.use(None if name == SHIPPED else name)
        self.work.replace_layer(MODEL, annotator)

    def start(self, choices: tuple[str, ...] | None, epochs: int, client) -> bool:
        """Retrain in the background in the ways of `choices` (None: every way, validation choosing; False:
        one already runs); every tab is drawn as it starts, at each epoch and once it has ended, whatever
        the end."""
        with self.lock:
            if self.job.running:
                return False
            current = self.work.ws.layers[MODEL]
            self.outcome, self.curve, self.progress, self.started = None, [], 0.0, time.perf_counter()
            self.status = "Retraining… the page stays usable."
            started = self.job.start(lambda stop: self._work(current, choices, epochs, stop, client),
                                     ended=self.changed)
        self.changed()
        return started

    def _progress(self, record: dict) -> None:
        per_way = record["members"] * record["epochs"]
        done = record["way_index"] * per_way + record["member"] * record["epochs"] + record["epoch"]
        total = record["ways"] * per_way
        self.progress = float(min(100.0, 100.0 * done / total))
        self.curve.append((len(self.curve) + 1, record["train_loss"], record.get("val_loss", np.nan)))
        elapsed = time.perf_counter() - self.started
        left = elapsed / done * (total - done) if done else 0.0
        self.status = (f"Retraining ({record['way']}, way {record['way_index'] + 1} of {record['ways']}): epoch "
                       f"{record['epoch']} of {record['epochs']}, network {record['member'] + 1} of "
                       f"{record['members']} · about {left:.0f} s left")
        self.changed()

    def _work(self, current: DanteAnnotator, choices, epochs: int, should_stop, client) -> None:
        try:
            outcome = retrain(self.work.dataset, self.work.store, current.fallback,
                              lambda f: self.work.ws.groups(MODEL, f), choices=choices,
                              epochs=epochs, progress=self._progress, should_stop=should_stop,
                              parent=self.versions.current() or SHIPPED)
        except InterruptedError:
            self.status = "Cancelled; the previous model is still in use."
            return
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            self.status = f"Retraining failed: {plain(e)}"
            client.add_notification("Retraining failed", str(e), auto_close_seconds=6.0, color="red")
            return
        self.outcome, self.progress = outcome, 100.0
        split = outcome.split
        seen = current.fallback.meta.frames.seen()
        overlap = sum(k in seen for k in outcome.model.meta.frames.held_out)
        caveat = (f"\n\nThe starting model had trained or been chosen on {overlap} of the held-out frames (with "
                  "their original labels); start from scratch for a fully unseen comparison."
                  if overlap and outcome.chosen in FROM_CURRENT else "")
        chosen = [r for r in outcome.history if r.get("way") == outcome.chosen]
        verdict = ("It scores higher than the current model there: keep it, or discard it." if outcome.better else
                   "It scores no higher than the current model there, so it is not offered for keeping: "
                   "the current model stays.")
        self.status = (f"On **{split['held_out']['frames']} held-out frames** ({split['held_out']['corrected']} "
                       f"corrected), trained on {split['train']['frames']} ({split['train']['corrected']} "
                       f"corrected) and validated on {split['val']['frames']} ({split['val']['corrected']} "
                       f"corrected):\n\n- before: {scores_line(outcome.before)}\n- after: "
                       f"{scores_line(outcome.after)}\n\nChosen on the validation frames: {plain(outcome.why())}. "
                       f"{verdict}{early_stop_note(chosen, epochs)}{caveat}")

    def keep(self) -> str | None:
        with self.lock:
            if self.outcome is None or not self.outcome.better:
                return None
            name = self.versions.add(self.outcome.model)
            self.outcome = None
        self.status = f"Kept as {plain(name)} ({plain(self.versions.folder)}); it is now the DANTE layer."
        self.use_version(name)
        self.changed()
        return name

    def discard(self) -> None:
        self.outcome = None
        self.status = "Discarded; the previous model is still in use."
        self.changed()
