"""UncertaintySet: stored fields, and the texts of its errors (found by mutation
testing, issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import ModelError, ShapeError, UncertaintySet


def test_fields_are_stored_as_tuples_of_floats():
    box = UncertaintySet(mass_scale=[0.8, 1.3], payload=np.array([0, 0.3]),
                         payload_offset=[0, 0, 0.05], link_mass_scale=[[0.9, 1.1], [1, 1]])
    assert box.mass_scale == (0.8, 1.3) and type(box.mass_scale) is tuple
    assert box.payload == (0.0, 0.3) and type(box.payload[0]) is float
    assert box.payload_offset == (0.0, 0.0, 0.05) and type(box.payload_offset) is tuple
    assert box.link_mass_scale == ((0.9, 1.1), (1.0, 1.0))
    assert hash(box) == hash(UncertaintySet((0.8, 1.3), (0.0, 0.3), (0.0, 0.0, 0.05),
                                            ((0.9, 1.1), (1.0, 1.0))))


def test_one_link_interval_is_enough_and_none_is_an_error():
    assert UncertaintySet(link_mass_scale=((0.9, 1.1),)).n_vertices == 2
    with pytest.raises(ShapeError, match=r"shape \(n_joints, 2\).*got shape \(0, 2\)"):
        UncertaintySet(link_mass_scale=np.empty((0, 2)))


def test_link_intervals_that_are_not_numbers_are_a_shape_error():
    with pytest.raises(ShapeError, match=r"^UncertaintySet.link_mass_scale must be one "
                                         r"\(lo, hi\) pair per joint, got \(\('a', 'b'\),\)$"):
        UncertaintySet(link_mass_scale=(("a", "b"),))


def test_offset_error_names_the_set():
    with pytest.raises(ShapeError, match=r"^UncertaintySet.payload_offset must be a finite "
                                         r"3-vector \[m\] in the tool frame"):
        UncertaintySet(payload_offset=(0.0, 0.1))


def test_too_many_vertices_counts_the_varying_links_and_says_what_to_do():
    links = ((0.9, 1.1),) * 6 + ((1.0, 1.0),)
    with pytest.raises(ModelError) as info:
        UncertaintySet(mass_scale=(0.8, 1.2), payload=(0.0, 0.1), link_mass_scale=links)
    text = str(info.value)
    assert "(mass_scale 2 x payload 2 x 2^6 from 6 varying link intervals)" in text
    assert text.endswith("planner enumerates; make some intervals a single value (lo == hi) "
                         "or replace per-link bounds by the common mass_scale interval")


def test_wrong_link_count_says_to_give_one_interval_per_joint(planar2):
    with pytest.raises(ModelError, match=r"; give one \(lo, hi\) per joint$"):
        UncertaintySet(link_mass_scale=((0.9, 1.1),) * 3).check(planar2)
