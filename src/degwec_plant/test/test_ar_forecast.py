"""Known-answer tests of the causal AR forecaster (degwec_plant.ar_forecast) and of the online
forecast-skill tracker (degwec_plant.forecast_skill)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from degwec_plant.ar_forecast import (
    ArConfig,
    ArForecaster,
    ArForecastError,
    _cholesky_solve,
    _normal_equations,
)
from degwec_plant.excitation import OutOfRecordError
from degwec_plant.forecast_skill import SkillError, SkillTracker
from degwec_plant.seas import BretschneiderSea
from degwec_plant.wave_records import WaveRecord

STEP_S = 0.5
N = 120  # 60 s horizon
#: the published-record excerpt of the repository (``tests/data``; its source is stated there)
EXCERPT_CSV = Path(__file__).resolve().parents[3] / "tests" / "data" / "wave_records_excerpt.csv"


class Sines:
    """A sum of three sines [N m], the kind of signal an AR model predicts exactly."""

    t_end = math.inf

    def excitation(self, t):
        t = np.asarray(t, dtype=float)
        return 1e6 * (np.sin(0.4 * t + 0.3) + 0.6 * np.sin(0.7 * t + 1.1)
                      + 0.3 * np.sin(1.3 * t + 2.0))


class AfterPresent:
    """``base`` up to ``t_k``, ``other(t)`` after it; records every time it is asked for."""

    t_end = math.inf

    def __init__(self, base, t_k, other):
        self.base, self.t_k, self.other = base, t_k, other
        self.asked: list[float] = []

    def excitation(self, t):
        t = np.asarray(t, dtype=float)
        self.asked.extend(t.ravel().tolist())
        return np.where(t <= self.t_k, self.base.excitation(t), self.other(t))


@pytest.fixture(scope="module")
def sea():
    return BretschneiderSea(seed=1)


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=float).tobytes()


# ---- configuration -----------------------------------------------------------------------

@pytest.mark.parametrize("field, value, expected", [
    ("order", 0, "order = 0: expected an integer >= 1"),
    ("order", 2.0, "order = 2.0: expected an integer"),
    ("order", True, "order = True"),
    ("window_s", -1.0, "window_s = -1.0: expected a finite number > 0"),
    ("window_s", math.nan, "window_s = nan"),
    ("window_s", 50.0, "window_s = 50.0: expected >= 72 s = 3 x order x fit_interval_s"),
    ("fit_interval_s", 0.0, "fit_interval_s = 0.0: expected a finite number > 0"),
    ("refit_interval_s", math.inf, "refit_interval_s = inf"),
    ("ridge", 0.0, "ridge = 0.0: expected a finite number > 0"),
    ("ridge", "1e-8", "ridge = '1e-8': expected a real number"),
])
def test_config_refuses_bad_values_naming_them(field, value, expected):
    with pytest.raises(ArForecastError, match="^" + expected.replace(".", r"\.")
                       .replace("(", r"\(")):
        ArConfig(**{"order": 24, "fit_interval_s": 1.0, field: value})


def test_config_from_mapping():
    assert ArConfig.from_mapping({"order": 12}) == ArConfig(order=12)
    with pytest.raises(ArForecastError, match=r"unknown AR forecast key\(s\) \['lags'\]"):
        ArConfig.from_mapping({"lags": 3})


def test_forecaster_refuses_bad_requests(sea):
    forecaster = ArForecaster(sea, t_start_s=0.0)
    with pytest.raises(ArForecastError, match=r"t_k = -1\.0 s: expected >= t_start_s"):
        forecaster.forecast(-1.0, STEP_S, N)
    with pytest.raises(ArForecastError, match="step_s = 0: expected a finite number > 0"):
        forecaster.forecast(10.0, 0, N)
    with pytest.raises(ArForecastError, match="n_intervals = 0: expected an integer >= 1"):
        forecaster.forecast(10.0, STEP_S, 0)
    with pytest.raises(ArForecastError, match="source = 3: expected an ExcitationSource"):
        ArForecaster(3)


# ---- causality and determinism -----------------------------------------------------------

@pytest.mark.parametrize("t_k", [600.0, 604.5, 609.5])
@pytest.mark.parametrize("fit_interval_s", [0.5, 1.0])
def test_forecast_does_not_depend_on_anything_after_the_present(sea, t_k, fit_interval_s):
    cfg = ArConfig(order=16, fit_interval_s=fit_interval_s)
    rng = np.random.default_rng(0)
    garbage = AfterPresent(sea, t_k, lambda t: 1e12 * rng.standard_normal(np.shape(t)))
    other_sea = AfterPresent(sea, t_k, BretschneiderSea(seed=99).excitation)
    reference = ArForecaster(sea, cfg, t_start_s=0.0).forecast(t_k, STEP_S, N)
    for source in (garbage, other_sea):
        forecast = ArForecaster(source, cfg, t_start_s=0.0).forecast(t_k, STEP_S, N)
        assert _bits(forecast) == _bits(reference)
        assert max(source.asked) <= t_k
        assert min(source.asked) >= 0.0
    assert forecast[0] == sea.excitation(t_k)


def test_forecast_does_not_depend_on_earlier_calls(sea):
    # A forecaster that has run over many steps and one started afresh at t_k (a restarted
    # process) give the same bits; so does asking twice and asking in reverse order.
    cfg = ArConfig(order=16)
    times = 500.0 + STEP_S * np.arange(50)
    running = ArForecaster(sea, cfg, t_start_s=0.0)
    forward = [running.forecast(float(t), STEP_S, N) for t in times]
    backward = ArForecaster(sea, cfg, t_start_s=0.0)
    for t, expected in reversed(list(zip(times, forward, strict=True))):
        fresh = ArForecaster(sea, cfg, t_start_s=0.0).forecast(float(t), STEP_S, N)
        assert _bits(fresh) == _bits(expected)
        assert _bits(backward.forecast(float(t), STEP_S, N)) == _bits(expected)
    assert _bits(running.forecast(float(times[-1]), STEP_S, N)) == _bits(forward[-1])


def test_refit_schedule_is_a_fixed_grid_of_times(sea):
    forecaster = ArForecaster(sea, ArConfig(order=16, refit_interval_s=10.0), t_start_s=0.0)
    assert [forecaster.refit_time(t) for t in (500.0, 509.5, 510.0, 0.3, -0.5)] == \
        [500.0, 500.0, 510.0, 0.0, -10.0]
    assert ArForecaster(sea, ArConfig(refit_interval_s=0.1)).refit_time(0.3) <= 0.3
    a, b = forecaster.model(500.0), forecaster.model(509.5)
    assert a is b and a.t_fit_s == 500.0 and a.n_samples == 601  # 300 s at 0.5 s
    assert forecaster.model(510.0).t_fit_s == 510.0


# ---- warm-up fallback --------------------------------------------------------------------

def test_warm_up_forecast_is_the_present_value_then_zero(sea):
    cfg = ArConfig(order=16, fit_interval_s=1.0, window_s=300.0, refit_interval_s=10.0)
    forecaster = ArForecaster(sea, cfg, t_start_s=100.0)
    # The fit span t_r - t_start must reach 3 x 16 x 1 s = 48 s: refit times 100 .. 140.
    for t_k in (100.0, 120.0, 147.5):
        forecast = forecaster.forecast(t_k, STEP_S, N)
        assert forecaster.model(t_k).fallback
        assert forecast[0] == sea.excitation(t_k)
        assert not np.any(forecast[1:])
    # From the refit at 150 s on, the model is fitted on the history there is, then on the
    # window: 51 samples at 150 s, 301 from 400 s.
    assert forecaster.model(150.0).n_samples == 51
    assert forecaster.model(400.0).n_samples == 301
    forecast = forecaster.forecast(150.0, STEP_S, N)
    truth = sea.excitation(150.0 + STEP_S * np.arange(N + 1))
    assert np.all(forecast[1:] != 0.0)
    assert np.sqrt(np.mean((forecast[1:5] - truth[1:5]) ** 2)) < 0.3 * sea.rms_Nm


# ---- known answers -----------------------------------------------------------------------

@pytest.mark.parametrize("cfg", [ArConfig(), ArConfig(order=12, fit_interval_s=1.0),
                                 ArConfig(order=24, fit_interval_s=1.0)])
def test_sum_of_sines_is_predicted_60_s_ahead_almost_exactly(cfg):
    # Also at a step that is no multiple of the fit interval (leads between grid points).
    source = Sines()
    forecaster = ArForecaster(source, cfg, t_start_s=0.0)
    for t_k, step_s, n in ((400.0, STEP_S, N), (400.5, STEP_S, N), (401.0, 0.3, 200)):
        forecast = forecaster.forecast(t_k, step_s, n)
        truth = source.excitation(t_k + step_s * np.arange(n + 1))
        rms = np.sqrt(np.mean(truth ** 2))
        assert np.max(np.abs(forecast - truth)) < 1e-7 * rms


def test_normal_equations_and_cholesky_match_numpy():
    rng = np.random.default_rng(3)
    y, p = rng.standard_normal(200), 7
    rows = np.lib.stride_tricks.sliding_window_view(y[:-1], p)[:, ::-1]
    gram, rhs = _normal_equations(y, p)
    np.testing.assert_allclose(gram, rows.T @ rows, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rhs, rows.T @ y[p:], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(_cholesky_solve(gram, rhs), np.linalg.solve(gram, rhs),
                               rtol=1e-10)
    with pytest.raises(ArForecastError, match="expected a positive definite matrix"):
        _cholesky_solve(np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2))


def test_record_source_and_non_finite_values():
    record = WaveRecord.from_csv(EXCERPT_CSV, column="seed_4_Nm")
    forecaster = ArForecaster(record)
    assert forecaster.t_start_s == record.t_start
    forecast = forecaster.forecast(640.0, STEP_S, N)  # the forecast may end after the record
    assert forecast[0] == record.excitation(640.0) and np.all(np.isfinite(forecast))
    with pytest.raises(OutOfRecordError):
        forecaster.forecast(record.t_end + 1.0, STEP_S, N)
    broken = AfterPresent(Sines(), 150.0, lambda t: np.full(np.shape(t), np.nan))
    broken.t_k = 100.0  # NaN from 100 s on: the fit at 150 s meets it
    with pytest.raises(ArForecastError, match=r"AR fit at t = 150\.0 s: the normal equations"):
        ArForecaster(broken, ArConfig(refit_interval_s=50.0), t_start_s=0.0).forecast(
            150.0, STEP_S, N)


def test_bretschneider_skill_is_near_one_first_and_falls_towards_zero():
    # The study of the defaults gives 0.996, 0.876, 0.187, -0.075, -0.070 for this seed and
    # these bands (seeds 1 and 3 alike); the thresholds leave a margin.
    edges = (0.0, 2.0, 5.0, 15.0, 30.0, 60.0)
    tracker = SkillTracker(STEP_S, N, band_edges_s=edges, window=10_000)
    sea = BretschneiderSea(seed=2)
    forecaster = ArForecaster(sea, t_start_s=0.0)
    for t_k in 300.0 + STEP_S * np.arange(1200):  # 600 s after a full fit window
        tracker.update(float(t_k), forecaster.forecast(float(t_k), STEP_S, N))
    assert tracker.n_scored == 1200 - N
    skill = tracker.skill()
    assert skill[0] > 0.98
    assert skill[1] > 0.75
    assert skill[0] > skill[1] > skill[2]
    assert skill[2] < 0.4
    assert np.all(np.abs(skill[3:]) < 0.2)


# ---- skill tracker -----------------------------------------------------------------------

def test_skill_tracker_on_hand_made_forecasts():
    # Truth d(k) = (-1)^k * 2; every forecast is right at lead 0-1 and off by 1 at lead 2-3
    # (N = 3, step 1 s, bands [0, 2) and [2, 3]).
    tracker = SkillTracker(1.0, 3, band_edges_s=(0.0, 2.0, 3.0), window=2)
    assert tracker.labels == ("0-2 s", "2-3 s")
    truth = [2.0 * (-1) ** k for k in range(12)]
    scored = []
    for k in range(8):
        forecast = np.array(truth[k:k + 4]) + np.array([0.0, 0.0, 1.0, 1.0])
        scored.append(tracker.update(float(k), forecast))
        if k < 3:
            assert np.all(np.isnan(tracker.skill()))
    assert scored == [False, False, False, True, True, True, True, True]
    assert tracker.n_scored == 5 and tracker.n_pooled == 2
    np.testing.assert_allclose(tracker.rmse(), [0.0, 1.0])
    np.testing.assert_allclose(tracker.skill(), [1.0, 0.5])
    assert tracker.summary() == {"0-2 s": 1.0, "2-3 s": 0.5}


def test_skill_tracker_pools_only_the_window_and_skips_gaps():
    tracker = SkillTracker(1.0, 2, band_edges_s=(0.0, 3.0), window=2)
    # Forecast made at k: the truth (all 1) plus an error e_k at every lead but 0.
    errors = {0: 3.0, 1: 3.0, 2: 0.0, 3: 0.0, 5: 0.0, 6: 0.0}
    for k, e in errors.items():  # step 4 is missing: forecasts 2, 3 and 4 are not scored
        tracker.update(float(k), np.array([1.0, 1.0 + e, 1.0 + e]))
    assert tracker.n_scored == 2  # forecasts 0 and 1
    np.testing.assert_allclose(tracker.skill(), [1.0 - math.sqrt(6.0)])
    for k in (7, 8, 9):
        tracker.update(float(k), np.ones(3))
    assert tracker.n_scored == 5  # and forecasts 5, 6, 7: the window holds only 6 and 7
    np.testing.assert_allclose(tracker.skill(), [1.0])


@pytest.mark.parametrize("kwargs, expected", [
    ({"step_s": 0.0}, "step_s = 0.0: expected a finite number > 0"),
    ({"n_intervals": 0}, "n_intervals = 0: expected an integer >= 1"),
    ({"band_edges_s": (5.0, 2.0)}, r"band_edges_s = \(5\.0, 2\.0\): expected at least 2"),
    ({"window": 0}, "window = 0: expected an integer >= 1"),
])
def test_skill_tracker_refuses_bad_configuration(kwargs, expected):
    with pytest.raises(SkillError, match="^" + expected):
        SkillTracker(**{"step_s": 0.5, "n_intervals": 4, **kwargs})


def test_skill_tracker_refuses_bad_input():
    tracker = SkillTracker(0.5, 4)
    tracker.update(1.0, np.zeros(5))
    with pytest.raises(SkillError, match=r"t_k = 1\.0 s: expected a time after the previous"):
        tracker.update(1.0, np.zeros(5))
    with pytest.raises(SkillError, match=r"t_k = 1\.7 s: expected a multiple of step_s"):
        tracker.update(1.7, np.zeros(5))
    with pytest.raises(SkillError, match=r"has shape \(4,\): expected 5 finite values"):
        tracker.update(1.5, np.zeros(4))
    with pytest.raises(SkillError, match="expected 5 finite values"):
        tracker.update(1.5, np.full(5, np.nan))
