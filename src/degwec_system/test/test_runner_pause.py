"""Pauses and resumes of the plant are said at the plant's instant of each change, also when
a resume and the rest of the run reach the monitor between two looks of the runner."""

from __future__ import annotations

import threading
import types

from degwec_ros import topics as itf
from degwec_system.monitor import RunMonitor
from degwec_system.node_params import RunOptions
from degwec_system.processes import SystemRun, _Run
from degwec_system.scenario import Scenario


def _monitor() -> types.SimpleNamespace:
    """The state :meth:`RunMonitor._on_status` keeps, without a node."""
    return types.SimpleNamespace(node_status={}, status_step={}, t0=0.0, step_s=0.5,
                                 plant_finished=False, plant_paused=False, plant_step=0,
                                 pause_changes=[], steps={})


def _plant_status(monitor, step: int, paused: bool, finished: bool = False) -> None:
    values = {"step_index": str(step), "paused": str(paused).lower(),
              "finished": str(finished).lower()}
    RunMonitor._on_status(monitor, itf.TOPIC_PLANT_STATUS, int(step * 0.5e9), values)


def test_every_pause_change_is_kept_with_its_instant():
    monitor = _monitor()
    for step, paused in ((0, False), (3, True), (3, True), (3, False), (8, False)):
        _plant_status(monitor, step, paused)
    _plant_status(monitor, 12, False, finished=True)
    assert monitor.pause_changes == [(True, 3), (False, 3)]
    assert monitor.plant_step == 12 and monitor.plant_finished and not monitor.plant_paused


def test_the_runner_says_each_change_once_at_its_instant(tmp_path):
    said = []
    run = _Run(Scenario(duration_s=6.0), RunOptions(), SystemRun({}, {}, tmp_path),
               threading.Event(), None, lambda kind, text: said.append((kind, text)),
               domain=None, range_="LOCALHOST", profile="")
    monitor = _monitor()
    _plant_status(monitor, 3, True)
    run._say_pause_changes(monitor)
    # the resume and the end of the run, seen together
    _plant_status(monitor, 3, False)
    _plant_status(monitor, 12, False, finished=True)
    run._say_pause_changes(monitor)
    run._say_pause_changes(monitor)  # nothing new: nothing said
    assert [kind for kind, _ in said] == ["pause", "pause"]
    assert said[0][1].startswith("the plant paused at step 3; resume with: ")
    assert said[1][1] == "the plant resumed at step 3"
