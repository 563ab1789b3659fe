"""The arguments of ``launch/degwec.launch.py`` and what they give each node (no rclpy,
no ``launch`` import, so that all of it is tested without a ROS install).

Every scenario option of ``degwec run`` is a launch argument of the same name with ``_`` for
``-`` and the same default (``--wave-record`` -> ``wave_record:=``, ``--adaptive`` ->
``adaptive:=true``), and so are ``--realtime``, ``--plan-timeout``, ``--solve-time-limit``
and ``--topic-prefix``: both come from the one table of :mod:`degwec_system.options`.
:func:`launch_plan` turns the argument strings into the
:class:`~degwec_system.scenario.Scenario` and :class:`~.node_params.RunOptions` that
``degwec run`` would build from those options (through the same
:func:`~degwec_system.options.scenario_from_options`), and the node parameters into
:func:`~.node_params.node_parameters` of them with ``monitored=False``.  What only a launch
adds (:func:`launch_plan` says it, the README lists it): the plant ends its process when the
scenario is finished (``exit_on_finish``), the supervisor keeps its state in a file (so a
respawned one resumes), and ``use_sim_time:=false`` runs the nodes on the wall clock.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import os
import re
from pathlib import Path
from typing import Mapping

import yaml

from degwec_plant.excitation import WaveError
from degwec_plant.sensors import VELOCITY_OFF
from degwec_system.node_params import (
    NODES,
    RESPAWNED,
    SUPERVISOR_STATE_FILE,
    RunOptions,
    check_run,
    node_parameters,
)
from degwec_system.options import (
    RUN_OPTIONS,
    SCENARIO_OPTIONS,
    Option,
    option_defaults,
    parse_plant_params,
    parse_velocity_noise,
    run_options_from,
    run_options_in_words,
    scenario_from_options,
)
from degwec_system.ros_env import PROFILE_VARIABLES, discovery_profile
from degwec_system.scenario import Scenario

__all__ = ["Argument", "ARGUMENTS", "SCENARIO_ARGUMENTS", "SYSTEM_ARGUMENTS",
           "LaunchArgumentError", "LaunchPlan", "launch_plan", "parse_value", "default_text",
           "default_bag_path", "write_parameter_files", "shutdown_reason", "STATE_FILE_NAME",
           "LaunchEnding", "discovery_environment", "NODES", "launch_node",
           "RESPAWNED"]

#: Default name of the supervisor's state file in the launch's own directory.
STATE_FILE_NAME = SUPERVISOR_STATE_FILE

_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")


class LaunchArgumentError(ValueError):
    """A launch argument that cannot be used; the message names it, its value and what was
    expected."""


@dataclasses.dataclass(frozen=True)
class Argument:
    """One launch argument."""

    name: str
    kind: str
    """``float``, ``int``, ``bool``, ``str``, ``choice`` or ``float_or_empty``."""
    description: str
    default: str | None = None
    """Default text; None: the default of the ``degwec run`` option ``dest``."""
    dest: str = ""
    """The attribute of ``degwec run``'s parsed options this argument stands for."""
    choices: tuple[str, ...] = ()


def _description(option: Option) -> str:
    """The help text of an option as a launch argument's description: no ``(default ...)``
    (a launch shows the default itself), option names as launch argument names."""
    text = re.sub(r" ?\(default %\(default\)s\)|;? default %\(default\)s", "", option.help)
    text = text.replace("(default %(default)s; ", "(")
    return re.sub(r"--([a-z][a-z0-9-]*)", lambda m: m.group(1).replace("-", "_"), text)


def _argument(option: Option, **kw) -> Argument:
    # a choice whose default is none of its values (forecast: empty = by forecast_error) is
    # a string for the launch; the scenario checks it
    choice = bool(option.choices) and option.default in option.choices
    kind = kw.pop("kind", "choice" if choice else "str" if option.choices else option.kind)
    return Argument(option.name, kind, kw.pop("description", _description(option)),
                    dest=option.name, choices=option.choices if choice else (), **kw)


#: The scenario options of ``degwec run`` (every one of them; tests/test_launch.py checks).
SCENARIO_ARGUMENTS = tuple(_argument(option) for option in SCENARIO_OPTIONS)

_RUN = {option.name: option for option in RUN_OPTIONS}

