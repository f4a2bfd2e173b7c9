"""The viewer in a real browser: Debian chromium driven by playwright against `dante-viewer`."""

from __future__ import annotations

import colorsys
import contextlib
import json
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from annotators.human.sqlite_file import history, saved_frames
from annotators.methods import page_layers
from app.logic.palette import ALONE, PALETTE
from app.page.compare_panel import view_offsets
from dante import load_dataset
from dante.data.dante_format import read_group_names

from browser_support import (
    COUNT_FRAMES,
    SHOWN,
    browser,
    browser_page,
    coloured_pixels,
    extent,
    needs_browser,
    open_page,
    panel_tab,
    running,
    screenshot_rgb,
    top_down_pixel,
    wait_for,
    wait_until_idle,
)
from conftest import needs_data, script
from helpers import annotated, found

pytestmark = [pytest.mark.browser, needs_browser]
SCENE = "synthetic:people=12,frames=20,seed=1"


@pytest.fixture(scope="module")
def scene():
    return load_dataset(SCENE)


def grouped_person(frame):
    """Index of the left-most person who is in a group of two or more."""
    grouped = [k for k, p in enumerate(frame.ids) if any(p in g and len(g) > 1 for g in frame.groups)]
    return min(grouped, key=lambda k: frame.positions[k, 0])


def alone_people(frame):
    """Indices of the people of `frame` who stand alone, left-most first."""
    return sorted((k for k, p in enumerate(frame.ids) if (p,) in frame.groups), key=lambda k: frame.positions[k, 0])


def click_person(page, scene, k, modifier=None):
    lo, hi = extent(scene)
    x, y = top_down_pixel(page, scene.frames[0].positions[k], lo, hi)
    if modifier:
        page.keyboard.down(modifier)
    page.mouse.click(x, y)
    if modifier:
        page.keyboard.up(modifier)


def button(page, name):
    page.get_by_role("button", name=name, exact=True).click()


def make_someone_alone(page, scene, ann):
    """Click the left-most grouped person of frame 0, press 'Make alone', wait for the saved file;
    returns (frame, person id, the saved correction)."""
    frame = scene.frames[0]
    k = grouped_person(frame)
    panel_tab(page, "Relabel")
    click_person(page, scene, k)
    page.get_by_text(f"Selected: {frame.ids[k]}").wait_for(timeout=5000)
    button(page, "Make alone")
    return frame, frame.ids[k], wait_for(lambda: saved_frames(ann).get(frame.key))


def hue_degrees(a, b) -> float:
    """How far apart the hues of two RGB colours are, in degrees."""
    ha, hb = (colorsys.rgb_to_hsv(*(np.asarray(c, float) / 255))[0] * 360 for c in (a, b))
    return abs((ha - hb + 180) % 360 - 180)


