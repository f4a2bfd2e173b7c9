"""How fast the viewer switches frames, and how long until the first frame is drawn in a browser.

    python benchmarks/viewer_speed.py            # SALSA needs DANTE_DATA_DIR (or a download)
    python benchmarks/viewer_speed.py --big      # launch to first frame on 3 x 2,000 people and 1e6 rows
    python benchmarks/viewer_speed.py --switch synthetic:people=6,frames=8 --frames 4 --warm none --launch none

Server side: milliseconds for ViewerApp.show(i) (people, arrows, edges, ids and scores updated and
queued for the browser) with every layer's annotations already cached, over consecutive frames: SALSA
(18 people, 153 edges at the lowest edge threshold) and a synthetic crowd of 200. Browser side: seconds
from starting `dante-viewer` to the first screenshot showing people, in headless Debian chromium.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import viser
from _server_tab import ServerAsClient

from annotators.human.labels import ProjectLabels
from annotators.methods import page_layers
from app.logic.palette import ALONE, PALETTE
from app.page.viewer_page import ViewerApp, ViewerTab
from dante import load_dataset
from dante.provenance import machine

from _page_driver import arm, armed

HERE = Path(__file__).resolve().parent


def switch_times(name: str, frames: int = 60) -> tuple[float, float, int]:
    """Server-side milliseconds of a frame switch in one tab (drawing into the shared scene, as a browser
    tab would into its own), every layer's annotations of those frames already computed."""
    dataset = load_dataset(name)
    with tempfile.TemporaryDirectory() as tmp:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            store = ProjectLabels(Path(tmp) / "c.sqlite", dataset)
            app = ViewerApp(server, dataset, page_layers(dataset, None), store)
            tab = ViewerTab(app, ServerAsClient.of(server))
            app.tabs[0] = tab
            tab.gui_min_affinity.value = 0.0  # type: ignore[misc]  # every pair drawn as an edge
            tab.gui_layer.value = "DANTE"  # type: ignore[misc]
            count = min(frames, len(dataset))
            for layer in app.ws.layers:
                for f in dataset.frames[:count + 1]:
                    app.ws.annotation(layer, f)
            times = []
            for i in range(1, count):
                start = time.perf_counter()
                tab.show(i)
                times.append((time.perf_counter() - start) * 1000)
            f = tab.session.frame
            drawn = tab.edges(f, app.ws.annotation(tab.gui_edges.value, f))
            return float(np.median(times)), float(np.percentile(times, 95)), len(drawn)
        finally:
            server.stop()


def warm_up_seconds(name: str) -> dict:
    """Seconds to annotate every frame with every layer: computed (an empty disk cache), read back from
    the disk cache at a second launch, and switching the DANTE layer to another model version and back."""
    from annotators.cache import AnnotationCache
    from annotators.dante_model import DanteAnnotator
    from app.logic.workspace import Workspace
    from dante.learn.checkpoint import ModelFamily

    dataset = load_dataset(name)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        def workspace():
            return Workspace(dataset, page_layers(dataset, None), ProjectLabels(Path(tmp) / "c.sqlite", dataset),
                             disk=AnnotationCache(Path(tmp) / "cache"))

        for run in ("cold", "cached"):
            ws, start = workspace(), time.perf_counter()
            for layer in ws.layers:
                ws.warm(layer)
            out[run] = time.perf_counter() - start
        other = DanteAnnotator(ModelFamily.load(HERE.parent / "models" / "cocktail-nocontext" / "all.pt"),
                               dataset.digest())
        shipped = ws.layers["DANTE"]
        for run, annotator in (("switch to a new version", other), ("switch back", shipped),
                               ("switch to it again", other)):
            start = time.perf_counter()
            ws.replace_layer("DANTE", annotator)
            ws.warm("DANTE")
            out[run] = time.perf_counter() - start
    return out


