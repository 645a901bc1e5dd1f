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
