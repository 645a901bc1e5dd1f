"""The PathCoordinates contract, checked on every shipped family (see cases.py).

Round trips y -> p -> y, J1 = dy/dp and J1dot pdot against central finite
differences on the operational manifold, and continuity of s along the path.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack.robot import difference
from tests._finite_diff import assert_close, numerical_jacobian
from tests.unit.paths.cases import CASES, random_p

IDS = [case[0] for case in CASES]
seeds = st.integers(min_value=0, max_value=2**32 - 1)


@pytest.fixture(params=CASES, ids=IDS, scope="module")
def case(request):
    name, factory, x_noise = request.param
    return factory(), x_noise


@given(seed=seeds)
def test_round_trip_p_to_y_to_p(case, seed):
    coords, x_noise = case
    rng = np.random.default_rng(seed)
    p = random_p(coords, rng, x_noise)
    y = coords.to_operational(p)
    assert y.shape == (coords.space.point_size,)
    p_back = coords.to_path(y, s_hint=p[-1] + 1e-3 * coords.length)
    assert_close(p_back, p, rtol=0, atol=1e-10, what="p -> y -> p")
    y_back = coords.to_operational(p_back)
    err = difference(coords.space, y, y_back)
    assert np.max(np.abs(err)) < 1e-10, f"y -> p -> y off by {err}"


@given(seed=seeds)
def test_jacobian_matches_finite_differences(case, seed):
    coords, x_noise = case
    rng = np.random.default_rng(seed)
    p = random_p(coords, rng, x_noise)
    numeric = numerical_jacobian(
        coords.to_operational,
        p,
        eps=1e-6,
        difference=lambda a, b: difference(coords.space, a, b),
    )
    J1 = coords.jacobian(p)
    assert J1.shape == (coords.dim, coords.dim)
    assert_close(J1, numeric, rtol=1e-6, atol=1e-8, what=f"{type(coords).__name__} J1")


@given(seed=seeds)
def test_drift_matches_finite_differences(case, seed):
    coords, x_noise = case
    rng = np.random.default_rng(seed)
    p = random_p(coords, rng, x_noise)
    pd = rng.normal(size=coords.dim)
    eps = 1e-6
    numeric = (coords.jacobian(p + eps * pd) - coords.jacobian(p - eps * pd)) @ pd / (2 * eps)
    assert_close(coords.drift(p, pd), numeric, rtol=1e-5, atol=1e-7,
                 what=f"{type(coords).__name__} J1dot pdot")


def test_s_is_continuous_along_the_whole_path(case):
    coords, x_noise = case
    s0, sf = coords.s_range
    s_values = np.linspace(s0, sf, 2001)
    rng = np.random.default_rng(7)
    s_hint = None
    recovered = []
    for s in s_values:
        x = coords.x_desired + rng.uniform(-0.3, 0.3, coords.dim - 1) * x_noise
        p = coords.to_path(coords.to_operational(np.append(x, s)), s_hint)
        recovered.append(p[-1])
        s_hint = p[-1]
    np.testing.assert_allclose(recovered, s_values, rtol=0, atol=1e-9)


@given(seed=seeds)
def test_frame_and_float_kernels_agree_with_the_public_methods(case, seed):
    """frame() is to_path() + jacobian(); the package's hot path uses the float kernels."""
    coords, x_noise = case
    rng = np.random.default_rng(seed)
    p = random_p(coords, rng, x_noise)
    y = coords.to_operational(p)
    hint = p[-1] + 1e-3 * coords.length
    p_frame, J1 = coords.frame(y, hint)
    assert np.array_equal(p_frame, coords.to_path(y, hint))
    assert np.array_equal(J1, coords.jacobian(p_frame))
    pd = rng.normal(size=coords.dim)
    drift = coords._drift_floats(p_frame.tolist(), pd.tolist())
    assert np.array_equal(np.array(drift), coords.drift(p_frame, pd))
    assert np.array_equal(np.array(coords._jacobian_flat(p_frame.tolist())), J1.ravel())
