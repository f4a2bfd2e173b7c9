"""What `dante` and `dante-viewer` share: the dataset and live-source options, and how a command ends.

Importing this module loads no torch and no viser, so `--help` and the data commands start at once.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from collections.abc import Callable

from dante.data.kinect_body import FloorFrame
from dante.data.loading import describe_sources, load_dataset
from dante.errors import DataWarning, InputError, UserError
from dante.live.agents import Agent, load_agents


def add_dataset_argument(p: argparse.ArgumentParser, flag: bool = False, default: str | None = None) -> None:
    """NAME (or --dataset NAME), and how to read the user's own files."""
    if flag:
        extra = {"default": default} if default else {"required": True}
        p.add_argument("--dataset", metavar="NAME", help=describe_sources(), **extra)
    else:  # NAME, or --dataset NAME as the other commands take it
        p.add_argument("name", metavar="NAME", nargs="?", help=describe_sources())
        p.add_argument("--dataset", metavar="NAME", help="the same as NAME")
    p.add_argument("--skip-bad-lines", action="store_true", help="skip malformed lines with one warning")
    p.add_argument("--units", default="m", choices=["m", "cm", "mm", "px"],
                   help="length unit of the user's files (px: image coordinates, with --px-per-m)")
    p.add_argument("--px-per-m", type=float, metavar="F", help="pixels per metre of the floor, for --units px")
    p.add_argument("--angle-units", default="rad", choices=["rad", "deg"], help="angle unit of the user's files")
    p.add_argument("--no-checks", action="store_true",
                   help="load data that looks like other units or out of time order as it is (with a warning)")


def dataset_from(args, name: str | None = None):
    """The dataset the arguments name, read as they say (a Kinect JSON with the floor they give)."""
    name = name or getattr(args, "dataset", None) or getattr(args, "name", None)
    if not name:
        raise InputError("expected a dataset: NAME or --dataset NAME (cocktail, salsa, synthetic, a folder, a file)")
    return load_dataset(name, skip_bad_lines=args.skip_bad_lines,
                        units=args.units, angle_units=args.angle_units, checks=not args.no_checks,
                        px_per_m=args.px_per_m,
                        floor=floor_from(args) if hasattr(args, "camera_height") else None,
                        up=camera_up(args) if hasattr(args, "camera_tilt") else None)


def add_annotations_argument(p: argparse.ArgumentParser, help: str, required: bool = False) -> None:
    """--annotations FILE (an annotation project, or an old JSON corrections file to import),
    --label-set and --retarget-annotations."""
    p.add_argument("--annotations", required=required, metavar="PROJECT", help=help)
    p.add_argument("--label-set", metavar="NAME",
                   help="which labels of the project: shared (the default), an annotator's name, or consensus")
    p.add_argument("--retarget-annotations", action="store_true",
                   help="use a project made for other data (another digest) with this data")


def open_labels(args, ds, default=None, user: str | None = None, readonly: bool = True):
    """The label set the arguments name: --annotations (it must exist), else the `default` project where
    it exists, else none (the dataset's own labels). An independent project has no shared labels, so a
    reader names the set it wants. A report's reads open the file read-only (`readonly`)."""
    from pathlib import Path

    from annotators.human.labels import ProjectLabels
    from annotators.human.sqlite_file import INDEPENDENT, label_sets, project_path

    path = args.annotations or (default if default is not None and Path(default).exists() else None)
    if path is None:
        return ProjectLabels(None, ds)
    project, imported = project_path(path)
    if not project.exists() and imported is None:
        raise InputError(f"{path}: no such annotation project")
    store = ProjectLabels(path, ds, user=user, retarget=args.retarget_annotations, label_set=args.label_set,
                          readonly=readonly)
    if store.mode == INDEPENDENT and args.label_set is None and user is None:
        names = sorted(label_sets(store.path)) if store.path.exists() else []
        raise InputError(f"{store.path} is an independent project: each annotator's labels are their own; pass "
                         f"--label-set NAME (one of {', '.join(names) or 'none yet'})")
    return store


