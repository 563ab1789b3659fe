"""The budget supervisor wired into the scenario, the offline loop, the case keys and the
node parameters of a run (no processes started)."""

from __future__ import annotations

import pytest

from degwec_experiments.sweep import closed_loop_case
from degwec_experiments.weight_study import adaptive_cases
from degwec_plant.wave_spec import ScenarioError, WaveSpec
from degwec_system import scenario as scenario_module
from degwec_system.closed_loop import make_weight_controller
from degwec_system.node_params import RunOptions, node_parameters
from degwec_system.scenario import Scenario
from degwec_weight_ctrl import budget
from degwec_weight_ctrl.budget import BudgetController, SupervisorConfig
from degwec_weight_ctrl.heuristic import WeightController


def test_the_scenario_knows_the_rules_of_the_supervisor_package():
    assert scenario_module.SUPERVISORS == budget.SUPERVISORS
    assert Scenario().supervisor == "heuristic"
    with pytest.raises(ScenarioError, match="supervisor = 'pid': expected one of heuristic, "
                                            "budget"):
        Scenario(supervisor="pid")
    s = Scenario(adaptive=True, index=6, supervisor="budget")
    assert Scenario.from_dict(s.to_dict()) == s


def test_the_offline_loop_builds_the_rule_of_the_scenario():
    ctrl = make_weight_controller(Scenario(adaptive=True, index=6, supervisor="budget",
                                           t0=40.0, damage_target=0.3))
    assert type(ctrl) is BudgetController
    assert ctrl.config.t_start_s == 40.0 and ctrl.config.damage_target == 0.3
    assert type(make_weight_controller(Scenario(adaptive=True, index=6))) is WeightController
    assert make_weight_controller(Scenario()) is None   # fixed w2: no supervisor


def test_heuristic_cases_keep_their_keys_and_budget_cases_get_their_own():
    heuristic = Scenario(adaptive=True, index=6, duration_s=100.0)
    case = closed_loop_case(heuristic, "h")
    assert "supervisor" not in case.config["scenario"]
    assert closed_loop_case(Scenario(index=3), "f").config["scenario"].keys() \
        == case.config["scenario"].keys()
    budget_case = closed_loop_case(
        Scenario(adaptive=True, index=6, duration_s=100.0, supervisor="budget"), "b")
    assert budget_case.config["scenario"]["supervisor"] == "budget"
    assert budget_case.key != case.key
    # the rule's gains are package defaults, not scenario fields: they are in the key
    settings = budget_case.config["supervisor_settings"]
    assert settings["budget_gain"] == SupervisorConfig().budget_gain
    assert "supervisor_settings" not in case.config
    cases = adaptive_cases([WaveSpec(seed=2)], [0.3], duration_s=100.0, target_time_s=100.0,
                           supervisors=["budget"])
    (only,) = cases.values()
    assert only.config["scenario"]["supervisor"] == "budget" and "budget" in only.label


def test_a_run_gives_the_supervisor_node_its_rule():
    params = node_parameters(Scenario(adaptive=True, index=6, supervisor="budget"),
                             RunOptions(), monitored=False)
    assert params["weight_ctrl"]["supervisor"] == "budget"
    assert node_parameters(Scenario(), RunOptions(), monitored=False)["weight_ctrl"][
        "supervisor"] == "heuristic"
