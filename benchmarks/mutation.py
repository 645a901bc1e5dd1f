"""Mutation testing of the core with mutmut: run it before a large change.

mutmut plants one small bug at a time (an operator flipped, a constant changed, a call
dropped) and runs the tests that cover the mutated function; a mutant the tests do not
catch is a survivor: a test to write, or an equivalent mutant to explain in
docs/DEVELOPING.md. Not part of .ci/run (far too slow for it).

    pip install -e ".[test,mutation]"
    python benchmarks/mutation.py                       # the core modules, the unit tests
    python benchmarks/mutation.py --modules src/pathtrack/metrics.py \\
        --tests tests/unit/sim --json out/mutation.json

The run happens in a copy of the repository (mutmut writes ``mutants/`` beside the
sources), so the working tree is left alone. The report gives the counts, the score
((killed + timed out) / total: a mutant without tests counts as a survivor, so pick a
test selection that covers the modules) and every survivor.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The core modules issue 15 names.
CORE = ["src/pathtrack/dynamics", "src/pathtrack/control", "src/pathtrack/planning",
        "src/pathtrack/paths", "src/pathtrack/sim/plant.py", "src/pathtrack/metrics.py",
        "src/pathtrack/robot/model.py"]


def _copy(folder: Path) -> None:
    """Copy the working tree's files: tracked ones and new ones git does not ignore (a test
    written for a survivor counts before it is committed)."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, check=True, capture_output=True, text=True).stdout.split()
    for name in files:
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modules", nargs="+", default=CORE, help="files or folders to mutate")
    parser.add_argument("--tests", nargs="+", default=["tests/unit"],
                        help="the tests that run against each mutant")
    parser.add_argument("--max-children", type=int, default=2, help="parallel mutants")
    parser.add_argument("--timeout-multiplier", type=float, default=15.0,
                        help="a mutant times out after about 2 x this x its tests' own time "
                             "(mutmut's default 15; 3 is enough where mutants make the tests loop)")
    parser.add_argument("--json", default=None, help="write the report here")
    parser.add_argument("--keep", default=None, metavar="FOLDER",
                        help="run in this (new) folder and keep it, for `mutmut show` and "
                             "`mutmut apply` on the survivors afterwards")
    parser.add_argument("--show", action="store_true",
                        help="add each survivor's diff to the report (mutmut show)")
    args = parser.parse_args(argv)
    mutmut = shutil.which("mutmut") or str(Path(sys.executable).parent / "mutmut")
    if not Path(mutmut).exists():
        raise SystemExit('mutmut is not installed: pip install -e ".[mutation]"')
    if args.keep and Path(args.keep).exists():
        raise SystemExit(f"--keep {args.keep}: the folder exists; give a new one")
    with (contextlib.nullcontext(args.keep) if args.keep
          else tempfile.TemporaryDirectory(prefix="pathtrack-mutation-")) as folder:
        work = Path(folder)
        work.mkdir(parents=True, exist_ok=True)
        _copy(work)
        # the whole package beside the mutated files (else a partly copied subpackage,
        # such as pathtrack.sim without its __init__, shadows the real one)
        config = ("\n[tool.mutmut]\n"
                  f"source_paths = {json.dumps(args.modules)}\n"
                  'also_copy = ["src/pathtrack"]\n'
                  f"pytest_add_cli_args_test_selection = {json.dumps(args.tests)}\n"
                  'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
                  f"timeout_multiplier = {args.timeout_multiplier}\n")
        with open(work / "pyproject.toml", "a") as stream:
            stream.write(config)
        start = time.perf_counter()
        subprocess.run([mutmut, "run", "--max-children", str(args.max_children)], cwd=work,
                       check=False)
        elapsed = time.perf_counter() - start
        subprocess.run([mutmut, "export-cicd-stats"], cwd=work, check=True,
                       capture_output=True)
        stats = json.loads((work / "mutants" / "mutmut-cicd-stats.json").read_text())
        listing = subprocess.run([mutmut, "results"], cwd=work, check=True,
                                 capture_output=True, text=True).stdout
        survivors = sorted(line.split(":")[0].strip() for line in listing.splitlines()
                           if line.strip().endswith(": survived"))
        diffs = {name: subprocess.run([mutmut, "show", name], cwd=work, check=False,
                                      capture_output=True, text=True).stdout
                 for name in survivors} if args.show else {}
    # a mutant no selected test runs is a bug nothing would catch: it counts as a survivor;
    # one that makes the tests hang (a timeout) was caught
    run = stats["total"] - stats["skipped"]
    score = (stats["killed"] + stats["timeout"]) / run if run else float("nan")
    report = {"modules": args.modules, "tests": args.tests, "elapsed_s": round(elapsed, 1),
              **{k: stats[k] for k in ("total", "killed", "survived", "timeout",
                                       "suspicious", "no_tests", "skipped")},
              "score": score, "survivors": survivors, **({"diffs": diffs} if diffs else {})}
    print(f"{stats['total']} mutants in {elapsed:.0f} s: {stats['killed']} killed, "
          f"{stats['survived']} survived, {stats['timeout']} timed out, {stats['no_tests']} "
          f"without tests; score {100 * score:.1f} %")
    for name in survivors:
        print(f"  survived: {name}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
