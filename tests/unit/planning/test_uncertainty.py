"""UncertaintySet: validation, vertices, the multilinearity the robust planner relies on,
and the ``[planner.uncertainty]`` table of experiment files."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pathtrack import ConfigError, ModelError, PolarCircle, ShapeError, UncertaintySet
from pathtrack.dynamics import PathDynamics, compute_joint_path
from pathtrack.experiment import load_experiment
from pathtrack.planning import MAX_VERTICES, ModelVariant, PlannerSettings, torque_coefficients
from pathtrack.planning.planner import MinTimePlanner
from pathtrack.robot import with_link_mass_scales, with_scaled_masses
from tests._experiments import PAPER_TOML

# ---------------------------------------------------------------- validation


def test_defaults_are_the_nominal_model_alone():
    box = UncertaintySet()
    assert box.n_vertices == 1
    assert box.vertices() == (ModelVariant(),)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"mass_scale": (1.3, 0.8)}, ModelError, r"mass_scale needs lo <= hi, got \(1.3, 0.8\)"),
        ({"mass_scale": (0.0, 1.3)}, ModelError, r"mass_scale scales must be > 0"),
        ({"mass_scale": (np.nan, 1.3)}, ShapeError, r"mass_scale must be a finite pair"),
        ({"mass_scale": (0.8, 1.0, 1.3)}, ShapeError, r"mass_scale must be a finite pair"),
        ({"payload": (-0.1, 0.3)}, ModelError, r"payload must be >= 0 kg"),
        ({"payload": (0.0, np.inf)}, ShapeError, r"payload must be a finite pair"),
        ({"payload_offset": (0.0, 0.1)}, ShapeError, r"payload_offset must be a finite 3-vector"),
        ({"link_mass_scale": ((0.9, 1.1), (1.2, 1.0))}, ModelError,
         r"link_mass_scale\[1\] needs lo <= hi"),
        ({"link_mass_scale": ((0.9, 1.1, 1.2),)}, ShapeError, r"shape \(n_joints, 2\)"),
        ({"link_mass_scale": ((0.9, 1.1), (-1.0, 1.0))}, ModelError,
         r"link_mass_scale\[1\] scales must be > 0"),
    ],
)
def test_invalid_sets_are_rejected_with_the_field_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        UncertaintySet(**kwargs)


def test_too_many_vertices_is_an_error_that_says_what_to_do():
    links = ((0.9, 1.1),) * 6  # 2 x 2 x 2^6 = 256 > 64
    with pytest.raises(ModelError, match=r"256 vertex models .* more than the 64 .*\(lo == hi\)"):
        UncertaintySet(mass_scale=(0.8, 1.2), payload=(0.0, 0.1), link_mass_scale=links)
    # degenerate intervals count once: 6 links fixed, the box has 4 vertices
    fixed = UncertaintySet(mass_scale=(0.8, 1.2), payload=(0.0, 0.1),
                           link_mass_scale=((1.0, 1.0),) * 6)
    assert fixed.n_vertices == 4
    assert UncertaintySet(link_mass_scale=((0.9, 1.1),) * 6).n_vertices == MAX_VERTICES


def test_vertices_are_the_corners_of_the_box():
    box = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.0, 0.3), payload_offset=(0, 0, 0.05),
                         link_mass_scale=((0.9, 1.1), (1.0, 1.0)))
    vertices = box.vertices()
    assert box.n_vertices == len(vertices) == 8
    corners = {(v.mass_scale, v.payload, v.link_mass_scale) for v in vertices}
    expected = set(itertools.product((0.8, 1.3), (0.0, 0.3), ((0.9, 1.0), (1.1, 1.0))))
    assert corners == expected
    assert all(v.payload_offset == (0.0, 0.0, 0.05) for v in vertices)
    assert vertices[-1].label == "mass x1.3, payload 0.3 kg, links x[1.1, 1]"
    assert vertices[0].label == "mass x0.8, links x[0.9, 1]"


def test_samples_lie_in_the_box(rng):
    box = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.0, 0.3),
                         link_mass_scale=((0.9, 1.1), (0.5, 0.7)))
    for _ in range(50):
        v = box.sample(rng)
        assert 0.8 <= v.mass_scale <= 1.3 and 0.0 <= v.payload <= 0.3
        assert 0.9 <= v.link_mass_scale[0] <= 1.1 and 0.5 <= v.link_mass_scale[1] <= 0.7


def test_link_intervals_must_match_the_robot(planar2):
    box = UncertaintySet(link_mass_scale=((0.9, 1.1),) * 3)
    with pytest.raises(ModelError, match=r"3 intervals but robot 'planar2' has 2 joints"):
        box.check(planar2)
    dynamics = PathDynamics(planar2, PolarCircle(center=[0.4, 0.0], radius=0.1))
    with pytest.raises(ModelError, match="give one"):
        MinTimePlanner(dynamics, PlannerSettings(uncertainty=box))


def test_planner_settings_reject_a_non_set():
    with pytest.raises(TypeError, match="must be an UncertaintySet or None, got dict"):
        PlannerSettings(uncertainty={"mass_scale": (0.8, 1.3)})


def test_variant_validation():
    with pytest.raises(ModelError, match="mass_scale must be positive"):
        ModelVariant(mass_scale=-1.0)
    with pytest.raises(ModelError, match="payload must be finite and >= 0"):
        ModelVariant(payload=-0.1)
    with pytest.raises(ModelError, match="link_mass_scale must be positive"):
        ModelVariant(link_mass_scale=(1.0, 0.0))


# ---------------------------------------------------- the models of the box


def test_link_mass_scales_scale_each_body_linearly(planar2, rng):
    q = rng.uniform(-1, 1, 2)
    both = with_link_mass_scales(planar2, [1.4, 1.4]).mass_matrix(q)
    assert_allclose(both, with_scaled_masses(planar2, 1.4).mass_matrix(q), rtol=1e-14)
    # M is linear in each body's inertia: M(2, 1) + M(1, 2) = M(3, 3)
    m21 = with_link_mass_scales(planar2, [2.0, 1.0]).mass_matrix(q)
    m12 = with_link_mass_scales(planar2, [1.0, 2.0]).mass_matrix(q)
    assert_allclose(m21 + m12, with_scaled_masses(planar2, 3.0).mass_matrix(q), rtol=1e-13)
    with pytest.raises(ShapeError, match=r"one per joint: \['joint1', 'joint2'\]"):
        with_link_mass_scales(planar2, [1.0, 1.0, 1.0])
    with pytest.raises(ModelError, match="must be positive"):
        with_link_mass_scales(planar2, [1.0, 0.0])


def test_torque_coefficients_are_multilinear_on_the_box(planar2, rng):
    """The robust planner's premise: an interior model's rows are a fixed convex
    combination of the vertex models' rows (weights independent of s)."""
    circle = PolarCircle(center=[0.4, 0.0], radius=0.1)
    dynamics = PathDynamics(planar2, circle)
    joint_path = compute_joint_path(dynamics, np.linspace(0.0, 2 * np.pi, 101), [-0.5, 1.2])
    box = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.0, 0.3), payload_offset=(0.02, 0, 0),
                         link_mass_scale=((0.9, 1.1), (0.7, 1.2)))
    intervals = [box.mass_scale, box.payload, *box.link_mass_scale]
    point = box.sample(rng)
    values = [point.mass_scale, point.payload, *point.link_mass_scale]
    fractions = [(v - lo) / (hi - lo) for v, (lo, hi) in zip(values, intervals, strict=True)]
    expected = [np.zeros((101, 2)) for _ in range(3)]
    for vertex in box.vertices():
        corner = [vertex.mass_scale, vertex.payload, *vertex.link_mass_scale]
        weight = np.prod([f if c == hi else 1 - f
                          for f, c, (_, hi) in zip(fractions, corner, intervals, strict=True)])
        coefficients = torque_coefficients(PathDynamics(vertex.build(planar2), circle), joint_path)
        for total, part in zip(expected, coefficients, strict=True):
            total += weight * part
    actual = torque_coefficients(PathDynamics(point.build(planar2), circle), joint_path)
    for got, want in zip(actual, expected, strict=True):
        assert_allclose(got, want, rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------- TOML

PAPER = PAPER_TOML + "[planner]\ngrid_points = 200\n"


def _write(tmp_path, text, name="exp.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _toml_table(values: dict) -> str:
    # JSON arrays of numbers are TOML arrays
    return "[planner.uncertainty]\n" + "".join(f"{k} = {json.dumps(v)}\n"
                                               for k, v in values.items())


def test_toml_round_trip(tmp_path):
    text = PAPER + """[planner.uncertainty]
mass_scale = [0.8, 1.3]
payload = [0, 0.3]
payload_offset = [0.01, 0.0, 0.0]
link_mass_scale = [[0.9, 1.1], [1, 1]]
"""
    experiment = load_experiment(_write(tmp_path, text))
    expected = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.0, 0.3),
                              payload_offset=(0.01, 0.0, 0.0),
                              link_mass_scale=((0.9, 1.1), (1.0, 1.0)))
    assert experiment.planner.uncertainty == expected
    settings = experiment.planner
    assert settings.uncertainty == expected and settings.grid_points == 200
    assert experiment.planner_settings(grid_points=50).grid_points == 50
    again = load_experiment(_write(tmp_path, PAPER + _toml_table(expected.to_dict()), "b.toml"))
    assert again.planner.uncertainty == expected
    assert load_experiment(_write(tmp_path, PAPER, "c.toml")).planner.uncertainty is None


