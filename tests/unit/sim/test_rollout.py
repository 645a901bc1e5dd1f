"""simulate and Rollout: stopping, divergence, noise, replay, NPZ round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.exceptions import PathtrackError, ShapeError, SimulationDiverged
from pathtrack.robot import load_robot
from pathtrack.sim import (
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    Plant,
    Rollout,
    TorqueNoise,
    simulate,
)

_ROBOTS: dict[str, object] = {}


def _robot(name="planar2"):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


class ConstantTorque(Controller):
    """Constant torque; FINISHED from ``finish_at`` on; progress t / finish_at."""

    def __init__(self, tau, finish_at=math.inf):
        self.tau = np.asarray(tau, dtype=float)
        self.finish_at = finish_at
        self.reset_states = []
        self.times = []

    def reset(self, state):
        self.reset_states.append(state)
        self.times = []

    def compute(self, state):
        self.times.append(state.t)
        done = state.t >= self.finish_at - 1e-12
        return ControlOutput(
            self.tau,
            ControlStatus.FINISHED if done else ControlStatus.OK,
            progress=min(1.0, state.t / self.finish_at),
            diagnostics={"t_seen": state.t},
        )


class PD(Controller):
    """PD to a point; reports the error norm on even calls only (diagnostic gaps)."""

    def __init__(self, goal, kp=20.0, kd=3.0):
        self.goal, self.kp, self.kd = np.asarray(goal, dtype=float), kp, kd
        self.calls = 0

    def reset(self, state):
        self.calls = 0

    def compute(self, state):
        self.calls += 1
        error = self.goal - state.q
        tau = self.kp * error - self.kd * state.v
        diagnostics = {"error": float(np.linalg.norm(error))} if self.calls % 2 else {}
        return ControlOutput(tau, ControlStatus.SATURATED if np.any(np.abs(tau) > 1) else
                             ControlStatus.OK, diagnostics=diagnostics)


class NaNAt(Controller):
    def __init__(self, t_bad, joint):
        self.t_bad, self.joint = t_bad, joint

    def compute(self, state):
        tau = np.zeros(2)
        if state.t >= self.t_bad - 1e-12:
            tau[self.joint] = np.nan
        return ControlOutput(tau)


def _start(q=(0.3, 1.0), v=(0.0, 0.0), t=0.0):
    return PlantState(t, np.array(q, dtype=float), np.array(v, dtype=float))


# ------------------------------------------------------------------- stopping
def test_stops_at_finished():
    controller = ConstantTorque([0.1, 0.0], finish_at=0.05)
    run = simulate(Plant(_robot()), controller, _start(), dt=1e-3, t_max=1.0)
    assert run.finished
    assert len(run) == 51
    assert run.t[-1] == pytest.approx(0.05, abs=1e-12)
    assert run.statuses[-1] is ControlStatus.FINISHED
    assert np.all(run.status[:-1] == ControlStatus.OK)
    assert run.progress[-1] == pytest.approx(1.0)
    assert len(controller.times) == 51  # no call after FINISHED


def test_stops_at_t_max():
    run = simulate(Plant(_robot()), ConstantTorque([0.1, 0.0]), _start(t=0.5), dt=2e-3,
                   t_max=0.6)
    assert not run.finished
    assert len(run) == 51
    assert_allclose(run.t, 0.5 + 2e-3 * np.arange(51), rtol=0, atol=1e-14)
    # t_max between samples: the last sample is the last one not beyond it.
    run = simulate(Plant(_robot()), ConstantTorque([0.1, 0.0]), _start(), dt=1e-3, t_max=0.0105)
    assert run.t[-1] == pytest.approx(0.010)


def test_samples_pair_states_with_the_controller_answers():
    controller = ConstantTorque([0.3, -0.2])
    run = simulate(Plant(_robot()), controller, _start(), t_max=0.02)
    assert_allclose(run.diagnostics["t_seen"], run.t, rtol=0, atol=0)
    assert_allclose(controller.times, run.t, rtol=0, atol=0)
    assert len(controller.reset_states) == 1
    assert_array_equal(controller.reset_states[0].q, [0.3, 1.0])
    assert_array_equal(run.tau_cmd, np.tile([0.3, -0.2], (len(run), 1)))
    assert run.metadata["robot"] == "planar2"
    assert run.metadata["controller"] == "ConstantTorque"
    assert json.loads(run.metadata["joint_names"]) == ["joint1", "joint2"]


def test_replaying_the_recorded_torques_reproduces_the_states():
    """The recorded tau is what was held over each period: noise, saturation and friction."""
    plant = Plant(_robot(), Disturbances(friction=PAPER_FRICTION_PLANAR2,
                                         noise=TorqueNoise([0.3, 0.1])))
    run = simulate(plant, PD([1.0, -0.5]), _start(), t_max=0.3, rng=np.random.default_rng(5))
    assert run.saturated.any() and not run.saturated.all()
    q, v = run.q[0], run.v[0]
    for k in range(len(run) - 1):
        q, v = plant.advance(q, v, run.tau[k], 1e-3)
        assert_array_equal(q, run.q[k + 1])
        assert_array_equal(v, run.v[k + 1])


def test_diagnostics_missing_in_a_sample_are_nan():
    run = simulate(Plant(_robot()), PD([1.0, -0.5]), _start(), t_max=0.01)
    error = run.diagnostics["error"]
    assert np.all(np.isfinite(error[0::2])) and np.all(np.isnan(error[1::2]))


def test_pd_controller_reaches_its_goal():
    run = simulate(Plant(_robot()), PD([1.0, -0.5]), _start(), t_max=3.0)
    assert_allclose(run.q[-1], [1.0, -0.5], atol=1e-3)
    assert run.status[0] == ControlStatus.SATURATED
    assert run.status[-1] == ControlStatus.OK
    assert np.all(np.abs(run.tau) <= _robot().tau_max)


def test_progress_callback_reaches_one():
    fractions = []
    simulate(Plant(_robot()), ConstantTorque([0.0, 0.0]), _start(), t_max=0.5,
             progress=fractions.append)
    assert 50 <= len(fractions) <= 110
    assert fractions[-1] == 1.0
    assert np.all(np.diff(fractions) >= 0) and fractions[0] >= 0


def test_progress_follows_the_controllers_lambda_when_it_runs_ahead_of_time():
    """A run that finishes at 0.1 s of t_max = 1 s reports 0 .. 1 along the way."""
    fractions = []
    run = simulate(Plant(_robot()), ConstantTorque([0.0, 0.0], finish_at=0.1), _start(),
                   t_max=1.0, progress=fractions.append)
    assert run.finished
    assert np.all(np.diff(fractions) >= 0) and fractions[-1] == 1.0
    before_end = fractions[:-1]
    assert max(before_end) > 0.85 and len([f for f in before_end if f > 0.5]) >= 4


def test_states_given_to_the_controller_are_read_only():
    class Mutator(Controller):
        def compute(self, state):
            state.q[0] = 1.0
            return ControlOutput(np.zeros(2))

    with pytest.raises(ValueError, match="read-only"):
        simulate(Plant(_robot()), Mutator(), _start(), t_max=0.01)


# ------------------------------------------------------------------ divergence
def test_nan_torque_raises_with_time_joint_and_partial_rollout():
    with pytest.raises(SimulationDiverged, match=r"t = 0\.02 s: joint 'joint2'") as info:
        simulate(Plant(_robot()), NaNAt(0.02, joint=1), _start(), t_max=1.0)
    error = info.value
    assert "NaNAt" in str(error) and "non-finite torque" in str(error)
    assert error.t == pytest.approx(0.02)
    assert error.joint == "joint2"
    assert isinstance(error.rollout, Rollout)
    assert len(error.rollout) == 20
    assert np.all(np.isfinite(error.rollout.q))


def test_non_finite_state_raises_simulation_diverged():
    huge = _robot().with_limits(scale=1e300)
    with pytest.raises(SimulationDiverged, match=r"diverged between t = 0 s and 0\.001 s"
                       r": joint 'joint\d'") as info:
        simulate(Plant(huge), ConstantTorque([1e300, -1e300]), _start(), t_max=1.0)
    assert info.value.joint in ("joint1", "joint2")
    assert len(info.value.rollout) == 1


def test_bad_inputs_raise_clear_errors():
    plant = Plant(_robot())
    with pytest.raises(ShapeError, match=r"shape \(3,\).*expects \(2,\)"):
        simulate(plant, ConstantTorque([0.0, 0.0, 0.0]), _start(), t_max=0.01)
    with pytest.raises(ShapeError, match="initial state q"):
        simulate(plant, ConstantTorque([0.0, 0.0]), _start(q=(0.0,)), t_max=0.01)
    with pytest.raises(ValueError, match="t_max"):
        simulate(plant, ConstantTorque([0.0, 0.0]), _start(), t_max=0.0005)
    with pytest.raises(ValueError, match="dt"):
        simulate(plant, ConstantTorque([0.0, 0.0]), _start(), dt=0.0, t_max=1.0)

    class ReturnsArray(Controller):
        def compute(self, state):
            return np.zeros(2)

    with pytest.raises(TypeError, match="ControlOutput"):
        simulate(plant, ReturnsArray(), _start(), t_max=0.01)


# ----------------------------------------------------------------------- noise
def _noisy_run(seed, std=(0.05, 0.0), t_max=2.0):
    plant = Plant(_robot(), Disturbances(noise=TorqueNoise(std)))
    return simulate(plant, ConstantTorque([0.0, 0.0]), _start(), t_max=t_max,
                    rng=np.random.default_rng(seed))


def test_noise_is_reproducible_from_the_seed():
    a, b, c = _noisy_run(11, t_max=0.2), _noisy_run(11, t_max=0.2), _noisy_run(12, t_max=0.2)
    for name in ("q", "v", "tau"):
        assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.tau, c.tau)


def test_noise_has_the_given_spread_per_joint():
    run = _noisy_run(3)
    noise = run.tau - run.tau_cmd  # (K, 2); far from the limits, so nothing is clipped
    assert not run.saturated.any()
    assert np.std(noise[:, 0]) == pytest.approx(0.05, rel=0.08)
    assert abs(np.mean(noise[:, 0])) < 0.05 * 4 / math.sqrt(len(run))
    assert_array_equal(noise[:, 1], 0.0)


def test_noise_needs_a_generator():
    plant = Plant(_robot(), Disturbances(noise=TorqueNoise([0.1, 0.1])))
    with pytest.raises(ValueError, match="rng"):
        simulate(plant, ConstantTorque([0.0, 0.0]), _start(), t_max=0.01)


# --------------------------------------------------------------------- storage
def _assert_same(a: Rollout, b: Rollout) -> None:
    for name in ("t", "q", "v", "tau_cmd", "tau", "saturated", "status", "progress"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert_array_equal(x, y, err_msg=name)  # NaN == NaN here
    assert list(a.diagnostics) == list(b.diagnostics)
    for key in a.diagnostics:
        assert_array_equal(a.diagnostics[key], b.diagnostics[key])
    assert a.finished == b.finished
    assert dict(a.metadata) == dict(b.metadata)


def test_npz_round_trip_is_exact(tmp_path):
    run = simulate(Plant(_robot()), PD([1.0, -0.5]), _start(), t_max=0.05,
                   metadata={"case": "round trip", "unicode": "λ = 1 → done"})
    path = tmp_path / "run"  # no suffix: the file is written exactly here
    run.save(path)
    assert path.is_file()
    loaded = Rollout.load(path)
    _assert_same(run, loaded)
    assert loaded.metadata["unicode"] == "λ = 1 → done"
    assert not loaded.q.flags.writeable


@settings(max_examples=10)
@given(
    K=st.integers(0, 6),
    nq=st.integers(1, 4),
    keys=st.lists(st.text(min_size=1, max_size=8), max_size=3, unique=True),
    seed=st.integers(0, 2**16),
    finished=st.booleans(),
)
def test_npz_round_trip_of_arbitrary_rollouts(tmp_path_factory, K, nq, keys, seed, finished):
    rng = np.random.default_rng(seed)
    run = Rollout(
        t=np.arange(K) * 1e-3,
        q=rng.normal(size=(K, nq)),
        v=rng.normal(size=(K, nq)),
        tau_cmd=rng.normal(size=(K, nq)),
        tau=rng.normal(size=(K, nq)),
        saturated=rng.random((K, nq)) < 0.5,
        status=rng.integers(0, 5, K),
        progress=np.where(rng.random(K) < 0.3, np.nan, rng.random(K)),
        diagnostics={key: rng.normal(size=K) for key in keys},
        finished=finished,
        metadata={key: key * 2 for key in keys},
    )
    path = tmp_path_factory.mktemp("npz") / "run.npz"
    run.save(path)
    _assert_same(run, Rollout.load(path))


def test_loading_a_wrong_file_says_so(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a rollout")
    with pytest.raises(PathtrackError, match="not a pathtrack rollout file"):
        Rollout.load(text)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(PathtrackError, match=r"not a pathtrack rollout.*keys: \['a'\]"):
        Rollout.load(other)
    single = tmp_path / "single.npy"
    np.save(single, np.zeros(3))
    with pytest.raises(PathtrackError, match="single NumPy array"):
        Rollout.load(single)
    with pytest.raises(FileNotFoundError):
        Rollout.load(tmp_path / "missing.npz")


def test_rollout_checks_its_shapes():
    good = dict(
        t=np.zeros(3), q=np.zeros((3, 2)), v=np.zeros((3, 2)), tau_cmd=np.zeros((3, 2)),
        tau=np.zeros((3, 2)), saturated=np.zeros((3, 2), bool), status=np.zeros(3, int),
        progress=np.zeros(3),
    )
    Rollout(**good)
    with pytest.raises(ShapeError, match=r"'tau' has shape \(2, 2\), expected \(3, 2\)"):
        Rollout(**{**good, "tau": np.zeros((2, 2))})
    with pytest.raises(ShapeError, match="not ControlStatus codes"):
        Rollout(**{**good, "status": np.array([0, 9, 1])})
    with pytest.raises(ShapeError, match="diagnostic 'x'"):
        Rollout(**good, diagnostics={"x": np.zeros(4)})
