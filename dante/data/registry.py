"""Registered public datasets: manifests in datasets/, downloads with pooch, a local data folder.

Where the files are looked for, in order:
1. ``$DANTE_DATA_DIR/<folder>/`` (``folder`` from the manifest, or the dataset name), for offline use;
2. the user cache, ``$DANTE_CACHE_DIR`` or the platform cache folder ``dante-viewer``;
3. downloaded from the manifest's pinned URL into the cache.
Every file is checked against the manifest's sha256 wherever it comes from.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from dante.data.fileio import sha256_file
from dante.errors import DatasetUnavailableError, InputError
from dante.resources import manifest_dir

DATA_DIR_ENV = "DANTE_DATA_DIR"
CACHE_DIR_ENV = "DANTE_CACHE_DIR"


class HashMismatchError(DatasetUnavailableError):
    """A dataset file's sha256 differs from the manifest's."""


def registered() -> list[str]:
    """Names of the registered datasets."""
    return sorted(p.stem for p in manifest_dir().glob("*.json"))


def manifest(name: str) -> dict:
    """The manifest of a registered dataset; InputError listing the names when there is none."""
    if name not in registered():
        raise InputError(f"no registered dataset {name!r}; registered: {', '.join(registered())}")
    return json.loads((manifest_dir() / f"{name}.json").read_text("utf-8"))


def cache_dir() -> Path:
    if os.environ.get(CACHE_DIR_ENV):
        return Path(os.environ[CACHE_DIR_ENV]).expanduser()
    import pooch

    return Path(pooch.os_cache("dante-viewer"))


def _check(path: Path, expected: str) -> None:
    found = sha256_file(path)
    if found != expected:
        raise HashMismatchError(
            f"{path} has sha256 {found}, but the manifest expects {expected}: it is damaged or another "
            f"version of the file. Delete it (it is downloaded again) or replace it with the published file.")


def _complete(folder: Path, files: dict[str, str]) -> bool:
    """True when every file is in `folder` with the right hash (HashMismatchError when one differs)."""
    if not all((folder / f).is_file() for f in files):
        return False
    for f, h in files.items():
        _check(folder / f, h)
    return True


def _candidates(m: dict) -> list[Path]:
    folders = []
    if os.environ.get(DATA_DIR_ENV):
        root = Path(os.environ[DATA_DIR_ENV]).expanduser()
        folders += [root / m.get("folder", m["name"]), root / m["name"]]
    return folders + [cache_dir() / m["name"]]


def fetch(name: str, *, progress: bool = True, m: dict | None = None) -> Path:
    """The folder holding the verified files of `name`, downloading them into the cache if needed."""
    m = m or manifest(name)
    for folder in _candidates(m):
        if _complete(folder, m["files"]):
            return folder
    import pooch
    import requests

    target = cache_dir() / m["name"]
    for fname, sha in m["files"].items():
        url = m["base_url"] + fname
        try:
            pooch.retrieve(url, known_hash=f"sha256:{sha}", fname=fname, path=target, progressbar=progress)
        except requests.RequestException as e:
            raise DatasetUnavailableError(
                f"could not download {m.get('title', name)} ({url}): {e.__class__.__name__}. Without network "
                f"access, put {', '.join(m['files'])} in {target}, or set {DATA_DIR_ENV} to a folder that "
                f"holds them in {m.get('folder', name)}/.") from None
        except ValueError as e:  # pooch's hash check
            raise HashMismatchError(f"the download of {url} does not match the manifest: {e}") from None
    return target
