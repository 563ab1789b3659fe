"""Declaring node parameters from one table of specs (ROS glue).

Each node lists its parameters once as :class:`ParamSpec` rows (name, default, description,
range, read-only); :func:`declare_all` declares them with full descriptors so that
``ros2 param describe`` shows the ranges, :func:`check_change` refuses a live change of a
read-only or out-of-range value with a reason (used in the on-set-parameters callback), and
:func:`command_line_help` renders the same table for ``--help``
(:mod:`degwec_ros.node_main`).  ``tools/param_tables.py`` renders it as the tables of
docs/parameters.md and as the node's shipped parameter file (:meth:`ParamSpec.facts` in each
comment).
"""

from __future__ import annotations

import dataclasses
import math
import re
import textwrap
from typing import Any, Iterable

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["ParamSpec", "declare_all", "check_change", "values",
           "check_no_unknown_overrides", "command_line_help", "format_value", "FINAL_STEP"]


@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    ``default`` may be a :class:`rclpy.parameter.Parameter.Type` for a parameter that is
    unset unless given (e.g. a string array, whose type an empty default cannot tell).
    ``constraints`` is text for what a range cannot say (e.g. ``"0 < w_min < w_max < 1"``).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()
    constraints: str = ""

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        constraints = []
        if self.choices:
            constraints.append("one of " + ", ".join(self.choices))
        if self.constraints:
            constraints.append(self.constraints)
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

    def facts(self) -> str:
        """Type, range, constraints and live/read-only in one line, e.g. ``double,
        0.001 .. 60, read-only`` (``--help`` and the shipped parameter files show it)."""
        facts = [_type_name(self.default), _span(self), self.constraints,
                 "read-only" if self.read_only else "live"]
        if isinstance(self.default, Parameter.Type):  # no default value
            facts.insert(1, "unset by default")
        return ", ".join(f for f in facts if f)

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


#: The run's final instant of a node that sends a status every so many steps (the wave
#: node, the supervisor, the estimator): its status goes out at that instant too, which the
#: runner waits for; one row for each of their tables.
FINAL_STEP = ParamSpec("final_step", -1, "step index of the run's final instant (its end "
                       "state, k = n_steps): a status goes out for it too, so that the last "
                       "one carries the final figures; -1: none", low=-1, read_only=True)


def declare_all(node: Node, specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """Declare every spec on ``node``; returns them by name.

    Values that come from a parameter file or overrides are checked against the spec too;
    an invalid start value raises ``ValueError`` naming the parameter, and so does a value
    given for a parameter the node does not declare (a typo in a parameter file).
    """
    table = {}
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
        # (get_parameter_or: an unset typed parameter reads as None instead of raising)
        problem = spec.problem(node.get_parameter_or(spec.name).value)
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
    """Current values of the declared parameters (None for an unset typed one)."""
    return {name: node.get_parameter_or(name).value for name in table}


def format_value(value: Any) -> str:
    """``value`` as written after ``-p name:=`` (YAML that reads back as ``value``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        try:
            plain = yaml.safe_load(value) == value
        except yaml.YAMLError:
            plain = False
        return value if plain and value else "'" + value.replace("'", "''") + "'"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        # YAML 1.1 (PyYAML, and so ros2 param tools) reads 1e-10 as a string: 1.0e-10
        if "e" in text and "." not in text:
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    return repr(value)


def _type_name(value: Any) -> str:
    if isinstance(value, Parameter.Type):
        return value.name.lower().replace("_array", "[]")
    if isinstance(value, (list, tuple)):
        return (_type_name(value[0]) if value else "double") + "[]"
    return {bool: "bool", int: "integer", float: "double", str: "string"}.get(
        type(value), type(value).__name__)


def _span(spec: ParamSpec) -> str:
    def number(x: float) -> str:
        return str(int(x)) if isinstance(spec.default, int) else f"{x:g}"

    if spec.choices:
        return "one of " + ", ".join(spec.choices)
    if spec.low is not None and spec.high is not None:
        return f"{number(spec.low)} .. {number(spec.high)}"
    if spec.low is not None:
        return f">= {number(spec.low)}"
    if spec.high is not None:
        return f"<= {number(spec.high)}"
    return ""


def command_line_help(prog: str, summary: str, specs: Iterable[ParamSpec]) -> str:
    """The ``--help`` text of a node executable, made from its parameter table.

    ``summary``: a docstring; its first paragraph describes the node.
    """
    lines = [f"usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE]",
             " " * len(f"usage: {prog} ") + "[-r FROM:=TO ...] [--log-level LEVEL]]", ""]
    first = " ".join(summary.strip().split("\n\n")[0].split())
    first = re.sub(r":\w+:`[~.]*([^`]+)`", r"\1", first).replace("``", "")
    lines += textwrap.wrap(first, 99)
    lines += ["", "parameters (-p NAME:=VALUE or a --params-file; the value shown is the "
              "default; live = may be", "changed at run time, e.g. with ros2 param set):"]
    for spec in specs:
        if isinstance(spec.default, Parameter.Type):  # no default value
            lines.append(f"  {spec.name}  ({spec.facts()})")
        else:
            lines.append(f"  {spec.name}:={format_value(spec.default)}  ({spec.facts()})")
        lines += textwrap.wrap(spec.description, 99, initial_indent=" " * 6,
                               subsequent_indent=" " * 6)
    lines += ["", "every node also has the ROS parameter use_sim_time:=false (true: follow "
              "/clock, as every node", "but the plant does in a run)", "",
              "ROS arguments (after --ros-args, up to an optional --): -p NAME:=VALUE, "
              "--params-file FILE,", "-r FROM:=TO (e.g. -r __ns:=/robot1, -r __node:=name), "
              "--log-level LEVEL; see the ROS 2", "documentation of ros2 run."]
    return "\n".join(lines) + "\n"
