"""The exit-code contract of ``degwec``: 2 a bad option or input, 1 a failure while working
(a failed case, an OSError with its message), 130 interrupted.

A case is made to fail, or an OSError or a Ctrl-C is raised, by monkeypatching the function
that does the work, so that no closed loop runs; one test interrupts a real ``degwec
simulate`` with SIGINT.
"""

from __future__ import annotations

import errno
import os
import re
import selectors
import signal
import subprocess
import sys
import time

import pytest

from degwec_cli import run as cli_run
from degwec_cli import study as cli_study
from degwec_cli.main import main as degwec_main
from degwec_experiments import sweep

#: Short studies of one sea (nothing is computed: the cases fail or the sweep is replaced).
STUDIES = {
    "pareto": ["pareto", "--count", "1", "--w2", "0.5", "--duration", "4", "--horizon", "2"],
    "weight-study": ["weight-study", "--count", "1", "--targets", "0.3", "--duration", "4",
                     "--horizon", "2", "--supervisors", "heuristic", "--front-waves", "0"],
    "forecast-study": ["forecast-study", "--count", "1", "--horizons", "2", "--forecasts",
                       "perfect", "--duration", "4"],
    "horizon-study": ["horizon-study", "--horizons", "2", "--window", "4"],
}
#: One bad option per study, found before the sweep.
BAD_INPUT = {
    "pareto": ["--w2", "1.5"],
    "weight-study": ["--count", "-1"],
    "forecast-study": ["--forecast-error", "-1"],
    "horizon-study": ["--mpc-option", "colour=red"],
}


def _study(command: str, tmp_path, *extra: str) -> int:
    return degwec_main([*STUDIES[command], "--jobs", "1", "--no-plots", "--quiet",
                        "--out", str(tmp_path / command), *extra])


def _last_line(text: str) -> str:
    return text.strip().splitlines()[-1]


@pytest.mark.parametrize("command", sorted(STUDIES))
def test_a_study_with_a_bad_option_ends_with_status_2(command, tmp_path, capsys):
    assert _study(command, tmp_path, *BAD_INPUT[command]) == 2
    assert capsys.readouterr().err.startswith(f"degwec {command}: error: ")
    assert not (tmp_path / command / "cases").exists(), "nothing may run"


@pytest.mark.parametrize("command", sorted(STUDIES))
def test_a_study_whose_cases_failed_ends_with_status_1(command, tmp_path, capsys,
                                                       monkeypatch):
    def fail(case, runtime=None):
        raise RuntimeError("the solver gave up")

    monkeypatch.setattr(sweep, "execute_case", fail)
    assert _study(command, tmp_path) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"degwec {command}: error: ") and "case(s) failed" in err, err
    assert "RuntimeError: the solver gave up" in err


@pytest.mark.parametrize("command", sorted(STUDIES))
def test_an_oserror_during_a_sweep_ends_with_status_1_and_its_message(command, tmp_path,
                                                                       capsys, monkeypatch):
    def no_space(cases, args):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "cases"))

    monkeypatch.setattr(cli_study, "run_sweep", no_space)
    assert _study(command, tmp_path) == 1
    assert "No space left on device" in capsys.readouterr().err


@pytest.mark.parametrize("command", sorted(STUDIES))
def test_an_interrupted_study_ends_with_status_130(command, tmp_path, capsys, monkeypatch):
    def interrupted(cases, args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_study, "run_sweep", interrupted)
    assert _study(command, tmp_path) == 130
    assert _last_line(capsys.readouterr().err) == f"degwec {command}: interrupted"


def test_run_with_a_bad_option_ends_with_status_2(tmp_path, capsys):
    assert degwec_main(["run", "--duration", "-1", "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err.startswith("degwec run: error: ")


def test_an_oserror_inside_run_system_ends_with_status_1_and_its_message(tmp_path, capsys,
                                                                          monkeypatch):
    def broken(scenario, options, **kwargs):
        raise OSError(errno.EMFILE, "Too many open files")

    monkeypatch.setattr(cli_run, "run_system", broken)
    assert degwec_main(["run", "--duration", "2", "--quiet", "--out", str(tmp_path / "r")]) == 1
    line = _last_line(capsys.readouterr().err)
    assert line == "degwec run: error: [Errno 24] Too many open files", line


def test_a_previous_run_that_cannot_be_replaced_ends_with_status_1(tmp_path, capsys,
                                                                    monkeypatch):
    out = tmp_path / "r"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")

    def refuse(path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    def never(*args, **kwargs):
        raise AssertionError("the run must not start")

    monkeypatch.setattr(cli_run, "_remove", refuse)
    monkeypatch.setattr(cli_run, "run_system", never)
    assert degwec_main(["run", "--duration", "2", "--quiet", "--out", str(out),
                        "--overwrite"]) == 1
    line = _last_line(capsys.readouterr().err)
    assert line.startswith("degwec run: error: cannot replace the previous run: ") \
        and "Permission denied" in line, line


def test_an_interrupted_run_ends_with_status_130(tmp_path, capsys, monkeypatch):
    def interrupted(scenario, options, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_run, "run_system", interrupted)
    assert degwec_main(["run", "--duration", "2", "--quiet", "--out", str(tmp_path / "r")]) \
        == 130
    assert _last_line(capsys.readouterr().err) == "degwec run: interrupted"


def test_simulate_with_a_bad_option_ends_with_status_2(capsys):
    assert degwec_main(["simulate", "--duration", "-1", "--quiet"]) == 2
    assert capsys.readouterr().err.startswith("degwec simulate: error: ")


def test_sigint_to_simulate_ends_it_with_status_130(tmp_path):
    """A real ``degwec simulate``: SIGINT once its progress shows, then status 130."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "degwec_cli.main", "simulate", "--duration", "3000",
         "--summary", "s.json", "--trace", "t.csv"],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        selector = selectors.DefaultSelector()
        selector.register(proc.stderr, selectors.EVENT_READ)
        seen = b""
        deadline = time.monotonic() + 120.0
        while b"step " not in seen and time.monotonic() < deadline:
            if selector.select(timeout=1.0):
                chunk = os.read(proc.stderr.fileno(), 4096)
                if not chunk:
                    break
                seen += chunk
        assert b"step " in seen, seen.decode(errors="replace")
        time.sleep(1.0)  # inside the loop's steps, past the start-up
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, f"status {proc.returncode}: " + (seen + rest).decode(
        errors="replace")
    last = (seen + rest).decode().strip().splitlines()[-1]
    assert re.fullmatch(r"degwec simulate: interrupted after step \d+ of \d+(; not written: .*)?",
                        last), last
    assert not list(tmp_path.glob("*.json")) and not list(tmp_path.glob("*.csv"))
