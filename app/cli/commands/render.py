"""`dante render`: the viewer's top-down picture of frames as a PNG or an MP4."""

from __future__ import annotations

from pathlib import Path

from annotators.names import MODEL
from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_annotations_argument,
    add_dataset_argument,
    add_device_argument,
    dataset_from,
    open_labels,
)
from dante.errors import InputError

VIDEO_FPS = 5.0  # watchable: Cocktail Party's frames are 5 s apart, live recordings 1/15 s


def video_rate(text: str) -> float | None:
    """--fps: frames per second, or None for the recorded speed ('recorded')."""
    if text == "recorded":
        return None
    try:
        fps = float(text)
    except ValueError:
        fps = 0.0
    if not 0 < fps <= 120:
        raise InputError(f"--fps: expected frames per second (0 to 120) or 'recorded', found {text!r}")
    return fps


@command("render", "draw the viewer's top-down picture of frames to a PNG (one frame or a grid) or an MP4")
def _render(p):
    from annotators.methods import layer_titles
    from app.logic.workspace import LABELS, SUGGESTED

    add_dataset_argument(p, flag=True)
    p.add_argument("--frames", required=True, help="frame numbers as the page shows them: N, A:B or N,M,...")
    layers = [SUGGESTED, LABELS] + layer_titles()
    p.add_argument("--layer", default=MODEL, help=f"the layer to draw (default {MODEL}; one of {', '.join(layers)}; "
                                                   "a layer the data lacks is refused)")
    p.add_argument("--compare", help="comma-separated layers (as --layer) drawn side by side, e.g. Labels,GCFF,DANTE")
    p.add_argument("--out", required=True,
                   help="FILE.png (a frame, or a grid of frames), FILE.mp4 (H.264) or FILE.webm (VP9)")
    p.add_argument("--fps", default=str(VIDEO_FPS),
                   help=f"video frames per second, or 'recorded' for the recorded speed (default {VIDEO_FPS})")
    add_annotations_argument(p, "annotation project whose labels are the reference (default: the viewer's)")
    p.add_argument("--model", help="DANTE checkpoint (.pt) or folder (default: the shipped models)")
    p.add_argument("--size", default="720x560", help="pixels of one panel, WIDTHxHEIGHT")
    p.add_argument("--no-ids", action="store_true", help="leave out the person ids")
    p.add_argument("--no-legend", action="store_true", help="leave out the legend")
    add_device_argument(p)
    add_json_argument(p)

    def run(args):  # --out was checked before torch was imported (main)
        out = Path(args.out)
        if out.suffix.lower() not in (".png", ".mp4", ".webm"):
            raise InputError(f"--out: expected a .png, .mp4 or .webm file, found {out.name!r}")
        from annotators.human.sqlite_file import default_annotations_path
        from annotators.methods import page_layers
        from app.logic.render import Renderer, Style, frame_range
        from app.logic.workspace import Workspace
        from dante.data.fileio import atomic_write_bytes

        ds = dataset_from(args)
        fps = video_rate(args.fps)
        try:
            width, height = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            raise InputError(f"--size: expected WIDTHxHEIGHT in pixels, found {args.size!r}") from None
        store = open_labels(args, ds, default_annotations_path(ds, args.dataset))
        ws = Workspace(ds, page_layers(ds, args.model), store)
        layers = [v.strip() for v in args.compare.split(",")] if args.compare else [args.layer]
        unknown = [name for name in layers if name not in ws.layer_names()]
        if unknown:
            raise InputError(f"unknown layer {', '.join(unknown)}; expected one of {', '.join(ws.layer_names())}")
        indices = frame_range(args.frames, len(ds))
        renderer = Renderer(ws, Style(panel=(width, height), ids=not args.no_ids, legend=not args.no_legend))
        if out.suffix.lower() in (".mp4", ".webm"):
            out.parent.mkdir(parents=True, exist_ok=True)
            out, fps = renderer.video(out, indices, layers, fps)
        else:
            fps = None
            ok, png = renderer.cv2.imencode(".png", renderer.grid(indices, layers))
            atomic_write_bytes(out, png.tobytes())
        rate = f" at {fps:g} frames/s" if fps else ""
        emit(args, {"out": str(out), "frames": len(indices), "layers": layers, "fps": fps},
             f"{len(indices)} frame(s) of {', '.join(layers)} drawn to {out}{rate}")
    p.set_defaults(func=run)
