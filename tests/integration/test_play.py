"""``pathtrack play`` and the standalone pages: served, rendered by Chromium, shut down cleanly.

The screenshot test needs Chromium (Debian: ``apt-get install -y chromium``)
and is skipped, saying so, without it (``.ci/run`` installs it).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import http.server
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from PIL import Image

from pathtrack import runs
from pathtrack._cli_play import (
    RunFileError,
    export_runs_html,
    load_run,
    main,
    plan_experiment,
)
from pathtrack.experiment import load_experiment
from pathtrack.sim import Rollout
from pathtrack.viewer import Viewer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # No name resolves (no network), but the page comes from 127.0.0.1: exclude it
    # (``MAP * ~NOTFOUND`` alone also fails IP literals: ERR_NAME_NOT_RESOLVED).
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1", "--window-size=1024,768",
    "--virtual-time-budget=8000",
]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """The paper's nominal case with clipped computed torque (often at its limits), saved."""
    experiment = load_experiment("paper")
    dynamics, plan = plan_experiment(experiment)
    spec = next(s for s in runs.paper_runs(controllers=(runs.ControllerKind.CONVENTIONAL,))
                if s.case == "nominal")
    result = runs.run(spec, dynamics, plan, metadata={
        "experiment": experiment.name, "experiment_file": str(experiment.source)})
    path = tmp_path_factory.mktemp("runs") / "nominal_conventional.npz"
    result.rollout.save(path)
    return path, result, dynamics, plan


# ------------------------------------------------------------------ helpers
def _play_command() -> list[str]:
    """The ``pathtrack play`` command line."""
    return [sys.executable, "-m", "pathtrack.cli", "play"]


@contextlib.contextmanager
def _http_server(folder: Path) -> Iterator[str]:
    """Serve ``folder`` on 127.0.0.1 (what ``python -m http.server`` does), in a thread."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Quiet, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def _screenshot(url: str, out: Path, profile: Path) -> np.ndarray:
    """Render ``url`` in headless Chromium; return the RGB pixels, shape (768, 1024, 3)."""
    for attempt in range(2):  # a headless Chromium very rarely hangs: one retry
        command = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile / str(attempt)}",
                   f"--screenshot={out}", url]
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            continue
        if out.is_file():
            return np.asarray(Image.open(out).convert("RGB"), dtype=int)
    pytest.fail(f"chromium made no screenshot of {url} in two attempts of 60 s")


def _robot_pixels(pixels: np.ndarray) -> int:
    """Pixels of planar2's colours: orange forearm, blue upper arm, or the limit red."""
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    orange = (r > 170) & (g > 80) & (g < 175) & (b < 90) & (r - g > 50)
    blue = (b > 150) & (b - r > 80) & (b - g > 40)
    red = (r > 150) & (g < 80) & (b < 80)
    return int((orange | blue | red).sum())


