"""PathProfile: the planned nominal motion ``sd_n(s)``, ``sdd_n(s)``, ``t(s)`` along a path.

A profile lives on a grid ``s_0 < ... < s_N``. Within segment ``i`` the
acceleration ``u_i = sdd`` is constant, so ``x = sd**2`` is linear in ``s``,

.. math::
    x(s) = x_i + 2 u_i (s - s_i), \\qquad
    t(s) = t_i + \\frac{2 (s - s_i)}{\\sqrt{x_i} + \\sqrt{x(s)}},

and in time ``s`` is a quadratic: ``s(t) = s_i + sd_i tau + u_i tau^2 / 2``
with ``tau = t - t_i``. All queries below are exact for this model (the
paper's nominal trajectory ``sd_n(s)``, ``sdd_n(s)`` of Section IV).
"""

from __future__ import annotations

import dataclasses
import json
import os
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from pathtrack._npz import read_archive
from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import PathDomainError, PathtrackError, ShapeError

__all__ = ["PathProfile", "ProfileFileError", "ProfileSamples"]

_FORMAT = "pathtrack.PathProfile"
_VERSION = 1
_ARRAYS = ("s", "x", "u", "t", "x_ctrl", "x_mvc")


class ProfileFileError(PathtrackError, ValueError):
    """A file is not a saved :class:`PathProfile` (or is damaged)."""


class ProfileSamples(NamedTuple):
    """A profile sampled at a fixed time step (see :meth:`PathProfile.sample`).

    Attributes:
        t: Times ``k / rate_hz`` from 0, shape ``(K,)``, in [s].
        s: Path parameter, shape ``(K,)``, in [L].
        sd: Path velocity, shape ``(K,)``, in [L/s].
        sdd: Path acceleration, shape ``(K,)``, in [L/s^2].
    """

    t: FloatArray
    s: FloatArray
    sd: FloatArray
    sdd: FloatArray


def _lerp(left: FloatArray, right: FloatArray, w: FloatArray) -> FloatArray:
    """Linear interpolation that keeps an infinite end infinite (and exact at w = 0, 1)."""
    with np.errstate(invalid="ignore"):
        out = (1.0 - w) * left + w * right
    out = np.where(w == 0, left, np.where(w == 1, right, out))
    return np.where(np.isnan(out), np.inf, out)


