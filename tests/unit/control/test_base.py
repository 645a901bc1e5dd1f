"""The controller contract: PlantState, ControlStatus, ControlOutput, Controller."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.exceptions import ShapeError


def test_plant_state_copies_and_freezes_its_arrays():
    q, v = np.array([0.1, 0.2]), [0.3, 0.4]
    state = PlantState(1, q, v)
    q[0] = 9.0
    assert state.q[0] == 0.1
    assert isinstance(state.t, float) and state.v.dtype == float
    with pytest.raises(ValueError, match="read-only"):
        state.q[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.t = 2.0  # type: ignore[misc]
    assert "PlantState(t=1" in repr(state)


def test_plant_state_rejects_non_vectors():
    with pytest.raises(ShapeError, match=r"configuration q must be a vector, got shape \(2, 2\)"):
        PlantState(0.0, np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(ShapeError, match="joint velocity v"):
        PlantState(0.0, np.zeros(2), 1.0)


def test_status_codes_are_stable():
    assert {member.name: int(member) for member in ControlStatus} == {
        "OK": 0, "SATURATED": 1, "PROJECTED": 2, "FALLBACK": 3, "FINISHED": 4
    }


@given(code=st.sampled_from(list(ControlStatus)), progress=st.floats(allow_nan=True))
def test_control_output_normalises_its_fields(code, progress):
    tau = np.array([1.0, -2.0])
    diagnostics = {"qp_time": np.float32(1e-5), "iterations": 3}
    out = ControlOutput(tau, int(code), progress=progress, diagnostics=diagnostics)
    tau[0] = 5.0
    diagnostics["late"] = 1.0
    assert out.tau.tolist() == [1.0, -2.0]
    assert not out.tau.flags.writeable
    assert out.status is code
    assert (math.isnan(out.progress) and math.isnan(progress)) or out.progress == progress
    assert out.diagnostics == {"qp_time": pytest.approx(1e-5), "iterations": 3.0}
    assert all(type(value) is float for value in out.diagnostics.values())


def test_control_output_defaults_and_errors():
    out = ControlOutput([0.0, 0.0])
    assert out.status is ControlStatus.OK
    assert math.isnan(out.progress)
    assert out.diagnostics == {}
    with pytest.raises(ValueError, match="not a ControlStatus.*FINISHED"):
        ControlOutput([0.0], status=7)
    with pytest.raises(ShapeError, match="torque tau must be a vector"):
        ControlOutput(np.zeros((1, 2)))
    nan = ControlOutput([math.nan, 0.0])  # accepted here; simulate raises on it
    assert math.isnan(nan.tau[0])


def test_controller_needs_compute_and_reset_is_optional():
    with pytest.raises(TypeError, match="abstract"):
        Controller()  # type: ignore[abstract]

    class Hold(Controller):
        def compute(self, state):
            return ControlOutput(np.zeros_like(state.v), ControlStatus.SATURATED)

    controller = Hold()
    state = PlantState(0.5, [0.0, 1.0], [0.0, 0.0])
    assert controller.reset(state) is None
    out = controller.compute(state)
    assert out.status is ControlStatus.SATURATED and out.tau.shape == (2,)