def _port_open(port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(0.5)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def _closes(port: int, timeout: float = 10.0) -> bool:
    """Whether ``port`` stops accepting within ``timeout`` s (polled: the kernel closes a
    dead process's sockets as it reaps it, not at once)."""
    end = time.monotonic() + timeout
    while _port_open(port):
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/status")
    return not (status.is_file() and re.search(r"State:\s+Z", status.read_text()))


async def _websocket_commands(url: str, seconds: float) -> list[dict]:
    """Connect to a meshcat server as a browser does; return the commands it sends."""
    from tornado.websocket import websocket_connect  # meshcat's own web server library

    connection = await websocket_connect(url)
    commands = []
    end = time.perf_counter() + seconds
    try:
        while (left := end - time.perf_counter()) > 0:
            try:
                message = await asyncio.wait_for(connection.read_message(), timeout=left)
            except asyncio.TimeoutError:
                break
            if message is None:
                break
            commands.append(umsgpack.unpackb(message))
    finally:
        connection.close()
    return commands


def _read_line(proc: subprocess.Popen, timeout: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    if not ready:
        proc.kill()
        pytest.fail(f"no output from `pathtrack play` in {timeout} s")
    return proc.stdout.readline()


# -------------------------------------------------------------------- tests
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y "
                    "chromium; .ci/run installs it), so the page cannot be rendered")
def test_standalone_page_shows_the_robot(tmp_path, paper_run):
    run_path, result, dynamics, plan = paper_run
    site = tmp_path / "site"
    # Played once, the page ends (well within Chromium's 8 s) on the run's last frame.
    page = export_runs_html([result], dynamics, plan, site, loop=False)[0]
    assert page.name == "nominal_conventional_kp10000.html"
    # The same scene with the robots hidden: what the page shows without a robot.
    with Viewer(dynamics.robot, open=False) as viewer:
        viewer.animate(result.rollout, coords=dynamics.coords, nominal=plan)
        for layer in ("robot", "limit", "nominal"):
            viewer.vis[f"pathtrack/{layer}"].set_property("visible", False)
        viewer.export_html(site / "empty.html")
    with _http_server(site) as base:
        with urllib.request.urlopen(f"{base}/{page.name}", timeout=10) as response:
            assert response.status == 200
        shown = _screenshot(f"{base}/{page.name}", tmp_path / "run.png", tmp_path / "p1")
        empty = _screenshot(f"{base}/empty.html", tmp_path / "empty.png", tmp_path / "p2")
    assert shown.shape == (768, 1024, 3)
    # The arm is on screen in the page, and none of its colours without the robot.
    assert _robot_pixels(shown) > 1500, _robot_pixels(shown)
    assert _robot_pixels(empty) < 50, _robot_pixels(empty)
    changed = np.abs(shown - empty).sum(axis=-1) > 60
    assert changed.sum() > 3000
    # ... in the middle of the picture, where the camera frames the motion.
    rows, cols = np.nonzero(changed)
    assert 150 < rows.mean() < 620 and 200 < cols.mean() < 820
    # The page is the scene of this run: the desired circle's green is there too, and
    # the dark trace of the tool, which leaves the circle under clipped computed torque.
    green = (shown[..., 1] > shown[..., 0] + 40) & (shown[..., 1] > shown[..., 2] + 20)
    assert green.sum() > 300
    dark = (empty[40:].max(axis=-1) < 90).sum()  # below meshcat's black menu bar
    assert dark > 250, dark


def test_play_serves_the_viewer_and_ends_cleanly(paper_run):
    run_path = paper_run[0]
    command = [*_play_command(), str(run_path), "--no-browser", "--loop", "--speed", "0.5",
               "--duration-limit", "3"]
    start = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = _read_line(proc, timeout=60)
        match = re.search(r"at (http://127\.0\.0\.1:(\d+)/static/) \(zmq tcp://127\.0\.0\.1:"
                          r"(\d+), server pid (\d+)\)", line)
        assert match, line
        url, web_port, zmq_port, pid = match[1], int(match[2]), int(match[3]), int(match[4])
        with urllib.request.urlopen(url, timeout=10) as response:
            page = response.read().decode()
        assert "<title>MeshCat</title>" in page and "new MeshCat.Viewer" in page
        assert _alive(pid) and _port_open(web_port) and _port_open(zmq_port)
        # What a browser gets: the scene, then the frames as they are played.
        received = asyncio.run(_websocket_commands(f"ws://127.0.0.1:{web_port}/", seconds=1.5))
        camera = [c for c in received if c["type"] == "set_property"
                  and c["path"] == "/Cameras/default/rotated/<object>"]
        assert {c["property"] for c in camera} >= {"position", "fov"}
        moves = [c for c in received if c["type"] == "set_transform"
                 and c["path"] == "/meshcat/pathtrack/robot/visuals/link2_0"]
        assert len(moves) >= 15  # 30 frames per second, less the scene's own transform
        trace = [c for c in received if c["type"] == "set_object"
                 and c["path"].startswith("/meshcat/pathtrack/playback/trace/")]
        assert len(trace) >= 10
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:  # a failed check: stop it as Ctrl-C would, server and all
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, err
    assert "played nominal_conventional.npz" in out
    assert 3.0 < elapsed < 30.0  # --loop went on until --duration-limit
    assert not _alive(pid)
    assert _closes(web_port) and _closes(zmq_port)


@contextlib.contextmanager
def _playing(*args: str) -> Iterator[tuple[subprocess.Popen, int, int]]:
    """``pathtrack play ARGS`` running: the process, its web port and its server's pid
    (from the first line it prints); killed on the way out if still running."""
    proc = subprocess.Popen([*_play_command(), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        match = re.search(r"127\.0\.0\.1:(\d+)/static/.*server pid (\d+)",
                          _read_line(proc, timeout=60))
        assert match
        yield proc, int(match[1]), int(match[2])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _stop(proc: subprocess.Popen, signum: int, web_port: int, pid: int) -> None:
    """Signal ``play``; it must exit 130 with "stopped", leaving no server, no port."""
    proc.send_signal(signum)  # Ctrl-C, or what a service manager or `kill` sends
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "stopped" in out
    assert not _alive(pid) and _closes(web_port)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_stopping_play_stops_its_server(paper_run, signum):
    with _playing(str(paper_run[0]), "--no-browser", "--loop") as (proc, web_port, pid):
        time.sleep(0.5)  # playing, in a loop without end
        assert proc.poll() is None and _alive(pid)
        _stop(proc, signum, web_port, pid)


def test_play_writes_a_standalone_page(tmp_path, paper_run, capsys):
    out = tmp_path / "page.html"
    assert main([str(paper_run[0]), "--html", str(out), "--speed", "0.5"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    html = out.read_text(encoding="utf-8")
    assert "new MeshCat.Viewer" in html and out.stat().st_size > 0.8e6


def test_run_file_errors_say_what_is_wrong_and_how_to_fix_it(tmp_path, paper_run, capsys):
    with pytest.raises(RunFileError, match=r"not found; save runs with `pathtrack demo"):
        load_run(tmp_path / "missing.npz")
    with pytest.raises(RunFileError, match=r"is a folder; pass one of its run files"):
        load_run(tmp_path)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(RunFileError, match=r"not a pathtrack rollout.*--save-runs"):
        load_run(other)
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    with pytest.raises(RunFileError, match=r"not a pathtrack rollout"):
        load_run(text)
    rollout = Rollout.load(paper_run[0])
    bare = tmp_path / "bare.npz"
    Rollout(**{k: getattr(rollout, k) for k in ("t", "q", "v", "tau_cmd", "tau", "saturated",
                                                 "status", "progress")},
            metadata={"robot": "planar2"}).save(bare)
    with pytest.raises(RunFileError, match=r"names no experiment.*experiment_file"):
        load_run(bare)
    moved = tmp_path / "moved.npz"
    Rollout(**{k: getattr(rollout, k) for k in ("t", "q", "v", "tau_cmd", "tau", "saturated",
                                                 "status", "progress")},
            metadata={"experiment_file": str(tmp_path / "gone.toml")}).save(moved)
    with pytest.raises(RunFileError, match=r"its experiment cannot be loaded"):
        load_run(moved)
    # Through the command: exit status 2 and the message, no traceback.
    assert main([str(bare), "--no-browser"]) == 2
    assert "pathtrack: error:" in capsys.readouterr().err
    saved = load_run(paper_run[0])
    assert saved.experiment.name == "paper" and saved.rollout.nq == 2


def test_play_keeps_serving_after_the_end_until_signalled(paper_run):
    """Without --once the page stays live after the clip (a URL that was dead when a
    user opened it), until Ctrl-C; then nothing is left behind."""
    with _playing(str(paper_run[0]), "--no-browser", "--speed", "4") as (proc, web_port, pid):
        lines = [_read_line(proc, timeout=30) for _ in range(2)]
        assert "played" in lines[-1] and "until Ctrl-C" in lines[-1], lines
        time.sleep(1.0)  # 0.88 s of rollout at speed 4 ended long ago
        assert proc.poll() is None and _alive(pid) and _port_open(web_port)
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/static/", timeout=10) as r:
            assert r.status == 200
        _stop(proc, signal.SIGINT, web_port, pid)


def test_play_once_exits_at_the_end(paper_run):
    command = [*_play_command(), str(paper_run[0]), "--no-browser", "--speed", "4", "--once"]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=90)
    assert proc.returncode == 0, proc.stderr
    assert "played nominal_conventional.npz" in proc.stdout
