"""`dante-viewer`: open a dataset, a recording or a live stream in the browser to inspect, relabel and
export conversational groups."""

from __future__ import annotations

import argparse
import math
import socket
import sys
import warnings

import numpy as np

from annotators.baselines import baseline_annotators
from annotators.corrections import CorrectionStore, default_annotations_path, user_data_dir
from annotators.dante_model import dante_annotator
from annotators.ground_truth import GroundTruth
from annotators.proximity import Proximity
from dante.agents import Agent, add_agents, load_agents
from dante.errors import DataWarning
from dante.kinect import FloorFrame
from dante.loading import describe_sources, load_dataset
from dante.synthetic import SyntheticConfig

LOOPBACK = "127.0.0.1"


def add_source_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared with `dante record`: agents and the Kinect's floor plane."""
    p.add_argument("--robot", action="append", default=[], metavar="X,Y,DEG[,ID]",
                   help="a social agent with a known pose, added to every frame (repeatable)")
    p.add_argument("--agents", help='JSON list of agents: [{"id", "x", "y", "theta_degrees"}]')
    p.add_argument("--camera-height", type=float,
                   help="Kinect: metres from the floor to the camera (offline JSON without it: fitted to the feet)")
    p.add_argument("--camera-tilt", type=float, default=0.0, help="Kinect: degrees the camera looks down")
    p.add_argument("--floor", choices=["config", "imu"], default="config",
                   help="Kinect live: the floor from --camera-height/--camera-tilt, or 'up' from the IMU's "
                        "gravity at start (the camera at rest) with --camera-height")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dante-viewer", description=__doc__)
    what = p.add_mutually_exclusive_group()
    what.add_argument("--dataset", default="cocktail", metavar="NAME", help=describe_sources())
    what.add_argument("--replay", metavar="FILE", help="a recording (.jsonl) to replay at its speed or frame by frame")
    what.add_argument("--live", metavar="SOURCE", help="synthetic[:people=18,fps=15,...] or kinect")
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder of fold checkpoints (default: shipped models)")
    p.add_argument("--annotations", help="corrections file (default: next to your data, or in the user data folder)")
    p.add_argument("--host", default=LOOPBACK, help="interface to serve on (default: loopback only)")
    p.add_argument("--port", type=int, default=8080, help="port (the next free one if busy)")
    p.add_argument("--user", help="name recorded with each correction (default: the login name)")
    p.add_argument("--units", default="m", choices=["m", "cm", "mm"], help="length unit of your own files")
    p.add_argument("--skip-bad-lines", action="store_true", help="skip malformed lines with one warning")
    add_source_arguments(p)
    return p


def free_port(host: str, port: int, tries: int = 50) -> int:
    """`port` if it can be bound on `host`, else the next one that can."""
    for candidate in range(port, port + tries):
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, candidate))
                return candidate
            except OSError:
                continue
    raise OSError(f"no free port in {port}..{port + tries - 1} on {host}")


def agents_from(args) -> list[Agent]:
    agents = [Agent.parse(text, f"robot{k + 1}" if len(args.robot) > 1 else "robot")
              for k, text in enumerate(args.robot)]
    return agents + (load_agents(args.agents) if args.agents else [])


def floor_from(args) -> FloorFrame | None:
    """The floor from --camera-height and --camera-tilt; None without a height (fit it to the feet)."""
    if args.camera_height is None:
        return None
    return FloorFrame.from_tilt(args.camera_height, args.camera_tilt)


def camera_up(args) -> tuple[float, float, float]:
    """'Up' in camera coordinates for a camera pitched down by --camera-tilt degrees."""
    return tuple(FloorFrame.from_tilt(1.0, args.camera_tilt).rotation[2])


def kinect_source(args, agents):
    """The live Azure Kinect, connected (so a missing SDK or device fails before anything is served)."""
    from dante.sources import KinectLive

    if args.camera_height is None:
        raise ValueError("--live kinect: give --camera-height (metres from the floor up to the camera)")
    floor = floor_from(args) if args.floor == "config" else None  # None: 'up' from the IMU
    source = KinectLive(floor, agents, height=args.camera_height)
    source.connect()
    return source


