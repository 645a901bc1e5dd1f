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
((killed + timed out + crashed) / total: a mutant without tests counts as a survivor, so
pick a test selection that covers the modules; a mutant that crashes the test process,
such as a None handed to a C solver, fails the suite as loudly as a failed assertion) and
every survivor, and names the mutants mutmut calls suspicious (neither caught nor
survived: run them again by hand).

With ``--equivalents docs/DEVELOPING.md`` it also gives the score that issue 15 asks for:
the survivors that an entry of that file's "Equivalent survivors" section names (module,
function and mutant number, e.g. ``- planning.topp:_check_end (4, 8-10) — ...``) are left
out of the count, and the rest are listed as undocumented. Mutant numbers are those of
the run that was documented; they stay the same while the module's source does not
change. ``--from-json`` redoes that accounting on the report of an earlier run, or on
the sum of several (one run per group of modules, on one source):

    python benchmarks/mutation.py --from-json plan.json paths.json control.json rest.json \\
        --equivalents docs/DEVELOPING.md
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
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


_NUMBERS = re.compile(r"\(([^()]*\d[^()]*)\)")
_NAME = re.compile(r"pathtrack\.(?:\w+\.)*?(\w+)\.x_?(.*)__mutmut_(\d+)$")


def documented_equivalents(text: str) -> dict[tuple[str, str], set[int]]:
    """{(module, function): mutant numbers} of the equivalents a DEVELOPING file lists.

    An entry is a bullet of the "### Equivalent survivors" section that starts with
    ``module:function`` (the module's package may be in front: ``planning.topp``;
    several functions: ``a / b``; methods as ``Class.method``) and gives numbers in
    parentheses, ``(3, 5, 9-12)``, or per function, ``(a 3, 5; b 7)``. Entries that say
    ``Kill:``, and the entries of a list that starts with a line "Not killed yet" (up to the
    next heading), are real survivors, not equivalents. Functions are matched by their last
    name (``method`` of ``Class.method``).
    """
    start = text.find("### Equivalent survivors")
    if start < 0:
        return {}
    section = text[start:]
    end = re.search(r"^## ", section, flags=re.M)
    section = section[: end.start()] if end else section
    items: list[str] = []
    real = False  # inside a "Not killed yet" list, up to the next heading
    for line in section.splitlines():
        if line.startswith("#") or line.startswith("Not killed yet"):
            real = line.startswith("Not killed yet")
            items.append("")
        elif real:
            continue
        elif line.startswith("- "):
            items.append(line[2:])
        elif items and line.startswith("  "):
            items[-1] += " " + line.strip()
        elif not line.strip():
            items.append("")  # a blank line ends an entry
    found: dict[tuple[str, str], set[int]] = {}
    for item in items:
        head = re.match(r"(?:\w+\.)*(\w+):\s*([\w. /]+?)\s*(?::|\(|—|$)", item)
        if not head or "Kill:" in item:
            continue
        module = head.group(1)
        funcs = [f.strip().split(".")[-1] for f in head.group(2).split("/") if f.strip()]
        # numbers in code (`np.zeros(1)`) are no mutant numbers; in the form
        # "function (numbers) — mutation — why" only the part before the first dash counts
        text = re.sub(r"`[^`]*`", "", item)
        first = text.split(" — ")[0]
        for group in _NUMBERS.findall(first if _NUMBERS.search(first) else text):
            for part in group.split(";"):
                names, part = funcs, part.strip()
                prefixed = re.match(r"([A-Za-z_][\w.]*) (.*)", part)
                if prefixed and prefixed.group(1).split(".")[-1] in funcs:
                    names, part = [prefixed.group(1).split(".")[-1]], prefixed.group(2)
                numbers: set[int] = set()
                for token in part.split(","):
                    span = re.fullmatch(r"\s*(\d+)(?:\s*-\s*(\d+))?\s*", token)
                    if span is None:
                        break  # not a list of mutant numbers (a figure, a formula)
                    lo = int(span.group(1))
                    numbers.update(range(lo, int(span.group(2) or lo) + 1))
                else:
                    for name in names:
                        found.setdefault((module, name), set()).update(numbers)
    return found


def split_documented(survivors: list[str], equivalents: dict[tuple[str, str], set[int]]
                     ) -> tuple[list[str], list[str]]:
    """(documented, undocumented) survivors, by module, function and mutant number."""
    documented, undocumented = [], []
    for name in survivors:
        match = _NAME.match(name)
        key = number = None
        if match:
            key = (match.group(1), match.group(2).split("ǁ")[-1])
            number = int(match.group(3))
        (documented if number in equivalents.get(key, ()) else undocumented).append(name)
    return documented, undocumented


COUNTS = ("total", "killed", "survived", "timeout", "segfault", "suspicious", "no_tests",
          "skipped")


def caught(report: dict) -> int:
    """Mutants the tests caught: killed, timed out or crashed."""
    return report["killed"] + report["timeout"] + report.get("segfault", 0)


