"""`dante fetch` and `dante info`: a registered dataset downloaded, and any dataset summarised."""

from __future__ import annotations

from app.cli.commands.registry import add_json_argument, command, emit
from app.cli.options import (
    add_dataset_argument,
    dataset_from,
)
from dante.data import registry


@command("fetch", "download a registered dataset into the user cache and check its sha256")
def _fetch(p):
    p.add_argument("name", choices=registry.registered(), help="the dataset to download")
    add_json_argument(p)

    def run(args):
        folder = registry.fetch(args.name)
        m = registry.manifest(args.name)
        emit(args, {"name": args.name, "folder": str(folder), "files": m["files"]},
             f"{m['title']}: {', '.join(m['files'])} verified in {folder}")
    p.set_defaults(func=run)


@command("info", "summarise a dataset: frames, labels, people, angles")
def _info(p):
    add_dataset_argument(p)
    add_json_argument(p)

    def run(args):
        s = dataset_from(args).summary()
        sizes = ", ".join(f"{k}: {v}" for k, v in s["group_sizes"].items())
        text = (f"{s['name']}: {s['frames']} frames ({s['labelled_frames']} labelled), "
                f"{s['min_people']}-{s['max_people']} people per frame, {s['distinct_people']} in all\n"
                f"angles: {', '.join(s['angles'])}; units: {s['units']}\n"
                f"group sizes (count): {sizes or 'no labels'}\nsource: {s['source']}")
        emit(args, s, text)
    p.set_defaults(func=run)
