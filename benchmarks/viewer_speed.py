"""How fast the viewer switches frames, and how long until the first frame is drawn in a browser.

    python benchmarks/viewer_speed.py            # SALSA needs DANTE_DATA_DIR (or a download)

Server side: milliseconds for ViewerApp.show(i) (people, arrows, edges, ids and scores updated and
queued for the browser) with every layer's annotations already cached, over consecutive frames: SALSA
(18 people, 153 edges at the lowest edge threshold) and a synthetic crowd of 200. Browser side: seconds
from starting `dante-viewer` to the first screenshot showing people, in headless Debian chromium.
"""

from __future__ import annotations

import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import viser  # noqa: E402

from annotators.corrections import CorrectionStore  # noqa: E402
from app.app import ViewerApp  # noqa: E402
from app.scene import ALONE, PALETTE  # noqa: E402
from app.viewer import build_layers  # noqa: E402
from dante import load_dataset  # noqa: E402
from dante.provenance import machine  # noqa: E402


def switch_times(name: str, frames: int = 60) -> tuple[float, float, int]:
    dataset = load_dataset(name)
    with tempfile.TemporaryDirectory() as tmp:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            store = CorrectionStore(Path(tmp) / "c.json", dataset)
            app = ViewerApp(server, dataset, build_layers(dataset, None), store)
            app.gui_min_affinity.value = 0.0  # every pair drawn as an edge
            count = min(frames, len(dataset))
            for layer in app.layers:
                for f in dataset.frames[:count + 1]:
                    app.annotation(layer, f)
            times = []
            for i in range(1, count):
                start = time.perf_counter()
                app.show(i)
                times.append((time.perf_counter() - start) * 1000)
            drawn = app.edges(app.frame, app.annotation(app.gui_edges.value, app.frame))
            return float(np.median(times)), float(np.percentile(times, 95)), len(drawn)
        finally:
            server.stop()


def first_frame_seconds(name: str) -> float:
    from browser_support import Viewer, browser, coloured_pixels

    with tempfile.TemporaryDirectory() as tmp, browser() as context:
        start = time.perf_counter()
        viewer = Viewer("--dataset", name, "--annotations", str(Path(tmp) / "c.json"))
        try:
            page = context.new_page()
            page.goto(viewer.url + "/?fixedDpr=1")
            while coloured_pixels(page.screenshot(), PALETTE.tolist() + [ALONE]) < 500:
                if time.perf_counter() - start > 120:
                    raise TimeoutError("no people drawn after 120 s")
                time.sleep(0.1)
            return time.perf_counter() - start
        finally:
            viewer.stop()


def main() -> None:
    print(f"machine: {machine()}, python {platform.python_version()}, viser {viser.__version__}")
    for name in ("salsa", "synthetic:people=200,frames=61"):
        median, p95, edges = switch_times(name)
        print(f"frame switch {name}: median {median:.1f} ms, 95th percentile {p95:.1f} ms ({edges} edges)")
    for name in ("cocktail", "salsa"):
        print(f"launch to first drawn frame, {name}: {first_frame_seconds(name):.1f} s")


if __name__ == "__main__":
    main()
