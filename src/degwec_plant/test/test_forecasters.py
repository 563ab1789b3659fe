"""Known-answer tests of the forecasts of the excitation (degwec_plant.forecasters): perfect and
noisy forecasts, the true-value cache, forecast windows."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from degwec_plant.excitation import ExcitationSource, OutOfRecordError, WaveError
from degwec_plant.forecasters import (
    ExcitationForecaster,
    Forecaster,
    check_forecast_window,
    forecast_window_ok,
)
from degwec_plant.params import default_params
from degwec_plant.seas import BretschneiderConfig, BretschneiderSea
from degwec_plant.wave_records import WaveRecord


@pytest.fixture(scope="module")
def sea() -> BretschneiderSea:
    return BretschneiderSea(BretschneiderConfig(), default_params(), seed=7)


@pytest.fixture
def record() -> WaveRecord:
    """A short record: 0.6 s sampled every 0.2 s."""
    return WaveRecord([0.0, 0.2, 0.4, 0.6], [0.0, 100.0, -100.0, 50.0], column="seed_1_Nm")


def test_same_wave_in_another_process():
    code = ("import numpy as np\n"
            "from degwec_plant.forecasters import Forecaster\n"
            "from degwec_plant.seas import BretschneiderSea\n"
            "s = BretschneiderSea(seed=5)\n"
            "d = s.excitation(np.arange(0.0, 100.0, 0.5))\n"
            "f = Forecaster(s, relative_error=0.2, seed=9).forecast(33.5, 0.5, 120)\n"
            "print(repr(float(d.sum())), repr(float(f.sum())))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    sea = BretschneiderSea(seed=5)
    here_d = float(sea.excitation(np.arange(0.0, 100.0, 0.5)).sum())
    here_f = float(Forecaster(sea, relative_error=0.2, seed=9).forecast(33.5, 0.5, 120).sum())
    assert [float(x) for x in out] == [here_d, here_f]


def test_perfect_forecast_equals_source(sea, record):
    forecast = Forecaster(sea).forecast(100.0, 0.5, 120)
    np.testing.assert_array_equal(forecast, sea.excitation(100.0 + 0.5 * np.arange(121)))
    np.testing.assert_array_equal(Forecaster(record).forecast(0.1, 0.1, 5),
                                  record.excitation(0.1 + 0.1 * np.arange(6)))


class _CountingSource:
    """A source that counts the times it is evaluated at."""

    def __init__(self, source):
        self.source, self.evaluated = source, 0
        self.t_end, self.rms_Nm = source.t_end, source.rms_Nm

    def excitation(self, t):
        self.evaluated += np.size(t)
        return self.source.excitation(t)


@pytest.mark.parametrize("step", [0.5, 0.1])
@pytest.mark.parametrize("relative_error", [0.0, 0.3])
def test_receding_forecasts_reuse_values_and_equal_uncached_ones(sea, step, relative_error):
    counting = _CountingSource(sea)
    cached = Forecaster(counting, relative_error=relative_error, seed=2)
    n = 40
    # A receding horizon, a repeated instant (a resent state) and a jump back and forth.
    starts = [k * step for k in range(30)] + [29 * step, 3.0, 29 * step, 30 * step]
    for t0 in starts:
        fresh = Forecaster(sea, relative_error=relative_error, seed=2).forecast(t0, step, n)
        np.testing.assert_array_equal(cached.forecast(t0, step, n), fresh)
    # With step 0.1 some shifted sample times differ from the new window's in the last bit
    # and are evaluated again; most are reused either way.
    assert counting.evaluated < 0.35 * len(starts) * (n + 1)
    if step == 0.5:
        # first window, one new time per shift, none for the repeat, 3.0..14.0 s for the
        # jump back (14.5 s on are in the last window), none for the return, one new.
        assert counting.evaluated == (n + 1) + 29 + 0 + 23 + 0 + 1
    before = counting.evaluated
    assert cached.true_excitation(30 * step) == float(sea.excitation(30 * step))
    assert counting.evaluated == before
    with pytest.raises(WaveError, match="nan"):
        cached.true_excitation(math.nan)


def test_noisy_forecast_zero_at_present_and_reproducible(sea):
    truth = sea.excitation(250.0 + 0.5 * np.arange(121))
    a = Forecaster(sea, relative_error=0.3, seed=4).forecast(250.0, 0.5, 120)
    b = Forecaster(sea, relative_error=0.3, seed=4).forecast(250.0, 0.5, 120)
    c = Forecaster(sea, relative_error=0.3, seed=5).forecast(250.0, 0.5, 120)
    d = Forecaster(sea, relative_error=0.3, seed=4).forecast(250.5, 0.5, 120)
    np.testing.assert_array_equal(a, b)
    assert a[0] == truth[0]
    assert not np.allclose(a, c) and not np.allclose(a[1:], d[:-1])


def test_noisy_forecast_error_std_matches_model(sea):
    relative_error, n = 0.25, 40
    forecaster = Forecaster(sea, relative_error=relative_error, seed=1)
    starts = np.arange(600) * 7.3
    errors = np.array([forecaster.forecast(t0, 0.5, n)
                       - sea.excitation(t0 + 0.5 * np.arange(n + 1)) for t0 in starts])
    expected = relative_error * sea.rms_Nm
    assert forecaster.error_std_end_Nm == pytest.approx(expected)
    np.testing.assert_allclose(forecaster.error_std(n), expected * np.sqrt(np.arange(n + 1) / n))
    assert np.all(errors[:, 0] == 0.0)
    std = errors.std(axis=0)
    assert std[n] == pytest.approx(expected, rel=0.1)
    assert std[n // 4] == pytest.approx(expected / 2, rel=0.15)
    assert np.all(np.diff(std[::10]) > 0)


def test_forecaster_validation(sea):
    with pytest.raises(WaveError, match="relative_error = -0.1"):
        Forecaster(sea, relative_error=-0.1)
    with pytest.raises(WaveError, match="expected an ExcitationSource"):
        Forecaster(object())
    with pytest.raises(WaveError, match="step_s = 0.0"):
        Forecaster(sea).forecast(0.0, 0.0, 10)
    with pytest.raises(WaveError, match="n_intervals = 0"):
        Forecaster(sea).forecast(0.0, 0.5, 0)
    with pytest.raises(WaveError, match="t0 = nan: expected a finite time"):
        Forecaster(sea).forecast(math.nan, 0.5, 10)


def test_forecast_window_on_a_short_record(record, sea):
    assert forecast_window_ok(record, 0.0, 0.2, 3)
    assert not forecast_window_ok(record, 0.2, 0.2, 3)
    assert forecast_window_ok(sea, 1e6, 0.5, 120)
    with pytest.raises(OutOfRecordError, match=r"latest start with this horizon is 0 s"):
        Forecaster(record).forecast(0.2, 0.2, 3)
    with pytest.raises(OutOfRecordError, match=r"shorter than the 60 s horizon"):
        check_forecast_window(record, 0.0, 0.5, 120)
    assert isinstance(sea, ExcitationSource) and sea.t_end == math.inf


def test_forecaster_has_the_interface_the_nodes_use(sea):
    forecaster = Forecaster(sea)
    assert isinstance(forecaster, ExcitationForecaster) and forecaster.source is sea
    assert not isinstance(sea, ExcitationForecaster)  # a source is not a forecaster
