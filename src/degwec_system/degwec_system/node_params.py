"""The parameters of every node of a run, derived from one scenario (no rclpy import).

``degwec run`` (:mod:`.runner`) and the launch file (``launch/degwec.launch.py``) both take
the node parameters from :func:`node_parameters`, so the two ways of starting the system
cannot drift apart: a scenario option reaches the nodes the same way in both.  The runner
passes them on the command line of each node process (:func:`node_commands`).
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys

from degwec_plant.params import default_params
from degwec_plant.wave_spec import make_wave_source
from degwec_system.ros_env import domain_id
from degwec_system.scenario import Scenario

__all__ = ["RunOptions", "check_run", "RESPAWNED", "SUPERVISOR_STATE_FILE", "node_parameters",
           "node_commands", "solve_time_limit", "STATUS_EVERY", "PEER_TOPICS", "NODES",
           "NODE_MODULES", "peer_topic", "ESTIMATOR_TOPICS", "peer_topics"]

#: Status interval [steps] of the wave node, the supervisor and the estimator in a run (they
#: report at least at every multiple of it and at the run's final instant, ``final_step``;
#: the runner waits for that last one before it stops).
STATUS_EVERY = {"wave": 20, "weight_ctrl": 20, "estimator": 20}

#: Topics whose publishers must be visible (and, with a bag, subscribed by the recorder)
#: before the plant starts: every topic of the non-plant nodes, so that the recording misses
#: nothing of step 0 (the plant waits for its own readers itself).
PEER_TOPICS = ("mpc/status", "weight_ctrl/status", "wave/status", "mpc/plan",
               "mpc/prediction", "wave/forecast", "wave/excitation", "weight_ctrl/weights",
               "weight_ctrl/index")
#: The estimator's topics, among the peer topics when it runs.
ESTIMATOR_TOPICS = ("estimator/status", "estimator/state", "estimator/excitation")

#: Every node of the system, once: its package, its executable (what ``ros2 launch`` and
#: ``ros2 run`` start) and its Python module (what ``degwec run`` starts).
NODES = {
    "plant": ("degwec_plant", "degwec-plant", "degwec_plant.nodes.plant_node"),
    "wave": ("degwec_plant", "degwec-wave", "degwec_plant.nodes.wave_node"),
    "mpc": ("degwec_mpc", "degwec-mpc", "degwec_mpc.nodes.mpc_node"),
    "weight_ctrl": ("degwec_weight_ctrl", "degwec-weight-ctrl",
                    "degwec_weight_ctrl.nodes.weight_ctrl_node"),
    "estimator": ("degwec_estimator", "degwec-estimator",
                  "degwec_estimator.nodes.estimator_node"),
    "recorder": ("degwec_bag", "degwec-recorder", "degwec_bag.nodes.recorder_node"),
    "foxglove": ("degwec_foxglove", "degwec-foxglove", "degwec_foxglove.nodes.foxglove_node"),
}
#: Python module of each node process (``python -m MODULE``).
NODE_MODULES = {name: module for name, (_, _, module) in NODES.items()}


#: Nodes that ``degwec run`` and the launch file start again when they die (the plant is the
#: clock; the recorder's death is reported as ``recorder_error`` and the loop goes on).  A
#: restarted estimator starts its filter again from the last period's samples (the plant
#: republishes them to a new reader).
RESPAWNED = ("wave", "mpc", "weight_ctrl", "estimator")

#: Name of the supervisor's state file: in the run's log directory for ``degwec run``
#: (removed at the start of a run, so that only a restart within the run restores it), in
#: the launch's log directory or beside its bag for the launch file.
SUPERVISOR_STATE_FILE = "weight_ctrl_state.json"

_NAMESPACE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How to run the node system (the scenario says what to run)."""

    realtime_factor: float = 0.0
    """0: lockstep simulated time (default); > 0: real time scaled by this factor."""
    bag: str = ""
    """Record every topic into this rosbag2 directory (empty: no recording)."""
    domain_id: int | None = None
    """ROS_DOMAIN_ID of the run (default: the exported ROS_DOMAIN_ID, else the ROS default)."""
    network: bool = False
    """Allow DDS discovery beyond this host."""
    topic_prefix: str = "/degwec"
    namespace: str = ""
    """Node namespace of every process of the run (empty: the root, nodes ``/plant`` ...);
    ``/clock`` is then remapped to ``NAMESPACE/clock``, so that several runs share a domain
    (each with its own sim time).  The topic prefix must equal it."""
    plan_timeout_s: float = 10.0
    """Lockstep: wall time the plant waits for a plan before it applies u = 0 [s]."""
    solve_time_limit_s: float | None = None
    """The MPC's wall-time limit per solve [s] (0: none).  Default: none in lockstep, where
    simulated time stands still during a solve (a wall-time limit would make the results
    depend on the machine's load, and the plant's ``plan_timeout_s`` already covers a hung
    solver; without it the solve also runs in the node's own thread, ~0.8 ms per step less
    on 2 cores than handing it to a worker thread); the node's default (2 s) in real time."""
    startup_timeout_s: float = 120.0
    """Wall time allowed for all nodes to come up [s]."""
    log_dir: str = ""
    """Where the nodes' stdout/stderr go (default: a temporary directory)."""
    respawn: bool = True
    """Start a wave node, MPC or supervisor that dies before the scenario ends again (the
    plant, the clock, is never restarted: its death ends the run)."""
    respawn_delay_s: float = 0.5
    """Wall time between the death of a node and its new start [s]."""
    max_restarts: int = 3
    """Restarts allowed per node; one more death ends the run with an error."""
    pause_at_step: int = -1
    """The plant pauses once instant k = ``pause_at_step`` is published (-1: never)."""
    foxglove_port: int | None = None
    """Serve every topic to Foxglove on this port of 127.0.0.1 (``degwec-foxglove``; 0: any
    free port); None: no bridge."""
    supervisor_state_file: str = ""
    """The supervisor's ``state_file`` (empty: none).  The runner sets it in the run's log
    directory when it respawns nodes, so that a restarted supervisor resumes."""


