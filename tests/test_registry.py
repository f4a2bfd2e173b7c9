"""The dataset registry: local data folder, user cache, pooch downloads, hash checks, offline errors."""

from __future__ import annotations

import functools
import hashlib
import http.server
import shutil
import threading

import pytest

from dante import DatasetUnavailableError
from dante.data import registry
from dante.errors import InputError

from conftest import data_dir, needs_data


@pytest.fixture
def http_folder(tmp_path):
    """A local HTTP server over a folder; yields (folder, base_url)."""
    folder = tmp_path / "served"
    folder.mkdir()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(folder))
    handler.log_message = lambda *a: None  # type: ignore[attr-defined]  # quiet
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield folder, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()


def tiny_manifest(base_url: str, files: dict[str, bytes]) -> dict:
    return {"name": "tiny", "title": "Tiny", "base_url": base_url,
            "files": {n: hashlib.sha256(b).hexdigest() for n, b in files.items()}}


def test_manifests_pin_an_immutable_commit():
    """Both registered datasets point at one commit of the public DANTE repository and pin sha256."""
    for name in ("cocktail", "salsa"):
        m = registry.manifest(name)
        assert "/2571aefde15bedbede09a92911bc8f4a29281c99/" in m["base_url"]
        assert set(m["files"]) == {"features.txt", "group_names.txt"}
        assert all(len(h) == 64 for h in m["files"].values())
        assert m["citation"] and m["licence"] and m["units"] == "m"


@needs_data
def test_data_dir_is_used_and_verified():
    """$DANTE_DATA_DIR/<folder> is found without any download."""
    folder = data_dir()
    assert folder is not None
    assert registry.fetch("cocktail") == folder / "cocktail_party"
    assert registry.fetch("salsa", progress=False) == folder / "salsa"


@needs_data
def test_damaged_file_in_data_dir_is_refused(tmp_path, monkeypatch):
    """A file whose sha256 differs from the manifest is reported with both hashes."""
    copy = tmp_path / "cocktail_party"
    folder = data_dir()
    assert folder is not None
    shutil.copytree(folder / "cocktail_party", copy)
    with open(copy / "group_names.txt", "a") as f:
        f.write("\n")
    monkeypatch.setenv("DANTE_DATA_DIR", str(tmp_path))
    with pytest.raises(registry.HashMismatchError, match="group_names.txt has sha256"):
        registry.fetch("cocktail")


def test_download_goes_to_the_cache_and_is_reused(http_folder, monkeypatch):
    """pooch downloads into $DANTE_CACHE_DIR/<name>; a second fetch needs no server."""
    folder, url = http_folder
    files = {"features.txt": b"1 A 0 0 0\n", "group_names.txt": b"1 < A >\n"}
    for n, b in files.items():
        (folder / n).write_bytes(b)
    monkeypatch.delenv("DANTE_DATA_DIR", raising=False)
    m = tiny_manifest(url, files)
    target = registry.fetch("tiny", m=m, progress=False)
    assert target == registry.cache_dir() / "tiny"
    assert (target / "features.txt").read_bytes() == files["features.txt"]
    m["base_url"] = "http://127.0.0.1:9/"
    assert registry.fetch("tiny", m=m, progress=False) == target


def test_download_with_wrong_hash_is_refused(http_folder, monkeypatch):
    """A download that does not match the manifest's sha256 raises HashMismatchError."""
    folder, url = http_folder
    (folder / "features.txt").write_bytes(b"tampered\n")
    monkeypatch.delenv("DANTE_DATA_DIR", raising=False)
    m = tiny_manifest(url, {"features.txt": b"original\n"})
    with pytest.raises(registry.HashMismatchError, match="does not match"):
        registry.fetch("tiny", m=m, progress=False)


def test_offline_error_says_where_to_put_the_files(monkeypatch):
    """Offline and not cached: DatasetUnavailableError naming the cache folder and DANTE_DATA_DIR."""
    monkeypatch.delenv("DANTE_DATA_DIR", raising=False)
    m = registry.manifest("cocktail")
    m["base_url"] = "http://127.0.0.1:9/"
    with pytest.raises(DatasetUnavailableError) as info:
        registry.fetch("cocktail", m=m, progress=False)
    message = str(info.value)
    assert str(registry.cache_dir() / "cocktail") in message
    assert "DANTE_DATA_DIR" in message and "features.txt, group_names.txt" in message


def test_unknown_name_lists_the_registered_ones():
    """Asking for an unregistered dataset names those that exist."""
    with pytest.raises(InputError, match="registered: cocktail, salsa"):
        registry.manifest("nope")
