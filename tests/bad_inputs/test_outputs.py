"""Bad inputs and hostile names at the outputs: files stay inside their folder, are
written whole, and every failure is one clear line (issue 12's catalogue, first part)."""

from __future__ import annotations

import json
import multiprocessing
import os
from pathlib import Path

import pytest

from pathtrack._files import inside, safe_name, write_text
from pathtrack.cli import main
from pathtrack.exceptions import ConfigError
from tests._experiments import PAPER_TOML

FAST = PAPER_TOML.replace("grid_points = 1000", "grid_points = 150")


def _experiment(tmp_path: Path, case: str) -> Path:
    text = FAST + f'\n[run]\ncase = {json.dumps(case)}\nt_max = 0.2\n'
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", ["../../escape", "/tmp/absolute_escape", "..", "a/b\\\\c",
                                  ".hidden", "", "x" * 10 + "/../../y"])
def test_hostile_case_names_never_write_outside_the_output_folder(tmp_path, case, capsys):
    experiment = _experiment(tmp_path, case)
    out = tmp_path / "deep" / "out"
    before = {p for p in tmp_path.rglob("*")} | set(Path("/tmp").glob("absolute_escape*"))
    assert main(["track", str(experiment), "--save-runs", str(out), "--quiet"]) == 0
    written = {p for p in tmp_path.rglob("*")} - before
    assert written and all(out in p.parents or p == out or out.parent == p for p in written)
    assert not list(Path("/tmp").glob("absolute_escape*"))
    assert all(p.parent == out for p in out.iterdir())
    assert all(not p.name.startswith(".") for p in out.iterdir())  # no temporary left


def test_safe_names_and_the_folder_check():
    assert safe_name("../../escape") == "escape"
    assert safe_name("/etc/passwd") == "etc_passwd"
    assert safe_name("..") == "run" and safe_name("") == "run"
    assert safe_name("friction_proposed_kp1e+04") == "friction_proposed_kp1e+04"
    with pytest.raises(ConfigError, match=r"would leave the folder"):
        inside("/tmp/out", "../x.npz")


def test_outputs_onto_a_folder_or_into_a_missing_or_read_only_one_are_clear_errors(
        tmp_path, capsys):
    experiment = tmp_path / "paper.toml"
    experiment.write_text(FAST)
    (tmp_path / "taken").mkdir()
    assert main(["plan", str(experiment), "--json", str(tmp_path / "taken")]) == 2
    err = capsys.readouterr().err
    assert "it is a folder" in err and "Traceback" not in err
    assert not [p for p in tmp_path.rglob("*.tmp")]
    assert main(["plan", str(experiment), "--save", str(tmp_path / "nowhere" / "p")]) == 2
    assert "does not exist" in capsys.readouterr().err
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        assert main(["plan", str(experiment), "--json", str(locked / "p.json")]) == 2
        assert "cannot write" in capsys.readouterr().err
    assert main(["plan", str(experiment), "--save", str(tmp_path / "myplan")]) == 0
    assert f"wrote {tmp_path / 'myplan.npz'}" in capsys.readouterr().out  # the real name
    assert (tmp_path / "myplan.npz").is_file()


def _writer(args: tuple[str, int]) -> None:
    path, k = args
    for i in range(50):
        write_text(path, json.dumps({"writer": k, "i": i, "pad": "x" * 20000}))


def test_concurrent_writers_of_one_output_leave_one_whole_file(tmp_path):
    target = str(tmp_path / "out.json")
    with multiprocessing.get_context("spawn").Pool(3) as pool:
        pool.map(_writer, [(target, k) for k in range(3)])
    data = json.loads(Path(target).read_text())
    assert data["i"] == 49 and len(data["pad"]) == 20000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]  # no temporaries


