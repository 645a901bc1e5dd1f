"""The two sequential passes of the TOPP core (backward: controllable sets, forward: greedy).

Private to :mod:`pathtrack.planning`. Each pass step evaluates a few
precomputed lines with plain Python floats; the numpy checks after each pass
make the result exact over all lines (see :class:`_Lines`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.planning._tables import X_RTOL, _Problem, _raise, _Stages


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
        n = mask.shape[0]
        cols = np.flatnonzero(mask.any(axis=0))  # drop columns that are never lines
        mask = mask[:, cols]
        # absent lines are (P, Q) = (inf, 0): no masking in the checks below
        self.P = np.where(mask, P[:, cols], np.inf)
        self.Q = np.where(mask, Q[:, cols], 0.0)
        self.mask = mask
        self.extra: list[list[tuple[float, float]] | None] = [None] * n
        if cols.size == 0:
            self.P1 = self.P2 = [np.inf] * n
            self.Q1 = self.Q2 = [0.0] * n
            return
        z1f = np.where(np.isfinite(z1), z1, z0)
        out = []
        for z in (z0, z1f):
            j = (self.P + self.Q * z[:, None]).argmin(axis=1)[:, None]
            out.append(np.take_along_axis(self.P, j, axis=1)[:, 0].tolist())
            out.append(np.take_along_axis(self.Q, j, axis=1)[:, 0].tolist())
        self.P1, self.Q1, self.P2, self.Q2 = out

    def minimum(self, z: FloatArray, lo: int = 0, hi: int | None = None):
        """Exact ``min_j P_ij + Q_ij z_i`` over all lines of stages ``lo:hi`` and its argmin.

        Args:
            z: One value per stage of the slice.
        """
        P, Q = self.P[lo:hi], self.Q[lo:hi]
        if P.shape[1] == 0:
            return np.full(z.size, np.inf), np.zeros(z.size, dtype=np.intp)
        with np.errstate(invalid="ignore"):
            vals = P + Q * z[:, None]
        j = vals.argmin(axis=1)
        v = np.take_along_axis(vals, j[:, None], axis=1)[:, 0]
        return np.where(np.isnan(v), np.inf, v), j

    def minimum_at(self, i: int, z: float) -> float:
        """Exact minimum over all lines of stage ``i`` at ``z`` (inf if none)."""
        return float(np.min(self.P[i] + self.Q[i] * z, initial=np.inf))

    def add(self, rows: npt.ArrayLike, cols: npt.ArrayLike) -> None:
        """Add the lines ``(rows, cols)`` (columns of the compacted arrays) to the candidates."""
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
    g = st.general()
    fail = ""
    if hi < g["y_lo"][i] * (1 - X_RTOL) - 1e-300:
        fail = (
            f"every admissible motion on the segment ends above the controllable "
            f"sd^2 = {hi:.6g} of the next node"
        )
        return 0.0, -1.0, [int(g["y_lo_row"][i])], [], fail
    if lo > g["y_hi"][i] * (1 + X_RTOL) + 1e-300:
        fail = (
            f"no admissible motion on the segment reaches the controllable "
            f"sd^2 >= {lo:.6g} of the next node"
        )
        return 0.0, -1.0, [int(g["y_hi_row"][i])], [], fail
    Q, Pl, Pr = st.Q[i], g["Pl"][i], g["Pr"][i]
    with np.errstate(invalid="ignore"):  # 0 * inf on absent lines, masked below
        at_hi = Pl + Q * hi
        at_lo = Pr + Q * lo
    ups = np.concatenate([[st.x_hi[i]], np.where(st.fp[i], at_hi, np.inf),
                          np.where(st.fm[i], at_lo, np.inf)])  # fmt: skip
    lows = np.concatenate([[st.x_lo[i]], np.where(g["gm"][i], at_hi, -np.inf),
                           np.where(g["gp"][i], at_lo, -np.inf)])  # fmt: skip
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
    # Below `settled` no stage got new lines, so a stage whose K_{i+1} is the one of
    # the last round repeats its (checked) result, and so do all stages below it.
    start, settled = N - 1, -1
    KU_old, KL_old = KU, KL
    for rnd in range(_MAX_ROUNDS + 1):
        if rnd == _MAX_ROUNDS:  # give every stage all its lines
            lines.add(*np.nonzero(lines.mask))
        P1, Q1, P2, Q2, extra = lines.P1, lines.Q1, lines.P2, lines.Q2, lines.extra
        ku, kl = KU[start + 1], KL[start + 1]
        for i in range(start, -1, -1):
            if i < settled and ku == KU_old[i + 1] and kl == KL_old[i + 1]:
                break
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
        else:
            i = -1
        lo = i + 1  # stages lo..start changed this round: check them against all lines
        ku_arr = np.array(KU)
        vmin, jmin = lines.minimum(ku_arr[lo + 1 : start + 2], lo, start + 1)
        expect = np.maximum(np.minimum(st.cap[lo : start + 1], vmin), 0.0)
        fast_used = np.array(used_fast[lo : start + 1])
        bad = np.flatnonzero(fast_used & (expect < ku_arr[lo : start + 1]))
        if bad.size == 0:
            return np.array(KL), ku_arr
        lines.add(bad + lo, jmin[bad])
        start, settled = int(bad[-1]) + lo, int(bad[0]) + lo
        KU_old, KL_old = KU[:], KL[:]
    raise AssertionError("backward pass did not settle")  # pragma: no cover


def _repair(
    st: _Stages,
    i: int,
    x_prev: float,
    x: float,
    h2: FloatArray,
    KL: FloatArray,
    KU: FloatArray,
    need_positive: bool,
) -> float:
    """Lower ``x_i`` to the point of ``[a, x_i]`` that maximises ``x_i + x_{i+1}``.

    Called where the active limit of stage ``i`` is so steep in ``x_i`` that
    the greedy ``x_{i+1} = Y(x_i)`` drops faster than ``x_i`` grows (a row with a
    tiny ``coef_u``, next to a zero-inertia point, or a coarse grid), or where
    the greedy step would stop the motion (``x_{i+1} = 0``) just before a
    segment that cannot start from rest (``need_positive``: then only points
    with ``x_{i+1} > 0`` qualify). There the largest ``x_i`` is not the best
    one. ``a`` is the smallest ``x_i`` reachable from ``x_{i-1}`` inside
    ``K_i``, so the result stays feasible; ``Y`` is concave piecewise linear, so
    the maximum is at an end or where two of its pieces cross.
    """
    rows = st.rows
    # smallest x_i reachable from x_prev: x_prev + 2h max_j (l_j - beta_j x_prev) / alpha_j
    al, be, lo = rows.a[i - 1], rows.b[i - 1], rows.l[i - 1]
    m = (al > 0) & np.isfinite(lo)
    u_min = np.max((lo[m] - be[m] * x_prev) / al[m], initial=-np.inf)
    a = max(float(KL[i]), x_prev + h2[i - 1] * u_min, 0.0)
    if not a < x:
        return x
    # pieces of Y(x) = min(KU_{i+1}, x + 2h (p + q x)): constant and slope
    mf = st.fw[i]
    c0 = np.r_[KU[i + 1], h2[i] * st.pf[i, mf]]
    c1 = np.r_[0.0, 1.0 + h2[i] * st.qf[i, mf]]
    cand = [a, x]
    with np.errstate(divide="ignore", invalid="ignore"):
        d0, d1 = c0[:, None] - c0[None, :], c1[None, :] - c1[:, None]
        cross = d0 / d1
    cross = cross[np.isfinite(cross) & (cross > a) & (cross < x)]
    cand.extend(cross.tolist())
    zs = np.array(cand)
    y = np.min(c0[:, None] + c1[:, None] * zs[None, :], axis=0)
    f = zs + y
    if x_prev == 0.0:
        f[zs <= 0.0] = -np.inf  # never create a segment with sd = 0 at both ends
    if need_positive:  # any point that keeps the motion going beats x_i
        f[(y <= 0.0) | (zs >= x)] = -np.inf
        best = int(np.argmax(f))
        return float(zs[best]) if np.isfinite(f[best]) else x
    best = int(np.argmax(f))
    if np.isfinite(f[best]) and f[best] > f[1] + 1e-12 * max(1.0, abs(f[1])):
        return float(zs[best])
    return x


def _forward_check(lines: _Lines, xa, KL, KU, h2a, inva, lo: int, hi: int):
    """Redo the greedy steps of stages ``lo:hi`` with all lines, vectorised.

    Returns (stages whose x_{i+1} the pass overestimated, best u, x_{i+1},
    non-monotone active line flags, argmin line) for the slice.
    """
    x = xa[lo:hi]
    vmin, jmin = lines.minimum(x, lo, hi)
    with np.errstate(invalid="ignore"):  # inf - inf only on unbounded problems
        cap = (KU[lo + 1 : hi + 1] - x) * inva[lo:hi]
        best = np.minimum(cap, vmin)
        y = np.maximum(np.maximum(np.minimum(x + h2a[lo:hi] * best, KU[lo + 1 : hi + 1]),
                                  KL[lo + 1 : hi + 1]), 0.0)  # fmt: skip
        active = vmin < cap
    if lines.Q.shape[1]:
        slope = np.take_along_axis(lines.Q[lo:hi], jmin[:, None], axis=1)[:, 0]
        active &= 1.0 + h2a[lo:hi] * slope < 0
    else:
        active &= False
    bad = np.flatnonzero(y < xa[lo + 1 : hi + 1]) + lo
    return bad, best, y, active, jmin


def _forward(
    st: _Stages, h: FloatArray, KL: FloatArray, KU: FloatArray, x0: float
) -> tuple[FloatArray, FloatArray, int]:
    """Greedy pass: largest admissible u_i keeping x_{i+1} in K_{i+1}.

    Returns x (N+1,), u (N,) -- the chosen accelerations, exactly on the bound
    of the active row, with x_{i+1} = x_i + 2 h_i u_i up to rounding -- and the
    number of stages where the active limit makes ``x_i + 2 h u_max(x_i)``
    decrease with ``x_i`` (there the greedy step may be slightly slower than
    the discrete optimum).
    """
    N = h.size
    h2a = 2.0 * h
    inva = 0.5 / h
    h2, inv = h2a.tolist(), inva.tolist()
    ku_l, kl_l = KU.tolist(), KL.tolist()
    lines = _Lines(st.fw, st.pf, st.qf, KL[:-1], KU[:-1])
    steep = (-1.0 / h).tolist()  # d x_{i+1} / d x_i < -1 on a line with q < -1 / h
    # stop_next[i]: from x_{i+1} = 0 the motion cannot move on (x_{i+2} = 0 too)
    y_from_rest = np.minimum(KU[1:], h2a * lines.minimum(np.zeros(N))[0])
    stop_next = np.append(y_from_rest[1:] <= 0.0, False).tolist()
    X = [0.0] * (N + 1)
    X[0] = x0
    # Beyond `settled` no stage got new lines, so a stage whose x_i is the one of the
    # last round (and was not repaired) repeats its (checked) result, and so do the rest.
    start, settled = 0, N
    X_old = X
    repaired = [False] * N
    no_gain: set[tuple[int, float, float]] = set()  # repairs known to change nothing
    for rnd in range(_MAX_ROUNDS + 1):
        if rnd == _MAX_ROUNDS:
            lines.add(*np.nonzero(lines.mask))
        P1, Q1, P2, Q2, extra = lines.P1, lines.Q1, lines.P2, lines.Q2, lines.extra
        x = X[start]
        for i in range(start, N):
            if i > settled and x == X_old[i] and not repaired[i]:
                break
            kun = ku_l[i + 1]
            best = (kun - x) * inv[i]
            qa = 0.0
            w = P1[i] + Q1[i] * x
            if w < best:
                best, qa = w, Q1[i]
            w = P2[i] + Q2[i] * x
            if w < best:
                best, qa = w, Q2[i]
            ex = extra[i]
            if ex is not None:
                for p, q in ex:
                    w = p + q * x
                    if w < best:
                        best, qa = w, q
            y = x + h2[i] * best
            if y > kun:
                y = kun
            kln = kl_l[i + 1]
            if y < kln:
                y = kln
            if y < 0.0:
                y = 0.0
            if i > 0 and (qa < steep[i] or (y == 0.0 < x and stop_next[i])):
                # x_{i+1} falls faster than x_i rises, or the motion would stall
                # on the next segment: trade a little x_i.
                key = (i, X[i - 1], x)
                x_new = x if key in no_gain else _repair(st, i, X[i - 1], x, h2a, KL, KU, y == 0.0)
                repaired[i] = True
                if x_new == x:
                    no_gain.add(key)
                else:
                    X[i] = x = x_new
                    best = min((kun - x) * inv[i], lines.minimum_at(i, x))
                    y = min(max(x + h2[i] * best, kln), kun)
                    if y < 0.0:
                        y = 0.0
            X[i + 1] = x = y
        else:
            i = N
        xa = np.array(X)
        bad, *_, jmin = _forward_check(lines, xa, KL, KU, h2a, inva, start, i)
        if bad.size == 0:
            _, best_a, y_a, active, _ = _forward_check(lines, xa, KL, KU, h2a, inva, 0, N)
            # u of the greedy step where x_{i+1} is its result, else (a repaired x_{i+1},
            # or one lifted into K_{i+1} by rounding) the slope of x between the nodes.
            u = np.where(xa[1:] == y_a, best_a, (xa[1:] - xa[:-1]) * inva)
            return xa, u, int(np.count_nonzero(active))
        lines.add(bad, jmin[bad - start])
        start, settled = int(bad[0]), int(bad[-1])
        X_old = X[:]
    raise AssertionError("forward pass did not settle")  # pragma: no cover
