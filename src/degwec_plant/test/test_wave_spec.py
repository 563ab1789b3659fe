"""The forecast model of a scenario's wave: which names mean what, what is refused, and the
forecaster each one builds."""

from __future__ import annotations

import pytest

from degwec_plant.ar_forecast import ArConfig, ArForecaster
from degwec_plant.forecasters import Forecaster
from degwec_plant.params import default_params
from degwec_plant.wave_spec import ScenarioError, WaveSpec, make_forecaster, make_wave_source
from degwec_system.scenario import Scenario


def test_an_unnamed_forecast_follows_the_forecast_error_as_before():
    assert WaveSpec().forecast == "perfect"
    assert WaveSpec(forecast_error=0.2).forecast == "noisy"
    # an older scenario file has no forecast key: its error keeps meaning "noisy"
    old = Scenario.from_dict({"wave": {"seed": 3, "forecast_error": 0.1, "forecast_seed": 2}})
    assert old.wave.forecast == "noisy" and old.wave.forecast_error == 0.1


def test_the_scenario_dict_carries_the_forecast_and_its_options():
    wave = WaveSpec(forecast="ar", ar_order=16, ar_window_s=120.0, ar_fit_interval_s=1.0,
                    ar_refit_interval_s=10.0, ar_ridge=1e-8)
    data = Scenario(wave=wave).to_dict()
    assert data["wave"]["forecast"] == "ar" and data["wave"]["ar_order"] == 16
    assert Scenario.from_dict(data).wave == wave
    assert wave.ar_config == ArConfig(order=16, window_s=120.0, fit_interval_s=1.0,
                                      refit_interval_s=10.0, ridge=1e-8)


@pytest.mark.parametrize("kwargs, expected", [
    ({"forecast": "oracle"}, "forecast = 'oracle': expected one of perfect, noisy, ar"),
    ({"forecast": "noisy"}, "forecast = 'noisy' with forecast_error = 0"),
    ({"forecast": "perfect", "forecast_error": 0.1},
     "forecast_error = 0.1 with forecast = 'perfect': expected 0"),
    ({"forecast": "ar", "forecast_error": 0.1},
     "forecast_error = 0.1 with forecast = 'ar': expected 0"),
    ({"ar_order": 16}, "ar_order = 16 with forecast = 'perfect': expected the AR options "
     "only with forecast 'ar'"),
    ({"forecast_error": 0.1, "ar_ridge": 1e-6}, "ar_ridge = 1e-06 with forecast = 'noisy'"),
    ({"forecast": "ar", "ar_order": 0}, "ar_order = 0: expected an integer >= 1"),
    ({"forecast": "ar", "ar_window_s": 50.0},
     "ar_window_s = 50.0: expected >= 72 s = 3 x ar_order x ar_fit_interval_s"),
    ({"forecast": "ar", "ar_ridge": 0.0}, "ar_ridge = 0.0: expected a finite number > 0"),
    ({"forecast": "ar", "ar_refit_interval_s": -1.0}, "ar_refit_interval_s = -1.0"),
])
def test_bad_forecast_settings_are_refused_in_one_line(kwargs, expected):
    with pytest.raises(ScenarioError) as info:
        WaveSpec(**kwargs)
    assert expected in str(info.value) and "\n" not in str(info.value)


def test_make_forecaster_builds_the_named_model():
    params = default_params()
    perfect = make_forecaster(WaveSpec(), make_wave_source(WaveSpec(), params))
    assert isinstance(perfect, Forecaster) and perfect.relative_error == 0.0
    noisy = make_forecaster(WaveSpec(forecast_error=0.3, forecast_seed=4),
                            make_wave_source(WaveSpec(), params))
    assert isinstance(noisy, Forecaster) and noisy.relative_error == 0.3 and noisy.seed == 4
    spec = WaveSpec(forecast="ar", ar_order=12)
    ar = make_forecaster(spec, make_wave_source(spec, params), t_start_s=40.0)
    assert isinstance(ar, ArForecaster) and ar.config == spec.ar_config
    assert ar.t_start_s == 40.0
    # the device has seen nothing before t0: no forecast of an earlier time
    with pytest.raises(ValueError, match="t_start_s"):
        ar.forecast(39.5, 0.5, 10)
    assert ar.true_excitation(41.0) == float(ar.source.excitation(41.0))


def test_perfect_keeps_the_sea_and_drops_the_forecast_settings():
    spec = WaveSpec(seed=5, scale=1.5, forecast="ar", ar_order=8, ar_window_s=60.0)
    assert spec.perfect() == WaveSpec(seed=5, scale=1.5)
    assert WaveSpec(forecast_error=0.2).perfect() == WaveSpec()
