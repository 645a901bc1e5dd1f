"""PathProfile's input checks and their messages, its sampling at whole-number durations
and at the tolerance of the end time, and ParametricTorqueRows' minimum-time loop with
Coulomb friction, the model's own viscous friction, its default number of solves and its
relative stopping rule (found by mutation testing, issue 15)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pinocchio as pin
import pytest

from pathtrack.dynamics import PathDynamics, compute_joint_path
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.exceptions import PathDomainError, ShapeError
from pathtrack.planning import PathProfile, solve_topp
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.robot.model import RobotModel
from tests.unit.planning.test_mutants_parametric import CIRCLE, N, _theta

# ----------------------------------------------------------------- PathProfile


def _profile(s=(0.0, 1.0, 2.0), x=(1.0, 1.0, 1.0), u=(0.0, 0.0), t=(0.0, 1.0, 2.0),
             x_ctrl=(9.0, 9.0, 9.0), x_mvc=(9.0, 9.0, 9.0), metadata=None):
    """Default: sd = 1 on s in [0, 2], so t = s (durations are whole numbers)."""
    return PathProfile(s, x, u, t, x_ctrl, x_mvc, {} if metadata is None else metadata)


def _consistent(s, x):
    """A profile whose u and t follow exactly from s and x (as solve_topp builds them)."""
    s, x = np.asarray(s, dtype=float), np.asarray(x, dtype=float)
    u = np.diff(x) / (2.0 * np.diff(s))
    t = np.r_[0.0, np.cumsum(2.0 * np.diff(s) / (np.sqrt(x[:-1]) + np.sqrt(x[1:])))]
    return PathProfile(s, x, u, t, np.full(s.size, 9.0), np.full(s.size, 9.0))


def _shape_error(**kwargs):
    with pytest.raises(ShapeError) as info:
        _profile(**kwargs)
    return str(info.value)


def test_grid_must_be_one_dimensional_with_two_nodes():
    """Guards `s.ndim != 1 or s.size < 2` (not `and`) and its message: a (1, 2) grid has
    two nodes but two dimensions, a one-node grid one dimension but too few nodes."""
    assert _shape_error(s=[[0.0, 1.0]], x=[1.0, 1.0], u=[0.0], t=[0.0, 1.0],
                        x_ctrl=[9.0, 9.0], x_mvc=[9.0, 9.0]) == \
        "PathProfile.s must have shape (N+1,) with N >= 1, got (1, 2)"
    assert _shape_error(s=[0.0], x=[1.0], u=np.zeros(0), t=[0.0], x_ctrl=[9.0],
                        x_mvc=[9.0]) == \
        "PathProfile.s must have shape (N+1,) with N >= 1, got (1,)"


def test_grid_must_be_strictly_increasing_even_as_unsigned_integers():
    """Guards `diff(s) > 0` (a repeated node is rejected, not only a step back), its exact
    message, and the conversion of s to floats before the check: an unsigned-integer grid
    that goes back would wrap around in np.diff (1 - 2 = 255) and pass."""
    message = "PathProfile.s must be strictly increasing"
    assert _shape_error(s=[0.0, 1.0, 1.0]) == message
    assert _shape_error(s=np.array([0, 2, 1], dtype=np.uint8)) == message
    # an increasing unsigned grid is fine and stored as floats
    p = _profile(s=np.array([0, 1, 2], dtype=np.uint8))
    assert p.s.dtype == np.float64 and p.duration == 2.0


def test_time_must_be_non_decreasing_and_may_stand_still():
    """Guards the `diff(t) < 0` check (present, and `<` not `<=`: a segment of zero time is
    allowed), its exact message, and the conversion of t to floats before the check (an
    unsigned t that goes back would wrap around in np.diff)."""
    message = "PathProfile.t must be non-decreasing"
    assert _shape_error(t=[0.0, 2.0, 1.0]) == message
    assert _shape_error(t=np.array([0, 2, 1], dtype=np.uint8)) == message
    still = _profile(t=[0.0, 1.0, 1.0])
    assert still.duration == 1.0
    assert still.sample_at([0.5, 1.0]).s.tolist() == [0.5, 1.0]


def test_x_and_the_boundaries_are_checked_with_their_messages():
    """Guards the finiteness message of s, x, u, t and the x_ctrl/x_mvc rule "not NaN, not
    negative" (either one raises: `or`, both tests present) with its message."""
    assert _shape_error(x=[1.0, np.inf, 1.0]) == "PathProfile.x must be finite"
    assert _shape_error(u=[0.0, np.nan]) == "PathProfile.u must be finite"
    nan = _shape_error(x_ctrl=[9.0, np.nan, 9.0])
    assert nan == "PathProfile.x_ctrl must be >= 0 (inf allowed), not NaN"
    assert _shape_error(x_mvc=[9.0, 9.0, -1.0]) == \
        "PathProfile.x_mvc must be >= 0 (inf allowed), not NaN"
    assert _profile(x_mvc=[np.inf, 9.0, np.inf]).x_mvc[0] == np.inf


