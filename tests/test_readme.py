"""The README's quickstart runs as written and prints what the README says."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quickstart_prints_the_numbers_in_its_comments(tmp_path):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quickstart\n\n```python\n(.*?)```", text, re.S).group(1)
    out = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300, check=True).stdout
    assert "minimum time 0.7588 s" in out
    assert "max path error 0.014 mm" in out
    assert (tmp_path / "friction_run.npz").is_file()


def test_redundant_arm_example_prints_the_number_in_its_comment(tmp_path):
    text = (ROOT / "README.md").read_text()
    block = re.search(r"### Redundant arms\n.*?```python\n(.*?)```", text, re.S).group(1)
    out = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300, check=True).stdout
    expected = re.search(r"# (max path error [0-9.]+ mm)", block).group(1)
    assert expected in out


def test_readme_test_command_is_the_one_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = ci.strip().splitlines()[-1]
    assert command in readme
