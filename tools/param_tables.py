#!/usr/bin/env python3
"""The README's node-parameter tables and the shipped parameter files, from the nodes' own
parameter tables (``PARAMS``, :class:`degwec_ros.params.ParamSpec` rows).

    .venv/bin/python tools/param_tables.py > tables.md        # the README's tables
    .venv/bin/python tools/param_tables.py --write            # write the parameter files
    .venv/bin/python tools/param_tables.py --check            # exit 1 if one is out of date

The tables in README.md section "Node parameters" are the Markdown output
(``tests/test_readme.py`` checks that every declared parameter appears there); the files
``src/<package>/config/<node>.yaml`` are written by ``--write`` (values = the defaults, a
comment per parameter, the ``/**: ros__parameters:`` layout that ``--ros-args --params-file``
and the launch file load; ``tests/test_param_files.py`` compares them with this output).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class NodeFile:
    """One node executable and its shipped parameter file."""

    package: str
    module: str
    executable: str
    use_sim_time: bool
    sim_time_note: str
    notes: tuple[str, ...] = ()

    @property
    def params(self):
        return importlib.import_module(self.module).PARAMS


#: Every node with a parameter table, in the README's order.
NODES = {
    "plant": NodeFile("degwec_plant", "degwec_plant.nodes.plant_node", "degwec-plant", False,
                      "the plant is the clock"),
    "wave": NodeFile("degwec_plant", "degwec_plant.nodes.wave_node", "degwec-wave", True,
                     "the plant drives /clock"),
    "mpc": NodeFile("degwec_mpc", "degwec_mpc.nodes.mpc_node", "degwec-mpc", True,
                    "the plant drives /clock"),
    "weight_ctrl": NodeFile(
        "degwec_weight_ctrl", "degwec_weight_ctrl.nodes.weight_ctrl_node", "degwec-weight-ctrl",
        True, "the plant drives /clock",
        ("Defaults follow the public example of the paper; the paper's figures use "
         "damage_target 0.3 and 0.5.",)),
    "recorder": NodeFile(
        "degwec_bag", "degwec_bag.nodes.recorder_node", "degwec-recorder", False,
        "true: log times on /clock (the sim time of a run); false: the system clock",
        ("degwec record and degwec run set these parameters themselves.",)),
    "replay": NodeFile(
        "degwec_bag", "degwec_bag.nodes.replay_node", "degwec-replay", False,
        "the timing is wall time; clock_hz publishes /clock from the bag",
        ("bag_path is required: give it with -p bag_path:=DIR.",)),
}

WIDTH = 99


def config_path(name: str) -> Path:
    """The shipped parameter file of node ``name``."""
    return ROOT / "src" / NODES[name].package / "config" / f"{name}.yaml"


# -- the README's Markdown tables -----------------------------------------------------------
def _text(value) -> str:
    from rclpy.parameter import Parameter

    if isinstance(value, Parameter.Type):
        return "unset"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f"`{value}`" if value else "`''`"
    return f"`{value}`"


def _number(x, default) -> str:
    return str(int(x)) if isinstance(default, int) else f"{x:g}"


def _spec_rows(specs):
    for s in specs:
        if s.choices:
            span = ", ".join(s.choices)
        elif s.low is None and s.high is None:
            span = ""
        else:
            lo = "" if s.low is None else _number(s.low, s.default)
            hi = "" if s.high is None else _number(s.high, s.default)
            span = f"{lo} .. {hi}"
        yield s.name, _text(s.default), span, not s.read_only, s.description


def markdown_tables() -> str:
    """The README's parameter tables, one per node."""
    lines = []
    for name, node in NODES.items():
        lines += [f"#### `{name}`", "", "| parameter | default | range | live | description |",
                  "|---|---|---|---|---|"]
        lines += [f"| `{param}` | {default} | {span} | {'yes' if live else 'no'} | "
                  f"{description} |"
                  for param, default, span, live, description in _spec_rows(node.params)]
        lines.append("")
    return "\n".join(lines) + "\n"


# -- the shipped parameter files --------------------------------------------------------------
def _comment(text: str, indent: int) -> list[str]:
    """``text`` as comment lines of at most WIDTH characters (a range ``a .. b`` unbroken)."""
    prefix = " " * indent + "# "
    lines = textwrap.wrap(text.replace(" .. ", "\0..\0"), WIDTH, initial_indent=prefix,
                          subsequent_indent=prefix, break_on_hyphens=False)
    return [line.replace("\0", " ") for line in lines]


def parameter_file(name: str) -> str:
    """The text of node ``name``'s shipped parameter file."""
    from rclpy.parameter import Parameter

    from degwec_ros.params import format_value  # YAML that reads back as the value

    node = NODES[name]
    specs = node.params
    live = [s.name for s in specs if not s.read_only]
    header = [f"Parameters of the {name} node ({node.executable} --ros-args --params-file "
              f"{name}.yaml); every value is the node's default.", *node.notes,
              "Written by tools/param_tables.py from the node's parameter table (PARAMS of "
              f"{node.module}): change the table, then run tools/param_tables.py --write."]
    if live:
        header.append(f"Live parameters ({', '.join(live)}) may be changed at run time "
                      f"(ros2 param set /{name} NAME VALUE), the others are fixed at start; "
                      "an invalid value is refused with a reason.")
    else:
        header.append("Every parameter is fixed at start; an invalid value is refused with a "
                      "reason.")
    lines = [line for text in header for line in _comment(text, 0)]
    lines += ["/**:", "  ros__parameters:"]
    lines += _comment(f"{node.sim_time_note} (bool)", 4)
    lines.append(f"    use_sim_time: {format_value(node.use_sim_time)}")
    for spec in specs:
        lines += _comment(f"{spec.description} ({spec.facts()})", 4)
        if isinstance(spec.default, Parameter.Type):  # no value to write: a commented key
            lines.append(f"    # {spec.name}: []")
        else:
            lines.append(f"    {spec.name}: {format_value(spec.default)}")
    return "\n".join(lines) + "\n"


def stale_files() -> list[str]:
    """The shipped parameter files that differ from :func:`parameter_file` (or are missing)."""
    return [name for name in NODES
            if not config_path(name).is_file()
            or config_path(name).read_text() != parameter_file(name)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--write", action="store_true",
                        help="write src/<package>/config/<node>.yaml for every node")
    action.add_argument("--check", action="store_true",
                        help="exit 1 if a shipped parameter file differs from its table")
    args = parser.parse_args(argv)
    if args.write:
        for name in NODES:
            path = config_path(name)
            path.parent.mkdir(parents=True, exist_ok=True)
            text = parameter_file(name)
            if not path.is_file() or path.read_text() != text:
                path.write_text(text)
                print(f"wrote {path.relative_to(ROOT)}")
        return 0
    if args.check:
        stale = stale_files()
        for name in stale:
            path = config_path(name)
            state = "is out of date" if path.is_file() else "is missing"
            print(f"{path.relative_to(ROOT)} {state}: run tools/param_tables.py --write",
                  file=sys.stderr)
        return 1 if stale else 0
    sys.stdout.write(markdown_tables())
    return 0


if __name__ == "__main__":
    sys.exit(main())
