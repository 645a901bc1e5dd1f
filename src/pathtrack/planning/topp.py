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
   ``x + 2 h u_max(x)`` increases with ``x``, which holds on all but very
   coarse grids.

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
from pathtrack.exceptions import InfeasiblePathError, LimitsError, ShapeError
from pathtrack.planning._lp2 import Rows, UpperEnd, lower_end, upper_end
from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.profile import PathProfile

__all__ = [
    "admissible_velocity_curve",
    "constraint_violation",
    "controllable_sets",
    "node_times",
    "solve_topp",
]

#: A coefficient of ``u`` below this fraction of its row's largest one is zero.
SNAP = 1e-12
#: Relative slack accepted when comparing x values (rounding only).
X_RTOL = 1e-9


# --------------------------------------------------------------------------- problem
@dataclasses.dataclass
class _Problem:
    s: FloatArray  # (N+1,)
    h: FloatArray  # (N,)
    A: FloatArray  # (N+1, k)
    B: FloatArray  # (N+1, k)
    L: FloatArray  # (N+1, k)
    U: FloatArray  # (N+1, k)
    xmax: FloatArray  # (N+1,)
    names: tuple[str, ...]

    @property
    def N(self) -> int:
        return self.h.size

    @property
    def k(self) -> int:
        return self.A.shape[1]

    @classmethod
    def build(
        cls, s: npt.ArrayLike, constraints: PathInequalities, x_max: npt.ArrayLike | None
    ) -> _Problem:
        if not isinstance(constraints, PathInequalities):
            raise TypeError(
                f"constraints must be a PathInequalities, got {type(constraints).__name__}"
            )
        grid = np.array(s, dtype=float)
        n = constraints.n_nodes
        if grid.shape != (n,):
            raise ShapeError(
                f"grid s must have shape ({n},) like the constraints' nodes, got {grid.shape}"
            )
        if not np.all(np.isfinite(grid)):
            raise ShapeError("grid s must be finite")
        h = np.diff(grid)
        if not np.all(h > 0):
            i = int(np.flatnonzero(~(h > 0))[0])
            raise ShapeError(
                f"grid s must be strictly increasing, got s[{i}] = {grid[i]} >= "
                f"s[{i + 1}] = {grid[i + 1]}"
            )
        if x_max is None:
            xmax = np.full(n, np.inf)
        else:
            xmax = np.array(np.broadcast_to(np.asarray(x_max, dtype=float), (n,)))
            if np.any(np.isnan(xmax)) or np.any(xmax < 0):
                raise ShapeError(f"x_max must be >= 0 (inf allowed), got min {np.min(xmax)}")
        A = np.array(constraints.coef_u)
        col = np.abs(A).max(axis=0, initial=0.0)
        A[np.abs(A) <= SNAP * col] = 0.0
        return cls(
            grid,
            h,
            A,
            np.array(constraints.coef_x),
            np.array(constraints.lower),
            np.array(constraints.upper),
            xmax,
            constraints.row_names,
        )

    def rest_ok(self) -> np.ndarray:
        """(N+1,) True where u = 0, x = 0 satisfies every row of the node."""
        return np.all((self.L <= 0) & (self.U >= 0), axis=1)


def _row_desc(prob: _Problem, node: int, j: int) -> str:
    """Describe row ``j`` (or ``x_max`` for ``j == k``) of node ``node``."""
    if j >= prob.k:
        return f"x_max[{node}] = {prob.xmax[node]:.6g}"
    return (
        f"'{prob.names[j]}' at s = {prob.s[node]:.6g}: {prob.A[node, j]:.6g} sdd "
        f"+ {prob.B[node, j]:.6g} sd^2 in [{prob.L[node, j]:.6g}, {prob.U[node, j]:.6g}]"
    )


def _pick(prob: _Problem, items: list[tuple[int, int]]) -> tuple[int, int] | None:
    """Choose the row to blame among (node, row) items: rest-violating rows first."""
    real = [(n, j) for n, j in items if j < prob.k]
    for n, j in real:
        if prob.L[n, j] > 0 or prob.U[n, j] < 0:
            return n, j
    if real:
        return real[0]
    return items[0] if items else None


