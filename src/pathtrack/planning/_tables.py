"""Tables of the TOPP core: the validated problem, node and segment ranges, errors.

Private to :mod:`pathtrack.planning`; see :mod:`pathtrack.planning.topp` for
the discretisation. A *stage* ``i`` is the segment ``[s_i, s_{i+1}]`` with its
unknowns ``(u_i, x_i)``; its rows are those of node ``i`` at ``(u_i, x_i)``, those
of node ``i+1`` at ``(u_i, x_i + 2 h_i u_i)``, and ``x_min <= x <= x_max`` at both
nodes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import InfeasiblePathError, ShapeError
from pathtrack.planning._lp2 import Rows, UpperEnd, lower_end, upper_end
from pathtrack.planning.constraints import PathInequalities

#: A coefficient of ``u`` below this fraction of its row's largest one (or of
#: its ``coef_x`` times the path length) is treated as zero: the row then bounds
#: ``x`` only at that node.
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
    xmin: FloatArray | None = None  # (N+1,) extra lower bounds on x (stall recovery)

    def __post_init__(self) -> None:
        if self.xmin is None:
            self.xmin = np.zeros(self.s.size)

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
        B = np.array(constraints.coef_x)
        # coef_u is zero where its term is negligible against the row's largest
        # coef_u or against its own coef_x term (u ~ x / path length).
        scale = np.maximum(np.abs(A).max(axis=0, initial=0.0), np.abs(B) * (grid[-1] - grid[0]))
        A[np.abs(A) <= SNAP * scale] = 0.0
        return cls(
            grid,
            h,
            A,
            B,
            np.array(constraints.lower),
            np.array(constraints.upper),
            xmax,
            constraints.row_names,
        )

    def rest_ok(self) -> np.ndarray:
        """(N+1,) True where u = 0, x = 0 satisfies every row of the node."""
        return np.all((self.L <= 0) & (self.U >= 0), axis=1) & (self.xmin <= 0)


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
        np.hstack([prob.L, prob.xmin[:, None]]),
        np.hstack([prob.U, prob.xmax[:, None]]),
    )


def _lower_ends(
    rows: Rows, hi: UpperEnd, rest_ok: np.ndarray, floor: FloatArray
) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """Lower ends of the x ranges whose upper ends are ``hi``.

    Where ``(x, u) = (0, 0)`` is admissible (``rest_ok``) the lower end is 0;
    elsewhere it is solved for, not below ``floor``.

    Returns:
        ``x_lo`` (>= 0), ``empty`` (ranges with no admissible x, the upper end's
        included) and the rows that set each lower end, shape ``(n, 3)``: the
        pair and the w-only row, -1 where none.
    """
    n = hi.w.size
    x_lo = np.zeros(n)
    empty = hi.empty.copy()
    pairs = np.full((n, 3), -1, dtype=np.intp)
    need = np.flatnonzero(~rest_ok & ~empty)
    if need.size:
        lo = lower_end(rows.take(need), floor[need])
        x_lo[need] = np.maximum(lo.w, 0.0)
        empty[need] |= lo.empty | (lo.w > hi.w[need] * (1 + X_RTOL) + 1e-300)
        pairs[need, :2] = lo.pair
        pairs[need, 2] = lo.w_row
    return x_lo, empty, pairs


def _node_ranges(prob: _Problem) -> tuple[FloatArray, FloatArray]:
    """Admissible x interval per node, eq (14): (x_mvc_lo, x_mvc); raise where empty."""
    rows = _node_rows(prob)
    n = prob.N + 1
    hi = upper_end(rows)
    x_lo, empty, lo_pair = _lower_ends(rows, hi, prob.rest_ok(), np.zeros(n))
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
    Pl: FloatArray  # (N, 2k) F+ intercepts 2 h l / b (where fp)
    fp: np.ndarray  # (N, 2k) F+ lines: x_i <= Pl + Q hi
    fm: np.ndarray  # (N, 2k) F- lines exist (then K_{i+1}'s lower end matters)
    hi_range: FloatArray  # (N,) bound on the upper end of K_{i+1}
    fw: np.ndarray  # (N, 2k) forward lines u_i <= pf + qf x_i
    pf: FloatArray
    qf: FloatArray
    y_min: FloatArray  # (N,) x_min and x_max of node i+1
    y_max: FloatArray
    k: int
    _general: dict | None = None

    def node_of(self, j: int, i: int) -> tuple[int, int]:
        """Map stage row ``j`` of stage ``i`` to (node, node row)."""
        return _stage_node(j, i, self.k)

    def general(self) -> dict:
        """Tables for stages whose K_{i+1} does not start at 0 (computed on first use)."""
        if self._general is None:
            k = self.k
            rows = self.rows
            al, be = rows.a[:, : 2 * k], rows.b[:, : 2 * k]
            lo_b, up_b = rows.l[:, : 2 * k], rows.r[:, : 2 * k]
            h2 = rows.a[:, -1:]  # the x_{i+1} row has alpha = 2 h
            bb = h2 * be - al
            bb[np.abs(bb) <= SNAP * (al + h2 * np.abs(be))] = 0.0
            line = (al > 0) & (bb != 0)
            fin_l, fin_r = lo_b > -np.inf, up_b < np.inf
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                bs = np.where(line, bb, 1.0)
                # rows with b == 0 bound x_{i+1} only: 2 h l / alpha <= x_{i+1} <= 2 h r / alpha
                yrow = (al > 0) & (bb == 0)
                a_s = np.where(yrow, al, 1.0)
                ylo_all = np.where(yrow & fin_l, h2 * lo_b / a_s, -np.inf)
                yhi_all = np.where(yrow & fin_r, h2 * up_b / a_s, np.inf)
                self._general = dict(
                    Pl=np.where(line & fin_l, h2 * lo_b / bs, 0.0),
                    Pr=np.where(line & fin_r, h2 * up_b / bs, 0.0),
                    gm=line & (bb > 0) & fin_l,
                    gp=line & (bb < 0) & fin_r,
                )
            n = al.shape[0]
            ar = np.arange(n)
            jl = ylo_all.argmax(axis=1) if k else np.zeros(n, dtype=np.intp)
            jh = yhi_all.argmin(axis=1) if k else np.zeros(n, dtype=np.intp)
            self._general.update(
                y_lo=np.maximum(ylo_all[ar, jl], self.y_min) if k else self.y_min.copy(),
                y_hi=np.minimum(yhi_all[ar, jh], self.y_max) if k else self.y_max.copy(),
                y_lo_row=jl,
                y_hi_row=jh,
            )
        return self._general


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
        np.hstack([L[:-1], L[1:], prob.xmin[:-1, None], prob.xmin[1:, None]]),
        np.hstack([U[:-1], U[1:], xmax[:-1, None], xmax[1:, None]]),
    )
    hi = upper_end(rows, x_mvc[:-1])
    rest = prob.rest_ok()
    origin_ok = rest[:-1] & rest[1:]
    x_lo, empty, lo_pairs = _lower_ends(rows, hi, origin_ok, x_mvc_lo[:-1])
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
    vrow = al > 0
    line = vrow & (bb != 0)
    fin_l, fin_r = lo_b > -np.inf, up_b < np.inf
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_b = np.where(line, 1.0 / np.where(line, bb, 1.0), 0.0)
        Q = -al * inv_b
        fp = line & (bb < 0) & fin_l
        Pl = np.where(fp, h2 * lo_b * inv_b, 0.0)
        fm = line & (bb > 0) & fin_r
        fm0 = np.full(N, np.inf)
        if fm.any():
            fm0 = np.where(fm, h2 * up_b * inv_b, np.inf).min(axis=1)
        # Forward pass: u_i <= (r - beta x_i) / alpha over all rows with alpha > 0,
        # except rows of node i+1 without u (x_{i+1} <= KU_{i+1} implies them).
        fw = vrow & fin_r
        fw[:, k:] &= A[1:] != 0
        inv_a = 1.0 / np.where(fw, al, 1.0)
        pf = np.where(fw, up_b * inv_a, 0.0)
        qf = np.where(fw, -be * inv_a, 0.0)
    cap = np.minimum(hi.w, fm0)
    # K_{i+1} upper ends lie in [0, cap[i+1]] (the last one is x_end, set by the caller).
    hi_range = np.append(cap[1:], np.inf)
    return _Stages(
        rows, hi, hi.w, x_lo, lo_pairs, origin_ok, cap, Q, Pl, fp, fm, hi_range, fw, pf, qf,
        prob.xmin[1:], xmax[1:], k,
    )  # fmt: skip
