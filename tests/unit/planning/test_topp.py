"""The TOPP core: exactness against an LP, invariants, hard cases, failures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack.exceptions import InfeasiblePathError, LimitsError, ShapeError
from pathtrack.planning import (
    PathInequalities,
    admissible_velocity_curve,
    constraint_violation,
    controllable_sets,
    node_times,
    solve_topp,
)
from tests.unit.planning._problems import (
    circle_problem,
    coarse_random_problem,
    lp_finite_time_possible,
    lp_max,
    lp_stage_range,
    smooth_random_problem,
)
from tests.unit.planning._toppra_ref import toppra_solve

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def box(n, k=1, A=1.0, B=0.0, lo=-1.0, hi=1.0, names=None):
    """Constant rows A u + B x in [lo, hi]."""
    full = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n, k)).copy()  # noqa: E731
    return PathInequalities(full(A), full(B), full(lo), full(hi), names)


def check_invariants(profile, s, ineq, x_max=None, sd_start=0.0, sd_end=0.0):
    """Every limit holds at every node; 0 <= x <= x_ctrl <= x_mvc; boundaries; times."""
    assert constraint_violation(s, ineq, profile.x, profile.u, x_max=x_max) <= 1e-9
    assert np.all(profile.x >= 0)
    assert np.all(profile.x <= profile.x_ctrl * (1 + 1e-12))
    assert np.all(profile.x_ctrl <= profile.x_mvc * (1 + 1e-9) + 1e-12)
    assert profile.x[0] == pytest.approx(sd_start**2, rel=1e-12, abs=1e-15)
    assert profile.x[-1] == pytest.approx(sd_end**2, rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(profile.t, node_times(s, profile.x), rtol=1e-14)
    assert np.all(np.isfinite(profile.t))


# ------------------------------------------------------------------ closed forms
@given(
    length=st.floats(0.1, 10.0),
    accel=st.floats(0.1, 10.0),
    half=st.integers(1, 300),
)
def test_double_integrator_even_grid_is_bang_bang(length, accel, half):
    N = 2 * half
    s = np.linspace(0.0, length, N + 1)
    profile = solve_topp(s, box(N + 1, lo=-accel, hi=accel))
    assert profile.duration == pytest.approx(2 * math.sqrt(length / accel), rel=1e-12)
    np.testing.assert_allclose(np.abs(profile.u), accel, rtol=1e-9)


@given(length=st.floats(0.1, 10.0), accel=st.floats(0.1, 10.0), half=st.integers(1, 300))
def test_double_integrator_odd_grid_within_discretisation(length, accel, half):
    N = 2 * half + 1
    s = np.linspace(0.0, length, N + 1)
    profile = solve_topp(s, box(N + 1, lo=-accel, hi=accel))
    exact = 2 * math.sqrt(length / accel)
    assert exact * (1 - 1e-12) <= profile.duration <= exact * (1 + 1.0 / N)


def test_velocity_limit_gives_trapezoid():
    length, accel, v = 2.0, 1.0, 0.5
    N = 2000
    s = np.linspace(0.0, length, N + 1)
    profile = solve_topp(s, box(N + 1, lo=-accel, hi=accel), x_max=v**2)
    exact = length / v + v / accel  # accelerate, cruise, decelerate
    assert profile.duration == pytest.approx(exact, rel=1e-3)
    assert np.max(profile.x) <= v**2 * (1 + 1e-15)
    check_invariants(profile, s, box(N + 1, lo=-accel, hi=accel), x_max=v**2)


# --------------------------------------------------------------- LP reference
def _random_case(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 5))
    length = rng.uniform(0.2, 2.0)
    N = max(int(rng.integers(5, 50)), int(40 * length))  # fine enough: greedy is exact
    s, ineq = smooth_random_problem(rng, k, N, length)
    x_max = None if rng.random() < 0.5 else rng.uniform(0.5, 5) * (1 + 0.5 * np.sin(3 * s))
    sd_start = 0.0 if rng.random() < 0.6 else rng.uniform(0, 1.5)
    sd_end = 0.0 if rng.random() < 0.6 else rng.uniform(0, 1.5)
    return s, ineq, x_max, sd_start, sd_end


@given(seed=seeds)
def test_profile_is_the_pointwise_maximum_of_the_lp(seed):
    """x_i of the profile = max x_i over all feasible discretised motions."""
    s, ineq, x_max, sd_start, sd_end = _random_case(seed)
    ref = lp_max(s, ineq, x_max, sd_start**2, sd_end**2)
    if ref is None:
        with pytest.raises(InfeasiblePathError):
            solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
        return
    profile = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    np.testing.assert_allclose(profile.x, ref, rtol=1e-6, atol=1e-7)
    check_invariants(profile, s, ineq, x_max, sd_start, sd_end)
    assert profile.duration <= node_times(s, ref)[-1] * (1 + 1e-6)
    assert profile.metadata["non_monotone_stages"] == 0


@given(seed=seeds)
def test_controllable_sets_are_exact_stage_lps(seed):
    s, ineq, x_max, _, sd_end = _random_case(seed)
    try:
        KL, KU = controllable_sets(s, ineq, x_max=x_max, sd_end=sd_end)
    except InfeasiblePathError:
        assert lp_max(s, ineq, x_max, None, sd_end**2) is None
        return
    rng = np.random.default_rng(seed)
    for i in rng.choice(s.size - 1, size=min(8, s.size - 1), replace=False):
        lo, hi = lp_stage_range(s, ineq, i, (KL[i + 1], KU[i + 1]), x_max)
        assert KU[i] == pytest.approx(hi, rel=1e-7, abs=1e-9)
        assert KL[i] == pytest.approx(lo, rel=1e-7, abs=1e-9)
    # x_ctrl[0] is the largest start from which the end is reachable at all.
    x0 = lp_max(s, ineq, x_max, None, sd_end**2, weights=np.eye(s.size)[0])
    assert KU[0] == pytest.approx(x0[0], rel=1e-6, abs=1e-9)


def test_admissible_curve_matches_node_lp():
    rng = np.random.default_rng(3)
    s, ineq = smooth_random_problem(rng, 3, 30)
    mvc = admissible_velocity_curve(s, ineq)
    from scipy.optimize import linprog

    for i in range(s.size):
        a, b = ineq.coef_u[i], ineq.coef_x[i]
        G = np.vstack([np.c_[a, b], -np.c_[a, b], [[0.0, -1.0]]])
        g = np.r_[ineq.upper[i], -ineq.lower[i], 0.0]
        res = linprog([0, -1], A_ub=G, b_ub=g, bounds=[(None, None)] * 2, method="highs")
        assert mvc[i] == pytest.approx(-res.fun, rel=1e-9)


# ------------------------------------------------------------------ properties
@given(seed=seeds, slack=st.floats(0.0, 1.0), scale=st.floats(1.0, 3.0))
def test_looser_limits_never_give_a_longer_duration(seed, slack, scale):
    s, ineq, x_max, sd_start, sd_end = _random_case(seed)
    try:
        tight = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    except InfeasiblePathError:
        return
    loose = PathInequalities(ineq.coef_u, ineq.coef_x, ineq.lower - slack, ineq.upper + slack)
    xm = None if x_max is None else x_max * scale
    relaxed = solve_topp(s, loose, x_max=xm, sd_start=sd_start, sd_end=sd_end)
    assert relaxed.duration <= tight.duration * (1 + 1e-12)
    assert np.all(relaxed.x >= tight.x * (1 - 1e-9) - 1e-12)


def test_circle_torque_scaling_never_slower():
    s, ineq = circle_problem(300)
    durations = []
    for scale in (1.0, 1.2, 2.0):
        scaled = PathInequalities(ineq.coef_u, ineq.coef_x, ineq.lower * scale, ineq.upper * scale)
        durations.append(solve_topp(s, scaled).duration)
    assert durations[0] > durations[1] > durations[2]
    # no gravity, no friction: time scales as 1 / sqrt(torque scale)
    assert durations[2] == pytest.approx(durations[0] / math.sqrt(2.0), rel=1e-9)


def test_circle_invariants_and_one_torque_saturated():
    s, ineq = circle_problem(400)
    profile = solve_topp(s, ineq)
    check_invariants(profile, s, ineq)
    u = profile.u
    # the paper: one of the joint torques is always saturated -- in the
    # discretisation, at one end of each segment, except where the
    # acceleration switches (u between its bounds on that one segment)
    sat = np.zeros(u.size, dtype=bool)
    for nodes, x in ((slice(0, -1), profile.x[:-1]), (slice(1, None), profile.x[1:])):
        tau = ineq.coef_u[nodes] * u[:, None] + ineq.coef_x[nodes] * x[:, None]
        ratio = np.maximum(tau / ineq.upper[nodes], tau / ineq.lower[nodes])
        sat |= ratio.max(axis=1) > 1 - 1e-9
    assert np.count_nonzero(~sat) <= 6


def test_boundary_velocities_honoured():
    s, ineq = circle_problem(200)
    mvc = admissible_velocity_curve(s, ineq)
    sd_start = 0.5 * math.sqrt(mvc[0])
    sd_end = 0.3 * math.sqrt(mvc[-1])
    profile = solve_topp(s, ineq, sd_start=sd_start, sd_end=sd_end)
    check_invariants(profile, s, ineq, sd_start=sd_start, sd_end=sd_end)
    rest = solve_topp(s, ineq)
    assert profile.duration < rest.duration


# ------------------------------------------------------------------ hard cases
def _zero_crossing_problem(N, exact_zero=True):
    """Joint-acceleration-like rows of q = (cos(pi s), s^2 - s) on s in [0, 2]:
    q1' = -pi sin(pi s) vanishes at s = 0, 1, 2 (nodes), q2' = 2 s - 1 at s = 0.5."""
    s = np.linspace(0.0, 2.0, N + 1)
    dq = np.c_[-np.pi * np.sin(np.pi * s), 2 * s - 1]
    ddq = np.c_[-np.pi**2 * np.cos(np.pi * s), np.full_like(s, 2.0)]
    if exact_zero:
        dq[np.isclose(s % 1.0, 0.0) | np.isclose(s % 1.0, 1.0), 0] = 0.0
        dq[np.isclose(s, 0.5), 1] = 0.0
    amax = np.array([3.0, 2.0])
    acc = PathInequalities.from_affine(dq, ddq, 0.0, -amax, amax, names=["a1", "a2"])
    vel = PathInequalities.velocity_rows(dq, [2.0, 1.5], names=["v1", "v2"])
    return s, acc.stack(vel), dq, ddq


@pytest.mark.parametrize("N", [40, 400, 1000])
def test_rows_with_vanishing_coef_u(N):
    s, ineq, dq, ddq = _zero_crossing_problem(N)
    profile = solve_topp(s, ineq)
    check_invariants(profile, s, ineq)
    # at a node where q1' = 0 the row a1 bounds x alone: |q1''| x <= 3
    zero = np.flatnonzero(ineq.coef_u[:, 0] == 0.0)
    assert zero.size >= 3
    assert np.all(profile.x_mvc[zero] <= 3.0 / np.abs(ddq[zero, 0]) * (1 + 1e-12))
    # no stall mid-path: sd > 0 everywhere except the ends
    assert np.all(profile.x[1:-1] > 0)


def test_nearly_vanishing_coef_u_is_like_zero():
    s, exact, _, _ = _zero_crossing_problem(400, exact_zero=True)
    _, rounded, _, _ = _zero_crossing_problem(400, exact_zero=False)  # ~1e-16 instead of 0
    a = solve_topp(s, exact)
    b = solve_topp(s, rounded)
    check_invariants(b, s, rounded)
    assert b.duration == pytest.approx(a.duration, rel=1e-9)
    tiny = np.array(exact.coef_u)
    tiny[tiny == 0.0] = 1e-13  # velocity rows too: 1e-13 u + q'^2 x <= v^2
    c = solve_topp(s, PathInequalities(tiny, exact.coef_x, exact.lower, exact.upper))
    assert c.duration == pytest.approx(a.duration, rel=1e-12)


@pytest.mark.parametrize("eps", [0.0, 1e-9, 1e-6, 1e-3])
def test_small_coef_u_no_worse_than_toppra(eps):
    """Next to zero inertia (|coef_u| small but not negligible at a node) the
    rows are steep in (u, x); the profile must stay feasible and finite and be
    no slower than toppra's on the same arrays."""
    s, exact, _, _ = _zero_crossing_problem(400)
    A = np.array(exact.coef_u)
    A[:, :2][A[:, :2] == 0.0] = eps
    ineq = PathInequalities(A, exact.coef_x, exact.lower, exact.upper, exact.names)
    profile = solve_topp(s, ineq, x_max=1e3)
    check_invariants(profile, s, ineq, x_max=1e3)
    _, _, t_ref = toppra_solve(s, ineq, 1e3)
    assert profile.duration <= t_ref * (1 + 1e-9)
    assert profile.duration == pytest.approx(t_ref, rel=1e-5)


