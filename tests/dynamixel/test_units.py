"""Joint angles <-> servo ticks: the convention of docs/arm-files.md (centre tick, offset, direction)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from armctl.dynamixel.units import radians_to_ticks, ticks_to_radians


@given(st.floats(-3.0, 3.0), st.floats(-0.5, 0.5), st.sampled_from([1, -1]))
def test_ticks_and_radians_round_trip(angle, offset, direction):
    ticks = radians_to_ticks(angle, offset=offset, direction=direction)
    assert abs(ticks_to_radians(ticks, offset=offset, direction=direction) - angle) <= np.pi / 4096 + 1e-12
    assert ticks == round(2048 + (offset + direction * angle) * 4096 / (2 * np.pi))


def test_tick_convention_examples():
    assert radians_to_ticks(0.0) == 2048 and radians_to_ticks(np.pi / 2) == 3072
    assert radians_to_ticks(np.pi / 2, direction=-1) == 1024
    assert radians_to_ticks(0.0, offset=np.pi / 2) == 3072
    assert np.array_equal(radians_to_ticks(np.array([0.0, np.pi])), [2048, 4096])
    with pytest.raises(ValueError, match=r"direction must be \+1 or -1, got 0"):
        radians_to_ticks(0.0, direction=0)


@given(st.floats(-1e3, 1e3), st.floats(-4.0, 4.0), st.sampled_from([1, -1]), st.integers(-2_000_000, 2_000_000))
def test_one_joint_converts_exactly_as_an_array_does(angle, offset, direction, ticks):
    """The plain-number path (no numpy) gives bit for bit what the broadcasting path gives."""
    assert radians_to_ticks(angle, offset=offset, direction=direction) == \
        radians_to_ticks(np.array([angle]), offset=offset, direction=direction)[0]
    assert ticks_to_radians(ticks, offset=offset, direction=direction) == \
        ticks_to_radians(np.array([ticks]), offset=offset, direction=direction)[0]