@dataclasses.dataclass(frozen=True, eq=False)
class PathProfile:
    """A time parameterisation of a path on a grid (arrays read-only).

    Attributes:
        s: Grid nodes, strictly increasing, shape ``(N+1,)``, in [L] (the path's
            unit: [m] or [rad]).
        x: Squared path velocity ``sd**2`` at the nodes, shape ``(N+1,)``, in [L^2/s^2].
        u: Path acceleration ``sdd`` per segment, shape ``(N,)``, in [L/s^2];
            ``x[i+1] = x[i] + 2 u[i] (s[i+1] - s[i])``.
        t: Time at the nodes from ``t[0] = 0``, shape ``(N+1,)``, in [s].
        x_ctrl: Upper boundary of the controllable set at the nodes, shape
            ``(N+1,)``: the largest ``x`` from which the end can still be reached.
        x_mvc: Admissible velocity curve (max ``x`` with a non-empty ``u``
            interval at the node, eq 14), shape ``(N+1,)``; may be ``inf``.
        metadata: JSON-compatible facts about how it was made (solver, settings).

    Example:
        >>> profile.duration, profile.sd(0.5), profile.s_at_time(0.1)
    """

    s: FloatArray
    x: FloatArray
    u: FloatArray
    t: FloatArray
    x_ctrl: FloatArray
    x_mvc: FloatArray
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        s = np.array(self.s, dtype=float)
        if s.ndim != 1 or s.size < 2:
            raise ShapeError(f"PathProfile.s must have shape (N+1,) with N >= 1, got {s.shape}")
        n = s.size
        shapes = {"x": (n,), "u": (n - 1,), "t": (n,), "x_ctrl": (n,), "x_mvc": (n,)}
        arrays = {"s": s}
        for name, shape in shapes.items():
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ShapeError(f"PathProfile.{name} must have shape {shape}, got {value.shape}")
            arrays[name] = value
        for name in ("s", "x", "u", "t"):
            if not np.all(np.isfinite(arrays[name])):
                raise ShapeError(f"PathProfile.{name} must be finite")
        for name in ("x_ctrl", "x_mvc"):
            if np.any(np.isnan(arrays[name])) or np.any(arrays[name] < 0):
                raise ShapeError(f"PathProfile.{name} must be >= 0 (inf allowed), not NaN")
        if not np.all(np.diff(s) > 0):
            raise ShapeError("PathProfile.s must be strictly increasing")
        if np.any(arrays["x"] < 0):
            raise ShapeError(f"PathProfile.x must be >= 0, got min {arrays['x'].min()}")
        if np.any(np.diff(arrays["t"]) < 0):
            raise ShapeError("PathProfile.t must be non-decreasing")
        for name, value in arrays.items():
            object.__setattr__(self, name, frozen(value))
        object.__setattr__(self, "metadata", types.MappingProxyType(dict(self.metadata)))
        object.__setattr__(self, "_h", frozen(np.diff(s)))

    # ------------------------------------------------------------------ basics
    @property
    def n_segments(self) -> int:
        """Number of grid segments N."""
        return self.u.size

    @property
    def duration(self) -> float:
        """Total time ``t_N - t_0``, in [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def s_range(self) -> tuple[float, float]:
        """``(s_0, s_N)``, in [L]."""
        return float(self.s[0]), float(self.s[-1])

    @property
    def sd_nodes(self) -> FloatArray:
        """Path velocity at the nodes, ``sqrt(x)``, shape ``(N+1,)``, in [L/s]."""
        return np.sqrt(self.x)

    def __repr__(self) -> str:
        return (
            f"PathProfile(N={self.n_segments}, s=[{self.s[0]:.4g}, {self.s[-1]:.4g}], "
            f"duration={self.duration:.6g} s)"
        )

    # ----------------------------------------------------------- s queries
    def _segment(self, s: npt.ArrayLike) -> tuple[FloatArray, np.ndarray, FloatArray]:
        """Return (s array, segment index, offset sigma = s - s_i), checking the range."""
        s_arr = np.asarray(s, dtype=float)
        lo, hi = self.s[0], self.s[-1]
        if np.any(np.isnan(s_arr)) or np.any(s_arr < lo) or np.any(s_arr > hi):
            bad = s_arr[np.isnan(s_arr) | (s_arr < lo) | (s_arr > hi)].ravel()[0]
            raise PathDomainError(
                f"s = {bad} is outside the profile's range [{lo}, {hi}]", s=float(bad)
            )
        idx = np.searchsorted(self.s, s_arr, side="right") - 1
        idx = np.clip(idx, 0, self.n_segments - 1)
        return s_arr, idx, s_arr - self.s[idx]

    def x_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return ``x = sd**2`` at ``s`` (linear within a segment), in [L^2/s^2]."""
        _, i, sigma = self._segment(s)
        return np.maximum(self.x[i] + 2.0 * self.u[i] * sigma, 0.0)

    def sd(self, s: npt.ArrayLike) -> FloatArray:
        """Return the nominal path velocity ``sd_n(s) = sqrt(x(s))``, in [L/s].

        Args:
            s: Path parameter(s) within :attr:`s_range`, any shape, in [L].

        Raises:
            PathDomainError: If an ``s`` lies outside the grid.
        """
        return np.sqrt(self.x_at(s))

    def sdd(self, s: npt.ArrayLike) -> FloatArray:
        """Return the nominal path acceleration ``sdd_n(s)`` (``u`` of the segment), in [L/s^2].

        Within ``[s_i, s_{i+1})`` it is ``u[i]``; ``s_N`` belongs to the last segment.
        """
        _, i, _ = self._segment(s)
        return self.u[i]

    def sd_controllable(self, s: npt.ArrayLike) -> FloatArray:
        """Return the controllable boundary ``sqrt(x_ctrl(s))``, in [L/s].

        ``x_ctrl`` and ``x_mvc`` are interpolated linearly in ``x`` and the
        smaller one is used, so the result never exceeds the admissible curve.
        """
        _, i, sigma = self._segment(s)
        w = sigma / self._h[i]
        ctrl = _lerp(self.x_ctrl[i], self.x_ctrl[i + 1], w)
        mvc = _lerp(self.x_mvc[i], self.x_mvc[i + 1], w)
        return np.sqrt(np.maximum(np.minimum(ctrl, mvc), 0.0))

    def time_at(self, s: npt.ArrayLike) -> FloatArray:
        """Return the time at which the motion passes ``s``, in [s].

        Exact for constant ``u`` in a segment: ``t_i + 2 sigma / (sqrt(x_i) + sqrt(x(s)))``.
        """
        _, i, sigma = self._segment(s)
        x_s = np.maximum(self.x[i] + 2.0 * self.u[i] * sigma, 0.0)
        den = np.sqrt(self.x[i]) + np.sqrt(x_s)
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(sigma > 0, 2.0 * sigma / den, 0.0)
        return self.t[i] + dt

    def s_at_time(self, t: npt.ArrayLike) -> FloatArray:
        """Return ``s(t)`` (quadratic in time within a segment), in [L].

        Times before 0 or after :attr:`duration` are clipped to the ends (the
        motion rests there when ``sd`` is 0 at the end).

        Args:
            t: Time(s), any shape, in [s].
        """
        i, tau = self._time_segment(t)
        sd_i = np.sqrt(self.x[i])
        sigma = tau * (sd_i + 0.5 * self.u[i] * tau)
        sigma = np.clip(sigma, 0.0, self._h[i])
        return self.s[i] + sigma

    def _time_segment(self, t: npt.ArrayLike) -> tuple[np.ndarray, FloatArray]:
        t_arr = np.asarray(t, dtype=float)
        if np.any(np.isnan(t_arr)):
            raise ValueError("time must not be NaN")
        t_arr = np.clip(t_arr, self.t[0], self.t[-1])
        i = np.searchsorted(self.t, t_arr, side="right") - 1
        i = np.clip(i, 0, self.n_segments - 1)
        return i, t_arr - self.t[i]

    def sample(self, rate_hz: float) -> ProfileSamples:
        """Sample the motion at a fixed time step ``1 / rate_hz``.

        Args:
            rate_hz: Sampling rate ``> 0``, in [Hz].

        Returns:
            ``(t, s, sd, sdd)`` at ``t_k = k / rate_hz`` for every ``t_k <= duration``
            (``t_0 = 0``; the end is included only when the duration is a whole
            number of steps).
        """
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive and finite, got {rate_hz}")
        count = int(np.floor(self.duration * rate_hz * (1.0 + 1e-12))) + 1
        return self.sample_at(np.arange(count, dtype=float) / rate_hz)

    def sample_at(self, t: npt.ArrayLike) -> ProfileSamples:
        """The motion ``(t, s, sd, sdd)`` at the given times, in ``[0, duration]``.

        Raises:
            ValueError: If a time is not finite or lies outside ``[0, duration]``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.size and not (np.all(np.isfinite(t)) and t.min() >= 0.0
                           and t.max() <= self.duration * (1.0 + 1e-12)):
            raise ValueError(f"sample times must lie in [0, {self.duration:.6g}] s, got "
                             f"[{t.min():.6g}, {t.max():.6g}]")
        i, tau = self._time_segment(t)
        sd_i = np.sqrt(self.x[i])
        u = self.u[i]
        sigma = np.clip(tau * (sd_i + 0.5 * u * tau), 0.0, self._h[i])
        sd = np.maximum(sd_i + u * tau, 0.0)
        return ProfileSamples(t, self.s[i] + sigma, sd, u.copy())

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the profile to an ``.npz`` file (exact round trip with :meth:`load`).

        Args:
            path: Target file; ``.npz`` is appended if the name lacks it (as numpy does).

        Returns:
            The file written.

        Raises:
            TypeError: If the metadata is not JSON-serialisable.
            ConfigError: If the folder is missing or the write fails.
        """
        try:
            meta = json.dumps(dict(self.metadata), allow_nan=True)
        except TypeError as exc:
            raise TypeError(f"PathProfile.metadata must be JSON-serialisable: {exc}") from exc
        from pathtrack._files import write_npz

        target = Path(path)
        if target.suffix != ".npz":  # numpy's rule, kept: the name gets .npz
            target = target.with_name(target.name + ".npz")
        write_npz(
            target,
            format=np.array(_FORMAT),
            format_version=np.array(_VERSION),
            metadata=np.array(meta),
            **{name: getattr(self, name) for name in _ARRAYS},
        )
        return target

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PathProfile:
        """Read a profile written by :meth:`save`.

        Raises:
            FileNotFoundError: If there is no such file.
            ProfileFileError: If the file is not a saved profile.
        """
        contents = read_archive(
            path, kind="PathProfile", writer="PathProfile.save", format_key="format",
            format_value=_FORMAT, version_key="format_version", version=_VERSION,
            required=(*_ARRAYS, "metadata"), error=ProfileFileError,
        )
        try:
            metadata = json.loads(str(contents["metadata"]))
            return cls(**{name: contents[name] for name in _ARRAYS}, metadata=metadata)
        except (ShapeError, ValueError) as exc:
            raise ProfileFileError(f"{os.fspath(path)!r} holds an invalid profile: {exc}") from exc