#: How the system runs (``degwec run``'s system options that make sense in a launch, and
#: the launch's own).
SYSTEM_ARGUMENTS = (
    _argument(_RUN["realtime"], kind="float", default="0",
              description="real time scaled by this factor (e.g. 1 or 10); 0: lockstep "
                          "simulated time, as fast as the solver"),
    _argument(_RUN["plan_timeout"], description="lockstep: wall time the plant waits for a "
              "plan before it applies u = 0 [s]"),
    _argument(_RUN["solve_time_limit"], default="", description="the MPC's wall-time limit "
              "per solve [s], 0 = none; empty: none in lockstep, 2 s in real time"),
    _argument(_RUN["topic_prefix"], default=RunOptions().topic_prefix,
              description="namespace of every topic of the system"),
    Argument("use_sim_time", "bool", "run the nodes other than the plant on the plant's "
             "/clock", default="true"),
    Argument("record", "bool", "also start the MCAP recorder (rosbag2-compatible bag)",
             default="false"),
    Argument("bag_path", "str", "bag directory of the recorder (a new one; default: "
             "degwec_<date-time>)", default=""),
    Argument("foxglove", "bool", "also serve every topic to Foxglove (degwec-foxglove, "
             "ws://127.0.0.1:foxglove_port)", default="false"),
    Argument("foxglove_port", "int", "TCP port of the Foxglove bridge (0: any free port)",
             default="8765"),
    Argument("respawn_delay", "float", "wall time before a dead wave, mpc, weight_ctrl or "
             "estimator node is started again [s]", default="1.0"),
    _argument(_RUN["max_restarts"], description="restarts per node; one more death ends the "
              "launch (as degwec run --max-restarts)"),
    Argument("state_file", "str", "the supervisor's state file (a respawned supervisor "
             "resumes from it); default: beside the bag (<bag_path>_weight_ctrl_state.json) "
             "when recording, else in the launch's log directory", default=""),
)

ARGUMENTS = SCENARIO_ARGUMENTS + SYSTEM_ARGUMENTS


def default_text(argument: Argument) -> str:
    """The default of a launch argument, as text."""
    if argument.default is not None:
        return argument.default
    value = option_defaults()[argument.dest]
    if isinstance(value, bool):
        return "true" if value else "false"
    if argument.kind == "pairs":
        return ",".join(f"{name}={factor:g}" for name, factor in value)
    if argument.kind == "float_or_off" and value is None:
        return VELOCITY_OFF
    return "" if value is None else str(value)


def parse_value(argument: Argument, text: str):
    """The value of one argument string; :class:`LaunchArgumentError` if it has none."""
    shown = f"launch argument {argument.name}:={text!r}"
    kind = argument.kind
    if kind == "str":
        return text
    stripped = text.strip()
    if kind == "bool":
        if stripped.lower() in _TRUE:
            return True
        if stripped.lower() in _FALSE:
            return False
        raise LaunchArgumentError(f"{shown}: expected true or false")
    if kind == "choice":
        if stripped in argument.choices:
            return stripped
        raise LaunchArgumentError(f"{shown}: expected one of {', '.join(argument.choices)}")
    if kind == "int":
        try:
            return int(stripped)
        except ValueError:
            raise LaunchArgumentError(f"{shown}: expected an integer") from None
    if kind == "float_or_empty" and not stripped:
        return None
    if kind == "float_or_off":
        try:
            return parse_velocity_noise(stripped)
        except ValueError as exc:
            raise LaunchArgumentError(f"{shown}: {exc}") from None
    if kind == "pairs":
        try:
            return parse_plant_params(stripped)
        except ValueError as exc:
            raise LaunchArgumentError(f"{shown}: {exc}") from None
    try:
        value = float(stripped)
    except ValueError:
        raise LaunchArgumentError(f"{shown}: expected a number") from None
    if not math.isfinite(value):
        raise LaunchArgumentError(f"{shown}: expected a finite number")
    return value


@dataclasses.dataclass(frozen=True)
class LaunchPlan:
    """What a launch starts, resolved from its arguments."""

    scenario: Scenario
    options: RunOptions
    parameters: dict[str, dict[str, object]]
    """Parameters of every node by name (``recorder`` only when recording)."""
    respawn_delay_s: float
    state_file: str
    """The supervisor's state file."""
    environment: dict[str, str] = dataclasses.field(default_factory=dict)
    """Environment variables every node gets (the quick-discovery profile of degwec run)."""

    @property
    def max_restarts(self) -> int:
        return self.options.max_restarts

    @property
    def recording(self) -> bool:
        return bool(self.options.bag)

    def describe(self) -> str:
        """One line on what runs, for the launch's log."""
        s, factor = self.scenario, self.options.realtime_factor
        weights = (f"adaptive weights from index {s.index} ({s.supervisor} supervisor)"
                   if s.adaptive
                   else f"fixed index {s.index}" if s.index else f"fixed w2 = {s.w2:g}")
        if s.estimator != "none":
            weights += (f", from measurements ({s.estimator_config.label()}; sensors "
                        f"{s.sensor_config.label()})")
        text = (f"{s.duration_s:g} s of {s.wave.label}, {weights}, "
                f"{f'real time x{factor:g}' if factor > 0 else 'lockstep'}, "
                f"supervisor state {self.state_file}")
        return text + (f", recording into {self.options.bag}" if self.recording else "")


