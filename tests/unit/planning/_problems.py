"""Test problems for the TOPP core and an LP reference for the discretisation.

* ``circle_problem``: the paper's Section III example (planar2, circle of
  radius 0.1 m about (0.4, 0) m, s = polar angle, limits 2 and 1 N m).
* ``spline_torque_problem``: a random joint-space spline on planar3 / ur5 /
  panda with torque rows from Pinocchio (gravity included).
* ``smooth_random_problem``: rows with smooth random coefficients.
* ``lp_*``: the same discretised problem as a scipy LP (the reference).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import toppra
from scipy.optimize import linprog

from pathtrack.planning import PathInequalities
from pathtrack.robot import load_robot

L1 = L2 = 0.3
CENTER = np.array([0.4, 0.0])
RADIUS = 0.1


@functools.cache
def robot(name: str):
    return load_robot(name)


def planar2_ik(point, elbow: float = 1.0) -> np.ndarray:
    """Analytic IK of the 2-link arm (links 0.3 / 0.3 m), one elbow side."""
    x, y = point
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = elbow * np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return np.array([q1, q2])


@functools.cache
def circle_path(n_waypoints: int = 401) -> toppra.SplineInterpolator:
    """Joint path q(s) of the circle, s = polar angle in [0, 2 pi] [rad]."""
    ss = np.linspace(0.0, 2.0 * np.pi, n_waypoints)
    pts = CENTER + RADIUS * np.c_[np.cos(ss), np.sin(ss)]
    q = np.unwrap(np.array([planar2_ik(p) for p in pts]), axis=0)
    return toppra.SplineInterpolator(ss, q)


def torque_rows(model, data, q, dq, ddq):
    """a = M q', b = M q'' + C(q, q') q', c = g at each node via rnea."""
    n = q.shape[0]
    zero = np.zeros(model.nv)
    a = np.empty((n, model.nv))
    b = np.empty((n, model.nv))
    c = np.empty((n, model.nv))
    for i in range(n):
        c[i] = pin.rnea(model, data, q[i], zero, zero)
        a[i] = pin.rnea(model, data, q[i], zero, dq[i]) - c[i]
        b[i] = pin.rnea(model, data, q[i], dq[i], ddq[i]) - c[i]
    return a, b, c


def path_torque_problem(name: str, path, s: np.ndarray, scale: float = 1.0):
    """Torque rows of robot ``name`` along a toppra path on grid ``s``."""
    rob = robot(name)
    a, b, c = torque_rows(rob.model, rob.data, path(s), path(s, 1), path(s, 2))
    return PathInequalities.from_affine(
        a, b, c, scale * rob.tau_min, scale * rob.tau_max, names=rob.joint_names
    )


def circle_problem(N: int, scale: float = 1.0):
    """(s, PathInequalities) of the paper's circle on an N-segment uniform grid."""
    s = np.linspace(0.0, 2.0 * np.pi, N + 1)
    return s, path_torque_problem("planar2", circle_path(), s, scale)


def random_spline(rng: np.random.Generator, n_joints: int, n_waypoints: int = 6, span=1.0):
    """A random cubic joint-space spline over s in [0, 1]."""
    ss = np.linspace(0.0, 1.0, n_waypoints)
    q = np.cumsum(rng.uniform(-span, span, size=(n_waypoints, n_joints)), axis=0)
    return toppra.SplineInterpolator(ss, q)


def spline_torque_problem(seed: int, name: str, N: int, scale: float = 1.0):
    """(s, PathInequalities, path) for a random spline on robot ``name``."""
    rng = np.random.default_rng(seed)
    rob = robot(name)
    path = random_spline(rng, rob.nv, span=0.6)
    s = np.linspace(0.0, 1.0, N + 1)
    return s, path_torque_problem(name, path, s, scale), path


def acceleration_rows(path, s, a_max, names=None) -> PathInequalities:
    """Joint acceleration limits |q' u + q'' x| <= a_max."""
    dq, ddq = path(s, 1), path(s, 2)
    return PathInequalities.from_affine(dq, ddq, 0.0, -a_max, a_max, names=names)


def smooth_random_problem(rng: np.random.Generator, k: int, N: int, length: float = 1.0):
    """Rows with smooth random coefficients; coef_u stays away from 0 (|a| >= 0.2)."""
    s = np.linspace(0.0, length, N + 1)[:, None]
    w = rng.uniform(0.5, 4.0, size=(2, k))
    ph = rng.uniform(0, 2 * np.pi, size=(2, k))
    sign = rng.choice([-1.0, 1.0], size=k)
    A = sign * (0.6 + 0.4 * np.sin(w[0] * s + ph[0]))
    B = rng.uniform(0.2, 2.0, size=k) * np.sin(w[1] * s + ph[1])
    lower = -rng.uniform(0.5, 2.0, size=k) * (1.0 + 0.2 * np.cos(s))
    upper = rng.uniform(0.5, 2.0, size=k) * (1.0 + 0.2 * np.sin(s))
    return s[:, 0], PathInequalities(A, B, lower, upper)


# ----------------------------------------------------------------- LP reference
def _lp_rows(s, ineq: PathInequalities):
    """Inequalities G x <= g over x_0..x_N for the interpolation scheme."""
    A, B, L, U = ineq.coef_u, ineq.coef_x, ineq.lower, ineq.upper
    N = s.size - 1
    h2 = 2.0 * np.diff(s)
    G, g = [], []
    for i in range(N):
        for node in (i, i + 1):
            for j in range(A.shape[1]):
                row = np.zeros(N + 1)
                # A (x_{i+1} - x_i) / (2h) + B x_node, times 2h
                row[i] -= A[node, j]
                row[i + 1] += A[node, j]
                row[node] += h2[i] * B[node, j]
                if np.isfinite(U[node, j]):
                    G.append(row)
                    g.append(h2[i] * U[node, j])
                if np.isfinite(L[node, j]):
                    G.append(-row)
                    g.append(-h2[i] * L[node, j])
    return np.array(G), np.array(g)


