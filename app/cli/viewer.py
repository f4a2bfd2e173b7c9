"""`dante-viewer`: open a dataset, a recording or a live stream in the browser to inspect, relabel and
export conversational groups."""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import io
import os
import signal
import socket
import sys
import threading
import time

from annotators.human.sqlite_file import MODES
from app.cli.apart import check_apart
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    add_device_argument,
    add_source_arguments,
    agents_from,
    dataset_from,
    floor_from,
    run_command,
    use_device_of,
)
from dante.errors import InputError, UserError

LOOPBACK = "127.0.0.1"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dante-viewer", description=__doc__)
    what = p.add_mutually_exclusive_group()
    what.add_argument("--replay", metavar="FILE", help="a recording (.jsonl) to replay at its speed or frame by frame")
    what.add_argument("--live", metavar="SOURCE", help="synthetic[:people=18,fps=15,...] or kinect")
    add_dataset_argument(p, flag=True, default="cocktail")
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder of fold checkpoints (default: shipped models)")
    p.add_argument("--transition-model", metavar="DIR",
                   help="folder of transition checkpoints (dante train NAME --transition) the suggestion rules and "
                        "the automatic pause may use (default: the shipped ones for the data, else the demo's)")
    p.add_argument("--no-transition", action="store_true",
                   help="no transition model: the suggestion rules are carry, model and combiner")
    add_device_argument(p)
    add_annotations_argument(p, "annotation project (default: next to your data, or in the user data folder)")
    p.add_argument("--host", default=LOOPBACK,
                   help="interface to serve on (default: loopback only; 0.0.0.0: every interface, for a team)")
    p.add_argument("--allowed-origin", action="append", default=[], metavar="URL",
                   help="another origin the page may be opened from, e.g. a proxy's https://viewer.lab (repeatable)")
    p.add_argument("--port", type=port_number, default=8080, help="port (the next free one if busy)")
    p.add_argument("--user", help="the annotator: recorded with each action (default: the login name)")
    p.add_argument("--new-token", action="store_true",
                   help="a new launch token (by default a project's page keeps its token, so open tabs reconnect)")
    team = p.add_argument_group("a team on one project")
    team.add_argument("--mode", choices=MODES,
                      help="how a new project works: shared (everyone edits one label set; the default) or independent "
                           "(each annotator's labels are their own, for an agreement study)")
    team.add_argument("--annotators", metavar="NAME,NAME",
                      help="serve one page per annotator, each with its own address and token (ports from --port on)")
    team.add_argument("--assign", action="append", default=[], metavar="NAME=FIRST-LAST[,FIRST-LAST]",
                      help="frames (1-based, inclusive) an annotator is to review, saved in the project (repeatable)")
    team.add_argument("--adjudicate", action="store_true",
                      help="this page makes the consensus of an independent project: a layer per annotator, "
                           "their disagreements, and keys that adopt one's labels")
    add_source_arguments(p)
    return p


def parse_assignment(text: str, frames: int) -> tuple[str, list[tuple[int, int]]]:
    """'ann=1-600,900-1000' -> ('ann', [(0, 599), (899, 999)]) (0-based inclusive)."""
    name, sep, spans = text.partition("=")
    ranges = []
    for span in spans.split(",") if sep else []:
        first, dash, last = span.strip().partition("-")
        try:
            a, b = int(first), int(last if dash else first)
        except ValueError:
            a = b = 0
        if not 1 <= a <= b <= frames:
            raise InputError(f"--assign {text}: expected NAME=FIRST-LAST with 1 <= FIRST <= LAST <= {frames}, found "
                             f"{span.strip()!r}")
        ranges.append((a - 1, b - 1))
    if not name.strip() or not ranges:
        raise InputError(f"--assign {text}: expected NAME=FIRST-LAST[,FIRST-LAST...], e.g. ann=1-600")
    return name.strip(), ranges


def free_port(host: str, port: int, tries: int = 50) -> int:
    """`port` if it can be bound on `host`, else the next one that can. A port left in TIME_WAIT by the
    viewer that just stopped counts as free (the server binds with SO_REUSEADDR too): a restart keeps
    its address."""
    for candidate in range(port, port + tries):
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind((host, candidate))
                return candidate
            except OSError:
                continue
    raise UserError(f"no free port in {port}..{port + tries - 1} on {host}; pass another --port")


