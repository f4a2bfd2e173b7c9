"""Where the folders that ship beside the code are: dataset manifests and trained checkpoints.

In a checkout (or an editable install) they are ``datasets/`` and ``models/`` at the top of the
repository; a wheel carries them inside this package as ``manifests/`` and ``checkpoints/``.
"""

from __future__ import annotations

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
