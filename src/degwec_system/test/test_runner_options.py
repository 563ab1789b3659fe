"""What the runner hands the nodes: the MPC's solve time limit per time mode; a bad
realtime factor is refused."""

from __future__ import annotations

import math

import pytest

from degwec_system.node_params import RunOptions, check_run, node_commands
from degwec_system.scenario import Scenario


def _mpc_parameter(options: RunOptions, name: str):
    command = node_commands(Scenario(duration_s=10.0), options)["mpc"]
    values = [command[i + 1].split(":=", 1)[1] for i, arg in enumerate(command[:-1])
              if arg == "-p" and command[i + 1].startswith(name + ":=")]
    return values[0] if values else None


def test_lockstep_solves_without_a_wall_time_limit_and_realtime_keeps_the_nodes_default():
    assert _mpc_parameter(RunOptions(), "solve_time_limit_s") == "0.0"
    assert _mpc_parameter(RunOptions(realtime_factor=10.0), "solve_time_limit_s") is None


@pytest.mark.parametrize("options", [RunOptions(solve_time_limit_s=1.5),
                                     RunOptions(realtime_factor=1.0, solve_time_limit_s=1.5)])
def test_an_explicit_limit_is_passed_on(options):
    assert _mpc_parameter(options, "solve_time_limit_s") == "1.5"


@pytest.mark.parametrize(("limit", "match"), [
    (-1.0, "solve_time_limit_s = -1.0: expected a finite number of seconds >= 0"),
    (math.nan, "solve_time_limit_s = nan: expected a finite number of seconds >= 0"),
    (10.0, r"solve_time_limit_s = 10.0: expected less than the plan timeout "
           r"\(plan_timeout_s = 10.0\)"),
])
def test_a_bad_limit_is_refused(limit, match):
    with pytest.raises(ValueError, match=match):
        node_commands(Scenario(duration_s=10.0), RunOptions(solve_time_limit_s=limit))


@pytest.mark.parametrize("factor", [-1.0, math.nan])
def test_the_runner_refuses_a_bad_realtime_factor_too(factor):
    with pytest.raises(ValueError, match="expected a factor > 0"):
        check_run(Scenario(duration_s=1.0), RunOptions(realtime_factor=factor))
