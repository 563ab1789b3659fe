"""``degwec run --adaptive`` traces the supervisor's index from step 0, like ``simulate``.

The run monitor must have every status of the supervisor, the first one included: a status
sent before its publisher had matched the monitor's reader used to be lost (index 0 in the
trace for the first evaluation interval and one index change too many, in about one run of
three).  Repeated runs, each compared exactly with the offline loop.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
from pathlib import Path

import pytest
from helpers import degwec_process

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"
#: Seed 4 with a tiny budget: the index goes up (prediction far below the budget) and then
#: down (damage from about 35 s on) within 100 s; evaluation every 5 s = 10 steps.
SCENARIO = ["--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm", "--plant",
            "nominal", "--horizon", "10", "--duration", "100", "--adaptive", "--eval-every",
            "5", "--damage-target", "1e-6", "--quiet"]
RUNS = 3


def _trace_and_summary(tmp_path: Path, name: str, *args: str) -> tuple[list[str], dict]:
    trace, summary = tmp_path / f"{name}.csv", tmp_path / f"{name}.json"
    proc = subprocess.run(degwec_process(*args, *SCENARIO, "--trace", str(trace), "--summary",
                                         str(summary)),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    with trace.open(newline="") as f:
        index = [row["weight_index"] for row in csv.DictReader(f)]
    return index, json.loads(summary.read_text())


def test_run_traces_the_supervisors_index_from_step_0_like_simulate(tmp_path):
    sim_index, sim = _trace_and_summary(tmp_path, "sim", "simulate")
    assert len(sim_index) == 200 and sim_index[0] == "6"
    assert sim["index_changes"] >= 2, "the scenario should change the index"
    domain = str(101 + os.getpid() % 100)
    for n in range(RUNS):
        run_index, run = _trace_and_summary(
            tmp_path, f"run{n}", "run", "--topic-prefix", f"/idx_{os.getpid()}_{n}",
            "--domain-id", domain)
        assert run["complete"], run["error"]
        assert run_index == sim_index, f"run {n}: first rows {run_index[:12]}"
        assert run["index_changes"] == sim["index_changes"], n
        assert run["final_index"] == sim["final_index"], n
