"""Figures and videos without a browser: the viewer's top-down picture drawn with OpenCV.

Each panel shows one layer of one frame as the page does: people as discs coloured by group (the same
colours over frames and layers, app/logic/workspace.py), alone in grey, a dark head arrow and a lighter body
arrow, affinity edges whose width and darkness follow the affinity, a vermillion ring on each person
whose group is wrong against the labels (ringed), the ids, a 1 m scale bar and a legend. Several panels make a grid
(frames by rows, layers by columns); a range of frames makes an MP4 at the recorded speed. The colours,
the legend's rows and whose group is wrong are the page's own (app/logic/palette.py, app/logic/review.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.logic.palette import ALONE, BODY, BODY_RADIUS, HEAD, MISTAKE, PALETTE, legend_rows
from app.logic.review import wrong_group
from app.logic.workspace import LABELS, Workspace
from dante.errors import InputError
from dante.frames import Groups, group_of

WHITE = (255, 255, 255)
GRID, GRID_MAJOR, INK = (236, 236, 236), (212, 212, 212), (30, 30, 30)
MARGIN = 0.8  # metres of floor around the people


@dataclass(frozen=True)
class Style:
    panel: tuple[int, int] = (720, 560)  # pixels (width, height) of one panel
    edges_from: float = 0.3  # affinities below this are not drawn
    ids: bool = True
    legend: bool = True


def bgr(rgb) -> tuple[int, int, int]:
    r, g, b = (int(v) for v in rgb)
    return (b, g, r)


LEGEND_WIDTH = 150  # pixels at the right of a panel


class Floor:
    """Metres on the floor to pixels of a panel: +x right, +y up, one scale for both axes; the box lo..hi
    (plus a margin) fills the panel left of the legend, below the title, above the scale bar."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, size: tuple[int, int], top: int = 44, bottom: int = 40,
                 right: int = LEGEND_WIDTH):
        self.lo, self.hi = lo - MARGIN, hi + MARGIN
        width, height = size[0] - right, size[1] - top - bottom
        span = np.maximum(self.hi - self.lo, 1e-6)
        self.scale = min(width / span[0], height / span[1])  # pixels per metre
        self.origin = np.array([(width - span[0] * self.scale) / 2, top + (height + span[1] * self.scale) / 2])

    def px(self, xy) -> np.ndarray:
        xy = np.asarray(xy, float)
        return np.c_[self.origin[0] + (xy[..., 0] - self.lo[0]) * self.scale,
                     self.origin[1] - (xy[..., 1] - self.lo[1]) * self.scale].reshape(*np.shape(xy)[:-1], 2)

    def point(self, xy) -> tuple[int, int]:
        p = self.px(np.asarray(xy, float)[None])[0]
        return int(round(p[0])), int(round(p[1]))


