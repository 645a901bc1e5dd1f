"""Minimum-time path parameterisation on a grid (Section III), robot-independent.

Arrays in, :class:`~pathtrack.planning.profile.PathProfile` out. The input is a
grid ``s_0 < ... < s_N`` and :class:`~pathtrack.planning.constraints.PathInequalities`
``lower <= a u + b x <= upper`` per node (eq 13 with ``u = sdd``, ``x = sd**2``).

Discretisation (exact; TOPP-RA's "interpolation" scheme): ``x`` is linear in
``s`` and ``u`` constant on each segment ``[s_i, s_{i+1}]``, ``h_i = s_{i+1} - s_i``,

.. math::
    x_{i+1} = x_i + 2 h_i u_i, \\qquad 0 \\le x_i \\le x^{\\max}_i,

and the rows of node ``i`` hold at ``(u_i, x_i)`` *and* the rows of node
``i+1`` at ``(u_i, x_{i+1})`` -- both ends of every segment, so the limits also
hold at the ends of each constant-``u`` piece. Node 0 is checked with ``u_0``
only and node ``N`` with ``u_{N-1}`` only.

The algorithm is the reachability form of the max-acceleration /
max-deceleration switching of Bobrow, Shin-McKay and Pfeiffer-Johanni (cf.
Pham and Pham 2018):

1. Admissible velocity curve ``x_mvc[i]``: the largest ``x`` at node ``i`` for
   which the rows of node ``i`` leave a non-empty ``u`` interval (eq 14).
2. Backward pass: the controllable sets ``K_i = [x_lo[i], x_ctrl[i]]``, the
   ``x_i`` from which some admissible ``u_i, ..., u_{N-1}`` ends exactly at
   ``x_N = sd_end**2``. ``x_ctrl`` is the max-deceleration envelope under the
   admissible curve.
3. Forward pass: from ``x_0 = sd_start**2`` take the largest admissible ``u_i``
   that keeps ``x_{i+1}`` in ``K_{i+1}`` (max acceleration until the envelope,
   then along it). This greedy choice maximises every ``x_i`` -- hence gives the
   minimum time ``sum 2 h_i / (sqrt(x_i) + sqrt(x_{i+1}))`` -- whenever
   ``x + 2 h u_max(x)`` increases with ``x`` at the active limit, which holds
   on all but very coarse grids and the nodes next to zero-inertia points.
   Where it falls steeply instead (``d x_{i+1} / d x_i < -1``: a tiny
   ``coef_u``) the pass lowers ``x_i`` within its reachable range to the point
   that maximises ``x_i + x_{i+1}`` (a plain greedy pass, such as toppra's,
   loses time there and on coarse grids can even stop: ``sd = 0`` at both ends
   of a segment). If such a stop remains although the limits allow motion, the
   solve is repeated with a small lower bound on ``x`` at that node. The
   profile's ``metadata["non_monotone_stages"]`` counts the stages where the
   active limit still decreases with ``x_i`` (only there can the profile be
   slower than the discrete optimum).

Each stage is a two-variable LP whose feasible ``x`` is an intersection of
half-lines; everything that does not depend on the pass is computed for all
nodes at once with numpy (:mod:`pathtrack.planning._lp2`), and each pass step
evaluates a handful of precomputed lines with plain floats.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import InfeasiblePathError, LimitsError
from pathtrack.planning._lp2 import lower_end, upper_end
from pathtrack.planning._passes import _backward, _forward, _general_step
from pathtrack.planning._tables import (
    X_RTOL,
    _node_ranges,
    _node_rows,
    _Problem,
    _raise,
    _stages,
)
from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.profile import PathProfile

__all__ = [
    "admissible_velocity_curve",
    "constraint_violation",
    "controllable_boundary",
    "controllable_sets",
    "node_times",
    "solve_topp",
]


# --------------------------------------------------------------------------- API
def _boundary(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be a finite path velocity >= 0, got {value}")
    return v * v


def _prepare(s, constraints, x_max):
    prob = _Problem.build(s, constraints, x_max)
    x_mvc_lo, x_mvc = _node_ranges(prob)
    return prob, x_mvc_lo, x_mvc


def _check_end(prob: _Problem, x_end: float, x_mvc_lo: FloatArray, x_mvc: FloatArray) -> None:
    N = prob.N
    if x_end > x_mvc[N] * (1 + X_RTOL) or x_end < x_mvc_lo[N] * (1 - X_RTOL):
        rows = _node_rows(prob).take(np.array([N]))
        res = upper_end(rows) if x_end > x_mvc[N] else lower_end(rows, np.zeros(1))
        items = [(N, int(j)) for j in (*res.pair[0], res.w_row[0]) if j >= 0]
        _raise(
            prob,
            N,
            f"sd_end = {math.sqrt(x_end):.6g} is outside the admissible range "
            f"[{math.sqrt(x_mvc_lo[N]):.6g}, {math.sqrt(x_mvc[N]):.6g}] of the last node",
            items,
        )


def admissible_velocity_curve(
    s: npt.ArrayLike, constraints: PathInequalities, *, x_max: npt.ArrayLike | None = None
) -> FloatArray:
    """Return the admissible velocity curve ``x_mvc`` (eq 14), shape ``(N+1,)``.

    ``x_mvc[i]`` is the largest ``x = sd**2`` at node ``i`` for which the rows
    of node ``i`` (and ``x <= x_max[i]``) leave a non-empty interval of
    ``u = sdd``; ``inf`` where nothing bounds ``x``.

    Args:
        s: Grid, shape ``(N+1,)``, strictly increasing, in [L].
        constraints: Rows on the same nodes.
        x_max: Optional velocity-limit curve, broadcastable to ``(N+1,)``, in [L^2/s^2].

    Raises:
        InfeasiblePathError: At the first node with no admissible ``(u, x)``.
    """
    return _prepare(s, constraints, x_max)[2]


def controllable_sets(
    s: npt.ArrayLike,
    constraints: PathInequalities,
    *,
    x_max: npt.ArrayLike | None = None,
    sd_end: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Return the controllable sets ``K_i = [x_lo[i], x_hi[i]]`` of the discretisation.

    ``x_hi[i]`` (the profile's ``x_ctrl``) is the largest ``x_i`` from which
    admissible ``u_i, ..., u_{N-1}`` reach ``x_N = sd_end**2`` exactly.

    Returns:
        ``(x_lo, x_hi)``, shape ``(N+1,)`` each, in [L^2/s^2].
    """
    prob, x_mvc_lo, x_mvc = _prepare(s, constraints, x_max)
    x_end = _boundary("sd_end", sd_end)
    _check_end(prob, x_end, x_mvc_lo, x_mvc)
    st = _stages(prob, x_mvc, x_mvc_lo)
    return _backward(prob, st, x_end)


