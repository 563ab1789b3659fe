"""Known-answer tests of the weight-index heuristic (pure core, no ROS)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from degwec_weight_ctrl.heuristic import (
    ACTION_DECREASE,
    ACTION_HOLD,
    ACTION_INCREASE,
    ACTION_NONE,
    ControllerState,
    WeightController,
    WeightControllerConfig,
    WeightSet,
    load_config,
    replay,
)

#: Small, round numbers: evaluate every 4 steps of 1 s, budget 1.0 at t = 100 s.
SMALL = WeightControllerConfig(n_weights=5, w_min=0.1, w_max=0.9, initial_index=3,
                               eval_interval_steps=4, step_s=1.0, damage_target=1.0,
                               target_time_s=100.0, c_d=0.5, activity_threshold_kV2=50.0)


def linear_history(rate_per_step: float, n_steps: int, u: float = 100.0,
                   step_s: float = 1.0):
    """``(k, t_k, J2, u)`` with damage growing by ``rate_per_step`` per step."""
    return [(k, k * step_s, rate_per_step * k, u) for k in range(n_steps + 1)]


# ---------------------------------------------------------------- weight set
def test_weight_set_matches_public_example():
    ws = WeightSet.linspace()
    assert ws.n_weights == 15
    np.testing.assert_allclose(ws.w1, np.linspace(0.05, 0.95, 15))
    assert ws.pair(1) == pytest.approx((0.05, 0.95))
    assert ws.pair(6) == pytest.approx((0.05 + 5 * 0.9 / 14, 1 - (0.05 + 5 * 0.9 / 14)))
    assert ws.pair(15) == pytest.approx((0.95, 0.05))
    assert np.all(np.diff(ws.w2) < 0), "a lower index must mean more damage weight"


@pytest.mark.parametrize("index", [0, 16, -1, 2.0, True])
def test_weight_set_refuses_bad_index(index):
    with pytest.raises(ValueError, match=r"1\.\.15"):
        WeightSet.linspace().pair(index)


@pytest.mark.parametrize("values, word", [
    ((0.5,), "at least 2"), ((0.2, 0.1), "increasing"), ((0.0, 0.5), "(0, 1)"),
    ((0.5, 1.0), "(0, 1)"), ((0.1, math.nan), "(0, 1)")])
def test_weight_set_refuses_bad_values(values, word):
    with pytest.raises(ValueError, match=word.replace("(", r"\(").replace(")", r"\)")):
        WeightSet(values)


# ---------------------------------------------------------------- config validation
@pytest.mark.parametrize("field, value", [
    ("n_weights", 1), ("n_weights", 2.5), ("w_min", 0.0), ("w_max", 1.0), ("w_min", 0.96),
    ("initial_index", 0), ("initial_index", 16), ("eval_interval_steps", 0),
    ("step_s", 0.0), ("step_s", math.inf), ("damage_target", -0.1), ("damage_target", math.nan),
    ("target_time_s", 0.0), ("c_d", 1.5), ("c_d", -0.1), ("activity_threshold_kV2", -1.0),
    ("increase_every_evaluations", 0), ("adaptive", "yes")])
def test_config_refuses_bad_value_and_names_it(field, value):
    with pytest.raises(ValueError) as err:
        WeightControllerConfig(**{field: value})
    message = str(err.value)
    assert field in message and repr(value) in message


def test_config_defaults_are_the_public_example():
    cfg = WeightControllerConfig()
    assert (cfg.n_weights, cfg.initial_index, cfg.eval_interval_steps) == (15, 6, 50)
    assert cfg.eval_interval_s == pytest.approx(25.0)
    assert (cfg.damage_target, cfg.target_time_s, cfg.c_d) == (0.35, 3000.0, 0.8)
    assert cfg.activity_threshold_kV2 == 50.0 and cfg.adaptive


def test_config_mapping_round_trip_and_unknown_key():
    cfg = dataclasses.replace(SMALL, adaptive=False)
    assert WeightControllerConfig.from_mapping(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="damage_budget"):
        WeightControllerConfig.from_mapping({"damage_budget": 0.3})


# ---------------------------------------------------------------- the rule
def test_decrease_when_projection_exceeds_target():
    # 0.02 per step: at k = 4 the prediction is 0.08 + 0.02 * (100 - 4) = 2.0 > 1.0
    decisions = replay(SMALL, linear_history(0.02, 4))
    assert [d.action for d in decisions[:4]] == [ACTION_NONE] * 4
    last = decisions[-1]
    assert last.evaluated and last.action == ACTION_DECREASE and last.changed
    assert (last.previous_index, last.index) == (3, 2)
    assert last.predicted_damage == pytest.approx(2.0)
    assert last.damage_rate_per_s == pytest.approx(0.02)
    assert last.activity_kV2 == pytest.approx(400.0)
    assert last.reason == "decrease: predicted 2 > J_d 1"
    assert (last.w1, last.w2) == pytest.approx((0.3, 0.7))


def test_decrease_allowed_at_every_evaluation_down_to_bound_one():
    decisions = replay(SMALL, linear_history(0.02, 20))
    evaluated = [d for d in decisions if d.evaluated]
    assert [d.step_index for d in evaluated] == [4, 8, 12, 16, 20]
    assert [d.index for d in evaluated] == [2, 1, 1, 1, 1]
    assert evaluated[2].action == ACTION_HOLD and "already 1" in evaluated[2].reason


def test_increase_only_on_every_second_evaluation_up_to_bound():
    # no damage at all: prediction 0 < c_d * J_d at every evaluation
    decisions = replay(SMALL, linear_history(0.0, 24))
    evaluated = [d for d in decisions if d.evaluated]
    assert [d.step_index for d in evaluated] == [4, 8, 12, 16, 20, 24]
    assert [d.action for d in evaluated] == [ACTION_HOLD, ACTION_INCREASE, ACTION_HOLD,
                                             ACTION_INCREASE, ACTION_HOLD, ACTION_HOLD]
    assert [d.index for d in evaluated] == [3, 4, 4, 5, 5, 5]
    assert "every 2 evaluations" in evaluated[0].reason
    assert "already 5" in evaluated[-1].reason


def test_hold_inside_band():
    # prediction 0.75: between c_d * J_d = 0.5 and J_d = 1.0
    decisions = replay(SMALL, linear_history(0.0075, 8))
    assert decisions[8].action == ACTION_HOLD and decisions[8].index == 3
    assert decisions[8].predicted_damage == pytest.approx(0.75)
    assert "within" in decisions[8].reason


def test_no_change_with_too_little_activity():
    # damage runs far ahead but the summed input (4 * 12 = 48 kV^2) is below 50 kV^2
    decisions = replay(SMALL, linear_history(0.05, 8, u=12.0))
    assert all(d.index == 3 for d in decisions)
    assert decisions[4].activity_kV2 == pytest.approx(48.0)
    assert decisions[4].reason.startswith("hold: activity 48 kV^2 < threshold 50")


def test_activity_window_is_the_last_interval_only():
    # a big input before the interval must not count: samples 1..4 are in the window of k=4
    history = linear_history(0.02, 4, u=0.0)
    history[0] = (0, 0.0, 0.0, 1000.0)  # the sample at k=0 is outside (0, 4]
    assert replay(SMALL, history)[-1].action == ACTION_HOLD
    history[1] = (1, 1.0, 0.02, 50.0)  # exactly at the threshold: active
    assert replay(SMALL, history)[-1].action == ACTION_DECREASE


def test_clean_rate_uses_full_interval_and_remaining_time():
    # damage jumps only within the last period: the rate still spans N_p intervals
    history = [(k, float(k), 0.0, 100.0) for k in range(4)] + [(4, 4.0, 0.4, 100.0)]
    d = replay(SMALL, history)[-1]
    assert d.damage_rate_per_s == pytest.approx(0.1)
    assert d.predicted_damage == pytest.approx(0.4 + 0.1 * 96.0)


def test_prediction_after_target_time_is_current_damage():
    cfg = dataclasses.replace(SMALL, target_time_s=2.0)
    d = replay(cfg, linear_history(0.1, 4))[-1]
    assert d.predicted_damage == pytest.approx(0.4)
    assert d.action == ACTION_HOLD and "every 2 evaluations" in d.reason


def test_fixed_mode_never_changes():
    cfg = dataclasses.replace(SMALL, adaptive=False)
    for rate in (0.0, 0.05):
        decisions = replay(cfg, linear_history(rate, 24))
        assert all(d.index == 3 and not d.changed for d in decisions)
        assert all("adaptation off" in d.reason for d in decisions if d.evaluated)
        assert not math.isnan(decisions[8].predicted_damage)


def test_default_config_public_example_timing():
    ctrl = WeightController()
    for k in range(50):
        assert ctrl.update(k, 0.5 * k, 1e-4 * k, 200.0).action == ACTION_NONE
    d = ctrl.update(50, 25.0, 50e-4, 200.0)
    assert d.evaluated and d.damage_rate_per_s == pytest.approx(1e-4 / 0.5)
    assert d.predicted_damage == pytest.approx(50e-4 + 2e-4 * 2975.0)
    assert d.action == ACTION_DECREASE and d.index == 5


def test_update_refuses_bad_input_and_keeps_state():
    ctrl = WeightController(SMALL)
    ctrl.update(0, 0.0, 0.0, 0.0)
    before = ctrl.snapshot()
    for args, word in [((0, 0.0, 0.0, 0.0), "increase"), ((-1, 0.0, 0.0, 0.0), "step_index"),
                       ((1, 1.0, math.nan, 0.0), "damage"), ((1, 1.0, 0.0, math.inf), "u_applied"),
                       ((1, None, 0.0, 0.0), "time_s")]:
        with pytest.raises(ValueError, match=word):
            ctrl.update(*args)
    assert ctrl.snapshot() == before


def test_missing_reference_sample_uses_oldest_in_window():
    history = [s for s in linear_history(0.02, 8) if s[0] not in (4, 5)]
    d = replay(SMALL, history)[-1]
    assert d.step_index == 8 and d.evaluated
    assert d.damage_rate_per_s == pytest.approx(0.02)  # over steps 6..8


def test_evaluation_skipped_without_history():
    ctrl = WeightController(SMALL)
    d = ctrl.update(8, 8.0, 0.5, 100.0)
    assert d.action == ACTION_NONE and not d.evaluated and "no damage history" in d.reason


# ---------------------------------------------------------------- restore
def test_snapshot_restore_continues_identically():
    history = linear_history(0.013, 40)
    reference = replay(SMALL, history)
    ctrl = WeightController(SMALL)
    for s in history[:22]:
        ctrl.update(*s)
    state = ControllerState.from_dict(ctrl.snapshot().to_dict())
    restored = WeightController.from_state(SMALL, state)
    assert restored.index == ctrl.index and restored.evaluations == ctrl.evaluations
    continued = [restored.update(*s) for s in history[22:]]
    assert continued == reference[22:]


def test_restore_refuses_index_outside_weight_set():
    with pytest.raises(ValueError, match="1..5"):
        WeightController.from_state(SMALL, ControllerState(index=9))
    with pytest.raises(ValueError, match="malformed"):
        ControllerState.from_dict({"samples": []})


def test_reconfigure_keeps_index_and_history():
    ctrl = WeightController(SMALL)
    for s in linear_history(0.0075, 4):
        ctrl.update(*s)
    ctrl.reconfigure(dataclasses.replace(SMALL, damage_target=0.5, initial_index=1))
    d = ctrl.update(5, 5.0, 0.0375, 100.0)
    assert d.index == 3
    for k in range(6, 9):
        d = ctrl.update(k, float(k), 0.0075 * k, 100.0)
    assert d.action == ACTION_DECREASE  # 0.75 > new J_d 0.5


# ---------------------------------------------------------------- parameter file
CONFIG_FILE = Path(__file__).resolve().parents[1] / "config" / "weight_ctrl.yaml"


def test_shipped_parameter_file_holds_the_defaults():
    assert load_config(CONFIG_FILE) == WeightControllerConfig()


def test_parameter_file_node_entry_overrides_wildcard(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    damage_target: 0.5\n    c_d: 0.7\n"
                    "weight_ctrl:\n  ros__parameters:\n    c_d: 0.6\n    topic_prefix: /x\n")
    cfg = load_config(path)
    assert (cfg.damage_target, cfg.c_d) == (0.5, 0.6)
    path.write_text("/**:\n  ros__parameters:\n    c_d: 2.0\n")
    with pytest.raises(ValueError, match="c_d"):
        load_config(path)
