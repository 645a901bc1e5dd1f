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

from pathtrack._optional import require

require("plots")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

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


def plot_paths_side_by_side(
    desired: npt.ArrayLike,
    traces: Mapping[str, npt.ArrayLike],
    path: str | Path,
    *,
    title: str,
    unit_scale: float = 1.0,
    unit: str = "m",
) -> Path:
    """One panel per tool trace, each over the desired path, on the same axes limits
    (the paper's Figs. 7 and 9: (a) proposed method, (b) conventional method)."""
    desired = np.asarray(desired, dtype=float) * unit_scale
    scaled = {name: np.asarray(t, dtype=float) * unit_scale for name, t in traces.items()}
    count = max(len(scaled), 1)
    fig = Figure(figsize=(4.6 * count, 5.0))
    axes = fig.subplots(1, count, squeeze=False)[0]
    points = np.concatenate([desired[:, :2], *(t[:, :2] for t in scaled.values())])
    points = points[np.all(np.isfinite(points), axis=1)]
    low, high = points.min(axis=0), points.max(axis=0)
    half = 0.55 * float(np.max(high - low)) or 1.0
    middle = 0.5 * (low + high)
    for k, (ax, (name, trace)) in enumerate(zip(axes, scaled.items(), strict=False)):
        ax.plot(desired[:, 0], desired[:, 1], color="0.6", lw=3, label="desired path")
        ax.plot(trace[:, 0], trace[:, 1], color=_COLORS[k % len(_COLORS)], lw=1.2,
                label="tool")
        ax.set_xlim(middle[0] - half, middle[0] + half)  # the same square in each panel
        ax.set_ylim(middle[1] - half, middle[1] + half)
        ax.set_aspect("equal", adjustable="box")
        _label(ax, f"x [{unit}]", f"y [{unit}]", name)
    fig.suptitle(title)
    return _save(fig, path)


def plot_torque_series(
    series: Mapping[str, tuple[npt.ArrayLike, npt.ArrayLike]],
    tau_min: npt.ArrayLike,
    tau_max: npt.ArrayLike,
    path: str | Path,
    *,
    joint_names: Sequence[str] | None = None,
    title: str = "Joint torques",
    panels: str = "bc",
) -> Path:
    """Plot each joint's torque of several runs against time, one panel per joint, with
    its limits (Figs. 8 and 10 (b)-(c), the conventional controller beside the proposed).

    Args:
        series: Named ``(t, tau)``: times ``(K,)`` in [s], torques ``(K, nv)`` in [N m].
        tau_min, tau_max: Limits, shape ``(nv,)``.
        path: Output PNG file.
        joint_names: Names for the panels.
        title: Figure title.
        panels: Letters of the panels, as the paper labels them (``"bc"``).
    """
    items = [(name, np.asarray(t, dtype=float), np.asarray(tau, dtype=float))
             for name, (t, tau) in series.items()]
    nv = items[0][2].shape[1]
    names = list(joint_names) if joint_names is not None else [f"joint {k + 1}" for k in range(nv)]
    fig = Figure(figsize=(7.2, 2.3 * nv + 0.8))
    axes = fig.subplots(nv, 1, sharex=True, squeeze=False)[:, 0]
    lo, hi = np.asarray(tau_min, dtype=float), np.asarray(tau_max, dtype=float)
    for k, ax in enumerate(axes):
        for c, (name, t, tau) in enumerate(items):
            ax.plot(t, tau[:, k], color=_COLORS[c % len(_COLORS)], lw=1.2, label=name)
        for limit in (lo[k], hi[k]):
            ax.axhline(limit, color="k", ls="--", lw=0.8)
        span = float(hi[k] - lo[k])
        ax.set_ylim(lo[k] - 0.15 * span, hi[k] + 0.15 * span)
        letter = f"({panels[k]}) " if k < len(panels) else ""
        ax.set_ylabel(f"{letter}{names[k]} [N m]", fontsize=10)
        ax.tick_params(labelsize=9)
        ax.grid(True, alpha=0.3)
        if len(items) > 1 and k == 0:
            ax.legend(loc="upper right", fontsize=9)
    axes[-1].set_xlabel("t [s]", fontsize=10)
    axes[0].set_title(title)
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
    panels: str = "",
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
        panels: Letters of the panels (``"bc"`` for Fig. 4(b)-(c)), or none.
    """
    return plot_torque_series({"torque": (t, tau)}, tau_min, tau_max, path,
                              joint_names=joint_names, title=title, panels=panels)
