"""The one time and step-index helper: known answers on, near and off the step grid."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time

from degwec_ros.timegrid import (
    GRID_TOLERANCE,
    NS_PER_S,
    OffGridError,
    grid_seconds,
    nanoseconds_from_seconds,
    nanoseconds_from_stamp,
    seconds_from_nanoseconds,
    step_index,
)


def test_seconds_and_nanoseconds():
    assert nanoseconds_from_seconds(12.5) == 12_500_000_000
    assert nanoseconds_from_seconds(0.1 * 3) == 300_000_000  # 0.30000000000000004 s
    assert nanoseconds_from_seconds(-1.5) == -1_500_000_000
    assert nanoseconds_from_seconds(1e-10) == 0
    assert seconds_from_nanoseconds(12_500_000_000) == 12.5
    assert seconds_from_nanoseconds(300_000_000) == 0.3
    assert nanoseconds_from_stamp(Time(sec=3, nanosec=7)) == 3 * NS_PER_S + 7
    assert nanoseconds_from_stamp(Duration(sec=-2, nanosec=5)) == -2 * NS_PER_S + 5


@pytest.mark.parametrize(("t0", "step_s"), [(0.0, 0.5), (0.0, 0.1), (100.0, 0.2), (0.3, 0.05)])
def test_the_stamp_of_every_instant_maps_back_to_it(t0, step_s):
    for k in range(0, 20_000, 7):
        t_k = grid_seconds(k, t0, step_s)
        assert t_k == t0 + k * step_s  # the offline loop's operations
        assert step_index(nanoseconds_from_seconds(t_k), t0, step_s) == k


def test_a_time_message_or_integer_nanoseconds():
    assert step_index(Time(sec=12, nanosec=500_000_000), 0.0, 0.5) == 25
    assert step_index(np.int64(12_500_000_000), 0.0, 0.5) == 25
    with pytest.raises(TypeError):
        step_index(12.5e9, 0.0, 0.5)  # a float is no stamp


def test_off_the_grid_by_less_than_the_tolerance_is_on_it():
    step_ns = 500_000_000
    just_inside = int(GRID_TOLERANCE * step_ns) - 1
    assert step_index(3 * step_ns + just_inside, 0.0, 0.5) == 3
    assert step_index(3 * step_ns - just_inside, 0.0, 0.5) == 3
    assert step_index(0, 0.0, 0.5) == 0


def test_off_the_grid_by_more_is_refused_with_the_stamp_and_the_grid():
    step_ns = 500_000_000
    just_outside = int(GRID_TOLERANCE * step_ns) + 1000
    for stamp_ns in (3 * step_ns + just_outside, 3 * step_ns - just_outside, 1_250_000_000):
        with pytest.raises(OffGridError, match=r"is not on the sampling grid \(the step grid "
                                               r"t0 \+ k \* step, t0 = 0.0 s, step = 0.5 s"):
            step_index(stamp_ns, 0.0, 0.5)


def test_an_instant_before_the_start_is_refused():
    assert step_index(10 * NS_PER_S, 10.0, 0.5) == 0
    with pytest.raises(OffGridError, match="9.5 s is before the start of the sampling grid "
                                           "t0 = 10.0 s"):
        step_index(9_500_000_000, 10.0, 0.5)
    assert issubclass(OffGridError, ValueError)
