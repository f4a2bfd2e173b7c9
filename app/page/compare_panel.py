"""The Compare tab: the same frame side by side in three views, like the paper's figure (the layer
above | one method | another), and the next frame where the two methods disagree."""

from __future__ import annotations

import numpy as np

from annotators.methods import side_by_side_title
from annotators.names import MODEL
from app.logic.review import wrong_group
from app.logic.workspace import LABELS
from app.page.base import PANEL_SHIFT
from app.page.scene import SceneView
from dante.frames import same_partition

GAP = 1.0  # metres between the views


def view_offsets(width: float, depth: float, aspect: float) -> list[tuple[float, float]]:
    """Where the second and third views go, for views of `width` x `depth` metres on a canvas `aspect`
    times wider than tall: in a row beside the first (the paper's figure), or the second beside and the
    third below where that draws them larger (a laptop screen, a wide floor)."""
    usable = aspect / (1 + 2 * PANEL_SHIFT)  # the camera leaves room for the control panel on the right
    w, d = width + GAP, depth + GAP
    row = min(usable / (3 * w), 1 / d)
    square = min(usable / (2 * w), 1 / (2 * d))
    return [(w, 0.0), (2 * w, 0.0)] if row >= square else [(w, 0.0), (0.0, -d)]


class ComparePanel:
    def __init__(self, tab):
        self.tab, self.on = tab, False
        self.views: list[SceneView] = []
        self.offsets: list[tuple[float, float]] = []
        gui, guarded = tab.gui, tab.guarded
        names = tab.ws.layer_names()
        self.gui_compare = gui.add_checkbox("Side by side", False,
                                            hint="the same frame in three views: the one above, then two more "
                                                 "(in a row, or the third below where that draws them larger)")
        self.gui_compare.on_update(guarded(lambda _: self.set(bool(self.gui_compare.value))))
        beside = side_by_side_title()
        middle = beside if beside in names else names[0]
        self.gui_compare_a = gui.add_dropdown("Middle", names, initial_value=middle)
        self.gui_compare_a.on_update(guarded(lambda _: tab.draw()))
        self.gui_compare_b = gui.add_dropdown("Right", names, initial_value=MODEL if MODEL in names else names[-1])
        self.gui_compare_b.on_update(guarded(lambda _: tab.draw()))
        self.gui_next_disagreement = gui.add_button("Next frame where they disagree")
        self.gui_next_disagreement.on_click(guarded(lambda _: self.next_disagreement()))

    def set(self, on: bool) -> None:
        tab = self.tab
        with tab.lock:
            if on and not self.views:
                lo, hi = tab.app.data_extent()
                (width, depth), camera = np.maximum(hi - lo, 3.0), tab.client.camera
                aspect = (getattr(camera, "image_width", 0) or 16) / (getattr(camera, "image_height", 0) or 9)
                self.offsets = view_offsets(float(width), float(depth), aspect)
                for k, offset in enumerate(self.offsets, 1):
                    view = SceneView(tab.client, tab.guarded(tab.on_person_click), prefix=f"/compare{k}",
                                     offset=offset, title=" ")
                    view.draw_floor(lo, hi)
                    self.views.append(view)
            self.on = on
            if on and tab.gui_layer.value != LABELS:
                tab.gui_layer.value = LABELS  # the paper's figure: labels | one method | another
            for view in self.views:
                view.visible = on
            tab.view.title.visible = on
            tab.draw()
        tab.set_view(tab.view_mode)

    def draw(self, f, reference, edge_annotation) -> None:
        tab = self.tab
        tab.view.title.text = tab.gui_layer.value
        for view, layer in zip(self.views, (self.gui_compare_a.value, self.gui_compare_b.value)):
            groups = tab.ws.groups(layer, f, tab.ws.waits_for(f))  # a large crowd's follow (annotate_later)
            view.title.text = layer
            view.title.visible = True
            movers = set() if layer == LABELS else wrong_group(f.ids, groups, reference)
            tab.draw_frame(f, groups, tab.marks(f, movers), edge_annotation, tab.session.selected, view=view,
                           palette=tab.ws.colours(tab.session.index, groups))

    def next_disagreement(self) -> None:
        a, b = self.gui_compare_a.value, self.gui_compare_b.value
        ws, frames = self.tab.ws, self.tab.app.dataset.frames

        def differ(k: int) -> bool:
            f = frames[k]  # frames of a crowd too large for a handler count where they are annotated already
            x, y = ws.groups(a, f, ws.waits_for(f)), ws.groups(b, f, ws.waits_for(f))
            return x is not None and y is not None and not same_partition(x, y)

        self.tab.seek(lambda: self.tab.session.seek_where(differ), f"{a} and {b} agree on every frame.")
