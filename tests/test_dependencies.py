"""Every declared dependency earns its place, and every import is declared.

The imports of ``src/`` and ``tests/`` are read with ``ast`` and mapped to their
distributions; ``pyproject.toml``'s lists must match: no package comes in only because
another package happens to bring it, and none is declared for nothing.
"""

from __future__ import annotations

import ast
import importlib.metadata as md
import re
import subprocess
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
#: Import names whose distribution the metadata cannot tell (cmeel wheels install
#: under cmeel.prefix).
CMEEL = {"pinocchio": "pin", "coal": "coal"}
#: Declared, used, and never imported: why.
NOT_IMPORTED = {
    "example-robot-data": "its URDFs and meshes are data files",
    "osqp": "a QP backend qpsolvers loads by name (solver='osqp')",
    "daqp": "the default QP backend, loaded by qpsolvers by name",
    "pycollada": "trimesh's COLLADA reader (viewer.meshes loads DAE files through it)",
    "tomli": "the TOML reader before Python 3.11",
    "quadprog": "a QP backend qpsolvers loads by name (tests compare solvers)",
    "ruff": "the linter .ci/run runs",
    "mutmut": "the mutation tool benchmarks/mutation.py runs",
}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> tuple[set[str], set[str]]:
    """(the core and the optional parts: every extra but test; the test extra)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]

    def names(requirements: list[str]) -> set[str]:
        found = {_canonical(re.split(r"[\s\[<>=!~;]", r, maxsplit=1)[0]) for r in requirements}
        return found - {"pathtrack"}  # "pathtrack[all]": the extras, declared there

    extras = project["optional-dependencies"]
    package = names(project["dependencies"]).union(
        *(names(v) for k, v in extras.items() if k != "test"))
    return package, names(extras["test"])


def _imported(folder: Path) -> dict[str, set[str]]:
    """Distribution -> files importing it, for the third-party imports under ``folder``."""
    dists = md.packages_distributions()
    found: dict[str, set[str]] = {}
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                if top in sys.stdlib_module_names or top in ("pathtrack", "tests"):
                    continue
                for dist in ([CMEEL[top]] if top in CMEEL else dists.get(top, [top])):
                    found.setdefault(_canonical(dist), set()).add(
                        str(path.relative_to(ROOT)))
    return found


def test_every_import_of_the_package_is_a_declared_dependency():
    core, _ = _declared()
    undeclared = {d: sorted(f)[:3] for d, f in _imported(ROOT / "src").items() if d not in core}
    assert not undeclared, f"imported but not in [project] dependencies or extras: {undeclared}"


def test_every_declared_dependency_is_imported_or_says_why_not():
    core, test = _declared()
    imported = set(_imported(ROOT / "src")) | set(_imported(ROOT / "tests")) | \
        set(_imported(ROOT / "benchmarks"))
    unused = sorted((core | test) - imported - {_canonical(n) for n in NOT_IMPORTED})
    assert not unused, f"declared but never imported: {unused}"


def test_every_import_of_the_tests_is_declared():
    core, test = _declared()
    found = _imported(ROOT / "tests") | _imported(ROOT / "benchmarks")
    undeclared = {d: sorted(f)[:3] for d, f in found.items() if d not in core | test}
    assert not undeclared, f"imported by tests or benchmarks but not declared: {undeclared}"


_BLOCK = """
import importlib.abc, sys
class _Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
sys.meta_path.insert(0, _Block())
from pathtrack.cli import main
sys.exit(main({argv!r}))
"""


def _without(blocked: set[str], argv: list[str]) -> subprocess.CompletedProcess:
    code = _BLOCK.format(blocked=blocked, argv=argv)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)


def test_the_core_plans_and_tracks_without_the_optional_parts(tmp_path):
    """Without matplotlib, the viewer stack and osqp: plan and track work, and asking
    for a figure or a page says which extra to install."""
    optional = {"matplotlib", "meshcat", "tornado", "zmq", "trimesh", "collada", "osqp"}
    done = _without(optional, ["track", "paper", "--quiet", "--json", str(tmp_path / "r.json")])
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    plots = _without(optional, ["plan", "paper", "--grid-points", "50", "--plots",
                                str(tmp_path / "figs")])
    assert plots.returncode == 2, plots.stderr
    assert plots.stderr.strip().splitlines() == [
        "pathtrack: error: figures (--plots, sweep report figures) needs matplotlib, not "
        'installed: pip install "pathtrack[plots]" (or "pathtrack[all]")']
    pages = _without(optional, ["track", "paper", "--quiet", "--html", str(tmp_path / "p")])
    assert pages.returncode == 2 and 'pip install "pathtrack[viewer]"' in pages.stderr
    assert "Traceback" not in pages.stderr
