"""Where the folders that ship beside the code are: dataset manifests and trained checkpoints.

In a checkout (or an editable install) they are ``datasets/`` and ``models/`` at the top of the
repository; a wheel carries them inside this package as ``manifests/`` and ``checkpoints/``.
"""

from __future__ import annotations

import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _find(installed: str, checkout: str, marker: str) -> Path:
    for folder in (_HERE / installed, _HERE.parent / checkout):
        if (folder / marker).exists():
            return folder
    raise FileNotFoundError(f"neither {_HERE / installed} nor {_HERE.parent / checkout} holds {marker}; "
                            "reinstall dante-viewer")


def manifest_dir() -> Path:
    """The folder of dataset manifests (``<name>.json``)."""
    return _find("manifests", "datasets", "cocktail.json")


def checkpoint_dir() -> Path:
    """The folder of shipped checkpoints (one sub-folder per model family)."""
    return _find("checkpoints", "models", "README.md")


DEMO_FAMILY = "cocktail"  # the paper's live demo used the model trained on all Cocktail Party frames


def shipped_models(dataset: str | None = None, no_context: bool = False, fallback: bool = True) -> Path:
    """The folder of shipped checkpoints trained on `dataset` (DANTE-NoContext with `no_context`);
    with `fallback`, the demo models (Cocktail Party) when there are none for it or no dataset is named."""
    folder = checkpoint_dir() / f"{dataset or DEMO_FAMILY}{'-nocontext' if no_context else ''}"
    if (folder / "all.pt").exists() or not fallback:
        return folder
    return checkpoint_dir() / f"{DEMO_FAMILY}{'-nocontext' if no_context else ''}"


def shipped_transition(dataset: str | None = None) -> Path:
    """The folder of shipped transition checkpoints trained on `dataset` (the demo's where there are none)."""
    folder = checkpoint_dir() / f"{dataset or DEMO_FAMILY}-transition"
    return folder if (folder / "all.pt").exists() else checkpoint_dir() / f"{DEMO_FAMILY}-transition"


USER_DIR_ENV = "DANTE_USER_DIR"


def user_data_dir() -> Path:
    """Where per-dataset annotations go by default: $DANTE_USER_DIR or the platform's user data folder."""
    if os.environ.get(USER_DIR_ENV):
        return Path(os.environ[USER_DIR_ENV]).expanduser()
    import platformdirs

    return Path(platformdirs.user_data_dir("dante-viewer"))


def keyed_user_file(folder: str, key: str, suffix: str) -> Path:
    """The file in the user data folder's `folder` that belongs to `key` (a project and an annotator, say),
    named by the key's digest."""
    import hashlib

    return user_data_dir() / folder / (hashlib.sha256(key.encode()).hexdigest()[:24] + suffix)
