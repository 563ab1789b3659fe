"""Known-answer tests of the synthesised sea (degwec_plant.seas): configuration, spectrum,
harmonic tables, time domain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from degwec_plant.excitation import WaveError
from degwec_plant.params import default_params
from degwec_plant.seas import (
    BretschneiderConfig,
    BretschneiderSea,
    bretschneider_spectrum,
    excitation_coefficient,
)

LONG_DT_S = 0.5
LONG_DURATION_S = 20000.0


@pytest.fixture(scope="module")
def sea() -> BretschneiderSea:
    return BretschneiderSea(BretschneiderConfig(), default_params(), seed=7)


@pytest.fixture(scope="module")
def long_record(sea) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, LONG_DURATION_S, LONG_DT_S)
    return t, sea.excitation(t)


# ---- configuration -----------------------------------------------------------------------

def test_config_defaults_are_the_papers_and_the_published_generators():
    cfg = BretschneiderConfig()
    assert cfg.n_frequencies == 50
    assert (cfg.A_B, cfg.B_B, cfg.scale) == (0.0032, 0.1054, 1.0)
    # 50 lines from 0.05 rad/s to 3 x the 0.1 Hz base frequency, A_i with dw_A = pi / 20.
    np.testing.assert_allclose(cfg.omegas_rad_s[[0, 49]], [0.05, 3 * 2 * math.pi * 0.1])
    assert cfg.delta_omega_rad_s == pytest.approx(0.0374481, rel=1e-5)
    assert cfg.amplitude_increment_rad_s == pytest.approx(math.pi / 20)
    assert BretschneiderConfig(amplitude_delta_omega_rad_s=0.0).amplitude_increment_rad_s \
        == cfg.delta_omega_rad_s
    assert cfg.gamma_model == "linear_fit"


def test_default_sea_has_the_size_of_the_published_records():
    # The published records have a torque standard deviation of about 1.57e6 N m.
    assert BretschneiderSea().rms_Nm == pytest.approx(1.57e6, rel=0.02)


def test_gamma_models():
    params = default_params()
    fit = excitation_coefficient(params, params.gamma_omega, "linear_fit")
    np.testing.assert_allclose(fit, params.gamma_values, rtol=0.1, atol=1e6)
    with pytest.raises(ValueError, match="gamma model = 'cubic'"):
        excitation_coefficient(params, [1.0], "cubic")
    with pytest.raises(ValueError, match="gamma_model = 'cubic'"):
        BretschneiderConfig(gamma_model="cubic")


@pytest.mark.parametrize("field, value", [
    ("n_frequencies", 0), ("n_frequencies", 2.5), ("n_frequencies", True),
    ("omega_0_rad_s", 0.0), ("omega_0_rad_s", -1.0), ("omega_0_rad_s", math.nan),
    ("delta_omega_rad_s", 0.0), ("delta_omega_rad_s", math.inf),
    ("A_B", -0.1), ("A_B", "0.0032"), ("B_B", 0.0), ("B_B", math.nan),
    ("scale", -1.0), ("phase_drift_rad", -0.1), ("phase_drift_terms", 0),
    ("phase_drift_period_min_s", 0.0), ("phase_drift_period_max_s", math.inf),
])
def test_config_rejects_bad_values_naming_field_and_value(field, value):
    with pytest.raises(WaveError) as info:
        BretschneiderConfig(**{field: value})
    message = str(info.value)
    assert field in message and repr(value) in message and "expected" in message


def test_config_rejects_inverted_drift_periods():
    with pytest.raises(WaveError, match="phase_drift_period_max_s = 100.0: expected >="):
        BretschneiderConfig(phase_drift_period_min_s=200.0, phase_drift_period_max_s=100.0)


def test_config_from_mapping():
    cfg = BretschneiderConfig.from_mapping({"n_frequencies": 10, "scale": 0.5})
    assert cfg == BretschneiderConfig(n_frequencies=10, scale=0.5)
    with pytest.raises(WaveError, match=r"unknown wave configuration key\(s\) \['nf'\]"):
        BretschneiderConfig.from_mapping({"nf": 10})


def test_sea_rejects_bad_seed():
    with pytest.raises(WaveError, match="seed = -1"):
        BretschneiderSea(seed=-1)


# ---- spectrum, coefficients, harmonic tables ----------------------------------------------

def test_bretschneider_spectrum_formula_and_peak():
    w = np.array([-1.0, 0.0, 0.5, 1.0])
    expected = 0.0032 * w[2:] ** -5 * np.exp(-0.1054 * w[2:] ** -4)
    np.testing.assert_allclose(bretschneider_spectrum(w, 0.0032, 0.1054),
                               [0.0, 0.0, *expected])
    grid = np.linspace(0.2, 2.0, 200001)
    peak = grid[np.argmax(bretschneider_spectrum(grid, 0.0032, 0.1054))]
    assert peak == pytest.approx((0.8 * 0.1054) ** 0.25, abs=1e-4)


def test_excitation_coefficient_interpolates_and_holds_ends():
    params = default_params()
    wt, gt = params.gamma_omega, params.gamma_values
    np.testing.assert_allclose(excitation_coefficient(params, wt), gt)
    mid = 0.5 * (wt[10] + wt[11])
    assert excitation_coefficient(params, mid) == pytest.approx(0.5 * (gt[10] + gt[11]))
    np.testing.assert_array_equal(excitation_coefficient(params, [0.0, wt[0] / 2]), gt[0])
    np.testing.assert_array_equal(excitation_coefficient(params, [wt[-1] * 1.5, 100.0]),
                                  gt[-1])


def test_harmonic_tables(sea):
    cfg = sea.config
    np.testing.assert_allclose(sea.omegas, cfg.omegas_rad_s)
    np.testing.assert_allclose(
        sea.amplitudes, np.sqrt(2 * sea.spectrum(sea.omegas) * cfg.amplitude_increment_rad_s))
    np.testing.assert_allclose(
        sea.torque_amplitudes,
        excitation_coefficient(sea.params, sea.omegas, cfg.gamma_model) * sea.amplitudes)
    # A_i^2 / 2 = S(w_i) dw, so the line powers are a Riemann sum of the torque spectrum.
    assert sea.variance_Nm2 == pytest.approx(
        np.sum(sea.torque_spectrum(sea.omegas)) * cfg.delta_omega_rad_s, rel=1e-12)
    with pytest.raises(ValueError):
        sea.omegas[0] = 1.0


def test_dominant_frequency_is_argmax_of_amplitudes(sea):
    assert sea.dominant_frequency_rad_s == sea.omegas[np.argmax(sea.amplitudes)]
    # The comb straddles the spectral peak (4 B_B / 5)^(1/4) = 0.539 rad/s.
    assert abs(sea.dominant_frequency_rad_s - (0.8 * 0.1054) ** 0.25) \
        <= sea.config.delta_omega_rad_s / 2
    # A comb that starts above the peak is dominated by its first line.
    high = BretschneiderSea(BretschneiderConfig(omega_0_rad_s=2 * math.pi * 0.1))
    assert high.dominant_frequency_rad_s == pytest.approx(2 * math.pi * 0.1)
    # A comb that straddles the peak picks the line nearest to (4 B_B / 5)^(1/4).
    wide = BretschneiderSea(BretschneiderConfig(omega_0_rad_s=0.3, delta_omega_rad_s=0.01))
    peak = (0.8 * 0.1054) ** 0.25
    assert abs(wide.dominant_frequency_rad_s - peak) <= 0.005 + 1e-12
    assert wide.dominant_frequency_hz == pytest.approx(wide.dominant_frequency_rad_s / 2 / np.pi)


def test_scale_multiplies_torque_and_spectrum():
    t = np.linspace(0.0, 300.0, 601)
    base = BretschneiderSea(seed=3)
    double = BretschneiderSea(BretschneiderConfig(scale=2.0), seed=3)
    np.testing.assert_allclose(double.excitation(t), 2.0 * base.excitation(t), rtol=1e-12)
    np.testing.assert_allclose(double.torque_spectrum(base.omegas),
                               4.0 * base.torque_spectrum(base.omegas), rtol=1e-12)
    np.testing.assert_array_equal(BretschneiderSea(BretschneiderConfig(scale=0.0))
                                  .excitation(t), 0.0)


# ---- time domain -------------------------------------------------------------------------

def test_excitation_is_the_sum_of_harmonics(sea):
    t = np.array([0.0, 12.3, 4567.8])
    phases = sea.phases(t)
    expected = np.sin(t[:, None] * sea.omegas + phases) @ sea.torque_amplitudes
    np.testing.assert_allclose(sea.excitation(t), expected, rtol=1e-12)
    np.testing.assert_allclose(phases[0], sea.initial_phases + sea.config.phase_drift_rad
                               * np.sin(2 * np.pi / sea.drift_periods_s * 0.0
                                        + sea.drift_phases).sum(axis=1))


def test_excitation_is_vectorised_and_pointwise(sea):
    t = np.linspace(-50.0, 50.0, 12).reshape(3, 4)
    d = sea.excitation(t)
    assert d.shape == (3, 4)
    pointwise = np.array([float(sea.excitation(float(tk))) for tk in t.ravel()])
    np.testing.assert_allclose(d.ravel(), pointwise, rtol=1e-12, atol=1e-6)
    assert np.shape(sea.excitation(1.0)) == ()
    with pytest.raises(WaveError, match="time nan s: expected finite times"):
        sea.excitation([0.0, math.nan])


def test_same_seed_same_wave_different_seed_different_wave():
    t = np.arange(0.0, 600.0, 0.5)
    a = BretschneiderSea(seed=11).excitation(t)
    b = BretschneiderSea(seed=11).excitation(t)
    c = BretschneiderSea(seed=12).excitation(t)
    np.testing.assert_array_equal(a, b)
    assert np.std(a - c) > 0.5 * np.std(a)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.5


def _autocorrelation(d: np.ndarray, lag_samples: int) -> float:
    return float(np.mean(d[:-lag_samples] * d[lag_samples:]) / np.mean(d * d))


def test_without_drift_the_sea_is_periodic():
    # w_0 = 2 pi 0.1 and dw = 2 pi 0.006 share the fundamental 2 pi 0.002 rad/s: period 500 s.
    sea = BretschneiderSea(BretschneiderConfig(
        omega_0_rad_s=2 * math.pi * 0.1, delta_omega_rad_s=2 * math.pi * 0.006,
        phase_drift_rad=0.0), seed=2)
    t = np.linspace(0.0, 200.0, 401)
    np.testing.assert_allclose(sea.excitation(t + 500.0), sea.excitation(t),
                               atol=1e-6 * sea.rms_Nm)


def test_drifting_phases_remove_periodicity(long_record):
    _, d = long_record
    lags_s = np.arange(500.0, 5001.0, 500.0)
    rho = [_autocorrelation(d, round(lag / LONG_DT_S)) for lag in lags_s]
    assert max(abs(r) for r in rho) < 0.2, rho
    assert _autocorrelation(d, 1) > 0.8  # sanity: strongly correlated over one sample


def test_long_record_recovers_total_variance(sea, long_record):
    _, d = long_record
    assert abs(np.mean(d)) < 0.02 * sea.rms_Nm
    assert np.var(d) == pytest.approx(sea.variance_Nm2, rel=0.05)


def test_long_record_recovers_band_powers(sea, long_record):
    _, d = long_record
    f_hz, pxx = welch(d, fs=1.0 / LONG_DT_S, nperseg=4096, detrend=False)
    w_rad_s = 2 * np.pi * f_hz
    df_hz = f_hz[1] - f_hz[0]
    cfg = sea.config
    # Bands of 10+ lines carrying comparable power (the lines below 0.45 rad/s carry < 5 %).
    line_edges = cfg.omega_0_rad_s + cfg.delta_omega_rad_s * np.array(
        [-0.5, 13.5, 23.5, 33.5, cfg.n_frequencies - 0.5])
    # Power that drifted below the first line belongs to the first band.
    welch_edges = line_edges.copy()
    welch_edges[0], welch_edges[-1] = 0.0, w_rad_s[-1] + 1.0
    line_power = sea.torque_amplitudes ** 2 / 2
    for k in range(len(line_edges) - 1):
        in_welch = (w_rad_s >= welch_edges[k]) & (w_rad_s < welch_edges[k + 1])
        welch_power = np.sum(pxx[in_welch]) * df_hz
        in_lines = (sea.omegas > line_edges[k]) & (sea.omegas < line_edges[k + 1])
        lines = np.sum(line_power[in_lines])
        grid = np.linspace(line_edges[k], line_edges[k + 1], 2001)
        integral = np.trapezoid(sea.torque_spectrum(grid), grid)
        # The drift spreads each line over about +-0.5 dw, so a little power crosses band
        # edges: over 10 seeds the deviation stays below 7 %.
        assert welch_power == pytest.approx(lines, rel=0.12), (k, welch_power, lines)
        assert welch_power == pytest.approx(integral, rel=0.12), (k, welch_power, integral)
    assert np.sum(pxx) * df_hz == pytest.approx(sea.variance_Nm2, rel=0.05)


def test_excitation_of_a_time_does_not_depend_on_the_other_times(sea):
    t = 33.5 + 0.5 * np.arange(121)
    batch = sea.excitation(t)
    np.testing.assert_array_equal(batch, [float(sea.excitation(x)) for x in t])
    np.testing.assert_array_equal(batch, np.concatenate([sea.excitation(t[:7]),
                                                         sea.excitation(t[7:])]))
