"""PathProfile queries, sampling and NPZ files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack.exceptions import PathDomainError, ShapeError
from pathtrack.planning import PathProfile, ProfileFileError, solve_topp
from tests.unit.planning._problems import circle_problem


@pytest.fixture(scope="module")
def profile():
    s, ineq = circle_problem(200)
    return solve_topp(s, ineq)


@pytest.fixture(scope="module")
def moving_profile():
    """A profile that starts and ends in motion (sd > 0 at both ends)."""
    s, ineq = circle_problem(150)
    return solve_topp(s, ineq, sd_start=2.0, sd_end=3.0)


def test_node_queries_match_arrays(profile):
    np.testing.assert_allclose(profile.sd(profile.s), np.sqrt(profile.x), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(profile.time_at(profile.s), profile.t, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(profile.s_at_time(profile.t), profile.s, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(profile.sdd(profile.s[:-1]), profile.u)
    assert profile.sdd(profile.s[-1]) == profile.u[-1]
    assert profile.duration == profile.t[-1]
    assert profile.s_range == (0.0, 2 * np.pi)


@given(w=st.floats(0.0, 1.0), seg=st.integers(0, 199))
def test_sd_is_linear_in_x_within_a_segment(profile, w, seg):
    s0, s1 = profile.s[seg], profile.s[seg + 1]
    s = s0 + w * (s1 - s0)
    x = (1 - w) * profile.x[seg] + w * profile.x[seg + 1]
    assert profile.sd(s) == pytest.approx(np.sqrt(x), rel=1e-9, abs=1e-12)
    # right-continuous: s_{i+1} itself belongs to the next segment (except s_N)
    i = min(int(np.searchsorted(profile.s, s, side="right")) - 1, 199)
    assert i in (seg, seg + 1)
    assert profile.sdd(s) == profile.u[i]


@given(t=st.floats(0.0, 1.0))
def test_time_and_s_are_inverse(profile, moving_profile, t):
    for p in (profile, moving_profile):
        tt = t * p.duration
        s = p.s_at_time(tt)
        assert p.time_at(s) == pytest.approx(tt, rel=1e-9, abs=1e-12)
        assert p.s_at_time(p.time_at(s)) == pytest.approx(s, rel=1e-9, abs=1e-12)


def test_time_at_is_exact_for_constant_acceleration(moving_profile):
    """Within a segment s(t) = s_i + sd_i tau + u tau^2 / 2: check by integrating dt = ds / sd."""
    p = moving_profile
    i = 40
    ss = np.linspace(p.s[i], p.s[i + 1], 20001)
    sd = p.sd(ss)
    t_num = p.t[i] + np.sum(0.5 * (1 / sd[1:] + 1 / sd[:-1]) * np.diff(ss))
    assert p.time_at(p.s[i + 1]) == pytest.approx(t_num, rel=1e-8)


def test_sample_is_consistent_with_node_times(profile, moving_profile):
    for p in (profile, moving_profile):
        rate = 1000.0
        smp = p.sample(rate)
        t, s, sd, sdd = smp
        np.testing.assert_allclose(np.diff(t), 1 / rate, rtol=1e-9)
        assert t[0] == 0.0 and t[-1] <= p.duration < t[-1] + 1 / rate
        assert np.all(np.diff(s) >= 0)
        np.testing.assert_allclose(p.time_at(s), t, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(sd, p.sd(s), rtol=1e-7, atol=1e-9)
        i = np.clip(np.searchsorted(p.t, t, side="right") - 1, 0, p.n_segments - 1)
        np.testing.assert_array_equal(sdd, p.u[i])
        assert smp.s is s


def test_sample_rejects_bad_rate(profile):
    with pytest.raises(ValueError, match="rate_hz"):
        profile.sample(0.0)


def test_out_of_range_raises(profile):
    with pytest.raises(PathDomainError, match="outside"):
        profile.sd(-0.01)
    with pytest.raises(PathDomainError):
        profile.time_at([0.0, 7.0])
    assert profile.s_at_time(-1.0) == 0.0
    assert profile.s_at_time(profile.duration + 1.0) == pytest.approx(2 * np.pi)


def test_controllable_boundary_between_motion_and_admissible_curve(profile):
    s = np.linspace(0, 2 * np.pi, 3001)
    ctrl = profile.sd_controllable(s)
    assert np.all(profile.sd(s) <= ctrl * (1 + 1e-12) + 1e-12)
    i = np.searchsorted(profile.s, s, side="right").clip(1, profile.n_segments) - 1
    w = (s - profile.s[i]) / np.diff(profile.s)[i]
    mvc = (1 - w) * profile.x_mvc[i] + w * profile.x_mvc[i + 1]
    assert np.all(ctrl**2 <= mvc * (1 + 1e-12))
    np.testing.assert_allclose(profile.sd_controllable(profile.s), np.sqrt(profile.x_ctrl))


def test_arrays_read_only_and_validated(profile):
    with pytest.raises(ValueError):
        profile.x[0] = 1.0
    kw = {n: getattr(profile, n) for n in ("s", "x", "u", "t", "x_ctrl", "x_mvc")}
    with pytest.raises(ShapeError, match="shape"):
        PathProfile(**{**kw, "u": kw["u"][:-1]})
    with pytest.raises(ShapeError, match=">= 0"):
        PathProfile(**{**kw, "x": -kw["x"] - 1})
    with pytest.raises(ShapeError, match="increasing"):
        PathProfile(**{**kw, "s": kw["s"][::-1]})


def test_npz_round_trip_is_exact(profile, tmp_path):
    path = tmp_path / "plan.npz"
    profile.save(path)
    back = PathProfile.load(path)
    for name in ("s", "x", "u", "t", "x_ctrl", "x_mvc"):
        np.testing.assert_array_equal(getattr(back, name), getattr(profile, name))
    assert dict(back.metadata) == dict(profile.metadata)
    assert back.duration == profile.duration


def test_npz_round_trip_keeps_infinite_admissible_curve(tmp_path):
    s = np.linspace(0, 1, 11)
    p = PathProfile(s, np.zeros(11), np.zeros(10), np.arange(11.0), np.ones(11),
                    np.full(11, np.inf), {"note": "toy", "n": 3})  # fmt: skip
    p.save(tmp_path / "inf")
    back = PathProfile.load(tmp_path / "inf.npz")
    assert np.all(np.isinf(back.x_mvc)) and back.metadata["n"] == 3


def test_load_rejects_other_files(tmp_path, profile):
    text = tmp_path / "notes.npz"
    text.write_text("not a zip")
    with pytest.raises(ProfileFileError, match="not a PathProfile"):
        PathProfile.load(text)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.arange(3))
    with pytest.raises(ProfileFileError, match="format"):
        PathProfile.load(other)
    arr = tmp_path / "arr.npy"
    np.save(arr, np.arange(3))
    with pytest.raises(ProfileFileError):
        PathProfile.load(arr)
    with pytest.raises(FileNotFoundError):
        PathProfile.load(tmp_path / "missing.npz")
    broken = tmp_path / "broken.npz"
    profile.save(broken)
    data = dict(np.load(broken))
    data["x"] = data["x"][:-1]
    np.savez(broken, **data)
    with pytest.raises(ProfileFileError, match="invalid"):
        PathProfile.load(broken)
    with pytest.raises(TypeError, match="JSON"):
        PathProfile(profile.s, profile.x, profile.u, profile.t, profile.x_ctrl, profile.x_mvc,
                    {"bad": object()}).save(tmp_path / "bad")  # fmt: skip
