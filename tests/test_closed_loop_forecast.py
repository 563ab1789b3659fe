"""The offline closed loop with each forecast model: what the MPC is given and the forecast
skill in the summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from degwec_experiments import sweep
from degwec_plant.ar_forecast import ArForecaster
from degwec_plant.excitation import OutOfRecordError
from degwec_plant.forecast_skill import SkillTracker
from degwec_plant.params import default_params
from degwec_plant.wave_spec import WaveSpec, make_wave_source
from degwec_system.closed_loop import run_closed_loop
from degwec_system.scenario import Scenario

EXCERPT = Path(__file__).resolve().parent / "data" / "wave_records_excerpt.csv"
RECORD = WaveSpec(record=str(EXCERPT), column="seed_4_Nm")
AR = WaveSpec(record=str(EXCERPT), column="seed_4_Nm", forecast="ar", ar_order=16,
              ar_refit_interval_s=10.0)


def _scenario(wave: WaveSpec, **kwargs) -> Scenario:
    return Scenario(wave=wave, plant="nominal", horizon_s=10.0, **kwargs)


def test_ar_loop_gives_the_mpc_the_causal_forecast_of_each_step_and_scores_it():
    scenario = _scenario(AR, duration_s=120.0, t0=20.0)
    result = run_closed_loop(scenario)
    # The same forecasts, computed without the loop (a forecast does not depend on the
    # control), scored by a tracker of their own.
    forecaster = ArForecaster(make_wave_source(AR, default_params()), AR.ar_config,
                              t_start_s=20.0)
    tracker = SkillTracker(0.5, 20, band_edges_s=(0.0, 5.0, 10.0))
    for k in range(scenario.n_steps):
        tracker.update(k * 0.5, forecaster.forecast(20.0 + k * 0.5, 0.5, 20))
    expected = tracker.summary()
    got = result.summary["forecast_skill"]
    assert list(got) == ["0-5s", "5-10s"]
    assert got == {"0-5s": expected["0-5 s"], "5-10s": expected["5-10 s"]}
    # fitted after the warm-up (24 s of history at order 16): skilful at short leads
    assert 0.5 < got["0-5s"] < 1.0 and got["5-10s"] < got["0-5s"]


def test_perfect_forecast_has_skill_one_and_a_noisy_one_less():
    perfect = run_closed_loop(_scenario(RECORD, duration_s=20.0)).summary["forecast_skill"]
    assert perfect == {"0-5s": 1.0, "5-10s": 1.0}
    noisy = run_closed_loop(_scenario(WaveSpec(record=str(EXCERPT), column="seed_4_Nm",
                                               forecast_error=0.5), duration_s=20.0))
    skill = noisy.summary["forecast_skill"]
    assert 0.0 < skill["5-10s"] < skill["0-5s"] < 1.0


def test_skill_is_none_until_a_forecast_is_scored():
    summary = run_closed_loop(_scenario(AR, duration_s=5.0)).summary
    assert summary["forecast_skill"] == {"0-5s": None, "5-10s": None}


def test_the_causal_forecast_runs_a_record_to_its_end():
    # The perfect forecast needs the record one horizon beyond the last step; the AR
    # forecast only the plant's last period.
    with pytest.raises(OutOfRecordError):
        run_closed_loop(_scenario(RECORD, duration_s=10.0, t0=670.0))
    result = run_closed_loop(_scenario(AR, duration_s=10.0, t0=670.0))
    assert result.summary["mpc_steps"] == 20 and np.isfinite(result.summary["J1_MJ"])


def test_case_keys_of_perfect_and_noisy_cases_do_not_name_the_forecast_model():
    plain = sweep.closed_loop_case(_scenario(RECORD, duration_s=5.0), "x")
    noisy = sweep.closed_loop_case(_scenario(WaveSpec(forecast_error=0.1), duration_s=5.0), "x")
    ar = sweep.closed_loop_case(_scenario(AR, duration_s=5.0), "x")
    for case in (plain, noisy):
        assert not {"forecast", "ar_order"} & set(case.config["scenario"]["wave"])
    assert ar.config["scenario"]["wave"]["forecast"] == "ar"
    assert ar.config["scenario"]["wave"]["ar_order"] == 16
    assert sweep.scenario_of(ar.config).wave == AR
    assert sweep.scenario_of(noisy.config).wave == WaveSpec(forecast_error=0.1)
