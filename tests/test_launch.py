"""The launch file ``degwec_bringup/launch/degwec.launch.py`` and its arguments.

``launch`` and ``launch_ros`` come with a full ROS 2 install only (no PyPI wheels), so:

* the launch file is read as source (its AST names the nodes, the respawning ones, the
  parameter files, the end-of-run handler);
* what it decides lives in :mod:`degwec_system.launch_plan` (plain Python) and is tested
  here directly: the parameters a launch gives each node equal those of ``degwec run`` with
  the equivalent options, apart from the documented differences;
* the plant's ``exit_on_finish`` (which ends a launch) and the precedence of the launch's
  parameters over a node's own file are checked with rclpy;
* where ``launch_ros`` is importable the description is loaded and its actions inspected.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from helpers import spin_until

from degwec_cli.run import add_arguments, run_options_from_args
from degwec_cli.simulate import add_scenario_arguments, scenario_from_args
from degwec_system import launch_plan as launch_args
from degwec_system.launch_plan import ARGUMENTS, LaunchArgumentError, launch_plan
from degwec_system.node_params import RunOptions, node_parameters

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
LAUNCH_FILE = SRC / "degwec_bringup" / "launch" / "degwec.launch.py"
RECORD = str(REPO / "tests" / "data" / "wave_records_excerpt.csv")
SEA_SCHEDULE = str(REPO / "src" / "degwec_plant" / "config" / "seas" / "storm_3000s.yaml")

#: node name -> (package, executable); the recorder is optional (record:=true)
EXPECTED_NODES = {
    "wave": ("degwec_plant", "degwec-wave"),
    "plant": ("degwec_plant", "degwec-plant"),
    "mpc": ("degwec_mpc", "degwec-mpc"),
    "weight_ctrl": ("degwec_weight_ctrl", "degwec-weight-ctrl"),
}
RECORDER = ("recorder", "degwec_bag", "degwec-recorder")
CLOCK_SOURCE = "plant"  # publishes /clock, never on sim time itself; its exit ends the launch
RESPAWN = {"wave", "mpc", "weight_ctrl", "estimator"}
#: the optional estimator (estimator:=kf)
ESTIMATOR = ("estimator", "degwec_estimator", "degwec-estimator")
#: arguments the launch file had before the scenario arguments; they keep working
EARLIER_ARGUMENTS = {"topic_prefix", "use_sim_time", "record", "bag_path"}


def _tree() -> ast.Module:
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


def _module_constant(name: str):
    for node in _tree().body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{LAUNCH_FILE.name} defines no constant {name}")


def _assigned(name: str) -> ast.expr:
    for node in _tree().body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return node.value
    raise AssertionError(f"{LAUNCH_FILE.name} assigns no {name}")


def _calls(name: str) -> list[ast.Call]:
    return [n for n in ast.walk(_tree()) if isinstance(n, ast.Call)
            and (getattr(n.func, "id", None) == name or getattr(n.func, "attr", None) == name)]


def _keywords(call: ast.Call) -> dict[str, str]:
    return {k.arg: ast.unparse(k.value) for k in call.keywords if k.arg}


def _setup_installs_config(pkg: str) -> bool:
    return "'/config', glob('config/*.yaml')" in (SRC / pkg / "setup.py").read_text()


# ------------------------------------------------------------- the launch file as source
def test_launch_file_is_installed_by_setup_py():
    assert LAUNCH_FILE.is_file()
    assert "glob('launch/*.launch.py')" in (SRC / "degwec_bringup" / "setup.py").read_text()


def test_launch_file_names_the_nodes_and_the_respawning_ones():
    # the launch file takes its nodes from the system's one table of nodes
    assert ast.unparse(_assigned("NODES")) == ('tuple((launch_node(name) for name in '
                                               "('wave', 'plant', 'mpc', 'weight_ctrl')))")
    assert ast.unparse(_assigned("RECORDER")) == "launch_node('recorder')"
    assert ast.unparse(_assigned("ESTIMATOR")) == "launch_node('estimator')"
    nodes = {name: (pkg, exe) for name, pkg, exe in
             (launch_args.launch_node(n) for n in ("wave", "plant", "mpc", "weight_ctrl"))}
    assert nodes == EXPECTED_NODES
    assert launch_args.launch_node("recorder") == RECORDER
    # every node's executable is a console script of its package, and its module exists
    for name, (package, executable, module) in launch_args.NODES.items():
        assert module.startswith(f"{package}.nodes."), name
        assert executable in (SRC / package / "setup.py").read_text(), name
    assert _module_constant("CLOCK_SOURCE") == CLOCK_SOURCE
    # the respawned nodes are degwec run's, defined once
    (assign,) = [n for n in _tree().body if isinstance(n, ast.Assign)
                 and any(getattr(t, "id", None) == "RESPAWN" for t in n.targets)]
    assert ast.unparse(assign.value) == "RESPAWNED"
    assert set(launch_args.RESPAWNED) == RESPAWN


def test_launch_file_declares_every_argument_and_the_parameter_files():
    declared = [ast.unparse(call.args[0]) for call in _calls("DeclareLaunchArgument")]
    assert "argument.name" in declared and "f'{name}_params'" in declared
    loops = [n for n in ast.walk(_tree()) if isinstance(n, ast.For)]
    assert any(ast.unparse(loop.iter) == "ARGUMENTS" and ast.unparse(loop.target) == "argument"
               for loop in loops), "expected `for argument in ARGUMENTS:` declaring them"
    text = LAUNCH_FILE.read_text()
    assert "from degwec_system.launch_plan import" in text
    assert "FindPackageShare(package)" in text and '"config"' in text


def test_launch_file_wires_respawn_parameters_and_the_end_of_the_run():
    (node,) = _calls("Node")
    keywords = _keywords(node)
    assert keywords["respawn"] == "respawn"
    assert keywords["respawn_delay"] == "plan.respawn_delay_s if respawn else None"
    assert keywords["respawn_max_retries"] == "plan.max_restarts if respawn else -1"
    assert keywords["parameters"] == "[*own_file, str(files[name])]"  # the arguments win
    assert keywords["additional_env"] == "plan.environment"  # degwec run's discovery profile
    (handler,) = _calls("OnProcessExit")  # one per node, in a generator
    assert _keywords(handler) == {"target_action": "node", "on_exit": "exited"}
    (shutdown,) = _calls("OnShutdown")
    assert _keywords(shutdown) == {"on_shutdown": "shutting_down"}
    (emit,) = _calls("EmitEvent")
    assert ast.unparse(emit.keywords[0].value).startswith("Shutdown(reason=")
    assert _calls("OpaqueFunction") and _calls("launch_plan") and _calls("LaunchEnding")


def _ending(max_restarts=2):
    return launch_args.LaunchEnding(["plant", "wave", "mpc", "weight_ctrl"],
                                    respawning=["wave", "mpc", "weight_ctrl"],
                                    max_restarts=max_restarts, clock_source="plant")


def test_the_end_of_the_scenario_ends_the_launch_and_the_last_line_says_so():
    ending = _ending()
    assert ending.exited("mpc", -9, shutting_down=False) is None  # launch restarts it
    reason = ending.exited("plant", 0, shutting_down=False)
    assert reason == "the plant has ended (end of the scenario)"
    ending.shutdown(reason)
    for name in ("wave", "mpc", "weight_ctrl"):
        assert not ending.done
        ending.exited(name, 0, shutting_down=True)
    assert ending.done and ending.last_line == "degwec: the scenario finished"


def test_a_node_that_used_up_its_restarts_ends_the_launch_naming_it():
    ending = _ending(max_restarts=2)
    assert ending.exited("mpc", -9, False) is None
    assert ending.exited("mpc", -9, False) is None
    reason = ending.exited("mpc", -9, False)
    assert reason.startswith("the mpc node died 3 times, its 2 restarts (max_restarts) used up")
    ending.shutdown(reason)
    assert ending.failed and "mpc node died 3 times" in ending.last_line


def test_ctrl_c_is_an_interruption_and_a_failed_plant_a_failure():
    ending = _ending()
    ending.shutdown("ctrl-c (SIGINT)")
    assert ending.exited("plant", 0, shutting_down=True) is None  # not "end of the scenario"
    assert ending.last_line == ("degwec: interrupted (ctrl-c (SIGINT)) before the end of the "
                                "scenario")
    failed = _ending()
    assert "exited with code 1" in failed.exited("plant", 1, False)
    assert failed.failed and "the plant failed: exit code 1" in failed.last_line


def test_the_nodes_get_the_quick_discovery_profile(tmp_path):
    env = launch_args.discovery_environment(tmp_path, environ={})
    assert set(env) == {"FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"}
    assert "degwec_quick_discovery" in Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).read_text()
    assert launch_args.discovery_environment(tmp_path, environ={
        "FASTDDS_DEFAULT_PROFILES_FILE": "own.xml"}) == {}


@pytest.mark.parametrize("name", sorted(EXPECTED_NODES))
def test_parameter_file_exists_for_node(name):
    pkg, _ = EXPECTED_NODES[name]
    path = SRC / pkg / "config" / f"{name}.yaml"
    assert path.is_file(), f"{path.relative_to(REPO)} is missing"
    assert _setup_installs_config(pkg), f"src/{pkg}/setup.py does not install config/*.yaml"
    document = yaml.safe_load(path.read_text())
    assert isinstance(document, dict) and len(document) == 1, \
        f"{path.name}: expected one node key (/** or {name})"
    (key, section), = document.items()
    assert key in ("/**", name, f"/{name}"), f"{path.name}: node key {key!r}"
    parameters = section["ros__parameters"]
    sim_time = name != CLOCK_SOURCE
    assert parameters.get("use_sim_time") is sim_time, \
        f"{path.name}: use_sim_time must be {str(sim_time).lower()}"
    assert parameters.get("topic_prefix", "/degwec") == "/degwec"


# ------------------------------------------------- the arguments (no launch, no ROS)
def _run_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser


def test_every_scenario_option_of_degwec_run_is_a_launch_argument_with_its_default(tmp_path):
    scenario_only = argparse.ArgumentParser()
    add_scenario_arguments(scenario_only)
    scenario_dests = set(vars(scenario_only.parse_args([])))
    by_dest = {a.dest: a for a in ARGUMENTS if a.dest}
    assert scenario_dests <= set(by_dest), f"missing: {sorted(scenario_dests - set(by_dest))}"
    assert {"realtime", "plan_timeout", "solve_time_limit", "topic_prefix"} <= set(by_dest)
    names = {a.name for a in ARGUMENTS}
    assert EARLIER_ARGUMENTS | {"respawn_delay", "state_file"} <= names
    assert len(names) == len(ARGUMENTS)
    defaults = _run_parser().parse_args([])
    # Left out, degwec run's --realtime means lockstep and --topic-prefix /degwec; a launch
    # argument always has a value: realtime:=0 and topic_prefix:=/degwec say the same.
    # plant_param:= (empty) says what no --plant-param says: no factors
    spelled_out = {"realtime": 0.0, "topic_prefix": "/degwec", "plant_param": ()}
    for dest, argument in by_dest.items():
        assert argument.name == dest  # --wave-record -> wave_record:=
        value = launch_args.parse_value(argument, launch_args.default_text(argument))
        assert value == spelled_out.get(dest, getattr(defaults, dest)), dest
    assert launch_args.launch_plan({}, run_dir=tmp_path).options == \
        run_options_from_args(defaults)


def _expected_from_degwec_run(argv: list[str], plan) -> dict:
    """node_parameters of the scenario ``degwec run ARGV`` builds, without a run monitor,
    plus the documented additions of a launch."""
    args = _run_parser().parse_args(argv)
    scenario = scenario_from_args(args)
    assert plan.scenario == scenario
    options = run_options_from_args(args)  # what degwec run runs with
    expected = node_parameters(scenario, options, monitored=False)
    expected["plant"].update(exit_on_finish=True, use_sim_time=False)
    expected["weight_ctrl"]["state_file"] = plan.state_file
    return expected


#: (launch arguments, the equivalent degwec run options); BAG stands for a new bag path
EQUIVALENT = {
    "defaults": ({}, []),
    "record, fixed w2": (
        {"duration": "100", "wave_record": RECORD, "wave_column": "seed_4_Nm",
         "plant": "nominal", "w2": "0.25", "record": "true", "bag_path": "BAG"},
        ["--duration", "100", "--wave-record", RECORD, "--wave-column", "seed_4_Nm",
         "--plant", "nominal", "--w2", "0.25", "--bag", "BAG"]),
    "adaptive with targets": (
        {"adaptive": "true", "damage_target": "0.2", "target_time": "1200",
         "eval_every": "10", "n_weights": "9", "seed": "7", "forecast_error": "0.1",
         "forecast_seed": "3"},
        ["--adaptive", "--damage-target", "0.2", "--target-time", "1200", "--eval-every",
         "10", "--n-weights", "9", "--seed", "7", "--forecast-error", "0.1",
         "--forecast-seed", "3"]),
    "budget supervisor": (
        {"adaptive": "true", "supervisor": "budget", "damage_target": "0.3"},
        ["--adaptive", "--supervisor", "budget", "--damage-target", "0.3"]),
    "adaptive from an index, real time": (
        {"adaptive": "True", "index": "3", "realtime": "10", "solve_time_limit": "1.5",
         "topic_prefix": "/wec1", "horizon": "30", "step": "0.25", "duration": "50",
         "t0": "12.5", "substeps": "4", "wave_scale": "0.5"},
        ["--adaptive", "--index", "3", "--realtime", "10", "--solve-time-limit", "1.5",
         "--topic-prefix", "/wec1", "--horizon", "30", "--step", "0.25", "--duration", "50",
         "--t0", "12.5", "--substeps", "4", "--wave-scale", "0.5"]),
    "causal AR forecast": (
        {"forecast": "ar", "ar_order": "24", "ar_window": "120", "ar_fit_interval": "1",
         "ar_refit_interval": "10", "ar_ridge": "1e-08", "wave_record": RECORD,
         "wave_column": "seed_1_Nm", "duration": "200"},
        ["--forecast", "ar", "--ar-order", "24", "--ar-window", "120", "--ar-fit-interval",
         "1", "--ar-refit-interval", "10", "--ar-ridge", "1e-8", "--wave-record", RECORD,
         "--wave-column", "seed_1_Nm", "--duration", "200"]),
    "from measurements": (
        {"estimator": "kf", "estimator_model": "rw", "sensor_rate": "10", "angle_noise": "0.02",
         "velocity_noise": "off", "plant_param": "capacitance_C0=1.1,inertia=0.95",
         "forecast": "ar", "duration": "120"},
        ["--estimator", "kf", "--estimator-model", "rw", "--sensor-rate", "10",
         "--angle-noise", "0.02", "--velocity-noise", "off", "--plant-param",
         "capacitance_C0=1.1", "--plant-param", "inertia=0.95", "--forecast", "ar",
         "--duration", "120"]),
    "scheduled sea": (
        {"sea_schedule": SEA_SCHEDULE, "seed": "4", "duration": "120"},
        ["--sea-schedule", SEA_SCHEDULE, "--seed", "4", "--duration", "120"]),
    "fixed index, record column by number": (
        {"index": "4", "plan_timeout": "3", "wave_record": RECORD, "wave_column": "1",
         "duration": "60"},
        ["--index", "4", "--plan-timeout", "3", "--wave-record", RECORD, "--wave-column",
         "1", "--duration", "60"]),
}


@pytest.mark.parametrize("case", sorted(EQUIVALENT))
def test_launch_gives_each_node_the_parameters_of_degwec_run(case, tmp_path):
    values, argv = EQUIVALENT[case]
    bag = str(tmp_path / "bag")
    values = {k: bag if v == "BAG" else v for k, v in values.items()}
    argv = [bag if v == "BAG" else v for v in argv]
    plan = launch_plan(values, run_dir=tmp_path / "launch")
    assert plan.parameters == _expected_from_degwec_run(argv, plan)
    assert plan.recording == ("--bag" in argv)
    assert set(plan.parameters) == set(EXPECTED_NODES) | ({"recorder"} if plan.recording
                                                          else set()) \
        | ({"estimator"} if "--estimator" in argv else set())


def test_the_launch_differs_from_degwec_run_only_by_the_monitor_and_the_documented_keys(
        tmp_path):
    from degwec_system.node_params import node_commands

    bag = str(tmp_path / "bag")
    plan = launch_plan({"record": "true", "bag_path": bag, "adaptive": "true"},
                       run_dir=tmp_path)
    args = _run_parser().parse_args(["--bag", bag, "--adaptive"])
    options = RunOptions(bag=bag)
    run = node_parameters(scenario_from_args(args), options)  # monitored, as degwec run
    assert set(node_commands(scenario_from_args(args), options)) == set(run)
    differences = {name: {key for key in run[name].keys() | plan.parameters[name].keys()
                          if run[name].get(key) != plan.parameters[name].get(key)}
                   for name in run}
    assert differences == {
        # no monitor holds the plant or reads its state, costs and status
        "plant": {"hold", "min_state_subscribers", "min_costs_subscribers",
                  "min_status_subscribers", "exit_on_finish", "use_sim_time"},
        "weight_ctrl": {"state_file"}, "wave": set(), "mpc": set(), "recorder": set()}
    assert plan.parameters["plant"]["hold"] is False
    assert plan.parameters["plant"]["min_status_subscribers"] == 1  # the recorder


@pytest.mark.parametrize("record", [False, True])
def test_use_sim_time_false_runs_the_nodes_on_the_wall_clock(record, tmp_path):
    values = {"use_sim_time": "false"}
    if record:
        values.update(record="true", bag_path=str(tmp_path / "bag"))
    params = launch_plan(values, run_dir=tmp_path).parameters
    assert {name: p["use_sim_time"] for name, p in params.items()} == \
        {name: False for name in params}
    assert params["plant"]["min_clock_subscribers"] == (1 if record else 0)


def test_supervisor_state_file_is_per_run_and_never_a_stale_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run_dir = tmp_path / "log"
    plan = launch_plan({}, run_dir=run_dir)
    assert plan.state_file == str(run_dir / "weight_ctrl_state.json")
    plan = launch_plan({"record": "true", "bag_path": "runs/a"}, run_dir=run_dir)
    assert plan.state_file == str(Path("runs") / "a_weight_ctrl_state.json")
    assert plan.options.bag == "runs/a"
    # record without bag_path: the recorder's default name, here
    plan = launch_plan({"record": "true"}, run_dir=run_dir)
    stamp = datetime.datetime.strptime(plan.options.bag, "degwec_%Y_%m_%d-%H_%M_%S")
    assert abs((datetime.datetime.now() - stamp).total_seconds()) < 3600
    # a state file left from an earlier run is refused; named on purpose, it is used
    (tmp_path / "runs").mkdir()
    stale = tmp_path / "runs" / "a_weight_ctrl_state.json"
    stale.write_text("{}")
    with pytest.raises(LaunchArgumentError, match="a_weight_ctrl_state.json exists already"):
        launch_plan({"record": "true", "bag_path": "runs/a"}, run_dir=run_dir)
    plan = launch_plan({"record": "true", "bag_path": "runs/a", "state_file": str(stale)},
                       run_dir=run_dir)
    assert plan.parameters["weight_ctrl"]["state_file"] == str(stale)
    # bag_path without record:=true records nothing (as before)
    assert not launch_plan({"bag_path": "runs/b"}, run_dir=run_dir).recording


@pytest.mark.parametrize("values, message", [
    ({"duration": "ten"}, r"launch argument duration:='ten': expected a number"),
    ({"duration": "inf"}, r"duration:='inf': expected a finite number"),
    ({"duration": "-5"}, r"duration:=-5.0: expected a finite number > 0"),
    ({"horizon": "10.3"}, r"horizon:=10.3: expected a multiple of step \(0.5\)"),
    ({"forecast": "noisy"}, r"forecast:='noisy' with forecast_error:=0: expected a relative "
     r"error > 0 \(forecast_error:=REL\)"),
    ({"seed": "1.5"}, r"launch argument seed:='1.5': expected an integer"),
    ({"adaptive": "maybe"}, r"adaptive:='maybe': expected true or false"),
    ({"plant": "coarse"}, r"plant:='coarse': expected one of fine, nominal"),
    ({"w2": "1.5"}, r"w2:=1.5: expected a number in \[0, 1\]"),
    ({"index": "20"}, r"index:=20: expected 1..15"),
    ({"realtime": "-1"}, r"realtime:='-1': expected a factor > 0, or 0 for lockstep"),
    ({"respawn_delay": "-1"}, r"respawn_delay:='-1': expected a number >= 0"),
    ({"solve_time_limit": "20"},
     r"solve_time_limit:=20.0: expected less than the plan timeout \(plan_timeout:="),
    ({"wave_record": RECORD}, r"given without a column: expected wave_column:=NAME"),
    ({"wave_record": RECORD, "wave_column": "seed_4_Nm", "duration": "700"},
     r"the wave record covers \[0, 680\] s, shorter than the run needs: \[0, 759.5\] s .*"
     r"expected a duration of at most 620.5 s"),
    ({"wave_record": "missing.csv", "wave_column": "x"}, r"missing.csv"),
    ({"sea_schedule": "missing_sea.yaml"}, r"sea schedule missing_sea.yaml: no such file"),
    ({"duraton": "10"}, r"unknown launch argument\(s\) \['duraton'\]"),
])
def test_bad_argument_values_are_refused_naming_them(values, message, tmp_path):
    with pytest.raises(ValueError, match=message) as info:
        launch_plan(values, run_dir=tmp_path)
    assert "\n" not in str(info.value)


def test_an_existing_bag_is_refused(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    launch_plan({"record": "true", "bag_path": str(bag)}, run_dir=tmp_path)  # empty: fine
    (bag / "metadata.yaml").write_text("x")
    with pytest.raises(LaunchArgumentError, match="bag_path:=.*exists already"):
        launch_plan({"record": "true", "bag_path": str(bag)}, run_dir=tmp_path)


def test_parameter_files_keep_the_types(tmp_path):
    plan = launch_plan({"wave_record": RECORD, "wave_column": "1", "duration": "60",
                        "record": "true", "bag_path": str(tmp_path / "bag")}, run_dir=tmp_path)
    files = launch_args.write_parameter_files(plan.parameters, tmp_path / "params")
    assert set(files) == set(plan.parameters)
    for name, path in files.items():
        document = yaml.safe_load(path.read_text())
        assert document == {"/**": {"ros__parameters": plan.parameters[name]}}
    plant = yaml.safe_load(files["plant"].read_text())["/**"]["ros__parameters"]
    assert plant["wave_column"] == "1" and plant["duration_s"] == 60.0


def test_shutdown_reason_and_description():
    assert "end of the scenario" in launch_args.shutdown_reason(0)
    assert "code -9" in launch_args.shutdown_reason(-9)
    plan = launch_plan({"adaptive": "true", "realtime": "10"}, run_dir="/nonexistent")
    assert "adaptive weights from index 6" in plan.describe()
    assert "real time x10" in plan.describe()


# ----------------------------------------------------------------- with rclpy (nodes)
@pytest.mark.ros
def test_launch_parameters_override_the_nodes_own_file(tmp_path):
    """The order the launch gives the files in: the node's file, then the arguments'."""
    import rclpy
    from rclpy.context import Context

    from degwec_plant.nodes.plant_node import PlantNode

    own = tmp_path / "my_plant.yaml"
    own.write_text(yaml.safe_dump({"/plant": {"ros__parameters": {
        "duration_s": 100.0, "resend_after_s": 2.5, "wave_seed": 9}}}))
    plan = launch_plan({"duration": "30", "wave_record": RECORD, "wave_column": "1"},
                       run_dir=tmp_path)
    files = launch_args.write_parameter_files(plan.parameters, tmp_path / "params")
    context = Context()
    rclpy.init(args=["plant", "--ros-args", "--params-file", str(own),
                     "--params-file", str(files["plant"])], context=context)
    try:
        node = PlantNode(context=context)
        get = lambda name: node.get_parameter(name).value  # noqa: E731
        assert get("duration_s") == 30.0  # the launch argument wins over the file
        assert get("wave_seed") == 1  # a scenario parameter: always the arguments' value
        assert get("resend_after_s") == 2.5  # what the arguments do not set: the file
        assert get("wave_column") == "1" and get("exit_on_finish") is True
        node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.ros
def test_plant_with_exit_on_finish_publishes_its_final_status_then_exits(ros_context,
                                                                        executor):
    """What ends a launch: the plant process ends by itself once the scenario is over."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from degwec_ros import topics as itf
    from degwec_ros.messages import status_values


    node = Node("launch_test_listener", context=ros_context)
    statuses = []
    node.create_subscription(DiagnosticArray, itf.topic("/degwec", itf.TOPIC_PLANT_STATUS),
                             lambda msg: statuses.append(status_values(msg)), itf.STATUS)
    executor.add_node(node)
    # No other node: every period times out to the safe input; the plant waits for this
    # listener (min_status_subscribers) so that it sees every status.
    proc = subprocess.Popen(
        [sys.executable, "-m", "degwec_plant.nodes.plant_node", "--ros-args",
         "-p", "exit_on_finish:=true", "-p", "duration_s:=2.0", "-p", "plant_mode:=nominal",
         "-p", "plan_timeout_s:=0.01", "-p", "min_state_subscribers:=0",
         "-p", "min_costs_subscribers:=0", "-p", "min_status_subscribers:=1"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    try:
        assert spin_until(executor, lambda: proc.poll() is not None, timeout_s=60.0), \
            "the plant did not exit after its scenario"
        output = proc.stdout.read()
        assert proc.returncode == 0, output
        assert spin_until(executor, lambda: any(s.get("event") == "finished"
                                                for s in statuses), timeout_s=5.0), output
        final = next(s for s in statuses if s.get("event") == "finished")
        assert final["finished"] == "true" and final["steps"] == "4"
        assert "scenario finished: exiting (exit_on_finish)" in output
        assert "not every reader acknowledged" not in output
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        proc.stdout.close()
        node.destroy_node()


# ---------------------------------------------------------------- with launch installed
def _load_description():
    spec = importlib.util.spec_from_file_location("degwec_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, module.generate_launch_description()


def _text(value, context) -> str:
    """A str, or a substitution (list) performed in ``context``."""
    if isinstance(value, str):
        return value
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions

    return perform_substitutions(context, normalize_to_list_of_substitutions(value))


@pytest.mark.parametrize("record", [False, True])
def test_launch_description_actions(record, tmp_path, monkeypatch):
    pytest.importorskip("launch_ros", reason="launch_ros is not installed (full ROS only)")
    import launch.logging
    from launch import LaunchContext
    from launch.actions import (
        DeclareLaunchArgument,
        EmitEvent,
        OpaqueFunction,
        RegisterEventHandler,
    )
    from launch.event_handlers import OnProcessExit
    from launch_ros.actions import Node

    module, description = _load_description()
    arguments = {e.name: e for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    assert set(arguments) == {a.name for a in ARGUMENTS} | \
        {f"{n}_params" for n in [*EXPECTED_NODES, ESTIMATOR[0]]}
    (opaque,) = [e for e in description.entities if isinstance(e, OpaqueFunction)]

    # Argument defaults, except the parameter files: those look the packages up in the ament
    # index, which needs a built and sourced workspace; stand-in files take their place.
    context = LaunchContext()
    for argument in arguments.values():
        if argument.name.endswith("_params"):
            stand_in = tmp_path / f"{argument.name}.yaml"
            stand_in.write_text("/**:\n  ros__parameters: {}\n")
            context.launch_configurations[argument.name] = str(stand_in)
        else:
            context.launch_configurations[argument.name] = _text(argument.default_value, context)
    values = {"duration": "40", "adaptive": "true", "respawn_delay": "2.5"}
    if record:
        values.update(record="true", bag_path=str(tmp_path / "bag"))
    context.launch_configurations.update(values)
    run_dir = tmp_path / "launch_log"
    run_dir.mkdir()
    monkeypatch.setattr(launch.logging.launch_config, "_log_dir", str(run_dir))

    entities = opaque.execute(context)
    nodes = {_text(node._Node__node_name, context): node  # the name given (internal)
             for node in entities if isinstance(node, Node)}
    expected_nodes = {**EXPECTED_NODES, **({RECORDER[0]: RECORDER[1:]} if record else {})}
    assert {name: (_text(n.node_package, context), _text(n.node_executable, context))
            for name, n in nodes.items()} == expected_nodes

    plan = launch_plan(values, run_dir=run_dir)
    for name, node in nodes.items():
        respawn = node._ExecuteLocal__respawn
        respawn = respawn if isinstance(respawn, bool) else _text(respawn, context) == "True"
        assert respawn is (name in RESPAWN), name
        assert node._ExecuteLocal__respawn_delay == (2.5 if name in RESPAWN else None), name
        files = [Path(_text(p.param_file, context)) for p in node._Node__parameters]
        own = [] if name == RECORDER[0] else [tmp_path / f"{name}_params.yaml"]
        assert files[:-1] == own, name  # the node's own file first, then the arguments'
        given = yaml.safe_load(files[-1].read_text())["/**"]["ros__parameters"]
        assert given == plan.parameters[name], name
        assert files[-1].parent == run_dir / "degwec"

    (handler,) = [e for e in entities if isinstance(e, RegisterEventHandler)]
    assert isinstance(handler.event_handler, OnProcessExit)
    assert handler.event_handler.matches(_exited(nodes[CLOCK_SOURCE], 0))
    assert not handler.event_handler.matches(_exited(nodes["mpc"], 0))
    for code, reason in ((0, "end of the scenario"), (1, "code 1")):
        actions = module.end_of_run(_exited(nodes[CLOCK_SOURCE], code), context)
        (emit,) = [a for a in actions if isinstance(a, EmitEvent)]
        assert reason in emit.event.reason


def _exited(action, returncode):
    from launch.events.process import ProcessExited

    return ProcessExited(action=action, name="n", cmd=["x"], cwd=None, env=None, pid=1,
                         returncode=returncode)
