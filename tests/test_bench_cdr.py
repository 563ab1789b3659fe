"""bench/bench_cdr.py, the CDR benchmark script of the repository, runs and prints every
message (the CDR paths themselves are tested in ``src/degwec_ros/test/test_cdr.py``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def test_bench_cdr_script_prints_every_message():
    script = Path(__file__).resolve().parents[1] / "bench" / "bench_cdr.py"
    out = subprocess.run([sys.executable, str(script), "--repeat", "3", "--points", "5"],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines()[1:]}
    assert set(rows) == {"forecast", "plan", "prediction", "state", "status", "clock",
                         "excitation", "joint_state", "stamp"}
    for name, fields in rows.items():
        assert len(fields) == 6, name
        figures = [float(x) for x in fields if x != "-"]
        assert figures and all(x > 0 for x in figures), name
    assert rows["forecast"].count("-") == 0 and rows["stamp"][:3] == ["-"] * 3