def build_layers(dataset, model_path):
    """DANTE, ground truth (where the data has labels; a live stream may carry them), the baselines."""
    layers = {}
    try:
        layers["DANTE"] = dante_annotator(dataset, model_path)
    except FileNotFoundError as e:
        if model_path:
            raise
        warnings.warn(f"no DANTE layer: {e}", DataWarning)
    if dataset is None or dataset.labelled_frames:
        layers["Ground truth"] = GroundTruth()
    layers.update(baseline_annotators(dataset))
    layers["Proximity"] = Proximity()
    return layers


def live_source(args, agents):
    from dante.sources import SyntheticLive

    spec = args.live
    if spec == "kinect":
        source = kinect_source(args, agents)
        bounds = (np.array([-3.0, 0.5]), np.array([3.0, 6.0]))
        return source, bounds
    if spec.startswith("synthetic"):
        config = SyntheticConfig.parse(spec)
        if ":" not in spec or "fps=" not in spec:
            config.fps = 15.0
        if ":" not in spec or "people=" not in spec:
            config.people = 18
        config.change_rate = max(config.change_rate, 0.03)
        side = math.sqrt(max(config.people, 1) / config.density)
        return SyntheticLive(config, agents), (np.zeros(2), np.full(2, side))
    raise ValueError(f"--live: expected synthetic[:key=value,...] or kinect, found {spec!r}")


def start(args) -> tuple:
    """Load everything, bind the server; returns (server, page). Errors in the input raise before serving."""
    import viser

    agents = agents_from(args)
    robots = [a.id for a in agents]
    if args.live:
        from .live import LiveApp

        source, bounds = live_source(args, agents)
        layers = build_layers(None, args.model)
        server = bind(args, viser)
        page = LiveApp(server, source.start(), layers, bounds, user_data_dir() / "recordings",
                       title=f"dante-viewer · live {source.name}", robots=robots)
        return server, page, f"live {source.name}"

    from .app import ViewerApp

    name = args.replay or args.dataset
    dataset = load_dataset(name, skip_bad_lines=args.skip_bad_lines, units=args.units, floor=floor_from(args),
                           up=camera_up(args))
    if not dataset.frames:
        raise ValueError(f"{name}: no frames to show")
    if agents:
        dataset.frames = [add_agents(f, agents) for f in dataset.frames]
    store = CorrectionStore(args.annotations or default_annotations_path(dataset, name), dataset, args.user)
    layers = build_layers(dataset, args.model)
    server = bind(args, viser)
    page = ViewerApp(server, dataset, layers, store, title=f"dante-viewer · {dataset.name}", robots=robots,
                     recorded_timing=bool(args.replay))
    return server, page, f"{dataset.name} ({len(dataset)} frames)"


def bind(args, viser):
    if args.host != LOOPBACK:
        print(f"dante-viewer: warning: serving on {args.host}: anyone who can reach this machine can open the "
              "page and edit the annotations", file=sys.stderr)
    port = free_port(args.host, args.port)
    if port != args.port:
        print(f"dante-viewer: port {args.port} is busy; using {port}", file=sys.stderr)
    return viser.ViserServer(host=args.host, port=port, verbose=False)


def main(argv: list[str] | None = None) -> int:
    from app.cli import EXPECTED_ERRORS

    args = build_parser().parse_args(argv)
    import torch

    torch.set_num_threads(1)  # small batches: one thread is fastest and leaves a core to the page
    warnings.simplefilter("always", DataWarning)
    warnings.showwarning = lambda message, *a, **k: print(f"dante-viewer: warning: {message}", file=sys.stderr)
    try:
        server, page, what = start(args)
    except EXPECTED_ERRORS as e:
        print(f"dante-viewer: error: {e.args[0] if isinstance(e, KeyError) and e.args else e}", file=sys.stderr)
        return 2
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"dante-viewer: {what} at http://{host}:{server.get_port()}", flush=True)
    store = getattr(page, "store", None)
    if store is not None:
        print(f"dante-viewer: corrections are saved to {store.path}", flush=True)
    try:
        server.sleep_forever()
    except KeyboardInterrupt:
        pass
    finally:
        page.stop()
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