def test_coef_u_crossing_zero_between_nodes_and_tangent_mvc():
    """a(s) = s - 0.5037 changes sign inside a segment; the admissible curve
    x <= 1 / |b| dips where b is largest and touches the motion there."""
    N = 500
    s = np.linspace(0.0, 1.0, N + 1)
    a = np.c_[s - 0.5037, np.ones_like(s)]
    b = np.c_[1.0 + 4.0 * np.exp(-((s - 0.5) ** 2) / 0.001), np.zeros_like(s)]
    ineq = PathInequalities(a, b, -np.ones((N + 1, 2)), np.ones((N + 1, 2)))
    profile = solve_topp(s, ineq)
    check_invariants(profile, s, ineq)
    assert np.all(profile.x[1:-1] > 0)
    i = np.argmin(profile.x_mvc[100:-100]) + 100
    gap = (profile.x_mvc - profile.x)[i - 5 : i + 6] / profile.x_mvc[i]
    assert gap.min() < 5e-3  # the motion grazes the dip of the admissible curve
    _, _, t_ref = toppra_solve(s, ineq, 1e3)
    # where coef_u is small the greedy's best x_i is not the largest: our repair
    # step trades a little x_i for a larger x_{i+1} and ends up faster than toppra
    assert profile.duration <= t_ref * (1 + 1e-9)
    assert profile.duration == pytest.approx(t_ref, rel=1e-3)


