"""End-to-end rate of the live loop: source -> affinities -> groups (causal temporal variant) -> scene,
with 18 people.

    python benchmarks/live_rate.py [--people 18] [--seconds 10] [--model models/salsa/all.pt]

Runs the live page (a viser server; one tab drawing into the server's shared scene stands in for a
browser) on the synthetic stream: as fast as the simulator can produce frames (it runs in a process of
its own), and paced at 15 and 30 Hz as a camera would; prints the frames drawn per second and the time
per stage.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import viser
from _server_tab import ServerAsClient

from annotators.dante_model import DanteAnnotator
from annotators.methods import page_layers
from app.page.live_page import LiveApp, LiveTab
from dante import SceneSimulator, SyntheticConfig
from dante.live.sources import SyntheticLive
from dante.provenance import machine


def run(people: int, seconds: float, fps: float | None, model_path: str | None) -> float:
    """Frames drawn per second with the source paced at `fps` (None: as fast as it goes)."""
    config = SyntheticConfig(people=people, fps=fps or 30.0, change_rate=0.03, seed=1)
    side = np.sqrt(people / config.density)
    source = SyntheticLive(config, realtime=fps is not None)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    with tempfile.TemporaryDirectory() as tmp:
        page = LiveApp(server, source.start(), page_layers(None, model_path), (np.zeros(2), np.full(2, side)),
                       Path(tmp))
        page.tabs[0] = LiveTab(page, ServerAsClient.of(server))  # draws as a browser tab would, into the shared scene
        try:
            time.sleep(1.0)  # warm-up
            start, drawn = time.perf_counter(), page.frames_drawn
            time.sleep(seconds)
            return (page.frames_drawn - drawn) / (time.perf_counter() - start)
        finally:
            page.stop()
            server.stop()


def stages(people: int, model_path: str | None, frames: int = 50) -> dict:
    from dante.learn.temporal import CausalSmoother

    dante = page_layers(None, model_path)["DANTE"]
    assert isinstance(dante, DanteAnnotator)
    model = dante.fallback
    sim = SceneSimulator(SyntheticConfig(people=people, seed=2))
    batch = [sim.step() for _ in range(frames)]
    s = model.sequence_selection
    smoother = CausalSmoother(s.temporal, s.method, s.threshold)
    t0 = time.perf_counter()
    mats = [model.affinity_matrix(f) for f in batch]
    t1 = time.perf_counter()
    for f, A in zip(batch, mats):
        smoother.groups(f, A)
    t2 = time.perf_counter()
    return {"affinities ms": (t1 - t0) / frames * 1000,
            f"groups ({s.temporal.label} temporal, causal) ms": (t2 - t1) / frames * 1000}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--people", type=int, default=18)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--model", help="checkpoint (default: the shipped Cocktail Party all.pt, as live mode uses)")
    args = p.parse_args()
    torch.set_num_threads(1)  # as the viewer runs
    print(f"machine: {machine()}, viser {viser.__version__}; {args.people} people (+ none added)")
    print(f"model: {args.model or 'the shipped default (models/cocktail/all.pt)'}")
    print("per frame:", ", ".join(f"{k} {v:.1f}" for k, v in stages(args.people, args.model).items()))
    print(f"as fast as the source goes: {run(args.people, args.seconds, None, args.model):.1f} frames/s drawn")
    for fps in (15, 30):
        print(f"source paced at {fps} Hz:      {run(args.people, args.seconds, fps, args.model):.1f} frames/s drawn")


if __name__ == "__main__":
    main()
