"""The Retrain tab: one tab's view of the server's Retrainer (app/logic/retrainer.py): start, cancel, the
progress and loss, the before/after on held-out frames, keep or discard, and the model version."""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot

from annotators.human.retraining import CHOICES
from app.logic.retrainer import SHIPPED, Retrainer

BEST = "Best on validation"
WAY_NAMES = {"fine-tune": "Fine-tune", "replay": "Fine-tune, its training data replayed",
             "last layers": "Fine-tune the last layers", "from scratch": "New networks",
             "joint": "New networks, with its training data"}  # annotators/human/retraining.py's CHOICES
MODES = (BEST, *(WAY_NAMES[c] for c in CHOICES))  # every way, and validation choosing among them


class RetrainPanel:
    """One tab's view of the Retrainer."""

    def __init__(self, tab, retrainer: Retrainer):
        self.tab, self.r = tab, retrainer
        gui, guarded = tab.gui, tab.guarded
        self.gui_mode = gui.add_dropdown("How", MODES, initial_value=BEST,
                                         hint="fine-tune the current DANTE model (with its own training data "
                                              "replayed, or only its last layers), train new networks (on the "
                                              "labels, or on them and that data), or each of these with the "
                                              "validation blocks choosing")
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
            title="Loss per epoch", aspect=1.6, visible=False)  # shown once there is a first epoch
        self.gui_result = gui.add_markdown(self.r.status)
        self.gui_keep = gui.add_button("Keep the new model", visible=False, color="green")
        self.gui_keep.on_click(guarded(lambda _: self.r.keep()))
        self.gui_discard = gui.add_button("Discard it", visible=False)
        self.gui_discard.on_click(guarded(lambda _: self.r.discard()))
        self.gui_version = gui.add_dropdown("Model version", [SHIPPED] + self.r.versions.names(),
                                            initial_value=self.r.versions.current() or SHIPPED)
        self.gui_version.on_update(guarded(self.on_version))

    def on_start(self, _event) -> None:
        mode = self.gui_mode.value
        choices = None if mode == BEST else (CHOICES[MODES.index(mode) - 1],)
        if not self.r.start(choices, int(self.gui_epochs.value), self.tab.client):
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
        self.gui_loss.visible = bool(r.curve)
        self.gui_result.content = r.status
        self.gui_keep.visible = r.outcome is not None and r.outcome.better  # only what beats the current model
        self.gui_discard.visible = r.outcome is not None
        names = [SHIPPED] + r.versions.names()
        if list(self.gui_version.options) != names:
            self.gui_version.options = names
        current = r.versions.current() or SHIPPED
        if self.gui_version.value != current:
            self.gui_version.value = current
