"""What a device measures: the flap's angle (an encoder) and perhaps its velocity (a gyro),
sampled at a sensor rate, with noise, bias, quantisation and lost samples (pure numpy).

Samples are taken at ``t0 + i / rate_hz``; a sampling period of the MPC holds
``samples_per_step = step_s * rate_hz`` of them (an integer), the last one at the end of the
period.  The noise of the samples of period k is drawn from
``numpy.random.default_rng([seed, k])``, so a sample is a pure function of the true state,
the settings and its index: the offline loop and the plant node give the same samples
whatever order they are asked in.  Each sample carries the input u applied at its time, as
the DEG's own electrical measurement gives it.

Public API
----------
SensorConfig
    Rate, noise, bias, quantisation, dropout and seed; validated.
Measurement
    One stamped sample: time, angle, velocity (NaN: not measured), applied input.
SensorModel
    ``samples(k, t, theta, delta, u)``: the measurements of period k from the true values at
    its sample times; ``initial(t0, theta, delta, u)``: the one of t0;
    ``measure_start(plant)`` and ``measure_period(k, plant, u_start)``: the same from a
    :class:`~degwec_plant.plant_sim.PlantSimulator` that keeps its sample states (what the
    offline loop and the plant node both call, so that both give the same bits).
VELOCITY_OFF
    The text that switches the velocity sensor off on the command line and in parameters.

Units: angles [rad] inside, settings in degrees as a data sheet gives them; u [kV^2].
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

__all__ = ["SensorConfig", "Measurement", "SensorModel", "VELOCITY_OFF", "SensorError"]

#: Velocity noise setting meaning "no velocity sensor".
VELOCITY_OFF = "off"


class SensorError(ValueError):
    """An invalid sensor setting; the message names it, its value and what was expected."""


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """The flap's sensors.  Defaults: a good absolute encoder and a gyro at 20 Hz."""

    rate_hz: float = 20.0
    """Sampling rate of both sensors [Hz]."""
    angle_noise_deg: float = 0.01
    """Standard deviation of the white noise on the angle [deg]."""
    velocity_noise_deg_s: float | None = 0.05
    """Standard deviation of the white noise on the angular velocity [deg/s]; None: the
    velocity is not measured."""
    angle_bias_deg: float = 0.0
    """Constant offset of the angle reading [deg]."""
    velocity_bias_deg_s: float = 0.0
    """Constant offset of the velocity reading [deg/s]."""
    angle_quantum_deg: float = 0.0
    """Resolution of the angle reading [deg] (0: none)."""
    velocity_quantum_deg_s: float = 0.0
    """Resolution of the velocity reading [deg/s] (0: none)."""
    dropout: float = 0.0
    """Probability that a sample is lost [-], independently for each sample."""
    seed: int = 0
    """Seed of the noise and of the lost samples."""

    def __post_init__(self) -> None:
        if not (_finite(self.rate_hz) and self.rate_hz > 0):
            raise SensorError(f"sensor rate {self.rate_hz!r} Hz: expected a rate > 0")
        for name in ("angle_noise_deg", "angle_quantum_deg", "velocity_quantum_deg_s"):
            value = getattr(self, name)
            if not (_finite(value) and value >= 0):
                raise SensorError(f"{name} = {value!r}: expected a finite number >= 0")
        if self.velocity_noise_deg_s is not None and not (
                _finite(self.velocity_noise_deg_s) and self.velocity_noise_deg_s >= 0):
            raise SensorError(f"velocity noise {self.velocity_noise_deg_s!r} deg/s: expected "
                              f"a finite number >= 0, or {VELOCITY_OFF!r} (not measured)")
        for name in ("angle_bias_deg", "velocity_bias_deg_s"):
            if not _finite(getattr(self, name)):
                raise SensorError(f"{name} = {getattr(self, name)!r}: expected a finite "
                                  "number")
        if not (_finite(self.dropout) and 0.0 <= self.dropout < 1.0):
            raise SensorError(f"dropout = {self.dropout!r}: expected a probability in [0, 1)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SensorError(f"sensor seed = {self.seed!r}: expected an integer >= 0")

    @property
    def measures_velocity(self) -> bool:
        return self.velocity_noise_deg_s is not None

    @property
    def angle_sigma_rad(self) -> float:
        """Noise of the angle as the filter sees it: white noise plus the rounding of the
        quantiser (uniform, variance q²/12) [rad]."""
        return _sigma(self.angle_noise_deg, self.angle_quantum_deg)

    @property
    def velocity_sigma_rad_s(self) -> float | None:
        """The same for the velocity [rad/s]; None without a velocity sensor."""
        if self.velocity_noise_deg_s is None:
            return None
        return _sigma(self.velocity_noise_deg_s, self.velocity_quantum_deg_s)

    def samples_per_step(self, step_s: float) -> int:
        """Samples in one MPC period; :class:`SensorError` unless it is a whole number."""
        n = step_s * self.rate_hz
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise SensorError(f"sensor rate {self.rate_hz!r} Hz with an MPC step of "
                              f"{step_s!r} s: expected a whole number of samples per step "
                              f"(a multiple of {1.0 / step_s:g} Hz)")
        return int(round(n))

    def label(self) -> str:
        """Short description, e.g. ``20 Hz, angle 0.01°, velocity 0.05°/s``."""
        velocity = (f"velocity {self.velocity_noise_deg_s:g}°/s" if self.measures_velocity
                    else "no velocity")
        return f"{self.rate_hz:g} Hz, angle {self.angle_noise_deg:g}°, {velocity}"


class Measurement(NamedTuple):
    """One sample of the sensors."""

    t: float
    """Time of the sample [s]."""
    theta: float
    """Measured angle [rad]."""
    delta: float
    """Measured angular velocity [rad/s]; NaN when not measured."""
    u: float
    """Input applied at that time [kV^2]."""


class SensorModel:
    """Turns the true angle and velocity into measurements (see the module docstring)."""

    def __init__(self, config: SensorConfig, step_s: float) -> None:
        self.config = config
        self.step_s = float(step_s)
        self.per_step = config.samples_per_step(step_s)
        self.dropped = 0
        """Samples lost so far (``dropout``)."""

    def _measure(self, rng: np.random.Generator, t, theta, delta, u) -> list[Measurement]:
        c = self.config
        deg = math.pi / 180.0
        n = len(t)
        theta = np.asarray(theta, dtype=float) + c.angle_bias_deg * deg \
            + c.angle_noise_deg * deg * rng.standard_normal(n)
        theta = _quantise(theta, c.angle_quantum_deg * deg)
        if c.measures_velocity:
            delta = np.asarray(delta, dtype=float) + c.velocity_bias_deg_s * deg \
                + c.velocity_noise_deg_s * deg * rng.standard_normal(n)
            delta = _quantise(delta, c.velocity_quantum_deg_s * deg)
        else:
            delta = np.full(n, math.nan)
        kept = rng.random(n) >= c.dropout if c.dropout > 0 else np.ones(n, dtype=bool)
        self.dropped += int(n - kept.sum())
        return [Measurement(float(t[i]), float(theta[i]), float(delta[i]), float(u[i]))
                for i in range(n) if kept[i]]

    def initial(self, t0: float, theta: float, delta: float, u: float) -> list[Measurement]:
        """The measurement at the start ``t0`` (empty if it is lost)."""
        rng = np.random.default_rng([self.config.seed, 2 ** 32 - 1])
        return self._measure(rng, [t0], [theta], [delta], [u])

    def measure_start(self, plant) -> list[Measurement]:
        """The measurement at the start of ``plant`` (a
        :class:`~degwec_plant.plant_sim.PlantSimulator` before its first period)."""
        return self.initial(plant.t, float(plant.xi[0]), float(plant.xi[1]), plant.u)

    def measure_period(self, k: int, plant, u_start: float) -> list[Measurement]:
        """The measurements of period k of ``plant``, which has just integrated it with
        ``samples = per_step`` (its ``samples``: the states at the sample times)
        and the input ramping from ``u_start`` to ``plant.u`` (first-order hold).  The
        sample at the period's end carries ``plant.u`` itself."""
        fractions = np.arange(1, self.per_step + 1) / self.per_step
        t_start = plant.t - self.step_s
        times = t_start + self.step_s * fractions
        u = u_start + (plant.u - u_start) * fractions  # the first-order hold
        u[-1] = plant.u
        return self.samples(k, times, plant.samples[0], plant.samples[1], u)

    def samples(self, k: int, t, theta, delta, u) -> list[Measurement]:
        """The measurements of period k (from t_k to t_(k+1), the end included), from the
        true values at its ``samples_per_step`` sample times."""
        if len(t) != self.per_step:
            raise ValueError(f"{len(t)} sample times for period {k}: expected "
                             f"{self.per_step}")
        return self._measure(np.random.default_rng([self.config.seed, int(k)]), t, theta,
                             delta, u)


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def _sigma(noise_deg: float, quantum_deg: float) -> float:
    return math.sqrt(noise_deg ** 2 + quantum_deg ** 2 / 12.0) * math.pi / 180.0


def _quantise(values: np.ndarray, quantum: float) -> np.ndarray:
    if quantum <= 0:
        return values
    return np.round(values / quantum) * quantum
