"""Fuzzing of experiment and sweep files: random mutations of the shipped TOMLs.

Every mutated file must give exit 0 (it is still valid) or exit 2 with one
``pathtrack: error:`` line or ``FILE: error: ...`` findings: never a traceback (exit 1),
never a hang. A mutated experiment that passes ``pathtrack check`` is also planned on
a coarse grid, so that values the check lets through meet the planner too.
"""

from __future__ import annotations

import contextlib
import io
import re
import signal
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pathtrack.cli import main
from pathtrack.experiment import EXPERIMENTS_DIR
from pathtrack.sweep import SWEEPS_DIR

SHIPPED = sorted(EXPERIMENTS_DIR.glob("*.toml")) + sorted(SWEEPS_DIR.glob("*.toml"))
#: TOML values of every kind, and the hostile ones of each.
VALUES = ['"text"', '""', '"../../x"', '"0.1"', "nan", "inf", "-inf", "-1", "0", "-0.0", "0.5",
          "2.5", "3", "1e300", "-1e300", "100000000", "true", "false", "[]", "[1, 2]",
          "[1.0, 2.0, 3.0]", "[[1, 2], [3]]", "[[1, 0], [0, 1]]", '["a"]', "[nan, 1]", "{}",
          "{a = 1}", "1979-05-27", "12:00:00", '"default"', '"proposed"']
KEY_VALUE = re.compile(r"^(\s*)([A-Za-z_][\w.]*)(\s*=\s*)(.*)$")
#: Seconds one mutated file may take (check and a coarse plan) before it counts as a hang.
HANG_S = 20


@st.composite
def mutated_files(draw: st.DrawFn) -> tuple[Path, str]:
    """A shipped file with one to three mutations of its lines."""
    source = draw(st.sampled_from(SHIPPED))
    lines = source.read_text().splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["value", "value", "value", "key", "delete", "duplicate",
                                     "table", "garbage"]))
        match = KEY_VALUE.match(lines[i])
        if kind == "value" and match:
            lines[i] = match[1] + match[2] + match[3] + draw(st.sampled_from(VALUES))
        elif kind == "key" and match:
            lines[i] = match[1] + match[2] + draw(st.sampled_from(["x", "_s", ".a"])) + \
                match[3] + match[4]
        elif kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "table":
            lines.insert(i, draw(st.sampled_from(["[robot]", "[path]", "[plant]", "[run]",
                                                  "[controller.correction]", "[axes]",
                                                  "[planner.uncertainty]", "[x]"])))
        else:
            lines.insert(i, draw(st.text(alphabet="ab=[]{}\"'.,#-1 \\", max_size=12)))
        if not lines:
            lines = [""]
    return source, "\n".join(lines) + "\n"


class _Hang(Exception):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Hang(f"more than {HANG_S} s")


def _run(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue() + err.getvalue()


@settings(max_examples=500, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_files())
def test_mutated_shipped_files_give_a_message_never_a_traceback(case):
    source, text = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / source.name
        path.write_text(text)
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(HANG_S)
        try:
            rc, output = _run(["check", str(path)])
            assert rc in (0, 2), (rc, output, text)
            assert "Traceback" not in output and "internal error" not in output, (output, text)
            if rc == 2:
                assert "error:" in output, (output, text)
            elif source.parent == EXPERIMENTS_DIR:
                rc, output = _run(["plan", str(path), "--grid-points", "20"])
                assert rc in (0, 2), (rc, output, text)
                assert "Traceback" not in output and "internal error" not in output, (output,
                                                                                    text)
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
