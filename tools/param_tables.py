#!/usr/bin/env python3
"""Print the README's node-parameter tables from the nodes' own parameter declarations.

    .venv/bin/python tools/param_tables.py > /tmp/tables.md

The tables in README.md section "Node parameters" are this script's output; the test
``tests/test_readme.py`` checks that every declared parameter appears there.
"""

from __future__ import annotations


def _text(value) -> str:
    from rclpy.parameter import Parameter

    if isinstance(value, Parameter.Type):
        return "unset"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f"`{value}`" if value else "`''`"
    return f"`{value}`"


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


def _number(x, default) -> str:
    return str(int(x)) if isinstance(default, int) else f"{x:g}"


def main() -> None:
    from degwec_bringup.nodes import recorder_node
    from degwec_mpc.nodes import mpc_node
    from degwec_plant.nodes import plant_node, wave_node
    from degwec_weight_ctrl.nodes import weight_ctrl_node

    tables = [
        ("plant", _spec_rows(plant_node.PARAMS)),
        ("wave", _spec_rows(wave_node.PARAMS)),
        ("mpc", _spec_rows(mpc_node.PARAMS)),
        ("weight_ctrl", _spec_rows(weight_ctrl_node.PARAMS)),
        ("recorder", _spec_rows(recorder_node.PARAMS)),
    ]
    for node, rows in tables:
        print(f"#### `{node}`\n")
        print("| parameter | default | range | live | description |")
        print("|---|---|---|---|---|")
        for name, default, span, live, description in rows:
            print(f"| `{name}` | {default} | {span} | {'yes' if live else 'no'} | "
                  f"{description} |")
        print()


if __name__ == "__main__":
    main()
