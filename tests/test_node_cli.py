"""Every node executable answers ``--help`` without starting and refuses unknown arguments;
the shared entry-point body (``degwec_ros.node_main``) runs a node's lifecycle in order.

Each case runs the executable as a process in an empty working directory with an invalid
``ROS_DOMAIN_ID``: rcl refuses to initialise with it, so a process that tried to start ROS
(a participant, a log file) would fail; ``--help`` must exit 0 and leave the directory empty.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from degwec_bag.nodes import recorder_node, replay_node
from degwec_mpc.nodes import mpc_node
from degwec_plant.nodes import plant_node, wave_node
from degwec_weight_ctrl.nodes import weight_ctrl_node

BIN = Path(sys.executable).parent

#: executable -> (module, parameter table)
EXECUTABLES = {
    "degwec-plant": ("degwec_plant.nodes.plant_node", plant_node.PARAMS),
    "degwec-wave": ("degwec_plant.nodes.wave_node", wave_node.PARAMS),
    "degwec-mpc": ("degwec_mpc.nodes.mpc_node", mpc_node.PARAMS),
    "degwec-weight-ctrl": ("degwec_weight_ctrl.nodes.weight_ctrl_node", weight_ctrl_node.PARAMS),
    "degwec-recorder": ("degwec_bag.nodes.recorder_node", recorder_node.PARAMS),
    "degwec-replay": ("degwec_bag.nodes.replay_node", replay_node.PARAMS),
}


def _run(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID="not-a-domain", ROS_HOME=str(cwd / "ros_home"),
               ROS_LOG_DIR=str(cwd / "ros_log"))
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def _command(executable: str, form: str) -> list[str]:
    if form == "script":
        return [str(BIN / executable)]
    return [sys.executable, "-m", EXECUTABLES[executable][0]]


def _empty_dir(tmp_path: Path) -> Path:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    return cwd


@pytest.mark.parametrize("form", ["script", "module"])
@pytest.mark.parametrize("executable", sorted(EXECUTABLES))
def test_help_lists_every_parameter_with_its_default_and_starts_nothing(executable, form,
                                                                        tmp_path):
    cwd = _empty_dir(tmp_path)
    proc = _run(_command(executable, form) + ["--help"], cwd)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: {executable} ")
    lines = proc.stdout.splitlines()
    for spec in EXECUTABLES[executable][1]:
        if isinstance(spec.default, Parameter.Type):  # no default: listed as unset
            assert any(line.startswith(f"  {spec.name}  (") and "unset" in line
                       for line in lines), spec.name
            continue
        line = next((line for line in lines if line.startswith(f"  {spec.name}:=")), None)
        assert line is not None, f"{spec.name} is not listed"
        shown = line[len(f"  {spec.name}:="):].split("  (")[0]
        assert yaml.safe_load(shown) == spec.default, (spec.name, shown)
        assert ("read-only" in line) == spec.read_only, line
        description = " ".join(spec.description.split())
        assert description[:40] in " ".join(proc.stdout.split()), spec.name
    assert os.listdir(cwd) == [], "--help must not start anything"


@pytest.mark.parametrize("executable", sorted(EXECUTABLES))
def test_without_help_the_same_environment_refuses_to_start(executable, tmp_path):
    # The check above relies on this: a real start fails in that environment.
    proc = _run(_command(executable, "script") + ["--ros-args", "-p", "use_sim_time:=true"],
                _empty_dir(tmp_path))
    assert proc.returncode == 1
    assert "ROS_DOMAIN_ID" in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr


@pytest.mark.parametrize("form", ["script", "module"])
@pytest.mark.parametrize("executable", sorted(EXECUTABLES))
def test_an_unknown_argument_is_refused_with_its_name(executable, form, tmp_path):
    cwd = _empty_dir(tmp_path)
    proc = _run(_command(executable, form)
                + ["--ros-args", "-p", "use_sim_time:=true", "--", "--bag-path=x"], cwd)
    assert proc.returncode == 2
    message = proc.stderr.strip()
    assert len(message.splitlines()) == 1 and "'--bag-path=x'" in message, message
    assert message.startswith(f"{executable}: error: ")
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert os.listdir(cwd) == []


def test_ros_arguments_alone_are_not_refused():
    from degwec_ros.node_main import non_ros_arguments

    argv = ["prog", "--ros-args", "-p", "a:=1", "--params-file", "f.yaml", "-r",
            "__ns:=/x", "--", "--ros-args", "--log-level", "debug"]
    assert non_ros_arguments(argv) == []
    assert non_ros_arguments(["prog", "extra", "--ros-args", "-p", "a:=1", "--", "-h"]) \
        == ["extra", "-h"]


class _Custom(Exception):
    pass


def test_spin_node_runs_the_lifecycle_in_order_and_tears_down_after_it():
    import contextlib

    from rclpy.node import Node

    from degwec_ros.node_main import Lifecycle, spin_node

    events = []

    @contextlib.contextmanager
    def signals():
        events.append("signals on")
        yield
        events.append("signals off")

    class Probe(Node):
        def __init__(self):
            super().__init__("spin_node_probe")

        def destroy_node(self):
            events.append("destroyed")
            super().destroy_node()

    def spin(executor, node):
        events.append("spin")
        return 3

    def before_teardown(node):
        # the context is still valid and nothing is destroyed yet
        events.append(f"teardown ok={node.context.ok()}")
        return 1

    told = []
    life = Lifecycle(spin=spin, before_teardown=before_teardown, signals=signals,
                     errors=(_Custom,), fatal=told.append)
    assert spin_node(Probe, "probe", ["probe"], lifecycle=life) == 3
    assert events == ["signals on", "spin", "teardown ok=True", "destroyed", "signals off"]
    assert told == []

    def failing():
        raise _Custom("bad thing")

    events.clear()
    assert spin_node(failing, "probe", ["probe"], lifecycle=life) == 1
    assert told == ["bad thing"] and events == ["signals on", "signals off"]


_SECOND_INTERRUPT = """
import os, signal, sys, time
from rclpy.node import Node
from degwec_ros.node_main import Lifecycle, spin_node

