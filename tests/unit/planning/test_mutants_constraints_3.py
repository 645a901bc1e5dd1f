"""PathInequalities' input checks and ModelVariant / UncertaintySet.sample: the exact
texts of the errors, the stored types and the models built (found by mutation testing,
issue 15)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pathtrack import ModelError, ShapeError, UncertaintySet
from pathtrack.planning import ModelVariant, PathInequalities
from pathtrack.robot import with_link_mass_scales, with_payload

# --------------------------------------------------------- PathInequalities


def test_shape_mismatch_error_says_like_coef_u():
    """A field whose shape differs from coef_u's names both shapes and says "like coef_u"."""
    o = np.ones((2, 2))
    with pytest.raises(ShapeError, match=r"^PathInequalities\.coef_x has shape \(3, 2\), "
                                         r"expected \(2, 2\) like coef_u$"):
        PathInequalities(o, np.ones((3, 2)), o, o)


def test_single_non_finite_coefficient_is_reported_at_its_node_and_row():
    """The first (here the only) non-finite coefficient is the one named: guards the
    ``argwhere(bad)[0]`` pick (with [1] a single bad entry would be an IndexError)."""
    ones = np.ones((3, 2))
    coef_x = ones.copy()
    coef_x[2, 1] = -np.inf
    with pytest.raises(ShapeError, match=r"^PathInequalities\.coef_x must be finite, got -inf "
                                         r"at node 2, row 1$"):
        PathInequalities(ones, coef_x, -ones, ones)


def test_a_missing_coefficient_is_read_as_nan_and_reported():
    """``None`` in a coefficient becomes NaN through the float conversion and is reported
    as a non-finite coefficient (without ``dtype=float`` it stays an object and
    ``isfinite`` raises a TypeError)."""
    with pytest.raises(ShapeError, match=r"^PathInequalities\.coef_u must be finite, "
                                         r"got nan at node 1, row 0$"):
        PathInequalities([[1.0], [None]], [[1.0], [1.0]], [[0.0], [0.0]], [[1.0], [1.0]])


def _bounds(lo, up):
    n = np.asarray(lo).shape
    return PathInequalities(np.ones(n), np.zeros(n), lo, up)


@pytest.mark.parametrize(
    ("lo", "up", "message"),
    [
        ([[0.0, np.nan], [0.0, 0.0]], [[1.0, 1.0], [1.0, 1.0]],
         "PathInequalities.lower is NaN at node 0, row 1: lower = nan, upper = 1.0"),
        ([[0.0, 0.0], [0.0, 0.0]], [[1.0, 1.0], [np.nan, 1.0]],
         "PathInequalities.upper is NaN at node 1, row 0: lower = 0.0, upper = nan"),
        ([[0.0, 0.0], [0.0, np.inf]], [[1.0, 1.0], [1.0, np.inf]],
         "PathInequalities.lower is +inf (no value satisfies it) at node 1, row 1: "
         "lower = inf, upper = inf"),
        ([[-np.inf, 0.0], [0.0, 0.0]], [[-np.inf, 1.0], [1.0, 1.0]],
         "PathInequalities.upper is -inf (no value satisfies it) at node 0, row 0: "
         "lower = -inf, upper = -inf"),
        ([[0.0, 0.0], [3.0, 0.0]], [[1.0, 1.0], [2.0, 1.0]],
         "PathInequalities.lower is greater than upper at node 1, row 0: "
         "lower = 3.0, upper = 2.0"),
    ],
    ids=["lower-nan", "upper-nan", "lower-plus-inf", "upper-minus-inf", "crossed"],
)
def test_bad_bounds_name_the_field_the_reason_and_the_values(lo, up, message):
    """Each bound check names its own field ("lower"/"upper") and its reason (NaN, an
    infinite bound nothing satisfies, lower > upper), verbatim."""
    with pytest.raises(ShapeError) as info:
        _bounds(lo, up)
    assert str(info.value) == message


