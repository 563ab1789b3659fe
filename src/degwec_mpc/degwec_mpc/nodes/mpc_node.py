"""``mpc`` node: the receding-horizon multi-objective MPC of the DEG-WEC.

Callbacks only validate and cache; a solve happens when the state, the forecast and (with
``wait_for_weights``) the supervisor's weights of the same instant ``t_k`` are all there:
snapshot -> solve -> publish the plan, the prediction (while it has a subscriber: it only
informs) *and* a status, also after a failure (then the plan is the fallback of
:mod:`degwec_mpc.fallback`: the last fresh plan shifted by the steps since it, else u = 0).
Every per-step input is read from the bytes of a raw subscription.

Inputs: ``plant/state`` (JointState, ``[theta, delta, z1, z2, z3, u]``), ``wave/forecast``
(JointTrajectory, effort = d [N m] at ``t_k + j step``), ``weight_ctrl/weights`` (JointState
``[w1, w2]``, latched).  Outputs: ``mpc/plan`` (JointTrajectory ``deg_input_u``,
positions = u [kV^2], j = 0..N, stamped ``t_k``), ``mpc/prediction`` (JointTrajectory of the
predicted extended state), ``mpc/status`` (DiagnosticArray: solver status, iterations,
solve time, fallbacks, ...).

With an estimator (``state_topic`` = ``estimator/state``) the state is the estimate: its
first six values are read as ``plant/state``'s, and an estimate that is not valid yet
(``valid = 0``: the filter settles after a start or a restart) gets the fallback plan without
a solve (:meth:`~degwec_mpc.controller.MpcController.hold`, status ``Estimate_Invalid``,
counted as ``estimate_invalid``, not as a solver failure), as the offline loop does.

A repeated state of an instant that was solved already (the plant resends a state whose plan
it has not seen) is answered with the same plan, so a lost message never changes the result.

A silent supervisor never blocks the loop: once state and forecast of ``t_k`` are there, the
node waits at most ``weights_timeout_s`` (wall time; sim time stands still in lockstep) for the
weights of ``t_k``, then solves with the last weights it has, says so in its status
(``weights_stale``, WARN) and stops waiting until weights from the supervisor arrive again.
A solver that raises instead of returning a status is treated like a failed solve.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import ESTIMATE_INVALID_STATUS, MpcController
from degwec_mpc.fallback import SHIFTED, fallback_plan
from degwec_mpc.solution import MpcSolution
from degwec_plant.params import load_params
from degwec_ros import topics as itf
from degwec_ros.diagnostics import NodeDiagnostics, system_hardware_id
from degwec_ros.messages import (
    ERROR,
    OK,
    WARN,
    MessageError,
    parse_estimate_bytes,
    parse_state_bytes,
    parse_trajectory_bytes,
    parse_weights_bytes,
    stamp_from_seconds,
    status_bytes,
    status_msg,
    trajectory_bytes,
)
from degwec_ros.node_main import run_node
from degwec_ros.params import ParamSpec, check_change, declare_all
from degwec_ros.timegrid import (
    OffGridError,
    nanoseconds_from_seconds,
    seconds_from_nanoseconds,
    step_index,
)

__all__ = ["MpcNode", "main", "PARAMS"]

#: Longest wait after the start for the plan's subscribers (``min_plan_subscribers``) [s].
PLAN_READERS_WAIT_S = 10.0

#: The defaults of the parameters that configure the solver.
_CONFIG = MpcConfig()

PARAMS = (
    ParamSpec("topic_prefix", itf.DEFAULT_NAMESPACE, "namespace prefix of all topics",
              read_only=True),
    ParamSpec("horizon_s", _CONFIG.horizon_s, "prediction horizon N * step [s]", low=1e-3,
              high=36000.0, read_only=True),
    ParamSpec("step_s", _CONFIG.step_s, "OCP step = sampling period [s]", low=1e-3,
              high=60.0, read_only=True),
    ParamSpec("t0", 0.0, "sim time of step 0 [s]", read_only=True),
    ParamSpec("last_step", -1, "the last instant k that gets a plan (the scenario's last "
              "period); the state of a later instant is the run's end state and is not solved; "
              "-1: every instant", low=-1, read_only=True),
    ParamSpec("params_file", "", "model parameter YAML (empty = packaged parameters)",
              read_only=True),
    ParamSpec("state_topic", itf.TOPIC_STATE, "where the initial state of each solve comes "
              f"from: {itf.TOPIC_STATE} (the plant's full state) or {itf.TOPIC_ESTIMATE} (the "
              "estimator's; an estimate that is not valid gets the fallback plan)",
              choices=(itf.TOPIC_STATE, itf.TOPIC_ESTIMATE), read_only=True),
    ParamSpec("wait_for_weights", True, "solve only once the weights stamped t_k arrived "
              "(lockstep with the supervisor); false: use the latest weights"),
    ParamSpec("weights_timeout_s", 2.0, "lockstep: wall time to wait for the weights of t_k "
              "once state and forecast are there; then solve with the last weights and "
              "stop waiting until the supervisor is heard again [s]", low=1e-3, high=3600.0),
    ParamSpec("default_w2", 0.4, "damage weight used until the first weights message",
              low=0.0, high=1.0),
    ParamSpec("max_iter", _CONFIG.max_iter, "the solver's iteration limit per solve", low=1,
              high=100000, read_only=True),
    ParamSpec("max_cpu_time_s", _CONFIG.max_cpu_time_s, "IPOPT's own CPU-time limit per "
              "solve [s] (IPOPT only)", low=1e-3, read_only=True),
    ParamSpec("min_plan_subscribers", 0, "after its start, solve only once mpc/plan has "
              "this many matched subscribers (the plant, a recorder; at most 10 s), so that "
              "no plan of a (re)started MPC is missing from a recording; meanwhile the plant "
              "applies its safe input", low=0, high=100, read_only=True),
    ParamSpec("solve_time_limit_s", 2.0, "wall-time limit per solve for any solver [s]; "
              "past it the step gets the fallback plan and the solve finishes in the "
              "background; 0 = no limit (keep it below the plant's plan_timeout_s)",
              low=0.0, high=3600.0, read_only=True),
)


class MpcNode(Node):
    """Receding-horizon MOOCP solver node.

    ``controller`` (default: an :class:`~degwec_mpc.controller.MpcController` built from the
    parameters) needs ``n``, ``params``, ``build_time_s``, ``solve`` and ``predict``;
    ``reset`` and ``time_limit_hits`` are used when it has them.
    """

    def __init__(self, controller: MpcController | None = None, **kwargs) -> None:
        super().__init__("mpc", **kwargs)
        self._specs = declare_all(self, PARAMS)
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        prefix = get("topic_prefix")
        self._step = float(get("step_s"))
        self._t0 = float(get("t0"))
        self._last_step = int(get("last_step"))
        if controller is None:
            config = MpcConfig(horizon_s=float(get("horizon_s")), step_s=self._step,
                               max_iter=int(get("max_iter")),
                               max_cpu_time_s=float(get("max_cpu_time_s")),
                               time_limit_s=float(get("solve_time_limit_s")))
            controller = MpcController(load_params(get("params_file") or None), config)
            warm_up_s = controller.warm_up()  # before any instant arrives
        else:
            warm_up_s = 0.0  # a controller handed in is used as it is
        self._mpc = controller
        self._n = controller.n
        self.add_on_set_parameters_callback(lambda ps: check_change(self._specs, ps))
        self._pub_plan = self.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_PLAN), itf.STREAM)
        self._pub_prediction = self.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_PREDICTION), itf.STREAM)
        self._pub_status = self.create_publisher(
            DiagnosticArray, itf.topic(prefix, itf.TOPIC_MPC_STATUS), itf.STATUS)
        self._estimated = get("state_topic") == itf.TOPIC_ESTIMATE
        self.create_subscription(JointState, itf.topic(prefix, get("state_topic")),
                                 self._on_state, itf.STREAM, raw=True)
        self.create_subscription(JointTrajectory, itf.topic(prefix, itf.TOPIC_FORECAST),
                                 self._on_forecast, itf.STREAM, raw=True)
        self.create_subscription(JointState, itf.topic(prefix, itf.TOPIC_WEIGHTS),
                                 self._on_weights, itf.WEIGHTS, raw=True)
        w2 = float(get("default_w2"))
        self._weights: tuple[float, float] = (1.0 - w2, w2)
        self._weights_k = -1
        self._states: dict[int, np.ndarray] = {}
        self._forecasts: dict[int, np.ndarray] = {}
        self._last_solved_k = -1
        self._last_plan: tuple[bytes, bytes, bytes] | None = None
        # The last plan of a successful solve and its instant (for a solver that raises).
        self._fresh: tuple[int, np.ndarray] | None = None
        self.counters = {"solves": 0, "failures": 0, "fallbacks": 0, "dropped_states": 0,
                         "dropped_forecasts": 0, "dropped_weights": 0, "repeated_states": 0,
                         "plans_published": 0, "stale_weight_solves": 0,
                         "solver_exceptions": 0, "estimate_invalid": 0}
        # Waiting for the supervisor is timed on the steady clock (sim time stands still).
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._weights_wait_since_ns: int | None = None
        self._supervisor_silent = False
        self._min_plan_subscribers = int(get("min_plan_subscribers"))
        self._readers_ok = self._min_plan_subscribers == 0
        self._readers_deadline_ns = self._steady.now().nanoseconds + nanoseconds_from_seconds(
            PLAN_READERS_WAIT_S)
        self.create_timer(0.05, self._on_watchdog, clock=self._steady)
        self._diagnostics = NodeDiagnostics(
            self, "solver", system_hardware_id(prefix), self._status_report,
            progress=lambda: self.counters["solves"], waiting_for="new instant to solve")
        #: (level, message, values) of the last solve's status (None before the first).
        self._last_status: tuple | None = None
        # A status at the start: a reader of mpc/status (transient local) that has it knows
        # that the status publisher has matched it.
        self._pub_status.publish(status_bytes(
            nanoseconds_from_seconds(self._t0), self._diagnostics.name,
            self._diagnostics.hardware_id, *self._status_report()))
        self.get_logger().info(
            f"mpc ready: N = {self._n}, step {self._step} s, NLP built in "
            f"{controller.build_time_s:.2f} s, solver warmed up in {1e3 * warm_up_s:.1f} ms")

    # -- callbacks: validate and cache only ----------------------------------------------
    def _drop(self, counter: str, what: str, exc: Exception) -> None:
        self.counters[counter] += 1
        self.get_logger().warning(f"dropped {what}: {exc}", throttle_duration_sec=5.0)
        self._publish_drop_status(f"dropped {what}: {exc}")

    def _on_state(self, data: bytes) -> None:
        try:
            if self._estimated:  # [theta, delta, z1, z2, z3, u] + [valid]
                stamp_ns, values, _std = parse_estimate_bytes(data)
                state = np.append(values[:6], values[-1])
            else:
                stamp_ns, state = parse_state_bytes(data)
            k = step_index(stamp_ns, self._t0, self._step)
        except (MessageError, OffGridError) as exc:
            self._drop("dropped_states", "state", exc)
            return
        last = self._last_step
        if last >= 0 and k > last:
            return  # the scenario's end state: no period follows it, so no plan is needed
        if k == self._last_solved_k and self._last_plan is not None:
            # The plant did not get our plan: answer with the same one.
            self.counters["repeated_states"] += 1
            self.counters["plans_published"] += 1
            self._publish(*self._last_plan)
            return
        if k <= self._last_solved_k:
            self._drop("dropped_states", "state", MessageError(
                f"instant k = {k} is older than the last solved k = {self._last_solved_k}"))
            return
        self._states = {k: state}
        self._try_solve()

    def _on_forecast(self, data: bytes) -> None:
        try:
            stamp_ns, samples = parse_trajectory_bytes(
                data, [itf.EXCITATION_JOINT], self._step, min_points=self._n + 1,
                field="effort")
            k = step_index(stamp_ns, self._t0, self._step)
            forecast = samples[:, 0]
        except (MessageError, OffGridError) as exc:
            self._drop("dropped_forecasts", "forecast", exc)
            return
        if k <= self._last_solved_k:
            return
        # Keep only the newest few instants (a late state may still pair with them).
        self._forecasts[k] = forecast[: self._n + 1]
        for old in [key for key in self._forecasts if key < k - 4]:
            del self._forecasts[old]
        self._try_solve()

    def _on_weights(self, data: bytes) -> None:
        try:
            stamp_ns, weights = parse_weights_bytes(data)
            k = step_index(stamp_ns, self._t0, self._step)
        except (MessageError, OffGridError) as exc:
            self._drop("dropped_weights", "weights", exc)
            return
        if k < self._weights_k:
            return
        self._weights, self._weights_k = weights, k
        if self._supervisor_silent:
            self._supervisor_silent = False
            self.get_logger().info(f"weights from the supervisor again (stamp k = {k}): "
                                   "waiting for the weights of each instant again")
        self._try_solve()

    def _on_watchdog(self) -> None:
        """Steady-clock tick: retry a solve held back for the plan's readers, and stop
        waiting for a silent supervisor after ``weights_timeout_s``."""
        if self._states and self._readers_missing():
            return
        if self._states and self._weights_wait_since_ns is None:
            self._try_solve()  # e.g. the plan's readers have matched meanwhile
        since = self._weights_wait_since_ns
        if since is None or self._supervisor_silent:
            return
        waited = seconds_from_nanoseconds(self._steady.now().nanoseconds - since)
        if waited <= self.get_parameter("weights_timeout_s").value:
            return
        self._supervisor_silent = True
        self.get_logger().warning(
            f"no weights for the pending instant within {waited:.2f} s: solving with the "
            f"last weights (w2 = {self._weights[1]:.4g}, stamp k = {self._weights_k}) until "
            "the supervisor is heard again")
        self._try_solve()

    # -- solve and publish ---------------------------------------------------------------
    def _readers_missing(self) -> bool:
        """True until the plan's readers have matched once after the start (or 10 s)."""
        if self._readers_ok:
            return False
        count = self._pub_plan.get_subscription_count()
        if count < self._min_plan_subscribers \
                and self._steady.now().nanoseconds < self._readers_deadline_ns:
            return True
        if count < self._min_plan_subscribers:
            self.get_logger().warning(
                f"solving with {count} of {self._min_plan_subscribers} expected plan "
                f"subscribers after {PLAN_READERS_WAIT_S:g} s")
        self._readers_ok = True  # once: a reader that goes away later never blocks the loop
        return False

    def _try_solve(self) -> None:
        if not self._states or self._readers_missing():
            return
        k, state = next(iter(self._states.items()))
        forecast = self._forecasts.get(k)
        if forecast is None:
            return
        stale = bool(self.get_parameter("wait_for_weights").value) and self._weights_k < k
        if stale and not self._supervisor_silent:
            if self._weights_wait_since_ns is None:
                self._weights_wait_since_ns = self._steady.now().nanoseconds
            return
        self._weights_wait_since_ns = None
        del self._states[k]
        self._forecasts = {key: f for key, f in self._forecasts.items() if key > k}
        invalid = self._estimated and state[6] == 0.0
        try:
            if invalid:  # the estimate is not valid yet: the fallback plan, no solve
                sol = self._mpc.hold(state[:5], float(state[5]), forecast,
                                     ESTIMATE_INVALID_STATUS)
            else:
                sol = self._mpc.solve(state[:5], float(state[5]), forecast, self._weights)
        except Exception as exc:  # noqa: BLE001 - a raising solver must not stop the loop
            sol = self._exception_fallback(k, state, forecast, exc)
        self._last_solved_k = k
        if sol.success:
            self._fresh = (k, np.array(sol.u, dtype=float))
        if stale:
            self.counters["stale_weight_solves"] += 1
        self.counters["solves"] += 1
        if invalid:
            self.counters["estimate_invalid"] += 1
        elif not sol.success:
            self.counters["failures"] += 1
        if sol.fallback:
            self.counters["fallbacks"] += 1
            self.get_logger().warning(
                f"solver {sol.status} at t = {self._t0 + k * self._step} s: fallback plan "
                f"({sol.fallback})", throttle_duration_sec=5.0)
        stamp_ns = nanoseconds_from_seconds(self._t0 + k * self._step)
        plan = trajectory_bytes(stamp_ns, [itf.INPUT_JOINT], self._step, sol.u)
        self.counters["plans_published"] += 1
        # The plan first: the plant waits for it; prediction and status only inform.
        self._publish(plan)
        # The costs along the prediction are computed only now (MpcSolution.xi), while the
        # plant integrates with the plan, and only for a reader (it is for monitoring only).
        prediction = None
        if self._pub_prediction.get_subscription_count():
            try:
                xi = sol.xi
            except Exception as exc:  # noqa: BLE001 - the prediction is for monitoring only
                self.get_logger().error(f"prediction at step {k} failed: {exc!r}",
                                        throttle_duration_sec=5.0)
                xi = np.full((self._n + 1, len(itf.PREDICTION_JOINT_NAMES)), np.nan)
            prediction = trajectory_bytes(stamp_ns, itf.PREDICTION_JOINT_NAMES, self._step,
                                          xi)
        level = OK if sol.success else (WARN if sol.fallback == SHIFTED else ERROR)
        message = "solved" if sol.success else f"fallback: {sol.fallback}"
        if stale:
            level = max(level, WARN)
            message += " (stale weights: supervisor silent)"
        values = {"status": sol.status, "success": sol.success,
                  "iterations": sol.iterations, "solve_ms": sol.solve_time_s * 1e3,
                  "fallback": sol.fallback or "none", "retried_cold": sol.retried_cold,
                  "w1": self._weights[0], "w2": self._weights[1], "step_index": k,
                  "weights_stale": stale, "weights_step_index": self._weights_k,
                  "objective": sol.objective,
                  "time_limit_hits": getattr(self._mpc, "time_limit_hits", 0)}
        values.update(self.counters)
        status = status_bytes(stamp_ns, self._diagnostics.name,
                              self._diagnostics.hardware_id, level, message, values)
        self._last_status = (level, message, values)
        self._last_plan = (plan, prediction, status)
        self._publish(None, prediction, status)

    def _exception_fallback(self, k: int, state: np.ndarray, forecast: np.ndarray,
                            exc: Exception) -> MpcSolution:
        """Fallback plan when the solver raised (:func:`degwec_mpc.fallback.fallback_plan`:
        the last fresh plan shifted by the steps since it, else u = 0)."""
        self.counters["solver_exceptions"] += 1
        self.get_logger().error(f"solver raised at step {k}: {exc!r}",
                                throttle_duration_sec=5.0)
        fresh_k, fresh_u = self._fresh if self._fresh is not None else (k, None)
        u, kind = fallback_plan(fresh_u, k - fresh_k, float(state[5]), self._n,
                                self._mpc.params.u_max)
        xi = np.full((self._n + 1, len(itf.PREDICTION_JOINT_NAMES)), np.nan)
        try:
            xi = np.asarray(self._mpc.predict(state[:5], u, forecast), dtype=float)
        except Exception:  # noqa: BLE001 - the prediction is for monitoring only
            pass
        reset = getattr(self._mpc, "reset", None)
        if callable(reset):
            reset()  # the next solve starts cold
        return MpcSolution(u=u, xi=xi, status=f"exception: {type(exc).__name__}",
                           success=False, iterations=0, solve_time_s=0.0,
                           objective=float("nan"), fallback=kind)

    def _publish(self, plan: bytes | None, prediction: bytes | None = None,
                 status: bytes | None = None) -> None:
        if not self.context.ok():
            return  # Ctrl-C arrived during the solve: the context is gone, nothing to say
        if plan is not None:
            self._pub_plan.publish(plan)
        if prediction is not None:
            self._pub_prediction.publish(prediction)
        if status is not None:
            self._pub_status.publish(status)

    def _publish_drop_status(self, reason: str) -> None:
        stamp = stamp_from_seconds(self._t0 + max(self._last_solved_k, 0) * self._step)
        values = dict(self.counters)
        values["reason"] = reason
        self._pub_status.publish(status_msg(stamp, self._diagnostics.name,
                                            self._diagnostics.hardware_id, WARN, reason,
                                            values))

    def _status_report(self):
        """The last solve's status with the current counters (for ``/diagnostics``)."""
        if self._last_status is None:
            return OK, "waiting for state and forecast", dict(self.counters)
        level, message, values = self._last_status
        return level, message, {**values, **self.counters}

    @property
    def last_solved_step(self) -> int:
        return self._last_solved_k


def main(args=None) -> None:
    run_node(MpcNode, "mpc", args, prog="degwec-mpc", summary=__doc__, params=PARAMS)


if __name__ == "__main__":
    main()
