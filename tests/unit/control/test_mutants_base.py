"""The controller contract's fast paths: what they wrap must come out as the slow path's."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.control.base import ControlOutput, ControlStatus, PlantState


def test_a_trusted_state_freezes_the_callers_arrays_and_keeps_the_time():
    q, v = np.array([0.1, 0.2]), np.array([0.3, 0.4])
    state = PlantState._trusted(0.25, q, v)
    assert state.t == 0.25 and state.q is q and state.v is v
    assert not q.flags.writeable and not v.flags.writeable


def test_a_trusted_output_freezes_the_torque():
    tau = np.array([1.0, 2.0])
    out = ControlOutput._trusted(tau, ControlStatus.SATURATED, 0.5, {"s": 1.0})
    assert out.tau is tau and not tau.flags.writeable
    assert out.status is ControlStatus.SATURATED and out.progress == 0.5


def test_plant_state_repr_rounds_to_four_digits():
    state = PlantState(0.5, [0.123456, -1.0], [2.0, 0.654321])
    assert repr(state) == "PlantState(t=0.5, q=[ 0.1235 -1.    ], v=[2.     0.6543])"


def test_an_integer_torque_becomes_a_float_vector():
    out = ControlOutput(np.array([1, -2]), ControlStatus.OK, 0.5)
    assert out.tau.dtype == np.float64 and out.tau.tolist() == [1.0, -2.0]


@pytest.mark.parametrize("status", [ControlStatus.OK, 1])
def test_an_integer_progress_becomes_a_float(status):
    out = ControlOutput(np.zeros(2), status, 1, {"n": 3})
    assert type(out.progress) is float and out.progress == 1.0
    assert out.status is ControlStatus(status)
    assert out.diagnostics == {"n": 3.0} and type(out.diagnostics["n"]) is float


def test_the_diagnostics_are_a_copy_on_the_fast_path_too():
    diagnostics = {"s": 1.0}
    out = ControlOutput(np.zeros(2), ControlStatus.OK, 0.5, diagnostics)
    diagnostics["late"] = 2.0
    assert out.diagnostics == {"s": 1.0}


def test_plant_state_holds_floats_and_names_a_bad_velocity():
    from pathtrack.exceptions import ShapeError

    state = PlantState(0, [1, 2], [0, 1])
    assert state.q.dtype == np.float64 and state.v.dtype == np.float64
    with pytest.raises(ShapeError, match=r"^joint velocity v must be a vector, got shape \(\)"):
        PlantState(0.0, np.zeros(2), 1.0)
