"""The documented-equivalents accounting of benchmarks/mutation.py (issue 15's score)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("mutation_script",
                                               ROOT / "benchmarks" / "mutation.py")
mutation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mutation)

DOC = """\
# Developing

- planning.topp:_solve (1, 2) is a bullet before the section: not an equivalent.

### Equivalent survivors

- path_dynamics:PathDynamics.state (4) — a method, by its last name.
- planning.topp:_check_end (4, 8-10,
  12) — `x` → `y` — a range, a list continued on the next line.
- planning.constraints:from_affine / velocity_rows: `dtype` dropped (from_affine 3, 5;
  velocity_rows 15) — per-function numbers.
- planning._passes:_forward (38) — real. Kill: a coarse problem.
- planning.topp:node_times (3) — `np.zeros(1)` → `None` — numbers in code and after the first
  dash (as in node_times (5)) are no mutant numbers.
- planning.profile:PathProfile.sample (2) — figures in parentheses are no numbers (0.5 s, 3 %).
- frenet:_nearest_branch — no numbers at all: matches nothing.

Not killed yet (real):
- planning.topp:_check_end (30) — a real survivor without the word: not an equivalent.

##### more equivalents

- planning.topp:_check_end (31) — after the next heading: an equivalent again.

## Bad input

- planning.topp:_solve (7) — after the section: not an equivalent.
"""


def test_entries_of_the_section_give_module_function_and_numbers():
    found = mutation.documented_equivalents(DOC)
    assert found == {
        ("path_dynamics", "state"): {4},
        ("topp", "_check_end"): {4, 8, 9, 10, 12, 31},
        ("constraints", "from_affine"): {3, 5},
        ("constraints", "velocity_rows"): {15},
        ("profile", "sample"): {2},
        ("topp", "node_times"): {3},
    }


def test_no_section_documents_nothing():
    assert mutation.documented_equivalents(DOC.replace("### Equivalent survivors", "###")) == {}


def test_survivors_split_by_module_function_and_number():
    names = [
        "pathtrack.planning.topp.x__check_end__mutmut_9",
        "pathtrack.planning.topp.x__check_end__mutmut_11",  # number not listed
        "pathtrack.planning.topp.x__solve__mutmut_1",  # bullet outside the section
        "pathtrack.dynamics.path_dynamics.xǁPathDynamicsǁstate__mutmut_4",
        "pathtrack.planning.constraints.xǁPathInequalitiesǁvelocity_rows__mutmut_15",
        "pathtrack.planning.constraints.xǁPathInequalitiesǁvelocity_rows__mutmut_3",
        "pathtrack.planning._passes.x__forward__mutmut_38",  # a "Kill:" entry
    ]
    equivalents = mutation.documented_equivalents(DOC)
    documented, undocumented = mutation.split_documented(names, equivalents)
    assert documented == [names[0], names[3], names[4]]
    assert undocumented == [names[1], names[2], names[5], names[6]]


def test_from_json_redoes_the_score_without_the_documented(tmp_path, capsys):
    report = {"total": 20, "skipped": 0, "killed": 15, "timeout": 1, "survived": 4, "no_tests": 0,
              "survivors": ["pathtrack.planning.topp.x__check_end__mutmut_4",
                            "pathtrack.planning.topp.x__check_end__mutmut_10",
                            "pathtrack.planning.topp.x__check_end__mutmut_5",
                            "pathtrack.planning.profile.xǁPathProfileǁsample__mutmut_2"]}
    (tmp_path / "run.json").write_text(json.dumps(report))
    (tmp_path / "DEV.md").write_text(DOC)
    out = tmp_path / "out.json"
    assert mutation.main(["--from-json", str(tmp_path / "run.json"), "--equivalents",
                          str(tmp_path / "DEV.md"), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["undocumented"] == ["pathtrack.planning.topp.x__check_end__mutmut_5"]
    assert result["score_documented"] == 16 / 17  # 3 documented left out of 20
    assert "score 94.1 %" in capsys.readouterr().out


def _report(modules, killed, survivors, **counts):
    base = {"modules": modules, "tests": ["tests/unit"], "elapsed_s": 10.0, "skipped": 0,
            "timeout": 0, "segfault": 0, "suspicious": 0, "no_tests": 0, "suspects": []}
    total = killed + len(survivors) + sum(counts.values())
    return {**base, **counts, "total": total, "killed": killed, "survived": len(survivors),
            "survivors": survivors}


def test_several_reports_add_up_and_crashes_count_as_caught(tmp_path, capsys):
    """Two runs over disjoint modules: counts add, survivors join, and a mutant that
    crashed the test process (a segfault) is caught like a killed one."""
    first = _report(["src/pathtrack/planning"], 15,
                    ["pathtrack.planning.topp.x__check_end__mutmut_4",
                     "pathtrack.planning.topp.x__check_end__mutmut_5"], timeout=1)
    second = _report(["src/pathtrack/control"], 6,
                     ["pathtrack.control.gains.x_gain_matrix__mutmut_3"], segfault=1,
                     suspicious=1)
    second["suspects"] = ["pathtrack.control.gains.x_gain_matrix__mutmut_9"]
    files = []
    for k, r in enumerate((first, second)):
        files.append(str(tmp_path / f"run{k}.json"))
        Path(files[-1]).write_text(json.dumps(r))
    (tmp_path / "DEV.md").write_text(DOC)
    out = tmp_path / "out.json"
    assert mutation.main(["--from-json", *files, "--equivalents", str(tmp_path / "DEV.md"),
                          "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert (result["total"], result["killed"], result["survived"]) == (27, 21, 3)
    assert result["modules"] == ["src/pathtrack/planning", "src/pathtrack/control"]
    assert result["score"] == 23 / 27  # 21 killed + 1 timeout + 1 crash
    assert result["suspects"] == ["pathtrack.control.gains.x_gain_matrix__mutmut_9"]
    assert result["undocumented"] == ["pathtrack.control.gains.x_gain_matrix__mutmut_3",
                                      "pathtrack.planning.topp.x__check_end__mutmut_5"]
    assert result["score_documented"] == 23 / 26  # check_end 4 is documented
    text = capsys.readouterr().out
    assert "27 mutants in 20 s: 21 killed, 3 survived, 1 timed out, 1 crashed, " \
           "1 suspicious, 0 without tests; score 85.2 %" in text


def test_reports_that_mutate_a_module_twice_are_refused(tmp_path):
    one = _report(["src/pathtrack/planning"], 3, [])
    for k in range(2):
        (tmp_path / f"r{k}.json").write_text(json.dumps(one))
    (tmp_path / "DEV.md").write_text(DOC)
    try:
        mutation.main(["--from-json", str(tmp_path / "r0.json"), str(tmp_path / "r1.json"),
                       "--equivalents", str(tmp_path / "DEV.md")])
    except SystemExit as exc:
        assert "mutate some modules twice" in str(exc)
    else:
        raise AssertionError("two reports over the same module were summed")