def lp_max(s, ineq, x_max=None, x_start=None, x_end=0.0, weights=None):
    """Maximise sum(weights * x) over feasible x; returns x or None if infeasible."""
    N = s.size - 1
    G, g = _lp_rows(s, ineq)
    xm = np.full(N + 1, np.inf) if x_max is None else np.broadcast_to(x_max, (N + 1,))
    bounds = [(0.0, None if not np.isfinite(m) else float(m)) for m in xm]
    for idx, value in ((0, x_start), (N, x_end)):
        if value is not None:
            if value > xm[idx]:
                return None
            bounds[idx] = (value, value)
    c = -(np.ones(N + 1) if weights is None else weights)
    res = linprog(c, A_ub=G, b_ub=g, bounds=bounds, method="highs")
    if res.status == 2:
        return None
    assert res.status == 0, res.message
    return res.x


def lp_stage_range(s, ineq, i, next_range, x_max=None):
    """(min, max) of x_i over stage i given x_{i+1} in next_range; None if empty."""
    A, B, L, U = ineq.coef_u, ineq.coef_x, ineq.lower, ineq.upper
    h2 = 2.0 * (s[i + 1] - s[i])
    rows, rhs = [], []
    for node in (i, i + 1):
        for j in range(A.shape[1]):
            # variables (u, x_i); x_{i+1} = x_i + h2 u
            cu = A[node, j] + (h2 * B[node, j] if node == i + 1 else 0.0)
            cx = B[node, j]
            if np.isfinite(U[node, j]):
                rows.append([cu, cx])
                rhs.append(U[node, j])
            if np.isfinite(L[node, j]):
                rows.append([-cu, -cx])
                rhs.append(-L[node, j])
    lo, hi = next_range
    rows += [[h2, 1.0], [-h2, -1.0], [0.0, -1.0]]
    rhs += [hi, -lo, 0.0]
    if x_max is not None:
        xm = np.broadcast_to(x_max, (s.size,))
        if np.isfinite(xm[i]):
            rows.append([0.0, 1.0])
            rhs.append(xm[i])
    out = []
    for sign in (1.0, -1.0):
        res = linprog([0.0, sign], A_ub=np.array(rows), b_ub=np.array(rhs),
                      bounds=[(None, None)] * 2, method="highs")  # fmt: skip
        if res.status == 2:
            return None
        out.append(np.inf if res.status == 3 else sign * res.fun)
    return out[0], out[1]


def coarse_random_problem(seed: int):
    """Wild rows on a coarse random grid (zeros, one-sided rows, x_max with zeros).

    Returns (s, ineq, x_max or None, sd_start, sd_end) or None if the grid is degenerate.
    """
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 5))
    N = int(rng.integers(2, 25))
    s = np.sort(rng.uniform(0, 2, N + 1))
    if np.any(np.diff(s) <= 1e-9):
        return None
    A = rng.normal(size=(N + 1, k))
    B = rng.normal(size=(N + 1, k))
    A[rng.random((N + 1, k)) < 0.2] = 0.0
    B[rng.random((N + 1, k)) < 0.1] = 0.0
    c = rng.normal(size=(N + 1, k)) * (0.3 if rng.random() < 0.5 else 0.0)
    lo = c - rng.uniform(0.1, 2, (N + 1, k))
    hi = c + rng.uniform(0.1, 2, (N + 1, k))
    lo[rng.random((N + 1, k)) < 0.15] = -np.inf
    hi[rng.random((N + 1, k)) < 0.15] = np.inf
    x_max = None if rng.random() < 0.5 else rng.uniform(0.0, 5, N + 1) * (rng.random(N + 1) > 0.05)
    sd_start = 0.0 if rng.random() < 0.6 else rng.uniform(0, 1.5)
    sd_end = 0.0 if rng.random() < 0.6 else rng.uniform(0, 1.5)
    return s, PathInequalities(A, B, lo, hi), x_max, sd_start, sd_end


def lp_finite_time_possible(s, ineq, x_max, x_start, x_end) -> bool:
    """Is there a feasible motion with x_i + x_{i+1} > 0 on every segment?"""
    N = s.size - 1
    G, g = _lp_rows(s, ineq)
    G2 = np.hstack([G, np.zeros((G.shape[0], 1))])
    S = np.zeros((N, N + 2))
    for i in range(N):
        S[i, i] = S[i, i + 1] = -1.0
        S[i, -1] = 1.0
    xm = np.full(N + 1, 1e6) if x_max is None else np.broadcast_to(x_max, (N + 1,))
    if x_start > xm[0] or x_end > xm[-1]:
        return False
    bounds = [(0.0, float(m)) for m in xm] + [(0.0, 1.0)]
    bounds[0] = (x_start, x_start)
    bounds[N] = (x_end, x_end)
    res = linprog(np.r_[np.zeros(N + 1), -1.0], A_ub=np.vstack([G2, S]),
                  b_ub=np.r_[g, np.zeros(N)], bounds=bounds, method="highs")  # fmt: skip
    return res.status == 0 and -res.fun > 1e-9
