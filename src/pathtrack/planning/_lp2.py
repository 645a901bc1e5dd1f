"""Vectorised two-variable LPs: the range of ``w`` over ``{(v, w): l <= a v + b w <= r}``.

Each of ``n`` independent problems (one per grid node or segment) has ``m``
rows ``l_j <= a_j v + b_j w <= r_j``. Rows with ``a_j = 0`` bound ``w`` alone;
the others bound ``v`` between the lines ``(l_j - b_j w) / a_j`` and
``(r_j - b_j w) / a_j``. A ``w`` is feasible iff

.. math::
    \\varphi(w) = \\max_j \\frac{l_j - b_j w}{a_j} - \\min_k \\frac{r_k - b_k w}{a_k} \\le 0,

and ``phi`` is convex and piecewise linear, so its largest root is found
exactly by Newton's method from any upper bound: every step moves to the root
of the active pair line ``(j, k)``,

.. math::
    w = \\frac{a_j r_k - a_k l_j}{a_j b_k - a_k b_j},

which never undershoots the answer (a supporting line of a convex function),
and the iteration ends after at most as many steps as ``phi`` has pieces
(typically 1-3). All problems advance together as numpy arrays; no division
by a possibly tiny ``a`` enters the answer, only the choice of the active pair.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import SolverError

#: Newton starts here when no finite upper bound is known; answers above
#: ``BIG / 2`` mean "unbounded" and are returned as ``inf``.
BIG = 1e18

IntArray = np.ndarray


@dataclasses.dataclass
class Rows:
    """Rows ``l <= a v + b w <= r``, shape ``(n, m)`` each, normalised to ``a >= 0``."""

    a: FloatArray
    b: FloatArray
    l: FloatArray
    r: FloatArray

    @classmethod
    def normalised(cls, a: FloatArray, b: FloatArray, l: FloatArray, r: FloatArray) -> Rows:
        """Flip rows with ``a < 0`` (``(a, b, l, r) -> (-a, -b, -r, -l)``)."""
        neg = a < 0
        return cls(
            np.where(neg, -a, a),
            np.where(neg, -b, b),
            np.where(neg, -r, l),
            np.where(neg, -l, r),
        )

    def negated_w(self) -> Rows:
        """Rows in the variable ``-w`` (to compute a lower end as an upper end)."""
        return Rows(self.a, -self.b, self.l, self.r)

    def take(self, idx: IntArray) -> Rows:
        """Return the problems ``idx`` only."""
        return Rows(self.a[idx], self.b[idx], self.l[idx], self.r[idx])


@dataclasses.dataclass
class UpperEnd:
    """Result of :func:`upper_end`, shape ``(n,)`` each.

    Attributes:
        w: The largest feasible ``w`` (``inf`` if unbounded; meaningless where ``empty``).
        empty: True where no ``(v, w)`` satisfies the rows.
        pair: ``(n, 2)`` rows ``(j, k)`` of the last active pair (``-1`` if none):
            at ``w`` row ``j``'s lower ``v`` bound meets row ``k``'s upper one; for an
            empty problem, the pair (or the ``w``-only row in ``pair[:, 0]``) in conflict.
        w_row: The ``w``-only row giving the start bound (``-1`` if none).
    """

    w: FloatArray
    empty: np.ndarray
    pair: IntArray
    w_row: IntArray


def _w_only_bounds(rows: Rows) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
    """Bounds on ``w`` from rows with ``a == 0``: (lo, hi, argmax row, argmin row)."""
    n = rows.a.shape[0]
    cols = np.flatnonzero((rows.a == 0).any(axis=0))
    if cols.size == 0:
        return np.full(n, -np.inf), np.full(n, np.inf), np.full(n, -1), np.full(n, -1)
    a, b, l, r = rows.a[:, cols], rows.b[:, cols], rows.l[:, cols], rows.r[:, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        lo_b = np.where(b > 0, l / b, r / b)
        hi_b = np.where(b > 0, r / b, l / b)
    zero_ok = (l <= 0) & (r >= 0)
    wonly = a == 0
    lo_b = np.where(wonly, np.where(b == 0, np.where(zero_ok, -np.inf, np.inf), lo_b), -np.inf)
    hi_b = np.where(wonly, np.where(b == 0, np.where(zero_ok, np.inf, -np.inf), hi_b), np.inf)
    j_lo = lo_b.argmax(axis=1)
    j_hi = hi_b.argmin(axis=1)
    ar = np.arange(n)
    lo = lo_b[ar, j_lo]
    hi = hi_b[ar, j_hi]
    j_lo = np.where(lo > -np.inf, cols[j_lo], -1)
    j_hi = np.where(hi < np.inf, cols[j_hi], -1)
    return lo, hi, j_lo, j_hi


def upper_end(rows: Rows, start: FloatArray | None = None) -> UpperEnd:
    """Return the largest feasible ``w`` of each problem (Newton on ``phi``).

    Args:
        rows: Normalised rows (``a >= 0``), shape ``(n, m)``.
        start: Known upper bounds of the answer, shape ``(n,)`` (``inf`` allowed);
            a tight start saves iterations. It must not be below the answer.

    Returns:
        The upper end, emptiness flags and the active rows.
    """
    a, b, l, r = rows.a, rows.b, rows.l, rows.r
    n, m = a.shape
    w_lo, w_hi, j_lo, j_hi = _w_only_bounds(rows)
    w = w_hi.copy()
    if start is not None:
        w = np.minimum(w, start)
    w = np.minimum(w, BIG)
    w_row = np.where(w == w_hi, j_hi, -1)
    empty = np.zeros(n, dtype=bool)
    pair = np.full((n, 2), -1, dtype=np.intp)
    pair[:, 0] = np.where(w_lo > w, j_lo, -1)
    empty |= w_lo > w  # the w-only rows alone are already in conflict

    vrow = a > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a_s = np.where(vrow, a, 1.0)
        l_fin = vrow & np.isfinite(l)
        r_fin = vrow & np.isfinite(r)
        # lower / upper v-lines: v >= lc - ls w, v <= uc - us w (only to pick the pair)
        lc = np.where(l_fin, l / a_s, -np.inf)
        ls = np.where(l_fin, b / a_s, 0.0)
        uc = np.where(r_fin, r / a_s, np.inf)
        us = np.where(r_fin, b / a_s, 0.0)

    active = np.flatnonzero(~empty & vrow.any(axis=1))
    for _ in range(4 * m + 20):
        if active.size == 0:
            break
        if active.size == n:
            W = w[:, None]
            lo_v = lc - ls * W
            up_v = uc - us * W
        else:
            W = w[active][:, None]
            lo_v = lc[active] - ls[active] * W
            up_v = uc[active] - us[active] * W
        j = lo_v.argmax(axis=1)
        k = up_v.argmin(axis=1)
        lv = np.take_along_axis(lo_v, j[:, None], axis=1)[:, 0]
        uv = np.take_along_axis(up_v, k[:, None], axis=1)[:, 0]
        with np.errstate(invalid="ignore"):
            phi = lv - uv
            go = (phi > 0) & ~(phi <= 1e-13 * (np.abs(lv) + np.abs(uv)))
        if not go.all():
            active, j, k = active[go], j[go], k[go]
        if active.size == 0:
            break
        aj, bj, lj = a[active, j], b[active, j], l[active, j]
        ak, bk, rk = a[active, k], b[active, k], r[active, k]
        D = aj * bk - ak * bj
        R = aj * rk - ak * lj
        inc = D > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            w_new = np.where(inc, R / np.where(inc, D, 1.0), -np.inf)
        w_old = w[active]
        empty[active[~inc]] = True
        pair[active, 0] = j
        pair[active, 1] = k
        move = inc & (w_new < w_old)  # no move: rounding at the vertex, accept w
        w[active[move]] = w_new[move]
        below = move & (w_new < w_lo[active])
        empty[active[below]] = True
        active = active[move & ~below]
    else:
        raise SolverError(
            f"two-variable LP did not converge in {4 * m + 20} Newton steps "
            f"({active.size} problems left)"
        )
    w = np.where(w >= BIG / 2, np.inf, w)
    return UpperEnd(w, empty, pair, w_row)


def lower_end(rows: Rows, start: FloatArray | None = None) -> UpperEnd:
    """Return the smallest feasible ``w`` of each problem (see :func:`upper_end`).

    Args:
        rows: Normalised rows (``a >= 0``), shape ``(n, m)``.
        start: Known lower bounds of the answer, shape ``(n,)``.
    """
    res = upper_end(rows.negated_w(), None if start is None else -start)
    res.w = -res.w
    return res
