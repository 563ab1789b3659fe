"""Acceptance: the public check case reproduces the published closed-loop figures.

Seed 4 of the published wave records, horizon 60 s, step 0.5 s, w2 = 0.4, 600 s, nominal
plant: J1 = -3.665672235652791 MJ and J2 = 0.024106406326763516 (tests/data/README.md).

The default solver reaches them within 7.3e-7 (J1) and 1.9e-6 (J2) relative; the README
claims "J1 within 1e-6 and J2 within 1e-5", and this test asserts exactly that claim.
"""

import json
from pathlib import Path

import pytest

from degwec_cli.main import main as degwec

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"
REFERENCE_J1_MJ = -3.665672235652791
REFERENCE_J2 = 0.024106406326763516


@pytest.mark.slow
def test_public_check_case_matches_the_reference(tmp_path):
    summary_path = tmp_path / "summary.json"
    trace_path = tmp_path / "trace.csv"
    code = degwec(["simulate", "--wave-record", str(EXCERPT), "--wave-column", "seed_4_Nm",
                   "--horizon", "60", "--step", "0.5", "--w2", "0.4", "--duration", "600",
                   "--plant", "nominal", "--quiet", "--summary", str(summary_path),
                   "--trace", str(trace_path)])
    assert code == 0
    summary = json.loads(summary_path.read_text())
    assert summary["mpc_steps"] == 1200 and summary["duration_s"] == 600.0
    assert summary["J1_MJ"] == pytest.approx(REFERENCE_J1_MJ, rel=1e-6, abs=0.0)
    assert summary["J2"] == pytest.approx(REFERENCE_J2, rel=1e-5, abs=0.0)
    assert summary["solver_failures"] == 0
    assert set(summary["solve_ms"]) == {"median", "p95", "max"}
    lines = trace_path.read_text().splitlines()
    assert lines[0].startswith("time_s,u_kV2,theta_rad")
    assert len(lines) == 1 + 1200
