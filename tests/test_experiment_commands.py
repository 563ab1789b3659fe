"""The paper's experiments through the ``degwec`` command (in this process) and a sweep case
run on the ROS node system (the studies themselves are tested in
``src/degwec_experiments/test``)."""

from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import run_degwec

from degwec_experiments import sweep
from degwec_experiments.figure_style import format_duration
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec, make_wave_source
from degwec_system.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
RECORD = str(ROOT / "tests" / "data" / "wave_records_excerpt.csv")
WAVE = WaveSpec(record=RECORD, column="seed_1_Nm")
T0 = 100.0


def _executions(out: Path) -> list[str]:
    log = out / sweep.EXECUTION_LOG
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


def test_weight_study_end_to_end(tmp_path, capsys):
    out = tmp_path / "ws"
    rc = run_degwec(["weight-study", "--wave-record", RECORD, "--wave-columns",
                     "seed_1_Nm,seed_4_Nm", "--t0", str(T0), "--duration", "20", "--horizon", "5",
                     "--step", "1", "--eval-every", "5", "--targets", "0.001,0.01",
                     "--front-w2", "0.2,0.8", "--jobs", "1", "--mpc-option", "codegen=none",
                     "--out", str(out), "--quiet"])
    assert rc == 0
    for name in ("weight_study.csv", "weight_study.json", "weight_study.png",
                 "weight_front.csv", "weight_vs_front.png"):
        assert (out / name).stat().st_size > 0, name
    rows = json.loads((out / "weight_study.json").read_text())
    assert {(r["wave"], r["supervisor"], r["J_d"]) for r in rows} == {
        (w, s, j) for w in ("seed_1", "seed_4") for s in ("heuristic", "budget")
        for j in (0.001, 0.01)}
    assert len(_executions(out)) == 8 + 2
    summary = json.loads((out / "weight_summary.json").read_text())
    assert [r["supervisor"] for r in summary] == ["heuristic", "budget"]
    assert all(r["runs"] == 4 for r in summary)
    assert "t_bd = 20 s" in capsys.readouterr().out


