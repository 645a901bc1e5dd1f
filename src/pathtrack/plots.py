"""Figures in the manner of the paper's Figs. 3-4 and 7-10, written as PNG files.

Everything here takes plain arrays and writes files through matplotlib's
object API (no pyplot state, Agg canvas), so it runs headless and nothing
flows back into the numerics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink")


def _save(fig: Figure, path: str | Path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=120)
    return path


def _label(ax: Any, xlabel: str, ylabel: str, title: str) -> None:
    """Axis labels, title, light grid and legend of a one-panel figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def plot_path(
    desired: npt.ArrayLike,
    path: str | Path,
    *,
    traces: Mapping[str, npt.ArrayLike] | None = None,
    title: str = "Desired path",
    unit_scale: float = 1.0,
    unit: str = "m",
) -> Path:
    """Plot the desired path and tool traces in the operational xy plane (Figs. 3, 7, 9).

    Args:
        desired: Points of the desired path, shape ``(K, >=2)``, in [m].
        path: Output PNG file.
        traces: Named tool traces, each shape ``(K_i, >=2)``, in [m].
        title: Figure title.
        unit_scale: Factor applied to every coordinate (1000 for mm).
        unit: Axis unit label.
    """
    desired = np.asarray(desired, dtype=float) * unit_scale
    fig = Figure(figsize=(5.0, 5.0))
    ax = fig.add_subplot()
    ax.plot(desired[:, 0], desired[:, 1], color="0.6", lw=3, label="desired path")
    for k, (name, trace) in enumerate((traces or {}).items()):
        trace = np.asarray(trace, dtype=float) * unit_scale
        ax.plot(trace[:, 0], trace[:, 1], color=_COLORS[k % len(_COLORS)], lw=1.2, label=name)
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, f"x [{unit}]", f"y [{unit}]", title)
    return _save(fig, path)


def plot_path_velocity(
    curves: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]],
    path: str | Path,
    *,
    s_unit: str = "rad",
    title: str = "Path velocity",
    styles: Mapping[str, Mapping[str, object]] | None = None,
) -> Path:
    """Plot path velocities against s (Figs. 4(a), 8(a), 10(a)).

    Args:
        curves: Named ``(s, sd)`` pairs, e.g. the plan, the admissible
            velocity curve, the controllable boundary, a tracked run.
        path: Output PNG file.
        s_unit: Unit of s.
        title: Figure title.
        styles: Optional matplotlib keyword arguments per curve name.
    """
    fig = Figure(figsize=(6.4, 3.6))
    ax = fig.add_subplot()
    top = 0.0
    for k, (name, (s, sd)) in enumerate(curves.items()):
        s = np.asarray(s, dtype=float)
        sd = np.asarray(sd, dtype=float)
        style = {"color": _COLORS[k % len(_COLORS)], "lw": 1.4}
        style.update((styles or {}).get(name, {}))
        ax.plot(s, sd, label=name, **style)
        finite = sd[np.isfinite(sd)]
        if finite.size and name.startswith(("plan", "nominal", "tracked", "proposed")):
            top = max(top, float(finite.max()))
    if top > 0:
        ax.set_ylim(0, 1.6 * top)
    _label(ax, f"s [{s_unit}]", f"ds/dt [{s_unit}/s]", title)
    return _save(fig, path)


def plot_torques(
    t: npt.ArrayLike,
    tau: npt.ArrayLike,
    tau_min: npt.ArrayLike,
    tau_max: npt.ArrayLike,
    path: str | Path,
    *,
    joint_names: Sequence[str] | None = None,
    title: str = "Joint torques",
) -> Path:
    """Plot each joint's torque against time with its limits (Figs. 4(b)-(c), 8, 10).

    Args:
        t: Times, shape ``(K,)``, in [s].
        tau: Torques, shape ``(K, nv)``, in [N m].
        tau_min: Lower limits, shape ``(nv,)``.
        tau_max: Upper limits, shape ``(nv,)``.
        path: Output PNG file.
        joint_names: Names for the panel titles.
        title: Figure title.
    """
    t = np.asarray(t, dtype=float)
    tau = np.asarray(tau, dtype=float)
    nv = tau.shape[1]
    names = list(joint_names) if joint_names is not None else [f"joint {k + 1}" for k in range(nv)]
    fig = Figure(figsize=(6.4, 1.9 * nv + 0.6))
    axes = fig.subplots(nv, 1, sharex=True, squeeze=False)[:, 0]
    for k, ax in enumerate(axes):
        ax.plot(t, tau[:, k], color=_COLORS[k % len(_COLORS)], lw=1.2)
        for limit in (np.asarray(tau_min)[k], np.asarray(tau_max)[k]):
            ax.axhline(limit, color="k", ls="--", lw=0.8)
        span = float(np.asarray(tau_max)[k] - np.asarray(tau_min)[k])
        ax.set_ylim(np.asarray(tau_min)[k] - 0.15 * span, np.asarray(tau_max)[k] + 0.15 * span)
        ax.set_ylabel(f"{names[k]}\n[N m]", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    return _save(fig, path)
