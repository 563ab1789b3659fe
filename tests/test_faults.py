"""In-process fault injection: what the node system does when its inputs or its solver fail.

Every test builds the nodes in its own Context and executor with its own topic prefix and
asserts the system's answer, not only that nothing crashed:

- faulty forecasts and states (dropped, delayed, duplicated, out of order, NaN/Inf, wrong
  length, stamps off the grid or of another instant) are dropped or waited for, counted, and
  the applied inputs equal the undisturbed offline run bit for bit;
- solver failures (genuine, from an absurd problem; a solver that raises; the iteration and
  time limits) give a counted, published fallback plan and the next solve starts cold;
- a supervisor that dies does not block the lockstep MPC (stale weights, said in its status)
  and a restarted supervisor takes over from its state file;
- the plant clamps every input to its hard bounds whatever a plan says;
- nothing read from a file or a message is evaluated as code, and input sizes are bounded.
"""

from __future__ import annotations

import math
import os
import re
import threading
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from helpers import GatedSolver, spin_until
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import BUSY_STATUS, TIME_LIMIT_STATUS, MpcController
from degwec_mpc.nodes.mpc_node import MpcNode
from degwec_plant.nodes.plant_node import PlantNode
from degwec_plant.nodes.wave_node import WaveNode
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec
from degwec_ros import topics as itf
from degwec_ros.messages import (
    named_values_msg,
    stamp_from_seconds,
    status_values,
    trajectory_msg,
)
from degwec_ros.timegrid import nanoseconds_from_stamp, step_index
from degwec_system.closed_loop import run_closed_loop
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "wave_records_excerpt.csv"
STEP_S = 0.5
HORIZON_S = 10.0
LEVELS = {b"\x00": "OK", b"\x01": "WARN", b"\x02": "ERROR"}


def _prefix(name: str) -> str:
    return f"/flt_{name}_{os.getpid()}"


def _params(**values) -> list[Parameter]:
    return [Parameter(name, value=value) for name, value in values.items()]


class Probe:
    """Collects the costs (applied input per instant) and the MPC status of a system."""

    def __init__(self, node: Node, prefix: str) -> None:
        self.u_applied: dict[int, float] = {}
        self.mpc_status: list[tuple[str, str, dict[str, str]]] = []
        self.plant_status: list[dict[str, str]] = []
        self.plans: dict[int, list[float]] = {}
        t = lambda name: itf.topic(prefix, name)  # noqa: E731
        node.create_subscription(JointState, t(itf.TOPIC_COSTS), self._on_costs,
                                 itf.STREAM)
        node.create_subscription(DiagnosticArray, t(itf.TOPIC_MPC_STATUS), self._on_mpc,
                                 itf.STATUS)
        node.create_subscription(DiagnosticArray, t(itf.TOPIC_PLANT_STATUS),
                                 lambda m: self.plant_status.append(status_values(m)),
                                 itf.STATUS)
        node.create_subscription(JointTrajectory, t(itf.TOPIC_PLAN), self._on_plan,
                                 itf.STREAM)

    def _on_costs(self, msg: JointState) -> None:
        k = step_index(msg.header.stamp, 0.0, STEP_S)
        self.u_applied[k] = float(msg.position[itf.COST_JOINT_NAMES.index("u_applied_kV2")])

    def _on_mpc(self, msg: DiagnosticArray) -> None:
        status = msg.status[0]
        self.mpc_status.append((LEVELS[bytes(status.level)], status.message,
                                status_values(msg)))

    def _on_plan(self, msg: JointTrajectory) -> None:
        k = step_index(msg.header.stamp, 0.0, STEP_S)
        self.plans[k] = [p.positions[0] for p in msg.points]

    def applied(self, n_steps: int) -> list[float]:
        """Input at the end of each period 0..n-1 (as the offline trace's u_kV2)."""
        return [self.u_applied[k] for k in range(1, n_steps + 1)]

    def solve_status(self, k: int) -> tuple[str, str, dict[str, str]]:
        """The first status of the solve of instant k."""
        return next(s for s in self.mpc_status
                    if s[2].get("step_index") == str(k) and "reason" not in s[2])


