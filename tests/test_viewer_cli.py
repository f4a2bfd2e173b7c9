"""`dante-viewer` start-up: loopback by default, a warning for any other host, the next port when busy,
one clear line when a live camera cannot start."""

from __future__ import annotations

import importlib.util
import re
import socket
import subprocess
import urllib.request
from pathlib import Path

import pytest

from browser_support import running, wait_for
from conftest import needs_data, script
from helpers import found, viser_socket

pytestmark = pytest.mark.slow  # starts the viewer in a subprocess

def test_busy_port_is_reported_and_the_next_free_one_used(tmp_path):
    """A port held by someone else is named; the viewer serves on the next one and says which."""
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    busy = holder.getsockname()[1]
    try:
        with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.sqlite"),
                     "--port", str(busy)) as viewer:
            assert f"port {busy} is busy; using" in viewer.output
            port = int(found(r":(\d+)/", viewer.url))
            assert port != busy and viewer.url.startswith("http://127.0.0.1:")
            assert urllib.request.urlopen(viewer.url, timeout=10).status == 200
    finally:
        holder.close()


def test_another_host_only_when_asked_and_with_a_warning(tmp_path):
    """--host other than 127.0.0.1 serves there and warns that others can reach the page."""
    with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.sqlite"),
                 "--host", "127.0.0.2") as viewer:
        assert viewer.url.startswith("http://127.0.0.2:")
        assert "warning: serving on 127.0.0.2" in viewer.output


@pytest.mark.parametrize("stop", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_close_the_project_cleanly(tmp_path, stop):
    """Ended by a signal, the viewer closes its project as on Ctrl-C: it says so, and SQLite's journal is
    folded into the file (no -wal left)."""
    import signal

    project = tmp_path / "a.sqlite"
    with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(project)) as viewer:
        assert (tmp_path / "a.sqlite-wal").exists()
        viewer.proc.send_signal(getattr(signal, stop))
        code = viewer.proc.wait(20)
        wait_for(lambda: "every action is saved" in viewer.output)  # the reader thread has the last lines
        assert code == 0, viewer.output
        assert "stopped; every action is saved" in viewer.output
    assert project.exists() and not (tmp_path / "a.sqlite-wal").exists()


def test_every_interface_prints_a_reachable_address_and_localhost_does_not_warn(tmp_path):
    """--host 0.0.0.0 prints an address a browser elsewhere can open (not 0.0.0.0) whose origin may open
    the websocket; --host localhost is loopback: no warning, and one address, the one with the token."""
    from urllib.parse import urlsplit


    with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.sqlite"),
                 "--host", "0.0.0.0") as viewer:
        parts = urlsplit(viewer.url)
        assert parts.hostname != "0.0.0.0" and "warning: serving on 0.0.0.0" in viewer.output
        token = viewer.url.split("token=")[1]
        with viser_socket(f"ws://127.0.0.1:{parts.port}/?token={token}", f"http://{parts.netloc}") as ws:
            assert ws.response is not None and ws.response.status_code == 101
    with running("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "b.sqlite"),
                 "--host", "localhost") as viewer:
        assert "warning" not in viewer.output
        addresses = re.findall(r"https?://\S+", viewer.output)
        assert len(addresses) == 1 and "token=" in addresses[0]  # viser's banner (no token) is not printed


def test_a_restart_keeps_the_address_and_the_token(tmp_path):
    """Stopped and started again on the same project, the viewer serves the same port (in TIME_WAIT after a
    page was open) with the same token, so open tabs reconnect; the token file is the user's only;
    --new-token changes it."""
    import os
    import stat

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    args = ("--dataset", "synthetic:people=4,frames=3", "--annotations", str(tmp_path / "a.sqlite"),
            "--port", str(port))
    with running(*args) as first:
        urllib.request.urlopen(first.url, timeout=10).read()  # a connection: the port goes to TIME_WAIT
        url = first.url
    with running(*args) as second:
        assert second.url == url and "busy" not in second.output
    tokens = list((Path(os.environ["DANTE_USER_DIR"]) / "tokens").glob("*.token"))
    assert tokens and all(stat.S_IMODE(t.stat().st_mode) == 0o600 for t in tokens)
    with running(*args, "--new-token") as third:
        assert third.url != url


def viewer_fails(*args: str) -> str:
    out = subprocess.run([script("dante-viewer"), *args], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    return out.stderr


def test_live_kinect_without_the_sdk_says_what_to_install():
    """`--live kinect` without pykinect-azure stops with one line naming the extra to install."""
    if importlib.util.find_spec("pykinect_azure") is not None:
        pytest.skip("pykinect-azure is installed here")
    assert "pip install 'dante-viewer[kinect]'" in viewer_fails("--live", "kinect", "--camera-height", "1.2")


def test_live_kinect_asks_for_the_camera_height():
    """The floor of a live camera needs its height; the viewer asks for it."""
    assert "give --camera-height" in viewer_fails("--live", "kinect", "--floor", "imu")


def test_a_transition_folder_without_checkpoints_is_refused_before_serving(tmp_path):
    """`--transition-model DIR` naming a folder with no transition checkpoints ends with one line."""
    (tmp_path / "empty").mkdir()
    assert "no transition checkpoints there" in viewer_fails("--dataset", "synthetic:people=6,frames=4",
                                                             "--transition-model", str(tmp_path / "empty"))


@needs_data
def test_a_model_that_cannot_read_the_data_is_refused_before_serving():
    """A two-angle SALSA model on Cocktail Party (head only) ends with one line, and nothing is served."""
    from dante.resources import checkpoint_dir

    out = subprocess.run([script("dante-viewer"), "--dataset", "cocktail", "--model", str(checkpoint_dir() / "salsa"),
                          "--port", "0"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "uses 2 angle(s) per person" in out.stderr
    assert "Traceback" not in out.stderr and "http://" not in out.stdout


STUCK_CLOSE = """
import sys, threading
sys.path.insert(0, {repo!r}); sys.path.insert(0, {repo!r} + "/tests")
from annotators.human.labels import ProjectLabels
from app.cli import viewer
from helpers import scene
data = scene(4, 3)
store = ProjectLabels({path!r}, data)
store.set(data.frames[0], tuple((p,) for p in data.frames[0].ids))
threading.Thread(target=store.lock.acquire, daemon=True).start()  # a thread that never lets the store go
threading.Event().wait(0.2)
store.release(wait=0.2)  # gives up on the held store instead of waiting for ever
viewer.STOP_SECONDS = 0.5
threading.Thread(target=viewer.stop_anyway, daemon=True).start()
threading.Event().wait()  # closing hangs for ever: the watchdog ends the process
"""


def test_a_close_that_hangs_still_ends_the_viewer_with_every_action_saved(tmp_path):
    """Where closing hangs (a thread holds the project), the viewer ends by itself after STOP_SECONDS and
    every acknowledged action is in the project."""
    import sys

    from annotators.human.labels import ProjectLabels

    from helpers import scene

    repo = str(Path(__file__).resolve().parents[1])
    done = subprocess.run([sys.executable, "-c", STUCK_CLOSE.format(repo=repo, path=str(tmp_path / "a.sqlite"))],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "cut short); every action is saved" in done.stdout, done.stderr[-2000:]
    assert ProjectLabels(tmp_path / "a.sqlite", scene(4, 3)).actions == 1