def action_seconds(name: str, repeats: int = 3, layer: str | None = None) -> dict[str, float]:
    """Server-side seconds, in one tab drawing into the shared scene: loading the dataset, making the page
    (its layers, project and panels), its first frame drawn, and the slowest of `repeats` steps (N), waits
    from a step until the frame shows its groups (a crowd's follow from the tab's worker) and accepts
    (Enter, once they show), while the layers warm up in the background as they do in a real page.
    `layer`: the layer the frames are coloured by (default the page's, the suggestions)."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        dataset = load_dataset(name)
        loaded = time.perf_counter() - start
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            start = time.perf_counter()
            app = ViewerApp(server, dataset, page_layers(dataset, None), ProjectLabels(Path(tmp) / "c.sqlite",
                                                                                         dataset))
            made = time.perf_counter() - start
            start = time.perf_counter()
            tab = app.tabs[0] = ViewerTab(app, ServerAsClient.of(server))
            if layer is not None:
                tab.gui_layer.value = layer  # type: ignore[misc]
                tab.on_layer()
            out = {"load": loaded, "page": made, "first frame": time.perf_counter() - start, "step": 0.0,
                   "groups drawn": groups_drawn(tab), "accept": 0.0}
            for _ in range(repeats):
                start = time.perf_counter()
                tab.step(1)
                out["step"] = max(out["step"], time.perf_counter() - start)
                out["groups drawn"] = max(out["groups drawn"], groups_drawn(tab) + out["step"])
                start = time.perf_counter()
                tab.review.accept()  # what the page drew, as a person presses Enter once they see it
                out["accept"] = max(out["accept"], time.perf_counter() - start)
            return out
        finally:
            server.stop()


def groups_drawn(tab, limit: float = 120.0) -> float:
    """Seconds until the tab's frame is drawn with its groups (a crowd too large for a handler is drawn at
    once and again when its tab's worker has annotated it: app/page/viewer_page.py annotate_later)."""
    start = time.perf_counter()
    while tab.session.drawn_pending == tab.session.index and time.perf_counter() - start < limit:
        time.sleep(0.01)
    return time.perf_counter() - start


def first_frame_seconds(name: str) -> float:
    from _page_driver import Viewer, browser, coloured_pixels

    with tempfile.TemporaryDirectory() as tmp, browser() as context:
        start = time.perf_counter()
        viewer = Viewer("--dataset", name, "--annotations", str(Path(tmp) / "c.sqlite"))
        try:
            page = context.new_page()
            page.goto(viewer.url + "&fixedDpr=1")
            while coloured_pixels(page.screenshot(), PALETTE.tolist() + [ALONE]) < 500:
                if time.perf_counter() - start > 120:
                    raise TimeoutError("no people drawn after 120 s")
                time.sleep(0.1)
            return time.perf_counter() - start
        finally:
            viewer.stop()


# In the page: when the timeline's span (its first frame and count) next differs from `was`: page clock, ms.
SPAN_DRAWN = """(was) => new Promise((done) => {
  (function look() { const d = document.querySelector('.dante-timeline-data');
    const now = d ? d.dataset.first + '/' + d.dataset.frames : was;
    if (now !== was) { done([now, performance.now()]); return; }
    requestAnimationFrame(look); })(); })"""
SPAN = """() => { const d = document.querySelector('.dante-timeline-data');
  return d.dataset.first + '/' + d.dataset.frames; }"""


def timed_in_page(page, act, wait: str, arg) -> float:
    """Seconds from `act()` (a key, a wheel or a click, sent now on the page's clock) to what `wait` waits for."""
    arm(page, wait, arg)
    start = page.evaluate("performance.now()")
    act()
    answer = armed(page)
    return float("nan") if answer is None else (answer[1] - start) / 1000  # nan: never drawn within 30 s


def browser_step_seconds(name: str, repeats: int = 3) -> dict[str, list[float]]:
    """In a browser at 1366x768 on `name` (a long recording): seconds from N to the next frame drawn, from a
    wheel step over the timeline to its new span shown, and from a click on the timeline to that frame drawn."""
    from _page_driver import (
        READOUT_DRAWN,
        SHOWN,
        Viewer,
        browser,
        frame_other_than,
        open_page,
        wait_until_idle,
    )

    out: dict[str, list[float]] = {"step (N)": [], "timeline zoom (wheel)": [], "timeline click": []}
    with tempfile.TemporaryDirectory() as tmp, browser(1366, 768) as context:
        viewer = Viewer("--dataset", name, "--annotations", str(Path(tmp) / "c.sqlite"))
        try:
            page = open_page(context, viewer.url, dpr=None)
            wait_until_idle(viewer.proc.pid)
            page.mouse.click(900, 400)  # on the canvas: the keys go to the page
            track = page.locator(".mantine-Slider-track").first.bounding_box()
            for k in range(repeats):
                out["step (N)"].append(timed_in_page(page, lambda: page.keyboard.press("n"), READOUT_DRAWN,
                                                     frame_other_than(page.evaluate(SHOWN))))
                page.mouse.move(track["x"] + track["width"] * (0.3 + 0.2 * k), track["y"] + track["height"] / 2)
                out["timeline zoom (wheel)"].append(timed_in_page(page, lambda: page.mouse.wheel(0, -120), SPAN_DRAWN,
                                                                  page.evaluate(SPAN)))
                time.sleep(0.3)  # past the page's wheel burst guard
            for k in range(repeats):
                x, y = track["x"] + track["width"] * (0.2 + 0.25 * k), track["y"] + track["height"] / 2
                out["timeline click"].append(timed_in_page(page, lambda x=x, y=y: page.mouse.click(x, y),
                                                           READOUT_DRAWN, frame_other_than(page.evaluate(SHOWN))))
        finally:
            viewer.stop()
    return out