@needs_data
def test_page_renders_the_people_of_cocktail(tmp_path):
    """`dante-viewer --dataset cocktail` draws every person of the first frame in the colours the legend
    shows, not the lighter, hue-shifted ones of an sRGB value taken as linear light (10 to 12 degrees off)."""
    dataset = load_dataset("cocktail")
    lo, hi = extent(dataset)
    frame = dataset.frames[0]
    with running("--dataset", "cocktail", "--annotations", str(tmp_path / "c.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            assert page.get_by_text("Frame 1 / 320").count() == 1
            png = page.screenshot()  # open_page waited for the scene to settle
            assert coloured_pixels(png, PALETTE.tolist() + [ALONE]) > 1500
            img = screenshot_rgb(png)
            swatches = re.findall(r"background:rgb\((\d+), (\d+), (\d+)\);[^>]*></span> group \d+: (\d+) people",
                                  page.content())  # the legend names each group by its id, with its size
            legend = {int(size): tuple(map(int, rgb)) for *rgb, size in swatches}  # group size -> colour
            assert set(legend) == {len(g) for g in frame.truth}
            for g in frame.truth:
                for pid in g:
                    k = frame.ids.index(pid)
                    away = -np.array([np.cos(frame.angles[k, 0]), np.sin(frame.angles[k, 0])])  # off the arrow
                    x, y = top_down_pixel(page, frame.positions[k] + 0.1 * away, lo, hi)
                    got = img[int(round(y)), int(round(x))]
                    assert hue_degrees(got, legend[len(g)]) < 5, (pid, got.tolist(), legend[len(g)])
            assert "body" not in [r for r in re.findall(r"</span> (\w+)</", page.content())]  # head angles only
            panel_tab(page, "Layers")
            assert page.get_by_label("Show body orientation").is_disabled()


def test_click_selects_relabel_saves_and_undo_restores(tmp_path, scene):
    """A click selects a person; 'Make alone' writes the file at once; Undo takes the edit back."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            frame, person, saved = make_someone_alone(page, scene, ann)
            assert [person] in saved["groups"]
            button(page, "Undo")
            wait_for(lambda: frame.key not in saved_frames(ann))
            page.get_by_text("0 corrected frame(s)").wait_for(timeout=5000)
            page.keyboard.press("Control+Shift+Z")  # redo, as editors bind it
            wait_for(lambda: frame.key in saved_frames(ann))
            page.keyboard.press("Control+Z")  # and undo
            wait_for(lambda: frame.key not in saved_frames(ann))
            page.keyboard.press("Control+Y")
            wait_for(lambda: frame.key in saved_frames(ann))


def test_the_marker_size_control_shrinks_the_people(tmp_path):
    """Layers > Marker size: smaller discs for dense scenes, drawn at once."""
    with running("--dataset", SCENE, "--annotations", str(tmp_path / "ann.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            colours = PALETTE.tolist() + [ALONE]
            before = coloured_pixels(page.screenshot(), colours)
            panel_tab(page, "Layers")
            slider = page.locator('[role="slider"][aria-valuemin="0.4"]').first  # Marker size: 0.4 to 2
            slider.focus()
            for _ in range(6):
                page.keyboard.press("ArrowLeft")
            wait_for(lambda: coloured_pixels(page.screenshot(), colours) < 0.8 * before, timeout=10)  # the strip stays


def test_a_click_on_empty_floor_clears_the_selection(tmp_path, scene):
    """Select a person, click the floor where nobody stands: nothing is selected any more."""
    with running("--dataset", SCENE, "--annotations", str(tmp_path / "ann.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            frame = scene.frames[0]
            panel_tab(page, "Relabel")
            click_person(page, scene, 0)
            page.get_by_text(f"Selected: {frame.ids[0]}").wait_for(timeout=5000)
            lo, hi = extent(scene)
            empty = np.array([lo[0] - 1.0, (lo[1] + hi[1]) / 2])  # left of everyone
            x, y = top_down_pixel(page, empty, lo, hi, z=0.0)
            page.mouse.click(x, y)
            page.get_by_text("Click a person to select").wait_for(timeout=5000)


def test_shift_click_and_new_group(tmp_path, scene):
    """Shift-click selects several people; 'New group' puts exactly them in one group."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            frame = scene.frames[0]
            alone = alone_people(frame)[:2]
            panel_tab(page, "Relabel")
            click_person(page, scene, alone[0])
            click_person(page, scene, alone[1], modifier="Shift")
            page.get_by_text(f"{frame.ids[alone[0]]}, {frame.ids[alone[1]]}").first.wait_for(timeout=5000)
            button(page, "New group")
            saved = wait_for(lambda: saved_frames(ann).get(frame.key))
            assert sorted([frame.ids[alone[0]], frame.ids[alone[1]]]) in [sorted(g) for g in saved["groups"]]


def test_a_click_offers_fixes_and_a_number_key_applies_the_first(tmp_path, scene):
    """A click on a grouped person (Review tab) shows their likeliest fixes on the panel's fixes line;
    key 1 saves the first one: the person's group becomes exactly the one it names."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            frame = scene.frames[0]
            k = grouped_person(frame)
            click_person(page, scene, k)
            line = page.locator(".dante-fixes")
            wait_for(lambda: re.search(rf"{frame.ids[k]}: 1 (alone|with [^·]+)", line.inner_text()))
            first = re.search(r": 1 (alone|with ([^·+]+?))\s*(·|$)", line.inner_text())
            assert first is not None
            named = set() if first.group(1) == "alone" else {p.strip() for p in first.group(2).split(",")}
            page.keyboard.press("1")
            saved = wait_for(lambda: saved_frames(ann).get(frame.key))
            group = next(set(g) for g in saved["groups"] if frame.ids[k] in g)
            assert group == {frame.ids[k]} | named
            assert history(ann)[-1]["kind"] == "fix"


def test_a_project_changed_under_the_page_is_said_and_its_actions_go_beside_it(tmp_path, scene):
    """Its journal deleted under a running viewer, the next action (an undo) goes to ann.rescued-1.sqlite,
    and the page says so in a notification that stays and on the Relabel panel's saved line."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            make_someone_alone(page, scene, ann)
            (tmp_path / "ann.sqlite-wal").unlink()
            page.keyboard.press("Control+Z")
            page.get_by_text("The project changed under this viewer").wait_for(timeout=10000)
            rescue = tmp_path / "ann.rescued-1.sqlite"
            assert [a["kind"] for a in wait_for(lambda: len(history(rescue)) == 2 and history(rescue))] == [
                "rescue", "undo"]
            page.get_by_text(f"Not saved to {ann} any more").wait_for(timeout=10000)


def test_dragging_a_person_onto_another_joins_their_group(tmp_path, scene):
    """A left-drag from one person let go on another saves the first in the second one's group."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            frame = scene.frames[0]
            alone = alone_people(frame)[0]
            onto = grouped_person(frame)
            lo, hi = extent(scene)
            (ax, ay), (bx, by) = (top_down_pixel(page, frame.positions[j], lo, hi) for j in (alone, onto))
            page.mouse.move(ax, ay)
            page.mouse.down()
            for t in np.linspace(0.1, 1.0, 10):
                page.mouse.move(ax + t * (bx - ax), ay + t * (by - ay))
                time.sleep(0.05)
            page.mouse.up()
            saved = wait_for(lambda: saved_frames(ann).get(frame.key))
            target = next(set(g) for g in frame.groups if frame.ids[onto] in g)
            assert next(set(g) for g in saved["groups"] if frame.ids[alone] in g) == target | {frame.ids[alone]}


def test_export_download_and_restart_restore_corrections(tmp_path, scene):
    """The download holds the corrected labels (loadable); a restart with the same file shows them."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            frame, person, _ = make_someone_alone(page, scene, ann)
            panel_tab(page, "Export")
            with page.expect_download() as download:
                button(page, "Download labels")
            path = tmp_path / "group_names.txt"
            download.value.save_as(path)
            labels = read_group_names(path)
            assert len(labels) == len(scene.frames)
            assert [person] in labels[frame.key][1]
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            page.get_by_text("Frame 1 / 20 · t = 0.0 s · 12 people · reviewed").wait_for(timeout=10000)
            panel_tab(page, "Relabel")
            page.get_by_text("1 corrected frame(s)").wait_for(timeout=10000)


def test_two_tabs_see_each_others_edits_but_step_on_their_own(tmp_path, scene):
    """An edit made in one tab shows in another tab of the same server; stepping in one moves only it."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser() as context:
            first, second = open_page(context, viewer.url), open_page(context, viewer.url)
            button(second, "Next frame")
            second.get_by_text("Frame 2 / 20").wait_for(timeout=5000)
            assert first.get_by_text("Frame 1 / 20").count() == 1
            make_someone_alone(first, scene, ann)
            panel_tab(second, "Relabel")
            second.get_by_text("1 corrected frame(s)").wait_for(timeout=10000)
            assert second.get_by_text("Frame 2 / 20").count() == 1


def test_a_mistake_in_the_page_is_a_notification_not_a_traceback(tmp_path):
    """Relabelling with nobody selected tells the user what to do; the server keeps serving."""
    with running("--dataset", SCENE, "--annotations", str(tmp_path / "ann.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            panel_tab(page, "Relabel")
            button(page, "New group")
            page.get_by_text("Nobody selected").wait_for(timeout=5000)
            panel_tab(page, "Review")
            button(page, "Next frame")
            page.get_by_text("Frame 2 / 20").wait_for(timeout=5000)
        assert viewer.proc.poll() is None


def test_bad_data_stops_with_one_clear_line(tmp_path):
    """A malformed file names file and line on the command line; nothing is served."""
    (tmp_path / "features.txt").write_text("1 ID_1 0 0 0\n2 ID_1 0 zero 0\n")
    out = subprocess.run([script("dante-viewer"), "--dataset", str(tmp_path), "--port", "0"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2
    assert "features.txt, line 2: expected 3 numbers" in out.stderr and "Traceback" not in out.stderr


RETRAIN_SCENE = "synthetic:people=8,frames=60,seed=2"


def start_retraining(page, epochs: int):
    panel_tab(page, "Retrain")
    page.get_by_role("button", name="Retrain on the labels", exact=True).wait_for(timeout=5000)
    page.get_by_label("Epochs").fill(str(epochs))
    button(page, "Retrain on the labels")


def test_page_stays_responsive_while_retraining_and_cancel_keeps_the_model(tmp_path):
    """During retraining the timeline still moves; Cancel leaves the previous model in use."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", RETRAIN_SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            start_retraining(page, 200)
            page.get_by_text("Retraining").first.wait_for(timeout=10000)
            panel_tab(page, "Review")
            button(page, "Next frame")
            page.get_by_text("Frame 2 / 60").wait_for(timeout=5000)
            panel_tab(page, "Retrain")
            button(page, "Cancel retraining")
            page.get_by_text("Cancelled; the previous model is still in use.").wait_for(timeout=60000)
        assert not (tmp_path / "ann.models").exists()


def test_retrain_compare_and_keep_from_the_page(tmp_path):
    """A short retraining shows before/after on held-out frames; Keep saves v1 and makes it current."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", RETRAIN_SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            start_retraining(page, 2)
            page.get_by_text("held-out frames").first.wait_for(timeout=180000)
            assert page.get_by_text("before: T=1 F1").count() == 1 and page.get_by_text("after: T=1 F1").count() == 1
            button(page, "Keep the new model")
            page.get_by_text("Kept as v1").wait_for(timeout=10000)
        index = json.loads((tmp_path / "ann.models" / "index.json").read_text())
        assert index["current"] == "v1" and (tmp_path / "ann.models" / "v1.pt").exists()


def test_side_by_side_walks_the_frames_where_two_layers_disagree(tmp_path, scene):
    """Side by side shows three views; 'Next frame where they disagree' stops where GCFF and DANTE differ."""
    layers = page_layers(scene, None)
    differ = [k for k, f in enumerate(scene.frames)
              if set(map(frozenset, annotated(layers["GCFF"], f)))
              != set(map(frozenset, annotated(layers["DANTE"], f)))]
    assert differ, "the scene should hold a frame where the two methods disagree"
    with running("--dataset", SCENE, "--annotations", str(tmp_path / "ann.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            box = page.locator("canvas").first.bounding_box()
            lo, hi = extent(scene)
            width_m, depth_m = (float(v) for v in np.maximum(hi - lo, 3.0))
            in_a_row = view_offsets(width_m, depth_m, box["width"] / box["height"])[1][1] == 0
            width = 0.68 * box["width"]  # the scene's part of the canvas, left of the control panel
            # each view's part: thirds of a row, or the upper left, upper right and lower left quarters
            parts = ([(k * width / 3, 0, width / 3, box["height"]) for k in range(3)] if in_a_row else
                     [(0, 0, width / 2, box["height"] / 2), (width / 2, 0, width / 2, box["height"] / 2),
                      (0, box["height"] / 2, width / 2, box["height"] / 2)])

            def people_per_view():
                return [coloured_pixels(page.screenshot(clip={"x": x, "y": y, "width": w, "height": h}), PALETTE)
                        for x, y, w, h in parts]

            panel_tab(page, "Compare")
            page.get_by_text("Side by side", exact=True).first.click()
            # the same people drawn three times at one scale: about as many coloured pixels in each view
            wait_for(lambda: (lambda n: min(n) > 100 and min(n) > 0.5 * max(n))(people_per_view()), timeout=15)
            button(page, "Next frame where they disagree")
            page.get_by_text(f"Frame {differ[0] + 1} / {len(scene)}").wait_for(timeout=10000)


def test_live_synthetic_page_draws_frames_and_records():
    """`--live synthetic` shows a moving scene with a rate, and Record writes a replayable file."""
    with running("--live", "synthetic:people=10,fps=10", "--robot", "3,3,90") as viewer:
        with browser_page(viewer.url) as page:
            def rate():
                text = page.get_by_text("frames/s").first.inner_text()
                return float(text.split(" frames/s")[0].split()[-1].strip("*"))

            wait_for(lambda: rate() > 5, timeout=30)  # a 10 Hz source, drawn at most of its rate
            assert coloured_pixels(page.screenshot(), PALETTE.tolist() + [ALONE]) > 300
            page.get_by_text("wrong group").first.wait_for(timeout=5000)  # the legend, as on the dataset page
            button(page, "Record")
            page.get_by_text("Recording to").wait_for(timeout=5000)
            recorded = re.compile(r"recording \((\d+) frames\)")
            wait_for(lambda: (m := recorded.search(page.content())) and int(m.group(1)) >= 10, timeout=20)
            button(page, "Stop recording")
            page.get_by_text("Recording saved").first.wait_for(timeout=5000)
    recordings = list((Path(os.environ["DANTE_USER_DIR"]) / "recordings").glob("*.jsonl"))
    assert len(recordings) == 1
    replayed = load_dataset(recordings[0])
    assert len(replayed) >= 5 and "robot" in replayed.frames[0].ids


def test_replay_plays_at_recorded_speed(tmp_path):
    """`--replay FILE` opens a recording frame by frame, with recorded-speed playback on."""
    from dante import SceneSimulator, SyntheticConfig
    from dante.data.recording import Recorder

    sim = SceneSimulator(SyntheticConfig(people=6, fps=5, seed=3))
    recorder = Recorder(tmp_path / "session.jsonl", ("head", "body"))
    for _ in range(20):
        recorder.write(sim.step())
    recorder.close()
    with running("--replay", str(tmp_path / "session.jsonl"), "--annotations", str(tmp_path / "c.sqlite")) as viewer:
        with browser_page(viewer.url) as page:
            page.get_by_text("Frame 1 / 20").wait_for(timeout=10000)
            panel_tab(page, "Layers")
            assert page.get_by_role("checkbox", name="Play at recorded speed").is_checked()
            def shown():
                text = page.get_by_text(" / 20", exact=False).first.inner_text()
                return int(text.split("Frame ")[1].split(" /")[0])

            button(page, "Play")
            wait_for(lambda: shown() != 1, timeout=10)  # it plays (the waits follow the recording: test_playback)


def test_an_edit_never_replaces_the_next_frame_own_labels(tmp_path, scene):
    """After an edit the next frame, which came with labels of its own, still suggests those (nothing is
    carried over them), and Accept saves them."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            make_someone_alone(page, scene, ann)
            page.get_by_text("Frame 1 / 20 · t = 0.0 s · 12 people · reviewed").wait_for(timeout=5000)
            panel_tab(page, "Review")
            button(page, "Next frame")
            page.get_by_text("Frame 2 / 20 · t = 1.0 s · 12 people · not reviewed").wait_for(timeout=5000)
            button(page, "Accept suggestion")
            second = scene.frames[1].key
            wait_for(lambda: saved_frames(ann).get(second, {}).get("state") == "reviewed")
            saved = sorted(map(sorted, saved_frames(ann)[second]["groups"]))
            assert saved == sorted(map(sorted, scene.frames[1].groups))
            page.get_by_text("Frame 2 / 20 · t = 1.0 s · 12 people · reviewed").wait_for(timeout=5000)


def test_keys_step_accept_and_undo(tmp_path, scene):
    """N steps to the next frame, Enter accepts its suggestion, Z undoes it, B steps back."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            page.mouse.click(20, 400)  # the canvas has the keyboard; nobody stands there
            page.keyboard.press("n")
            page.get_by_text("Frame 2 / 20").wait_for(timeout=5000)
            page.keyboard.press("Enter")
            wait_for(lambda: saved_frames(ann).get(scene.frames[1].key, {}).get("state") == "reviewed")
            page.keyboard.press("z")
            wait_for(lambda: scene.frames[1].key not in saved_frames(ann))
            page.get_by_text("Frame 2 / 20 · t = 1.0 s · 12 people · not reviewed").wait_for(timeout=5000)
            page.keyboard.press("b")  # once the page shows the undo, as a person sees it before the next key
            page.get_by_text("Frame 1 / 20").wait_for(timeout=5000)


def test_keys_work_after_a_click_on_a_panel_tab(tmp_path, scene):
    """A click on the Relabel tab, then on the Review tab: Enter accepts the frame (it does not press the
    tab or a button again)."""
    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url) as page:
            panel_tab(page, "Relabel")
            panel_tab(page, "Review")
            page.keyboard.press("Enter")
            wait_for(lambda: saved_frames(ann).get(scene.frames[0].key, {}).get("state") == "reviewed")


def test_undo_follows_the_tab_across_a_reload(tmp_path, scene):
    """Tab A accepts frame 2, tab B then accepts frame 1; A reloads and presses Z: A's accept is taken back,
    B's later one stays."""
    from browser_support import browser, open_page

    ann = tmp_path / "ann.sqlite"
    with running("--dataset", SCENE, "--annotations", str(ann)) as viewer:
        with browser() as context:
            a, b = open_page(context, viewer.url), open_page(context, viewer.url)
            a.bring_to_front()
            a.mouse.click(20, 400)
            a.keyboard.press("n")
            a.get_by_text("Frame 2 / 20").wait_for(timeout=5000)
            a.keyboard.press("Enter")
            wait_for(lambda: saved_frames(ann).get(scene.frames[1].key, {}).get("state") == "reviewed")
            b.bring_to_front()
            b.mouse.click(20, 400)
            b.keyboard.press("Enter")
            wait_for(lambda: saved_frames(ann).get(scene.frames[0].key, {}).get("state") == "reviewed")
            a.bring_to_front()
            a.reload()
            a.get_by_role("tab").first.wait_for(timeout=30000)
            a.get_by_text("Frame 1 / 20").wait_for(timeout=10000)
            a.mouse.click(20, 400)
            a.keyboard.press("z")
            wait_for(lambda: scene.frames[1].key not in saved_frames(ann))
            assert saved_frames(ann)[scene.frames[0].key]["state"] == "reviewed"


def play_salsa(page, viewer, seconds: float, throttle: float | None = None) -> None:
    """Once SALSA is warmed up (playback alone is measured), Accept and play at 12 frames/s (the page slowed
    `throttle` times by Chrome where given) for `seconds`, playing on at each pause with a few seconds of
    playing after the last one; the page counts each frame it shows (COUNT_FRAMES)."""
    page.get_by_text("Frame 1 / 1145").wait_for(timeout=60000)
    wait_until_idle(viewer.proc.pid)
    if throttle:
        page.context.new_cdp_session(page).send("Emulation.setCPUThrottlingRate", {"rate": throttle})
    page.get_by_label("Accept and play rate (frames/s)").fill("12")
    page.evaluate(COUNT_FRAMES)
    button(page, "Accept and play")
    deadline = time.time() + seconds
    while time.time() < deadline:
        play_on = page.get_by_role("button", name="Play on (P)", exact=True)
        if play_on.count():  # it paused where a change looked likely: play on
            play_on.click()
            with contextlib.suppress(AssertionError):  # a busy machine may take longer: click again
                wait_for(lambda: not page.get_by_role("button", name="Play on (P)", exact=True).count()
                         or page.get_by_role("button", name="Stop (P)", exact=True).count(), timeout=5)
            deadline = max(deadline, time.time() + 4)
        time.sleep(0.2)


@needs_data
def test_accept_and_play_on_salsa_draws_every_frame_and_undo_takes_back_its_spans(tmp_path):
    """P plays SALSA, drawn in the page frame after frame, forward (how many a second is measured by
    benchmarks/playback_rate.py, not here), accepts the frames passed when stopped (P again), and each undo
    takes back one whole span."""
    ann = tmp_path / "salsa.sqlite"
    with running("--dataset", "salsa", "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url, 800, 500) as page:
            play_salsa(page, viewer, seconds=20)
            shown = page.evaluate("window.__shown")  # before the stop, which goes back to the first frame not accepted
            page.keyboard.press("Escape")  # stop, playing or paused: what passed is accepted
            page.get_by_role("button", name="Accept and play", exact=True).wait_for(timeout=10000)
            frames = [k for _, k in shown]
            assert len(frames) > 20 and frames == list(range(1, len(frames) + 1)), frames[-20:]  # every frame, in order
            def reviewed() -> int:
                return int(found(r"(\d+) of 1145 frames reviewed", page.content()))

            accepted = wait_for(lambda: len(saved_frames(ann)), timeout=30)  # a busy machine draws fewer frames
            wait_for(lambda: reviewed() == len(saved_frames(ann)), timeout=30)  # the panel counts what was saved
            assert 0 < accepted <= len(frames)  # never more than the page drew
            panel_tab(page, "Relabel")
            made = [a for a in history(ann) if a["kind"] not in ("undo", "redo")]
            for k in range(len(made)):  # the pauses made a few actions; each press undoes one, whole
                button(page, "Undo")
                try:
                    wait_for(lambda k=k: sum(a["kind"] == "undo" for a in history(ann)) == k + 1)
                except AssertionError:
                    raise AssertionError(f"press {k + 1} made no undo: {[a['kind'] for a in history(ann)]}") from None
            assert not saved_frames(ann)


@needs_data
def test_accept_and_play_on_a_slow_page_accepts_only_frames_it_drew_long_enough(tmp_path):
    """SALSA plays at 12 frames/s on a page slowed sixfold (Chrome's CPU throttling), playing on at each pause:
    when Esc stops it, every frame accepted (at a Play on or at the stop) was drawn by the page, those of the
    stop more than the margin before it, on the page's own clock; the page drew every frame it passed."""
    from app.logic.playback import PlaySettings

    ann = tmp_path / "salsa.sqlite"
    with running("--dataset", "salsa", "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url, 1366, 768) as page:
            play_salsa(page, viewer, seconds=12, throttle=6)
            stop_at = page.evaluate("performance.now()")
            page.keyboard.press("Escape")
            page.get_by_role("button", name="Accept and play", exact=True).wait_for(timeout=20000)
            shown = page.evaluate("window.__shown")
    before_stop = [(t, k) for t, k in shown if t <= stop_at]  # after it, the page shows the frame it went back to
    drawn = {k - 1: t for t, k in reversed(before_stop)}  # first time each frame was drawn
    accepted = sorted(load_dataset("salsa").index_of(key) for key in saved_frames(ann))
    assert accepted, "nothing accepted"
    assert all(i in drawn for i in accepted), [i for i in accepted if i not in drawn]
    late = [i for i in accepted if drawn[i] > stop_at - 1000 * PlaySettings.margin]
    assert not late, (late, stop_at)
    frames = [k for _, k in before_stop]
    assert frames == list(range(frames[0], frames[0] + len(frames))), frames  # no frame skipped


@needs_data
def test_on_a_slow_page_p_pressed_just_after_a_pause_stops_instead_of_playing_on(tmp_path):
    """SALSA plays on a page slowed sixfold; P pressed as soon as the page shows an automatic pause (well within
    the 1 s margin, counted from when the page drew the pause) stops playback: it does not play on."""
    ann = tmp_path / "salsa.sqlite"
    with running("--dataset", "salsa", "--annotations", str(ann)) as viewer:
        with browser_page(viewer.url, 1366, 768) as page:
            page.get_by_text("Frame 1 / 1145").wait_for(timeout=60000)
            wait_until_idle(viewer.proc.pid)
            page.context.new_cdp_session(page).send("Emulation.setCPUThrottlingRate", {"rate": 6})
            page.get_by_label("Accept and play rate (frames/s)").fill("12")
            button(page, "Accept and play")
            play_on = page.get_by_role("button", name="Play on (P)", exact=True)
            play_on.wait_for(timeout=90000)  # the first automatic pause, drawn
            page.keyboard.press("p")
            page.get_by_role("button", name="Accept and play", exact=True).wait_for(timeout=20000)
            paused_at = page.evaluate(SHOWN)
            time.sleep(2.0)
            assert not page.get_by_role("button", name="Stop (P)", exact=True).count()
            assert page.evaluate(SHOWN) <= paused_at  # nothing played on (a stop may go back to a frame not accepted)