def _sea(scenario: Scenario) -> dict:
    return {"wave_seed": scenario.wave.seed, "wave_record": scenario.wave.record,
            "wave_column": scenario.wave.column}


def _system(context, executor, scenario: Scenario, prefix: str, *, wave_prefix: str = "",
            plant: dict | None = None, mpc: dict | None = None, controller=None,
            weight_ctrl: dict | None = None, n_state_readers: int = 2):
    """plant + wave + mpc + weight_ctrl + probe node under ``prefix`` (the wave may sit
    behind a relay on ``wave_prefix``)."""
    sea = _sea(scenario)
    nodes = {}
    nodes["probe_node"] = Node("probe", context=context)
    nodes["probe"] = Probe(nodes["probe_node"], prefix)
    nodes["plant"] = PlantNode(context=context, parameter_overrides=_params(
        topic_prefix=prefix, duration_s=scenario.duration_s, plant_mode=scenario.plant,
        step_s=scenario.step_s, min_state_subscribers=n_state_readers,
        min_costs_subscribers=2, min_clock_subscribers=3, **sea, **(plant or {})))
    nodes["wave"] = WaveNode(context=context, parameter_overrides=_params(
        topic_prefix=wave_prefix or prefix, horizon_s=scenario.horizon_s,
        step_s=scenario.step_s, use_sim_time=True, **sea))
    nodes["mpc"] = MpcNode(controller=controller, context=context, parameter_overrides=_params(
        topic_prefix=prefix, horizon_s=scenario.horizon_s, step_s=scenario.step_s,
        default_w2=scenario.w2, use_sim_time=True, **(mpc or {})))
    nodes["weight_ctrl"] = _weight_ctrl(context, scenario, prefix, **(weight_ctrl or {}))
    for name, node in nodes.items():
        if name != "probe":
            executor.add_node(node)
    return nodes


def _weight_ctrl(context, scenario: Scenario, prefix: str, **extra) -> WeightCtrlNode:
    return WeightCtrlNode(context=context, parameter_overrides=_params(
        topic_prefix=prefix, initial_index=max(scenario.index, 1), adaptive=scenario.adaptive,
        eval_interval_steps=scenario.eval_interval_steps, step_s=scenario.step_s,
        damage_target=scenario.damage_target, target_time_s=scenario.target_time_s,
        fixed_w2=scenario.w2 if scenario.index == 0 else -1.0, use_sim_time=True, **extra))


def _finish(nodes, executor, n_steps: int, timeout_s: float = 120.0) -> None:
    assert spin_until(executor, lambda: nodes["plant"].finished, timeout_s), \
        (nodes["plant"].counters, nodes["mpc"].counters)
    assert spin_until(executor, lambda: len(nodes["probe"].u_applied) >= n_steps + 1, 10.0)


# ------------------------------------------------------------------------------------------
# Faulty forecasts and states
# ------------------------------------------------------------------------------------------