def check_model(layers, dataset, model_path) -> None:
    """Refuse, before anything is served, a model that cannot read this data (a two-angle model on
    head-only data, a model that needs velocities)."""
    from annotators.names import MODEL

    annotator = layers.get(MODEL)
    family = annotator.family if annotator is not None else None
    if family is None or not dataset.frames:
        return
    try:
        for model in family.models.values():
            model.check_frame(dataset.frames[0])
    except InputError as e:
        raise InputError(f"--model {model_path or '(the shipped models)'}: {e}") from None


def start(args) -> list[tuple]:
    """Load everything, bind the servers; returns (server, page, what) per page (one per annotator).
    Errors in the input raise before anything is served."""
    import viser

    from annotators.methods import page_layers
    from dante.live.agents import add_agents
    from dante.resources import user_data_dir

    agents = agents_from(args)
    robots = [a.id for a in agents]
    if args.live:
        from app.page.live_page import LiveApp
        from dante.live.sources import open_source

        source = open_source(args.live, agents, floor=floor_from(args, live=True),
                             camera_height=args.camera_height)
        layers = page_layers(None, args.model)
        server = bind(args, viser)
        page = LiveApp(server, source.start(), layers, source.bounds, user_data_dir() / "recordings",
                       title=f"dante-viewer · live {source.name}", robots=robots)
        return [(server, page, f"live {source.name}")]

    from app.page.viewer_page import ViewerApp

    name = args.replay or args.dataset
    dataset = dataset_from(args, name)
    if not dataset.frames:
        raise InputError(f"{name}: no frames to show")
    if agents:
        dataset.frames = [add_agents(f, agents) for f in dataset.frames]
    stores = open_stores(args, dataset, name)
    team = {}
    if args.adjudicate:  # an independent project's annotators, as layers (refused for a shared project)
        from annotators.human.team import annotator_layers

        team = annotator_layers(stores[0].path, dataset, args.retarget_annotations)
    layers = page_layers(dataset, args.model)
    check_model(layers, dataset, args.model)
    layers.update(team)
    transition = None
    if not args.no_transition:
        from annotators.transition_suggestions import TransitionSuggestions

        transition = TransitionSuggestions.for_dataset(dataset, args.transition_model)
        if transition is None and args.transition_model:
            raise InputError(f"--transition-model {args.transition_model}: no transition checkpoints there; train "
                             "them with `dante train NAME --transition --out DIR`")
    pages: list[tuple] = []
    for k, store in enumerate(stores):
        server = bind(args, viser, offset=k, keep=f"{store.path.resolve()}#{store.user}#{store.label_set}")
        who = f" · {store.user}" if len(stores) > 1 or args.adjudicate or store.mode != "shared" else ""
        viewer = ViewerApp(server, dataset, layers, store, title=f"dante-viewer · {dataset.name}{who}",
                           robots=robots, recorded_timing=bool(args.replay),
                           transition=transition.fresh() if transition else None)  # each annotator's own learning
        pages.append((server, viewer, f"{dataset.name} ({len(dataset)} frames)"))
    return pages


def open_stores(args, dataset, name) -> list:
    """One store per annotator of the page(s), the project made and the assignments saved."""
    from annotators.human.labels import ProjectLabels
    from annotators.human.sqlite_file import CONSENSUS, default_annotations_path

    path = args.annotations or default_annotations_path(dataset, name)
    users = [u.strip() for u in args.annotators.split(",") if u.strip()] if args.annotators else [args.user]
    if args.annotators and len(set(users)) != len(users):
        raise InputError(f"--annotators {args.annotators}: expected each name once")
    stores = []
    for user in users:
        store = ProjectLabels(path, dataset, user, retarget=args.retarget_annotations, mode=args.mode,
                                label_set=CONSENSUS if args.adjudicate else None)
        store.claim()  # made (with its mode) before the next one opens it; a place that cannot be written stops here
        stores.append(store)
    for text in args.assign:
        who, ranges = parse_assignment(text, len(dataset))
        stores[0].team.assign(who, ranges)
    return stores


