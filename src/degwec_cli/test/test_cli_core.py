"""The command line's own logic, without ROS: options built from the one table of
:mod:`degwec_system.options`, the console summary's wording, the interruption between steps."""

from __future__ import annotations

import argparse
import signal

import pytest

from degwec_cli.simulate import (
    Interruption,
    add_scenario_arguments,
    energy_text,
    scenario_from_args,
    weights_text,
)
from degwec_system.options import SCENARIO_OPTIONS
from degwec_system.scenario import Scenario


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(add_help=False)
    add_scenario_arguments(parser)
    return parser


def test_every_scenario_option_is_a_flag_and_no_option_gives_the_default_scenario():
    parser = _parser()
    flags = {a.option_strings[0] for a in parser._actions if a.option_strings}
    assert {o.flag for o in SCENARIO_OPTIONS} == flags
    assert scenario_from_args(parser.parse_args([])) == Scenario()


def test_options_reach_the_scenario_fields():
    args = _parser().parse_args(["--horizon", "30", "--adaptive", "--estimator", "kf",
                                 "--velocity-noise", "off", "--plant-param",
                                 "capacitance_C0=1.1", "--plant-param", "stiffness=0.9"])
    s = scenario_from_args(args)
    assert s.horizon_s == 30.0 and s.adaptive and s.index == 6  # the paper's start
    assert s.estimator == "kf" and s.velocity_noise_deg_s is None
    assert s.plant_params == (("capacitance_C0", 1.1), ("stiffness", 0.9))


def test_the_summary_says_what_was_harvested_and_how_the_weights_were_set():
    summary = {"J1_MJ": -3.5, "J1_with_storage_MJ": 0.25, "final_index": 8,
               "index_changes": 3, "scenario": {"adaptive": False, "index": 0, "w2": 0.4}}
    assert energy_text(summary).startswith("J1 = -3.500000 MJ: 3.500000 MJ harvested")
    assert "J1 + ΔΨ = 0.250000 MJ" in energy_text(summary)
    assert weights_text(summary) == "fixed weights w2 = 0.4"
    assert weights_text({**summary, "scenario": {"adaptive": False, "index": 5}}) == \
        "fixed index 5"
    assert weights_text({**summary, "scenario": {"adaptive": True}}) == \
        "final index 8 (3 changes)"
    assert "none harvested" in energy_text({**summary, "J1_MJ": 0.2})


def test_an_interruption_is_raised_between_steps_not_inside_them():
    seen = []
    with Interruption() as interruption:
        progress = interruption.progress(lambda done, total: seen.append(done))
        progress(1, 10)
        interruption._note(signal.SIGINT, None)  # what the handler does: only a flag
        with pytest.raises(KeyboardInterrupt):
            progress(2, 10)  # the step is done (and reported) before the interruption
    assert seen == [1, 2] and interruption.step == 2
    assert signal.getsignal(signal.SIGINT) is not interruption._note  # handlers restored