class FaultyRelay:
    """Sits between the plant/MPC (``prefix``) and the wave node (``raw``) and disturbs the
    forecast stream, and injects malformed states next to the real ones.

    Each fault hits the first forecast of its instant only; the plant's state resend makes
    the wave node publish that instant's forecast again.
    """

    def __init__(self, node: Node, prefix: str, raw: str, step_s: float, n: int) -> None:
        self.node, self.step_s, self.n = node, step_s, n
        self.to_wave = node.create_publisher(JointState, itf.topic(raw, itf.TOPIC_STATE),
                                             itf.STREAM)
        self.forecast = node.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_FORECAST), itf.STREAM)
        self.state = node.create_publisher(JointState, itf.topic(prefix, itf.TOPIC_STATE),
                                           itf.STREAM)
        node.create_subscription(JointState, itf.topic(prefix, itf.TOPIC_STATE),
                                 self._on_state, itf.STREAM)
        node.create_subscription(JointTrajectory, itf.topic(raw, itf.TOPIC_FORECAST),
                                 self._on_forecast, itf.STREAM)
        self.seen: dict[int, int] = {}
        self.stored: dict[int, JointTrajectory] = {}
        self.injected_states: set[int] = set()
        self.done: list[str] = []
        self._delayed: list[JointTrajectory] = []
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = None

    # the state goes to the wave node unchanged; some instants get a bad twin on the bus
    def _on_state(self, msg: JointState) -> None:
        try:
            k = step_index(msg.header.stamp, 0.0, self.step_s)
        except Exception:  # noqa: BLE001 - our own off-grid injection
            return
        if not all(math.isfinite(v) for v in msg.position) or len(msg.position) != 6:
            return  # one of ours
        self.to_wave.publish(msg)
        if k in self.injected_states:
            return
        self.injected_states.add(k)
        good = list(msg.position)
        bad = {3: [math.nan] + good[1:], 5: good[:2] + [math.inf] + good[3:],
               7: None, 9: None, 11: None}.get(k, "none")
        if bad == "none":
            return
        if k == 11:  # the stamp of an instant solved long ago, other values
            self.state.publish(named_values_msg(stamp_from_seconds((k - 2) * self.step_s),
                                                itf.STATE_JOINT_NAMES,
                                                [2.0 * v for v in good]))
            self.done.append("state of an old instant")
        elif k == 7:  # wrong length
            wrong = named_values_msg(msg.header.stamp, itf.STATE_JOINT_NAMES, good)
            wrong.position = good[:4]
            self.state.publish(wrong)
            self.done.append("state wrong length")
        elif k == 9:  # stamp off the sampling grid
            self.state.publish(named_values_msg(stamp_from_seconds(k * self.step_s + 0.123),
                                                itf.STATE_JOINT_NAMES, good))
            self.done.append("state off grid")
        else:
            self.state.publish(named_values_msg(msg.header.stamp, itf.STATE_JOINT_NAMES, bad))
            self.done.append(f"state non-finite at {k}")

    def _on_forecast(self, msg: JointTrajectory) -> None:
        k = step_index(msg.header.stamp, 0.0, self.step_s)
        copy = self.seen.get(k, 0)
        self.seen[k] = copy + 1
        self.stored.setdefault(k, msg)
        if copy > 0:
            self.forecast.publish(msg)
            return
        effort = [p.effort[0] for p in msg.points]
        if k == 2:
            self.done.append("forecast dropped")
            return
        if k == 4:
            self.forecast.publish(msg)
            self.forecast.publish(msg)
            self.done.append("forecast duplicated")
            return
        if k == 6:
            self._delayed.append(msg)
            self._timer = self.node.create_timer(0.1, self._release, clock=self._steady)
            self.done.append("forecast delayed")
            return
        if k == 8:
            self.forecast.publish(self.stored[7])  # an old instant arrives late
            self.forecast.publish(msg)
            self.done.append("forecast out of order")
            return
        if k == 10:
            # This instant's forecast first arrives with the previous instant's stamp
            # (stamps disagree): it does not pair with the state, the MPC waits.
            self.forecast.publish(trajectory_msg(stamp_from_seconds((k - 1) * self.step_s),
                                                 [itf.EXCITATION_JOINT], self.step_s,
                                                 effort, field="effort"))
            self._delayed.append(msg)
            self._release_timer = self.node.create_timer(0.1, self._release_late,
                                                         clock=self._steady)
            self.done.append("forecast with another instant's stamp")
            return
        if k == 12:
            self.forecast.publish(trajectory_msg(msg.header.stamp, [itf.EXCITATION_JOINT],
                                                 self.step_s, [math.nan] + effort[1:],
                                                 field="effort"))
            self.forecast.publish(msg)
            self.done.append("forecast NaN")
            return
        if k == 14:
            self.forecast.publish(trajectory_msg(msg.header.stamp, [itf.EXCITATION_JOINT],
                                                 self.step_s, effort[:3], field="effort"))
            self.forecast.publish(msg)
            self.done.append("forecast short")
            return
        if k == 16:
            self.forecast.publish(trajectory_msg(
                stamp_from_seconds(k * self.step_s + 0.2), [itf.EXCITATION_JOINT],
                self.step_s, effort, field="effort"))
            self.forecast.publish(msg)
            self.done.append("forecast off grid")
            return
        self.forecast.publish(msg)

    def _release_late(self) -> None:
        self._release_timer.cancel()
        self._release()

    def _release(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        while self._delayed:
            self.forecast.publish(self._delayed.pop(0))


def test_faulty_forecasts_and_states_are_dropped_or_awaited_and_the_result_is_unchanged(
        ros_context, executor):
    prefix = _prefix("stream")
    raw = prefix + "_raw"
    scenario = Scenario(duration_s=10.0, horizon_s=HORIZON_S, plant="nominal", w2=0.4)
    n = int(HORIZON_S / STEP_S)
    relay_node = Node("faulty_relay", context=ros_context)
    relay = FaultyRelay(relay_node, prefix, raw, STEP_S, n)
    executor.add_node(relay_node)
    # The plant's state readers are the MPC and the relay (the wave node sits behind it).
    nodes = _system(ros_context, executor, scenario, prefix, wave_prefix=raw,
                    plant={"resend_after_s": 0.3, "plan_timeout_s": 60.0},
                    n_state_readers=2)
    assert spin_until(executor, lambda: relay.to_wave.get_subscription_count() > 0
                      and relay.forecast.get_subscription_count() > 0, 10.0)
    _finish(nodes, executor, scenario.n_steps)

    offline = run_closed_loop(scenario)
    probe, mpc, plant = nodes["probe"], nodes["mpc"], nodes["plant"]
    assert len(relay.done) == 13, relay.done
    # Same inputs as the undisturbed run, bit for bit: the data eventually arrived.
    np.testing.assert_array_equal(probe.applied(scenario.n_steps), offline.applied_inputs)
    # Each instant was solved exactly once; nothing fell back; the plant never gave up.
    assert mpc.counters["solves"] == scenario.n_steps
    assert mpc.counters["fallbacks"] == 0 and plant.counters["safe_input_steps"] == 0
    # Dropped (counted): NaN, Inf, wrong length, off-grid states; NaN, short, off-grid
    # forecasts.  The dropped forecast was waited for (the plant resent the state).
    assert mpc.counters["dropped_states"] >= 5, mpc.counters
    assert mpc.counters["dropped_forecasts"] >= 3, mpc.counters
    assert plant.counters["state_resends"] >= 1
    # The drops are published as WARN statuses with the reason.
    reasons = [s[2]["reason"] for s in probe.mpc_status if "reason" in s[2]]
    assert all(s[0] == "WARN" for s in probe.mpc_status if "reason" in s[2])
    assert any("non-finite" in r for r in reasons), reasons
    assert any("sampling grid" in r for r in reasons), reasons
    assert any("older than the last solved" in r for r in reasons), reasons
    assert any("points: expected at least" in r for r in reasons), reasons


# ------------------------------------------------------------------------------------------
# Solver failures
# ------------------------------------------------------------------------------------------

class SabotagedController:
    """A real MpcController whose chosen solves fail for real or raise.

    ``mode[i]``: ``"absurd"`` hands solve i a forecast scaled by 1e24 (the interior-point
    solver genuinely fails on it), ``"raise"`` raises instead of returning.
    """

    def __init__(self, real: MpcController, modes: dict[int, str]) -> None:
        self.real, self.modes = real, modes
        self.n, self.params, self.build_time_s = real.n, real.params, real.build_time_s
        self.inputs: list[tuple] = []
        self.results: list = []
        self.resets = 0

    def solve(self, x0, u0, forecast, weights):
        i = len(self.inputs)
        self.inputs.append((np.array(x0), float(u0), np.array(forecast), tuple(weights)))
        mode = self.modes.get(i)
        if mode == "raise":
            self.results.append(None)
            raise RuntimeError("injected solver crash")
        if mode == "absurd":
            forecast = np.asarray(forecast) * 1e24
        sol = self.real.solve(x0, u0, forecast, weights)
        self.results.append(sol)
        return sol

    def predict(self, x0, u, forecast):
        return self.real.predict(x0, u, forecast)

    def reset(self) -> None:
        self.resets += 1
        self.real.reset()


#: The sabotaged solves use IPOPT: it gives up on the absurd problem within a few iterations.
IPOPT = MpcConfig(horizon_s=HORIZON_S, step_s=STEP_S, solver="ipopt")


def _cold_solution(inputs):
    return MpcController(default_params(), IPOPT).solve(*inputs)


@pytest.mark.parametrize("mode", ["absurd", "raise"])
def test_failed_solve_publishes_a_counted_fallback_and_the_next_solve_is_cold(
        ros_context, executor, mode):
    prefix = _prefix(f"solver_{mode}")
    scenario = Scenario(duration_s=6.0, horizon_s=HORIZON_S, plant="nominal", w2=0.4)
    fail_at = 5
    controller = SabotagedController(MpcController(default_params(), IPOPT), {fail_at: mode})
    nodes = _system(ros_context, executor, scenario, prefix, controller=controller)
    _finish(nodes, executor, scenario.n_steps)
    probe, mpc, plant = nodes["probe"], nodes["mpc"], nodes["plant"]

    # Counted and published: WARN with the fallback kind "shifted" (a previous plan existed).
    assert mpc.counters["failures"] == 1 and mpc.counters["fallbacks"] == 1, mpc.counters
    level, message, values = probe.solve_status(fail_at)
    assert level == "WARN" and message == "fallback: shifted", (level, message)
    assert values["fallback"] == "shifted" and values["success"] == "false"
    if mode == "raise":
        assert values["status"] == "exception: RuntimeError"
        assert mpc.counters["solver_exceptions"] == 1 and controller.resets == 1
    else:
        assert values["status"] not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    # The fallback plan is the previous plan shifted by one step, and the plant applied it.
    previous, fallback = probe.plans[fail_at - 1], probe.plans[fail_at]
    assert fallback[1:-1] == pytest.approx(previous[2:], abs=1e-3)
    assert probe.u_applied[fail_at + 1] == pytest.approx(min(max(fallback[1], 0.0), 1089.0))
    assert plant.counters["safe_input_steps"] == 0 and plant.step_count == scenario.n_steps
    # The next solve starts cleanly: it equals a cold solve of a fresh controller.
    nxt = controller.results[fail_at + 1]
    assert nxt.success
    cold = _cold_solution(controller.inputs[fail_at + 1])
    np.testing.assert_allclose(nxt.u, cold.u, rtol=0, atol=1e-9)
    assert nxt.iterations == cold.iterations
    later = probe.solve_status(fail_at + 1)
    assert later[0] == "OK" and later[2]["fallback"] == "none"


def test_failures_in_a_row_follow_the_last_fresh_plan(ros_context, executor):
    """The controller fails at k = 4 and 5 and raises at k = 6: every fallback is the plan of
    k = 3 shifted by the steps since it (one rule, degwec_mpc.fallback), not the zero plan."""
    prefix = _prefix("solver_in_a_row")
    scenario = Scenario(duration_s=5.0, horizon_s=HORIZON_S, plant="nominal", w2=0.4)
    fresh_at = 3
    controller = SabotagedController(MpcController(default_params(), IPOPT),
                                     {fresh_at + 1: "absurd", fresh_at + 2: "absurd",
                                      fresh_at + 3: "raise"})
    nodes = _system(ros_context, executor, scenario, prefix, controller=controller)
    _finish(nodes, executor, scenario.n_steps)
    probe, mpc = nodes["probe"], nodes["mpc"]
    assert mpc.counters["failures"] == 3 and mpc.counters["solver_exceptions"] == 1
    # (IPOPT relaxes its bounds slightly: a fallback plan is clipped to [0, u_max])
    fresh = np.clip(probe.plans[fresh_at], 0.0, default_params().u_max).tolist()
    for m in (1, 2, 3):
        level, message, values = probe.solve_status(fresh_at + m)
        assert (level, message, values["fallback"]) == ("WARN", "fallback: shifted", "shifted")
        plan = probe.plans[fresh_at + m]
        assert plan[1:] == pytest.approx(fresh[m + 1:] + [fresh[-1]] * m, abs=1e-6), m
    assert probe.solve_status(fresh_at + 4)[0] == "OK"


@pytest.mark.parametrize("name", ["max_iter", "max_cpu_time_s", "time_limit_s"])
def test_solver_limits_give_zero_fallback_plans_and_the_loop_goes_on(ros_context, executor,
                                                                      name):
    prefix = _prefix(f"limit_{name}")
    controller = None
    mpc_params = {}
    gate = threading.Event()
    if name == "time_limit_s":
        # The default solver (fatrop, no limit of its own) hangs: the wall-time limit.
        horizon = HORIZON_S
        controller = MpcController(default_params(), MpcConfig(
            horizon_s=horizon, step_s=STEP_S, time_limit_s=0.05))
        controller._warm = GatedSolver(controller._warm, gate)
        controller._cold = GatedSolver(controller._cold, gate)
    elif name == "max_iter":
        # The node's own controller (default solver) with the node's iteration limit.
        horizon = HORIZON_S
        mpc_params = {"max_iter": 1}
    else:
        # The CPU-time limit is an IPOPT option; a 20 s horizon makes a cold solve take
        # well over a millisecond of CPU time.
        horizon = 20.0
        controller = MpcController(default_params(), MpcConfig(
            horizon_s=horizon, step_s=STEP_S, solver="ipopt", max_cpu_time_s=1e-3))
    scenario = Scenario(duration_s=3.0, horizon_s=horizon, plant="nominal", w2=0.4)
    nodes = _system(ros_context, executor, scenario, prefix, mpc=mpc_params,
                    controller=controller)
    try:
        _finish(nodes, executor, scenario.n_steps)
    finally:
        gate.set()  # let a hung solve end
    probe, mpc, plant = nodes["probe"], nodes["mpc"], nodes["plant"]
    failed = [probe.solve_status(k) for k in range(scenario.n_steps)
              if probe.solve_status(k)[2]["success"] == "false"]
    assert failed, "the limit should make solves fail"
    # (+ 1: the MPC may also have answered the state of the final instant already)
    assert mpc.counters["fallbacks"] == mpc.counters["failures"]
    assert mpc.counters["failures"] in (len(failed), len(failed) + 1)
    for level, _message, values in failed:
        if name == "max_cpu_time_s":
            assert values["status"] == "Maximum_CpuTime_Exceeded"
        if name == "time_limit_s":
            # the first solve hits the limit; while it hangs every later step is answered
            # at once with the fallback
            assert values["status"] in (TIME_LIMIT_STATUS, BUSY_STATUS)
            assert values["time_limit_hits"] == "1"
        # The last fresh plan shifted (a WARN), or the zero plan (an ERROR) when there is none.
        assert (level, values["fallback"]) in (("ERROR", "zero"), ("WARN", "shifted"))
    if name in ("max_iter", "time_limit_s"):
        assert len(failed) == scenario.n_steps
        assert all(level == "ERROR" for level, _, _ in failed)
        assert probe.applied(scenario.n_steps) == [0.0] * scenario.n_steps
    assert plant.step_count == scenario.n_steps and plant.counters["safe_input_steps"] == 0


# ------------------------------------------------------------------------------------------
# The supervisor dies and comes back
# ------------------------------------------------------------------------------------------

def test_dead_supervisor_does_not_block_the_mpc_and_a_restart_resumes_its_state(
        ros_context, executor, tmp_path):
    prefix = _prefix("supervisor")
    state_file = tmp_path / "weight_ctrl_state.json"
    # Seed 4 with a small budget: the index falls from 15 within the first 50 s.
    scenario = Scenario(duration_s=60.0, horizon_s=HORIZON_S, plant="nominal", index=15,
                        adaptive=True, damage_target=1e-3, target_time_s=100.0,
                        eval_every_s=2.5,
                        wave=WaveSpec(record=str(EXCERPT), column="seed_4_Nm"))
    nodes = _system(ros_context, executor, scenario, prefix,
                    mpc={"weights_timeout_s": 0.3},
                    weight_ctrl={"state_file": str(state_file)})
    plant, mpc, probe = nodes["plant"], nodes["mpc"], nodes["probe"]
    supervisor = nodes["weight_ctrl"]
    assert spin_until(executor, lambda: supervisor._controller.changes >= 1, 120.0)
    # Kill it right after an evaluation (the state file holds what it decided).
    evaluations = supervisor._controller.evaluations
    assert spin_until(executor,
                      lambda: supervisor._controller.evaluations > evaluations, 60.0)
    index_at_death = supervisor._controller.index
    w2_at_death = supervisor._controller.weights[1]
    evaluations_at_death = supervisor._controller.evaluations
    executor.remove_node(supervisor)
    supervisor.destroy_node()
    k_death = plant.step_count

    # The MPC waits weights_timeout_s once, then solves with the last weights and says so.
    assert spin_until(executor, lambda: mpc.counters["stale_weight_solves"] >= 5, 60.0), \
        mpc.counters
    stale = [s for s in probe.mpc_status if s[2].get("weights_stale") == "true"]
    assert stale and all(s[0] in ("WARN", "ERROR") for s in stale)
    assert all("stale weights" in s[1] for s in stale)
    assert plant.counters["safe_input_steps"] == 0, "the MPC must answer before the plant"
    assert all(float(s[2]["w2"]) == pytest.approx(w2_at_death, rel=1e-12) for s in stale)

    # A new supervisor with the same state file takes over where the old one stood.
    restarted = _weight_ctrl(ros_context, scenario, prefix, state_file=str(state_file))
    assert restarted._controller.index == index_at_death
    assert restarted._controller.evaluations == evaluations_at_death
    assert restarted._controller.last_step_index is not None
    assert restarted._controller.last_step_index < plant.step_count
    executor.add_node(restarted)
    stale_before = None

    def resumed() -> bool:
        nonlocal stale_before
        if mpc._supervisor_silent:
            return False
        stale_before = mpc.counters["stale_weight_solves"]
        return True

    assert spin_until(executor, resumed, 30.0)
    _finish(nodes, executor, scenario.n_steps)
    # Once the supervisor is back the MPC waits for its weights again: no more stale solves.
    assert mpc.counters["stale_weight_solves"] <= stale_before + 1
    assert restarted._controller.evaluations > evaluations_at_death
    assert plant.counters["safe_input_steps"] == 0 and k_death < scenario.n_steps


# ------------------------------------------------------------------------------------------
# Safety: hard input bounds at the plant
# ------------------------------------------------------------------------------------------

def test_plant_clamps_every_plan_to_the_hard_bounds(ros_context, executor):
    prefix = _prefix("clamp")
    plant = PlantNode(context=ros_context, parameter_overrides=_params(
        topic_prefix=prefix, duration_s=10.0, plant_mode="nominal", min_state_subscribers=1,
        min_costs_subscribers=1, plan_timeout_s=0.5, resend_after_s=0.2))
    node = Node("bad_planner", context=ros_context)
    plan_pub = node.create_publisher(JointTrajectory, itf.topic(prefix, itf.TOPIC_PLAN),
                                     itf.STREAM)
    applied: dict[int, float] = {}
    states: list[int] = []
    node.create_subscription(
        JointState, itf.topic(prefix, itf.TOPIC_COSTS),
        lambda m: applied.__setitem__(step_index(m.header.stamp, 0.0, STEP_S),
                                      m.position[3]), itf.STREAM)
    node.create_subscription(JointState, itf.topic(prefix, itf.TOPIC_STATE),
                             lambda m: states.append(nanoseconds_from_stamp(m.header.stamp)),
                             itf.STREAM)
    for n in (plant, node):
        executor.add_node(n)
    u_max = default_params().u_max
    # (planned u[1], expected applied u, how the plant gets there)
    cases = [(5000.0, u_max), (-10.0, 0.0), (math.nan, 0.0), (math.inf, 0.0), (700.0, 700.0),
             (-math.inf, 0.0)]
    for k, (asked, expected) in enumerate(cases):
        assert spin_until(executor, lambda k=k: plant.step_count == k and k in applied, 20.0)
        plan_pub.publish(trajectory_msg(stamp_from_seconds(k * STEP_S), [itf.INPUT_JOINT],
                                        STEP_S, [applied[k], asked, asked]))
        assert spin_until(executor, lambda k=k: k + 1 in applied, 20.0)
        assert applied[k + 1] == expected, (asked, applied[k + 1])
        assert plant._sim.u == expected
    # Non-finite plans were dropped as malformed; the plant applied the safe input instead.
    assert plant.counters["plans_malformed"] == 3
    assert plant.counters["safe_input_steps"] == 3
    assert plant.counters["plans_used"] == 3


# ------------------------------------------------------------------------------------------
# Nothing is evaluated as code; sizes are bounded
# ------------------------------------------------------------------------------------------

_UNSAFE = {
    # yaml.load only with the parameter module's safe loader (checked below)
    "yaml.load(": re.compile(r"\byaml\.(unsafe_load|full_load)\(|"
                             r"\byaml\.load\((?![^)]*Loader=_SAFE_LOADER\))"),
    "yaml Loader": re.compile(r"Loader\s*=\s*yaml\.(Loader|UnsafeLoader|FullLoader)"),
    "eval(": re.compile(r"(?<![\w.])eval\("),
    "exec(": re.compile(r"(?<![\w.])exec\("),
    "pickle": re.compile(r"\b(c?pickle|marshal|shelve|dill)\b"),
    "allow_pickle": re.compile(r"allow_pickle\s*=\s*True"),
}


def _code_files():
    for folder in ("src", "bench", "tools"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if "egg-info" in str(path) or "__pycache__" in path.parts:
                continue
            yield path


def test_nothing_read_from_a_file_or_message_is_evaluated_as_code():
    files = list(_code_files())
    assert len(files) > 20
    found = []
    for path in files:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            for what, pattern in _UNSAFE.items():
                if pattern.search(code):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {what}: {line.strip()}")
    assert not found, "\n".join(found)
    # The only PyYAML entry points in use are the safe ones.
    used = set()
    for path in files:
        used |= set(re.findall(r"\byaml\.([A-Za-z_]+)", path.read_text(encoding="utf-8")))
    assert "safe_load" in used
    assert used <= {"safe_load", "safe_load_all", "safe_dump", "safe_dump_all", "YAMLError",
                    "SafeLoader", "SafeDumper", "CSafeLoader", "load"}, used
    import yaml

    from degwec_plant.params import _SAFE_LOADER

    assert _SAFE_LOADER in (getattr(yaml, "CSafeLoader", None), yaml.SafeLoader)
    assert issubclass(_SAFE_LOADER, yaml.constructor.SafeConstructor)
    assert not issubclass(_SAFE_LOADER, yaml.constructor.FullConstructor)


def test_yaml_tags_that_would_run_code_are_refused(tmp_path):
    from degwec_plant.params import ParameterError, load_params

    evil = tmp_path / "evil.yaml"
    evil.write_text("flap: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ParameterError, match="malformed YAML"):
        load_params(evil)


def test_file_size_limits_are_enforced(tmp_path):
    from degwec_plant import params as params_module
    from degwec_plant.params import ParameterError, load_params
    from degwec_plant.wave_records import RecordFormatError, WaveRecord

    big = tmp_path / "big.yaml"
    big.write_text("#" * (params_module.MAX_PARAM_FILE_BYTES + 1))
    with pytest.raises(ParameterError, match="bytes: expected at most"):
        load_params(big)
    record = tmp_path / "record.csv"
    record.write_text("time_s,d_Nm\n" + "".join(f"{i * 0.1},{i}\n" for i in range(100)))
    assert WaveRecord.from_csv(record, "d_Nm").t_end == pytest.approx(9.9)
    with pytest.raises(RecordFormatError, match="bytes: expected at most"):
        WaveRecord.from_csv(record, "d_Nm", max_bytes=100)
