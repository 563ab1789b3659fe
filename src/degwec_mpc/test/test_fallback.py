"""The fallback-plan rule (degwec_mpc.fallback) on hand-made plans."""

import numpy as np
import pytest

from degwec_mpc.fallback import SHIFTED, ZERO, fallback_plan

N = 5
U_MAX = 1000.0
#: A plan of step j: u[i] is the input at t_j + i step.
FRESH = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])


def test_one_step_later_the_plan_is_shifted_by_one_and_held_at_its_last_value():
    u, kind = fallback_plan(FRESH, 1, 21.0, N, U_MAX)
    assert kind == SHIFTED
    # u[0] is the input applied now; then the fresh plan from t_{j+2} on, its end held.
    assert u.tolist() == [21.0, 30.0, 40.0, 50.0, 60.0, 60.0]


@pytest.mark.parametrize("m, expected", [
    (2, [5.0, 40.0, 50.0, 60.0, 60.0, 60.0]),
    (3, [5.0, 50.0, 60.0, 60.0, 60.0, 60.0]),
    (4, [5.0, 60.0, 60.0, 60.0, 60.0, 60.0]),
])
def test_m_steps_later_the_plan_is_shifted_by_m(m, expected):
    u, kind = fallback_plan(FRESH, m, 5.0, N, U_MAX)
    assert kind == SHIFTED and u.tolist() == expected


@pytest.mark.parametrize("m", [N, N + 1, 10 * N])
def test_a_plan_with_no_sample_ahead_gives_the_zero_plan(m):
    # At m >= N no sample of the fresh plan lies after t_k: nothing left to follow.
    u, kind = fallback_plan(FRESH, m, 5.0, N, U_MAX)
    assert kind == ZERO and u.tolist() == [5.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_without_a_fresh_plan_the_plan_is_zero_after_the_applied_input():
    u, kind = fallback_plan(None, 1, 7.0, N, U_MAX)
    assert kind == ZERO and u.tolist() == [7.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_values_are_clipped_to_the_input_range_and_the_fresh_plan_is_not_changed():
    fresh = np.array([0.0, -1e-9, 500.0, U_MAX + 1e-9, 2.0, 3.0])
    given = fresh.copy()
    u, _ = fallback_plan(fresh, 1, U_MAX + 5.0, N, U_MAX)
    assert u.tolist() == [U_MAX, 500.0, U_MAX, 2.0, 3.0, 3.0]
    u, _ = fallback_plan(None, 1, -3.0, N, U_MAX)
    assert u[0] == 0.0
    assert np.array_equal(fresh, given)


@pytest.mark.parametrize("fresh, steps, match", [
    (FRESH[:-1], 1, "fresh plan has 5 values: expected n \\+ 1 = 6"),
    (FRESH, 0, "steps = 0: expected an integer >= 1"),
    (FRESH, 1.5, "steps = 1.5: expected an integer >= 1"),
])
def test_bad_arguments_are_refused(fresh, steps, match):
    with pytest.raises(ValueError, match=match):
        fallback_plan(fresh, steps, 0.0, N, U_MAX)