def peer_topic(prefix: str, name: str) -> str:
    """Absolute name of a topic of the system (as ``degwec_ros.topics.topic``, which
    this module does not import: it pulls in rclpy, and the runner starts its children
    before it loads rclpy)."""
    ns = "/" + prefix.strip("/") if prefix.strip("/") else ""
    return f"{ns}/{name}"


def peer_topics(scenario: Scenario) -> tuple[str, ...]:
    """:data:`PEER_TOPICS`, and :data:`ESTIMATOR_TOPICS` when the scenario has an estimator."""
    return PEER_TOPICS + (ESTIMATOR_TOPICS if scenario.estimator != "none" else ())


def _sensor_parameters(scenario: Scenario) -> dict[str, object]:
    """The sensors of the scenario as the plant and the estimator take them (no velocity
    sensor: a negative noise)."""
    noise = scenario.velocity_noise_deg_s
    return {"sensor_rate_hz": float(scenario.sensor_rate_hz),
            "angle_noise_deg": float(scenario.angle_noise_deg),
            "velocity_noise_deg_s": -1.0 if noise is None else float(noise)}


def solve_time_limit(options: RunOptions) -> dict[str, float]:
    """The ``solve_time_limit_s`` parameter of the MPC ({} = the node's default)."""
    limit = options.solve_time_limit_s
    if limit is None:
        return {} if options.realtime_factor > 0 else {"solve_time_limit_s": 0.0}
    if not (math.isfinite(limit) and limit >= 0):
        raise ValueError(f"solve_time_limit_s = {limit!r}: expected a finite number of seconds "
                         ">= 0 (0 = no limit)")
    if options.realtime_factor <= 0 and limit >= options.plan_timeout_s:
        raise ValueError(f"solve_time_limit_s = {limit!r}: expected less than the plan "
                         f"timeout (plan_timeout_s = {options.plan_timeout_s!r}), or the plant "
                         "gives up first")
    return {"solve_time_limit_s": float(limit)}


