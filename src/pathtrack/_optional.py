"""The optional parts of pathtrack and the error that says how to install one.

The core (plan, track, simulate, sweep) needs none of them; ``pip install
"pathtrack[all]"`` (or the test install) brings every one.
"""

from __future__ import annotations

import importlib.util

from pathtrack.exceptions import PathtrackError

#: extra -> (the modules it brings, what needs it)
EXTRAS = {
    "plots": (("matplotlib",), "figures (--plots, sweep report figures)"),
    "viewer": (("meshcat", "tornado", "zmq", "trimesh", "collada"),
               "the browser viewer (play, --html)"),
    "osqp": (("osqp",), "the OSQP solver (solver = \"osqp\")"),
}


class MissingExtraError(PathtrackError, ImportError):
    """An optional part of pathtrack is not installed."""


def require(extra: str) -> None:
    """Raise :class:`MissingExtraError` naming the install command unless ``extra``'s
    modules are importable."""
    modules, what = EXTRAS[extra]
    missing = [m for m in modules if not _importable(m)]
    if missing:
        raise MissingExtraError(
            f"{what} needs {', '.join(missing)}, not installed: pip install "
            f"\"pathtrack[{extra}]\" (or \"pathtrack[all]\")")


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a broken install, or an import hook refusing it
        return False
