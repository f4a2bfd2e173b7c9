"""The live page: the newest frame of a stream with DANTE's affinities and groups, pause, record, rate."""

from __future__ import annotations

import queue
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import viser

from annotators.base import Annotation, Annotator
from dante.frames import Frame
from dante.metrics import frame_f1
from dante.recording import Recorder
from dante.sources import LiveSource

from .page import Page, f1_line


class LiveApp(Page):
    def __init__(self, server: viser.ViserServer, source: LiveSource, layers: dict[str, Annotator],
                 bounds: tuple[np.ndarray, np.ndarray], recordings: Path, title: str = "dante-viewer · live",
                 robots: Sequence[str] = ()):
        self.source = source
        self.bounds = bounds
        self.recordings = Path(recordings)
        self.frame: Frame | None = None
        self.paused = False
        self.recorder: Recorder | None = None
        self.drawn = deque(maxlen=90)  # times at which the latest frames were drawn
        self.frames_drawn = 0
        self.recent_f1 = deque(maxlen=100)  # T=1 F1 of recent frames against the stream's own truth
        self.running = True
        super().__init__(server, layers, title, robots)
        self._build_gui()
        self.start_camera()
        threading.Thread(target=self._loop, daemon=True, name="live").start()

    def extent(self):
        return self.bounds

    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Live"):
            self.gui_status = gui.add_markdown("Waiting for the first frame…")
            self.gui_pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.gui_pause.on_click(self.guarded(lambda e: self.toggle_pause()))
            self.gui_record = gui.add_button("Record", icon=viser.Icon.PLAYER_RECORD, color="red")
            self.gui_record.on_click(self.guarded(lambda e: self.toggle_record(e.client)))
            self.gui_recording = gui.add_markdown(f"Recordings go to `{self.recordings}`")
        self.build_layers_gui(with_corrected=False)
        with gui.add_folder("Scores"):
            self.gui_scores = gui.add_markdown("")

    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self.gui_pause.label = "Resume" if self.paused else "Pause"
        self.gui_pause.icon = viser.Icon.PLAYER_PLAY if self.paused else viser.Icon.PLAYER_PAUSE

    def toggle_record(self, client) -> None:
        if self.recorder is None:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            self.recorder = Recorder(self.recordings / f"{self.source.name}-{stamp}.jsonl",
                                     self.source.angle_names, source=self.source.name)
            self.gui_record.label = "Stop recording"
            self.gui_recording.content = f"Recording to `{self.recorder.path}`"
        else:
            recorder, self.recorder = self.recorder, None
            recorder.close()
            self.gui_record.label = "Record"
            self.gui_recording.content = (f"Recorded {recorder.frames} frames to `{recorder.path}`; replay them "
                                          f"with `dante-viewer --replay {recorder.path}`")
            self.notify(client, "Recording saved", str(recorder.path))

    # -- the loop: source -> affinities -> groups -> scene ----------------------------------------

    def annotations(self, frame: Frame) -> tuple[Annotation | None, Annotation | None]:
        shown_name, edge_name = self.gui_layer.value, self.gui_edges.value
        shown = self.layers[shown_name].annotate(frame)
        if edge_name == shown_name:
            return shown, shown
        return shown, self.layers[edge_name].annotate(frame) if edge_name in self.layers else None

    def process(self, frame: Frame) -> None:
        """Annotate and draw one frame (the loop calls this for every new frame)."""
        with self.lock:
            self.frame = frame
            shown, edges = self.annotations(frame)
            groups = shown.groups if shown is not None else None
            self.draw_frame(frame, groups, frame.groups, edges)
            if frame.groups is not None and groups is not None:
                self.recent_f1.append(frame_f1(frame.groups, groups))
            self.drawn.append(time.perf_counter())
            self.frames_drawn += 1

    def draw(self) -> None:
        if self.frame is not None:
            self.process(self.frame)

    def rate(self) -> float:
        """Frames drawn per second over the last few seconds."""
        if len(self.drawn) < 2 or self.drawn[-1] - self.drawn[0] <= 0:
            return 0.0
        return (len(self.drawn) - 1) / (self.drawn[-1] - self.drawn[0])

    def _status(self) -> None:
        f = self.frame
        text = f"**{self.rate():.1f} frames/s** drawn · {f.n if f else 0} people · frame t = {f.time if f else 0:.1f} s"
        if self.paused:
            text += " · paused"
        if self.recorder is not None:
            text += f" · recording ({self.recorder.frames} frames)"
        self.gui_status.content = text
        if f is not None and f.groups is not None and self.recent_f1:
            layer = self.gui_layer.value
            shown, _ = self.annotations(f)
            self.gui_scores.content = (f"**{layer} vs the stream's truth**\n\n"
                                       f"This frame: {f1_line(f.groups, shown.groups)}\n\n"
                                       f"Last {len(self.recent_f1)} frames: T=1 F1 {np.mean(self.recent_f1):.2f}")

    def _loop(self) -> None:
        """Every frame goes to the recorder; the newest one waiting is drawn."""
        frames, last_status = self.source.subscribe(), 0.0
        while self.running:
            try:
                if self.source.error is not None:
                    self.gui_status.content = f"The stream stopped: {self.source.error}"
                    self.notify(None, "The live stream stopped", str(self.source.error), "red")
                    return
                try:
                    waiting = [frames.get(timeout=0.05)]
                except queue.Empty:
                    continue
                while not frames.empty():
                    waiting.append(frames.get_nowait())
                if self.recorder is not None:
                    for frame in waiting:
                        self.recorder.write(frame)
                if not self.paused:
                    self.process(waiting[-1])
                if time.perf_counter() - last_status > 0.5:
                    self._status()
                    last_status = time.perf_counter()
            except Exception:
                traceback.print_exc(file=sys.stderr)
                time.sleep(0.5)

    def stop(self) -> None:
        self.running = False
        self.source.stop()
        if self.recorder is not None:
            self.recorder.close()