def node_parameters(scenario: Scenario, options: RunOptions, *,
                    monitored: bool = True) -> dict[str, dict[str, object]]:
    """Parameters of every node of a run, by node name.

    ``monitored``: a run monitor (``degwec run``) reads the loop's topics and releases the
    plant (``hold``) when everything is up; the plant then also waits for the monitor's
    subscriptions.  A launch file has no monitor: the plant starts as soon as its readers
    are matched.  With ``options.bag`` the recorder is among the nodes and among the readers
    the plant and the other nodes wait for.
    """
    wave = scenario.wave
    prefix = options.topic_prefix
    sea = {"wave_record": wave.record, "wave_column": wave.column, "wave_seed": wave.seed,
           "wave_scale": float(wave.scale), "sea_schedule": wave.sea_schedule,
           "t0": float(scenario.t0)}
    recording = 1 if options.bag else 0
    monitor = 1 if monitored else 0
    estimated = scenario.estimator != "none"
    # with an estimator the MPC reads the estimate, and so does the wave node for the
    # causal forecast (it fits on the estimated excitation); the others read the truth
    ar_estimated = estimated and wave.forecast == "ar"
    state_readers = (0 if estimated else 1) + (0 if ar_estimated else 1)
    sensors = {"sensors": True, **_sensor_parameters(scenario),
               "sensor_seed": scenario.sensor_config.seed,
               "min_measurements_subscribers": 1 + recording} if estimated else {}
    plant_params = {"plant_params": ",".join(f"{name}={factor!r}" for name, factor
                                             in scenario.plant_params)} \
        if scenario.plant_params else {}
    params: dict[str, dict[str, object]] = {
        "plant": {
            "topic_prefix": prefix, "step_s": scenario.step_s,
            "duration_s": float(scenario.duration_s), "plant_mode": scenario.plant,
            "substeps": scenario.substeps, **sea, **plant_params, **sensors,
            "time_mode": "realtime" if options.realtime_factor > 0 else "lockstep",
            "realtime_factor": float(options.realtime_factor or 1.0),
            "plan_timeout_s": float(options.plan_timeout_s),
            # Start only when every reader is matched, so nothing of step 0 is lost:
            # wave + mpc (+ monitor, + recorder) on the state (with an estimator the MPC,
            # and with the ar forecast the wave node, read the estimate instead; the
            # estimator then reads the measurements), weight_ctrl (+ monitor, + recorder)
            # on the costs, wave + mpc + weight_ctrl (use_sim_time) on /clock.
            "min_state_subscribers": state_readers + monitor + recording,
            "min_costs_subscribers": 1 + monitor + recording,
            "min_clock_subscribers": 3 + recording,
            "min_status_subscribers": monitor + recording,
            "min_joint_states_subscribers": recording,
            "hold": bool(monitored), "start_timeout_s": float(options.startup_timeout_s),
            **({"pause_at_step": int(options.pause_at_step)}
               if options.pause_at_step >= 0 else {})},
        "wave": {
            "topic_prefix": prefix, "step_s": scenario.step_s,
            "horizon_s": float(scenario.horizon_s), **sea,
            "forecast": wave.forecast, "forecast_error": float(wave.forecast_error),
            "forecast_seed": wave.forecast_seed,
            **({"state_topic": "estimator/state"} if ar_estimated else {}),
            **({"ar_order": wave.ar_order, "ar_window_s": float(wave.ar_window_s),
                "ar_fit_interval_s": float(wave.ar_fit_interval_s),
                "ar_refit_interval_s": float(wave.ar_refit_interval_s),
                "ar_ridge": float(wave.ar_ridge)} if wave.forecast == "ar" else {}),
            "status_every": STATUS_EVERY["wave"], "final_step": scenario.n_steps,
            "min_forecast_subscribers": 1 + recording,
            "use_sim_time": True},
        "mpc": {
            "topic_prefix": prefix, "horizon_s": float(scenario.horizon_s),
            "step_s": scenario.step_s, "t0": float(scenario.t0),
            "last_step": scenario.n_steps - 1,
            **({"state_topic": "estimator/state"} if estimated else {}),
            "wait_for_weights": options.realtime_factor <= 0,
            **solve_time_limit(options),
            "min_plan_subscribers": 1 + recording,
            "default_w2": float(scenario.w2), "use_sim_time": True},
        "weight_ctrl": {
            "topic_prefix": prefix, "n_weights": scenario.n_weights,
            "initial_index": max(scenario.index, 1), "adaptive": scenario.adaptive,
            "eval_interval_steps": scenario.eval_interval_steps, "step_s": scenario.step_s,
            "damage_target": float(scenario.damage_target),
            "target_time_s": float(scenario.target_time_s), "t_start_s": float(scenario.t0),
            "supervisor": scenario.supervisor,
            "fixed_w2": float(scenario.w2) if scenario.index == 0 else -1.0,
            "status_every_steps": STATUS_EVERY["weight_ctrl"],
            "final_step": scenario.n_steps, "use_sim_time": True,
            **({"state_file": options.supervisor_state_file}
               if options.supervisor_state_file else {})},
    }
    if estimated:
        # readers of the estimate it waits for: the MPC (+ the wave node with the ar
        # forecast, + monitor, + recorder)
        params["estimator"] = {
            "topic_prefix": prefix, "step_s": scenario.step_s, "t0": float(scenario.t0),
            "model": scenario.estimator_model, **_sensor_parameters(scenario),
            "status_every": STATUS_EVERY["estimator"], "final_step": scenario.n_steps,
            "min_state_subscribers": 1 + int(ar_estimated) + monitor + recording}
    if options.bag:
        params["recorder"] = {
            "bag_path": options.bag, "namespace": prefix, "use_sim_time": True,
            "expected_topics": [peer_topic(prefix, name) for name in peer_topics(scenario)]}
        if options.namespace:
            # The run's clock is NAMESPACE/clock, under the recorded prefix; a global /clock
            # in the domain belongs to someone else.
            params["recorder"]["include_clock"] = False
    if options.foxglove_port is not None:
        # the live view: stamps on the run's clock, as in a recording of it
        params["foxglove"] = {"port": int(options.foxglove_port), "topic_prefix": prefix,
                              "use_sim_time": True}
    return params


