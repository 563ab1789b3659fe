"""Helpers shared by the system tests in ``tests/``: a condition wait on an executor, a solver
that hangs, and the ways a test runs the ``degwec`` command.

The package tests under ``src/<pkg>/test`` do not use this module: ``colcon test`` runs each of
them with its package as the root, where only the package's own files are at hand.
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

__all__ = [
    "DEGWEC_SCRIPT",
    "GatedSolver",
    "StreamLines",
    "degwec_process",
    "degwec_script_process",
    "run_degwec",
    "spin_until",
]

#: The ``degwec`` console script installed next to this interpreter (the venv's).
DEGWEC_SCRIPT = Path(sys.executable).with_name("degwec")


def spin_until(executor, condition: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``condition()`` holds or the steady-clock timeout [s] expires.

    Returns the final value of ``condition()``; never sleeps for a fixed time.
    """
    deadline = time.monotonic() + timeout_s
    while not condition():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return bool(condition())
        executor.spin_once(timeout_sec=min(0.05, remaining))
    return True


class StreamLines:
    """The lines a child process writes to one of its pipes, read as they come.

    Reads the pipe's file descriptor itself: a ``readline`` on the buffered stream may pull
    more than one line into Python's buffer, and a selector on the descriptor would then wait
    for data that has already been read. What is read past the wanted line is kept for the
    next :meth:`until`.
    """

    def __init__(self, proc: subprocess.Popen, stream=None) -> None:
        self.proc = proc
        self._fd = (stream if stream is not None else proc.stderr).fileno()
        self._pending = b""
        self._closed = False

    def until(self, needle: str, timeout_s: float) -> tuple[bool, str]:
        """Read until a line contains ``needle`` (True and the lines read, that one last) or
        the timeout [s] expires or the pipe closes (False and all lines read)."""
        seen: list[str] = []
        deadline = time.monotonic() + timeout_s
        with selectors.DefaultSelector() as sel:
            sel.register(self._fd, selectors.EVENT_READ)
            while True:
                while b"\n" in self._pending:
                    line, self._pending = self._pending.split(b"\n", 1)
                    text = line.decode(errors="replace") + "\n"
                    seen.append(text)
                    if needle in text:
                        return True, "".join(seen)
                remaining = deadline - time.monotonic()
                if self._closed or remaining <= 0:
                    break
                if not sel.select(timeout=min(0.5, remaining)):
                    continue
                chunk = os.read(self._fd, 65536)
                if not chunk:
                    self._closed = True
                    self._pending += b"\n" if self._pending else b""
                self._pending += chunk
        return False, "".join(seen)


class GatedSolver:
    """A solver Function that does not start until the test opens the gate (a 'hang')."""

    def __init__(self, solver, gate):
        self.solver, self.gate, self.calls = solver, gate, 0

    def __call__(self, **kwargs):
        self.calls += 1
        self.gate.wait()
        return self.solver(**kwargs)

    def stats(self):
        return self.solver.stats()


def run_degwec(argv: list[str]) -> int:
    """Run the ``degwec`` command with ``argv`` in this process; returns its exit status."""
    from degwec_cli.main import main

    return main(argv)


def degwec_process(*args: str) -> list[str]:
    """The command line that runs ``degwec *args`` in a new Python process (this
    interpreter, ``-m degwec_cli.main``)."""
    return [sys.executable, "-m", "degwec_cli.main", *args]


def degwec_script_process(*args: str) -> list[str]:
    """The command line that runs ``degwec *args`` as a user does: the installed console
    script when there is one, else :func:`degwec_process`."""
    if DEGWEC_SCRIPT.exists():
        return [str(DEGWEC_SCRIPT), *args]
    return degwec_process(*args)
