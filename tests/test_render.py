"""`dante render`: the viewer's picture without a browser, checked pixel by pixel."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from annotators.base import Annotator
from annotators.human.labels import ProjectLabels
from app.logic.palette import ALONE, MISTAKE, PALETTE, legend_rows
from app.logic.render import Renderer, Style, frame_range
from app.logic.workspace import LABELS, Workspace
from dante import SyntheticConfig, generate
from dante.errors import InputError

from conftest import script
from helpers import Fixed, scene


def workspace(tmp_path, ds, model_groups=None):
    layers: dict[str, Annotator] = {"DANTE": Fixed(model_groups or ds.frames[0].groups)}
    return Workspace(ds, layers, ProjectLabels(tmp_path / "c.sqlite", ds))


def bgr_at(img, floor, xy) -> tuple[int, int, int]:
    x, y = floor.point(xy)
    b, g, r = (int(v) for v in img[y, x])
    return b, g, r


def test_people_are_drawn_in_their_group_colour_and_alone_in_grey(tmp_path):
    """At each person's centre the panel shows the palette colour of their group, grey when alone."""
    ds = scene(9, 3, seed=4)
    ws = workspace(tmp_path, ds)
    r = Renderer(ws, Style(ids=False))
    r.frame_to([0])
    img = r.panel(0, LABELS)
    f = ds.frames[0]
    colours = ws.colours(0, f.groups)
    for g in f.truth:
        want = ALONE if len(g) == 1 else PALETTE[colours[frozenset(g)]]
        for pid in g:
            k = f.ids.index(pid)
            away = -np.c_[np.cos(f.angles[k]), np.sin(f.angles[k])].sum(axis=0)  # away from both arrows
            away = away / np.linalg.norm(away) if np.linalg.norm(away) > 0.2 else np.array([-away[1], away[0]])
            got = bgr_at(img, r.floor, f.positions[k] + 0.1 * away / max(np.linalg.norm(away), 1e-9))
            assert got == tuple(int(v) for v in want[::-1]), (pid, got, want)


def test_the_legend_shows_the_groups_and_the_marks(tmp_path):
    """The legend's swatches are the frame's group colours, then alone and the must-move ring."""
    ds = scene(9, 3, seed=4)
    ws = workspace(tmp_path, ds, model_groups=[[p] for p in ds.frames[0].ids])  # DANTE: everyone alone
    r = Renderer(ws, Style(ids=False))
    img = r.panel(0, "DANTE")
    rows = legend_rows(ws.groups("DANTE", ds.frames[0]), ws.colours(0, ws.groups("DANTE", ds.frames[0])), False)
    assert [row.text for row in rows][:2] == ["alone", "wrong group"]
    x0, y0 = img.shape[1] - 150 + 14, 60
    assert tuple(int(v) for v in img[y0 - 4, x0 + 6]) == tuple(ALONE[::-1])
    assert tuple(int(v) for v in img[y0 + 18 - 4, x0 + 6 + 5]) == tuple(MISTAKE[::-1])  # on the ring
    grouped = [p for g in ds.frames[0].truth if len(g) > 1 for p in g]
    ring = r.floor.point(ds.frames[0].positions[ds.frames[0].ids.index(grouped[0])])
    radius = int(round(0.18 * r.floor.scale))
    assert tuple(int(v) for v in img[ring[1], ring[0] + radius + max(3, radius // 2)]) == tuple(MISTAKE[::-1])


@pytest.mark.slow
def test_render_writes_a_png_grid_and_a_video_browsers_play(tmp_path):
    """The command draws one panel per frame in a grid, and a video with one picture per frame in a codec
    browsers play (H.264 in the .mp4 asked for, VP9 in a .webm; never MPEG-4 Part 2), with no encoder noise
    on the terminal, at a watchable rate by default, the recorded rate on request; the test decodes it."""
    name = "synthetic:people=6,frames=12,seed=2"
    png, mp4 = tmp_path / "grid.png", tmp_path / "clip.mp4"
    ProjectLabels(tmp_path / "c.sqlite", generate(SyntheticConfig.parse(name))).claim()  # an empty project
    reports = []
    cases: tuple[tuple[Path, str, list[str]], ...] = (
        (png, "1:4", []), (mp4, "2:9", []), (tmp_path / "slow.webm", "2:9", ["--fps", "recorded"]))
    for out, frames, extra in cases:
        run = subprocess.run([script("dante"), "render", "--dataset", name, "--frames", frames, "--layer", "Labels",
                              "--size", "320x240", "--out", str(out), "--annotations", str(tmp_path / "c.sqlite"),
                              "--json", *extra], capture_output=True, text=True, timeout=120)
        assert run.returncode == 0 and "264" not in run.stderr and "ffmpeg" not in run.stderr.lower(), run.stderr
        reports.append(json.loads(run.stdout))
    image = cv2.imread(str(png))
    assert image is not None and image.shape == (480, 640, 3)  # 2 x 2 panels
    video, slow = Path(reports[1]["out"]), Path(reports[2]["out"])
    assert video == mp4 and reports[1]["fps"] == 5.0 and reports[2]["fps"] == 1.0
    assert not list(tmp_path.glob(".*partial*"))
    for path, wanted in ((video, ("avc1", "h264")), (slow, ("vp90", "vp09"))):
        clip = cv2.VideoCapture(str(path))
        codec = int(clip.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode("latin-1").lower()
        assert codec in wanted, codec
        decoded = 0
        while clip.read()[0]:
            decoded += 1
        assert decoded == 8 and clip.get(cv2.CAP_PROP_FRAME_WIDTH) == 320


def test_frame_ranges_count_from_one_as_the_page_does():
    """'3:5' is the page's frames 3 to 5; numbers outside the data are refused."""
    assert frame_range("3:5", 10) == [2, 3, 4] and frame_range("1,10", 10) == [0, 9]
    with pytest.raises(InputError, match="from 1 to 10"):
        frame_range("0:4", 10)
    assert np.array_equal(frame_range("7", 10), [6])
