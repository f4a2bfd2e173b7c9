"""The Retrain folder of the page: retrain DANTE on the corrected labels in the background, watch the
loss, compare before/after on held-out frames, keep or discard, and switch between model versions."""

from __future__ import annotations

import sys
import traceback

import numpy as np
import viser
import viser.uplot

from annotators.dante_model import DanteAnnotator
from annotators.retraining import RetrainJob, Versions, retrain
from dante.checkpoint import DanteModel, ModelFamily

SHIPPED = "shipped"
MODES = ("Fine-tune", "From scratch")


def scores_line(scores: dict) -> str:
    return f"T=1 F1 {scores['T=1']['f1']:.3f} · T=2/3 F1 {scores['T=2/3']['f1']:.3f}"


class RetrainPanel:
    def __init__(self, app, shipped: DanteAnnotator):
        self.app = app
        self.shipped = shipped
        self.versions = Versions(app.store.path)
        self.job = RetrainJob()
        self.outcome = None
        gui = app.server.gui
        with gui.add_folder("Retrain", expand_by_default=False):
            self.gui_mode = gui.add_dropdown("Start from", MODES, initial_value=MODES[0],
                                             hint="fine-tune the current DANTE model, or train new networks")
            self.gui_epochs = gui.add_number("Epochs", 10, min=1, max=500, step=1)
            self.gui_start = gui.add_button("Retrain on corrected labels", icon=viser.Icon.PLAYER_PLAY)
            self.gui_start.on_click(app.guarded(self.on_start))
            self.gui_cancel = gui.add_button("Cancel retraining", disabled=True, color="red")
            self.gui_cancel.on_click(app.guarded(lambda e: self.job.cancel()))
            self.gui_progress = gui.add_progress_bar(0.0, animated=False)
            self.gui_loss = gui.add_uplot(
                (np.zeros(0), np.zeros(0), np.zeros(0)),
                (viser.uplot.Series(label="epoch"), viser.uplot.Series(label="train loss", stroke="blue", width=2),
                 viser.uplot.Series(label="val loss", stroke="orange", width=2)),
                scales={"x": viser.uplot.Scale(time=False, auto=True), "y": viser.uplot.Scale(auto=True)},
                title="Loss", aspect=1.6)
            self.gui_result = gui.add_markdown("Correct some frames, then retrain.")
            self.gui_keep = gui.add_button("Keep the new model", visible=False, color="green")
            self.gui_keep.on_click(app.guarded(self.on_keep))
            self.gui_discard = gui.add_button("Discard it", visible=False)
            self.gui_discard.on_click(app.guarded(self.on_discard))
            self.gui_version = gui.add_dropdown("Model version", [SHIPPED] + self.versions.names(),
                                                initial_value=self.versions.current() or SHIPPED)
            self.gui_version.on_update(app.guarded(lambda e: self.use_version(self.gui_version.value)))
        if self.versions.current():
            self.use_version(self.versions.current())

    # -- versions ---------------------------------------------------------------------------------

    def use_version(self, name: str) -> None:
        if name == SHIPPED:
            annotator = self.shipped
        else:
            model = DanteModel.load(self.versions.path(name))
            annotator = DanteAnnotator(ModelFamily({"all": model}), self.app.dataset.digest(), name="DANTE")
        self.versions.use(None if name == SHIPPED else name)
        self.app.replace_layer("DANTE", annotator)

    # -- retraining -------------------------------------------------------------------------------

    def on_start(self, event) -> None:
        from_scratch = self.gui_mode.value == MODES[1]
        epochs = int(self.gui_epochs.value)
        current = self.app.layers["DANTE"]
        if not self.job.start(lambda stop: self._work(current, from_scratch, epochs, stop, event.client)):
            self.app.notify(event.client, "Already retraining", "One retraining runs at a time; cancel it first.")
            return
        self.outcome = None
        self.gui_keep.visible = self.gui_discard.visible = False
        self.gui_start.disabled, self.gui_cancel.disabled = True, False
        self.gui_progress.value = 0.0
        self.gui_result.content = "Retraining… the page stays usable."

    def _progress(self, record: dict, curve: list) -> None:
        done = record["member"] * record["epochs"] + record["epoch"]
        self.gui_progress.value = float(min(100.0, 100.0 * done / (record["members"] * record["epochs"])))
        curve.append((len(curve) + 1, record["train_loss"], record.get("val_loss", np.nan)))
        data = np.array(curve, dtype=np.float64).T
        self.gui_loss.data = (data[0], data[1], data[2])

    def _work(self, current: DanteAnnotator, from_scratch: bool, epochs: int, should_stop, client) -> None:
        curve: list = []
        try:
            outcome = retrain(self.app.dataset, self.app.store, current.fallback,
                              lambda f: self.app.annotation("DANTE", f).groups, from_scratch=from_scratch,
                              epochs=epochs, progress=lambda r: self._progress(r, curve), should_stop=should_stop,
                              parent=self.gui_version.value)
        except InterruptedError:
            self.gui_result.content = "Cancelled; the previous model is still in use."
            return
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            self.gui_result.content = f"Retraining failed: {e}"
            self.app.notify(client, "Retraining failed", str(e), "red")
            return
        finally:
            self.gui_start.disabled, self.gui_cancel.disabled = False, True
        self.outcome = outcome
        self.gui_progress.value = 100.0
        split = outcome.split
        seen = current.fallback.meta.frames.seen()
        overlap = sum(k in seen for k in outcome.model.meta.frames.held_out)
        caveat = (f"\n\nThe starting model had trained on {overlap} of the held-out frames (with their original "
                  "labels); start from scratch for a fully unseen comparison." if overlap and not from_scratch else "")
        self.gui_result.content = (
            f"On **{split['held_out']['frames']} held-out frames** ({split['held_out']['corrected']} corrected), "
            f"trained on {split['train']['frames']} ({split['train']['corrected']} corrected):\n\n"
            f"- before: {scores_line(outcome.before)}\n- after: {scores_line(outcome.after)}{caveat}")
        self.gui_keep.visible = self.gui_discard.visible = True

    def on_keep(self, event) -> None:
        if self.outcome is None:
            return
        name = self.versions.add(self.outcome.model)
        self.outcome = None
        self.gui_keep.visible = self.gui_discard.visible = False
        self.gui_version.options = [SHIPPED] + self.versions.names()
        self.gui_version.value = name  # switches the layer through on_update
        self.gui_result.content = f"Kept as {name} ({self.versions.folder}); it is now the DANTE layer."

    def on_discard(self, event) -> None:
        self.outcome = None
        self.gui_keep.visible = self.gui_discard.visible = False
        self.gui_result.content = "Discarded; the previous model is still in use."