def test_version_and_interrupt_exit_codes(capsys, monkeypatch):
    from pathtrack import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"pathtrack {__version__}"
    import pathtrack.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_cmd_info", interrupted)
    assert main(["info"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "pathtrack: interrupted"

    def bug(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli, "_cmd_info", bug)
    assert main(["info"]) == 1
    err = capsys.readouterr().err
    assert "ZeroDivisionError: a bug" in err and "please report it" in err


def test_a_hostile_case_name_stays_inside_the_html_folder(tmp_path, capsys):
    experiment = _experiment(tmp_path, "../../escape")
    out = tmp_path / "pages"
    assert main(["track", str(experiment), "--html", str(out), "--quiet"]) == 0
    pages = sorted(p.name for p in out.iterdir())
    assert "index.html" in pages and "meshcat.min.js" in pages
    assert all(name.endswith((".html", ".js")) and "/" not in name for name in pages)
    assert not list(tmp_path.parent.glob("escape*")) and not list(tmp_path.glob("escape*"))
    index = (out / "index.html").read_text()
    assert "../../escape" in index and 'href="../' not in index  # shown, not followed


def test_a_run_file_may_name_only_a_shipped_experiment_or_a_toml_beside_it(tmp_path,
                                                                         capsys):
    from pathtrack._cli_play import RunFileError, load_run
    from pathtrack.sim import Rollout

    source = tmp_path / "elsewhere" / "mine.toml"
    source.parent.mkdir()
    source.write_text(FAST)
    runs = tmp_path / "runs"
    assert main(["track", str(source), "--save-runs", str(runs), "--quiet"]) == 0
    run_file = next(runs.glob("*.npz"))
    assert (runs / "mine.toml").is_file()  # the experiment was copied beside the runs
    assert load_run(run_file).experiment.robot.name == "planar2"
    rollout = Rollout.load(run_file)
    fields = ("t", "q", "v", "tau_cmd", "tau", "saturated", "status", "progress")
    for target in ("/etc/passwd", "/etc/shadow", str(tmp_path / "elsewhere" / "mine.toml"),
                   "../elsewhere/mine.toml"):
        crafted = tmp_path / "crafted" / "run.npz"
        crafted.parent.mkdir(exist_ok=True)
        Rollout(**{k: getattr(rollout, k) for k in fields},
                metadata={"experiment_file": target}).save(crafted)
        with pytest.raises(RunFileError, match=r"outside the run's folder") as info:
            load_run(crafted)
        assert "root:" not in str(info.value)  # nothing of the file is read or echoed
    # a folder the user names is allowed
    assert load_run(crafted, tmp_path / "elsewhere").experiment.robot.name == "planar2"
    assert main(["play", str(crafted), "--no-browser", "--duration-limit", "0.01"]) == 2
    assert "outside the run's folder" in capsys.readouterr().err


def test_an_interrupt_at_any_moment_of_a_demo_leaves_only_complete_files(tmp_path):
    """SIGINT (Ctrl-C) and SIGTERM at random moments of ``demo --save-runs``: each
    attempt exits 0 or 130 with one line, and every file left is a whole run."""
    import random
    import signal
    import subprocess
    import sys
    import time

    import numpy as np

    from pathtrack._cli_play import load_run

    rng = random.Random(12)
    for attempt, signum in enumerate([signal.SIGINT, signal.SIGTERM, signal.SIGINT]):
        out = tmp_path / f"runs{attempt}"
        proc = subprocess.Popen([sys.executable, "-m", "pathtrack.cli", "demo", "--quiet",
                                 "--save-runs", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        delay = rng.uniform(1.5, 5.0)  # the imports take about 1.5 s, the demo 3-4 s more
        time.sleep(delay)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode in (0, 130), (delay, err)
        if proc.returncode == 130:
            assert err.strip().splitlines() == ["pathtrack: interrupted"], (delay, err)
        files = sorted(out.iterdir()) if out.is_dir() else []
        for path in files:
            assert path.suffix == ".npz", path  # no temporaries
            if path.name == "plan_profile.npz":
                with np.load(path) as archive:
                    assert np.all(np.isfinite(archive["s"]))
            else:
                run = load_run(path)
                assert run.rollout.q.shape[0] == run.rollout.t.shape[0] > 100


@pytest.mark.parametrize(("content", "says"), [
    (b'{"duration_s": 0.7588}\n', "not an NPZ archive (it looks like JSON, e.g. from --json)"),
    (b"", "it is not an NPZ archive (it is empty)"),
    (b"q,v\n1,2\n", "it is not an NPZ archive (it is text)"),
    (b"<html></html>", "it is not an NPZ archive (it looks like HTML or XML)"),
    (b"\x00\x01\x02\xff", "it is not an NPZ archive (its first bytes are not an NPZ's)"),
    ("plan", "is a plan's profile (saved by `pathtrack plan --save` or PathProfile.save), not "
             "a pathtrack rollout file"),
])
def test_play_says_what_a_file_that_is_not_a_run_is(tmp_path, capsys, content, says):
    path = tmp_path / "given.npz"
    if content == "plan":
        assert main(["plan", "paper", "--grid-points", "50", "--save", str(path)]) == 0
        capsys.readouterr()
    else:
        path.write_bytes(content)
    assert main(["play", str(path), "--no-browser"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pathtrack: error: '{path}' "), err
    assert says in err[0] and "pickle" not in err[0], err


def test_interrupts_during_a_block_are_held_and_delivered_after_it():
    """deferred_signals holds a Ctrl-C that lands in a library that would swallow it
    (trimesh's import catches BaseException), and raises it when the block ends."""
    import signal

    from pathtrack._signals import deferred_signals

    swallowed = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_signals():
            try:
                signal.raise_signal(signal.SIGINT)
            except BaseException as exc:  # what trimesh does   # noqa: BLE001
                swallowed.append(exc)
            swallowed.append("went on")
    assert swallowed == ["went on"]  # nothing reached the library's except


def test_sigterm_ends_a_command_as_ctrl_c_does(capsys, monkeypatch):
    import signal

    from pathtrack import cli

    def terminated(args):
        signal.raise_signal(signal.SIGTERM)
        raise AssertionError("SIGTERM did not stop the command")

    monkeypatch.setattr(cli, "_cmd_info", terminated)
    assert main(["info"]) == 130
    assert capsys.readouterr().err.strip() == "pathtrack: interrupted"
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # restored


@pytest.mark.parametrize(("change", "says"), [
    ("strings", "q holds <U1 values, not numbers"),
    ("nan", "q is not finite at sample 5 (column 1): nan"),
    ("inf time", "t is not finite at sample 0: inf"),
])
def test_a_run_file_with_bad_arrays_is_refused_not_played(tmp_path, capsys, change, says):
    """An NPZ whose q holds strings was a traceback; one with NaN q was played into a
    page of NaNs."""
    import numpy as np

    out = tmp_path / "runs"
    assert main(["track", str(_experiment(tmp_path, "fine")), "--save-runs", str(out),
                 "--quiet"]) == 0
    (run,) = [p for p in out.glob("*.npz") if p.name != "plan_profile.npz"]
    arrays = dict(np.load(run, allow_pickle=False))
    if change == "strings":
        arrays["q"] = np.full(arrays["q"].shape, "x")
    elif change == "nan":
        arrays["q"] = arrays["q"].copy()
        arrays["q"][5, 1] = np.nan
    else:
        arrays["t"] = arrays["t"].copy()
        arrays["t"][0] = np.inf
    np.savez(run, **arrays)
    capsys.readouterr()
    page = tmp_path / "page.html"
    assert main(["play", str(run), "--html", str(page)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not page.exists()