def _raise(prob: _Problem, where: int, what: str, items: list[tuple[int, int]]) -> None:
    items = list(dict.fromkeys(items))
    chosen = _pick(prob, items)
    joint = None
    if chosen is not None:
        joint = prob.names[chosen[1]] if chosen[1] < prob.k else "x_max"
    rows = "; ".join(_row_desc(prob, n, j) for n, j in items) or "no row identified"
    raise InfeasiblePathError(
        f"infeasible path at s = {prob.s[where]:.6g} (node {where}): {what}. "
        f"Limiting: {rows}",
        s=float(prob.s[where]),
        s_index=int(where),
        joint=joint,
    )


# --------------------------------------------------------------------------- nodes
def _node_rows(prob: _Problem) -> Rows:
    n = prob.N + 1
    zero, one = np.zeros((n, 1)), np.ones((n, 1))
    return Rows.normalised(
        np.hstack([prob.A, zero]),
        np.hstack([prob.B, one]),
        np.hstack([prob.L, zero]),
        np.hstack([prob.U, prob.xmax[:, None]]),
    )


def _node_ranges(prob: _Problem) -> tuple[FloatArray, FloatArray]:
    """Admissible x interval per node, eq (14): (x_mvc_lo, x_mvc); raise where empty."""
    rows = _node_rows(prob)
    n = prob.N + 1
    hi = upper_end(rows)
    # Where u = 0, x = 0 is admissible the lower end is 0; elsewhere solve for it.
    x_lo = np.zeros(n)
    empty = hi.empty.copy()
    lo_pair = np.full((n, 3), -1, dtype=np.intp)
    need = np.flatnonzero(~prob.rest_ok() & ~empty)
    if need.size:
        lo = lower_end(rows.take(need), np.zeros(need.size))
        x_lo[need] = np.maximum(lo.w, 0.0)
        empty[need] |= lo.empty | (lo.w > hi.w[need] * (1 + X_RTOL) + 1e-300)
        lo_pair[need, :2] = lo.pair
        lo_pair[need, 2] = lo.w_row
    if empty.any():
        i = int(np.flatnonzero(empty)[0])
        items = [(i, int(j)) for j in (*hi.pair[i], hi.w_row[i], *lo_pair[i])]
        _raise(prob, i, "no path acceleration satisfies the limits here", [
            it for it in items if it[1] >= 0
        ])
    return x_lo, hi.w