def test_very_short_segments():
    N = 200
    base = np.linspace(0.0, 1.0, N + 1)
    s = np.sort(np.r_[base, base[50] + 1e-9, base[120] + 1e-12, base[121] - 1e-10])
    n = s.size
    a = np.c_[1.0 + 0.5 * np.sin(5 * s), np.cos(3 * s) + 1.5]
    b = np.c_[np.sin(7 * s), 0.3 * np.cos(2 * s)]
    ineq = PathInequalities(a, b, -np.ones((n, 2)), np.ones((n, 2)))
    profile = solve_topp(s, ineq)
    check_invariants(profile, s, ineq)
    keep = np.isin(s, base)
    plain = solve_topp(
        base, PathInequalities(a[keep], b[keep], -np.ones((N + 1, 2)), np.ones((N + 1, 2)))
    )
    assert profile.duration == pytest.approx(plain.duration, rel=1e-3)


def test_straight_stretch_with_no_x_dependence():
    """coef_x = 0 (a straight joint-space line): x_mvc is infinite, decel still bounds x."""
    N = 100
    s = np.linspace(0.0, 1.0, N + 1)
    profile = solve_topp(s, box(N + 1, k=2, A=[1.0, 0.5], B=0.0, lo=-1.0, hi=1.0))
    assert np.all(np.isinf(profile.x_mvc))
    assert profile.duration == pytest.approx(2.0, rel=1e-12)


