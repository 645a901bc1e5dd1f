"""Run settings: the plant's description (validation, link errors), experiment-file keys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from pathtrack import ConfigError
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.dynamics import PathDynamics
from pathtrack.exceptions import ModelError
from pathtrack.experiment import experiment_from_dict, load_experiment
from pathtrack.paths import PolarCircle
from pathtrack.robot import with_link_errors
from pathtrack.runs import (
    DEMO_CASES,
    PAPER_CASES,
    LinkErrors,
    PlantSettings,
    format_gain,
    make_plant,
    paper_runs,
    specs_from_tables,
)
from pathtrack.sim import (
    DEFAULT_SUBSTEPS,
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    JointFriction,
    default_friction,
)
from tests._experiments import PAPER_TOML


@pytest.fixture(scope="module")
def dynamics(planar2):
    return PathDynamics(planar2, PolarCircle(center=[0.4, 0.0], radius=0.1))


def _masses(robot):
    return np.array([inertia.mass for inertia in robot.model.inertias][1:])


# ------------------------------------------------------------------ PlantSettings
def test_plant_settings_defaults_and_conversions():
    settings = PlantSettings(mass_scale=2, payload=1, payload_offset=[0, 0, 1],
                             substeps=np.int64(3))
    assert settings.mass_scale == 2.0 and isinstance(settings.mass_scale, float)
    assert settings.payload_offset == (0.0, 0.0, 1.0)
    assert settings.substeps == 3 and type(settings.substeps) is int
    default = PlantSettings()
    assert default.payload_offset == (0.0, 0.0, 0.0) and default.link_errors is None
    assert default.substeps is None  # automatic


def test_automatic_substeps_follow_the_friction_where_the_run_goes(dynamics, planar2):
    """Substeps None: 4, or the count that keeps RK4 stable at the configurations given
    (an explicit count is kept, and simulate warns if it is unstable)."""
    stiff = Disturbances(friction=JointFriction([0.2, 0.1], [0.4, 0.2], 1e-3))
    stretched, folded = np.zeros(2), np.array([0.0, 1.0])  # 12 and 6 substeps
    auto = make_plant(PlantSettings(disturbances=stiff), dynamics,
                      configurations=[folded, stretched], dt=1e-3)
    assert auto.substeps == auto.stable_substeps([stretched], 1e-3) > DEFAULT_SUBSTEPS
    folded_only = make_plant(PlantSettings(disturbances=stiff), dynamics,
                             configurations=[folded], dt=1e-3)
    assert DEFAULT_SUBSTEPS < folded_only.substeps < auto.substeps
    assert make_plant(PlantSettings(disturbances=stiff), dynamics).substeps == DEFAULT_SUBSTEPS
    explicit = make_plant(PlantSettings(disturbances=stiff, substeps=4), dynamics,
                          configurations=[stretched], dt=1e-3)
    assert explicit.substeps == 4
    paper = make_plant(PlantSettings(disturbances=Disturbances(friction=PAPER_FRICTION_PLANAR2)),
                       dynamics, configurations=[stretched, folded], dt=1e-3)
    assert paper.substeps == DEFAULT_SUBSTEPS


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"mass_scale": 0.0}, "mass_scale must be a finite number > 0"),
    ({"mass_scale": -1.2}, "mass_scale must be a finite number > 0"),
    ({"mass_scale": math.nan}, "mass_scale"),
    ({"mass_scale": True}, "mass_scale"),
    ({"mass_scale": "1.2"}, "mass_scale"),
    ({"payload": -0.1}, "payload must be a finite mass >= 0 kg"),
    ({"payload": math.inf}, "payload must be"),
    ({"payload_offset": (0.0, 0.0)}, "payload_offset must be 3 finite numbers"),
    ({"payload_offset": (0.0, 0.0, math.nan)}, "payload_offset"),
    ({"payload_offset": 0.1}, "payload_offset"),
    ({"substeps": 0}, "substeps must be an integer >= 1"),
    ({"substeps": 2.5}, "substeps"),
    ({"substeps": True}, "substeps"),
    ({"link_errors": 3}, "link_errors must be a LinkErrors or None"),
    ({"disturbances": None}, "disturbances must be a Disturbances"),
])
def test_plant_settings_reject_bad_values(kwargs, match):
    with pytest.raises(ModelError, match=match):
        PlantSettings(**kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"seed": -1}, "seed must be an integer >= 0"),
    ({"seed": 1.5}, "seed"),
    ({"seed": True}, "seed"),
    ({"seed": 0, "mass": 1.0}, r"mass must be a number in \[0, 1\)"),
    ({"seed": 0, "mass": -0.1}, "mass"),
    ({"seed": 0, "com": math.inf}, "com must be a finite number >= 0"),
    ({"seed": 0, "inertia": 1.5}, "inertia"),
    ({"seed": 0, "inertia": False}, "inertia"),
])
def test_link_errors_reject_bad_values(kwargs, match):
    with pytest.raises(ModelError, match=match):
        LinkErrors(**kwargs)


# ---------------------------------------------------------------------- make_plant
def test_link_errors_are_reproducible_and_within_their_bounds(dynamics, planar2):
    nominal = _masses(planar2)
    first = make_plant(PlantSettings(link_errors=LinkErrors(seed=7)), dynamics).robot
    again = make_plant(PlantSettings(link_errors=LinkErrors(seed=7)), dynamics).robot
    other = make_plant(PlantSettings(link_errors=LinkErrors(seed=8)), dynamics).robot
    assert_array_equal(_masses(first), _masses(again))
    for j in range(1, planar2.model.njoints):
        assert_array_equal(first.model.inertias[j].lever, again.model.inertias[j].lever)
        assert_array_equal(first.model.inertias[j].inertia, again.model.inertias[j].inertia)
    assert not np.allclose(_masses(first), _masses(other))
    assert not np.allclose(_masses(first), nominal)
    # the controller's model is not touched
    assert_array_equal(_masses(dynamics.robot), nominal)
    for seed in range(20):
        plant = make_plant(PlantSettings(link_errors=LinkErrors(seed=seed, mass=0.1)), dynamics)
        ratio = _masses(plant.robot) / nominal
        assert np.all(ratio >= 0.9 - 1e-12) and np.all(ratio <= 1.1 + 1e-12)
        for j in range(1, planar2.model.njoints):
            moments = np.linalg.eigvalsh(plant.robot.model.inertias[j].inertia)
            assert np.all(moments >= 0)
            assert np.all(moments <= moments.sum() - moments + 1e-12)  # triangle inequality


def test_zero_link_error_bounds_leave_the_model(dynamics, planar2):
    settings = PlantSettings(link_errors=LinkErrors(seed=3, mass=0.0, com=0.0, inertia=0.0))
    plant = make_plant(settings, dynamics).robot
    assert_allclose(_masses(plant), _masses(planar2), rtol=1e-15)
    q, v = np.array([0.3, 1.1]), np.array([0.5, -0.2])
    assert_allclose(plant.mass_matrix(q), planar2.mass_matrix(q), rtol=1e-12)
    assert_allclose(plant.bias(q, v), planar2.bias(q, v), rtol=1e-12, atol=1e-15)


def test_make_plant_applies_link_errors_then_mass_scale_then_payload(dynamics, planar2):
    settings = PlantSettings(link_errors=LinkErrors(seed=5, mass=0.2), mass_scale=1.5,
                             payload=0.25, payload_offset=(0.01, 0.0, 0.0))
    plant = make_plant(settings, dynamics).robot
    expected = _masses(with_link_errors(planar2, np.random.default_rng(5), mass=0.2)) * 1.5
    tool_body = planar2.model.frames[planar2.tool_frame_id].parentJoint
    expected[tool_body - 1] += 0.25  # the payload is not scaled
    assert_allclose(_masses(plant), expected, rtol=1e-12)
    # the offset moves the payload, and with it the inertia the tool's body has
    centred = make_plant(PlantSettings(payload=0.25), dynamics).robot
    shifted = make_plant(PlantSettings(payload=0.25, payload_offset=(0.05, 0.0, 0.0)),
                         dynamics).robot
    q = np.array([0.3, 1.1])
    assert not np.allclose(centred.mass_matrix(q), shifted.mass_matrix(q))


# ------------------------------------------------------------------- paper_runs
def test_paper_runs_keep_the_papers_cases_and_add_model_error_on_request():
    assert [s.case for s in paper_runs()][::4] == list(PAPER_CASES)
    specs = paper_runs(cases=DEMO_CASES)
    assert [s.case for s in specs][::4] == ["friction", "initial_error", "nominal", "model_error"]
    model_error = [s for s in specs if s.case == "model_error"]
    assert len(model_error) == 4
    assert {(s.controller.value, float(s.gains.kp)) for s in model_error} == {
        ("proposed", 1e4), ("conventional", 1e4), ("proposed", 4e4), ("conventional", 4e4)}
    plant = model_error[0].plant
    assert plant.disturbances.friction is PAPER_FRICTION_PLANAR2
    assert plant.mass_scale == 1.2 and plant.payload == 0.1
    with pytest.raises(ValueError, match=r"unknown paper cases \['payload'\]; cases: "):
        paper_runs(cases=["payload"])


def test_run_spec_passes_the_correction_to_the_proposed_controller(dynamics):
    from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
    from pathtrack.runs import RunSpec, make_controller

    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=100)).plan([-0.5, 1.2])
    assert RunSpec(case="x").correction == CorrectionSettings()
    off = CorrectionSettings(enabled=False)
    controller = make_controller(RunSpec(case="x", correction=off), dynamics, plan)
    assert controller.correction is off


def test_format_gain_is_compact():
    assert format_gain(1e4) == "10000"
    assert format_gain([1e4, 2e4]) == "[10000,20000]"
    assert format_gain(np.diag([1e4, 2e4])) == "[[10000,0],[0,20000]]"
    assert format_gain(np.diag([1e4, 2e4]), file_safe=True) == "10000_0_0_20000"


# ----------------------------------------------------------- experiment-file keys
def _specs(plant=None, controller=None, nv=2, robot=None, **tables):
    tables = {"plant": plant or {}, "controller": controller or {}, **tables}
    return specs_from_tables(tables, nv, robot=robot)


def test_plant_keys_parse(planar2):
    (spec,) = _specs({"payload": 0.2, "payload_offset": [0.0, 0.01, 0], "mass_scale": 1.1,
                      "link_errors_seed": 4, "link_errors_mass": 0.1, "link_errors_com": 0.2,
                      "substeps": 2, "torque_noise_std": [0.01, 0.02]}, robot=planar2)
    plant = spec.plant
    assert plant.payload == 0.2 and plant.payload_offset == (0.0, 0.01, 0.0)
    assert plant.mass_scale == 1.1 and plant.substeps == 2
    (default,) = _specs({}, robot=planar2)
    assert default.plant.substeps is None  # absent: automatic
    assert plant.link_errors == LinkErrors(seed=4, mass=0.1, com=0.2, inertia=0.3)
    assert_array_equal(plant.disturbances.noise.std, [0.01, 0.02])
    assert plant.disturbances.friction is None


def test_friction_keys(planar2, ur5):
    def friction(plant, robot=planar2):
        return _specs(plant, nv=robot.nv, robot=robot)[0].plant.disturbances.friction

    assert friction({"paper_friction": True}) is PAPER_FRICTION_PLANAR2
    paper = friction({"friction": "default"})
    assert_array_equal(paper.coulomb, PAPER_FRICTION_PLANAR2.coulomb)
    assert_array_equal(paper.viscous, PAPER_FRICTION_PLANAR2.viscous)
    given = friction({"friction_coulomb": [0.1, 0.2], "friction_scale": 2.0})
    assert_array_equal(given.coulomb, [0.2, 0.4])
    assert_array_equal(given.viscous, [0.0, 0.0])
    # a scale alone scales the robot's default friction
    half = friction({"friction_scale": 0.5}, ur5)
    assert_allclose(half.coulomb, 0.5 * default_friction(ur5).coulomb)
    assert_allclose(half.viscous, 0.5 * default_friction(ur5).viscous)
    assert_array_equal(friction({"paper_friction": True, "friction_scale": 0.5}).coulomb,
                       [0.1, 0.05])


def test_correction_keys():
    assert _specs()[0].correction == CorrectionSettings()
    assert _specs(controller={"correction": False})[0].correction.enabled is False
    table = {"prior": 0.3, "update_every": 10, "friction": False, "forgetting": 1}
    correction = _specs(controller={"correction": table})[0].correction
    assert correction == CorrectionSettings(prior=0.3, update_every=10, friction=False)
    assert isinstance(correction.forgetting, float)


def test_matrix_gains_parse():
    (spec,) = _specs(controller={"kp": [[1e4, 0], [0, 2e4]], "kv": [200, 300], "ks": 10})
    assert_array_equal(spec.gains.kp, [[1e4, 0], [0, 2e4]])
    assert_array_equal(spec.gains.kv, [200.0, 300.0])
    assert spec.gains.ks == 10.0 and spec.gains.ki == 1e5


@pytest.mark.parametrize(("tables", "match"), [
    ({"plant": {"mass_scale": "heavy"}},
     r"plant\.mass_scale: expected a mass factor \(1: the model's\), a finite nu"),
    ({"plant": {"mass_scale": 0}},
     r"plant\.mass_scale: expected a mass factor \(1: the model's\), a finite nu"),
    ({"plant": {"payload": -1}},
     r"plant\.payload: expected a mass \[kg\], a finite number >= 0"),
    ({"plant": {"payload": [1.0]}},
     r"plant\.payload: expected a mass \[kg\], a finite number >= 0"),
    ({"plant": {"payload_offset": [0, 0]}},
     r"plant\.payload_offset: expected a list of 3 finite numbers \[m\]"),
    ({"plant": {"payload_offset": "tool"}},
     r"plant\.payload_offset: expected a list of 3 finite numbers \[m\]"),
    ({"plant": {"link_errors_seed": "a"}},
     r"plant\.link_errors_seed: expected an integer >= 0"),
    ({"plant": {"link_errors_seed": 1.0}},
     r"plant\.link_errors_seed: expected an integer >= 0"),
    ({"plant": {"link_errors_seed": -2}},
     r"plant\.link_errors_seed: expected an integer >= 0"),
    ({"plant": {"link_errors_seed": 1, "link_errors_mass": 1.5}},
     r"plant\.link_errors_mass: expected a finite number in \[0, 1\)"),
    ({"plant": {"link_errors_seed": 1, "link_errors_com": "x"}},
     r"plant\.link_errors_com: expected a finite number >= 0"),
    ({"plant": {"link_errors_inertia": 0.1}},
     r"plant\.link_errors_inertia needs plant\.link_errors_seed \(an integer >= "),
    ({"plant": {"friction": "paper"}},
     r"plant\.friction: expected \"default\" \(the robot's default friction\)"),
    ({"plant": {"friction": True}},
     r"plant\.friction: expected a string"),
    ({"plant": {"friction_scale": "x"}},
     r"plant\.friction_scale: expected a finite number >= 0"),
    ({"plant": {"friction_scale": -1.0}},
     r"plant\.friction_scale: expected a finite number >= 0"),
    ({"plant": {"friction": "default", "friction_coulomb": [1, 1]}},
     r"plant: give one friction"),
    ({"plant": {"paper_friction": 1}},
     r"plant\.paper_friction: expected true or false"),
    ({"plant": {"friction_coulomb": [0.1]}},
     r"plant\.friction_coulomb: expected a list of 2 finite numbers >= 0 \[N m\]"),
    ({"plant": {"friction_coulomb": [0.1, -0.1]}},
     r"plant\.friction_coulomb: expected a list of 2 finite numbers >= 0 \[N m\]"),
    ({"plant": {"torque_noise_std": 0.1}},
     r"plant\.torque_noise_std: expected a list of 2 finite numbers >= 0 \[N m\]"),
    ({"plant": {"substeps": 2.5}},
     r"plant\.substeps: expected an integer >= 1"),
    ({"plant": {"substeps": True}},
     r"plant\.substeps: expected an integer >= 1"),
    ({"plant": {"paylod": 1.0}},
     r"plant: unknown keys \['paylod'\]; accepted: \['friction', 'friction_coulo"),
    ({"controller": {"correction": "yes"}},
     r"controller\.correction: expected true, false or a \[controller\.correctio"),
    ({"controller": {"correction": {"prior": "big"}}},
     r"controller\.correction\.prior: expected a finite number"),
    ({"controller": {"correction": {"update_every": 2.0}}},
     r"controller\.correction\.update_every: expected an integer"),
    ({"controller": {"correction": {"enabled": 1}}},
     r"controller\.correction\.enabled: expected true or false"),
    ({"controller": {"correction": {"priors": 0.1}}},
     r"controller\.correction: unknown keys \['priors'\]; accepted: \['boundary_e"),
    ({"controller": {"correction": {"forgetting": 2.0}}},
     r"controller\.correction: CorrectionSettings\.forgetting must be in \(0, 1\]"),
    ({"controller": {"kp": "high"}},
     r"controller\.kp: expected a number >= 0, a list of numbers >= 0 \(the dia"),
    ({"controller": {"kv": [[1, 2], [3]]}},
     r"controller\.kv: expected a number >= 0, a list of numbers >= 0 \(the dia"),
    ({"controller": {"ks": [1.0]}},
     r"controller\.ks: expected a finite number >= 0"),
    ({"controller": {"kind": 3}},
     r"controller\.kind: expected one of \['proposed', 'conventional', 'time_sc"),
    ({"controller": {"compare": "conventional"}},
     r"controller\.compare: expected a list of \['proposed', 'conventional', 't"),
    ({"controller": {"kind": "pid"}},
     r"controller\.kind: expected one of \['proposed', 'conventional', 'time_sc"),
    ({"initial": {"x_offset": 0.015}},
     r"initial\.x_offset: expected a list of finite numbers"),
    ({"initial": {"sd": "0"}},
     r"initial\.sd: expected a path velocity, a finite number >= 0"),
    ({"run": {"dt": 0.0}},
     r"run\.dt: expected a control period \[s\], a finite number in \(0, 0\.1\]"),
    ({"run": {"seed": 0.5}},
     r"run\.seed: expected an integer >= 0"),
    ({"run": {"t_max": "long"}},
     r"run\.t_max: expected a time limit \[s\], a finite number > 0"),
    ({"run": {"case": 1}},
     r"run\.case: expected a string"),
    ({"plant": [1, 2]},
     r"plant: expected a table \(\[plant\]\)"),
])
def test_wrong_values_are_config_errors_naming_the_key(planar2, tables, match):
    with pytest.raises(ConfigError, match=match):
        specs_from_tables(tables, 2, robot=planar2)


def test_default_friction_needs_a_robot_with_an_entry(planar2):
    with pytest.raises(ConfigError, match="default friction needs the robot"):
        specs_from_tables({"plant": {"friction": "default"}}, 2)
    with pytest.raises(ConfigError, match=r"plant.paper_friction: planar2's friction"):
        specs_from_tables({"plant": {"paper_friction": True}}, 6)
    unlocked = planar2.copy()
    object.__setattr__(unlocked, "name", "my_arm")
    with pytest.raises(ConfigError, match=r"no default friction for robot 'my_arm'"):
        specs_from_tables({"plant": {"friction": "default"}}, 2, robot=unlocked)


TOML = PAPER_TOML + """[controller]
kind = "proposed"
compare = ["conventional"]
kp = [[1e4]]
[controller.correction]
prior = 0.25
[plant]
friction = "default"
friction_scale = 2.0
payload = 0.1
payload_offset = [0.0, 0.0, 0.02]
link_errors_seed = 11
link_errors_inertia = 0.1
"""


def test_toml_file_with_the_new_keys(tmp_path, planar2):
    path = tmp_path / "exp.toml"
    path.write_text(TOML)
    experiment = load_experiment(path)
    specs = specs_from_tables(experiment.tables, experiment.robot.nv, robot=experiment.robot)
    assert [s.controller.value for s in specs] == ["proposed", "conventional"]
    spec = specs[0]
    assert spec.correction.prior == 0.25
    assert_array_equal(spec.gains.kp, [[1e4]])
    assert_array_equal(spec.plant.disturbances.friction.coulomb, [0.4, 0.2])
    assert spec.plant.payload_offset == (0.0, 0.0, 0.02)
    assert spec.plant.link_errors == LinkErrors(seed=11, inertia=0.1)


def test_shipped_experiments_keep_their_plants():
    for name in ("ur5", "planar3"):
        experiment = load_experiment(name)
        plant = specs_from_tables(experiment.tables, experiment.robot.nv,
                                  robot=experiment.robot)[0].plant
        assert plant.mass_scale == 1.2 and plant.payload == 0.0 and plant.link_errors is None
    ur5 = load_experiment("ur5")
    friction = specs_from_tables(ur5.tables, 6)[0].plant.disturbances.friction
    assert_array_equal(friction.coulomb, [1.0, 1.0, 0.5, 0.1, 0.1, 0.1])
    assert_array_equal(friction.viscous, [2.0, 2.0, 1.0, 0.2, 0.2, 0.2])
    payload = load_experiment("ur5_payload")
    assert payload.robot.name == "ur5"
    assert_array_equal(payload.robot.tau_max, ur5.robot.tau_max)
    assert payload.tables["path"] == ur5.tables["path"]
    plant = specs_from_tables(payload.tables, 6, robot=payload.robot)[0].plant
    assert plant.payload == 2.0 and plant.mass_scale == 1.0
    assert_array_equal(plant.disturbances.friction.coulomb, friction.coulomb)
    assert_array_equal(plant.disturbances.friction.viscous, friction.viscous)


def test_experiment_from_dict_accepts_the_tables():
    # the experiment layer passes [controller] and [plant] through untouched
    tables = {"robot": {"name": "planar2"},
              "path": {"type": "polar", "center": [0.4, 0.0], "radius": 0.1},
              "plant": {"link_errors_seed": 1}, "controller": {"correction": False}}
    experiment = experiment_from_dict(tables)
    (spec,) = specs_from_tables(experiment.tables, 2)
    assert spec.plant.link_errors == LinkErrors(seed=1) and not spec.correction.enabled
    assert isinstance(spec.plant.disturbances, Disturbances)
