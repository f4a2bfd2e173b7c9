"""What one tab of a viewer page is, without viser: its frame, selection and shown layer, what it shows
and the reference labels (TabCore). The jobs a tab does over it, one module each: navigation.py (where to
go next), editing.py (edits, accepts and undo), ranges.py (ranges and a team's consensus); session.py
puts them together as the Session the page and the benchmarks drive.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from app.logic.workspace import SUGGESTED, Workspace
from dante.frames import Frame, Groups, same_partition


@dataclass
class TabCore:
    """One tab's state over the Workspace every tab shares."""

    ws: Workspace
    layer: str = SUGGESTED
    origin: str = ""  # whose actions this tab's undo takes back
    index: int = 0
    selected: list[str] = field(default_factory=list)
    pending_join: bool = False
    preview: Groups | None = None  # what playback shows on the current frame (app/logic/playback.py)
    # per-frame answers kept until what they depend on changes: (that version, the answer)
    _mistakes: tuple[tuple, list[int]] | None = field(default=None, init=False, repr=False)
    _states: tuple[tuple, list[str]] | None = field(default=None, init=False, repr=False)
    _uncertainty: tuple[tuple | None, list[float]] | None = field(default=None, init=False, repr=False)
    # frame index -> the saved action behind its labels when this tab last drew it (`note_drawn`)
    seen: dict[int, int] = field(default_factory=dict, init=False, repr=False)
    drawn_pending: int | None = field(default=None, init=False, repr=False)  # frame last drawn without its groups
    # told the frame index of each edit before it is made (playback learns the person's reactions from it)
    on_edit: Callable[[int], None] = field(default_factory=lambda: lambda index: None, init=False, repr=False)


    def __post_init__(self):
        self.lock = threading.RLock()

    @property
    def frame(self) -> Frame:
        return self.ws.dataset.frames[self.index]

    def __len__(self) -> int:
        return len(self.ws.dataset)

    def shown(self, index: int | None = None, compute: bool | None = None) -> Groups | None:
        """What a frame shows: the playback's preview on the current frame while it plays, else the shown
        layer's groups (`compute` False: None where its model has not annotated the frame yet; None: False
        on a crowd too large to annotate inside a handler, Workspace.waits_for)."""
        if self.preview is not None and index in (None, self.index):
            return self.preview
        f = self.ws.dataset.frames[self.index if index is None else index]
        return self.ws.groups(self.layer, f, self.ws.waits_for(f) if compute is None else compute)

    def pending(self) -> bool:
        """The current frame is drawn without its shown layer's groups: a model is still annotating it."""
        return self.preview is None and self.ws.computing(self.layer, self.frame)

    def reference(self, index: int | None = None) -> Groups | None:
        return self.ws.store.reference(self.ws.dataset.frames[self.index if index is None else index])

    def disagrees(self, index: int) -> bool:
        """The shown layer differs from the labels on a frame, as far as it is known (views of every frame
        never wait for a model: app/page/viewer_page.py annotates in the background)."""
        shown, ref = self.shown(index, compute=False), self.reference(index)
        return shown is not None and ref is not None and not same_partition(shown, ref)

    def reviewed(self, index: int | None = None) -> bool:
        return self.ws.store.is_reviewed(self.ws.dataset.frames[self.index if index is None else index].key)

    def _version(self, layer: str) -> tuple:
        """What a layer's labels over all frames depend on: the corrections, and for a method layer its
        annotator and how many frames it has annotated so far (cached results stay valid until it moves)."""
        ws = self.ws
        source = ws.model if layer == SUGGESTED else layer  # the suggestion falls back on the model
        if source is None:  # the suggestion of a page without a model
            return (layer, ws.store.version, None, 0)
        return (layer, ws.store.version, id(ws.layers.get(source)), len(ws.cache.get(source, ())))

    def go(self, index: int) -> None:
        with self.lock:
            index = int(np.clip(index, 0, max(len(self) - 1, 0)))
            if index != self.index:
                self.selected, self.pending_join, self.preview = [], False, None
            self.index = index

    def step(self, delta: int) -> None:
        self.go(self.index + delta)

    def seek_where(self, wanted: Callable[[int], bool], direction: int = 1) -> int | None:
        """The nearest frame after (or before) this one, wrapping around, for which `wanted` holds."""
        n = len(self)
        for step in range(1, n + 1):
            k = (self.index + direction * step) % n
            if wanted(k):
                self.go(k)
                return k
        return None