def test_single_stop_in_the_middle_is_allowed():
    N = 100
    s = np.linspace(0.0, 1.0, N + 1)
    x_max = np.full(N + 1, np.inf)
    x_max[50] = 0.0
    profile = solve_topp(s, box(N + 1), x_max=x_max)
    assert profile.x[50] == 0.0
    assert profile.duration == pytest.approx(2 * 2 * math.sqrt(0.5 / 1.0), rel=1e-12)


@given(seed=seeds)
def test_coarse_wild_problems_solve_iff_a_finite_time_motion_exists(seed):
    """Coarse random grids, zero coefficients, one-sided rows, x_max with zeros:
    the core finds a motion exactly when the LP says one exists."""
    case = coarse_random_problem(seed)
    if case is None:
        return
    s, ineq, x_max, sd_start, sd_end = case
    possible = lp_finite_time_possible(s, ineq, x_max, sd_start**2, sd_end**2)
    try:
        profile = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    except InfeasiblePathError:
        assert not possible
        return
    except LimitsError:
        assert lp_max(s, ineq, 1e6 if x_max is None else x_max, sd_start**2, sd_end**2) is not None
        return
    assert possible
    check_invariants(profile, s, ineq, x_max, sd_start, sd_end)


@pytest.mark.parametrize("seed", [30, 214, 732, 1170])
def test_greedy_stop_on_coarse_grid_is_avoided(seed):
    """Cases where the plain greedy pass ends at rest on a segment (infinite time)
    although moving motions exist: the repair / retry finds one."""
    s, ineq, x_max, sd_start, sd_end = coarse_random_problem(seed)
    assert lp_finite_time_possible(s, ineq, x_max, sd_start**2, sd_end**2)
    profile = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    check_invariants(profile, s, ineq, x_max, sd_start, sd_end)
    assert np.all(profile.x[:-1] + profile.x[1:] > 0)
    assert np.isfinite(profile.duration)


