"""The README stays true: its first commands, parameter tables and command list."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_starts_with_the_two_commands_and_they_exist():
    block = re.search(r"```bash\n(.*?)```", README, re.S).group(1).splitlines()
    # --overwrite: the first command works a second time (tests/test_runner_out.py runs it)
    assert block[0].startswith("./tools/bootstrap.sh && .venv/bin/degwec run --out runs/demo "
                               "--overwrite")
    assert block[1].startswith("./tools/bootstrap.sh --test && .venv/bin/python -m pytest")
    assert (ROOT / "tools" / "bootstrap.sh").stat().st_mode & 0o111
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bootstrap.sh --test" in ci and "-m pytest" in ci


def test_every_node_parameter_is_documented():
    from degwec_mpc.mpc_node import PARAMS as MPC
    from degwec_plant.plant_node import PARAMS as PLANT
    from degwec_plant.wave_node import PARAMS as WAVE
    from degwec_weight_ctrl.weight_ctrl_node import PARAMETERS as WEIGHT

    names = [s.name for s in (*PLANT, *WAVE, *MPC)] + list(WEIGHT)
    missing = [n for n in names if f"| `{n}` |" not in README]
    assert not missing, f"README lacks parameters {missing}: run tools/param_tables.py"


def test_every_cli_command_is_documented():
    from degwec_bringup.cli import COMMANDS

    missing = [c for c in COMMANDS if f"degwec {c}" not in README and f"`{c}`" not in README]
    assert not missing


@pytest.mark.parametrize("placeholder", ["PARAM_TABLES", "EXPERIMENTS", "BENCHMARKS",
                                         "FAILURES", "INSTALL"])
def test_no_placeholder_is_left(placeholder):
    assert f"\n{placeholder}\n" not in README
