"""A bad scenario is refused in the words of what the user typed: the option of the command
line (``--duration``) or the launch argument (``duration:=``), not the scenario's field
(``duration_s``); a wave record too short for the run names the duration and the forecast
beyond it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from degwec_plant.excitation import OutOfRecordError
from degwec_plant.wave_spec import ScenarioError, WaveSpec
from degwec_system.options import (
    FIELD_OPTIONS,
    SCENARIO_OPTIONS,
    in_option_words,
    run_options_in_words,
    scenario_from_options,
)
from degwec_system.scenario import Scenario


def test_every_field_maps_to_an_option_of_its_own():
    fields = ({f.name for f in dataclasses.fields(Scenario)}
              | {f.name for f in dataclasses.fields(WaveSpec)})
    options = {o.name for o in SCENARIO_OPTIONS}
    # every field but the wave itself, each from an option of its own
    assert set(FIELD_OPTIONS) == fields - {"wave"}
    assert set(FIELD_OPTIONS.values()) <= options
    assert len(set(FIELD_OPTIONS.values())) == len(FIELD_OPTIONS)


@pytest.mark.parametrize("message, cli, launch", [
    ("duration_s = 0.0: expected a finite number > 0",
     "--duration 0.0: expected a finite number > 0",
     "duration:=0.0: expected a finite number > 0"),
    ("horizon_s = 7.3: expected a multiple of step_s (0.5)",
     "--horizon 7.3: expected a multiple of --step (0.5)",
     "horizon:=7.3: expected a multiple of step (0.5)"),
    ("forecast = 'noisy' with forecast_error = 0: expected a relative error > 0 "
     "(--forecast-error REL)",
     "--forecast 'noisy' with --forecast-error 0: expected a relative error > 0 "
     "(--forecast-error REL)",
     "forecast:='noisy' with forecast_error:=0: expected a relative error > 0 "
     "(forecast_error:=REL)"),
    # a plain word that is also a field stays a word
    ("estimator = 'kf' with plant = 'nominal': expected the fine plant",
     "--estimator 'kf' with --plant 'nominal': expected the fine plant",
     "estimator:='kf' with plant:='nominal': expected the fine plant"),
    ("scale = -1.0: expected a finite number >= 0", "--wave-scale -1.0: expected a finite "
     "number >= 0", "wave_scale:=-1.0: expected a finite number >= 0"),
])
def test_field_names_become_the_options(message, cli, launch):
    assert in_option_words(message) == cli
    assert in_option_words(message, launch=True) == launch


def test_a_file_name_is_left_as_it_is():
    message = "wave record '/data/duration_s.csv' given without a column: expected --wave-column"
    assert in_option_words(message) == message


def test_a_command_with_other_options_names_its_own():
    message = "duration_s = 10.3: expected a multiple of step_s (0.5)"
    assert in_option_words(message, options={"duration_s": "--window"}) == (
        "--window 10.3: expected a multiple of --step (0.5)")
    message = "eval_every_s = 25.0: expected a multiple of step_s (0.3)"
    assert in_option_words(message, options={"eval_every_s": "the evaluation interval"}) == (
        "the evaluation interval 25.0: expected a multiple of --step (0.3)")
    message = "window_s = 1.0: expected >= 6 s = 3 x order x fit_interval_s"
    ar = {"window_s": "--ar-window", "order": "--ar-order", "fit_interval_s": "--ar-fit-interval"}
    assert in_option_words(message, options=ar) == (
        "--ar-window 1.0: expected >= 6 s = 3 x --ar-order x --ar-fit-interval")


@pytest.mark.parametrize("values, cli, launch", [
    ({"duration": 10.3}, "--duration 10.3: expected a multiple of --step (0.5)",
     "duration:=10.3: expected a multiple of step (0.5)"),
    ({"step": 0.3, "duration": 6.0, "horizon": 9.0, "adaptive": True},
     "--eval-every 25.0: expected a multiple of --step (0.3)",
     "eval_every:=25.0: expected a multiple of step (0.3)"),
    ({"wave_record": "r.csv"}, "given without a column: expected --wave-column NAME",
     "given without a column: expected wave_column:=NAME"),
])
def test_scenario_from_options_names_the_option(values, cli, launch):
    with pytest.raises(ScenarioError) as info:
        scenario_from_options(values)
    assert cli in str(info.value)
    with pytest.raises(ScenarioError) as info:
        scenario_from_options(values, launch=True)
    assert launch in str(info.value)


class _Record:
    """A source that covers [0, 100] s."""

    t_start, t_end = 0.0, 100.0

    def excitation(self, t):
        return np.zeros_like(np.asarray(t, dtype=float))


@pytest.mark.parametrize("scenario, ahead, expected", [
    (Scenario(duration_s=200.0, horizon_s=10.0), 19,
     "the wave record covers [0, 100] s, shorter than the run needs: [0, 209.5] s from "
     "t0 = 0 s, the 200 s duration and 9.5 s beyond for the last 10 s forecast: expected a "
     "duration of at most 90.5 s"),
    (Scenario(duration_s=200.0, horizon_s=10.0), 0,
     "shorter than the run needs: [0, 200] s from t0 = 0 s, the 200 s duration: expected a "
     "duration of at most 100 s"),
    (Scenario(duration_s=10.0, horizon_s=60.0, t0=50.0), 119,
     "expected a horizon shorter than the 50 s of record after t0"),
    (Scenario(duration_s=10.0, horizon_s=10.0, t0=-5.0), 19, "expected t0 >= 0 s"),
])
def test_a_record_too_short_for_the_run_names_duration_and_horizon(scenario, ahead, expected):
    with pytest.raises(OutOfRecordError) as info:
        scenario.check_covered(_Record(), ahead)
    assert expected in str(info.value)
    assert "horizon" not in str(info.value).partition("needs")[0]


def test_a_record_that_covers_the_run_passes():
    Scenario(duration_s=90.0, horizon_s=10.0).check_covered(_Record(), 19)


def test_fixed_weights_take_any_step_and_report_every_round_multiple():
    """The evaluation interval moves the index only with adaptive weights: fixed weights at a
    step that does not divide it are not refused for an option the user never typed."""
    scenario = scenario_from_options({"step": 0.3, "duration": 6.0, "horizon": 9.0})
    assert not scenario.adaptive and scenario.eval_interval_steps == 83  # round(25 / 0.3)


@pytest.mark.parametrize("field, value, cli, launch", [
    ("respawn_delay_s", -1.0, "--respawn-delay -1.0:", "respawn_delay:=-1.0:"),
    ("foxglove_port", 70000, "--foxglove 70000:", "foxglove_port:=70000:"),
    ("plan_timeout_s", 0.0, "--plan-timeout 0.0:", "plan_timeout:=0.0:"),
])
def test_run_option_messages_name_the_option(field, value, cli, launch):
    message = f"{field} = {value!r}: expected something else"
    assert run_options_in_words(message).startswith(cli)
    assert run_options_in_words(message, launch=True).startswith(launch)
