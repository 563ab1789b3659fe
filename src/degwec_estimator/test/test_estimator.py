"""The estimator's core: the excitation models, the filter's transition against the model's
RK4 step, the compiled kernel against the numpy filter, and the estimator on a flap whose
truth is known (the excitation recovered, lost and bad samples, a divergence)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from degwec_estimator.estimator import (
    EstimatorConfig,
    EstimatorError,
    StateEstimator,
    design_model,
)
from degwec_estimator.excitation_models import (
    TORQUE_SCALE,
    harmonic_bank,
    harmonic_bank_for,
    random_walk,
)
from degwec_estimator.kalman import (
    FlapKalmanFilter,
    from_triangle,
    period_kernel,
    transition,
    triangle,
)
from degwec_plant.model import rk4_foh_step
from degwec_plant.params import N_STATE, default_params
from degwec_plant.plant_sim import PlantSimulator
from degwec_plant.seas import BretschneiderSea
from degwec_plant.sensors import SensorConfig, SensorModel

P = default_params()
STEP = 0.5


def test_a_resonator_bank_has_the_stationary_variance_it_was_built_for():
    model = harmonic_bank_for(0.3, 1.8, 6, 0.05, torque_std=1.5)
    g = model.G @ model.Qc @ model.G.T
    stationary = scipy.linalg.solve_continuous_lyapunov(model.F, -g)
    assert model.H @ stationary @ model.H == pytest.approx(1.5 ** 2, rel=1e-9)
    np.testing.assert_allclose(np.diag(model.P0), np.diag(stationary), rtol=1e-9)


@pytest.mark.parametrize(("call", "message"), [
    (lambda: random_walk(0.0), "sigma_rate = 0.0"),
    (lambda: harmonic_bank([0.5, -1.0], 0.1, 1.0), "omegas"),
    (lambda: harmonic_bank_for(1.0, 0.5, 4, 0.1, 1.0), "omega_high = 0.5"),
    (lambda: EstimatorConfig(model="ekf"), "estimator model 'ekf'"),
    (lambda: EstimatorConfig(resonators=0), "resonators = 0"),
    (lambda: EstimatorConfig(omega_low_rad_s=3.0), "omega_high_rad_s"),
])
def test_bad_settings_are_refused_naming_them(call, message):
    with pytest.raises((ValueError, EstimatorError), match=message.replace("(", r"\(")):
        call()


def test_the_transition_is_the_rk4_step_of_the_model():
    """With a random-walk excitation (d held over the interval) the filter's transition of
    [x, d] is the model's RK4-FOH step with d0 = d1 = d, to rounding."""
    kf = FlapKalmanFilter(P, random_walk(1.0))
    x = np.array([0.12, -0.04, 250.0, 80.0, -60.0])
    d = 1.3e6
    phi = transition(kf.A, 300.0, 420.0, 0.05)
    moved = phi @ np.concatenate([x, [d / TORQUE_SCALE]])
    xi = rk4_foh_step(P, np.concatenate([x, [0.0, 0.0]]), 300.0, 420.0, d, d, 0.05)
    np.testing.assert_allclose(moved[:N_STATE], xi[:N_STATE], rtol=1e-12, atol=1e-12)
    assert moved[N_STATE] == pytest.approx(d / TORQUE_SCALE, rel=1e-15)


def test_the_compiled_kernel_is_the_numpy_filter():
    kf = FlapKalmanFilter(P, harmonic_bank_for(0.3, 1.8, 4, 0.05, 1.5), flap_noise=1e-4)
    kf.reset(np.array([0.1, 0.05, 100.0, 50.0, 80.0]))
    kernel = period_kernel(kf, 10, 0.05)
    rng = np.random.default_rng(0)
    u = 300.0 + 100.0 * np.arange(11) / 10
    U = np.vstack([u[:-1], u[1:]])
    Y = np.vstack([0.1 + 1e-3 * rng.standard_normal(10), 0.05 + 1e-3 * rng.standard_normal(10)])
    W = np.ones((2, 10))
    W[1, 3] = 0.0  # a velocity not measured
    S = np.tile([[1e-4], [1e-3]], (1, 10))
    Q = np.tile(kf.noise_diagonal[:, None], (1, 10))
    out = kernel(kf.x, triangle(kf.P), U, np.where(W > 0, Y, 0.0), W, S, Q)
    for i in range(10):
        kf.predict(U[0, i], U[1, i], 0.05)
        kf.update(np.where(W[:, i] > 0, Y[:, i], np.nan), S[:, i])
    x = np.asarray(out[0])[:, -1]
    cov = from_triangle(np.asarray(out[1])[:, -1], kf.n)
    np.testing.assert_allclose(x, kf.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-12 * np.abs(kf.P).max())
    assert float(np.asarray(out[2])[0, -1]) == pytest.approx(kf.excitation / TORQUE_SCALE)


