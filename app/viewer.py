"""`dante-viewer`: open a dataset in the browser to inspect, relabel and export conversational groups."""

from __future__ import annotations

import argparse
import socket
import sys
import warnings

from annotators.corrections import CorrectionStore, default_annotations_path
from annotators.dante_model import dante_annotator
from annotators.ground_truth import GroundTruth
from annotators.proximity import Proximity
from dante.errors import DataWarning
from dante.loading import describe_sources, load_dataset

LOOPBACK = "127.0.0.1"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dante-viewer", description=__doc__)
    p.add_argument("--dataset", default="cocktail", metavar="NAME", help=describe_sources())
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder of fold checkpoints (default: shipped models)")
    p.add_argument("--annotations", help="corrections file (default: next to your data, or in the user data folder)")
    p.add_argument("--host", default=LOOPBACK, help="interface to serve on (default: loopback only)")
    p.add_argument("--port", type=int, default=8080, help="port (the next free one if busy)")
    p.add_argument("--user", help="name recorded with each correction (default: the login name)")
    p.add_argument("--units", default="m", choices=["m", "cm", "mm"], help="length unit of your own files")
    p.add_argument("--skip-bad-lines", action="store_true", help="skip malformed lines with one warning")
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


def build_layers(dataset, model_path):
    layers = {}
    try:
        layers["DANTE"] = dante_annotator(dataset, model_path)
    except FileNotFoundError as e:
        if model_path:
            raise
        warnings.warn(f"no DANTE layer: {e}", DataWarning)
    if dataset.labelled_frames:
        layers["Ground truth"] = GroundTruth()
    layers["Proximity"] = Proximity()
    return layers


def start(args) -> tuple:
    """Load everything, bind the server; returns (server, app). Errors in the input raise before serving."""
    import viser

    from .app import ViewerApp

    dataset = load_dataset(args.dataset, skip_bad_lines=args.skip_bad_lines, units=args.units)
    if not dataset.frames:
        raise ValueError(f"{args.dataset}: no frames to show")
    store = CorrectionStore(args.annotations or default_annotations_path(dataset, args.dataset), dataset, args.user)
    layers = build_layers(dataset, args.model)
    if args.host != LOOPBACK:
        print(f"dante-viewer: warning: serving on {args.host}: anyone who can reach this machine can open the "
              "page and edit the annotations", file=sys.stderr)
    port = free_port(args.host, args.port)
    if port != args.port:
        print(f"dante-viewer: port {args.port} is busy; using {port}", file=sys.stderr)
    server = viser.ViserServer(host=args.host, port=port, verbose=False)
    app = ViewerApp(server, dataset, layers, store, title=f"dante-viewer · {dataset.name}")
    return server, app


def main(argv: list[str] | None = None) -> int:
    from app.cli import EXPECTED_ERRORS

    args = build_parser().parse_args(argv)
    warnings.simplefilter("always", DataWarning)
    warnings.showwarning = lambda message, *a, **k: print(f"dante-viewer: warning: {message}", file=sys.stderr)
    try:
        server, app = start(args)
    except EXPECTED_ERRORS as e:
        print(f"dante-viewer: error: {e.args[0] if isinstance(e, KeyError) and e.args else e}", file=sys.stderr)
        return 2
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"dante-viewer: {app.dataset.name} ({len(app.dataset)} frames) at http://{host}:{server.get_port()}", flush=True)
    print(f"dante-viewer: corrections are saved to {app.store.path}", flush=True)
    try:
        server.sleep_forever()
    except KeyboardInterrupt:
        pass
    finally:
        app.playing = False
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
