"""Bad configuration is refused at start with a message naming the key, option or line.

Covers the ``degwec simulate`` / ``degwec run`` options, the model parameter file, the wave
record, the nodes' ``--params-file`` (malformed YAML, unknown keys, wrong types, out-of-range
values, missing files), the weight supervisor's state file, and live parameter changes (refused
with the reason, the old value kept).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter

from degwec_cli.main import main as degwec_main
from degwec_plant.params import ParameterError, load_params
from degwec_plant.wave_records import RecordFormatError, WaveRecord
from degwec_system.options import FIELD_OPTIONS

ROOT = Path(__file__).resolve().parents[1]
PARAMS_YAML = ROOT / "src" / "degwec_plant" / "degwec_plant" / "data" / "degwec_params.yaml"
EXCERPT = ROOT / "tests" / "data" / "wave_records_excerpt.csv"
SEAS = ROOT / "tests" / "data" / "seas"
SHIPPED_SEAS = ROOT / "src" / "degwec_plant" / "config" / "seas"


# ------------------------------------------------------------------------------------------
# degwec simulate / degwec run options
# ------------------------------------------------------------------------------------------

def _record(tmp_path: Path, rows: list[str], name: str = "record.csv") -> Path:
    path = tmp_path / name
    path.write_text("time_s,d_Nm\n" + "\n".join(rows) + "\n")
    return path


def _good_rows(n: int = 50) -> list[str]:
    return [f"{0.5 * i},{1e5 * (i % 7)}" for i in range(n)]


BAD_OPTIONS = [
    (["--duration", "-5"], "--duration -5.0: expected a finite number > 0"),
    (["--horizon", "nan"], "--horizon nan"),
    (["--step", "0"], "--step 0.0"),
    (["--horizon", "10.3"], "--horizon 10.3: expected a multiple of --step (0.5)"),
    (["--step", "0.3", "--horizon", "9", "--duration", "6", "--adaptive"],
     "--eval-every 25.0: expected a multiple of --step (0.3)"),
    (["--target-time", "-1"], "--target-time -1.0"),
    (["--damage-target", "0"], "--damage-target 0.0"),
    (["--wave-scale", "-1"], "--wave-scale -1.0: expected a finite number >= 0"),
    (["--seed", "-1"], "--seed -1: expected an integer >= 0"),
    (["--w2", "1.5"], "--w2 1.5"),
    (["--n-weights", "1"], "--n-weights 1: expected an integer >= 2"),
    (["--substeps", "0"], "--substeps 0"),
    (["--wave-record", "/nonexistent/record.csv", "--wave-column", "d"], "does not exist"),
    (["--wave-record", str(EXCERPT)], "without a column"),
    (["--wave-record", str(EXCERPT), "--wave-column", "seed_99_Nm"], "seed_99_Nm"),
    (["--adaptive", "--index", "99"],
     "--index 99: expected 1..15 (the start of the adaptive weights)"),
    (["--index", "99"], "--index 99: expected 1..15 (or 0 for the fixed weights (1 - w2, w2))"),
    (["--forecast", "noisy"], "--forecast 'noisy' with --forecast-error 0"),
    (["--forecast", "ar", "--forecast-error", "0.1"],
     "--forecast-error 0.1 with --forecast 'ar': expected 0"),
    (["--ar-order", "16"], "--ar-order 16 with --forecast 'perfect'"),
    (["--forecast", "ar", "--ar-window", "10"],
     "--ar-window 10.0: expected >= 72 s = 3 x --ar-order x --ar-fit-interval"),
    (["--forecast", "ar", "--ar-ridge", "0"], "--ar-ridge 0.0: expected a finite number > 0"),
    (["--estimator", "kf", "--plant", "nominal"], "--estimator 'kf' with --plant 'nominal'"),
    (["--estimator", "kf", "--forecast", "ar", "--ar-fit-interval", "0.3"],
     "--ar-fit-interval 0.3 with --estimator 'kf': expected a multiple of --step (0.5)"),
    (["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--duration", "700"],
     "the wave record covers [0, 680] s, shorter than the run needs: [0, 709.5] s from "
     "t0 = 0 s, the 700 s duration and 9.5 s beyond for the last 10 s forecast: expected a "
     "duration of at most 670.5 s"),
    (["--sea-schedule", "/nonexistent/sea.yaml"],
     "sea schedule /nonexistent/sea.yaml: no such file or directory"),
    (["--sea-schedule", str(SHIPPED_SEAS / "storm_3000s.yaml"), "--wave-record",
      str(EXCERPT), "--wave-column", "seed_4_Nm"],
     "expected a schedule only with the generated sea"),
    (["--sea-schedule", str(SEAS / "bad_tp.csv")], "bad_tp.csv, point 2: Tp_s = 4.0"),
]


@pytest.mark.parametrize("command", ["simulate", "run"])
@pytest.mark.parametrize("options, expected", BAD_OPTIONS,
                         ids=[" ".join(o[0][:2]) for o in BAD_OPTIONS])
def test_bad_scenario_options_are_refused_naming_the_option(command, options, expected,
                                                            capsys):
    code = degwec_main([command, "--quiet", "--horizon", "10", "--duration", "5", *options])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"degwec {command}: error:" in err and expected in err, err
    # one line, in the words of the options: no field names of the scenario
    assert err.count("\n") == 1, err
    assert not re.search(r"\b(" + "|".join(f for f in FIELD_OPTIONS if "_" in f) + r")\b",
                         err), err


@pytest.mark.parametrize("options, expected", [
    (["--plan-timeout", "-1"], "--plan-timeout -1.0: expected a finite number of seconds > 0"),
    (["--plan-timeout", "0"], "--plan-timeout 0.0: expected a finite number of seconds > 0"),
    (["--respawn-delay", "-1"],
     "--respawn-delay -1.0: expected a finite number of seconds >= 0"),
    (["--max-restarts", "-2"], "--max-restarts -2: expected an integer >= 0"),
    (["--pause-at-step", "10"], "--pause-at-step 10: expected a step 0..9 of the scenario"),
    (["--solve-time-limit", "20"], "--solve-time-limit 20.0: expected less than the plan "
     "timeout (--plan-timeout 10.0)"),
])
def test_bad_run_options_are_refused_before_a_node_starts(options, expected, capsys,
                                                          tmp_path):
    code = degwec_main(["run", "--quiet", "--duration", "5", "--out", str(tmp_path / "r"),
                        *options])
    err = capsys.readouterr().err
    assert code == 2 and f"degwec run: error: {expected}" in err, err
    assert not (tmp_path / "r").exists()


def test_wrong_option_types_are_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        degwec_main(["simulate", "--duration", "long"])
    assert exc.value.code == 2
    assert "--duration" in capsys.readouterr().err


@pytest.mark.parametrize(("command", "option", "expected"), [
    ("simulate", "--supervisor", "--supervisor: invalid choice: 'pid'"),
    ("run", "--supervisor", "--supervisor: invalid choice: 'pid'"),
    ("forecast-study", "--supervisor", "--supervisor: invalid choice: 'pid'"),
    ("weight-study", "--supervisors", "--supervisors: 'pid': expected a comma-separated list"),
    ("weight-study", "--supervisors", "--supervisors: 'budget,pid': expected"),
])
def test_an_unknown_supervisor_is_refused_naming_it(command, option, expected, capsys):
    value = "budget,pid" if "budget,pid" in expected else "pid"
    with pytest.raises(SystemExit) as exc:
        degwec_main([command, option, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "heuristic" in err, err


@pytest.mark.parametrize("rows, expected", [
    (_good_rows(10) + ["5.0,nan"] + _good_rows(0), "line 12, column 'd_Nm'"),
    (_good_rows(10) + ["5.0,inf"], "not finite"),
    (_good_rows(10) + ["5.0,"], "line 12"),
    (_good_rows(10) + ["5.0"], "line 12: found 1 fields"),
    (_good_rows(10) + ["4.5,1.0"], "duplicate time"),
    (_good_rows(10) + ["1.0,1.0"], "time goes backwards"),
    (_good_rows(10) + ["5.0,1e5x"], "line 12"),
    (["0.0,1.0"], "expected at least 2"),
    (_good_rows(10) + ["60.0,1.0", "60.5,1.0"], "line 12: gap in the record"),
], ids=["nan", "inf", "empty-field", "missing-field", "duplicate", "backwards", "garbage",
        "one-row", "gap"])
def test_bad_wave_records_are_refused_naming_the_line(tmp_path, rows, expected, capsys):
    path = _record(tmp_path, rows)
    with pytest.raises(RecordFormatError) as exc:
        WaveRecord.from_csv(path, "d_Nm")
    assert expected in str(exc.value)
    # The same message reaches the user of degwec simulate, before anything runs.
    code = degwec_main(["simulate", "--quiet", "--wave-record", str(path), "--wave-column",
                        "d_Nm", "--horizon", "2", "--duration", "2"])
    assert code == 2 and expected in capsys.readouterr().err


def test_a_record_too_short_for_the_scenario_is_refused_before_the_run(tmp_path, capsys):
    path = _record(tmp_path, _good_rows(40))  # 19.5 s of sea
    code = degwec_main(["run", "--quiet", "--wave-record", str(path), "--wave-column", "d_Nm",
                        "--horizon", "10", "--duration", "15"])
    err = capsys.readouterr().err
    assert code == 2 and "degwec run: error:" in err, err


# ------------------------------------------------------------------------------------------
# The model parameter file
# ------------------------------------------------------------------------------------------

def _params_variant(tmp_path: Path, edit) -> Path:
    data = yaml.safe_load(PARAMS_YAML.read_text())
    edit(data)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _first_section_key(data):
    section = next(k for k, v in data.items() if isinstance(v, dict))
    key = next(iter(data[section]))
    return section, key


def test_packaged_parameters_load():
    assert load_params(PARAMS_YAML).u_max > 0


def test_malformed_parameter_yaml_names_the_line(tmp_path):
    path = tmp_path / "bad.yaml"
    text = PARAMS_YAML.read_text().splitlines()
    text.insert(3, "  broken: [1, 2")
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ParameterError, match=r"(?s)malformed YAML.*line \d+"):
        load_params(path)


def test_unknown_parameter_key_is_named(tmp_path):
    def edit(data):
        section, _ = _first_section_key(data)
        data[section]["inertia_typo"] = 1.0
    with pytest.raises(ParameterError, match="unknown key .*inertia_typo"):
        load_params(_params_variant(tmp_path, edit))


def test_unknown_parameter_section_is_named(tmp_path):
    with pytest.raises(ParameterError, match="unknown section.*'flapz'"):
        load_params(_params_variant(tmp_path, lambda d: d.update(flapz={"a": 1})))


def test_missing_parameter_key_is_named(tmp_path):
    names = {}

    def edit(data):
        section, key = _first_section_key(data)
        names["key"] = f"{section}.{key}"
        del data[section][key]
    path = _params_variant(tmp_path, edit)
    with pytest.raises(ParameterError, match=f"missing key {names['key']}"):
        load_params(path)


@pytest.mark.parametrize("key, value, expected", [
    ("inertia_kgm2", "heavy", "expected a number"),
    ("inertia_kgm2", float("nan"), "expected a finite number"),
    ("inertia_kgm2", -1.0, "expected a finite number > 0"),
    ("u_max_kV2", 0.0, "expected a finite number > 0"),
    ("radiation_A", [[1.0, 2.0]], "expected shape (3, 3)"),
])
def test_wrong_or_out_of_range_parameter_values_are_named(tmp_path, key, value, expected):
    path = _params_variant(tmp_path, lambda data: data["model"].__setitem__(key, value))
    with pytest.raises(ParameterError) as exc:
        load_params(path)
    assert key.split("_kgm2")[0].split("_kV2")[0] in str(exc.value), str(exc.value)
    assert expected in str(exc.value), str(exc.value)


def test_missing_parameter_file_is_named(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        load_params(tmp_path / "nope.yaml")


# ------------------------------------------------------------------------------------------
# The nodes' --params-file
# ------------------------------------------------------------------------------------------

def _node_classes():
    from degwec_mpc.nodes.mpc_node import MpcNode
    from degwec_plant.nodes.plant_node import PlantNode
    from degwec_plant.nodes.wave_node import WaveNode
    from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

    return {"plant": PlantNode, "wave": WaveNode, "mpc": MpcNode, "weight_ctrl": WeightCtrlNode}


def _params_file(tmp_path: Path, values: dict, node: str = "/**") -> Path:
    path = tmp_path / "node_params.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
    return path


def _construct(node_name: str, params_file: Path):
    context = Context()
    rclpy.init(args=["node", "--ros-args", "--params-file", str(params_file)], context=context)
    try:
        node = _node_classes()[node_name](context=context)
        node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.ros
@pytest.mark.parametrize("node", ["plant", "wave", "mpc", "weight_ctrl"])
def test_unknown_key_in_a_nodes_params_file_is_refused(tmp_path, node):
    path = _params_file(tmp_path, {"topic_prefix": "/bad_cfg", "plan_timeout_sx": 3.0})
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['plan_timeout_sx'\]"):
        _construct(node, path)


@pytest.mark.ros
@pytest.mark.parametrize("node, values, expected", [
    ("plant", {"plan_timeout_s": "soon"}, "plan_timeout_s"),
    ("plant", {"plan_timeout_s": -5.0}, "plan_timeout_s"),
    ("plant", {"time_mode": "sometimes"}, "time_mode"),
    ("plant", {"params_file": "/nonexistent/model.yaml"}, "does not exist"),
    ("wave", {"horizon_s": 10.3, "step_s": 0.5}, "horizon_s"),
    ("wave", {"wave_record": "/nonexistent.csv", "wave_column": "x"}, "does not exist"),
    ("wave", {"forecast": "oracle"}, "forecast = 'oracle': expected one of perfect, noisy, ar"),
    ("wave", {"forecast": "ar", "ar_window_s": 10.0}, "ar_window_s = 10.0"),
    ("wave", {"ar_order": 16}, "ar_order = 16 with forecast = 'perfect'"),
    ("wave", {"sea_schedule": "/nonexistent/sea.csv"}, "sea schedule /nonexistent/sea.csv"),
    ("plant", {"sea_schedule": "/nonexistent/sea.csv"}, "sea schedule /nonexistent/sea.csv"),
    ("mpc", {"weights_timeout_s": 0.0}, "weights_timeout_s"),
    ("mpc", {"default_w2": 2.0}, "default_w2"),
    ("weight_ctrl", {"initial_index": 40}, "initial_index"),
    ("weight_ctrl", {"w_min": 0.9, "w_max": 0.1}, "w_m"),
], ids=lambda v: str(v)[:24])
def test_wrong_types_and_out_of_range_values_are_refused_naming_the_key(
        tmp_path, node, values, expected):
    path = _params_file(tmp_path, {"topic_prefix": "/bad_cfg", **values})
    with pytest.raises(Exception) as exc:
        _construct(node, path)
    assert expected in str(exc.value), str(exc.value)


def _start(module: str, *ros_args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([sys.executable, "-m", module, "--ros-args", *ros_args],
                          capture_output=True, text=True, timeout=120, env=env)


@pytest.mark.ros
@pytest.mark.parametrize("module, tag", [("degwec_plant.nodes.plant_node", "plant"),
                                         ("degwec_weight_ctrl.nodes.weight_ctrl_node",
                                          "weight_ctrl")])
def test_node_process_refuses_a_malformed_params_file_with_the_line(tmp_path, module, tag):
    path = tmp_path / "broken.yaml"
    path.write_text("/**:\n  ros__parameters:\n    plan_timeout_s: [1, 2\n")
    proc = _start(module, "--params-file", str(path))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert f"[{tag}] FATAL: cannot start:" in out and "line 3" in out, out
    assert "Traceback" not in out


@pytest.mark.ros
@pytest.mark.parametrize("values, expected", [
    ({"plan_timeout_sx": 3.0}, "unknown parameter(s) ['plan_timeout_sx']"),
    ({"plan_timeout_s": "soon"}, "plan_timeout_s"),
    ({"plan_timeout_s": -5.0}, "plan_timeout_s"),
])
def test_plant_process_refuses_bad_values_without_a_traceback(tmp_path, values, expected):
    proc = _start("degwec_plant.nodes.plant_node", "--params-file",
                  str(_params_file(tmp_path, {"topic_prefix": "/bad_cfg_proc", **values})))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert "[plant] FATAL:" in out and expected in out, out
    assert "Traceback" not in out


# ------------------------------------------------------------------------------------------
# The supervisor's state file
# ------------------------------------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.parametrize("content, expected", [
    ("{not json", "cannot restore weight controller state"),
    ("[1, 2, 3]", "expected an object"),
    (json.dumps({"index": "high"}), "malformed weight controller state"),
    (json.dumps({"samples": []}), "malformed weight controller state"),
], ids=["not-json", "list", "bad-index", "no-index"])
def test_corrupt_state_file_is_refused_naming_the_file(tmp_path, content, expected):
    state = tmp_path / "state.json"
    state.write_text(content)
    path = _params_file(tmp_path, {"topic_prefix": "/bad_cfg", "state_file": str(state)})
    with pytest.raises(ValueError) as exc:
        _construct("weight_ctrl", path)
    assert expected in str(exc.value) and str(state) in str(exc.value)


@pytest.mark.ros
def test_oversized_state_file_is_refused(tmp_path, monkeypatch):
    from degwec_weight_ctrl.nodes import weight_ctrl_node

    state = tmp_path / "state.json"
    state.write_text(json.dumps({"index": 3, "samples": [[1, 0.5, 0.0, 0.0]] * 50}))
    monkeypatch.setattr(weight_ctrl_node, "MAX_STATE_FILE_BYTES", 100)
    path = _params_file(tmp_path, {"topic_prefix": "/bad_cfg", "state_file": str(state)})
    with pytest.raises(ValueError, match="bytes: expected at most 100"):
        _construct("weight_ctrl", path)


# ------------------------------------------------------------------------------------------
# Live parameter changes
# ------------------------------------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.parametrize("node, name, good, bad", [
    ("plant", "plan_timeout_s", 5.0, 0.0),
    ("plant", "status_every_steps", 5, 0),
    ("mpc", "weights_timeout_s", 1.0, 1e5),
    ("mpc", "default_w2", 0.3, float("nan")),
    ("wave", "status_every", 3, -1),
    ("weight_ctrl", "damage_target", 0.5, -1.0),
    ("weight_ctrl", "c_d", 0.5, 1.5),
    ("weight_ctrl", "eval_interval_steps", 10, 0),
])
def test_live_changes_out_of_range_are_refused_and_the_old_value_kept(node, name, good, bad):
    context = Context()
    rclpy.init(context=context)
    try:
        instance = _node_classes()[node](context=context, parameter_overrides=[
            Parameter("topic_prefix", value="/bad_cfg_live")])
        try:
            [ok] = instance.set_parameters([Parameter(name, value=good)])
            assert ok.successful, ok.reason
            [refused] = instance.set_parameters([Parameter(name, value=bad)])
            assert not refused.successful
            assert refused.reason and (name in refused.reason or "range" in refused.reason
                                       or "expected" in refused.reason), refused.reason
            assert instance.get_parameter(name).value == good
        finally:
            instance.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.ros
@pytest.mark.parametrize("node, name, value", [("plant", "step_s", 1.0),
                                               ("mpc", "horizon_s", 20.0),
                                               ("weight_ctrl", "step_s", 1.0)])
def test_live_changes_of_read_only_parameters_are_refused(node, name, value):
    context = Context()
    rclpy.init(context=context)
    try:
        instance = _node_classes()[node](context=context, parameter_overrides=[
            Parameter("topic_prefix", value="/bad_cfg_ro")])
        try:
            before = instance.get_parameter(name).value
            [result] = instance.set_parameters([Parameter(name, value=value)])
            assert not result.successful and result.reason
            assert instance.get_parameter(name).value == before
        finally:
            instance.destroy_node()
    finally:
        context.try_shutdown()