# --------------------------------------------------------------------------- stages
@dataclasses.dataclass
class _Stages:
    """Per-segment tables for the two passes (stage i = segment [s_i, s_{i+1}])."""

    rows: Rows  # (N, 2k+2) stage rows in (u, x_i), normalised
    hi: UpperEnd  # stage x range, upper end
    x_hi: FloatArray  # (N,) max x_i with a feasible u_i
    x_lo: FloatArray  # (N,) min x_i with a feasible u_i
    lo_pairs: np.ndarray  # (N, 3) rows that set x_lo (pair and w-only row, -1 if none)
    origin_ok: np.ndarray  # (N,) (x_i, u_i) = (0, 0) feasible
    cap: FloatArray  # (N,) min(x_hi, F_-(0))
    Q: FloatArray  # (N, 2k) slope of the line rows, -alpha / b
    Pl: FloatArray  # (N, 2k) intercept with the lower bound, 2 h l / b
    Pr: FloatArray  # (N, 2k) intercept with the upper bound, 2 h r / b
    fp: np.ndarray  # masks (N, 2k): F+ (x <= Pl + Q hi), G- (x >= Pl + Q hi),
    gm: np.ndarray  # F- (x <= Pr + Q lo), G+ (x >= Pr + Q lo)
    fm: np.ndarray
    gp: np.ndarray
    y_lo: FloatArray  # (N,) bounds on x_{i+1} from rows that do not involve x_i
    y_hi: FloatArray
    y_lo_row: np.ndarray
    y_hi_row: np.ndarray
    hi_range: FloatArray  # (N,) bound on the upper end of K_{i+1}
    fw: np.ndarray  # (N, 2k) forward lines u_i <= pf + qf x_i
    pf: FloatArray
    qf: FloatArray

    def node_of(self, j: int, i: int) -> tuple[int, int]:
        """Map stage row ``j`` of stage ``i`` to (node, node row)."""
        return _stage_node(j, i, (self.rows.a.shape[1] - 2) // 2)


def _stage_node(j: int, i: int, k: int) -> tuple[int, int]:
    """Map stage row ``j`` of stage ``i`` to (node, node row); the x_max rows map to row k."""
    if j < k:
        return i, j
    if j < 2 * k:
        return i + 1, j - k
    return (i, k) if j == 2 * k else (i + 1, k)


def _stages(prob: _Problem, x_mvc: FloatArray, x_mvc_lo: FloatArray) -> _Stages:
    N, k = prob.N, prob.k
    A, B, L, U, xmax = prob.A, prob.B, prob.L, prob.U, prob.xmax
    h2 = 2.0 * prob.h[:, None]  # (N, 1)
    a_next = A[1:] + h2 * B[1:]
    a_next[np.abs(a_next) <= SNAP * (np.abs(A[1:]) + h2 * np.abs(B[1:]))] = 0.0
    rows = Rows.normalised(
        np.hstack([A[:-1], a_next, np.zeros((N, 1)), h2]),
        np.hstack([B[:-1], B[1:], np.ones((N, 2))]),
        np.hstack([L[:-1], L[1:], np.zeros((N, 2))]),
        np.hstack([U[:-1], U[1:], xmax[:-1, None], xmax[1:, None]]),
    )
    hi = upper_end(rows, x_mvc[:-1])
    rest = prob.rest_ok()
    origin_ok = rest[:-1] & rest[1:]
    x_lo = np.zeros(N)
    empty = hi.empty.copy()
    lo_pairs = np.full((N, 3), -1, dtype=np.intp)
    need = np.flatnonzero(~origin_ok & ~empty)
    if need.size:
        lo = lower_end(rows.take(need), x_mvc_lo[:-1][need])
        x_lo[need] = np.maximum(lo.w, 0.0)
        empty[need] |= lo.empty | (lo.w > hi.w[need] * (1 + X_RTOL) + 1e-300)
        lo_pairs[need, :2] = lo.pair
        lo_pairs[need, 2] = lo.w_row
    if empty.any():
        i = int(np.flatnonzero(empty)[0])
        st_rows = [int(j) for j in (*hi.pair[i], *lo_pairs[i], hi.w_row[i]) if j >= 0]
        _raise(
            prob,
            i,
            f"no constant path acceleration on [{prob.s[i]:.6g}, {prob.s[i + 1]:.6g}] "
            "satisfies the limits at both ends",
            [_stage_node(j, i, k) for j in st_rows],
        )

    # Lines of the backward pass: x_i bounds from one row and the next K-interval.
    al, be = rows.a[:, : 2 * k], rows.b[:, : 2 * k]
    lo_b, up_b = rows.l[:, : 2 * k], rows.r[:, : 2 * k]
    bb = h2 * be - al
    bb[np.abs(bb) <= SNAP * (al + h2 * np.abs(be))] = 0.0
    line = (al > 0) & (bb != 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        bs = np.where(line, bb, 1.0)
        Q = np.where(line, -al / bs, 0.0)
        Pl = np.where(line & np.isfinite(lo_b), h2 * lo_b / bs, 0.0)
        Pr = np.where(line & np.isfinite(up_b), h2 * up_b / bs, 0.0)
        fin_l, fin_r = np.isfinite(lo_b), np.isfinite(up_b)
        fp = line & (bb < 0) & fin_l
        gm = line & (bb > 0) & fin_l
        fm = line & (bb > 0) & fin_r
        gp = line & (bb < 0) & fin_r
        # Rows with b == 0 bound x_{i+1} only: 2 h l / alpha <= x_{i+1} <= 2 h r / alpha.
        yrow = (al > 0) & (bb == 0)
        a_s = np.where(yrow, al, 1.0)
        ylo_all = np.where(yrow & fin_l, h2 * lo_b / a_s, -np.inf)
        yhi_all = np.where(yrow & fin_r, h2 * up_b / a_s, np.inf)
        # Forward pass: u_i <= (r - beta x_i) / alpha over all rows with alpha > 0.
        fw = (al > 0) & fin_r
        af = np.where(fw, al, 1.0)
        pf = np.where(fw, up_b / af, 0.0)
        qf = np.where(fw, -be / af, 0.0)
    y_lo_row = ylo_all.argmax(axis=1) if k else np.zeros(N, dtype=np.intp)
    y_hi_row = yhi_all.argmin(axis=1) if k else np.zeros(N, dtype=np.intp)
    ar = np.arange(N)
    y_lo = np.maximum(ylo_all[ar, y_lo_row], 0.0) if k else np.zeros(N)
    y_hi = np.minimum(yhi_all[ar, y_hi_row], xmax[1:]) if k else xmax[1:].copy()
    fm0 = np.where(fm, Pr, np.inf).min(axis=1, initial=np.inf)
    cap = np.minimum(hi.w, fm0)
    # K_{i+1} upper ends lie in [0, cap[i+1]] (the last one is x_end, set by the caller).
    hi_range = np.append(cap[1:], np.inf)
    return _Stages(
        rows, hi, hi.w, x_lo, lo_pairs, origin_ok, cap, Q, Pl, Pr, fp, gm, fm, gp,
        y_lo, y_hi, y_lo_row, y_hi_row, hi_range, fw, pf, qf,
    )  # fmt: skip


class _Lines:
    """Lines ``P + Q z`` per stage, with a small candidate subset for the pass.

    A pass takes the minimum over the candidates only (plain floats): the two
    lines lowest at the ends of the stage's range of ``z`` (``P1, Q1`` and
    ``P2, Q2``, equal when one line is lowest at both) plus any ``extra`` ones.
    The result is then checked against all lines at once with numpy; every
    line that undercuts the candidates is added to ``extra`` and the pass is
    repeated from the first wrong stage. The answer is therefore the exact
    minimum over all lines, while a pass step usually evaluates two lines.
    """

    def __init__(self, mask: np.ndarray, P: FloatArray, Q: FloatArray, z0, z1) -> None:
        self.mask, self.P, self.Q = mask, P, Q
        n, m = mask.shape
        self.extra: list[list[tuple[float, float]] | None] = [None] * n
        if m == 0:
            self.P1 = self.P2 = [np.inf] * n
            self.Q1 = self.Q2 = [0.0] * n
            return
        z1f = np.where(np.isfinite(z1), z1, z0)
        ar = np.arange(n)
        has = mask.any(axis=1)
        out = []
        for z in (z0, z1f):
            j = np.where(mask, P + Q * z[:, None], np.inf).argmin(axis=1)
            out.append(np.where(has, P[ar, j], np.inf).tolist())
            out.append(np.where(has, Q[ar, j], 0.0).tolist())
        self.P1, self.Q1, self.P2, self.Q2 = out

    def minimum(self, z: FloatArray) -> tuple[FloatArray, np.ndarray]:
        """Exact ``min_j P_ij + Q_ij z_i`` over all lines (inf if none) and its argmin."""
        if self.mask.shape[1] == 0:
            return np.full(z.size, np.inf), np.zeros(z.size, dtype=np.intp)
        with np.errstate(invalid="ignore"):
            vals = np.where(self.mask, self.P + self.Q * z[:, None], np.inf)
        j = vals.argmin(axis=1)
        return vals[np.arange(z.size), j], j

    def add(self, rows: npt.ArrayLike, cols: npt.ArrayLike) -> None:
        """Add the lines ``(rows, cols)`` to the candidates."""
        rows, cols = np.asarray(rows), np.asarray(cols)
        extra = self.extra
        for i, p, q in zip(
            rows.tolist(), self.P[rows, cols].tolist(), self.Q[rows, cols].tolist(), strict=True
        ):
            if extra[i] is None:
                extra[i] = [(p, q)]
            else:
                extra[i].append((p, q))


#: Repeats of a pass before it falls back to all lines at every stage.
_MAX_ROUNDS = 30


# --------------------------------------------------------------------------- passes
def _general_step(
    st: _Stages, i: int, lo: float, hi: float
) -> tuple[float, float, list[int], list[int], str]:
    """K_i from K_{i+1} = [lo, hi] with all four line families (numpy, slower).

    Returns (x_lo, x_hi, upper-binding stage rows, lower-binding stage rows, failure text).
    """
    fail = ""
    if hi < st.y_lo[i] * (1 - X_RTOL) - 1e-300:
        fail = (
            f"every admissible motion on the segment ends above the controllable "
            f"sd^2 = {hi:.6g} of the next node"
        )
        return 0.0, -1.0, [int(st.y_lo_row[i])], [], fail
    if lo > st.y_hi[i] * (1 + X_RTOL) + 1e-300:
        fail = (
            f"no admissible motion on the segment reaches the controllable "
            f"sd^2 >= {lo:.6g} of the next node"
        )
        return 0.0, -1.0, [int(st.y_hi_row[i])], [], fail
    Q, Pl, Pr = st.Q[i], st.Pl[i], st.Pr[i]
    at_hi = Pl + Q * hi
    at_lo = Pr + Q * lo
    ups = np.concatenate([[st.x_hi[i]], np.where(st.fp[i], at_hi, np.inf),
                          np.where(st.fm[i], at_lo, np.inf)])  # fmt: skip
    lows = np.concatenate([[st.x_lo[i]], np.where(st.gm[i], at_hi, -np.inf),
                           np.where(st.gp[i], at_lo, -np.inf)])  # fmt: skip
    ju, jl = int(ups.argmin()), int(lows.argmax())
    x_hi, x_lo = float(ups[ju]), max(float(lows[jl]), 0.0)
    m = Q.size
    up_rows = [int(j) for j in st.hi.pair[i] if j >= 0] if ju == 0 else [(ju - 1) % m]
    low_rows = [int(j) for j in st.lo_pairs[i] if j >= 0] if jl == 0 else [(jl - 1) % m]
    if x_lo > x_hi * (1 + X_RTOL) + 1e-300:
        fail = "the controllable set of the next node cannot be reached from here"
    return min(x_lo, x_hi), x_hi, up_rows, low_rows, fail


def _backward(prob: _Problem, st: _Stages, x_end: float) -> tuple[FloatArray, FloatArray]:
    """Controllable sets K_i = [KL_i, KU_i] from K_N = {x_end}."""
    N = prob.N
    KU = [0.0] * (N + 1)
    KL = [0.0] * (N + 1)
    KU[N] = KL[N] = x_end
    cap = st.cap.tolist()
    fast = st.origin_ok.tolist()
    z1 = st.hi_range.copy()
    z1[-1] = x_end
    lines = _Lines(st.fp, st.Pl, st.Q, np.zeros(N), z1)
    used_fast = [False] * N
    start = N - 1
    for rnd in range(_MAX_ROUNDS + 1):
        if rnd == _MAX_ROUNDS:  # give every stage all its lines
            lines.add(*np.nonzero(lines.mask))
        P1, Q1, P2, Q2, extra = lines.P1, lines.Q1, lines.P2, lines.Q2, lines.extra
        ku, kl = KU[start + 1], KL[start + 1]
        for i in range(start, -1, -1):
            if kl == 0.0 and fast[i]:
                v = cap[i]
                w = P1[i] + Q1[i] * ku
                if w < v:
                    v = w
                w = P2[i] + Q2[i] * ku
                if w < v:
                    v = w
                ex = extra[i]
                if ex is not None:
                    for p, q in ex:
                        w = p + q * ku
                        if w < v:
                            v = w
                ku = v if v > 0.0 else 0.0
                KU[i] = ku
                KL[i] = 0.0
                used_fast[i] = True
            else:
                kl, ku, up_rows, low_rows, fail = _general_step(st, i, kl, ku)
                if fail:
                    _raise(prob, i, fail, [st.node_of(j, i) for j in (*up_rows, *low_rows)])
                KU[i], KL[i] = ku, kl
                used_fast[i] = False
        ku_arr = np.array(KU)
        vmin, jmin = lines.minimum(ku_arr[1:])
        expect = np.maximum(np.minimum(st.cap, vmin), 0.0)
        bad = np.flatnonzero(np.array(used_fast) & (expect < ku_arr[:-1]))
        if bad.size == 0:
            return np.array(KL), ku_arr
        lines.add(bad, jmin[bad])
        start = int(bad[-1])
    raise AssertionError("backward pass did not settle")  # pragma: no cover


def _forward(
    st: _Stages, h: FloatArray, KL: FloatArray, KU: FloatArray, x0: float
) -> tuple[FloatArray, int]:
    """Greedy pass: largest admissible u_i keeping x_{i+1} in K_{i+1}.

    Returns x and the number of stages where the active limit makes
    ``x_i + 2 h u_max(x_i)`` decrease with ``x_i`` (there the greedy choice may
    be slightly slower than the discrete optimum; refine the grid).
    """
    N = h.size
    h2a = 2.0 * h
    inva = 0.5 / h
    h2, inv = h2a.tolist(), inva.tolist()
    ku_l, kl_l = KU.tolist(), KL.tolist()
    lines = _Lines(st.fw, st.pf, st.qf, KL[:-1], KU[:-1])
    X = [0.0] * (N + 1)
    X[0] = x0
    start = 0
    for rnd in range(_MAX_ROUNDS + 1):
        if rnd == _MAX_ROUNDS:
            lines.add(*np.nonzero(lines.mask))
        P1, Q1, P2, Q2, extra = lines.P1, lines.Q1, lines.P2, lines.Q2, lines.extra
        x = X[start]
        for i in range(start, N):
            kun = ku_l[i + 1]
            best = (kun - x) * inv[i]
            w = P1[i] + Q1[i] * x
            if w < best:
                best = w
            w = P2[i] + Q2[i] * x
            if w < best:
                best = w
            ex = extra[i]
            if ex is not None:
                for p, q in ex:
                    w = p + q * x
                    if w < best:
                        best = w
            y = x + h2[i] * best
            if y > kun:
                y = kun
            kln = kl_l[i + 1]
            if y < kln:
                y = kln
            if y < 0.0:
                y = 0.0
            X[i + 1] = x = y
        xa = np.array(X)
        vmin, jmin = lines.minimum(xa[:-1])
        best_a = np.minimum((KU[1:] - xa[:-1]) * inva, vmin)
        y_a = np.maximum(np.maximum(np.minimum(xa[:-1] + h2a * best_a, KU[1:]), KL[1:]), 0.0)
        bad = np.flatnonzero(y_a < xa[1:])
        if bad.size == 0:
            line_active = vmin < (KU[1:] - xa[:-1]) * inva
            slope = st.qf[np.arange(N), jmin] if st.qf.shape[1] else np.zeros(N)
            return xa, int(np.count_nonzero(line_active & (1.0 + h2a * slope < 0)))
        lines.add(bad, jmin[bad])
        start = int(bad[0])
    raise AssertionError("forward pass did not settle")  # pragma: no cover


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
        (controllable upper boundary) and ``x_mvc`` (admissible curve).

    Raises:
        InfeasiblePathError: If no motion satisfies the limits, naming the ``s``,
            node and row (``joint``) where it fails (a row that cannot hold at
            rest, a segment whose two ends conflict, a boundary velocity outside
            the controllable set, or limits that pin ``sd = 0`` on a segment).
        LimitsError: If nothing bounds ``sd`` on some stretch (unbounded speed).
        ShapeError: On inconsistent shapes or a non-increasing grid.

    Example:
        >>> profile = solve_topp(s, PathInequalities.from_affine(a, b, c, tau_min, tau_max))
    """
    prob, x_mvc_lo, x_mvc = _prepare(s, constraints, x_max)
    x_start = _boundary("sd_start", sd_start)
    x_end = _boundary("sd_end", sd_end)
    _check_end(prob, x_end, x_mvc_lo, x_mvc)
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
    x, non_monotone = _forward(st, prob.h, KL, KU, x_start)
    if not np.all(np.isfinite(x)):
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise LimitsError(
            f"nothing bounds the path velocity at s = {prob.s[i]:.6g} (node {i}): "
            "add a velocity limit (x_max or velocity rows)"
        )
    stall = (x[:-1] == 0) & (x[1:] == 0)
    if stall.any():
        i = int(np.flatnonzero(stall)[0])
        rows = [int(j) for j in (*st.hi.pair[i], st.hi.w_row[i]) if j >= 0]
        _raise(
            prob,
            i,
            f"the limits force sd = 0 on the whole segment [{prob.s[i]:.6g}, "
            f"{prob.s[i + 1]:.6g}] (infinite time)",
            [st.node_of(j, i) for j in rows],
        )
    u = np.diff(x) / (2.0 * prob.h)
    t = node_times(prob.s, x)
    metadata = {
        "solver": "pathtrack.planning.topp",
        "discretization": "interpolation",
        "sd_start": float(sd_start),
        "sd_end": float(sd_end),
        "row_names": list(prob.names),
        "has_x_max": x_max is not None,
        "non_monotone_stages": non_monotone,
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
