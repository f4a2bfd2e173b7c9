"""The Retrain tab: retrain DANTE on the labels in the background, watch the loss, compare before/after
on held-out frames, keep or discard, and switch between model versions.

One Retrainer per server holds the job, its progress and its outcome; each tab's RetrainPanel shows
them and can start, cancel, keep or discard (what one tab does, every tab sees).
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import numpy as np
import viser
import viser.uplot

from annotators.dante_model import DanteAnnotator
from annotators.human.retraining import RetrainJob, Versions, retrain
from annotators.names import MODEL
from dante.learn.checkpoint import DanteModel, ModelFamily

SHIPPED = "shipped"
MODES = ("Fine-tune", "From scratch")


def scores_line(scores: dict) -> str:
    return f"T=1 F1 {scores['T=1']['f1']:.3f} · T=2/3 F1 {scores['T=2/3']['f1']:.3f}"


class Retrainer:
    """The server's one retraining: its job, the loss so far, the outcome waiting for Keep or Discard."""

    def __init__(self, app):
        self.app = app
        self.shipped = app.ws.layers[MODEL]
        self.versions = Versions(app.store.path)
        self.job = RetrainJob()
        self.outcome = None
        self.curve: list[tuple[float, float, float]] = []  # (epoch, train loss, val loss)
        self.progress = 0.0  # percent
        self.status = "Correct some frames, then retrain."
        self.started = 0.0
        self.lock = threading.Lock()
        if self.versions.current():
            self.use_version(self.versions.current())

    def changed(self) -> None:
        self.app.each_tab(lambda tab: tab.retrain_panel.draw())

    def use_version(self, name: str) -> None:
        if name == SHIPPED:
            annotator = self.shipped
        else:
            model = DanteModel.load(self.versions.path(name))
            annotator = DanteAnnotator(ModelFamily({"all": model}), self.app.dataset.digest(), name=MODEL)
        self.versions.use(None if name == SHIPPED else name)
        self.app.replace_layer(MODEL, annotator)

    def start(self, from_scratch: bool, epochs: int, client) -> bool:
        current = self.app.ws.layers[MODEL]
        started = self.job.start(lambda stop: self._work(current, from_scratch, epochs, stop, client))
        if started:
            self.outcome, self.curve, self.progress, self.started = None, [], 0.0, time.perf_counter()
            self.status = "Retraining… the page stays usable."
            self.changed()
        return started

    def _progress(self, record: dict) -> None:
        done = record["member"] * record["epochs"] + record["epoch"]
        total = record["members"] * record["epochs"]
        self.progress = float(min(100.0, 100.0 * done / total))
        self.curve.append((len(self.curve) + 1, record["train_loss"], record.get("val_loss", np.nan)))
        elapsed = time.perf_counter() - self.started
        left = elapsed / done * (total - done) if done else 0.0
        self.status = (f"Retraining: epoch {record['epoch']} of {record['epochs']}, network {record['member'] + 1} "
                       f"of {record['members']} · about {left:.0f} s left")
        self.changed()

    def _work(self, current: DanteAnnotator, from_scratch: bool, epochs: int, should_stop, client) -> None:
        try:
            outcome = retrain(self.app.dataset, self.app.store, current.fallback,
                              lambda f: self.app.ws.groups(MODEL, f), from_scratch=from_scratch,
                              epochs=epochs, progress=self._progress, should_stop=should_stop,
                              parent=self.versions.current() or SHIPPED)
        except InterruptedError:
            self.status = "Cancelled; the previous model is still in use."
            self.changed()
            return
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            self.status = f"Retraining failed: {e}"
            client.add_notification("Retraining failed", str(e), auto_close_seconds=6.0, color="red")
            self.changed()
            return
        self.outcome, self.progress = outcome, 100.0
        split = outcome.split
        seen = current.fallback.meta.frames.seen()
        overlap = sum(k in seen for k in outcome.model.meta.frames.held_out)
        caveat = (f"\n\nThe starting model had trained or been chosen on {overlap} of the held-out frames (with "
                  "their original labels); start from scratch for a fully unseen comparison."
                  if overlap and not from_scratch else "")
        self.status = (f"On **{split['held_out']['frames']} held-out frames** ({split['held_out']['corrected']} "
                       f"corrected), trained on {split['train']['frames']} ({split['train']['corrected']} "
                       f"corrected):\n\n- before: {scores_line(outcome.before)}\n- after: "
                       f"{scores_line(outcome.after)}{caveat}")
        self.changed()

    def keep(self) -> str | None:
        with self.lock:
            if self.outcome is None:
                return None
            name = self.versions.add(self.outcome.model)
            self.outcome = None
        self.status = f"Kept as {name} ({self.versions.folder}); it is now the DANTE layer."
        self.use_version(name)
        self.changed()
        return name

    def discard(self) -> None:
        self.outcome = None
        self.status = "Discarded; the previous model is still in use."
        self.changed()