def test_toml_partial_table_keeps_the_defaults(tmp_path):
    experiment = load_experiment(_write(tmp_path, PAPER + "[planner.uncertainty]\n"
                                                          "payload = [0.0, 0.3]\n"))
    assert experiment.planner.uncertainty == UncertaintySet(payload=(0.0, 0.3))


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("mass = [0.8, 1.3]", r"planner.uncertainty: unknown keys \['mass'\]; accepted: "
                              r"\['link_mass_scale', 'mass_scale', 'payload', 'payload_offset'\]"),
        ('mass_scale = "0.8..1.3"', r"planner.uncertainty.mass_scale: expected a list of 2 finite "
                                    r"numbers \(a pair \[lo, hi\] .* got '0.8..1.3'"),
        ("mass_scale = 1.3", r"mass_scale: expected a list of 2 finite numbers .*, got 1.3"),
        ("mass_scale = [0.8, 1.0, 1.3]", r"mass_scale: expected a list of 2"),
        ("payload = [true, 0.3]", r"payload: expected a list of 2 finite numbers \(a pair "
                                  r"\[lo, hi\] of payload masses \[kg\]\)"),
        ("payload_offset = [0.0, 0.1]", r"payload_offset: expected a list of 3 finite numbers"),
        ("link_mass_scale = [0.9, 1.1]", r"link_mass_scale\[0\]: expected a pair"),
        ("link_mass_scale = []", r"link_mass_scale: expected one pair \[lo, hi\] .* per joint"),
        ("link_mass_scale = [[0.9, 1.1], [1.0]]", r"link_mass_scale\[1\]: expected a pair"),
        ("mass_scale = [1.3, 0.8]", r"planner.uncertainty: .*lo <= hi, got \(1.3, 0.8\)"),
        ("payload = [-0.1, 0.3]", r"payload must be >= 0 kg"),
        ("link_mass_scale = [[0.9, 1.1], [0.9, 1.1], [0.9, 1.1]]",
         r"planner.uncertainty: .*3 intervals but robot 'planar2' has 2 joints"),
    ],
)
def test_toml_errors_name_the_key(tmp_path, body, match):
    with pytest.raises(ConfigError, match=match):
        load_experiment(_write(tmp_path, PAPER + "[planner.uncertainty]\n" + body + "\n"))


def test_toml_uncertainty_must_be_a_table(tmp_path):
    text = PAPER.replace("grid_points = 200", "grid_points = 200\nuncertainty = 1.3")
    with pytest.raises(ConfigError, match=r"planner.uncertainty: expected a table "
                                          r"\(\[planner.uncertainty\]\), got float"):
        load_experiment(_write(tmp_path, text))
