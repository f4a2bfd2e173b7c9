"""Shared fixtures: the real public datasets from $DANTE_DATA_DIR (or ../shared/datasets)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

from _page_driver import script  # noqa: F401  # the tests import it from here

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "datasets"


def data_dir() -> Path | None:
    folder = Path(os.environ.get("DANTE_DATA_DIR", SHARED))
    return folder if (folder / "cocktail_party" / "features.txt").is_file() else None


@pytest.fixture(autouse=True)
def _isolated_user_folders(tmp_path_factory, monkeypatch):
    """Every test gets its own empty cache and user data folder; the real data folder stays readable."""
    monkeypatch.setenv("DANTE_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    monkeypatch.setenv("DANTE_USER_DIR", str(tmp_path_factory.mktemp("user")))
    if data_dir():
        monkeypatch.setenv("DANTE_DATA_DIR", str(data_dir()))


needs_data = pytest.mark.skipif(data_dir() is None, reason="public datasets not found; set DANTE_DATA_DIR")


def _real(name):
    from dante import load_dataset

    if data_dir() is None:
        pytest.skip("public datasets not found; set DANTE_DATA_DIR")
    os.environ.setdefault("DANTE_DATA_DIR", str(data_dir()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_dataset(name)


@pytest.fixture(scope="session")
def cocktail():
    return _real("cocktail")


@pytest.fixture(scope="session")
def salsa():
    return _real("salsa")
