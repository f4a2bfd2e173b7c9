"""`dante record`: a live stream, or Kinect offline JSON, recorded to a replayable file."""

from __future__ import annotations

from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_source_arguments,
    agents_from,
    camera_up,
    check_output,
    floor_from,
)
from dante.errors import InputError


@command("record", "record a live stream (or convert Kinect offline_processor JSON) to a replayable .jsonl file")
def _record(p):
    p.add_argument("--source", required=True,
                   help="synthetic[:people=18,fps=15,...], kinect, or an offline_processor .json file")
    p.add_argument("--out", required=True, help="the recording (.jsonl)")
    p.add_argument("--seconds", type=float, help="stop after this long (live sources)")
    p.add_argument("--frames", type=int, help="stop after this many frames")
    p.add_argument("--fast", action="store_true", help="synthetic: simulate as fast as possible, not in real time")
    add_source_arguments(p)
    add_json_argument(p)

    def run(args):
        check_output(args.out)
        from dante.data.kinect_body import load_offline_json
        from dante.data.recording import Recorder
        from dante.live.agents import add_agents

        agents = agents_from(args)
        if args.source.endswith(".json"):
            if args.floor == "imu":
                raise InputError(f"{args.source}: offline_processor JSON holds no IMU data; give --camera-height "
                                 "and --camera-tilt (--floor config)")
            ds = load_offline_json(args.source, floor_from(args), camera_up(args))
            with Recorder(args.out, ds.angle_names, source=args.source) as recorder:
                for f in ds.frames[: args.frames]:
                    recorder.write(add_agents(f, agents))
        else:
            recorder = record_live(args, agents)
        emit(args, {"out": args.out, "frames": recorder.frames},
             f"{recorder.frames} frames recorded to {args.out}; replay: dante-viewer --replay {args.out}")
    p.set_defaults(func=run)


def record_live(args, agents):
    """Every frame of a live source into a recording, until --seconds or --frames."""
    import queue
    import time

    from dante.data.recording import Recorder
    from dante.live.sources import open_source

    if args.seconds is None and args.frames is None:
        raise InputError("a live source needs --seconds or --frames to know when to stop")
    source = open_source(args.source, agents, realtime=not args.fast, floor=floor_from(args, live=True),
                         camera_height=args.camera_height)
    frames = source.subscribe()
    start = time.perf_counter()
    with Recorder(args.out, source.angle_names, source=args.source) as recorder:
        source.start()
        try:
            while args.frames is None or recorder.frames < args.frames:
                if args.seconds is not None and time.perf_counter() - start >= args.seconds:
                    break
                try:
                    recorder.write(frames.get(timeout=0.05))
                except queue.Empty:
                    if source.finished.is_set():
                        break
        finally:
            source.stop()
    if source.error is not None:
        raise source.error
    return recorder
