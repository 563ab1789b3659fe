"""SystemRun.stop: the recorder stops last, and nobody waits on a child not yet signalled."""

from __future__ import annotations

import signal
import subprocess

from degwec_system import processes as runner
from degwec_system.processes import SystemRun


class _FakeChild:
    """A child that exits when signalled; records every wait in the shared event list."""

    def __init__(self, name: str, events: list, ignores=()) -> None:
        self.name, self.events, self.ignores = name, events, set(ignores)
        self.pid = 0
        self.returncode = None

    def poll(self):
        return self.returncode

    def signal(self, sig) -> None:
        self.events.append(("signal", self.name, sig))
        if sig not in self.ignores:
            self.returncode = -sig

    def wait(self, timeout=None):
        self.events.append(("wait", self.name, self.returncode is not None))
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.name, timeout)
        return self.returncode


def _system(tmp_path, monkeypatch, ignores=None):
    events: list = []
    system = SystemRun({}, {}, tmp_path)
    for name in ("plant", "wave", "mpc", "weight_ctrl", "recorder"):
        system.procs[name] = _FakeChild(name, events, (ignores or {}).get(name, ()))
    monkeypatch.setattr(runner, "_signal_group", lambda proc, sig: proc.signal(sig))
    return system, events


def test_recorder_is_signalled_after_the_others_have_exited(tmp_path, monkeypatch):
    system, events = _system(tmp_path, monkeypatch)
    codes = system.stop(grace_s=1.0)
    assert codes == {name: -signal.SIGINT for name in system.procs}
    recorder_signal = events.index(("signal", "recorder", signal.SIGINT))
    for name in ("plant", "wave", "mpc", "weight_ctrl"):
        assert events.index(("wait", name, True)) < recorder_signal
    # No wait on the recorder before it was asked to stop (such a wait ran into the full
    # grace period after every run with a recording).
    assert all(not (kind == "wait" and name == "recorder")
               for kind, name, _ in events[:recorder_signal])
    assert events[recorder_signal + 1] == ("wait", "recorder", True)


def test_a_child_ignoring_sigint_gets_sigterm_and_the_recorder_still_stops(tmp_path,
                                                                            monkeypatch):
    system, events = _system(tmp_path, monkeypatch, ignores={"mpc": {signal.SIGINT}})
    codes = system.stop(grace_s=0.0)
    assert codes["mpc"] == -signal.SIGTERM
    assert codes["recorder"] == -signal.SIGINT
    assert ("signal", "mpc", signal.SIGTERM) in events
    assert ("signal", "recorder", signal.SIGTERM) not in events