class Renderer:
    """Panels of a workspace's frames and layers."""

    def __init__(self, ws: Workspace, style: Style = Style()):
        import cv2  # opencv-python-headless

        self.cv2, self.ws, self.style = cv2, ws, style
        self.tracks = ws.exact_tracks()  # the labels as they are: a picture's colours never lag
        self.frame_to(range(len(ws.dataset)))

    def frame_to(self, indices: Sequence[int]) -> None:
        """Fit the floor to where the people of these frames stand (the same scale for all of them)."""
        pts = np.concatenate([self.ws.dataset.frames[k].positions for k in indices] or [np.zeros((1, 2))])
        lo, hi = (pts.min(axis=0), pts.max(axis=0)) if len(pts) < 50 else np.percentile(pts, [0.5, 99.5], axis=0)
        self.floor = Floor(np.asarray(lo, float), np.asarray(hi, float), self.style.panel,
                           right=LEGEND_WIDTH if self.style.legend else 12)

    # -- one panel --------------------------------------------------------------------------------

    def panel(self, index: int, layer: str, edges_layer: str | None = None) -> np.ndarray:
        """(H, W, 3) BGR picture of one layer of frame `index`."""
        cv2, f, style, fl = self.cv2, self.ws.dataset.frames[index], self.style, self.floor
        width, height = style.panel
        img = np.full((height, width, 3), WHITE, np.uint8)
        self._grid(img)
        shown = self.ws.groups(layer, f)
        reference = self.ws.store.reference(f)
        movers = set() if layer == LABELS else wrong_group(f.ids, shown, reference)
        colours = self.ws.colours(index, shown, self.tracks)
        group = group_of(shown)
        xy = fl.px(f.positions)
        r = max(3, int(round(BODY_RADIUS * fl.scale)))
        source = edges_layer or self.ws.model
        annotation = self.ws.annotation(source, f) if source in self.ws.layers else None
        if annotation is not None and annotation.affinities is not None:
            self._edges(img, xy, annotation.affinities)
        for k, pid in enumerate(f.ids):
            g = group.get(pid)
            fill = PALETTE[colours[g] % len(PALETTE)] if g is not None and len(g) > 1 and g in colours else ALONE
            centre = (int(round(xy[k, 0])), int(round(xy[k, 1])))
            if pid in movers:
                cv2.circle(img, centre, r + max(3, r // 2), bgr(MISTAKE), max(2, r // 3), cv2.LINE_AA)
            cv2.circle(img, centre, r, bgr(fill), -1, cv2.LINE_AA)
            cv2.circle(img, centre, r, bgr(INK), 1, cv2.LINE_AA)
            if f.has_body:
                self._arrow(img, f.positions[k], f.angles[k, 1], 0.38, BODY, max(1, r // 6))
            self._arrow(img, f.positions[k], f.angles[k, 0], 0.5, HEAD, max(1, r // 5))
            if style.ids:
                cv2.putText(img, pid, (centre[0] + r, centre[1] - r), cv2.FONT_HERSHEY_SIMPLEX, 0.3, bgr(INK), 1,
                            cv2.LINE_AA)
        since = f.time - self.ws.dataset.frames[0].time
        self._text(img, f"{layer} - frame {index + 1} of {len(self.ws.dataset)}, t = {since:.1f} s", (12, 28), 0.6)
        self._scale_bar(img)
        if style.legend:
            self._legend(img, shown, colours)
        return img

    def _grid(self, img: np.ndarray) -> None:
        cv2, fl = self.cv2, self.floor
        height, width = img.shape[:2]
        for step, colour in ((0.5, GRID), (1.0, GRID_MAJOR)):
            for x in np.arange(math.ceil(fl.lo[0] / step) * step, fl.hi[0] + 1e-9, step):
                a, b = fl.point((x, fl.lo[1])), fl.point((x, fl.hi[1]))
                cv2.line(img, a, b, bgr(colour), 1)
            for y in np.arange(math.ceil(fl.lo[1] / step) * step, fl.hi[1] + 1e-9, step):
                a, b = fl.point((fl.lo[0], y)), fl.point((fl.hi[0], y))
                cv2.line(img, a, b, bgr(colour), 1)

    def _edges(self, img: np.ndarray, xy: np.ndarray, A: np.ndarray) -> None:
        cv2 = self.cv2
        i, j = np.triu_indices(len(xy), 1)
        for a, b, w in zip(i, j, A[i, j]):
            if w < self.style.edges_from:
                continue
            shade = int(215 - 135 * w)
            cv2.line(img, tuple(np.round(xy[a]).astype(int)), tuple(np.round(xy[b]).astype(int)), (shade,) * 3,
                     max(1, int(round(3 * w))), cv2.LINE_AA)

    def _arrow(self, img, at, angle, length, colour, thickness) -> None:
        tip = np.asarray(at) + length * np.array([math.cos(angle), math.sin(angle)])
        self.cv2.arrowedLine(img, self.floor.point(at), self.floor.point(tip), bgr(colour), thickness,
                             self.cv2.LINE_AA, tipLength=0.3)

    def _text(self, img, text: str, at, size: float, colour=INK) -> None:
        self.cv2.putText(img, text, at, self.cv2.FONT_HERSHEY_SIMPLEX, size, bgr(colour), 1, self.cv2.LINE_AA)

    def _scale_bar(self, img: np.ndarray) -> None:
        height = img.shape[0]
        x0, y = 16, height - 16
        x1 = x0 + int(round(self.floor.scale))
        self.cv2.line(img, (x0, y), (x1, y), bgr(INK), 3)
        for x in (x0, x1):
            self.cv2.line(img, (x, y - 5), (x, y + 3), bgr(INK), 2)
        self._text(img, "1 m", (x0 + 4, y - 8), 0.45)

    def _legend(self, img: np.ndarray, shown: Groups | None, colours: dict[frozenset, int]) -> None:
        cv2 = self.cv2
        rows = legend_rows(shown, colours, self.ws.dataset.angle_names[1:] != ())
        width = img.shape[1]
        x0, y0, line = width - LEGEND_WIDTH + 14, 60, 18
        cv2.rectangle(img, (x0 - 8, y0 - 14), (width - 6, y0 + line * len(rows) - 6), bgr((250, 250, 250)), -1)
        cv2.rectangle(img, (x0 - 8, y0 - 14), (width - 6, y0 + line * len(rows) - 6), bgr(GRID_MAJOR), 1)
        for k, row in enumerate(rows):
            kind, text, colour = row.kind, row.text, row.rgb
            y = y0 + k * line
            if kind == "swatch":
                cv2.circle(img, (x0 + 6, y - 4), 6, bgr(colour), -1, cv2.LINE_AA)
            elif kind == "ring":
                cv2.circle(img, (x0 + 6, y - 4), 6, bgr(colour), 2, cv2.LINE_AA)
            elif kind == "arrow":
                cv2.arrowedLine(img, (x0, y - 4), (x0 + 14, y - 4), bgr(colour), 2, cv2.LINE_AA, tipLength=0.4)
            else:
                cv2.line(img, (x0, y - 7), (x0 + 14, y - 7), bgr((170, 170, 170)), 1, cv2.LINE_AA)
                cv2.line(img, (x0, y - 1), (x0 + 14, y - 1), bgr((50, 50, 50)), 5, cv2.LINE_AA)
            self._text(img, text, (x0 + 20, y), 0.4)

    # -- figures and videos -----------------------------------------------------------------------

    def grid(self, indices: Sequence[int], layers: Sequence[str]) -> np.ndarray:
        """Frames by rows (or, for one layer, wrapped into a near-square grid), layers by columns."""
        self.frame_to(indices)
        panels = [[self.panel(k, layer) for layer in layers] for k in indices]
        if len(layers) == 1 and len(indices) > 1:
            columns = math.ceil(math.sqrt(len(indices)))
            flat = [row[0] for row in panels]
            blank = np.full_like(flat[0], 255)
            flat += [blank] * (-len(flat) % columns)
            panels = [flat[k:k + columns] for k in range(0, len(flat), columns)]
        return np.vstack([np.hstack(row) for row in panels])

    def video(self, path: Path, indices: Sequence[int], layers: Sequence[str],
              fps: float | None = None) -> tuple[Path, float]:
        """A video browsers play of the frames at `fps` (None: the recorded speed, the median step between
        frames): H.264 for .mp4, VP9 for .webm, encoded by PyAV's own FFmpeg, written under the name asked
        for and whole or not at all; returns the file written and its frame rate."""
        frames = self.ws.dataset.frames
        if fps is None:
            steps = np.diff([frames[k].time for k in indices])
            steps = steps[steps > 0]
            fps = float(np.clip(1.0 / np.median(steps), 0.2, 60.0)) if len(steps) else 1.0
        self.frame_to(indices)  # one floor for the whole video
        pictures = (np.hstack([self.panel(k, layer) for layer in layers]) for k in indices)
        write_video(path, pictures, fps)
        return path, fps


CODECS = {".mp4": "libx264", ".webm": "libvpx-vp9"}  # what browsers play in each container


def write_video(path: Path, pictures, fps: float) -> None:
    """Encode BGR pictures (H, W, 3) uint8 into `path` (.mp4: H.264, .webm: VP9; yuv420p, so any player
    takes it) at `fps`; a partial file never stands under the name."""
    import fractions

    import av

    codec = CODECS.get(path.suffix.lower())
    if codec is None:
        raise InputError(f"{path}: expected a .mp4 or .webm video file")
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        with av.open(str(partial), mode="w", format=path.suffix.lower().lstrip(".")) as container:
            stream: av.VideoStream | None = None
            for picture in pictures:
                height, width = picture.shape[:2]
                if stream is None:
                    added = container.add_stream(codec, rate=fractions.Fraction(fps).limit_denominator(1000))
                    assert isinstance(added, av.VideoStream)
                    stream = added
                    stream.width, stream.height = width + width % 2, height + height % 2  # yuv420p: even sides
                    stream.pix_fmt = "yuv420p"
                pad = ((0, int(stream.height) - height), (0, int(stream.width) - width), (0, 0))
                padded = np.pad(np.asarray(picture), pad, mode="edge")
                container.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(padded), format="bgr24")))
            if stream is None:
                raise InputError(f"{path}: no frames to write")
            container.mux(stream.encode(None))
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)


def frame_range(text: str, n: int) -> list[int]:
    """Frame numbers as the page shows them (1-based): '12', '10:20' (both ends included) or '1,5,9'."""
    try:
        if ":" in text:
            a, b = (int(v) for v in text.split(":", 1))
            picked = list(range(a, b + 1))
        else:
            picked = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--frames: expected A:B, N or N,M,... (frame numbers from 1), found {text!r}") from None
    if ":" in text and not picked:
        raise InputError(f"--frames: the range {text!r} is reversed; expected A:B with A <= B")
    if not picked or min(picked) < 1 or max(picked) > n:
        raise InputError(f"--frames: expected frame numbers from 1 to {n}, found {text!r}")
    return [k - 1 for k in picked]