def bind(args, viser, offset: int = 0, keep: str | None = None):
    """The viser server on --host and a free port from --port (+ `offset`), guarded by a launch token and
    an Origin check (app/page/guard.py); its address, token included, is `server.page_url`. `keep`: what the
    page serves (a project and an annotator), whose token a restart keeps."""
    from app.page.guard import LOOPBACK_NAMES, Guard, guarded_serve, kept_token, reachable_host

    if args.host not in (LOOPBACK, "localhost", "::1", *LOOPBACK_NAMES) and offset == 0:
        print(f"dante-viewer: warning: serving on {args.host}: anyone who can reach this machine and has the "
              "printed address can open the page and edit the annotations", file=sys.stderr)
    wanted = args.port + offset if args.port else 0
    port = free_port(args.host, wanted)
    if port != wanted:
        print(f"dante-viewer: port {args.port} is busy; using {port}", file=sys.stderr)
    token = kept_token(keep) if keep is not None and not args.new_token else None
    guard = Guard(args.host, port, token=token, allowed_origins=args.allowed_origin)
    with guarded_serve(guard), contextlib.redirect_stdout(io.StringIO()):  # viser's banner: an address without
        server = viser.ViserServer(host=args.host, port=port, verbose=False)  # the token, which answers 403
    guard.port = server.get_port()  # the one bound (viser moves on if the port was taken meanwhile)
    server.page_url = guard.url(reachable_host(args.host))
    server.dante_guard = guard  # the page's reports reach its app through it (ViewerApp.hear_page)
    return server


def serve(args) -> None:
    import torch

    torch.set_num_threads(1)  # small batches: one thread is fastest and leaves a core to the page
    use_device_of(args)
    pages = start(args)
    for stop in (signal.SIGTERM, signal.SIGHUP):  # a service manager or a closed terminal ends it as Ctrl-C does
        signal.signal(stop, end_quietly)
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: every thread's stack, for a bug report
    try:
        announce(pages)
        pages[0][0].sleep_forever()
    except KeyboardInterrupt:
        pass  # Ctrl-C is how the viewer is meant to end
    finally:
        threading.Thread(target=stop_anyway, daemon=True, name="stop watchdog").start()
        for server, page, _ in pages:
            page.stop()
            server.stop()
            if page.store is not None:
                page.store.release()
    print("dante-viewer: stopped; every action is saved", flush=True)
    sys.stderr.flush()
    os._exit(0)  # background threads may be inside torch: tearing the interpreter down under them aborts


def announce(pages) -> None:
    """Each page's address (its token in it) and where the labels are saved."""
    for server, page, what in pages:
        store = page.store
        whose = f"{store.user}'s page: " if store is not None and len(pages) > 1 else ""
        print(f"dante-viewer: {whose}{what} at {server.page_url}", flush=True)
    store = pages[0][1].store
    if store is not None:
        print(f"dante-viewer: labels are saved to {store.path} ({store.mode} project"
              f"{', the consensus' if store.label_set == 'consensus' else ''})", flush=True)


def end_quietly(_signum, _frame) -> None:
    raise KeyboardInterrupt


STOP_SECONDS = 4.0  # how long closing may take before the viewer ends without it


def stop_anyway() -> None:
    """End the process if closing has not within STOP_SECONDS (a request stuck in the server, a fit in
    torch): every acknowledged action is committed already, so nothing is lost."""
    time.sleep(STOP_SECONDS)
    print("dante-viewer: stopped (closing took too long, so it was cut short); every action is saved",
          flush=True)
    sys.stderr.flush()
    os._exit(0)


def port_number(text: str) -> int:
    """--port: a TCP port, 0 (any free one) to 65535 (argparse says so in one line otherwise)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number from 0 (any free one) to 65535, found {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    def work():
        check_apart(args, writes=("annotations",))  # the project is written: never over the data or model
        serve(args)

    return run_command("dante-viewer", work)


if __name__ == "__main__":
    sys.exit(main())
