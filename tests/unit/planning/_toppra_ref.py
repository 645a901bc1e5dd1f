"""toppra as a reference solver on exactly the arrays our core gets.

toppra's seidel LP returns NaN where a row's ``coef_u`` changes sign unless
``x`` has a finite bound (STACK.md); it also fails with a bound far above the
problem's scale (1e6 on the planar circle). So every call gives both solvers
the same finite, non-binding ``x_max``.
"""

from __future__ import annotations

import logging

import numpy as np
import toppra
import toppra.algorithm as algo
import toppra.constraint as tc
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

from pathtrack.planning import PathInequalities

logging.getLogger("toppra").setLevel(logging.ERROR)

#: toppra's LPs need finite bounds: infinite ones become this.
BIG_BOUND = 1e12


class ArrayConstraint(tc.LinearConstraint):
    """A toppra constraint returning precomputed ``PathInequalities`` (interpolation scheme).

    Args:
        ineq: The rows, ``lower <= a u + b x <= upper``.
        x_max: Finite bound on ``x`` per node (toppra's ``xbound``), scalar or ``(N+1,)``.
    """

    def __init__(self, ineq: PathInequalities, x_max) -> None:
        super().__init__()
        self.ineq = ineq
        self.x_max = x_max
        self.identical = False
        self.set_discretization_type(tc.DiscretizationType.Interpolation)

    def get_dof(self):
        return -1

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        ineq = self.ineq
        n, k = ineq.coef_u.shape
        assert gridpoints.shape == (n,)
        eye = np.eye(k)
        F = np.broadcast_to(np.vstack([eye, -eye]), (n, 2 * k, k)).copy()
        g = np.hstack([np.minimum(ineq.upper, BIG_BOUND), -np.maximum(ineq.lower, -BIG_BOUND)])
        xbound = np.c_[np.zeros(n), np.broadcast_to(np.asarray(self.x_max, dtype=float), (n,))]
        # toppra reads the result as (a, b, c, F, g, ubound, xbound); its helper
        # passes its 6th and 7th arguments through in that order.
        return canlinear_colloc_to_interpolate(
            ineq.coef_u, ineq.coef_x, np.zeros((n, k)), F, g, None, xbound, gridpoints
        )


def dummy_path(s0: float, s1: float) -> toppra.SplineInterpolator:
    """A 1-dof straight path over ``[s0, s1]`` (TOPPRA only reads its interval)."""
    return toppra.SplineInterpolator([s0, s1], [[0.0], [1.0]])


def toppra_instance(s, ineq: PathInequalities, x_max) -> algo.TOPPRA:
    """A TOPPRA instance (seidel, ParametrizeConstAccel) on the arrays."""
    s = np.asarray(s, dtype=float)
    return algo.TOPPRA(
        [ArrayConstraint(ineq, x_max)],
        dummy_path(s[0], s[-1]),
        gridpoints=s,
        parametrizer="ParametrizeConstAccel",
    )


def toppra_solve(s, ineq: PathInequalities, x_max, sd_start=0.0, sd_end=0.0):
    """Run TOPPRA on the arrays; return (x, K, duration) (x None if it failed)."""
    s = np.asarray(s, dtype=float)
    inst = toppra_instance(s, ineq, x_max)
    _, sd, _, K = inst.compute_parameterization(sd_start, sd_end, return_data=True)
    if sd is None:
        return None, K, np.nan
    x = sd**2
    with np.errstate(divide="ignore"):
        t = np.sum(2 * np.diff(s) / (sd[:-1] + sd[1:]))
    return x, K, float(t)
