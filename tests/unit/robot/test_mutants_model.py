"""RobotModel: the parts the mutation run found untested (issue 15).

Models built in code (a limited revolute joint, a continuous one, a ball joint, frames
that share a name) for from_pinocchio, the tool frame's choice, the torque limits'
checks and messages, the inertia check and random_configuration; and the accessors
no unit test read (name, friction, repr, summary, with_limits, torque_ratio...).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import LimitsError, ModelError, ShapeError, load_robot
from pathtrack.robot import OperationalSpace, RobotModel
from pathtrack.robot.model import check_inertias, dof_names
from tests._finite_diff import assert_close

SE3_I = pin.SE3.Identity()


def _offset(x):
    return pin.SE3(np.eye(3), np.array([x, 0.0, 0.0]))


def _rod(mass=1.0):
    return pin.Inertia.FromBox(mass, 0.3, 0.02, 0.02)


def _arm(*, continuous=True, name="codearm"):
    """joint "r" (revolute z, limits [-0.5, 0.2] rad, effort 5 N m), then joint "c"
    (continuous z, nq = 2, Pinocchio's "no limit" effort) with a 0.3 m rod each."""
    model = pin.Model()
    model.name = name
    r = model.addJoint(0, pin.JointModelRZ(), SE3_I, "r", np.array([5.0]), np.array([10.0]),
                       np.array([-0.5]), np.array([0.2]))
    model.appendBodyToJoint(r, _rod(), _offset(0.15))
    if continuous:
        c = model.addJoint(r, pin.JointModelRUBZ(), _offset(0.3), "c")
        model.appendBodyToJoint(c, _rod(0.5), _offset(0.15))
    return model


def _ball_arm():
    """A ball joint "ball" (3 dofs) then a revolute "elbow", efforts 4 and 2 N m."""
    model = pin.Model()
    b = model.addJoint(0, pin.JointModelSpherical(), SE3_I, "ball", np.full(3, 4.0),
                       np.full(3, 10.0), np.full(4, -1.0), np.full(4, 1.0))
    model.appendBodyToJoint(b, _rod(), _offset(0.15))
    e = model.addJoint(b, pin.JointModelRY(), _offset(0.3), "elbow", np.array([2.0]),
                       np.array([10.0]), np.array([-3.0]), np.array([3.0]))
    model.appendBodyToJoint(e, _rod(0.5), _offset(0.15))
    return model


def _with_inertia(mass=1.0, lever=(0.0, 0.0, 0.0), inertia=None, joint=1):
    """_arm() with one body replaced (set field by field: pin.Inertia() checks its input)."""
    model = _arm()
    body = pin.Inertia(1.0, np.zeros(3), np.eye(3))
    body.mass, body.lever = mass, np.array(lever, dtype=float)
    body.inertia = np.eye(3) if inertia is None else inertia
    model.inertias[joint] = body
    return model


LIMITS = [5.0, 2.0]  # for _arm(): its continuous joint has no usable effort


# ------------------------------------------------------------------ from_pinocchio
def test_from_pinocchio_names_the_robot_and_keeps_its_arguments():
    model = _arm()
    model.addFrame(pin.Frame("tip", 2, 0, _offset(0.3), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("mid", 1, 0, _offset(0.15), pin.FrameType.OP_FRAME))
    robot = RobotModel.from_pinocchio(model, torque_limits=LIMITS)
    assert robot.name == "codearm"
    assert robot.tool_frame == "mid"  # the last frame by default
    assert robot.urdf_path is None and robot.package_dirs == ()
    np.testing.assert_array_equal(robot.friction, np.zeros((2, 2)))
    named = RobotModel.from_pinocchio(model, name="other", tool_frame="tip",
                                      torque_limits=LIMITS, friction=[0.5, 0.25])
    assert named.name == "other" and named.tool_frame == "tip"
    np.testing.assert_array_equal(named.friction, np.diag([0.5, 0.25]))
    q, v = named.neutral(), np.array([1.0, -2.0])
    assert_close(named.bias(q, v) - robot.bias(q, v), [0.5, -0.5], rtol=0, atol=1e-12,
                 what="friction in b")
    model.name = ""
    assert RobotModel.from_pinocchio(model, torque_limits=LIMITS).name == "robot"
    one_joint = RobotModel.from_pinocchio(_arm(continuous=False))  # effort 5 from the model
    assert one_joint.nv == 1 and one_joint.tau_max.tolist() == [5.0]


def test_from_pinocchio_rejects_what_is_not_an_arm():
    with pytest.raises(ModelError, match=r"^expected a pinocchio\.Model, got str$"):
        RobotModel.from_pinocchio("ur5")
    with pytest.raises(ModelError, match=r"^the model has no moving joint$"):
        RobotModel.from_pinocchio(pin.Model())
    model = _with_inertia(mass=-1.0, joint=2)
    with pytest.raises(ModelError, match=r"^the model: the body of joint 'c' has a non-physical"):
        RobotModel.from_pinocchio(model, torque_limits=LIMITS)


def test_the_tool_frame_prefers_the_link_then_an_operational_frame():
    """Frames sharing a name: BODY before OP_FRAME before FIXED_JOINT before any other
    type, whatever their order in the model."""
    model = _arm()
    added = {}
    for name, kind in (("tool", pin.FrameType.OP_FRAME), ("tool", pin.FrameType.BODY),
                       ("tip", pin.FrameType.FIXED_JOINT), ("tip", pin.FrameType.OP_FRAME),
                       ("end", pin.FrameType.SENSOR), ("end", pin.FrameType.FIXED_JOINT)):
        added[name, kind] = model.addFrame(pin.Frame(name, 2, 0, _offset(0.3), kind))
    for name, kind in (("tool", pin.FrameType.BODY), ("tip", pin.FrameType.OP_FRAME),
                       ("end", pin.FrameType.FIXED_JOINT)):
        robot = RobotModel.from_pinocchio(model, tool_frame=name, torque_limits=LIMITS)
        assert robot.tool_frame_id == added[name, kind]


# ------------------------------------------------------------------ torque limits
def test_torque_limits_by_joint_name_are_checked_and_converted():
    robot = load_robot("planar2", torque_limits={"joint1": 0.5, "joint2": (-0.25, 0.75)})
    assert robot.tau_max.tolist() == [0.5, 0.75] and robot.tau_min.tolist() == [-0.5, -0.25]
    with pytest.raises(LimitsError, match=r"^torque limit of joint 'joint1' must be positive, "
                                          r"got 0$"):
        load_robot("planar2", torque_limits={"joint1": 0})
    ball = _ball_arm()
    with pytest.raises(LimitsError, match=r"^joint 'ball' has 3 dofs; give an array$"):
        RobotModel.from_pinocchio(ball, torque_limits={"ball": 1.0})
    assert dof_names(ball) == ["ball[0]", "ball[1]", "ball[2]", "elbow"]


def test_torque_limit_arrays_are_float_and_name_the_bad_joints():
    robot = load_robot("planar2", torque_limits=[3, 1])
    assert robot.tau_max.dtype == robot.tau_min.dtype == np.float64
    assert robot.tau_min.tolist() == [-3.0, -1.0]
    pairs = load_robot("planar2", torque_limits=[[-3, 2], [-1, 1]])
    assert pairs.tau_min.dtype == np.float64 and pairs.tau_max.tolist() == [2.0, 1.0]
    with pytest.raises(LimitsError, match=r"^torque limits must be positive, got \[0\.5, 0\.0\] "
                                          r"\(joints \['joint2'\]\); give \|tau\| limits in "
                                          r"N m$"):
        load_robot("planar2", torque_limits=[0.5, 0.0])


@pytest.mark.parametrize("limits", [[1e300, 1.0], [[np.nan, 1.0], [-1.0, 1.0]]])
def test_an_unlimited_or_undefined_limit_is_not_usable(limits):
    """1e300 N m and more is Pinocchio's "no limit"; a NaN bound is no limit either."""
    message = (r"^joint 'joint1' has no usable torque limit \(effort = .*\); set a positive "
               r"<limit effort=\.\.\.> in the URDF or pass torque_limits=\{'joint1': value\}$")
    with pytest.raises(LimitsError, match=message):
        load_robot("planar2", torque_limits=limits)
    below = load_robot("planar2", torque_limits=[0.999e300, 1.0])
    assert below.tau_max[0] == 0.999e300


def test_a_code_model_without_efforts_asks_for_limits():
    with pytest.raises(LimitsError, match=r"joint 'c' has no usable torque limit"):
        RobotModel.from_pinocchio(_arm())


def test_a_limit_pair_must_have_zero_strictly_inside():
    with pytest.raises(LimitsError, match=r"^joint 'joint1': torque limits \[0, 1\] N m must "
                                          r"contain zero with tau_min < 0 < tau_max$"):
        load_robot("planar2", torque_limits=[[0.0, 1.0], [-1.0, 1.0]])


# ------------------------------------------------------------------ inertias
def test_the_inertia_check_names_the_body_and_its_numbers():
    fix = r"; mass and principal inertias must be finite and non-negative$"
    bad = np.diag([-1.2345678e-4, 1.0, 2.0])  # 6 digits in the message
    with pytest.raises(ModelError, match=r"^arm: the body of joint 'r' has a non-physical inertia "
                                         r"\(mass 1 kg, inertia eigenvalues \[-0\.000123, 1\.0, "
                                         r"2\.0\]\)" + fix):
        check_inertias(_with_inertia(inertia=bad), "arm")
    with pytest.raises(ModelError, match=r"\(mass -1 kg, inertia eigenvalues \[1\.0, 1\.0, "
                                         r"1\.0\]\)" + fix):
        check_inertias(_with_inertia(mass=-1.0), "arm")
    with pytest.raises(ModelError, match=r"'r' .*\(mass 1 kg, inertia eigenvalues \[nan, nan, "
                                         r"nan\]\)" + fix):
        check_inertias(_with_inertia(lever=(np.inf, 0.0, 0.0)), "arm")


def test_a_massless_body_and_a_round_off_negative_inertia_pass():
    check_inertias(_with_inertia(mass=0.0, inertia=np.zeros((3, 3))), "arm")
    check_inertias(_with_inertia(inertia=np.diag([-1e-12, 1.0, 1.0]), joint=2), "arm")
    with pytest.raises(ModelError, match="'c' has a non-physical inertia"):
        check_inertias(_with_inertia(inertia=np.diag([-1e-4, 1.0, 1.0]), joint=2), "arm")


# ------------------------------------------------------------------ configurations
def test_random_configurations_respect_limits_and_the_continuous_circle():
    """r in its limits [-0.5, 0.2] (and spread over them); c's (cos, sin) on the unit
    circle with its angle spread over (-pi, pi]."""
    robot = RobotModel.from_pinocchio(_arm(), torque_limits=LIMITS)
    rng = np.random.default_rng(7)
    q = np.array([robot.random_configuration(rng) for _ in range(200)])
    assert q.min(axis=0)[0] >= -0.5 and q.max(axis=0)[0] <= 0.2
    assert q[:, 0].max() - q[:, 0].min() > 0.6  # measured 0.69 of the 0.7 rad range
    assert_close(np.hypot(q[:, 1], q[:, 2]), np.ones(200), rtol=0, atol=1e-12, what="|c| = 1")
    angle = np.arctan2(q[:, 2], q[:, 1])
    assert angle.min() < -2.5 and angle.max() > 2.5  # measured -3.12 and 3.12
    assert 0.35 < np.mean(np.abs(angle) < math.pi / 2) < 0.65  # measured 0.525
    panda = load_robot("panda")
    lower = np.maximum(panda.model.lowerPositionLimit, -np.pi)
    upper = np.minimum(panda.model.upperPositionLimit, np.pi)
    qp = np.array([panda.random_configuration(rng) for _ in range(200)])
    assert np.all(qp >= lower) and np.all(qp <= upper)
    assert np.all(qp.max(axis=0) - qp.min(axis=0) > 0.9 * (upper - lower))  # spread


def test_check_functions_name_the_vector():
    planar2 = load_robot("planar2")
    with pytest.raises(ShapeError, match="^configuration q must"):
        planar2.check_configuration([0.1, np.nan])
    with pytest.raises(ShapeError, match="^joint velocity v must"):
        planar2.check_velocity([0.1, 0.2, 0.3])
    with pytest.raises(ShapeError, match="^v0 must"):
        planar2.check_velocity([np.inf, 0.0], "v0")
    assert planar2.check_velocity([1, 2]).tolist() == [1.0, 2.0]


# ------------------------------------------------------------------ accessors
def test_name_friction_and_package_dirs_are_kept():
    robot = load_robot("planar2", friction=[0.4, 0.2])
    assert robot.name == "planar2"
    np.testing.assert_array_equal(robot.friction, np.diag([0.4, 0.2]))
    q, v = np.array([0.3, -0.7]), np.array([1.0, -2.0])
    frictionless = load_robot("planar2")
    assert_close(robot.bias(q, v) - frictionless.bias(q, v), [0.4, -0.4], rtol=0, atol=1e-12,
                 what="Gamma v in b")
    assert_close(robot.tool_dynamics(q, v, OperationalSpace.PLANAR).b, robot.bias(q, v),
                 rtol=0, atol=1e-12, what="b of tool_dynamics")
    other = RobotModel(frictionless.model, name="x", urdf_path=None, package_dirs=["/a", "b"],
                       torque_limits=[1.0, 1.0])
    assert other.package_dirs == (Path("/a"), Path("b"))


def test_friction_is_a_float_matrix_and_must_be_finite():
    planar2 = load_robot("planar2")
    gamma = planar2.with_friction([1, 2]).friction
    assert gamma.dtype == np.float64 and gamma.tolist() == [[1.0, 0.0], [0.0, 2.0]]
    with pytest.raises(ShapeError, match="^friction must be finite$"):
        planar2.with_friction([0.1, np.nan])


def test_with_limits_replaces_then_scales_both_bounds():
    planar2 = load_robot("planar2")  # limits +-2, +-1
    replaced = planar2.with_limits([[-3.0, 4.0], [-1.5, 0.5]])
    assert replaced.tau_min.tolist() == [-3.0, -1.5] and replaced.tau_max.tolist() == [4.0, 0.5]
    scaled = planar2.with_limits(scale=0.25)
    assert scaled.tau_min.tolist() == [-0.5, -0.25] and scaled.tau_max.tolist() == [0.5, 0.25]
    both = planar2.with_limits([3.0, 1.5], scale=2.0)
    assert both.tau_min.tolist() == [-6.0, -3.0] and both.tau_max.tolist() == [6.0, 3.0]
    with pytest.raises(LimitsError, match=r"^torque limit scale must be positive, got 0$"):
        planar2.with_limits(scale=0)


def test_torque_ratio_uses_the_limit_on_the_side_of_the_torque():
    robot = load_robot("planar2", torque_limits=[[-4.0, 2.0], [-1.0, 0.5]])
    ratio = robot.torque_ratio([[-2.0, 0.25], [1.0, -1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(ratio, [[0.5, 0.5], [0.5, 1.0], [0.0, 0.0]])


def test_repr_and_summary_give_the_numbers():
    planar2 = load_robot("planar2")
    assert repr(planar2) == "RobotModel('planar2', nq=2, nv=2, tool='tool', tau_max=[2. 1.])"
    lines = planar2.summary().splitlines()
    assert lines[0].startswith("robot      planar2  (") and lines[0].endswith("planar2.urdf)")
    assert lines[1:] == ["dof        nq = 2, nv = 2", "tool frame tool",
                         "  joint1                   tau in [   -2.000,     2.000] N m",
                         "  joint2                   tau in [   -1.000,     1.000] N m",
                         "tool at neutral q: [0.6 0.  0. ] m"]
    panda = load_robot("panda")
    assert "locked     panda_finger_joint1=0, panda_finger_joint2=0" in panda.summary()
    # 3 digits for the limits, 4 for the tool's point [m]
    odd = load_robot("planar2", torque_limits=[2.123456, 1.0])
    assert repr(odd).endswith("tau_max=[2.123 1.   ])")
    ur5 = load_robot("ur5")  # tool at 0.81725, 0.19145, -0.005491 m
    assert ur5.summary().splitlines()[-1] == "tool at neutral q: [ 0.8173  0.1915 -0.0055] m"


def test_tool_kinematics_rotation_and_the_single_pass_helpers():
    """The planar2 tool at q is rotated by q1 + q2 about z; J2, y and the tangent
    helpers agree with the one-pass functions."""
    planar2 = load_robot("planar2")
    q, v = np.array([0.4, -1.1]), np.array([0.3, 0.2])
    kin = planar2.tool_kinematics(q, v, OperationalSpace.PLANAR)
    c, s = math.cos(-0.7), math.sin(-0.7)
    assert_close(kin.rotation, [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], rtol=0, atol=1e-15,
                 what="R")
    assert_close(planar2.tool_jacobian(q, OperationalSpace.PLANAR), kin.jacobian, rtol=0,
                 atol=1e-15, what="J2")
    assert_close(planar2.tool_drift(q, v, OperationalSpace.PLANAR), kin.drift, rtol=0,
                 atol=1e-15, what="drift")
    placement, J2 = planar2.tool_placement_and_jacobian(q, OperationalSpace.PLANAR)
    assert_close(placement.translation[:2], kin.y, rtol=0, atol=1e-15, what="y")
    assert_close(planar2.integrate(q, v), q + v, rtol=0, atol=1e-15, what="integrate")
    assert_close(planar2.difference(q, q + v), v, rtol=0, atol=1e-15, what="difference")
    ur5 = load_robot("ur5")
    q6 = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])
    gravity = ur5.gravity(q6)
    expected = pin.rnea(ur5.model, ur5.model.createData(), q6, np.zeros(6), np.zeros(6))
    assert_close(gravity, expected, rtol=1e-12, atol=1e-12, what="g")
    assert np.abs(gravity).max() > 10.0  # measured 30 N m: gravity is in the test