def default_bag_path(now: datetime.datetime | None = None) -> str:
    """The recorder's default bag directory ``degwec_YYYY_MM_DD-HH_MM_SS`` (its naming)."""
    return (now or datetime.datetime.now()).strftime("degwec_%Y_%m_%d-%H_%M_%S")


def launch_plan(values: Mapping[str, str], *, run_dir: str | Path) -> LaunchPlan:
    """Resolve the launch arguments ``values`` (name -> text; missing ones take their
    defaults) into the scenario, the run options and every node's parameters.

    ``run_dir``: the launch's own directory (its log directory), home of the supervisor's
    state file when nothing is recorded.  Raises :class:`ValueError` (a
    :class:`LaunchArgumentError`, :class:`~degwec_plant.wave_spec.ScenarioError` or
    :class:`~degwec_plant.excitation.WaveError`) naming the bad value, before anything starts.
    """
    unknown = sorted(set(values) - {a.name for a in ARGUMENTS})
    if unknown:
        raise LaunchArgumentError(f"unknown launch argument(s) {unknown}: expected names "
                                  f"among {sorted(a.name for a in ARGUMENTS)}")
    typed = {a.name: parse_value(a, values[a.name] if a.name in values else default_text(a))
             for a in ARGUMENTS}
    options_values = {a.dest: typed[a.name] for a in ARGUMENTS if a.dest}
    scenario = scenario_from_options(options_values, launch=True)
    if typed["realtime"] < 0:
        raise LaunchArgumentError(f"launch argument realtime:={values.get('realtime')!r}: "
                                  "expected a factor > 0, or 0 for lockstep")
    delay = typed["respawn_delay"]
    if delay < 0:
        raise LaunchArgumentError(f"launch argument respawn_delay:={values['respawn_delay']!r}"
                                  ": expected a number >= 0 [s]")

    bag = ""
    if typed["record"]:
        bag = typed["bag_path"] or default_bag_path()
        path = Path(bag)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise LaunchArgumentError(f"launch argument bag_path:={bag!r}: exists already and "
                                      "is not an empty directory: expected a new bag "
                                      "directory (a bag is never overwritten)")
    state_file = typed["state_file"]
    if not state_file:
        if bag:
            bagdir = Path(bag)
            state_file = str(bagdir.with_name(f"{bagdir.name}_{STATE_FILE_NAME}"))
        else:
            state_file = str(Path(run_dir) / STATE_FILE_NAME)
        if Path(state_file).exists():
            raise LaunchArgumentError(
                f"the supervisor's state file {state_file} exists already: a new run would "
                "start from that state; expected a new bag_path, or state_file:="
                f"{state_file} to resume from it on purpose")

    # degwec run's options from the same values: lockstep is --realtime left out there.
    options_values["realtime"] = typed["realtime"] or None
    options = run_options_from(options_values, bag=bag,
                               foxglove_port=typed["foxglove_port"] if typed["foxglove"]
                               else None)
    try:
        check_run(scenario, options)  # what degwec run refuses before it starts anything
    except WaveError:  # in the words of the sea already
        raise
    except ValueError as exc:  # it names the fields: say the launch arguments
        raise LaunchArgumentError(run_options_in_words(str(exc), launch=True)) from None
    parameters = node_parameters(scenario, options, monitored=False)
    # What only a launch adds: nobody stops the plant, so it ends the launch by exiting.
    parameters["plant"]["exit_on_finish"] = True
    parameters["plant"]["use_sim_time"] = False  # the plant is the clock
    # A respawned supervisor resumes from the state its predecessor saved.
    parameters["weight_ctrl"]["state_file"] = state_file
    if not typed["use_sim_time"]:
        for name in ("wave", "mpc", "weight_ctrl", "estimator", "recorder", "foxglove"):
            if name in parameters:
                parameters[name]["use_sim_time"] = False
        # Only a recorder subscribes to /clock then.
        parameters["plant"]["min_clock_subscribers"] = 1 if bag else 0
    return LaunchPlan(scenario, options, parameters, float(delay), state_file,
                      discovery_environment(run_dir))


