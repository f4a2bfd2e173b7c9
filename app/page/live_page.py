"""The live page: the newest frame of a stream with DANTE's affinities and groups, pause, record, rate.

Every frame of the stream goes to the recorder; each tab draws the newest one with its own layers
(a tab may pause its view). DANTE's groups use the temporal variant its validation chose, causally:
the frames before the newest one, never after.
"""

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
from app.logic.palette import legend_rows
from app.logic.playback import frames_per_second
from app.logic.review import f1_line, wrong_group
from app.logic.text import plain
from app.page.base import App, Tab
from app.page.guard import tab_key
from app.page.scene import legend_html
from dante.data.recording import Recorder
from dante.frames import Frame, real_groups
from dante.learn.temporal import CausalSmoother
from dante.live.source import LiveSource
from dante.metrics import frame_f1


class LiveApp(App):
    def __init__(self, server: viser.ViserServer, source: LiveSource, layers: dict[str, Annotator],
                 bounds: tuple[np.ndarray, np.ndarray], recordings: Path, title: str = "dante-viewer · live",
                 robots: Sequence[str] = ()):
        self.source, self.bounds, self.recordings = source, bounds, Path(recordings)
        self.frame: Frame | None = None
        self.annotations: dict[str, Annotation | None] = {}  # layer -> its annotation of the newest frame
        self.recorder: Recorder | None = None
        self.drawn: deque[float] = deque(maxlen=90)  # times at which the latest frames were drawn
        self.frames_drawn = 0
        self.recent_f1: deque[float] = deque(maxlen=100)  # T=1 F1 of recent frames against the stream's own truth
        self.running = True
        super().__init__(server, layers, title, robots)
        guard = getattr(server, "dante_guard", None)  # app/cli/viewer.py's bind: each page says what it drew
        if guard is not None:
            guard.on_report = self.hear_page
        self.smoother = self._smoother()
        self.loop = threading.Thread(target=self._loop, daemon=True, name="live")
        self.loop.start()

    def _smoother(self) -> CausalSmoother | None:
        """DANTE's temporal variant, run on past frames only (None without a DANTE layer)."""
        dante = self.layers.get(self.model)
        if dante is None or dante.family is None:
            return None
        model = dante.family.all
        s = model.sequence_selection
        return CausalSmoother(s.temporal, s.method, s.threshold)

    def extent(self, tab: Tab | None = None):  # noqa: ARG002 (one extent for every tab)
        return self.bounds

    def make_tab(self, client: viser.ClientHandle) -> Tab:
        return LiveTab(self, client)

    def toggle_record(self, tab: LiveTab) -> None:
        if self.recorder is None:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            self.recorder = Recorder(self.recordings / f"{self.source.name}-{stamp}.jsonl",
                                     self.source.angle_names, source=self.source.name)
        else:
            recorder, self.recorder = self.recorder, None
            recorder.close()
            tab.notify("Recording saved", f"{recorder.frames} frames in {recorder.path}; replay them with "
                                          f"`dante-viewer --replay {recorder.path}`")
        self.each_tab(lambda t: t.draw_recording())

    # -- the loop: source -> affinities -> groups -> every tab -------------------------------------

    def annotate(self, frame: Frame, layers: set[str]) -> None:
        """The newest frame's annotation by each layer some tab shows; DANTE's groups smoothed causally."""
        out = {}
        for name in layers:
            a = self.layers[name].annotate(frame) if name in self.layers else None
            if name == self.model and a is not None and self.smoother is not None and a.affinities is not None:
                a = Annotation(self.smoother.groups(frame, a.affinities), a.affinities)
            out[name] = a
        self.frame, self.annotations = frame, out

    def process(self, frame: Frame) -> None:
        """Annotate and draw one frame (the loop calls this for the newest frame)."""
        with self.lock:
            tabs = list(self.tabs.values())
        wanted = {self.model} | {t.gui_layer.value for t in tabs} | {t.gui_edges.value for t in tabs}
        self.annotate(frame, wanted)
        shown = self.annotations.get(self.model)
        if frame.groups is not None and shown is not None:
            self.recent_f1.append(frame_f1(frame.groups, shown.groups))
        self.each_tab(lambda t: t.draw())
        self.drawn.append(time.perf_counter())
        self.frames_drawn += 1

    def hear_page(self, tab_key: str, kind: str, frame: int, at: float) -> None:  # noqa: ARG002 (its frame number)
        """A page drew a frame (the readout's number, app/page/overlays.py) at its own time `at` (ms)."""
        if kind == "drawn":
            for tab in list(self.tabs.values()):
                if isinstance(tab, LiveTab) and tab.key == tab_key:
                    tab.page_drawn.append(at)

    def rate(self) -> float:
        """Frames sent to the pages per second over the last few seconds (each page draws what it can of them:
        LiveTab.page_rate)."""
        if len(self.drawn) < 2 or self.drawn[-1] - self.drawn[0] <= 0:
            return 0.0
        return (len(self.drawn) - 1) / (self.drawn[-1] - self.drawn[0])

    def _loop(self) -> None:
        """Every frame goes to the recorder; the newest one waiting is drawn."""
        frames, last_status = self.source.subscribe(), 0.0
        while self.running:
            try:
                if self.source.error is not None:
                    self.each_tab(lambda t: t.stream_stopped(self.source.error))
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
                self.process(waiting[-1])
                if time.perf_counter() - last_status > 0.5:
                    self.each_tab(lambda t: t.draw_status())
                    last_status = time.perf_counter()
            except Exception:
                traceback.print_exc(file=sys.stderr)
                time.sleep(0.5)

    def stop(self) -> None:
        self.running = False
        self.loop.join(timeout=5)  # its last frame drawn before the server goes
        self.source.stop()
        if self.recorder is not None:
            self.recorder.close()