def spin(executor, node):
    os.kill(os.getpid(), signal.SIGINT)  # the first Ctrl-C ends the spin
    executor.spin()
    return 0

def before_teardown(node):
    os.kill(os.getpid(), signal.SIGINT)  # the second one (the launch's) in the teardown
    time.sleep(0.3)
    print("teardown finished", flush=True)
    return 0

life = Lifecycle(spin=spin, before_teardown=before_teardown)
sys.exit(spin_node(lambda: Node("second_interrupt_probe"), "probe", ["probe"], lifecycle=life))
"""


def test_a_second_sigint_does_not_break_off_the_teardown():
    """Ctrl-C under ``ros2 launch`` reaches a node twice (the terminal's and the launch's):
    the teardown still finishes and the process exits 0, not killed by SIGINT (-2)."""
    proc = subprocess.run([sys.executable, "-c", _SECOND_INTERRUPT], capture_output=True,
                          text=True, timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "teardown finished" in proc.stdout and "KeyboardInterrupt" not in proc.stderr


@pytest.mark.parametrize("value", [1e-10, 0.5, 3.0, 1e22, -2.5e-7, float("inf"), float("-inf"),
                                   7, True, "text", "1e-10", ["a", "b"], [0.25, 1e-12]])
def test_a_formatted_value_reads_back_as_the_same_value_in_yaml(value):
    """``-p name:=VALUE`` and ``--help`` write values that YAML 1.1 (PyYAML, the ros2 tools)
    reads back unchanged: ``1e-10`` would be a string there, ``1.0e-10`` is the float."""
    from degwec_ros.params import format_value

    assert yaml.safe_load(format_value(value)) == value