def add_source_arguments(p: argparse.ArgumentParser) -> None:
    """Agents with a known pose and the Kinect's floor plane."""
    p.add_argument("--robot", action="append", default=[], metavar="X,Y,DEG[,ID]",
                   help="a social agent with a known pose, added to every frame (repeatable)")
    p.add_argument("--agents", help='JSON list of agents: [{"id", "x", "y", "theta_degrees"}]')
    p.add_argument("--camera-height", type=float,
                   help="Kinect: metres from the floor to the camera (offline JSON without it: fitted to the feet)")
    p.add_argument("--camera-tilt", type=float,
                   help="Kinect: degrees the camera looks down (offline JSON without it: the floor plane is fitted "
                        "to the feet; live: 0)")
    p.add_argument("--floor", choices=["config", "imu"], default="config",
                   help="Kinect live: the floor from --camera-height/--camera-tilt, or 'up' from the IMU's "
                        "gravity at start (the camera at rest) with --camera-height")


def agents_from(args) -> list[Agent]:
    agents = [Agent.parse(text, f"robot{k + 1}" if len(args.robot) > 1 else "robot")
              for k, text in enumerate(args.robot)]
    return agents + (load_agents(args.agents) if args.agents else [])


def floor_from(args, live: bool = False) -> FloorFrame | None:
    """The floor from --camera-height and --camera-tilt (live: a tilt of 0 when none is given); None
    where it is to be fitted to the feet (offline JSON lacking either) or live with --floor imu."""
    if args.camera_height is None or getattr(args, "floor", "config") == "imu":
        return None
    if args.camera_tilt is None and not live:
        return None
    return FloorFrame.from_tilt(args.camera_height, args.camera_tilt or 0.0)


def camera_up(args) -> tuple[float, float, float] | None:
    """'Up' in camera coordinates for a camera pitched down by --camera-tilt degrees; None without a tilt
    (the floor plane is then fitted to the feet, tilt and all)."""
    if args.camera_tilt is None:
        return None
    return tuple(FloorFrame.from_tilt(1.0, args.camera_tilt).rotation[2])


def add_device_argument(p: argparse.ArgumentParser) -> None:
    """--device: where the networks train and run (dante/learn/device.py)."""
    p.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda", "mps"],
                   help="where the networks train and run: auto (a GPU where torch sees one, else the CPU), "
                        "cpu, cuda or mps; checkpoints load on any of them")


def use_device_of(args: argparse.Namespace) -> None:
    """Set the device a command asked for (--device) before it builds or loads a network."""
    if getattr(args, "device", None) is not None:
        from dante.learn.device import use_device

        use_device(args.device)


def check_output(path: str | None, flag: str = "--out") -> None:
    """Refuse, before any work, an output path that cannot be written: a folder, a path under a file,
    a folder without write permission."""
    from pathlib import Path

    from annotators.human.sqlite_file import filesystem_type
    from dante.data.fileio import is_stream

    if path is None:
        return
    target = Path(path).expanduser()
    if is_stream(target):
        return  # a pipe or a device (/dev/stdout): written into as it is
    try:
        target.resolve()
    except (RuntimeError, OSError):
        raise InputError(f"{flag} {path}: is a loop of symbolic links; expected a file to write") from None
    if target.exists() and not target.is_file() and not target.is_dir():
        raise InputError(f"{flag} {path}: is neither a file nor a pipe (a socket or a block device); expected a file "
                         "to write")
    kind = filesystem_type(target.parent.resolve() if target.parent.exists() else target.parent)
    if kind in ("proc", "sysfs", "devtmpfs", "cgroup", "cgroup2", "debugfs", "securityfs"):
        raise InputError(f"{flag} {path}: is in the system's {kind} file system, where no file can be written; "
                         "expected a path on a disk")
    if target.is_dir():
        raise InputError(f"{flag} {path}: is a folder; expected a file to write (e.g. {target / 'out.txt'})")
    folder = target.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if folder.is_file():
        raise InputError(f"{flag} {path}: {folder} is a file, not a folder; expected a path in a folder")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{flag} {path}: {folder} is not writable; expected a place you may write to")


def run_command(prog: str, work: Callable[[], int | None]) -> int:
    """Run a command: warnings as one line each, a UserError as one line and exit 2, Ctrl-C as exit 130;
    anything else is a bug: its traceback, and a line that says so (exit 1)."""
    warnings.simplefilter("always", DataWarning)
    warnings.showwarning = lambda message, *a, **k: print(f"{prog}: warning: {message}", file=sys.stderr)
    try:
        return work() or 0
    except UserError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`dante info NAME | head`): not an error
        sys.stdout = open(os.devnull, "w")  # so that the flush at exit does not fail again
        return 0
    except Exception:
        traceback.print_exc(file=sys.stderr)
        print(f"{prog}: internal error: this is a bug in dante-viewer; please report it with the lines above",
              file=sys.stderr)
        return 1