class RetrainPanel:
    """One tab's view of the Retrainer."""

    def __init__(self, tab, retrainer: Retrainer):
        self.tab, self.r = tab, retrainer
        gui, guarded = tab.gui, tab.guarded
        self.gui_mode = gui.add_dropdown("Start from", MODES, initial_value=MODES[0],
                                         hint="fine-tune the current DANTE model, or train new networks")
        self.gui_epochs = gui.add_number("Epochs", 10, min=1, max=500, step=1)
        self.gui_start = gui.add_button("Retrain on the labels", icon=viser.Icon.PLAYER_PLAY)
        self.gui_start.on_click(guarded(self.on_start))
        self.gui_cancel = gui.add_button("Cancel retraining", disabled=True, color="red")
        self.gui_cancel.on_click(guarded(lambda _: self.r.job.cancel()))
        self.gui_progress = gui.add_progress_bar(0.0, animated=False)
        self.gui_loss = gui.add_uplot(
            (np.zeros(1), np.full(1, np.nan), np.full(1, np.nan)),
            (viser.uplot.Series(label="epoch"), viser.uplot.Series(label="train loss", stroke="#0072b2", width=2),
             viser.uplot.Series(label="val loss", stroke="#e69f00", width=2)),
            scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(auto=True)},
            title="Loss per epoch", aspect=1.6)
        self.gui_result = gui.add_markdown(self.r.status)
        self.gui_keep = gui.add_button("Keep the new model", visible=False, color="green")
        self.gui_keep.on_click(guarded(lambda _: self.r.keep()))
        self.gui_discard = gui.add_button("Discard it", visible=False)
        self.gui_discard.on_click(guarded(lambda _: self.r.discard()))
        self.gui_version = gui.add_dropdown("Model version", [SHIPPED] + self.r.versions.names(),
                                            initial_value=self.r.versions.current() or SHIPPED)
        self.gui_version.on_update(guarded(self.on_version))

    def on_start(self, _event) -> None:
        from_scratch = self.gui_mode.value == MODES[1]
        if not self.r.start(from_scratch, int(self.gui_epochs.value), self.tab.client):
            self.tab.notify("Already retraining", "One retraining runs at a time; cancel it first.")

    def on_version(self, _event) -> None:
        wanted = self.gui_version.value
        if wanted != (self.r.versions.current() or SHIPPED):
            self.r.use_version(wanted)

    def draw(self) -> None:
        r = self.r
        running = r.job.running
        self.gui_start.disabled, self.gui_cancel.disabled = running, not running
        self.gui_progress.value = r.progress
        if r.curve:
            data = np.array(r.curve, dtype=np.float64).T
            self.gui_loss.data = (data[0], data[1], data[2])
        self.gui_result.content = r.status
        self.gui_keep.visible = self.gui_discard.visible = r.outcome is not None
        names = [SHIPPED] + r.versions.names()
        if list(self.gui_version.options) != names:
            self.gui_version.options = names
        current = r.versions.current() or SHIPPED
        if self.gui_version.value != current:
            self.gui_version.value = current
