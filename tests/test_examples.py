"""Every script in examples/ runs headless, prints sane numbers and writes its files."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("[0-9][0-9]_*.py"))


def run_example(name: str, tmp_path: Path) -> str:
    """Run ``examples/<name>`` with ``--headless --save tmp_path``; return its output."""
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--headless", "--save", str(tmp_path)],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in:\n{text}"
    return float(match[1])


def test_the_four_examples_are_there():
    assert [p.name for p in SCRIPTS] == [
        "01_paper_experiment.py", "02_custom_urdf_frenet.py", "03_ur5_circle.py",
        "04_compare_controllers.py"]
    readme = (EXAMPLES / "README.md").read_text()
    for script in SCRIPTS:
        assert f"python examples/{script.name} --headless" in readme


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_example_has_the_layout(script):
    tree = ast.parse(script.read_text())
    assert ast.get_docstring(tree), "module docstring"
    mains = [node for node in tree.body if isinstance(node, ast.FunctionDef)
             and node.name == "main"]
    assert mains and [a.arg for a in mains[0].args.args] == ["argv"]
    assert mains[0].args.defaults and isinstance(mains[0].args.defaults[0], ast.Constant)
    guards = [node for node in tree.body if isinstance(node, ast.If)
              and "__main__" in ast.unparse(node.test)]
    assert guards, "if __name__ == '__main__' guard"
    source = script.read_text()
    assert '"--headless"' in source and '"--save"' in source
    # The viewer is imported only when it is used, so --headless needs no meshcat.
    assert not re.search(r"^from pathtrack.viewer|^import meshcat", source, re.MULTILINE)


def test_01_paper_experiment(tmp_path):
    out = run_example("01_paper_experiment.py", tmp_path)
    assert number(r"minimum time once around the circle: ([\d.]+) s", out) == pytest.approx(
        0.7588, abs=2e-3)
    error = number(r"max path error: ([\d.]+) mm", out)
    assert 0.0 < error < 0.05  # friction it does not model; measured 0.014 mm
    assert "finished: True" in out
    assert (tmp_path / "paper_friction_proposed.npz").stat().st_size > 10_000


def test_02_custom_urdf_frenet(tmp_path):
    out = run_example("02_custom_urdf_frenet.py", tmp_path)
    assert "loaded custom_arm: joints ['shoulder', 'elbow']" in out
    assert number(r"length ([\d.]+) m", out) > 0.5
    assert number(r"max path error: ([\d.]+) mm", out) < 1.0
    assert number(r"peak \|tau\| / limit: ([\d.]+)", out) == pytest.approx(1.0, abs=1e-3)
    for name in ("custom_arm.urdf", "custom_arm.toml", "custom_arm_run.npz"):
        assert (tmp_path / name).is_file(), name
    # What --save writes is playable: `pathtrack play` rebuilds the arm and the curve.
    from pathtrack._cli_play import load_run

    saved = load_run(tmp_path / "custom_arm_run.npz")
    assert saved.experiment.robot.name == "custom_arm"
    assert saved.experiment.coords.length == pytest.approx(number(r"length ([\d.]+) m", out),
                                                           abs=1e-4)


def test_03_ur5_circle(tmp_path):
    out = run_example("03_ur5_circle.py", tmp_path)
    assert number(r"max path error: ([\d.]+) mm", out) < 0.1  # measured 0.037 mm
    assert number(r"max orientation error: ([\d.]+) deg", out) < 0.02  # measured 0.0063
    assert "finished: True" in out
    assert (tmp_path / "ur5_circle.npz").is_file()


def test_04_compare_controllers(tmp_path):
    out = run_example("04_compare_controllers.py", tmp_path)
    rows = {m[1]: float(m[2]) for m in re.finditer(r"^(\w+)\s+([\d.]+)\s", out, re.MULTILINE)
            if m[1] in ("proposed", "conventional", "time_scaling")}
    assert set(rows) == {"proposed", "conventional", "time_scaling"}, out
    # measured: proposed 0.014 mm, time scaling 1.55 mm, conventional 43.1 mm
    assert rows["proposed"] < 0.05 and 0.5 < rows["time_scaling"] < 3.0
    assert rows["conventional"] > 20.0  # clipped torques leave the path
    figure = tmp_path / "compare_controllers.png"
    assert figure.stat().st_size > 20_000
    assert len(list(tmp_path.glob("friction_*.npz"))) == 3
