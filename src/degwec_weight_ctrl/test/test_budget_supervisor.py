"""Known-answer tests of the budget supervisor and the rule factory (pure core, no ROS)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from degwec_weight_ctrl.budget import (
    BudgetController,
    BudgetState,
    SupervisorConfig,
    load_config,
    make_supervisor,
    state_from_dict,
    supervisor_from_state,
)
from degwec_weight_ctrl.heuristic import (
    ACTION_DECREASE,
    ACTION_HOLD,
    ACTION_INCREASE,
    ACTION_NONE,
    ControllerState,
    WeightController,
    WeightControllerConfig,
)

CONFIG_FILE = Path(__file__).resolve().parents[1] / "config" / "weight_ctrl.yaml"

#: Evaluate every 4 steps of 1 s; aim 1.0 * J_d = 1.0 at t = 100 s; the rate over the last 4
#: steps; gain 1, clip 3, no index conversion, the whole default weight set, index 6.
SMALL = SupervisorConfig(supervisor="budget", eval_interval_steps=4, step_s=1.0,
                         damage_target=1.0, target_time_s=100.0, budget_aim=1.0,
                         budget_gain=1.0, budget_max_step=3, budget_window_steps=4,
                         budget_sensitivity=0.0, budget_min_remaining_s=0.0,
                         budget_max_index=15, activity_threshold_kV2=50.0)


def history_with_ratio(ratio: float, n_steps: int = 4, u: float = 100.0):
    """``(k, t_k, J2, u)`` at a constant rate r from J2 = 0 such that at ``t = n_steps`` the
    allowed rate ``(1 - J2) / (100 - t)`` is ``ratio * r`` (SMALL's aim and t_bd).

    With J2(t) = r t: (1 - r n) / (100 - n) = ratio r  =>  r = 1 / (n + ratio (100 - n)).
    """
    rate = 1.0 / (n_steps + ratio * (100.0 - n_steps))
    return [(k, float(k), rate * k, u) for k in range(n_steps + 1)], rate


def last(config: SupervisorConfig, samples):
    ctrl = BudgetController(config)
    for sample in samples:
        decision = ctrl.update(*sample)
    return ctrl, decision


# ---------------------------------------------------------------- the law
@pytest.mark.parametrize("ratio, gain, moved, action", [
    (math.exp(2.0), 1.0, 2, ACTION_INCREASE),      # damage too slow: less damage weight
    (math.exp(-2.0), 1.0, -2, ACTION_DECREASE),    # too fast: more damage weight
    (math.exp(0.4), 1.0, 0, ACTION_HOLD),          # inside the dead band +-0.5 / K
    (math.exp(-0.4), 1.0, 0, ACTION_HOLD),
    (math.exp(0.6), 1.0, 1, ACTION_INCREASE),
    (math.exp(-0.6), 1.0, -1, ACTION_DECREASE),
    (math.exp(0.3), 2.0, 1, ACTION_INCREASE),      # gain 2: round(0.6) = 1
    (math.exp(0.8), 2.0, 2, ACTION_INCREASE),      # round(1.6) = 2
    (math.exp(5.0), 1.0, 3, ACTION_INCREASE),      # clipped to +budget_max_step
    (math.exp(-5.0), 1.0, -3, ACTION_DECREASE),    # clipped to -budget_max_step
])
def test_moves_by_rounded_gain_times_log_ratio_clipped(ratio, gain, moved, action):
    samples, rate = history_with_ratio(ratio)
    ctrl, d = last(dataclasses.replace(SMALL, budget_gain=gain), samples)
    assert d.evaluated and d.action == action
    assert d.index == 6 + moved and d.previous_index == 6 and ctrl.index == 6 + moved
    assert d.damage_rate_per_s == pytest.approx(rate)
    assert d.predicted_damage == pytest.approx(4 * rate + rate * 96)
    assert d.activity_kV2 == pytest.approx(400.0)
    assert ctrl.evaluations == 1 and ctrl.changes == (moved != 0)


def test_moves_stop_at_the_ends_of_the_weight_set():
    samples, _ = history_with_ratio(math.exp(5.0))
    _, d = last(dataclasses.replace(SMALL, initial_index=14), samples)
    assert d.index == 15 and d.action == ACTION_INCREASE
    _, d = last(dataclasses.replace(SMALL, initial_index=15), samples)
    assert d.index == 15 and d.action == ACTION_HOLD and "already 15" in d.reason
    samples, _ = history_with_ratio(math.exp(-5.0))
    _, d = last(dataclasses.replace(SMALL, initial_index=2), samples)
    assert d.index == 1 and d.action == ACTION_DECREASE


def test_moves_up_stop_at_the_highest_index_the_rule_uses():
    samples, _ = history_with_ratio(math.exp(5.0))            # up by the clip, 3
    capped = dataclasses.replace(SMALL, budget_max_index=8)
    _, d = last(capped, samples)
    assert d.index == 8 and d.action == ACTION_INCREASE
    _, d = last(dataclasses.replace(capped, initial_index=8), samples)
    assert d.index == 8 and d.action == ACTION_HOLD and "(budget_max_index)" in d.reason
    _, d = last(dataclasses.replace(capped, initial_index=8),
                [(k, float(k), 0.0, 100.0) for k in range(5)])   # no damage: up, but capped
    assert d.index == 8 and d.action == ACTION_HOLD
    # an initial index above it is kept, and left only downwards
    _, d = last(dataclasses.replace(capped, initial_index=10), samples)
    assert d.index == 10 and d.action == ACTION_HOLD
    samples, _ = history_with_ratio(math.exp(-2.0))
    _, d = last(dataclasses.replace(capped, initial_index=10), samples)
    assert d.index == 8 and d.action == ACTION_DECREASE
    # above n_weights it is no limit
    samples, _ = history_with_ratio(math.exp(5.0))
    _, d = last(dataclasses.replace(SMALL, budget_max_index=99, initial_index=14), samples)
    assert d.index == 15 and "budget_max_index" not in d.reason
    assert SupervisorConfig().budget_max_index == 14


def test_evaluates_only_at_multiples_of_the_interval():
    samples, _ = history_with_ratio(math.exp(2.0), n_steps=9)
    ctrl = BudgetController(SMALL)
    decisions = [ctrl.update(*s) for s in samples]
    assert [d.evaluated for d in decisions] == [k in (4, 8) for k in range(10)]
    assert all(d.action == ACTION_NONE for d in decisions if not d.evaluated)
    assert [ctrl.may_change_at(k) for k in range(10)] == [k in (4, 8) for k in range(10)]
    assert not BudgetController(dataclasses.replace(SMALL, adaptive=False)).may_change_at(4)


def test_budget_spent_goes_to_index_1():
    samples = [(k, float(k), 0.26 * k, 100.0) for k in range(5)]   # J2(4) = 1.04 >= 1.0
    _, d = last(SMALL, samples)
    assert d.index == 1 and d.action == ACTION_DECREASE and "budget spent" in d.reason
    # already at 1: hold there
    _, d = last(dataclasses.replace(SMALL, initial_index=1), samples)
    assert d.index == 1 and d.action == ACTION_HOLD
    # the aim, not J_d, is the budget: 0.9 * 1.0 reached at J2 = 0.92
    samples = [(k, float(k), 0.23 * k, 100.0) for k in range(5)]
    _, d = last(dataclasses.replace(SMALL, budget_aim=0.9), samples)
    assert d.index == 1


def test_after_the_target_time_the_index_holds():
    cfg = dataclasses.replace(SMALL, target_time_s=4.0)
    _, d = last(cfg, [(k, float(k), 0.0, 100.0) for k in range(5)])   # no damage at all
    assert d.evaluated and d.index == 6 and d.action == ACTION_HOLD
    assert "target time" in d.reason


def test_no_damage_in_the_window_moves_up_by_the_clip():
    _, d = last(SMALL, [(k, float(k), 0.0, 100.0) for k in range(5)])
    assert d.index == 9 and d.action == ACTION_INCREASE and "no damage" in d.reason


def test_low_activity_holds():
    samples, _ = history_with_ratio(math.exp(2.0), u=10.0)    # 4 x 10 kV^2 < 50 kV^2
    _, d = last(SMALL, samples)
    assert d.evaluated and d.index == 6 and d.action == ACTION_HOLD and "activity" in d.reason


def test_not_adaptive_holds_but_reports():
    samples, rate = history_with_ratio(math.exp(-2.0))
    ctrl, d = last(dataclasses.replace(SMALL, adaptive=False), samples)
    assert d.evaluated and d.index == 6 and ctrl.changes == 0 and "adaptation off" in d.reason
    assert d.damage_rate_per_s == pytest.approx(rate)


def test_missing_samples_use_the_oldest_in_the_window_or_skip():
    samples, rate = history_with_ratio(math.exp(2.0))
    ctrl, d = last(SMALL, [samples[1], samples[4]])       # steps 0, 2, 3 missing
    assert d.evaluated and d.damage_rate_per_s == pytest.approx(rate) and d.index == 8
    ctrl, d = last(SMALL, [(0, 0.0, 0.0, 100.0), (4, 4.0, 0.01, 100.0)])
    assert d.evaluated        # one period over the whole window
    _, d = last(SMALL, [samples[4]])                      # nothing before t_4
    assert not d.evaluated and d.action == ACTION_NONE and "no damage history" in d.reason
    # a sample older than the window does not count
    _, d = last(dataclasses.replace(SMALL, budget_window_steps=2), [samples[0], samples[4]])
    assert not d.evaluated


def test_window_longer_than_the_interval():
    # 8-step window: the damage of steps 0..8, not only 4..8, sets the rate
    samples = [(k, float(k), 0.001 * k if k <= 4 else 0.004 + 0.003 * (k - 4), 100.0)
               for k in range(9)]
    ctrl = BudgetController(dataclasses.replace(SMALL, budget_window_steps=8,
                                                budget_gain=0.01))   # no move: index 6 held
    decisions = [ctrl.update(*s) for s in samples]
    assert decisions[8].damage_rate_per_s == pytest.approx(0.016 / 8)
    short = BudgetController(dataclasses.replace(SMALL, budget_gain=0.01))
    assert [short.update(*s) for s in samples][8].damage_rate_per_s == pytest.approx(0.003)


def test_sensitivity_converts_the_window_to_the_current_index():
    # g = ln 2: one index lower halves the rate.  Index 6 -> 5 at k = 4, after which the
    # damage really grows at half the rate; at k = 8 the 8-step window, converted, says
    # exactly the new rate (unconverted it would say 3/4 of the old one).
    r0 = 1.0 / (4 + math.exp(-1.0) * 96)     # ratio e^-1 at k = 4: one step down
    samples = [(k, float(k), r0 * k if k <= 4 else r0 * 4 + r0 / 2 * (k - 4), 100.0)
               for k in range(9)]
    for g, expected in ((math.log(2.0), r0 / 2), (0.0, 0.75 * r0)):
        cfg = dataclasses.replace(SMALL, budget_window_steps=8, budget_sensitivity=g)
        ctrl = BudgetController(cfg)
        decisions = [ctrl.update(*s) for s in samples]
        assert decisions[4].index == 5
        assert decisions[8].damage_rate_per_s == pytest.approx(expected)


def test_sea_exponent_converts_the_window_to_the_present_sea():
    # q = 2: a sea of half the height gives a quarter of the rate.  Hs 0.2 m over steps 1-4
    # at rate r/4, then Hs 0.4 m over steps 5-8 at rate r: at k = 8 the 8-step window,
    # converted to the present 0.4 m, says exactly r (unconverted: (r/4 * 4 + r * 4) / 8).
    r = 0.002
    samples, j2 = [(0, 0.0, 0.0, 100.0, 0.2)], 0.0
    for k in range(1, 9):
        hs = 0.2 if k <= 4 else 0.4
        j2 += r / 4 if hs == 0.2 else r
        samples.append((k, float(k), j2, 100.0, hs))
    base = dataclasses.replace(SMALL, budget_window_steps=8, budget_gain=0.01)
    for q, expected in ((2.0, r), (0.0, 0.625 * r)):
        ctrl = BudgetController(dataclasses.replace(base, budget_sea_exponent=q))
        decisions = [ctrl.update(*s) for s in samples]
        assert decisions[8].damage_rate_per_s == pytest.approx(expected)
    # a height that is not known (0), now or in the window, leaves that period unconverted
    unknown_now = [*samples[:8], (*samples[8][:4], 0.0)]
    ctrl = BudgetController(dataclasses.replace(base, budget_sea_exponent=2.0))
    assert [ctrl.update(*s) for s in unknown_now][8].damage_rate_per_s \
        == pytest.approx(0.625 * r)
    unknown_then = [(*s[:4], 0.0) if s[0] <= 4 else s for s in samples]
    ctrl = BudgetController(dataclasses.replace(base, budget_sea_exponent=2.0))
    assert [ctrl.update(*s) for s in unknown_then][8].damage_rate_per_s \
        == pytest.approx(0.625 * r)


def test_a_sea_that_rises_inside_the_window_lowers_the_index_at_once():
    # A calm window (Hs 0.25 m, almost no damage) and a rough last quarter (Hs 0.45 m)
    # with the damage rate the budget allows at index 6 there: unconverted the window's
    # rate is a quarter of the allowed one (up by 1 at K = 1); converted with q = 8 it is
    # about the allowed rate (hold).
    f = (0.25 / 0.45) ** 8
    allowed = 1.0 / (94.0 + 6.0 * f)   # = (1 - J2(8)) / 92 with J2(8) = (6 f + 2) allowed
    samples, j2 = [(0, 0.0, 0.0, 100.0, 0.25)], 0.0
    for k in range(1, 9):
        calm = k <= 6
        j2 += allowed * f if calm else allowed
        samples.append((k, float(k), j2, 100.0, 0.25 if calm else 0.45))
    cfg = dataclasses.replace(SMALL, budget_window_steps=8, eval_interval_steps=8)
    _, plain = last(dataclasses.replace(cfg, budget_sea_exponent=0.0), samples)
    _, converted = last(dataclasses.replace(cfg, budget_sea_exponent=8.0), samples)
    assert plain.action == ACTION_INCREASE
    assert converted.action == ACTION_HOLD and converted.index == 6
    assert converted.damage_rate_per_s == pytest.approx(allowed, rel=1e-9)


def test_near_the_end_the_budget_is_spread_over_the_minimum_remaining_time():
    # at t = 96 with 0.04 of 1.0 spent at 0.01/s: 0.96 over 4 s allows 0.24/s (up by the
    # clip); spread over at least 192 s it allows 0.005/s (down: round(ln 0.5) = -1)
    samples = [(k, float(k), 0.01 * (k - 92), 100.0) for k in range(92, 97)]
    _, d = last(SMALL, samples)
    assert d.index == 9 and "allowed 0.24/s" in d.reason
    _, d = last(dataclasses.replace(SMALL, budget_min_remaining_s=192.0), samples)
    assert d.index == 5 and "allowed 0.005/s" in d.reason


def test_reason_names_the_rates_and_the_budget_line():
    samples, _ = history_with_ratio(math.exp(2.0))
    _, d = last(dataclasses.replace(SMALL, t_start_s=-4.0), samples)
    assert d.reason.startswith("increase: rate ") and "allowed" in d.reason
    line = 1.0 * (4.0 + 4.0) / 104.0
    assert f"line {line:.4g}" in d.reason


def test_bad_inputs_leave_the_state_unchanged():
    ctrl = BudgetController(SMALL)
    ctrl.update(0, 0.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="step_index must increase"):
        ctrl.update(0, 0.0, 0.0, 100.0)
    with pytest.raises(ValueError, match="damage"):
        ctrl.update(1, 1.0, math.nan, 100.0)
    for bad in (-0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"sea_hs_m must be .*>= 0 \[m\]"):
            ctrl.update(1, 1.0, 0.0, 100.0, bad)
    assert len(ctrl.history) == 1 and len(ctrl.snapshot().indices) == 1


# ---------------------------------------------------------------- state
def _run(ctrl, samples):
    return [(d.index, d.action, d.damage_rate_per_s) for d in
            (ctrl.update(*s) for s in samples)]


def test_snapshot_restore_continues_identically():
    cfg = dataclasses.replace(SMALL, budget_window_steps=8, budget_sensitivity=0.4,
                              budget_gain=1.5)
    samples, j2 = [], 0.0
    for k in range(30):      # slow (up), fast (down), then uneven damage
        j2 += 0.0005 if k < 9 else 0.06 if k < 17 else [0.002, 0.0, 0.004][k % 3]
        samples.append((k, float(k), j2, 100.0))
    whole = _run(BudgetController(cfg), samples)
    first = BudgetController(cfg)
    head = _run(first, samples[:13])
    state = first.snapshot()
    assert isinstance(state, BudgetState) and len(state.indices) == len(state.samples) == 9
    restored = state_from_dict(json.loads(json.dumps(state.to_dict())))
    assert restored == state
    second = supervisor_from_state(cfg, restored)
    assert isinstance(second, BudgetController)
    assert head + _run(second, samples[13:]) == whole
    assert len({i for i, _, _ in whole}) > 2, "the index should move in this history"


def test_state_keeps_the_sea_state_and_reads_states_saved_without_it():
    ctrl = BudgetController(SMALL)
    for k in range(3):
        ctrl.update(k, float(k), 0.01 * k, 100.0, 0.3 + 0.05 * k)
    data = json.loads(json.dumps(ctrl.snapshot().to_dict()))
    assert [row[4] for row in data["samples"]] == [0.3, 0.35, 0.4]
    assert state_from_dict(data) == ctrl.snapshot()
    old = {**data, "samples": [row[:4] for row in data["samples"]]}   # saved before Hs
    assert [s.sea_hs_m for s in state_from_dict(old).samples] == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match=r"expected \[k, t_s, J2, u_kV2\] or"):
        state_from_dict({**data, "samples": [[0, 0.0, 0.0, 1.0, 0.3, 9.0]]})


def test_restore_from_a_heuristic_state_counts_samples_at_its_index():
    state = ControllerState(index=4, samples=WeightController(
        WeightControllerConfig()).snapshot().samples, evaluations=3, changes=2)
    ctrl = BudgetController.from_state(SMALL, state)
    assert ctrl.index == 4 and ctrl.evaluations == 3 and ctrl.changes == 2
    assert state_from_dict(state.to_dict()) == state      # no indices: the plain state


@pytest.mark.parametrize("data, word", [
    ({"index": 3, "samples": [[0, 0.0, 0.0, 1.0]], "indices": [3, 4]}, "2 indices"),
    ({"index": 3, "samples": [[0, 0.0, 0.0, 1.0]], "indices": ["x"]}, "indices"),
    ({"index": 3, "samples": [[0, 0.0, 0.0, 1.0]], "indices": [99]}, r"1\.\.15"),
])
def test_malformed_state_is_refused(data, word):
    with pytest.raises(ValueError, match=word):
        supervisor_from_state(SMALL, state_from_dict(data))


def test_reconfigure_keeps_index_and_history():
    samples, _ = history_with_ratio(math.exp(2.0))
    ctrl, _ = last(SMALL, samples)
    ctrl.reconfigure(dataclasses.replace(SMALL, budget_gain=3.0, budget_window_steps=2,
                                         eval_interval_steps=2))
    assert ctrl.index == 8 and ctrl.config.budget_gain == 3.0 and len(ctrl.history) == 3
    assert ctrl.snapshot().indices == (6, 6, 6)   # the last three samples, at index 6
    ctrl.reconfigure(dataclasses.replace(SMALL, n_weights=5, initial_index=1))
    assert ctrl.index == 5 and max(ctrl.snapshot().indices) <= 5
    with pytest.raises(ValueError, match="SupervisorConfig"):
        ctrl.reconfigure(WeightControllerConfig())


# ---------------------------------------------------------------- factory and settings
def test_factory_picks_the_rule():
    assert type(make_supervisor(SupervisorConfig())) is WeightController
    assert type(make_supervisor(WeightControllerConfig())) is WeightController
    assert type(make_supervisor(SMALL)) is BudgetController
    with pytest.raises(ValueError, match="SupervisorConfig"):
        BudgetController(WeightControllerConfig())


def test_heuristic_through_the_supervisor_config_is_unchanged():
    base = WeightControllerConfig(eval_interval_steps=4, step_s=1.0, damage_target=1.0,
                                  target_time_s=100.0)
    wide = SupervisorConfig(**base.to_dict(), budget_gain=7.0, budget_window_steps=3)
    rates = [0.002, 0.02, 0.0005, 0.01, 0.03, 0.0, 0.004]
    samples, j2 = [], 0.0
    for k in range(40):
        j2 += rates[k % len(rates)]
        samples.append((k, float(k), j2, 100.0))
    a, b = WeightController(base), make_supervisor(wide)
    assert type(b) is WeightController
    assert [dataclasses.astuple(a.update(*s)) for s in samples] \
        == [dataclasses.astuple(b.update(*s)) for s in samples]


@pytest.mark.parametrize("field, value", [
    ("supervisor", "pid"), ("supervisor", ""), ("t_start_s", math.inf),
    ("budget_aim", 0.0), ("budget_aim", 1.6), ("budget_aim", math.nan),
    ("budget_gain", 0.0), ("budget_gain", -1.0), ("budget_gain", 101.0),
    ("budget_max_step", 0), ("budget_max_step", 1.5), ("budget_max_step", True),
    ("budget_window_steps", 0), ("budget_window_steps", 2.0),
    ("budget_sensitivity", -0.1), ("budget_sensitivity", 11.0),
    ("budget_sensitivity", math.inf), ("budget_min_remaining_s", -1.0),
    ("budget_min_remaining_s", math.nan), ("budget_sea_exponent", -1.0),
    ("budget_sea_exponent", 21.0), ("budget_sea_exponent", math.nan),
    ("budget_max_index", 0), ("budget_max_index", 2.5), ("budget_max_index", True),
])
def test_every_setting_is_validated_by_name(field, value):
    with pytest.raises(ValueError, match=field) as info:
        SupervisorConfig(**{field: value})
    assert repr(value) in str(info.value)


def test_load_config_reads_the_rule_and_gains(tmp_path):
    assert load_config(CONFIG_FILE) == SupervisorConfig()
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    supervisor: budget\n    budget_gain: 2.0\n"
                    "    budget_window_steps: 400\n    topic_prefix: /x\n")
    cfg = load_config(path)
    assert (cfg.supervisor, cfg.budget_gain, cfg.budget_window_steps) == ("budget", 2.0, 400)
    path.write_text("weight_ctrl:\n  ros__parameters:\n    budget_max_step: 0\n")
    with pytest.raises(ValueError, match="budget_max_step"):
        load_config(path)