def test_the_design_bank_follows_the_sea_spectrum():
    config = EstimatorConfig(resonators=12)
    model = design_model(config, P)
    variances = np.diag(model.P0)[::2]
    omegas = np.sqrt(-np.diag(model.F[1::2, ::2]))
    mids = np.sqrt(omegas[1:] * omegas[:-1])
    widths = np.diff(np.concatenate([[omegas[0] ** 2 / mids[0]], mids,
                                     [omegas[-1] ** 2 / mids[-1]]]))
    sea = BretschneiderSea(params=P, seed=1)
    grid = np.linspace(0.1, 3.0, 3000)
    peak = grid[np.argmax(sea.torque_spectrum(grid))]
    # the densest resonator is the one nearest the peak of the torque spectrum, and the
    # bank carries the share prior_scale of the sea's variance
    assert np.argmax(variances / widths) == np.argmin(np.abs(np.log(omegas / peak)))
    assert math.sqrt(variances.sum() / config.prior_scale) * TORQUE_SCALE == \
        pytest.approx(sea.rms_Nm, rel=0.05)


def _run(duration_s: float, sensors: SensorConfig, config: EstimatorConfig | None = None,
         seed: int = 1, drop=None, corrupt=None):
    """A flap on a generated sea under a varying input, its sensors and the estimator."""
    config = config or EstimatorConfig()
    sea = BretschneiderSea(params=P, seed=seed)
    model = SensorModel(sensors, STEP)
    m = model.per_step
    plant = PlantSimulator(P, STEP, sea.excitation, substeps=10, samples=m)
    est = StateEstimator(P, config, sensors, STEP, compile_kernel=False)
    first = model.initial(0.0, plant.xi[0], plant.xi[1], 0.0)
    est.start(0.0, first[0] if first else None)
    errors, truth, estimates = [], [], []
    fractions = np.arange(1, m + 1) / m
    for k in range(int(round(duration_s / STEP))):
        u0 = plant.u
        plant.advance(400.0 + 300.0 * math.sin(0.21 * k))
        t = k * STEP + STEP * fractions
        samples = model.samples(k, t, plant.samples[0], plant.samples[1],
                                u0 + (plant.u - u0) * fractions)
        if drop is not None:
            samples = [s for j, s in enumerate(samples) if not drop(k, j)]
        if corrupt is not None:
            samples = corrupt(k, samples)
        e = est.period(k, samples, plant.u)
        estimates.append(e)
        if e.t >= 60.0:
            history = est.history[:, -m:]
            errors.append(history[1] - sea.excitation(history[0]))
            truth.append(sea.excitation(history[0]))
    nrmse = float(np.sqrt(np.mean(np.concatenate(errors) ** 2))
                  / np.sqrt(np.mean(np.concatenate(truth) ** 2)))
    return nrmse, est, plant, estimates


def test_the_excitation_and_the_radiation_states_are_recovered_from_angle_and_velocity():
    nrmse, est, plant, estimates = _run(150.0, SensorConfig())
    assert nrmse < 0.08  # 0.047 on the published record over 120 s; this sea differs
    z_error = np.abs(estimates[-1].x[2:] - plant.x[2:]) / np.abs(plant.x[2:]).max()
    assert z_error.max() < 0.02
    assert estimates[-1].valid and est.counters["restarts"] == 0
    assert est.counters["samples"] == 300 * 10
    # the filter says how uncertain it is: the error is within a few standard deviations
    final = estimates[-1]
    assert abs(final.x[0] - plant.x[0]) < 5 * final.x_std[0] + 1e-9


def test_angle_only_is_worse_but_works():
    with_velocity, *_ = _run(120.0, SensorConfig())
    angle_only, *_ = _run(120.0, SensorConfig(velocity_noise_deg_s=None))
    assert with_velocity < angle_only < 0.3


def test_lost_and_not_a_number_samples_are_skipped_and_counted():
    def corrupt(k, samples):
        if k % 7 == 3:  # the angle of one sample is NaN: only its velocity is used
            s = samples[2]
            samples[2] = s._replace(theta=math.nan)
        return samples

    nrmse, est, _, estimates = _run(120.0, SensorConfig(), drop=lambda k, j: (k * 10 + j) % 3 == 0,
                                    corrupt=corrupt)
    assert est.counters["missing"] == sum(1 for k in range(240) for j in range(10)
                                          if (k * 10 + j) % 3 == 0)
    assert nrmse < 0.15 and estimates[-1].valid


def test_a_diverging_filter_is_restarted_and_its_estimate_is_not_valid_while_it_settles():
    def corrupt(k, samples):
        if 100 <= k < 104:  # a sensor fault: the angle jumps by 10 degrees
            return [s._replace(theta=s.theta + 0.17) for s in samples]
        return samples

    config = EstimatorConfig(divergence_window_s=2.0, settle_s=3.0)
    _, est, _, estimates = _run(80.0, SensorConfig(), config, corrupt=corrupt)
    assert est.counters["restarts"] >= 1
    assert "diverged" in est.last_restart and "NIS" in est.last_restart
    invalid = [e.t for e in estimates if not e.valid]
    # not valid while it settles after the start, and again only after the fault
    assert max(t for t in invalid if t < 50.0) < config.settle_s
    assert min(t for t in invalid if t > config.settle_s) > 50.0
    assert estimates[-1].valid
