"""The ROS domain of a run, as every ROS tool picks it: ``--domain-id``, else the exported
``ROS_DOMAIN_ID``, else the ROS default; the line that says how to inspect the run; the
namespace that lets several runs share a domain.

Checked on what the runner hands its children and prints, without starting ROS (the process
tests in ``test_faults_processes.py`` start ``degwec run`` without ``--domain-id`` and reach
its plant from the test process through the exported domain).
"""

from __future__ import annotations

import os

import pytest

from degwec_system import processes as runner
from degwec_system.node_params import RunOptions, node_commands
from degwec_system.ros_env import inspect_command
from degwec_system.scenario import Scenario

SCENARIO = Scenario(duration_s=1.0, horizon_s=5.0, plant="nominal")


class _Stop(Exception):
    pass


def _start(monkeypatch, tmp_path, options: RunOptions) -> tuple[dict, list[str]]:
    """The children's environment and the lines run_system announces, up to the point where
    it would start the processes."""
    seen: dict = {}
    lines: list[str] = []

    def fake_enter(self):
        seen.update(self.env)
        raise _Stop

    monkeypatch.setattr(runner.SystemRun, "__enter__", fake_enter)
    options = RunOptions(**{**options.__dict__, "log_dir": str(tmp_path)})
    with pytest.raises(_Stop):
        runner.run_system(SCENARIO, options, notify=lambda kind, text: lines.append(text))
    return seen, lines


def test_the_exported_domain_id_is_used_and_the_inspect_command_is_printed(
        monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", "37")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    env, lines = _start(monkeypatch, tmp_path, RunOptions())
    assert env["ROS_DOMAIN_ID"] == "37"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    (line,) = lines
    assert line.startswith("ROS domain 37 (ROS_DOMAIN_ID), discovery LOCALHOST")
    assert _command_part(line).endswith("ROS_DOMAIN_ID=37 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "
                         "ros2 topic list")
    # The caller's environment is left as it was.
    assert os.environ["ROS_DOMAIN_ID"] == "37"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


def test_domain_id_overrides_the_exported_one(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", "37")
    env, lines = _start(monkeypatch, tmp_path, RunOptions(domain_id=5))
    assert env["ROS_DOMAIN_ID"] == "5"
    assert lines[0].startswith("ROS domain 5, discovery LOCALHOST")


def test_without_a_domain_the_children_get_the_ros_default(monkeypatch, tmp_path):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    env, lines = _start(monkeypatch, tmp_path, RunOptions())
    assert "ROS_DOMAIN_ID" not in env
    assert lines[0].startswith("ROS domain 0 (the ROS default)")
    assert "ROS_DOMAIN_ID=0 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic list" in lines[0]
    assert "ROS_DOMAIN_ID" not in os.environ


def test_with_network_the_discovery_range_is_the_exported_one(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_DOMAIN_ID", "12")
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    env, lines = _start(monkeypatch, tmp_path, RunOptions(network=True))
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in env
    assert "discovery SUBNET (the ROS default)" in lines[0]
    assert _command_part(lines[0]).endswith("with: ROS_DOMAIN_ID=12 ros2 topic list")


@pytest.mark.parametrize(("value", "options", "message"), [
    ("x", RunOptions(), "ROS_DOMAIN_ID = 'x': expected an integer 0..232"),
    ("233", RunOptions(), "ROS_DOMAIN_ID = 233: expected 0..232"),
    ("3", RunOptions(domain_id=-1), "domain_id = -1: expected 0..232"),
])
def test_a_bad_domain_is_refused_before_anything_starts(monkeypatch, tmp_path, value,
                                                         options, message):
    monkeypatch.setenv("ROS_DOMAIN_ID", value)
    monkeypatch.setattr(runner.SystemRun, "__enter__",
                        lambda self: pytest.fail("a process was about to start"))
    with pytest.raises(ValueError, match=message):
        runner.run_system(SCENARIO, RunOptions(**{**options.__dict__,
                                                  "log_dir": str(tmp_path)}))


def test_inspect_command_carries_the_range_a_terminal_needs():
    assert inspect_command(4, "LOCALHOST") == \
        "ROS_DOMAIN_ID=4 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ros2 topic list"
    assert inspect_command(None, "") == "ROS_DOMAIN_ID=0 ros2 topic list"
    assert inspect_command(4, "SUBNET", "ros2 param set /plant hold false") == \
        "ROS_DOMAIN_ID=4 ros2 param set /plant hold false"


def test_a_namespaced_run_puts_every_node_and_its_clock_in_the_namespace():
    ns = "/case_1"
    commands = node_commands(SCENARIO, RunOptions(namespace=ns, topic_prefix=ns,
                                                  bag="b"))
    assert set(commands) == {"plant", "wave", "mpc", "weight_ctrl", "recorder"}
    for command in commands.values():
        assert command[-4:] == ["-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock"]
    # The recorder records the namespace, the run's clock included, and no global /clock.
    assert "include_clock:=false" in commands["recorder"]
    assert all("__ns" not in " ".join(c) for c in node_commands(SCENARIO, RunOptions())
               .values())


@pytest.mark.parametrize(("options", "message"), [
    (RunOptions(namespace="/case_1"), "topic_prefix = '/degwec': expected the namespace"),
    (RunOptions(namespace="case", topic_prefix="case"), "expected an absolute ROS namespace"),
])
def test_a_namespace_that_does_not_hold_the_whole_run_is_refused(options, message):
    with pytest.raises(ValueError, match=message):
        runner.check_run(SCENARIO, options)


def _command_part(line: str) -> str:
    """The first line without the note a machine without the ros2 command adds."""
    return line.split(" (no ros2 command here", 1)[0]