class LiveTab(Tab):
    app: LiveApp
    def __init__(self, app: LiveApp, client: viser.ClientHandle):
        self.paused = False
        self.key = tab_key(app.server, client.client_id)  # as this tab's page signs its reports
        self.page_drawn: deque[float] = deque(maxlen=30)  # when its page drew its latest frames (page clock, ms)
        super().__init__(app, client)
        gui = self.gui
        self.gui_frame_info = gui.add_html("")  # the frame's number: the page reports each one it draws
        self.gui_status = gui.add_markdown("Waiting for the first frame…")
        self.gui_legend = gui.add_html("")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Live", viser.Icon.PLAYER_RECORD):
            self.gui_pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, hint="freeze this tab's view")
            self.gui_pause.on_click(self.guarded(lambda _: self.toggle_pause()))
            self.gui_record = gui.add_button("Record", icon=viser.Icon.PLAYER_RECORD, color="red")
            self.gui_record.on_click(self.guarded(lambda _: app.toggle_record(self)))
            self.gui_recording = gui.add_markdown("")
            self.gui_scores = gui.add_markdown("")
        with tabs.add_tab("Layers", viser.Icon.STACK):
            names = list(app.layers)
            self.build_layers_gui(names, app.model if app.model in names else names[0],
                                  has_body=app.source.has_body)
        self.draw_recording()

    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self.gui_pause.label = "Resume" if self.paused else "Pause"
        self.gui_pause.icon = viser.Icon.PLAYER_PLAY if self.paused else viser.Icon.PLAYER_PAUSE
        self.draw_status()

    def draw(self) -> None:
        app, frame = self.app, self.app.frame
        if frame is None or self.paused:
            return
        shown = app.annotations.get(self.gui_layer.value)
        groups = shown.groups if shown is not None else None
        movers = wrong_group(frame.ids, groups, frame.groups)
        wrong = np.array([p in movers for p in frame.ids], bool).reshape(frame.n)
        self.draw_frame(frame, groups, wrong, app.annotations.get(self.gui_edges.value))
        self.gui_frame_info.content = (f'<div class="dante-frame-info"><b>Frame {app.frames_drawn + 1} / live</b> · '
                                       f"t = {frame.time:.1f} s · {frame.n} people</div>")
        order = {frozenset(g): k for k, g in enumerate(real_groups(groups))}  # as group_colours colours them
        self.gui_legend.content = legend_html(legend_rows(groups, order, frame.has_body))

    def page_rate(self) -> float | None:
        """Frames this tab's page drew per second, by its own reports over its last 30 frames (None: none yet)."""
        return frames_per_second(list(self.page_drawn))

    def draw_status(self) -> None:
        app, f = self.app, self.app.frame
        drawn = self.page_rate()
        rate = f"**{drawn:.1f} frames/s** drawn" if drawn is not None else f"**{app.rate():.1f} frames/s** sent"
        text = f"{rate} · {f.n if f else 0} people · frame t = {f.time if f else 0:.1f} s"
        if self.paused:
            text += " · paused"
        if app.recorder is not None:
            text += f" · recording ({app.recorder.frames} frames)"
        self.gui_status.content = text
        shown = app.annotations.get(self.gui_layer.value)
        if f is not None and f.groups is not None and shown is not None and app.recent_f1:
            self.gui_scores.content = (f"**{plain(self.gui_layer.value)} vs the stream's truth**\n\n"
                                       f"This frame: {f1_line(f.groups, shown.groups)}\n\n"
                                       f"Last {len(app.recent_f1)} frames (DANTE): T=1 F1 {np.mean(app.recent_f1):.2f}")

    def draw_recording(self) -> None:
        app = self.app
        self.gui_record.label = "Stop recording" if app.recorder is not None else "Record"
        self.gui_recording.content = (f"Recording to {plain(app.recorder.path)}" if app.recorder is not None
                                      else f"Recordings go to {plain(app.recordings)}")

    def stream_stopped(self, error: Exception) -> None:
        self.gui_status.content = f"The stream stopped: {plain(error)}"
        self.notify("The live stream stopped", str(error), "red")