def _ros_args(params: dict[str, object]) -> list[str]:
    args = ["--ros-args"]
    for name, value in params.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, float):
            text = repr(value)
        elif isinstance(value, (list, tuple)):
            text = "[" + ",".join(_quoted(v) if isinstance(v, str) else repr(float(v))
                                  for v in value) + "]"
        elif isinstance(value, str):
            text = _quoted(value)
        else:
            text = str(value)
        args += ["-p", f"{name}:={text}"]
    return args


def _quoted(text: str) -> str:
    """A string as a YAML value that stays a string ('' and '4' too)."""
    return "'" + text.replace("'", "''") + "'"


def node_commands(scenario: Scenario, options: RunOptions) -> dict[str, list[str]]:
    """Command line of every node process of a run (parameters: :func:`node_parameters`;
    with a namespace, the node namespace and ``/clock`` remapped into it)."""
    remaps = []
    if options.namespace:
        ns = options.namespace
        remaps = ["-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock"]
    return {name: [sys.executable, "-m", NODE_MODULES[name]] + _ros_args(params) + remaps
            for name, params in node_parameters(scenario, options).items()}


def check_run(scenario: Scenario, options: RunOptions) -> None:
    """Refuse bad options and a scenario the sea cannot serve (ValueError, WaveError), before
    anything is started or removed."""
    factor = options.realtime_factor
    if not (math.isfinite(factor) and factor >= 0):
        raise ValueError(f"realtime_factor = {factor!r}: expected a factor > 0 (0 = lockstep)")
    solve_time_limit(options)
    domain_id(options)
    port = options.foxglove_port
    if port is not None and not (isinstance(port, int) and 0 <= port <= 65535):
        raise ValueError(f"foxglove_port = {port!r}: expected a TCP port 0..65535 (0: any free "
                         "one)")
    if options.namespace:
        if not _NAMESPACE.match(options.namespace):
            raise ValueError(f"namespace {options.namespace!r}: expected an absolute ROS "
                             "namespace such as /case_1")
        if "/" + options.topic_prefix.strip("/") != options.namespace:
            raise ValueError(f"topic_prefix = {options.topic_prefix!r}: expected the namespace "
                             f"{options.namespace!r} (every topic of the run, /clock too, "
                             "lives under it)")
    timeout = options.plan_timeout_s
    if not (math.isfinite(timeout) and timeout > 0):
        raise ValueError(f"plan_timeout_s = {timeout!r}: expected a finite number of seconds > 0")
    delay = options.respawn_delay_s
    if not (math.isfinite(delay) and delay >= 0):
        raise ValueError(f"respawn_delay_s = {delay!r}: expected a finite number of seconds >= 0")
    if options.max_restarts < 0:
        raise ValueError(f"max_restarts = {options.max_restarts!r}: expected an integer >= 0")
    if not -1 <= options.pause_at_step < scenario.n_steps:
        raise ValueError(f"pause_at_step = {options.pause_at_step!r}: expected a step "
                         f"0..{scenario.n_steps - 1} of the scenario ({scenario.n_steps} "
                         "steps)")
    source = make_wave_source(scenario.wave, default_params())
    scenario.check_covered(source, int(round(scenario.horizon_s / scenario.step_s)) - 1)
