"""A paused run resumes without the ros2 command: SIGUSR1 to ``degwec run`` (or Enter on its
terminal), and the hints say so when ``ros2`` is not on the PATH."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest
from helpers import StreamLines, degwec_process

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _read_until(lines: StreamLines, needle: str, timeout_s: float) -> str:
    found, seen = lines.until(needle, timeout_s)
    if not found:
        raise AssertionError(f"no line with {needle!r} within {timeout_s} s:\n{seen}")
    return seen


def test_sigusr1_resumes_a_paused_run_and_the_hint_names_it(tmp_path):
    # a PATH without a ros2 command: the hints must name what works here
    env = {**os.environ, "PATH": os.pathsep.join(
        p for p in os.environ.get("PATH", "").split(os.pathsep)
        if not os.path.isfile(os.path.join(p, "ros2")))}
    proc = subprocess.Popen(degwec_process("run", "--duration", "6", "--pause-at-step", "3",
                                           "--summary", str(tmp_path / "s.json")),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, env=env)
    lines = StreamLines(proc)
    try:
        first = _read_until(lines, "inspect the running system", 120)
        assert "no ros2 command here: ./tools/bootstrap.sh --ros2cli adds it" in first
        paused = _read_until(lines, "the plant paused at step 3", 120)
        line = paused.strip().splitlines()[-1]
        assert f"resume with: kill -USR1 {proc.pid}" in line
        assert "press Enter" not in line  # its standard input is no terminal
        proc.send_signal(signal.SIGUSR1)
        _read_until(lines, "the plant resumed at step 3", 60)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "12 steps over 6 s" in out