def controllable_boundary(
    s: npt.ArrayLike,
    constraints: PathInequalities,
    *,
    x_max: npt.ArrayLike | None = None,
    sd_end: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Return ``(x_ctrl, x_mvc)``: the controllable upper boundary and the admissible curve.

    What a controller's speed law needs to stay controllable, from one
    preparation of the problem (:func:`controllable_sets` and
    :func:`admissible_velocity_curve` together), shape ``(N+1,)`` each.
    """
    prob, x_mvc_lo, x_mvc = _prepare(s, constraints, x_max)
    x_end = _boundary("sd_end", sd_end)
    _check_end(prob, x_end, x_mvc_lo, x_mvc)
    _, KU = _backward(prob, _stages(prob, x_mvc, x_mvc_lo), x_end)
    return KU, x_mvc


def _solve(prob: _Problem, x_mvc, x_mvc_lo, x_start: float, x_end: float):
    """Backward and forward pass: (x, u, KU, non-monotone count, stall segment or None)."""
    st = _stages(prob, x_mvc, x_mvc_lo)
    KL, KU = _backward(prob, st, x_end)
    if x_start > KU[0] * (1 + X_RTOL) or x_start < KL[0] * (1 - X_RTOL):
        *_, up_rows, low_rows, _ = _general_step(st, 0, float(KL[1]), float(KU[1]))
        too_fast = x_start > KU[0]
        bound = KU[0] if too_fast else KL[0]
        _raise(
            prob,
            0,
            f"sd_start = {math.sqrt(x_start):.6g} is {'above' if too_fast else 'below'} "
            f"the controllable {'maximum' if too_fast else 'minimum'} {math.sqrt(bound):.6g}",
            [st.node_of(j, 0) for j in (up_rows if too_fast else low_rows)],
        )
    x_start = min(max(x_start, KL[0]), KU[0])
    x, u, non_monotone = _forward(st, prob.h, KL, KU, x_start)
    if not np.all(np.isfinite(x)):
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise LimitsError(
            f"nothing bounds the path velocity at s = {prob.s[i]:.6g} (node {i}): "
            "add a velocity limit (x_max or velocity rows)"
        )
    stall = np.flatnonzero((x[:-1] == 0) & (x[1:] == 0))
    if stall.size:
        i = int(stall[0])
        rows = [int(j) for j in (*st.hi.pair[i], st.hi.w_row[i]) if j >= 0]
        return x, u, KU, non_monotone, (i, [st.node_of(j, i) for j in rows])
    return x, u, KU, non_monotone, None


def _recover_from_stall(prob, x_mvc, x_mvc_lo, x_start, x_end, KU, stall):
    """Retry with ``x >= delta`` at a node of a segment the greedy pass left at rest.

    On coarse grids the greedy pass can end up at ``x = 0`` at both ends of a
    segment (infinite time) although other motions keep moving. Requiring a
    small positive ``x`` at one of the two nodes (``x_ctrl / 4``, then 4 times
    less each try, down to ``4**-12 x_ctrl``) finds such a motion when there is
    one; if none of these bounds is feasible the limits force the stop and the
    error is raised.
    """
    i, rows = stall
    first = (i, rows)
    xmin = np.array(prob.xmin)
    for _ in range(4 * prob.N + 4):
        node = i + 1 if i + 1 < prob.N and KU[i + 1] > 0 else i
        if node == 0 or node == prob.N or not KU[node] > 0:
            break
        for level in range(1, 13):
            trial = xmin.copy()
            trial[node] = max(trial[node], KU[node] * 4.0**-level)
            try:
                x, u, _, non_monotone, stall = _solve(
                    dataclasses.replace(prob, xmin=trial), x_mvc, x_mvc_lo, x_start, x_end
                )
            except InfeasiblePathError:
                continue
            xmin = trial
            break
        else:
            break
        if stall is None:
            return x, u, non_monotone
        i, _ = stall
    i, rows = first
    _raise(
        prob,
        i,
        f"the limits force sd = 0 on the whole segment [{prob.s[i]:.6g}, "
        f"{prob.s[i + 1]:.6g}] (infinite time: with constant sdd on a segment, sd = 0 "
        "at both ends means no motion; a grid of one segment cannot go from rest to rest)",
        rows,
    )
    raise AssertionError  # pragma: no cover


def solve_topp(
    s: npt.ArrayLike,
    constraints: PathInequalities,
    *,
    x_max: npt.ArrayLike | None = None,
    sd_start: float = 0.0,
    sd_end: float = 0.0,
) -> PathProfile:
    """Compute the minimum-time profile on the grid (see the module docstring).

    Args:
        s: Grid ``s_0 < ... < s_N``, shape ``(N+1,)``, in [L] (the path's unit).
        constraints: ``lower <= coef_u u + coef_x x <= upper`` per node, each ``(N+1, k)``.
        x_max: Optional velocity-limit curve ``x <= x_max`` per node, broadcastable
            to ``(N+1,)``, in [L^2/s^2]; ``inf`` where there is none.
        sd_start: Path velocity at ``s_0``, ``>= 0``, in [L/s].
        sd_end: Path velocity at ``s_N``, ``>= 0``, in [L/s].

    Returns:
        The profile: ``x`` at the nodes, ``u`` per segment, node times, ``x_ctrl``
        (controllable upper boundary) and ``x_mvc`` (admissible curve). Given
        ``x_max``, its ``metadata["x_max"]`` holds that curve alone (a list of
        N+1 floats), for a later boundary on other constraint rows.

    Raises:
        InfeasiblePathError: If no motion satisfies the limits, naming the ``s``,
            node and row (``joint``) where it fails (a row that cannot hold at
            rest, a segment whose two ends conflict, a boundary velocity outside
            the controllable set, or limits that pin ``sd = 0`` on a segment).
        LimitsError: If nothing bounds ``sd`` on some stretch (unbounded speed).
        ShapeError: On inconsistent shapes, a non-increasing grid or a negative ``x_max``.
        ValueError: If ``sd_start`` or ``sd_end`` is negative or not finite.
        TypeError: If ``constraints`` is not a :class:`PathInequalities`.

    Example:
        >>> profile = solve_topp(s, PathInequalities.from_affine(a, b, c, tau_min, tau_max))
    """
    prob, x_mvc_lo, x_mvc = _prepare(s, constraints, x_max)
    x_start = _boundary("sd_start", sd_start)
    x_end = _boundary("sd_end", sd_end)
    _check_end(prob, x_end, x_mvc_lo, x_mvc)
    x, u, KU, non_monotone, stall = _solve(prob, x_mvc, x_mvc_lo, x_start, x_end)
    recovered = stall is not None
    if recovered:
        x, u, non_monotone = _recover_from_stall(prob, x_mvc, x_mvc_lo, x_start, x_end, KU, stall)
    t = node_times(prob.s, x)
    metadata = {
        "solver": "pathtrack.planning.topp",
        "discretization": "interpolation",
        "sd_start": float(sd_start),
        "sd_end": float(sd_end),
        "row_names": list(prob.names),
        "has_x_max": x_max is not None,
        **({"x_max": prob.xmax.tolist()} if x_max is not None else {}),
        "non_monotone_stages": non_monotone,
        "stop_avoided": recovered,
    }
    return PathProfile(prob.s, x, u, t, np.maximum(KU, x), x_mvc, metadata)


def node_times(s: npt.ArrayLike, x: npt.ArrayLike) -> FloatArray:
    """Return the node times ``t_0 = 0``, ``t_{i+1} - t_i = 2 h_i / (sqrt(x_i) + sqrt(x_{i+1}))``.

    Args:
        s: Grid, shape ``(N+1,)``, in [L].
        x: Squared path velocity at the nodes, shape ``(N+1,)``, in [L^2/s^2].

    Returns:
        Times, shape ``(N+1,)``, in [s] (``inf`` after a segment with ``x = 0`` at both ends).
    """
    s = np.asarray(s, dtype=float)
    sd = np.sqrt(np.maximum(np.asarray(x, dtype=float), 0.0))
    with np.errstate(divide="ignore"):
        dt = 2.0 * np.diff(s) / (sd[:-1] + sd[1:])
    return np.concatenate([[0.0], np.cumsum(dt)])


def constraint_violation(
    s: npt.ArrayLike,
    constraints: PathInequalities,
    x: npt.ArrayLike,
    u: npt.ArrayLike,
    *,
    x_max: npt.ArrayLike | None = None,
) -> float:
    """Return the largest relative violation of the discretised limits by ``(x, u)``.

    Checks node ``i`` rows at ``(u_i, x_i)`` for ``i < N`` and at
    ``(u_{i-1}, x_i)`` for ``i > 0``, ``x >= 0``, ``x <= x_max`` and
    ``x_{i+1} = x_i + 2 h_i u_i``. Each row's violation is divided by
    ``max(1, |a u|, |b x|, |bound|)``.

    Returns:
        0 if every limit holds, else the worst relative excess.
    """
    A, B = constraints.coef_u, constraints.coef_x
    L, U = constraints.lower, constraints.upper
    s = np.asarray(s, dtype=float)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    worst = 0.0
    for nodes, uu in ((slice(0, -1), u), (slice(1, None), u)):
        au = A[nodes] * uu[:, None]
        bx = B[nodes] * x[nodes, None]
        val = au + bx
        with np.errstate(invalid="ignore"):
            scale = np.maximum.reduce(
                [np.ones_like(val), np.abs(au), np.abs(bx),
                 np.where(np.isfinite(L[nodes]), np.abs(L[nodes]), 0.0),
                 np.where(np.isfinite(U[nodes]), np.abs(U[nodes]), 0.0)]
            )  # fmt: skip
        excess = np.maximum(L[nodes] - val, val - U[nodes])
        if excess.size:
            worst = max(worst, float(np.max(excess / scale)))
    worst = max(worst, float(np.max(-x / np.maximum(1.0, np.abs(x)))))
    if x_max is not None:
        xm = np.broadcast_to(np.asarray(x_max, dtype=float), x.shape)
        worst = max(worst, float(np.max((x - xm) / np.maximum(1.0, np.abs(xm)))))
    step = x[:-1] + 2.0 * np.diff(s) * u - x[1:]
    worst = max(worst, float(np.max(np.abs(step) / np.maximum(1.0, np.abs(x[1:])))))
    return max(worst, 0.0)
