"""One validation layer for experiment, sweep and run tables: :class:`Table`.

Every value read from a TOML file goes through a typed accessor that checks its kind,
that it is finite and within its range, and reports a bad one by its TOML path::

    planner.grid_points: expected an integer from 2 to 200000, got '1000'

The accessors never convert: ``"0.1"`` is not a number and ``2.5`` is not an integer.

Plain Python with no dependency (2 ms of import on top of NumPy). pydantic 2.13 was
measured as the alternative: 114 ms to import and 35 ms to build the first model
class, on every command; in strict mode its message for ``grid_points = "1000"`` is
four lines ending in a URL, "Input should be a valid integer", with no range and no
TOML path (``grid_points``, not ``planner.grid_points``) unless rewritten.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from pathtrack.exceptions import ConfigError


def is_number(value: object) -> bool:
    """True for an int or a float (also NumPy's), not for a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def is_finite_number(value: object) -> bool:
    """:func:`is_number`, and finite."""
    return is_number(value) and math.isfinite(value)  # type: ignore[arg-type]


def is_integer(value: object) -> bool:
    """True for an int (also NumPy's), not for a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _range(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return (f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}")
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return ""


def _within(value: float, low: float | None, high: float | None, low_open: bool,
            high_open: bool) -> bool:
    if low is not None and (value <= low if low_open else value < low):
        return False
    return not (high is not None and (value >= high if high_open else value > high))


class Table:
    """One table of a TOML file, read key by key.

    Args:
        value: The parsed table (None: an absent table, read as empty).
        name: Its TOML path, e.g. ``"plant"`` or ``"controller.correction"``.
        keys: The keys it accepts; any other is an error that lists them. None: any
            (a table whose keys its reader checks, such as ``[path]``).
        required: An absent table is an error.
    """

    def __init__(self, value: object, name: str, keys: set[str] | frozenset[str] | None, *,
                 required: bool = False) -> None:
        if value is None:
            if required:
                raise ConfigError(f"the file needs a [{name}] table")
            value = {}
        if not isinstance(value, Mapping):
            raise ConfigError(f"{name}: expected a table ([{name}]), got "
                              f"{type(value).__name__} {value!r}")
        unknown = set(value) - set(keys) if keys is not None else set()
        if unknown:
            assert keys is not None
            raise ConfigError(f"{name}: unknown keys {sorted(unknown)}; accepted: {sorted(keys)}")
        self.values: dict[str, Any] = dict(value)
        self.name = name

    def __contains__(self, key: str) -> bool:
        return key in self.values

    def path(self, key: str) -> str:
        """The TOML path of ``key``, e.g. ``plant.mass_scale``."""
        return f"{self.name}.{key}"

    def fail(self, key: str, expected: str) -> ConfigError:
        """Return the error of a bad value of ``key``."""
        got = repr(self.values[key]) if key in self.values else "nothing"
        return ConfigError(f"{self.path(key)}: expected {expected}, got {got}")

    def number(self, key: str, default: float, *, low: float | None = None,
               high: float | None = None, low_open: bool = False, high_open: bool = False,
               what: str = "") -> float:
        """Return a finite number (an int or a float, not a bool), within the range given.

        ``what`` says what it is, for the message (``"a control period"``, in s).
        """
        value = self.values.get(key, default)
        bounds = _range(low, high, low_open, high_open)
        if not (is_finite_number(value)
                and _within(float(value), low, high, low_open, high_open)):
            kind = f"{what}, a finite number" if what else "a finite number"
            raise self.fail(key, " ".join(filter(None, [kind, bounds])))
        return float(value)

    def integer(self, key: str, default: int, *, low: int | None = None,
                high: int | None = None) -> int:
        """Return an int (not a bool, not 2.5), within the range given."""
        value = self.values.get(key, default)
        if not (is_integer(value) and _within(value, low, high, False, False)):
            if low is not None and high is not None:
                raise self.fail(key, f"an integer from {low} to {high}")
            raise self.fail(key, " ".join(filter(None, ["an integer",
                                                         _range(low, high, False, False)])))
        return int(value)

    def boolean(self, key: str, default: bool, what: str = "") -> bool:
        """Return ``true`` or ``false``."""
        value = self.values.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"true or false{what}")
        return value

    def string(self, key: str, default: str, *, choices: Sequence[str] | None = None) -> str:
        """Return a string, one of ``choices`` if given."""
        value = self.values.get(key, default)
        if not isinstance(value, str):
            raise self.fail(key, "a string" if choices is None else f"one of {list(choices)}")
        if choices is not None and value not in choices:
            raise self.fail(key, f"one of {list(choices)}")
        return value

    def strings(self, key: str, *, choices: Sequence[str] | None = None) -> list[str]:
        """Return a list of strings (empty if the key is absent)."""
        value = self.values.get(key, [])
        if not (isinstance(value, list) and all(isinstance(v, str) for v in value)
                and (choices is None or all(v in choices for v in value))):
            raise self.fail(key, "a list of strings" if choices is None
                            else f"a list of {list(choices)}")
        return list(value)

    def numbers(self, key: str, size: int | None = None, default: Sequence[float] = (), *,
                low: float | None = None, what: str = "") -> tuple[float, ...]:
        """Return a list of finite numbers (each >= ``low`` if given), of ``size`` entries
        if given."""
        value = self.values.get(key, list(default))
        if not (isinstance(value, list) and (size is None or len(value) == size)
                and all(is_finite_number(v) and (low is None or v >= low) for v in value)):
            count = f"{size} " if size is not None else ""
            bound = f" >= {low:g}" if low is not None else ""
            raise self.fail(key, f"a list of {count}finite numbers{bound}{what}")
        return tuple(float(v) for v in value)

    def gain(self, key: str, default: float | npt.ArrayLike) -> float | npt.NDArray[np.float64]:
        """Return a gain >= 0: a number, a list of numbers (a diagonal) or a square list of
        rows (a matrix, positive semi-definite)."""
        if key not in self.values:
            return default  # type: ignore[return-value]
        value = self.values[key]
        expected = ("a number >= 0, a list of numbers >= 0 (the diagonal) or a square list "
                    "of rows (a positive semi-definite matrix)")
        rows = value if isinstance(value, list) and value else None
        if is_number(value):
            gain: float | npt.NDArray[np.float64] = float(value)
        elif rows is not None and all(is_number(v) for v in rows):
            gain = np.asarray(rows, dtype=float)
        elif rows is not None and all(isinstance(r, list) and len(r) == len(rows)
                                      and all(is_number(v) for v in r) for r in rows):
            gain = np.asarray(rows, dtype=float)
        else:
            raise self.fail(key, expected)
        matrix = np.atleast_2d(np.asarray(gain, dtype=float))
        if not np.all(np.isfinite(matrix)):
            raise self.fail(key, expected)
        # a negative gain drives the arm away (kp = -1e4 ended 897 mm off the path)
        lowest = (float(np.min(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))))
                  if matrix.shape[0] > 1 else float(np.min(matrix)))
        if lowest < 0:
            raise self.fail(key, expected)
        return gain

    def table(self, key: str, keys: set[str] | frozenset[str] | None) -> Table:
        """Return the sub-table ``key`` (``[name.key]``), empty if absent."""
        return Table(self.values.get(key), self.path(key), keys)


def table_of(tables: Mapping[str, Any], key: str, keys: set[str] | frozenset[str] | None, *,
             required: bool = False) -> Table:
    """The table ``key`` of a parsed file (see :class:`Table`)."""
    return Table(tables.get(key), key, keys, required=required)
