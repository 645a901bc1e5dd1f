"""PathProfile on small hand-made profiles: the controllable boundary next to an infinite
admissible curve, range errors, quiet queries and file round trips (found by mutation
testing, issue 15)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pathtrack.exceptions import PathDomainError
from pathtrack.planning import PathProfile, ProfileFileError


def _profile(x_mvc, x_ctrl=None, metadata=None):
    """Constant u = 0.5 on s in [0, 2] from x = 1: x = 1, 2, 3 at the nodes."""
    s = np.array([0.0, 1.0, 2.0])
    x = np.array([1.0, 2.0, 3.0])
    t = np.r_[0.0, np.cumsum(2.0 * np.diff(s) / (np.sqrt(x[:-1]) + np.sqrt(x[1:])))]
    ctrl = np.full(3, 10.0) if x_ctrl is None else x_ctrl
    return PathProfile(s, x, np.array([0.5, 0.5]), t, ctrl, np.asarray(x_mvc, dtype=float),
                       metadata or {})


def test_controllable_boundary_at_the_ends_is_exact_next_to_an_infinite_curve():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # inf * 0 must not leak a RuntimeWarning
        first = _profile([2.0, np.inf, np.inf]).sd_controllable(0.0)
        last = _profile([np.inf, np.inf, 4.0]).sd_controllable(2.0)
        inside = _profile([np.inf, np.inf, 4.0]).sd_controllable(1.5)
    assert first == pytest.approx(np.sqrt(2.0), rel=1e-15)
    assert last == pytest.approx(2.0, rel=1e-15)
    assert inside == pytest.approx(np.sqrt(10.0), rel=1e-15)  # inf curve: x_ctrl binds


def test_controllable_boundary_interpolates_the_curve_of_its_own_segment():
    p = _profile([1.0, 3.0, 9.0], x_ctrl=np.full(3, 100.0))
    # s = 1.5: halfway between x_mvc 3 and 9
    assert p.sd_controllable(1.5) == pytest.approx(np.sqrt(6.0), rel=1e-15)
    assert p.sd_controllable(0.25) == pytest.approx(np.sqrt(1.5), rel=1e-15)


@pytest.mark.parametrize("bad", [np.nan, [0.5, -1.0], [2.5, 0.5]])
def test_queries_outside_the_grid_name_the_first_bad_s(bad):
    p = _profile([9.0, 9.0, 9.0])
    expected = np.ravel(bad)[np.isnan(np.ravel(bad)) | (np.ravel(bad) < 0)
                            | (np.ravel(bad) > 2)][0]
    with pytest.raises(PathDomainError, match=f"s = {expected} is outside the profile's "
                                              r"range \[0.0, 2.0\]") as info:
        p.sd(bad)
    assert info.value.s == pytest.approx(expected, nan_ok=True)
    assert p.sd(0.0) == 1.0  # the ends are inside


def test_time_at_is_quiet_where_the_motion_starts_from_rest():
    s = np.array([0.0, 1.0])
    p = PathProfile(s, [0.0, 2.0], [1.0], [0.0, 2.0 / np.sqrt(2.0)], [2.0, 2.0], [9.0, 9.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert p.time_at(0.0) == 0.0
        assert p.time_at(0.5) == pytest.approx(1.0, rel=1e-15)  # s = t^2 / 2


def test_metadata_with_nan_round_trips(tmp_path):
    p = _profile([9.0, 9.0, 9.0], metadata={"gap": float("nan"), "n": 2})
    back = PathProfile.load(p.save(tmp_path / "nan"))
    assert np.isnan(back.metadata["gap"]) and back.metadata["n"] == 2


def test_load_says_which_method_writes_profiles(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("not a zip")
    with pytest.raises(ProfileFileError, match="written by PathProfile.save"):
        PathProfile.load(text)


def test_repr_gives_the_segments_range_and_duration():
    p = _profile([9.0, 9.0, 9.0])
    assert repr(p) == f"PathProfile(N=2, s=[0, 2], duration={p.duration:.6g} s)"
