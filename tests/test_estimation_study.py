"""``degwec estimation-study``: closed loops from measurements against full information (the
cases and rows are tested in ``src/degwec_experiments/test/test_estimation_cases.py``).

A tiny run on the shipped record excerpt from t0 = 100 s on CasADi's virtual machine, and the
options it refuses: one line naming the value, exit status 2, nothing written.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import run_degwec

from degwec_experiments.estimation_study import FULL_INFORMATION
from degwec_experiments.sweep import EXECUTION_LOG

RECORD = str(Path(__file__).parent / "data" / "wave_records_excerpt.csv")


def _study(out: Path, *extra: str) -> int:
    return run_degwec(["estimation-study", "--wave-record", RECORD, "--wave-columns",
                       "seed_1_Nm", "--t0", "100", "--duration", "4", "--step", "1",
                       "--horizon", "2", "--sensor-sets", "2hz", "--estimator-models", "ho",
                       "--forecasts", "perfect", "--jobs", "1", "--mpc-option",
                       "codegen=none", "--out", str(out), "--quiet", *extra])


def test_estimation_study_end_to_end_writes_its_tables_and_figures(tmp_path, capsys):
    out = tmp_path / "es"
    assert _study(out, "--plant-params", "none,capacitance_C0=1.1") == 0
    for name in ("estimation_study.csv", "estimation_study.json", "estimation_summary.csv",
                 "estimation_nrmse.png", "estimation_energy.png"):
        assert (out / name).stat().st_size > 0, name
    # per mismatch: the case and its full-information reference
    assert len((out / EXECUTION_LOG).read_text().splitlines()) == 4
    rows = json.loads((out / "estimation_study.json").read_text())
    assert [(r["sensors"], r["mismatch"]) for r in rows] == [
        (FULL_INFORMATION, "none"), ("2hz", "none"),
        (FULL_INFORMATION, "capacitance_C0=1.1"), ("2hz", "capacitance_C0=1.1")]
    printed = capsys.readouterr().out
    assert "mismatch none, capacitance_C0=1.1" in printed
    last = printed.rstrip().splitlines()[-1]  # every file the study wrote, by name
    assert last.startswith(f"wrote into {out}: ") and "estimation_study.csv" in last
    assert "estimation_summary.json" in last
    # a rerun reuses every case
    assert _study(out, "--plant-params", "none,capacitance_C0=1.1", "--no-plots") == 0
    assert len((out / EXECUTION_LOG).read_text().splitlines()) == 4


@pytest.mark.parametrize(("argv", "expected"), [
    (["--sensor-sets", "default,fast"], "'default,fast': expected comma-separated sensor sets"),
    (["--estimator-models", "ekf"], "'ekf': expected comma-separated estimator models"),
    (["--forecasts", "noisy"], "'noisy': expected comma-separated forecasts"),
    (["--plant-params", "none,C0=1.1"], "plant parameter 'C0'"),
    (["--plant-params", "stiffness=-2"], "plant mismatch 'stiffness=-2'"),
])
def test_unknown_names_are_usage_errors_naming_the_value(tmp_path, capsys, argv, expected):
    with pytest.raises(SystemExit) as exc:
        _study(tmp_path / "bad", *argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err, err
    # one error line, then the hint of the two-line usage error
    assert len([line for line in err.splitlines() if "error:" in line]) == 1
    assert err.splitlines()[-1] == "see 'degwec estimation-study --help'"
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(("argv", "expected"), [
    (["--w2", "1.5"], "--w2 1.5"),
    (["--estimator-w2", "-0.1"], "--estimator-w2 -0.1"),
    (["--count", "0"], "--count 0"),
    (["--duration", "7.5"], "--duration 7.5: expected a multiple of --step"),
    (["--ar-order", "0", "--forecasts", "ar"], "--ar-order 0"),
    (["--wave-columns", "seed_9_Nm"], "seed_9_Nm"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, capsys, argv, expected):
    assert _study(tmp_path / "bad", *argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1, err
    assert not (tmp_path / "bad" / "estimation_study.csv").exists()