def test_integer_bounds_are_reported_as_floats():
    """Integer inputs are converted to floats before the checks, so the values in the
    message are floats ("2.0", not "2")."""
    with pytest.raises(ShapeError) as info:
        PathInequalities([[1, 2], [3, 4]], [[0, 0], [0, 0]], [[0, 2], [0, 0]], [[1, 1], [1, 1]])
    assert str(info.value) == ("PathInequalities.lower is greater than upper at node 0, row 1: "
                               "lower = 2.0, upper = 1.0")


def test_equal_bounds_are_an_equality_row():
    """``lower == upper`` is allowed (an equality row); only ``lower > upper`` is an error."""
    lo = np.array([[-1.0, 2.0], [0.5, 0.5]])
    ineq = PathInequalities(np.ones((2, 2)), np.zeros((2, 2)), lo, lo.copy())
    np.testing.assert_array_equal(ineq.upper - ineq.lower, np.zeros((2, 2)))
    np.testing.assert_array_equal(ineq.evaluate([2.0, 0.5], [0.0, 0.0]),
                                  [[2.0, 2.0], [0.5, 0.5]])


# -------------------------------------------------------------- ModelVariant


def test_zero_mass_scale_is_rejected():
    """``mass_scale`` must be strictly positive: 0 is an error (guards ``> 0``)."""
    with pytest.raises(ModelError, match=r"^ModelVariant\.mass_scale must be positive and "
                                         r"finite, got 0\.0$"):
        ModelVariant(mass_scale=0.0)


def test_variant_fields_are_stored_as_floats_and_tuples():
    """Every field is stored converted (floats, tuples), so integer / list / numpy inputs
    give the same hashable, JSON-ready variant as plain floats."""
    v = ModelVariant(mass_scale=np.int64(2), payload=np.int64(1), payload_offset=[0, 0, 1],
                     link_mass_scale=[1, np.int64(2)])
    assert type(v.mass_scale) is float and v.mass_scale == 2.0
    assert type(v.payload) is float and v.payload == 1.0
    assert type(v.payload_offset) is tuple and v.payload_offset == (0.0, 0.0, 1.0)
    assert type(v.link_mass_scale) is tuple and v.link_mass_scale == (1.0, 2.0)
    assert all(type(f) is float for f in (*v.payload_offset, *v.link_mass_scale))
    assert hash(v) == hash(ModelVariant(2.0, 1.0, (0.0, 0.0, 1.0), (1.0, 2.0)))
    assert json.loads(json.dumps(vars(v))) == {
        "mass_scale": 2.0, "payload": 1.0, "payload_offset": [0.0, 0.0, 1.0],
        "link_mass_scale": [1.0, 2.0]}


def test_missing_offset_entry_is_a_shape_error_naming_the_variant():
    """``None`` in the offset becomes NaN (float conversion) and is rejected with the owner
    "ModelVariant" named, verbatim."""
    with pytest.raises(ShapeError) as info:
        ModelVariant(payload_offset=(None, 0, 0))
    assert str(info.value) == ("ModelVariant.payload_offset must be a finite 3-vector [m] in "
                               "the tool frame, got (None, 0, 0)")


def test_offset_of_the_set_is_converted_before_the_check():
    """The same rule through UncertaintySet: a string entry is read as a number and a
    missing one is a ShapeError (not a TypeError)."""
    assert UncertaintySet(payload_offset=("0.1", 0, 0)).payload_offset == (0.1, 0.0, 0.0)
    with pytest.raises(ShapeError, match=r"^UncertaintySet\.payload_offset must be a finite "):
        UncertaintySet(payload_offset=(0.0, None, 0.0))


def test_missing_link_factor_is_a_model_error():
    """``None`` in link_mass_scale becomes NaN and is rejected with the field's message."""
    with pytest.raises(ModelError, match=r"^ModelVariant\.link_mass_scale must be positive "
                                         r"finite factors, one per joint, got \(1\.0, None\)$"):
        ModelVariant(link_mass_scale=(1.0, None))


