"""Key schedules (_smoothstep): the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDefinitionError
from pathtrack.paths import KeyOrientations
from pathtrack.paths._smoothstep import KeySchedule


def test_the_error_names_the_first_pair_of_keys_out_of_order():
    with pytest.raises(PathDefinitionError,
                       match=r"^heading keys: s_keys must be strictly increasing, got "
                             r"s_keys\[2\] = 2 >= s_keys\[3\] = 2$"):
        KeySchedule([0.0, 0.5, 2.0, 2.0, 3.0], "heading keys")  # steps 0.5, 1.5, 0, 1


def test_the_keys_are_kept_as_floats():
    schedule = KeySchedule([0, 1, 3], "keys")  # integer keys
    assert schedule.s_keys.dtype == np.float64
    assert schedule.s_keys.tolist() == [0.0, 1.0, 3.0]
    assert not schedule.s_keys.flags.writeable
    keys = KeyOrientations([0.2, 0.5], [np.eye(3), np.eye(3)])
    np.testing.assert_array_equal(keys.s_keys, [0.2, 0.5])