def combine(reports: list[dict]) -> dict:
    """One report for several runs over disjoint modules (counts added, lists joined)."""
    if len(reports) == 1:
        return reports[0]
    modules = [m for r in reports for m in r["modules"]]
    if len(set(modules)) != len(modules):
        raise SystemExit(f"--from-json: these reports mutate some modules twice ({modules}); "
                         "give one report per group of modules")
    total = {k: sum(r.get(k, 0) for r in reports) for k in COUNTS}
    run = total["total"] - total["skipped"]
    return {"modules": modules, "tests": sorted({t for r in reports for t in r["tests"]}),
            "elapsed_s": round(sum(r["elapsed_s"] for r in reports), 1), **total,
            "score": caught(total) / run if run else float("nan"),
            "survivors": sorted(n for r in reports for n in r["survivors"]),
            "suspects": sorted(n for r in reports for n in r.get("suspects", []))}


def _summary(report: dict) -> str:
    run = report["total"] - report["skipped"]
    score = caught(report) / run if run else float("nan")
    return (f"{report['total']} mutants in {report.get('elapsed_s', 0):.0f} s: {report['killed']} "
            f"killed, {report['survived']} survived, {report['timeout']} timed out, "
            f"{report.get('segfault', 0)} crashed, {report.get('suspicious', 0)} suspicious, "
            f"{report['no_tests']} without tests; score {100 * score:.1f} %")


def _account(report: dict, path: str) -> None:
    """Add the documented-equivalents score to a report and print it."""
    documented, undocumented = split_documented(
        report["survivors"], documented_equivalents(Path(path).read_text()))
    run = report["total"] - report["skipped"] - len(documented)
    found = caught(report)
    report.update(documented=documented, undocumented=undocumented,
                  score_documented=found / run if run else float("nan"))
    print(f"{len(documented)} survivors are documented equivalents ({path}); without them "
          f"{found} of {run} caught: score {100 * report['score_documented']:.1f} %; "
          f"{len(undocumented)} undocumented survivors, {report['no_tests']} without tests")
    for name in undocumented:
        print(f"  undocumented: {name}")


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
    parser.add_argument("--equivalents", default=None, metavar="MARKDOWN",
                        help="leave the survivors this file documents as equivalent out of "
                             "the score (docs/DEVELOPING.md)")
    parser.add_argument("--from-json", nargs="+", default=None, metavar="REPORT",
                        help="do not run: redo the --equivalents accounting on this report, "
                             "or on the sum of several over disjoint modules")
    args = parser.parse_args(argv)
    if args.from_json:
        if not args.equivalents:
            raise SystemExit("--from-json needs --equivalents")
        report = combine([json.loads(Path(f).read_text()) for f in args.from_json])
        print(_summary(report))
        _account(report, args.equivalents)
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        return 0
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
                  'also_copy = ["src/pathtrack", "benchmarks"]\n'
                  f"pytest_add_cli_args_test_selection = {json.dumps(args.tests)}\n"
                  'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
                  f"timeout_multiplier = {args.timeout_multiplier}\n")
        with open(work / "pyproject.toml", "a") as stream:
            stream.write(config)
        start = time.perf_counter()
        done = subprocess.run([mutmut, "run", "--max-children", str(args.max_children)],
                              cwd=work, check=False)
        elapsed = time.perf_counter() - start
        subprocess.run([mutmut, "export-cicd-stats"], cwd=work, check=True,
                       capture_output=True)
        stats = json.loads((work / "mutants" / "mutmut-cicd-stats.json").read_text())
        tested = sum(stats.get(k, 0) for k in ("killed", "survived", "timeout", "no_tests",
                                                "suspicious", "segfault"))
        if stats["total"] and not tested:
            raise SystemExit(
                f"mutmut tested no mutant (exit status {done.returncode}): its clean run of "
                f"{' '.join(args.tests)} failed, see the output above; run those tests "
                "unmutated and fix them first")
        listing = subprocess.run([mutmut, "results"], cwd=work, check=True,
                                 capture_output=True, text=True).stdout
        survivors = sorted(line.split(":")[0].strip() for line in listing.splitlines()
                           if line.strip().endswith(": survived"))
        suspects = sorted(line.split(":")[0].strip() for line in listing.splitlines()
                          if line.strip().endswith(": suspicious"))
        diffs = {name: subprocess.run([mutmut, "show", name], cwd=work, check=False,
                                      capture_output=True, text=True).stdout
                 for name in survivors} if args.show else {}
    # a mutant no selected test runs is a bug nothing would catch: it counts as a survivor;
    # one that makes the tests hang (a timeout) was caught
    report = {"modules": args.modules, "tests": args.tests, "elapsed_s": round(elapsed, 1),
              **{k: stats.get(k, 0) for k in COUNTS}}
    run = report["total"] - report["skipped"]
    report.update(score=caught(report) / run if run else float("nan"), survivors=survivors,
                  suspects=suspects, **({"diffs": diffs} if diffs else {}))
    print(_summary(report))
    for name in survivors:
        print(f"  survived: {name}")
    for name in suspects:
        print(f"  suspicious (run it again by hand): {name}")
    if args.equivalents:
        _account(report, args.equivalents)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