def discovery_environment(run_dir: str | Path, environ: Mapping[str, str] | None = None
                          ) -> dict[str, str]:
    """The variables that give a launch's nodes degwec run's quick-discovery Fast DDS
    profile (:func:`degwec_system.ros_env.discovery_profile`, written into ``run_dir``);
    empty when the environment names a profile already or another middleware."""
    env = dict(os.environ if environ is None else environ)
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    if not discovery_profile(env, Path(run_dir)):
        return {}
    return {name: env[name] for name in PROFILE_VARIABLES}


def launch_node(name: str) -> tuple[str, str, str]:
    """``(node name, package, executable)`` of a node, as the launch file starts it."""
    package, executable, _ = NODES[name]
    return name, package, executable


def write_parameter_files(parameters: Mapping[str, Mapping[str, object]],
                          directory: str | Path) -> dict[str, Path]:
    """Write each node's parameters as a ROS parameter file ``DIR/<node>.params.yaml``
    (key ``/**``); returns the paths by node.  Given after a node's own parameter file, its
    values override that file's."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, params in parameters.items():
        path = out / f"{name}.params.yaml"
        document = {"/**": {"ros__parameters": {k: _plain(v) for k, v in params.items()}}}
        path.write_text(f"# parameters of the {name} node given by degwec.launch.py\n"
                        + yaml.safe_dump(document, sort_keys=False))
        paths[name] = path
    return paths


def _plain(value):
    """A value YAML writes as the ROS type it is (tuples as lists)."""
    if isinstance(value, tuple):
        return list(value)
    return value


def shutdown_reason(returncode: int | None) -> str:
    """Why the launch ends when the plant's process has exited by itself."""
    if returncode == 0:
        return "the plant has ended (end of the scenario)"
    return f"the plant exited with code {returncode} (the scenario was not finished)"


class LaunchEnding:
    """How a launch ends, from the exits of its node processes (no ``launch`` import: the
    launch file feeds it the events, the tests feed it by hand).

    The plant's own exit ends the run: 0 is the end of the scenario, anything else a failed
    plant.  A respawning node that dies more than ``max_restarts`` times (``launch`` does not
    start it again: ``respawn_max_retries``) ends it too, as ``degwec run`` does.  A shutdown
    that none of these asked for (Ctrl-C, SIGTERM) is an interruption.  :attr:`last_line`
    says which, once every node has exited.
    """

    def __init__(self, nodes, *, respawning, max_restarts: int, clock_source: str) -> None:
        self.running = set(nodes)
        self.respawning = set(respawning)
        self.max_restarts = int(max_restarts)
        self.clock_source = clock_source
        self.deaths = {name: 0 for name in self.respawning}
        self.outcome = ""
        self.failed = False

    def exited(self, name: str, returncode: int | None, shutting_down: bool) -> str | None:
        """A node's process exited; returns the reason to end the launch with, if this exit
        ends it (None: it goes on, or it is ending already)."""
        if shutting_down:
            self.running.discard(name)
            return None
        if name == self.clock_source:
            self.running.discard(name)
            self.outcome = ("the scenario finished" if returncode == 0 else
                            f"the plant failed: exit code {returncode} before the end of the "
                            "scenario")
            self.failed = returncode != 0
            return shutdown_reason(returncode)
        if name in self.respawning:
            self.deaths[name] += 1
            if self.deaths[name] > self.max_restarts:
                self.running.discard(name)
                self.outcome = (f"the {name} node died {self.deaths[name]} times, its "
                                f"{self.max_restarts} restarts (max_restarts) used up "
                                f"(last exit code {returncode}): the scenario was not "
                                "finished")
                self.failed = True
                return self.outcome
            return None  # launch starts it again
        self.running.discard(name)
        return None

    def shutdown(self, reason: str) -> None:
        """The launch is shutting down for ``reason``; an end nobody here asked for is an
        interruption."""
        if not self.outcome:
            self.outcome = f"interrupted ({reason}) before the end of the scenario"

    @property
    def done(self) -> bool:
        """Every node has exited."""
        return not self.running

    @property
    def last_line(self) -> str:
        return f"degwec: {self.outcome or 'ended'}"