# ---------------------------------------------------------------------- failures
def test_gravity_a_joint_cannot_hold():
    """At node 37 joint2's row does not depend on (u, x) and 0 is outside its bounds."""
    N = 60
    s = np.linspace(0.0, 1.2, N + 1)
    ineq = box(N + 1, k=2, A=[1.0, 0.5], B=[0.2, 0.1], names=("joint1", "joint2"))
    A, B, lo, hi = (np.array(v) for v in (ineq.coef_u, ineq.coef_x, ineq.lower, ineq.upper))
    A[37, 1] = B[37, 1] = 0.0
    lo[37, 1], hi[37, 1] = 0.4, 1.0  # e.g. tau_min - g > 0
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, PathInequalities(A, B, lo, hi, ineq.names))
    err = info.value
    assert err.s_index == 37 and err.s == pytest.approx(s[37]) and err.joint == "joint2"
    assert "joint2" in str(err) and "0.74" in str(err)


def test_segment_whose_ends_conflict():
    N = 20
    s = np.linspace(0.0, 1.0, N + 1)
    A = np.ones((N + 1, 2))
    lo, hi = np.full((N + 1, 2), -1.0), np.full((N + 1, 2), 1.0)
    lo[8, 0] = 0.5  # node 8 needs u >= 0.5 ...
    hi[9, 1] = -0.5  # ... node 9 needs u <= -0.5: segment [s8, s9] has no constant u
    ineq = PathInequalities(A, np.zeros((N + 1, 2)), lo, hi, ("j1", "j2"))
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, ineq)
    assert info.value.s_index == 8 and info.value.joint in ("j1", "j2")


def test_required_speed_cannot_be_shed_before_the_end():
    """Node 45 needs sd^2 >= 1 (row 'fast'); with |u| <= 1 it takes s = 0.5 to stop."""
    N = 50
    s = np.linspace(0.0, 1.0, N + 1)
    A = np.c_[np.ones(N + 1), np.zeros(N + 1)]
    B = np.c_[np.zeros(N + 1), -np.ones(N + 1)]
    lo = np.c_[-np.ones(N + 1), np.full(N + 1, -np.inf)]
    hi = np.c_[np.ones(N + 1), np.full(N + 1, np.inf)]
    hi[45, 1] = -1.0
    ineq = PathInequalities(A, B, lo, hi, ("decel", "fast"))
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, ineq, sd_start=1.5)
    assert info.value.s_index == 45 and info.value.joint == "fast"


def test_start_velocity_above_controllable_set():
    s, ineq = circle_problem(100)
    _, KU = controllable_sets(s, ineq)
    with pytest.raises(InfeasiblePathError, match="sd_start") as info:
        solve_topp(s, ineq, sd_start=1.01 * math.sqrt(KU[0]))
    assert info.value.s_index == 0 and info.value.s == 0.0
    assert info.value.joint in ("joint1", "joint2")
    solve_topp(s, ineq, sd_start=0.999 * math.sqrt(KU[0]))


def test_end_velocity_above_admissible_curve():
    s, ineq = circle_problem(100)
    mvc = admissible_velocity_curve(s, ineq)
    with pytest.raises(InfeasiblePathError, match="sd_end") as info:
        solve_topp(s, ineq, sd_end=1.01 * math.sqrt(mvc[-1]))
    assert info.value.s_index == 100 and info.value.s == pytest.approx(2 * np.pi)
    assert info.value.joint in ("joint1", "joint2")


def test_limits_that_pin_sd_to_zero_on_a_segment():
    N = 30
    s = np.linspace(0.0, 1.0, N + 1)
    x_max = np.full(N + 1, np.inf)
    x_max[10:12] = 0.0
    with pytest.raises(InfeasiblePathError, match="infinite time") as info:
        solve_topp(s, box(N + 1), x_max=x_max)
    assert info.value.s_index == 10 and info.value.joint == "x_max"


def test_unbounded_speed_raises_limits_error():
    N = 10
    s = np.linspace(0.0, 1.0, N + 1)
    with pytest.raises(LimitsError, match="bounds the path velocity"):
        solve_topp(s, box(N + 1, A=0.0, B=0.0))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(s=np.linspace(0, 1, 5)), ShapeError, "shape"),
        (dict(s=np.r_[0.0, 0.5, 0.5, 0.7, 0.8, 1.0]), ShapeError, "strictly increasing"),
        (dict(x_max=-1.0), ShapeError, "x_max"),
        (dict(sd_start=-1.0), ValueError, "sd_start"),
        (dict(sd_end=np.nan), ValueError, "sd_end"),
    ],
)
def test_bad_inputs(kwargs, error, match):
    args = dict(s=np.linspace(0, 1, 6))
    args.update(kwargs)
    s = args.pop("s")
    with pytest.raises(error, match=match):
        solve_topp(s, box(6), **args)
    with pytest.raises(TypeError, match="PathInequalities"):
        solve_topp(np.linspace(0, 1, 6), (1, 2, 3, 4))