def test_weight_study_with_changing_seas(tmp_path, capsys):
    """Stationary and scheduled generated seas, one supervisor, a front for every sea."""
    schedule = tmp_path / "storm.csv"
    schedule.write_text("t_s,Hs_m,Tp_s\n0,0.2,10\n10,0.5,12\n20,0.3,11\n")
    out = tmp_path / "ws"
    rc = run_degwec(["weight-study", "--seeds", "2", "--sea-schedules", str(schedule),
                     "--schedule-seed", "5", "--supervisors", "budget", "--duration", "20",
                     "--horizon", "5", "--step", "1", "--eval-every", "5", "--targets", "0.001",
                     "--front-waves", "all", "--front-w2", "0.2,0.8", "--jobs", "1",
                     "--mpc-option", "codegen=none", "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    rows = json.loads((out / "weight_study.json").read_text())
    assert [(r["wave"], r["supervisor"]) for r in rows] == [
        ("seed 2", "budget"), ("seed 5 storm", "budget")]
    front = (out / "weight_front.csv").read_text()
    assert front.count("seed 5 storm") == 2 and front.count("seed 2,") == 2
    assert len(_executions(out)) == 2 + 4
    for row in rows:  # every sea had a front, so every row names its best admissible weight
        assert row["in_band"] in ("yes", "no")


@pytest.mark.parametrize(("argv", "expected"), [
    (["--supervisors", "greedy"], "heuristic, budget"),
    (["--front-waves", "some"], "'all'"),
    (["--count", "0"], "no sea"),
    (["--sea-schedules", "{tmp}/missing.yaml"], "missing.yaml"),
])
def test_weight_study_refuses_bad_options(tmp_path, capsys, argv, expected):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with contextlib.suppress(SystemExit):
        assert run_degwec(["weight-study", *argv, "--out", str(tmp_path / "o")]) == 2
    assert expected in capsys.readouterr().err


def test_ocp_command_writes_csv_json_png(tmp_path, capsys):
    rc = run_degwec(["ocp", "--wave-record", RECORD, "--wave-column", "seed_1_Nm", "--t0",
                     str(T0), "--window", "20", "--step", "1", "--w2", "0.1", "--mpc-option",
                     "codegen=none", "--out", str(tmp_path)])
    assert rc == 0
    header = (tmp_path / "ocp.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,u_kV2,theta_rad")
    summary = json.loads((tmp_path / "ocp.json").read_text())
    assert summary["n_intervals"] == 20 and summary["success"]
    assert (tmp_path / "ocp.png").stat().st_size > 0
    # the solve time with a unit that shows its digits (milliseconds here), never "0.00 s"
    first = capsys.readouterr().out.splitlines()[0]
    assert first.endswith(f", solve {format_duration(summary['solve_time_s'])}"), first


@pytest.mark.parametrize(("argv", "expected"), [
    (["horizon-study", "--window", "10.3", "--horizons", "10"],
     "--window 10.3: expected a multiple of --step (0.5)"),
    (["horizon-study", "--window", "60", "--horizons", "10.3"],
     "--horizons 10.3: expected a multiple of --step (0.5)"),
    (["forecast-study", "--horizons", "7.3", "--duration", "10"],
     "--horizons 7.3: expected a multiple of --step (0.5)"),
    (["pareto", "--duration", "10.3"], "--duration 10.3: expected a multiple of --step (0.5)"),
    # (fixed weights take any step: the evaluation interval need not fit it)
    (["pareto", "--step", "0.3", "--duration", "10", "--horizon", "9"],
     "--duration 10.0: expected a multiple of --step (0.3)"),
    (["weight-study", "--eval-every", "3.3", "--duration", "10"],
     "--eval-every 3.3: expected a multiple of --step (0.5)"),
    (["weight-study", "--seeds", "-1", "--duration", "10"], "--seeds -1: expected an integer"),
    (["weight-study", "--targets", "0", "--duration", "10"], "--targets 0.0: expected a "
     "finite number > 0"),
    (["forecast-study", "--adaptive", "--target", "0", "--duration", "10"],
     "--target 0.0: expected a finite number > 0"),
    (["forecast-study", "--ar-order", "0", "--duration", "10"], "--ar-order 0: expected an "
     "integer >= 1"),
    (["pareto", "--wave-record", RECORD, "--wave-columns", "seed_4_Nm", "--t0", "700",
      "--duration", "10"], "the wave record ends at 680 s, before --t0 700 s plus the 60 s "
     "horizon and one 0.5 s step: expected --t0 <= 619.5 s"),
    (["ocp", "--step", "0"], "--step 0.0: expected a finite number > 0"),
    (["ocp", "--window", "10.3"], "--window 10.3: expected a positive multiple of --step"),
    (["ocp", "--wave-record", RECORD, "--wave-column", "seed_4_Nm", "--window", "700"],
     "the wave record covers [0, 680] s, shorter than the window [0, 700] s: expected "
     "t0 + window <= 680 s"),
    (["bench", "--horizons", "7.3"], "--horizons 7.3: expected a positive multiple of --step"),
    (["bench", "--duration", "10.3"], "--duration 10.3: expected a positive multiple of --step"),
], ids=lambda v: " ".join(v[:3]) if isinstance(v, list) else None)
def test_bad_values_are_refused_naming_the_option_typed(tmp_path, capsys, argv, expected):
    out = [] if argv[0] == "bench" else ["--out", str(tmp_path / "o")]
    assert run_degwec([*argv, *out]) == 2
    err = capsys.readouterr().err
    assert f"degwec {argv[0]}: error: {expected}" in err and err.count("\n") == 1, err
    for internal in ("duration_s", "horizon_s", "step_s", "window_s", "eval_every_s"):
        assert internal not in err, err
    assert not (tmp_path / "o").exists()


def test_commands_refuse_bad_input(tmp_path, capsys):
    assert run_degwec(["pareto", "--wave-record", str(tmp_path / "missing.csv"),
                       "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert run_degwec(["pareto", "--mpc-option", "colour=red", "--out", str(tmp_path)]) == 2
    assert "colour" in capsys.readouterr().err
    for command in ("pareto", "weight-study", "forecast-study", "horizon-study", "ocp"):
        assert run_degwec([command, "--sea-schedule", str(tmp_path / "sea.yaml"),
                           "--out", str(tmp_path / command)]) == 2
        err = capsys.readouterr().err
        assert f"sea schedule {tmp_path / 'sea.yaml'}: no such file" in err, err
        assert not (tmp_path / command).exists()


def test_the_sea_schedule_option_reaches_every_sea_of_a_sweep():
    from degwec_cli.study_options import add_wave_arguments, waves_from_args

    schedule = str(ROOT / "src" / "degwec_plant" / "config" / "seas" / "rising_3000s.yaml")
    parser = argparse.ArgumentParser()
    add_wave_arguments(parser, multiple=True)
    waves = waves_from_args(parser.parse_args(["--seeds", "1,2,3", "--sea-schedule",
                                               schedule]), 3)
    assert [w.seed for w in waves] == [1, 2, 3]
    assert all(w.sea_schedule == schedule for w in waves)
    assert sweep.wave_name(waves[0]) == "seed 1 rising_3000s"
    assert waves_from_args(parser.parse_args(["--seeds", "4"]), 3)[0].sea_schedule == ""


def test_duration_is_fitted_to_the_record():
    from degwec_cli.study_options import fit_duration

    duration, note = fit_duration([WAVE], 0.0, 3000.0, 60.0, 0.5)
    end = make_wave_source(WAVE, default_params()).t_end
    assert duration == np.floor(end - 60.0 + 0.5) and "running" in note
    assert fit_duration([WaveSpec(seed=1)], 0.0, 3000.0, 60.0, 0.5) == (3000.0, "")


@pytest.mark.ros
def test_ros_case_gives_the_offline_figures(tmp_path):
    scenario = Scenario(wave=WAVE, duration_s=3.0, horizon_s=5.0, step_s=0.5,
                        plant="nominal", t0=T0, w2=0.1)
    offline = sweep.closed_loop_case(scenario, "offline")
    ros = sweep.closed_loop_case(scenario, "ros", ros=True)
    assert offline.key != ros.key
    results = sweep.run_cases([offline, ros], tmp_path, jobs=1)
    a = results[offline.key]["result"]
    b = results[ros.key]["result"]
    assert b["summary"]["J1_MJ"] == a["summary"]["J1_MJ"]
    assert b["summary"]["J2"] == a["summary"]["J2"]
    assert b["trace"]["u_kV2"] == a["trace"]["u_kV2"]
    bag = tmp_path / "bags" / ros.key
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