def test_metadata_is_a_read_only_copy():
    """Guards storing the metadata as a MappingProxy of a copy (under the name metadata):
    the caller's dict can change afterwards without changing the profile, and the profile's
    metadata cannot be written."""
    source = {"solver": "topp"}
    p = _profile(metadata=source)
    source["solver"] = "changed"
    assert p.metadata == {"solver": "topp"}
    with pytest.raises(TypeError):
        p.metadata["solver"] = "x"  # type: ignore[index]


def test_queries_take_exact_fractions_and_name_the_first_bad_s():
    """Guards the float conversion of s in the queries (a Fraction is a number numpy only
    reads as float when told to; as an object array isnan would fail) and that the error
    names the first s outside the grid, not an end of the grid that came before it."""
    p = _consistent([0.0, 1.0, 2.0], [1.0, 2.0, 3.0])
    assert p.sd(Fraction(1, 2)) == np.sqrt(1.5)
    assert p.time_at([Fraction(0), Fraction(2)]).tolist() == [0.0, p.duration]
    for bad, first in (([0.0, 2.5], 2.5), ([2.0, -1.0], -1.0)):
        with pytest.raises(PathDomainError, match=rf"^s = {first} is outside") as info:
            p.sd(bad)
        assert info.value.s == first


def test_sample_includes_the_end_of_a_whole_number_duration():
    """Guards the count `floor(duration * rate * (1 + 1e-12)) + 1`: a duration of exactly
    4 steps gives 5 samples, the last at the end; and a rate below 1 Hz is valid."""
    p = _profile()  # duration 2, t = s, sd = 1
    samples = p.sample(2.0)
    np.testing.assert_array_equal(samples.t, [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_array_equal(samples.s, [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_array_equal(samples.sd, np.ones(5))
    np.testing.assert_array_equal(samples.sdd, np.zeros(5))
    slow = p.sample(0.5)  # one sample every 2 s
    np.testing.assert_array_equal(slow.t, [0.0, 2.0])
    np.testing.assert_array_equal(slow.s, [0.0, 2.0])


def test_sample_at_accepts_times_up_to_the_relative_tolerance_and_no_further():
    """Guards the range check of sample_at: t = duration and t = duration * (1 + 1e-12)
    are accepted (`<=`, the tolerance multiplies), t = 1.5 duration and negative times are
    refused (each part of the `and` counts) with the message naming the range."""
    p = _profile()
    end = p.sample_at([p.duration, p.duration * (1.0 + 1e-12)])
    np.testing.assert_array_equal(end.s, [2.0, 2.0])
    np.testing.assert_array_equal(end.sd, [1.0, 1.0])
    with pytest.raises(ValueError) as info:
        p.sample_at([0.5, 3.0])
    assert str(info.value) == "sample times must lie in [0, 2] s, got [0.5, 3]"
    with pytest.raises(ValueError) as info:
        p.sample_at([-0.25, 0.5])
    assert str(info.value) == "sample times must lie in [0, 2] s, got [-0.25, 0.5]"


def test_sample_at_returns_float_times_from_integers_and_fractions():
    """Guards the float conversion of the sample times: ProfileSamples.t is float64 even
    from integer times, and exact Fractions are read as their float values."""
    p = _profile()
    ints = p.sample_at([0, 1, 2])
    assert ints.t.dtype == np.float64
    np.testing.assert_array_equal(ints.s, [0.0, 1.0, 2.0])
    frac = p.sample_at([Fraction(1, 4)])
    assert frac.t.dtype == np.float64 and frac.s.tolist() == [0.25]


def test_sample_at_the_end_of_a_stop_lands_exactly_on_the_last_node():
    """Guards the upper clip of sigma at h: decelerating from x = 2 to rest on [0, 1], the
    quadratic at tau = duration rounds to 1 + 2**-52; the sample must stay on s_N = 1."""
    p = _consistent([0.0, 1.0], [2.0, 0.0])
    tau = p.duration
    assert tau * (np.sqrt(2.0) + 0.5 * p.u[0] * tau) > 1.0  # the rounding this is about
    end = p.sample_at(p.duration)
    assert end.s.tolist() == [1.0] and end.sd[0] < 1e-15


def test_sample_at_never_goes_back_before_the_segment_start():
    """Guards the lower clip of sigma at 0: PathProfile does not require u and t to agree
    with x (a hand-made or imported profile); with sd_0 = 1, u = -2 and a segment of 2 s the
    quadratic would turn back to s = -2, the sample stays at s_0 = 0 with sd = 0."""
    p = PathProfile([0.0, 1.0], [1.0, 1.0], [-2.0], [0.0, 2.0], [9.0, 9.0], [9.0, 9.0])
    out = p.sample_at([0.25, 2.0])
    assert out.s.tolist() == [0.25 * (1.0 - 0.25), 0.0]
    assert out.sd.tolist() == [0.5, 0.0]


# --------------------------------------------------------- ParametricTorqueRows



@pytest.fixture(scope="module")
def joint_path(planar2):
    return compute_joint_path(PathDynamics(planar2, CIRCLE),
                              np.linspace(0.0, 2 * np.pi, N + 1), [-0.5, 1.2])


def test_rows_have_no_joint_names_when_a_joint_has_several_dofs():
    """Guards `names = ... if len(joint_names) == nv else None`: one spherical joint has
    one name but three dofs, so the rows get the default names, one per dof."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(joint, pin.Inertia(1.0, np.array([0.1, 0.0, 0.0]),
                                               np.diag([0.1, 0.2, 0.3])), pin.SE3.Identity())
    model.addBodyFrame("link", joint, pin.SE3.Identity(), 0)
    robot = RobotModel.from_pinocchio(model, torque_limits=[5.0, 5.0, 5.0])
    assert robot.joint_names == ["ball"] and robot.nv == 3
    s = np.linspace(0.0, 1.0, 3)
    path = JointPath(s, np.tile(pin.neutral(model), (3, 1)), np.tile([1.0, 0.0, 0.0], (3, 1)),
                     np.zeros((3, 3)))
    rows = ParametricTorqueRows(robot, path)
    assert rows.names is None
    a, b, c = rows.coefficients(model.inertias[1].toDynamicParameters())
    # turning about x (the axis through the centre of mass): a = I_xx on joint 0 only
    np.testing.assert_allclose(a, np.tile([0.1, 0.0, 0.0], (3, 1)), rtol=0, atol=1e-15)
    ineq = rows.inequalities(a, b, c, robot.tau_min, robot.tau_max)
    assert ineq.row_names == ("row 0", "row 1", "row 2")


def test_minimum_time_profile_uses_the_coulomb_levels(planar2, joint_path):
    """Guards passing `coulomb` to the coefficients in the loop: the profile is the one of
    the rows with the Coulomb term (one solve, no viscous friction), slower than without."""
    rows = ParametricTorqueRows(planar2, joint_path)
    theta = _theta(planar2)
    coulomb = np.array([0.2, 0.1])
    profile = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max,
                                        coulomb=coulomb)
    a, b, c = rows.coefficients(theta, coulomb=coulomb)
    reference = solve_topp(rows.s, rows.inequalities(a, b, c, planar2.tau_min,
                                                     planar2.tau_max))
    np.testing.assert_array_equal(profile.x, reference.x)
    free = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max)
    assert profile.duration > free.duration * 1.01


def test_minimum_time_profile_iterates_on_the_models_own_viscous_friction(planar2,
                                                                          joint_path):
    """Guards `np.any(self._viscous_model)` in the first-solve exit: an arm whose model has
    the friction gets the same profile as an arm without it given the friction as
    `viscous`, not the friction-free first solve."""
    d = np.array([0.3, 0.2])
    theta = _theta(planar2)
    own = ParametricTorqueRows(planar2.with_friction(d), joint_path)
    given = ParametricTorqueRows(planar2, joint_path)
    with_model = own.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max)
    with_arg = given.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d)
    np.testing.assert_array_equal(with_model.x, with_arg.x)
    free = given.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max)
    assert with_model.duration > free.duration * 1.03


def test_minimum_time_profile_solves_at_most_eight_times_by_default(planar2, joint_path):
    """Guards the default `iterations=8`: with strong friction (d = 1) the duration still
    changes by ~0.25 % per solve after 8 solves, so the default result is the 8th solve."""
    rows = ParametricTorqueRows(planar2, joint_path)
    theta = _theta(planar2)
    d = np.array([1.0, 1.0])
    default = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d)
    eight = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                      iterations=8)
    nine = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                     iterations=9)
    np.testing.assert_array_equal(default.x, eight.x)
    assert abs(nine.duration - eight.duration) > 1e-3 * eight.duration


def test_minimum_time_profile_stops_on_a_relative_change_of_1e_6(planar2, joint_path):
    """Guards the stopping rule |T_k - T_{k-1}| <= 1e-6 T_{k-1} (relative: times the
    previous duration, not divided by it). With limits at 1 % the duration is ~7.7 s, where
    a 1e-6 / T rule would ask for two more digits; the 4th solve (change 3e-7) is
    the answer, computed here solve by solve."""
    rows = ParametricTorqueRows(planar2, joint_path)
    theta = _theta(planar2)
    tau_min, tau_max = 0.01 * planar2.tau_min, 0.01 * planar2.tau_max
    d = np.array([0.003, 0.002])
    solves, sd_ref = [], None
    for _ in range(5):
        a, b, c = rows.coefficients(theta, viscous=d, sd_ref=sd_ref)
        solves.append(solve_topp(rows.s, rows.inequalities(a, b, c, tau_min, tau_max)))
        sd_ref = np.sqrt(solves[-1].x)
    T = [p.duration for p in solves]
    assert T[0] > 7.0
    change = [abs(T[k] - T[k - 1]) / T[k - 1] for k in range(1, 5)]
    assert change[1] > 1e-6 >= change[2]  # settles at the 4th solve
    assert change[2] > 1e-6 / T[2] ** 2  # a 1e-6 / T rule would go on to the 5th solve
    profile = rows.minimum_time_profile(theta, tau_min, tau_max, viscous=d)
    np.testing.assert_array_equal(profile.x, solves[3].x)
    assert not np.array_equal(solves[3].x, solves[4].x)
