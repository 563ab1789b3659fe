"""``weight_ctrl`` node: the supervisor that moves the MPC's weight index so that the damage
reaches its budget at the target time (the rule, parameter ``supervisor``: the paper's
:mod:`.heuristic` or the :mod:`.budget` law).

The node is thin glue: it converts ``plant/costs`` messages into calls of
:meth:`~degwec_weight_ctrl.heuristic.WeightController.update` and publishes the result.

Topics (absolute names under the read-only parameter ``topic_prefix``, default ``/degwec``)
-------------------------------------------------------------------------------------------
``plant/costs`` (sensor_msgs/JointState, ``STREAM``) in
    ``position`` laid out as ``COST_JOINT_NAMES``; ``header.stamp`` = sim time ``t_k`` of the
    state after ``k`` steps: ``t_k = t_start_s + k * step_s``
    (:func:`degwec_ros.timegrid.step_index`); the rule gets that ``t_k``.
    The damage is ``J2``, the activity sample is ``u_applied_kV2`` (the input at the end
    of the last period, i.e. the sample the MPC applied at ``t_k``) and the sea state is
    ``sea_Hs_m`` (significant wave height at ``t_k``, 0 = not known; the budget rule's input).
``weight_ctrl/weights`` (sensor_msgs/JointState, ``WEIGHTS``) out
    ``name = [w1, w2]``, ``position = [w1, w2]``, ``header.stamp`` = the costs stamp.
``weight_ctrl/index`` (std_msgs/Int32, ``LATCHED``) out
    The 1-based weight index.
``weight_ctrl/status`` (diagnostic_msgs/DiagnosticArray, ``STATUS``) out
    Index, weights, predicted damage, last decision, counters, dropped messages.

The weights are published for every accepted costs message, so that a lockstep MPC can wait
for the decision that belongs to its step.  Where the rule cannot change the index at the
next step (every step that is no evaluation step, and always in fixed mode), the weights of
``t_(k+1)`` are known already and are published right away as well, stamped ``t_(k+1)``: the
MPC then finds them waiting and only waits for the supervisor at evaluation steps.  (A live
change of ``eval_interval_steps`` therefore takes effect from the first step not announced
yet.)  The index is published when it changes, the status at evaluations, changes, drops
and every ``status_every_steps`` steps.  At start-up the initial weights are published
once with stamp 0 (or the stamp of the last restored sample), so a late joiner has a value.
A costs message whose stamp is valid but whose content is malformed is dropped (throttled
warning, counted) and the unchanged weights are published with its stamp, so that a lockstep
MPC is not blocked by one bad message.  Messages with a stamp that is not increasing or not on
the step grid are dropped without an answer.

The node takes every time it decides on from message stamps; only its once-a-second report
on ``/diagnostics`` runs on the wall clock.  Run it with ``use_sim_time:=true`` like every
node of the system (log stamps then follow ``/clock``).

With ``fixed_w2`` set, the weights are ``(1 - fixed_w2, fixed_w2)`` with index 0 and the
index rule does not run (the node behaves as with ``adaptive`` false, whatever ``adaptive``
says; a live change of ``adaptive`` to true is refused); the log and the status name the
weights really published.

Parameters
----------
See :data:`PARAMS` (names, defaults, descriptions, ranges); the settings of the rules carry
the field names of :class:`~degwec_weight_ctrl.budget.SupervisorConfig`.  Changes at
run time are validated as a whole configuration and refused with the reason; the rule, the
weight set, the initial index, the step, the time origin, the topic prefix and the state file
are read-only.

With ``state_file`` set, the node restores the controller (index and recent damage history)
from that JSON file at start if it exists, and rewrites it atomically after every evaluation,
so a restarted supervisor takes over where the previous one stood.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32

from degwec_ros.diagnostics import NodeDiagnostics, system_hardware_id
from degwec_ros.messages import (
    MessageError,
    header_stamp_ns,
    named_values_bytes,
    parse_costs_bytes,
    status_bytes,
)
from degwec_ros.node_main import run_node
from degwec_ros.params import FINAL_STEP, ParamSpec, check_change, declare_all
from degwec_ros.timegrid import (
    OffGridError,
    grid_seconds,
    nanoseconds_from_seconds,
    seconds_from_nanoseconds,
    step_index,
)
from degwec_ros.topics import (
    COST_JOINT_NAMES,
    DEFAULT_NAMESPACE,
    LATCHED,
    STATUS,
    STREAM,
    TOPIC_COSTS,
    TOPIC_WEIGHT_INDEX,
    TOPIC_WEIGHT_STATUS,
    TOPIC_WEIGHTS,
    WEIGHT_JOINT_NAMES,
    WEIGHTS,
    topic,
)
from degwec_weight_ctrl.budget import (
    SUPERVISORS,
    SupervisorConfig,
    make_supervisor,
    state_from_dict,
    supervisor_from_state,
)
from degwec_weight_ctrl.heuristic import Decision, WeightController

__all__ = ["NODE_NAME", "PARAMS", "WeightCtrlNode", "main"]

NODE_NAME = "weight_ctrl"

#: Period of throttled warnings about malformed input [s].
WARN_THROTTLE_S = 5.0
#: Largest state file restored at start [bytes] (a saved state is a few kB).
MAX_STATE_FILE_BYTES = 10_000_000

_DAMAGE = COST_JOINT_NAMES.index("J2")
_U_APPLIED = COST_JOINT_NAMES.index("u_applied_kV2")
_SEA_HS = COST_JOINT_NAMES.index("sea_Hs_m")
_DEFAULTS = SupervisorConfig()


#: The node's parameters.  Names that are fields of SupervisorConfig feed it.
PARAMS = (
    ParamSpec("topic_prefix", DEFAULT_NAMESPACE, "namespace prefix of all DEG-WEC topics",
              read_only=True),
    ParamSpec("n_weights", _DEFAULTS.n_weights,
              "number n_w of weight pairs (w1, w2) = (w_i, 1 - w_i)", low=2, high=1000,
              read_only=True),
    ParamSpec("w_min", _DEFAULTS.w_min,
              "smallest energy weight w1 (index 1 = most damage weight) [-]", low=0.0,
              high=1.0, read_only=True, constraints="0 < w_min < w_max < 1"),
    ParamSpec("w_max", _DEFAULTS.w_max,
              "largest energy weight w1 (index n_weights = least damage weight) [-]", low=0.0,
              high=1.0, read_only=True, constraints="0 < w_min < w_max < 1"),
    ParamSpec("initial_index", _DEFAULTS.initial_index,
              "weight index at start (1-based); the fixed index when adaptive is false",
              low=1, high=1000, read_only=True, constraints="1 <= initial_index <= n_weights"),
    ParamSpec("eval_interval_steps", _DEFAULTS.eval_interval_steps,
              "N_p: MPC steps between evaluations (interval in seconds = N_p * step_s)",
              low=1, high=1_000_000),
    ParamSpec("step_s", _DEFAULTS.step_s, "MPC step / sampling period of the costs messages [s]",
              low=1e-3, high=3600.0, read_only=True),
    ParamSpec("damage_target", _DEFAULTS.damage_target,
              "J_d: damage budget to reach at target_time_s [-]", low=0.0, high=1e9,
              constraints="> 0"),
    ParamSpec("target_time_s", _DEFAULTS.target_time_s,
              "t_bd: sim time at which the damage should reach damage_target [s]", low=0.0,
              high=1e12, constraints="> 0"),
    ParamSpec("c_d", _DEFAULTS.c_d,
              "increase band: raise the index when the prediction is below c_d * damage_target",
              low=0.0, high=1.0),
    ParamSpec("activity_threshold_kV2", _DEFAULTS.activity_threshold_kV2,
              "no change when the applied input summed over the interval is below this [kV^2]",
              low=0.0, high=1e12),
    ParamSpec("increase_every_evaluations", _DEFAULTS.increase_every_evaluations,
              "raise the index only at steps that are multiples of this many intervals",
              low=1, high=1000),
    ParamSpec("adaptive", _DEFAULTS.adaptive,
              "true: adapt the index; false: keep initial_index (predictions still reported); "
              "no effect while fixed_w2 is set"),
    ParamSpec("t_start_s", 0.0, "sim time of step k = 0 [s]", low=-1e12, high=1e12,
              read_only=True),
    ParamSpec("supervisor", _DEFAULTS.supervisor,
              "rule: heuristic (the paper's) or budget (spends the remaining budget over the "
              "remaining time; the budget_* settings)", read_only=True, choices=SUPERVISORS),
    ParamSpec("budget_aim", _DEFAULTS.budget_aim,
              "budget rule: steer to budget_aim * damage_target at target_time_s [-]",
              low=0.0, high=1.5, constraints="> 0"),
    ParamSpec("budget_gain", _DEFAULTS.budget_gain,
              "budget rule: index steps per unit of ln(allowed rate / measured rate)",
              low=0.0, high=100.0, constraints="> 0"),
    ParamSpec("budget_max_step", _DEFAULTS.budget_max_step,
              "budget rule: largest index move per evaluation", low=1, high=1000),
    ParamSpec("budget_window_steps", _DEFAULTS.budget_window_steps,
              "budget rule: MPC steps over which the damage rate is measured", low=1,
              high=1_000_000),
    ParamSpec("budget_sensitivity", _DEFAULTS.budget_sensitivity,
              "budget rule: d ln(damage rate) / d index, converts the window's damage to the "
              "current index (0 = no conversion)", low=0.0, high=10.0),
    ParamSpec("budget_sea_exponent", _DEFAULTS.budget_sea_exponent,
              "budget rule: d ln(damage rate) / d ln(Hs), converts the window's damage to the "
              "present sea state of plant/costs (0 = no conversion)", low=0.0, high=20.0),
    ParamSpec("budget_max_index", _DEFAULTS.budget_max_index,
              "budget rule: highest index it moves to (the least damage weight it uses; "
              ">= n_weights: no limit)", low=1, high=1000),
    ParamSpec("budget_min_remaining_s", _DEFAULTS.budget_min_remaining_s,
              "budget rule: spread the remaining budget over at least this time, so that an "
              "underspent budget is not rushed at the end (0 = the true remaining time) [s]",
              low=0.0, high=1e12),
    ParamSpec("fixed_w2", -1.0,
              "in [0, 1]: publish the fixed weights (1 - fixed_w2, fixed_w2) with index 0 "
              "instead of the indexed set (the 'degwec run --w2' case; the index is then not "
              "adapted); < 0: use the weight index", low=-1.0, high=1.0, read_only=True),
    ParamSpec("status_every_steps", 20,
              "publish weight_ctrl/status at least every this many steps (and at every "
              "evaluation, change and dropped message)", low=1, high=1_000_000),
    FINAL_STEP,
    ParamSpec("state_file", "",
              "JSON file to restore the controller state from at start and to save it to "
              "after every evaluation; empty: no persistence", read_only=True),
)

_CONFIG_FIELDS = frozenset(f.name for f in dataclasses.fields(SupervisorConfig))


class WeightCtrlNode(Node):
    """Supervisor that moves the MPC weight index so the damage meets its budget.

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context=``, ``parameter_overrides=`` ...).

    Raises
    ------
    ValueError
        If the declared parameters do not form a valid configuration or the state file
        cannot be read.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._specs = declare_all(self, PARAMS)
        self._final_step = int(self.get_parameter("final_step").value)  # read-only
        fixed = float(self.get_parameter("fixed_w2").value)  # read-only
        #: The fixed damage weight of ``fixed_w2``, None if it is not set.
        self._fixed_w2: float | None = fixed if fixed >= 0.0 else None
        config = self._config_from_parameters({})
        self._controller = self._restore_or_create(config)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        prefix = self.get_parameter("topic_prefix").value
        self._pub_weights = self.create_publisher(
            JointState, topic(prefix, TOPIC_WEIGHTS), WEIGHTS)
        self._pub_index = self.create_publisher(Int32, topic(prefix, TOPIC_WEIGHT_INDEX), LATCHED)
        self._pub_status = self.create_publisher(
            DiagnosticArray, topic(prefix, TOPIC_WEIGHT_STATUS), STATUS)
        self._sub_costs = self.create_subscription(
            JointState, topic(prefix, TOPIC_COSTS), self._on_costs, STREAM, raw=True)

        self._dropped = 0
        self._last_problem = ""
        self._last_evaluation: Decision | None = None
        history = self._controller.history
        start_stamp = nanoseconds_from_seconds(history[-1].time_s) if history else 0
        #: Stamp [ns] of the last costs message taken (None before the first).
        self._last_stamp_ns: int | None = start_stamp if history else None
        self._announced_k = -1
        self._published_index: int | None = None
        self._diagnostics = NodeDiagnostics(
            self, "weight index", system_hardware_id(prefix), self._diagnostic_report,
            progress=lambda: self._last_stamp_ns, waiting_for="plant costs")
        # The start value; also the status a reader of weight_ctrl/status (transient local)
        # gets first, so that it knows the status publisher has matched it.
        self._publish(start_stamp, step_index=None, damage=math.nan)
        index, w1, w2 = self._current()
        if self._fixed_w2 is not None:
            what = f"fixed weights w1={w1:.4g}, w2={w2:.4g} (fixed_w2; index 0, not adapted)"
        else:
            what = (f"weight index {index} (w1={w1:.4g}, w2={w2:.4g}), "
                    f"{f'adaptive ({config.supervisor})' if config.adaptive else 'fixed'}")
        self.get_logger().info(f"{what}; listening on {self._sub_costs.topic_name}")

    # ------------------------------------------------------------------ parameters
    def _config_from_parameters(self, changes: dict[str, Any]) -> SupervisorConfig:
        values = {name: self.get_parameter(name).value for name in _CONFIG_FIELDS}
        values.update(changes)
        if self._fixed_w2 is not None:
            # Fixed weights: the index is not used, so the rule never runs (predictions are
            # still reported, as with adaptive false).
            values["adaptive"] = False
        return SupervisorConfig(**values)

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        checked = check_change(self._specs, parameters)
        if not checked.successful:
            return checked
        changes = {p.name: p.value for p in parameters if p.name in _CONFIG_FIELDS}
        if not changes:
            return SetParametersResult(successful=True)
        if changes.get("adaptive") and self._fixed_w2 is not None:
            return SetParametersResult(successful=False, reason=(
                f"adaptive = True: the weights are fixed by fixed_w2 = {self._fixed_w2!r} "
                "(read-only), so there is no index to adapt"))
        try:
            self._config_from_parameters(changes)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        if not any(p.name in _CONFIG_FIELDS for p in parameters):
            return
        self._controller.reconfigure(self._config_from_parameters({}))
        changed = ", ".join(f"{p.name}={p.value!r}" for p in parameters)
        self.get_logger().info(f"weight controller reconfigured: {changed}")

    # ------------------------------------------------------------------ persistence
    @property
    def _state_path(self) -> Path | None:
        path = self.get_parameter("state_file").value
        return Path(path) if path else None

    def _restore_or_create(self, config: SupervisorConfig) -> WeightController:
        path = self._state_path
        if path is None or not path.exists():
            return make_supervisor(config)
        try:
            size = path.stat().st_size
            if size > MAX_STATE_FILE_BYTES:
                raise ValueError(f"{size} bytes: expected at most {MAX_STATE_FILE_BYTES}")
            data = json.loads(path.read_text())
            if not isinstance(data, dict):
                raise ValueError(f"a JSON {type(data).__name__}: expected an object")
            state = state_from_dict(data)
            controller = supervisor_from_state(config, state)
        except (OSError, ValueError) as exc:
            raise ValueError(f"cannot restore weight controller state from {path}: {exc}") from exc
        self.get_logger().info(
            f"restored weight controller state from {path}: index {controller.index}, "
            f"{len(controller.history)} samples up to step {controller.last_step_index}")
        return controller

    def _save_state(self) -> None:
        path = self._state_path
        if path is None:
            return
        tmp = path.with_name(path.name + ".tmp")
        try:
            tmp.write_text(json.dumps(self._controller.snapshot().to_dict()))
            os.replace(tmp, path)
        except OSError as exc:
            self.get_logger().error(f"cannot save weight controller state to {path}: {exc}",
                                    throttle_duration_sec=WARN_THROTTLE_S)

    # ------------------------------------------------------------------ input
    def _drop(self, problem: str) -> None:
        self._dropped += 1
        self._last_problem = problem
        self.get_logger().warning(
            f"dropped plant/costs message ({self._dropped} so far): {problem}",
            throttle_duration_sec=WARN_THROTTLE_S)

    def _step_index(self, stamp_ns: int) -> tuple[int | None, str]:
        """Step index of a stamp, or None and the reason why the stamp is unusable."""
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return None, (f"stamp {seconds_from_nanoseconds(stamp_ns):.9g} s is not after "
                          f"the last one {seconds_from_nanoseconds(self._last_stamp_ns):.9g} s")
        try:
            k = step_index(stamp_ns, self.get_parameter("t_start_s").value,
                           self._controller.config.step_s)
        except OffGridError as exc:
            return None, str(exc)
        last_k = self._controller.last_step_index
        if last_k is not None and k <= last_k:
            return None, f"step {k} is not after the recorded step {last_k}"
        return k, ""

    def _on_costs(self, data: bytes) -> None:
        try:
            stamp_ns = header_stamp_ns(data, JointState)
        except MessageError as exc:
            self._drop(str(exc))
            return
        k, problem = self._step_index(stamp_ns)
        if k is None:
            self._drop(problem)
            return
        # t_k as the offline loop computes it (the stamp is that time, rounded to the ns)
        time_s = grid_seconds(k, self.get_parameter("t_start_s").value,
                              self._controller.config.step_s)
        try:
            _, costs = parse_costs_bytes(data)
        except MessageError as exc:
            # Answer with the unchanged weights so that a lockstep MPC is not blocked.
            self._drop(f"{exc} (at t = {time_s:.9g} s; weights kept)")
            self._last_stamp_ns = stamp_ns
            self._answer(stamp_ns, k, math.nan, status=True)
            return
        damage = float(costs[_DAMAGE])
        try:
            decision = self._controller.update(k, time_s, damage, float(costs[_U_APPLIED]),
                                               float(costs[_SEA_HS]))
        except ValueError as exc:  # e.g. a negative wave height: refused, state unchanged
            self._drop(f"costs {exc} (at t = {time_s:.9g} s; weights kept)")
            self._last_stamp_ns = stamp_ns
            self._answer(stamp_ns, k, math.nan, status=True)
            return
        self._last_stamp_ns = stamp_ns
        if decision.evaluated:
            self._last_evaluation = decision
            self._save_state()
        if decision.changed:
            self.get_logger().info(
                f"t = {time_s:g} s: weight index {decision.previous_index} -> "
                f"{decision.index} (w2 = {decision.w2:.4g}): {decision.reason}")
            if k <= self._announced_k:
                self.get_logger().warning(
                    f"the weights of step {k} had been announced already (the evaluation "
                    "interval changed at run time): the MPC may use the new weights one step "
                    "later")
        every = int(self.get_parameter("status_every_steps").value)
        self._answer(stamp_ns, k, damage,
                     status=(decision.evaluated or decision.changed or k % every == 0
                             or k == self._final_step),
                     changed=decision.changed)

    def _answer(self, stamp_ns: int, k: int, damage: float, status: bool,
                changed: bool = False) -> None:
        """Publish the weights of step k (unless announced) and announce those of k + 1."""
        if k > self._announced_k or changed:
            self._publish_weights(stamp_ns)
            self._announced_k = max(self._announced_k, k)
        # (never with fixed_w2: the controller is not adaptive then)
        if not self._controller.may_change_at(k + 1) and self._announced_k < k + 1:
            t_next = grid_seconds(k + 1, self.get_parameter("t_start_s").value,
                                  self._controller.config.step_s)
            self._publish_weights(nanoseconds_from_seconds(t_next))
            self._announced_k = k + 1
        self._publish_index()
        if status:
            self._pub_status.publish(self._status(stamp_ns, k, damage))

    # ------------------------------------------------------------------ output
    def _current(self) -> tuple[int, float, float]:
        """(index, w1, w2) to publish; index 0 with the fixed weights of ``fixed_w2``."""
        fixed = self._fixed_w2
        if fixed is not None:
            return 0, 1.0 - fixed, fixed
        w1, w2 = self._controller.weights
        return self._controller.index, w1, w2

    def _publish(self, stamp_ns: int, step_index: int | None, damage: float) -> None:
        """Weights, index and status (at start-up)."""
        self._publish_weights(stamp_ns)
        self._publish_index()
        self._pub_status.publish(self._status(stamp_ns, step_index, damage))

    def _publish_weights(self, stamp_ns: int) -> None:
        _, w1, w2 = self._current()
        self._pub_weights.publish(named_values_bytes(stamp_ns, WEIGHT_JOINT_NAMES, [w1, w2]))

    def _publish_index(self) -> None:
        index = self._current()[0]
        if index != self._published_index:
            self._pub_index.publish(Int32(data=index))
            self._published_index = index

    def _status(self, stamp_ns: int, step_index: int | None, damage: float) -> bytes:
        return status_bytes(stamp_ns, self._diagnostics.name, self._diagnostics.hardware_id,
                            *self._report(step_index, damage))

    def _diagnostic_report(self):
        """The status of now for ``/diagnostics`` (once a second, not per step)."""
        history = self._controller.history
        return self._report(self._controller.last_step_index,
                            history[-1].damage if history else math.nan)

    def _report(self, step_index: int | None, damage: float):
        """(level, message, values) of the status."""
        ctrl = self._controller
        cfg = ctrl.config
        index, w1, w2 = self._current()
        last = self._last_evaluation
        level = DiagnosticStatus.OK
        message = last.reason if last is not None else "no evaluation yet"
        if last is not None and last.predicted_damage > cfg.damage_target and index == 1:
            level = DiagnosticStatus.WARN
            message = f"damage budget will be exceeded at the lowest index: {last.reason}"
        values = {
            "index": str(index),
            "w1": f"{w1:.6g}",
            "w2": f"{w2:.6g}",
            "step_index": "" if step_index is None else str(step_index),
            "damage": f"{damage:.6g}",
            "predicted_damage": f"{last.predicted_damage:.6g}" if last else "nan",
            "damage_rate_per_s": f"{last.damage_rate_per_s:.6g}" if last else "nan",
            "activity_kV2": f"{last.activity_kV2:.6g}" if last else "nan",
            "last_decision": last.reason if last else "",
            "last_evaluation_step": str(last.step_index) if last else "",
            "evaluations": str(ctrl.evaluations),
            "changes": str(ctrl.changes),
            "dropped_messages": str(self._dropped),
            "last_drop_reason": self._last_problem,
            "adaptive": str(cfg.adaptive).lower(),
            "supervisor": cfg.supervisor,
            "damage_target": f"{cfg.damage_target:.6g}",
            "target_time_s": f"{cfg.target_time_s:.6g}",
        }
        return level, message, values


def main(args: list[str] | None = None) -> None:
    """Entry point ``degwec-weight-ctrl``."""
    run_node(WeightCtrlNode, NODE_NAME, args, prog="degwec-weight-ctrl", summary=__doc__,
             params=PARAMS)


if __name__ == "__main__":
    main()