def test_link_factors_must_be_a_flat_non_empty_list():
    """A 2-D list of factors is rejected (guards ``ndim != 1``) as is an empty one, while a
    single factor (a one-joint arm) is fine (guards ``size < 1``)."""
    with pytest.raises(ModelError, match=r"one per joint, got \(\(1\.0, 1\.2\),\)$"):
        ModelVariant(link_mass_scale=((1.0, 1.2),))
    with pytest.raises(ModelError, match=r"one per joint, got \(\)$"):
        ModelVariant(link_mass_scale=())
    assert ModelVariant(link_mass_scale=(1.2,)).link_mass_scale == (1.2,)
    assert ModelVariant(link_mass_scale=[0.5]).label == "mass x1, links x[0.5]"


def test_build_returns_the_robot_itself_when_nothing_changes(planar2):
    """No payload (0 kg) and all link factors 1 leave the model as it is: the very same
    object comes back (guards ``payload > 0`` and ``any(f != 1.0)``)."""
    assert ModelVariant().build(planar2) is planar2
    assert ModelVariant(link_mass_scale=(1.0, 1.0)).build(planar2) is planar2


@pytest.mark.parametrize("links", [(2.0, 2.0), (1.2, 0.7)])
def test_build_applies_link_factors_that_are_not_one(planar2, links):
    """Link factors other than 1 (including all 2.0, and none equal to 1) are applied:
    the mass matrix is that of with_link_mass_scales, not the nominal one."""
    q = np.array([0.4, -0.9])
    built = ModelVariant(link_mass_scale=links).build(planar2)
    assert built is not planar2
    assert_allclose(built.mass_matrix(q),
                    with_link_mass_scales(planar2, list(links)).mass_matrix(q), rtol=1e-14)
    assert not np.allclose(built.mass_matrix(q), planar2.mass_matrix(q))
    if links == (2.0, 2.0):
        assert_allclose(built.mass_matrix(q), 2.0 * planar2.mass_matrix(q), rtol=1e-13)


def test_build_places_the_payload_at_its_offset(planar2):
    """The payload is added at ``payload_offset`` in the tool frame, not at the frame's
    origin: M and gravity are those of with_payload with that offset."""
    q = np.array([0.3, -0.7])
    offset = (0.2, 0.1, 0.0)
    built = ModelVariant(payload=0.5, payload_offset=offset).build(planar2)
    ref = with_payload(planar2, 0.5, offset)
    assert_allclose(built.mass_matrix(q), ref.mass_matrix(q), rtol=1e-14)
    assert_allclose(built.gravity(q), ref.gravity(q), rtol=1e-14)
    at_origin = with_payload(planar2, 0.5)
    assert abs(built.mass_matrix(q)[0, 0] - at_origin.mass_matrix(q)[0, 0]) > 0.1


# ------------------------------------------------------ UncertaintySet.sample


def test_sample_draws_each_interval_uniformly_in_order():
    """sample() draws the link factors, then mass_scale, then payload, each uniformly
    between its own lo and hi: the values equal an independent generator's draws."""
    box = UncertaintySet(mass_scale=(0.8, 1.3), payload=(0.1, 0.4),
                         link_mass_scale=((0.9, 1.1), (0.5, 2.0)))
    v = box.sample(np.random.default_rng(7))
    ref = np.random.default_rng(7)
    expected_links = (ref.uniform(0.9, 1.1), ref.uniform(0.5, 2.0))
    assert v.link_mass_scale == expected_links
    assert v.mass_scale == ref.uniform(0.8, 1.3)
    assert v.payload == ref.uniform(0.1, 0.4)
    assert v.mass_scale < 1.3 and v.payload < 0.4


def test_sample_keeps_degenerate_intervals():
    """A single-value interval is drawn as that value: mass_scale and payload are passed
    on, not left at the defaults 1 and 0."""
    v = UncertaintySet(mass_scale=(1.5, 1.5), payload=(0.3, 0.3)).sample(
        np.random.default_rng(0))
    assert (v.mass_scale, v.payload, v.link_mass_scale) == (1.5, 0.3, None)
