"""Declaring node parameters from one table of specs (ROS glue).

Each node lists its parameters once as :class:`ParamSpec` rows (name, default, description,
range, read-only); :func:`declare_all` declares them with full descriptors so that
``ros2 param describe`` shows the ranges, and :func:`check_change` refuses a live change of a
read-only or out-of-range value with a reason (used in the on-set-parameters callback).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Iterable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["ParamSpec", "declare_all", "check_change", "values", "WAVE_PARAMS",
           "wave_spec_from", "check_no_unknown_overrides"]


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One node parameter."""

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        constraints = []
        if self.choices:
            constraints.append("one of " + ", ".join(self.choices))
        if self.low is not None or self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(
                    from_value=int(self.low if self.low is not None else -2**62),
                    to_value=int(self.high if self.high is not None else 2**62), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low if self.low is not None else -math.inf),
                    to_value=float(self.high if self.high is not None else math.inf),
                    step=0.0)]
        desc.additional_constraints = "; ".join(constraints)
        return desc

    def problem(self, value: Any) -> str:
        """Why ``value`` is not acceptable ("" if it is)."""
        if isinstance(value, float) and not math.isfinite(value):
            return f"{self.name} = {value!r}: expected a finite number"
        if self.choices and value not in self.choices:
            return f"{self.name} = {value!r}: expected one of {list(self.choices)}"
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if self.low is not None and value < self.low:
                return f"{self.name} = {value!r}: expected >= {self.low!r}"
            if self.high is not None and value > self.high:
                return f"{self.name} = {value!r}: expected <= {self.high!r}"
        return ""


def declare_all(node: Node, specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """Declare every spec on ``node``; returns them by name.

    Values that come from a parameter file or overrides are checked against the spec too;
    an invalid start value raises ``ValueError`` naming the parameter, and so does a value
    given for a parameter the node does not declare (a typo in a parameter file).
    """
    table = {}
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
        problem = spec.problem(node.get_parameter(spec.name).value)
        if problem:
            raise ValueError(problem)
        table[spec.name] = spec
    check_no_unknown_overrides(node)
    return table


def check_no_unknown_overrides(node: Node) -> None:
    """Raise ``ValueError`` naming start values (``--params-file``, ``-p``) of undeclared
    parameters; rclpy would otherwise ignore them silently.  Call after declaring all."""
    # rclpy keeps the values of parameter files and -p arguments in this mapping.
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(name for name in overrides
                     if not node.has_parameter(name) and not name.startswith("qos_overrides."))
    if unknown:
        known = sorted(node.get_parameters_by_prefix(""))
        raise ValueError(f"unknown parameter(s) {unknown} for node '{node.get_name()}': "
                         f"expected names among {known}")


def check_change(table: dict[str, ParamSpec], params: list[Parameter]) -> SetParametersResult:
    """On-set-parameters check: refuse unknown-range values with a reason."""
    for param in params:
        spec = table.get(param.name)
        if spec is None:
            continue
        problem = spec.problem(param.value)
        if problem:
            return SetParametersResult(successful=False, reason=problem)
    return SetParametersResult(successful=True)


def values(node: Node, table: dict[str, ParamSpec]) -> dict[str, Any]:
    """Current values of the declared parameters."""
    return {name: node.get_parameter(name).value for name in table}


#: The sea, shared by the wave node (forecast) and the plant node (excitation it feels).
WAVE_PARAMS = (
    ParamSpec("wave_record", "", "CSV of recorded excitation (time + torque columns); "
              "empty = Bretschneider generator", read_only=True),
    ParamSpec("wave_column", "", "column of wave_record, e.g. seed_4_Nm", read_only=True),
    ParamSpec("wave_seed", 1, "seed of the generated sea", low=0, read_only=True),
    ParamSpec("wave_scale", 1.0, "factor on the generated torque [-]", low=0.0,
              read_only=True),
    ParamSpec("t0", 0.0, "start time on the wave's time axis [s] (sim time of step 0)",
              read_only=True),
)


def wave_spec_from(node: Node, forecast_error: float = 0.0, forecast_seed: int = 0):
    """The :class:`~degwec_plant.scenario.WaveSpec` described by the wave parameters."""
    from .scenario import WaveSpec

    get = node.get_parameter
    return WaveSpec(record=get("wave_record").value, column=get("wave_column").value,
                    seed=int(get("wave_seed").value), scale=float(get("wave_scale").value),
                    forecast_error=float(forecast_error), forecast_seed=int(forecast_seed))


def run_node(node_class, label: str, args=None) -> None:
    """Entry point body shared by the nodes: init, spin, the Jazzy shutdown idiom.

    A bad ``--ros-args`` (e.g. a malformed ``--params-file``) or an invalid parameter value
    ends the process with status 1 and a one-line ``FATAL`` reason instead of a traceback.
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - say why, no trace
        print(f"[{label}] FATAL: cannot start: {exc}", flush=True)
        raise SystemExit(1) from None
    from .executor import make_executor

    node = None
    executor = None
    profiler = _start_profiler()
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f"[{label}] FATAL: {exc}", flush=True)
        raise SystemExit(1) from None
    except RCLError:
        # Ctrl-C can shut the context down while the executor builds its wait set.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        _stop_profiler(profiler, label)


def _start_profiler():
    """A running cProfile profiler if ``DEGWEC_PROFILE_DIR`` is set (developer option).

    ``DEGWEC_PROFILE_CLOCK=cpu`` measures the main thread's CPU time instead of wall time
    (a wall-clock profile counts time spent blocked in the executor's wait as cost).
    """
    import os

    if not os.environ.get("DEGWEC_PROFILE_DIR"):
        return None
    import cProfile
    import time

    if os.environ.get("DEGWEC_PROFILE_CLOCK", "wall") == "cpu":
        profiler = cProfile.Profile(time.thread_time)
    else:
        profiler = cProfile.Profile()
    profiler.enable()
    return profiler


def _stop_profiler(profiler, label: str) -> None:
    """Write the profile to ``$DEGWEC_PROFILE_DIR/<label>-<pid>.prof``."""
    if profiler is None:
        return
    import os
    from pathlib import Path

    profiler.disable()
    out = Path(os.environ["DEGWEC_PROFILE_DIR"])
    out.mkdir(parents=True, exist_ok=True)
    profiler.dump_stats(str(out / f"{label}-{os.getpid()}.prof"))