def big_inputs(folder: Path) -> dict[str, Path]:
    """Two CSVs the viewer must stay responsive on: 3 frames of 2,000 people, 50,000 frames of 20."""
    from dante import SyntheticConfig, generate
    from dante.data.csv_format import write_csv

    files = {"3 frames of 2,000 people": (2000, 3), "50,000 frames of 20 people (1e6 rows)": (20, 50000)}
    out = {}
    for label, (people, frames) in files.items():
        path = folder / f"big-{people}x{frames}.csv"
        if not path.exists():
            write_csv(path, generate(SyntheticConfig(people=people, frames=frames, seed=1)).frames, ("head", "body"))
        out[label] = path
    return out


def names(text: str) -> list[str]:
    return [] if text == "none" else text.split(";")


def in_fresh_process(fn, *args):
    """fn(*args) in a Python of its own: a page's background threads (its warm-up) end with it instead of
    slowing the next measurement."""
    context = multiprocessing.get_context("spawn")
    here, there = context.Pipe(duplex=False)
    child = context.Process(target=_answer, args=(there, fn, args))
    child.start()
    there.close()
    try:
        return here.recv()
    finally:
        child.join()


def _answer(pipe, fn, args) -> None:
    pipe.send(fn(*args))
    pipe.close()
    os._exit(0)  # the page's threads may be inside torch: tearing the interpreter down under them aborts


def big(no_browser: bool) -> None:
    """First frame, steps and accepts on 3 x 2,000 people and 1e6 CSV rows, coloured by the suggestions and
    by DANTE, then (unless `no_browser`) launch to the first frame drawn."""
    folder = Path(tempfile.gettempdir()) / "dante-big-inputs"
    folder.mkdir(exist_ok=True)
    for label, path in big_inputs(folder).items():
        for layer in (None, "DANTE"):  # the data's own groups shown, or the model's (an unlabelled recording)
            measured = in_fresh_process(action_seconds, str(path), 3, layer)
            times = ", ".join(f"{what} {seconds:.2f} s" for what, seconds in measured.items())
            print(f"{label}, coloured by {layer or 'the suggestions'}, server side (slowest of 3 steps, "
                  f"groups drawn and accepts): {times}", flush=True)
        if not no_browser:
            print(f"launch to first drawn frame, {label}: {first_frame_seconds(str(path)):.1f} s")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--switch", default="salsa;synthetic:people=200,frames=61",
                   help="datasets whose frame switch is timed, ';'-separated (none: skip)")
    p.add_argument("--frames", type=int, default=60, help="frames switched through in each")
    p.add_argument("--warm", default="salsa", help="the dataset whose warm-up is timed (none: skip)")
    p.add_argument("--launch", default="cocktail;salsa", help="datasets timed from launch to the first frame drawn "
                                                              "in a browser, ';'-separated (none: skip)")
    p.add_argument("--big", action="store_true", help="first frame, a step and an accept on 3 x 2,000 people and on "
                                                      "1e6 CSV rows (50,000 frames)")
    p.add_argument("--scale", metavar="A;B", help="long recordings (e.g. synthetic:people=48,frames=50000): "
                                                  "load, first frame, a step and an accept, then launch to the "
                                                  "first frame drawn in a browser (a synthetic scene's first load "
                                                  "simulates it into the user's cache)")
    p.add_argument("--no-browser", action="store_true", help="with --big or --scale: the server-side times only")
    args = p.parse_args()
    print(f"machine: {machine()}, python {platform.python_version()}, viser {viser.__version__}")
    if args.big:  # launch to first frame on inputs of extreme size
        big(args.no_browser)
        return
    if args.scale:
        for name in names(args.scale):
            for attempt in ("first load", "again"):  # a synthetic scene is simulated once, then read back
                times = ", ".join(f"{what} {seconds:.2f} s" for what, seconds in action_seconds(name).items())
                print(f"{name} ({attempt}), server side (slowest of 3 steps, groups drawn and accepts): {times}",
                      flush=True)
            if not args.no_browser:
                print(f"launch to first drawn frame, {name}: {first_frame_seconds(name):.1f} s", flush=True)
                for what, seconds in browser_step_seconds(name).items():
                    print(f"in the browser at 1366x768, {name}, {what}: {', '.join(f'{t:.2f}' for t in seconds)} s "
                          f"(input to drawn)", flush=True)
        return
    for name in names(args.switch):
        median, p95, edges = switch_times(name, args.frames)
        print(f"frame switch {name}: median {median:.1f} ms, 95th percentile {p95:.1f} ms ({edges} edges)")
    for name in names(args.warm):
        for what, seconds in warm_up_seconds(name).items():
            print(f"every layer on every {name} frame, {what}: {seconds:.2f} s")
    for name in names(args.launch):
        print(f"launch to first drawn frame, {name}: {first_frame_seconds(name):.1f} s")


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the viewer's background threads may be inside torch: tearing the interpreter down under them aborts
