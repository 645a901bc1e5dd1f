"""The reachable normal accelerations and the projection QP (Section IV-A, Fig. 5).

Within the torque box ``T~`` of eqs (18)-(19), joint ``i`` allows

.. math::
    \\tilde\\tau^{\\min}_i \\le \\tilde M_{x,i} \\ddot x + \\tilde m_{s,i} \\ddot s
    \\le \\tilde\\tau^{\\max}_i .

The set ``U~'`` of normal accelerations ``xdd`` for which *some* ``sdd``
satisfies every joint is the projection of ``U~ = M~^-1 T~`` along the ``sdd``
axis. It is computed here exactly by Fourier-Motzkin elimination of ``sdd``:
every "``sdd >= ...``" side of one joint is paired with every "``sdd <= ...``"
side of another, which gives at most ``n (n - 1)`` half-spaces ``G xdd <= h``
(rows of joints with ``m~s_i = 0`` are kept as they are, eq 22's note). The
projection of ``xdd_c`` onto ``U~'`` is then a strictly convex QP with an
identity Hessian, solved through ``qpsolvers``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from pathtrack._linalg import solve
from pathtrack.arrays import FloatArray
from pathtrack.exceptions import SolverError

if TYPE_CHECKING:
    import qpsolvers


@dataclasses.dataclass(frozen=True)
class ReachableSet:
    """``U~' = {xdd : G xdd <= h}``, the normal accelerations the torque box allows.

    Attributes:
        G: Unit-norm rows, shape ``(r, m - 1)``.
        h: Right-hand sides, shape ``(r,)``, in the units of ``xdd``.
    """

    G: FloatArray
    h: FloatArray

    def contains(self, xdd: FloatArray, tol: float = 1e-9) -> bool:
        """Return True if ``G xdd <= h + tol`` (False if ``xdd`` is not finite)."""
        if not self.h.size:
            return True
        return bool(float((self.G.dot(xdd) - self.h).max()) <= tol)


def sdd_interval(
    M_x: FloatArray, m_s: FloatArray, lower: FloatArray, upper: FloatArray, xdd: FloatArray
) -> tuple[float, float]:
    """Return the interval of ``sdd`` that realises ``xdd`` within the torque box (eq 22).

    Args:
        M_x: ``M~x``, shape ``(nv, m - 1)``.
        m_s: ``m~s``, shape ``(nv,)``.
        lower: ``tau_min - b~``, shape ``(nv,)``.
        upper: ``tau_max - b~``, shape ``(nv,)``.
        xdd: Normal acceleration, shape ``(m - 1,)``.

    Returns:
        ``(sdd_min, sdd_max)``; empty (``sdd_min > sdd_max``) when ``xdd`` is not
        reachable. A joint with ``m~s_i = 0`` bounds nothing but makes the
        interval empty if its torque ``M~x_i xdd`` leaves the box.
    """
    return interval_from_torques(
        (M_x @ xdd).tolist(), m_s.tolist(), lower.tolist(), upper.tolist()
    )


def interval_from_torques(
    r: list[float], sigmas: list[float], lower: list[float], upper: list[float]
) -> tuple[float, float]:
    """:func:`sdd_interval` on Python floats, given ``r = M~x xdd`` (for the control loop).

    Args:
        r: ``M~x xdd``, ``nv`` floats.
        sigmas: ``m~s``, ``nv`` floats.
        lower: ``tau_min - b~``, ``nv`` floats.
        upper: ``tau_max - b~``, ``nv`` floats.
    """
    scale = max(map(abs, sigmas))
    tiny = 1e-12 * scale if scale > 0 else 1e-300
    lo, hi = -math.inf, math.inf
    for sigma, r_i, l_i, u_i in zip(sigmas, r, lower, upper, strict=True):
        a, b = l_i - r_i, u_i - r_i
        if sigma > tiny:
            a, b = a / sigma, b / sigma
        elif sigma < -tiny:
            a, b = b / sigma, a / sigma
        else:
            if a > 0 or b < 0:
                return math.inf, -math.inf
            continue
        if a > lo:
            lo = a
        if b < hi:
            hi = b
    return lo, hi


def interval_with_null(
    r: list[float], sigmas: list[float], mus: list[float], lower: list[float],
    upper: list[float],
) -> tuple[float, float]:
    """:func:`interval_from_torques` with one null-space direction in the budget.

    The ``sdd`` for which some ``w`` keeps every joint within
    ``lower_i <= r_i + sigma_i sdd + mu_i w <= upper_i`` (``mu = M Z``, the torque of a
    unit null-space acceleration): each joint with ``mu_i != 0`` bounds ``w`` between two
    lines in ``sdd``, and ``w`` exists where every lower line is below every upper line
    (Fourier-Motzkin elimination of ``w``, the pairs of :func:`zonotope_rows`, on floats
    and without the facets' normals). Joints with ``mu_i = 0`` bound ``sdd`` directly.

    Returns:
        ``(sdd_min, sdd_max)``; empty (``sdd_min > sdd_max``) when no ``sdd`` is possible.
    """
    scale = max(map(abs, mus))
    tiny = 1e-12 * scale if scale > 0 else 1e-300
    lo, hi = -math.inf, math.inf
    starts, ends, slopes = [], [], []  # w >= start + slope sdd, w <= end + slope sdd
    direct_r, direct_s, direct_l, direct_u = [], [], [], []
    for r_i, sigma, mu, l_i, u_i in zip(r, sigmas, mus, lower, upper, strict=True):
        a, b = l_i - r_i, u_i - r_i
        if mu > tiny:
            starts.append(a / mu)
            ends.append(b / mu)
            slopes.append(-sigma / mu)
        elif mu < -tiny:
            starts.append(b / mu)
            ends.append(a / mu)
            slopes.append(-sigma / mu)
        else:
            direct_r.append(r_i)
            direct_s.append(sigma)
            direct_l.append(l_i)
            direct_u.append(u_i)
    if direct_r:
        lo, hi = interval_from_torques(direct_r, direct_s, direct_l, direct_u)
        if lo > hi:
            return lo, hi
    slope_scale = max(map(abs, slopes), default=0.0)
    flat = 1e-12 * slope_scale if slope_scale > 0 else 1e-300
    for i, (start, slope_i) in enumerate(zip(starts, slopes, strict=True)):
        for j, (end, slope_j) in enumerate(zip(ends, slopes, strict=True)):
            if i == j:
                continue
            # start_i + slope_i sdd <= end_j + slope_j sdd
            beta, gamma = slope_i - slope_j, end - start
            if beta > flat:
                bound = gamma / beta
                if bound < hi:
                    hi = bound
            elif beta < -flat:
                bound = gamma / beta
                if bound > lo:
                    lo = bound
            elif gamma < 0.0:
                return math.inf, -math.inf
    return lo, hi


def reachable_set(
    M_x: FloatArray, m_s: FloatArray, lower: FloatArray, upper: FloatArray
) -> ReachableSet:
    """Return ``U~'`` as half-spaces, by Fourier-Motzkin elimination of ``sdd``.

    Args:
        M_x: ``M~x``, shape ``(nv, m - 1)``.
        m_s: ``m~s``, shape ``(nv,)``.
        lower: ``tau_min - b~``, shape ``(nv,)``.
        upper: ``tau_max - b~``, shape ``(nv,)``.
    """
    # Joint i with sigma_i = m~s_i != 0 bounds sdd on both sides: with C_i = M~x_i / sigma_i
    # and the bounds (l_i / sigma_i, u_i / sigma_i) sorted into (lo_i, hi_i), it allows
    # lo_i - C_i xdd <= sdd <= hi_i - C_i xdd. "sdd_min_i <= sdd_max_j" is the half-space
    #     (C_j - C_i) xdd <= hi_j - lo_i
    # (the pair's row of the Fourier-Motzkin elimination, divided by |sigma_i sigma_j|);
    # pairs i = j always hold. Joints with sigma_i = 0 keep l_i <= M~x_i xdd <= u_i; so do
    # those with |sigma_i| <= 1e-12 max |sigma| (as in interval_from_torques, whose sdd
    # interval must agree with this set; 1 / sigma_i would overflow there).
    magnitude = np.abs(m_s)
    bounding = magnitude > 1e-12 * float(magnitude.max(initial=0.0))
    every = bool(bounding.all())  # the usual case: no boolean indexing
    sigma = m_s if every else m_s[bounding]
    C = (M_x if every else M_x[bounding]) / sigma[:, None]
    a = (lower if every else lower[bounding]) / sigma
    b = (upper if every else upper[bounding]) / sigma
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    k = sigma.size
    i, j = _OFF_DIAGONAL[k] if k < len(_OFF_DIAGONAL) else _off_diagonal(k)
    G = C[j] - C[i]
    h = hi[j] - lo[i]
    if not every:
        free = ~bounding
        G = np.concatenate([G, M_x[free], -M_x[free]])
        h = np.concatenate([h, upper[free], -lower[free]])
    norms = np.sqrt(np.einsum("ij,ij->i", G, G))
    scale = float(norms.max()) if norms.size else 0.0
    keep = norms > 1e-12 * max(scale, 1e-300)  # a pair of parallel joints bounds nothing
    if keep.all():
        return ReachableSet(G=G / norms[:, None], h=h / norms)
    return ReachableSet(G=G[keep] / norms[keep, None], h=h[keep] / norms[keep])


def zonotope_rows(
    J_Minv: FloatArray, lower: FloatArray, upper: FloatArray, null: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return the facets of the path accelerations a redundant arm's torque box allows.

    With the null space in the budget, ``pdd = A t`` (``A = J M^-1``) for every
    ``t = tau - b~`` in ``[lower, upper]`` (:class:`~pathtrack.dynamics.PathState`): the
    image of a box, a zonotope with one generator ``r_i a_i`` per joint (``a_i`` the
    columns of ``A``, ``r_i`` the box's half-widths). Each facet is normal to ``m - 1``
    of the generators, i.e. to all but a set ``T`` of ``nv - m + 1``. Its normal ``n``
    has ``A^T n`` zero outside ``T``, and on ``T`` the coefficients ``c`` orthogonal to
    the rows ``T`` of a basis ``K`` of the null space of ``A`` (so that ``sum_T c_t e_t``
    lies in the range of ``A^T``): one vector, the generalised cross product of those
    ``nv - m`` columns. Then ``n = (A A^T)^-1 A_T c``, and the zonotope spans
    ``sum_T c_t centre_t +- sum_T |c_t| r_t`` along it. So the ``C(nv, m - 1)``
    two-sided rows returned describe the set exactly, in the form of the square arm's
    joint rows (``lower <= M~x xdd + m~s sdd <= upper``): :func:`interval_from_torques`,
    :func:`reachable_set` and the projection take them as they are. A square arm's rows
    are its joint rows, rescaled.

    Args:
        J_Minv: ``A = J M^-1``, shape ``(m, nv)``, full row rank.
        lower: ``tau_min - b~``, shape ``(nv,)``.
        upper: ``tau_max - b~``, shape ``(nv,)``.
        null: A basis of the null space of ``A``, shape ``(nv, nv - m)``: ``M Z`` for
            ``PathState.null_basis`` ``Z``; computed (SVD) if not given.

    Returns:
        ``(G, lo, hi)``: unit normals, shape ``(k, m)`` (their first ``m - 1`` columns
        multiply ``xdd``, the last ``sdd``), and the bounds, shape ``(k,)``; ``lo > hi``
        on some row if the box is empty.
    """
    m, nv = J_Minv.shape
    r = nv - m
    if null is None:
        null = np.linalg.svd(J_Minv)[2][m:].T
    mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    if r == 1:  # the usual redundant arm: c = (k_j, -k_i) for each pair T = (i, j)
        i, j = _pairs(nv)
        k = null[:, 0]
        k_i, k_j = k[i], k[j]
        combined = J_Minv[:, i] * k_j - J_Minv[:, j] * k_i  # A_T c, (m, K)
        centre = k_j * mid[i] - k_i * mid[j]
        spread = np.abs(k_j) * half[i] + np.abs(k_i) * half[j]
    else:
        others, minors, signs = _facet_tables(nv, m)  # T: (K, r + 1)
        if r == 0:
            c = np.ones((others.shape[0], 1))
        else:  # c_j = (-1)^j det(K_T without row j)
            c = signs * np.linalg.det(null[others][:, minors])
        combined = np.einsum("ikj,kj->ik", J_Minv[:, others], c)
        centre = np.einsum("kj,kj->k", c, mid[others])
        spread = np.einsum("kj,kj->k", np.abs(c), half[others])
    # n = (A A^T)^-1 A_T c, for every facet at once
    normals = solve(J_Minv.dot(J_Minv.T), combined).T
    norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    keep = norms > 1e-12 * float(norms.max())  # dependent generators span no facet
    if not keep.all():
        normals, norms, centre, spread = normals[keep], norms[keep], centre[keep], spread[keep]
    inv = 1.0 / norms
    return normals * inv[:, None], (centre - spread) * inv, (centre + spread) * inv


def _pairs(nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs ``i < j`` of ``nv`` generators (cached)."""
    pairs = _PAIRS.get(nv)
    if pairs is None:
        others = _facet_tables(nv, nv - 1)[0]
        pairs = _PAIRS[nv] = (others[:, 0].copy(), others[:, 1].copy())
    return pairs


_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _facet_tables(nv: int, m: int) -> tuple[np.ndarray, np.ndarray, FloatArray]:
    """Index tables of :func:`zonotope_rows` (cached): the sets ``T`` of ``nv - m + 1``
    generators a facet leaves out, the row indices of each ``(nv - m)``-minor of a
    ``(nv - m + 1, nv - m)`` matrix, and the cofactor signs."""
    key = (nv, m)
    tables = _FACETS.get(key)
    if tables is None:
        size = nv - m + 1
        others = np.array(list(itertools.combinations(range(nv), size)), dtype=int)
        minors = np.array([[c for c in range(size) if c != j] for j in range(size)],
                          dtype=int)
        signs = np.array([(-1.0) ** j for j in range(size)])
        tables = _FACETS[key] = (others, minors, signs)
    return tables


_FACETS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, FloatArray]] = {}


def _off_diagonal(k: int) -> tuple[FloatArray, FloatArray]:
    """Index arrays ``(i, j)`` of the ordered pairs ``i != j`` of ``k`` joints."""
    i, j = np.nonzero(~np.eye(k, dtype=bool))
    return i, j


_OFF_DIAGONAL = [_off_diagonal(k) for k in range(13)]


class Projector:
    """Closest reachable normal acceleration: ``argmin |xdd - xdd_c|^2`` over ``U~'``.

    Args:
        solver: A ``qpsolvers`` solver name (checked against
            ``qpsolvers.available_solvers``); ``"osqp"`` runs with tight
            tolerances and polishing so that the torques stay within limits.
    """

    def __init__(self, solver: str = "daqp") -> None:
        # imported here, not with the package: qpsolvers (and the scipy modules it
        # loads) costs ~0.3 s, most of `import pathtrack`
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            hint = '; pip install "pathtrack[osqp]"' if solver == "osqp" else ""
            raise SolverError(
                f"QP solver {solver!r} is not available; installed: "
                f"{sorted(qpsolvers.available_solvers)}{hint}"
            )
        self.solver = solver
        self._options: dict[str, object] = dict(_TIGHT_OPTIONS.get(solver, {}))
        self._sparse = solver in _SPARSE_SOLVERS
        self._problem = qpsolvers.Problem
        self._solve_problem = qpsolvers.solve_problem
        if self._sparse:
            import scipy.sparse

            self._csc = scipy.sparse.csc_matrix
        # daqp is called directly, with the arguments qpsolvers' daqp interface passes it
        # (the same answer without the Problem and Solution objects: 4-5 us against 12 us)
        self._daqp = _daqp_solve() if solver == "daqp" else None
        self._daqp_rows: dict[int, tuple[FloatArray, npt.NDArray[np.intc]]] = {}
        self.last_solve_time = 0.0

    def solve(self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray) -> FloatArray:
        """Return ``argmin 1/2 z^T P z + q^T z  s.t.  G z <= h`` (a general small QP).

        Raises:
            SolverError: If the solver fails or finds no solution.
        """
        return self._solve_arrays(P, q, G, h, "solution")

    def project(self, xdd_c: FloatArray, reachable: ReachableSet) -> FloatArray:
        """Return the point of ``U~'`` closest to ``xdd_c``.

        Raises:
            SolverError: If the solver fails; the problem and its answer are attached.
        """
        xdd = self._solve_arrays(np.eye(xdd_c.size), -np.asarray(xdd_c, dtype=float),
                                 reachable.G, reachable.h, "projection onto the reachable set")
        if not reachable.contains(xdd, 0.0):
            # An iterative solver's answer may sit just outside U~': pull it in along
            # the ray to the origin (inside U~' near the path), so torques stay in limits.
            xdd = pull_inside(xdd, reachable)
        return xdd

    def _solve_arrays(
        self, P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, what: str
    ) -> FloatArray:
        """``argmin 1/2 z^T P z + q^T z  s.t.  G z <= h`` through daqp directly or qpsolvers."""
        if self._daqp is None:
            # as floats: quadprog, for one, rejects integer arrays
            P, q, G, h = (np.asarray(a, dtype=float) for a in (P, q, G, h))
            if self._sparse:
                P, G = self._csc(P), self._csc(G)
            return self._run(self._problem(P=P, q=q, G=G, h=h), what)
        G = np.ascontiguousarray(G, dtype=float)
        h = np.ascontiguousarray(h, dtype=float)
        blower, sense = self._daqp_bounds(h.size)
        start = time.perf_counter()
        try:
            x, _, exitflag, _ = self._daqp(np.ascontiguousarray(P, dtype=float),
                                           np.ascontiguousarray(q, dtype=float), G, h,
                                           blower, sense)
        except Exception as exc:  # noqa: BLE001 - any solver failure becomes a SolverError
            raise SolverError(f"QP solver 'daqp' failed: {exc}",
                              self._problem(P=P, q=q, G=G, h=h)) from exc
        finally:
            self.last_solve_time = time.perf_counter() - start
        if exitflag <= 0 or not math.isfinite(sum(x.tolist())):
            raise SolverError(f"QP solver 'daqp' found no {what} (exit flag {exitflag})",
                              self._problem(P=P, q=q, G=G, h=h))
        return x

    def _daqp_bounds(self, rows: int) -> tuple[FloatArray, npt.NDArray[np.intc]]:
        """daqp's lower bounds (none: -1e30, as qpsolvers passes) and constraint kinds
        (0: inequality) for ``rows`` rows, made once per row count. daqp reads them
        only (it takes writable buffers; checked in the tests by reusing one projector)."""
        bounds = self._daqp_rows.get(rows)
        if bounds is None:
            bounds = self._daqp_rows[rows] = (np.full(rows, -1e30), np.zeros(rows, np.intc))
        return bounds

    def _run(self, problem: qpsolvers.Problem, what: str) -> FloatArray:
        """Solve ``problem``, timed (``last_solve_time``); a failure is a SolverError."""
        start = time.perf_counter()
        try:
            solution = self._solve_problem(problem, solver=self.solver, **self._options)
        except Exception as exc:  # noqa: BLE001 - any solver failure becomes a SolverError
            raise SolverError(f"QP solver {self.solver!r} failed: {exc}", problem) from exc
        finally:
            self.last_solve_time = time.perf_counter() - start
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            raise SolverError(f"QP solver {self.solver!r} found no {what}", problem, solution)
        return np.asarray(solution.x, dtype=float)


def _daqp_solve():  # noqa: ANN202 - daqp's own function
    """daqp's ``solve`` (qpsolvers lists daqp only when it imports)."""
    import daqp

    return daqp.solve


def pull_inside(xdd: FloatArray, reachable: ReachableSet) -> FloatArray:
    """Return ``alpha xdd`` with the largest ``alpha`` in [0, 1] inside ``U~'``.

    ``U~'`` contains the origin whenever zero normal acceleration is possible
    (always near the nominal trajectory, Section IV-A); otherwise the result
    is the origin, the safest normal command there is.
    """
    g = reachable.G.dot(xdd)
    ahead = g > 0  # the rows xdd moves toward; only they bound alpha
    alpha = float((reachable.h[ahead] / g[ahead]).min(initial=1.0))
    return (0.0 if alpha < 0.0 else alpha) * xdd


# Tolerances that make the iterative solvers exact enough for torque limits to hold.
_TIGHT_OPTIONS: dict[str, dict[str, object]] = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 20000,
             "verbose": False},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 100000},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}
_SPARSE_SOLVERS = {"osqp", "clarabel", "scs", "highs"}
