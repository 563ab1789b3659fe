"""Settings of the synthetic Bretschneider sea: its harmonics, spectrum, scale and phase drift.

:class:`BretschneiderConfig` is the grid of harmonics and the spectrum of
:class:`degwec_plant.seas.BretschneiderSea` (the meaning of each field and the generator the
defaults reproduce are in :mod:`degwec_plant.seas`); :mod:`degwec_plant.sea_schedule` bounds a
schedule's peak periods by the same grid.  Both build on this module.

Public API: :data:`GAMMA_MODELS`, :class:`BretschneiderConfig`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from degwec_plant.excitation import WaveError, check_int, check_real

__all__ = ["GAMMA_MODELS", "BretschneiderConfig"]

#: Models of the excitation coefficient Gamma_F(w) (``gamma_model``).
GAMMA_MODELS = ("linear_fit", "table")


@dataclasses.dataclass(frozen=True)
class BretschneiderConfig:
    """Settings of the synthetic sea: spectrum, harmonics, amplitude scale and phase drift.

    Defaults are the paper's (50 harmonics from 0.1 Hz, A_B = 0.0032, B_B = 0.1054) plus the
    project's choices for what the paper leaves open (``delta_omega_rad_s`` and the drift).
    """

    n_frequencies: int = 50
    """n_f, number of harmonics."""
    omega_0_rad_s: float = 0.05
    """w_0, frequency of the first harmonic [rad/s] (published generator)."""
    delta_omega_rad_s: float = (3.0 * 2.0 * math.pi * 0.1 - 0.05) / 49.0
    """dw, spacing of the harmonics [rad/s]: 50 lines up to 3 x the 0.1 Hz base frequency."""
    amplitude_delta_omega_rad_s: float = math.pi / 20.0
    """dw_A in ``A_i = sqrt(2 S_B(w_i) dw_A)`` [rad/s]; 0 means dw_A = dw."""
    gamma_model: str = "linear_fit"
    """Gamma_F(w): ``"linear_fit"`` (line through the table) or ``"table"`` (interpolated)."""
    A_B: float = 0.0032
    """Bretschneider scale A_B [m^2 rad^4 / s^4]."""
    B_B: float = 0.1054
    """Bretschneider shape B_B [rad^4 / s^4]."""
    scale: float = 1.0
    """Factor applied to the torque (like the public example's excitation factor) [-]."""
    phase_drift_rad: float = 2.0
    """Amplitude a of each slow phase term [rad]; 0 gives fixed phases (a periodic sea)."""
    phase_drift_terms: int = 3
    """J, number of slow sinusoidal terms in each phase phi_i(t)."""
    phase_drift_period_min_s: float = 300.0
    """Shortest period of a phase-drift term [s]."""
    phase_drift_period_max_s: float = 3000.0
    """Longest period of a phase-drift term [s]."""

    def __post_init__(self) -> None:
        check_int("n_frequencies", self.n_frequencies, low=1)
        check_real("omega_0_rad_s", self.omega_0_rad_s, low=0.0, strict=True)
        check_real("delta_omega_rad_s", self.delta_omega_rad_s, low=0.0, strict=True)
        check_real("amplitude_delta_omega_rad_s", self.amplitude_delta_omega_rad_s, low=0.0,
                    strict=False)
        if self.gamma_model not in GAMMA_MODELS:
            raise WaveError(f"gamma_model = {self.gamma_model!r}: expected one of "
                            f"{list(GAMMA_MODELS)}")
        check_real("A_B", self.A_B, low=0.0, strict=True)
        check_real("B_B", self.B_B, low=0.0, strict=True)
        check_real("scale", self.scale, low=0.0, strict=False)
        check_real("phase_drift_rad", self.phase_drift_rad, low=0.0, strict=False)
        check_int("phase_drift_terms", self.phase_drift_terms, low=1)
        check_real("phase_drift_period_min_s", self.phase_drift_period_min_s, low=0.0,
                    strict=True)
        check_real("phase_drift_period_max_s", self.phase_drift_period_max_s, low=0.0,
                    strict=True)
        if self.phase_drift_period_max_s < self.phase_drift_period_min_s:
            raise WaveError(
                f"phase_drift_period_max_s = {self.phase_drift_period_max_s!r}: expected >= "
                f"phase_drift_period_min_s ({self.phase_drift_period_min_s!r})")

    @property
    def amplitude_increment_rad_s(self) -> float:
        """dw_A actually used in the amplitudes [rad/s]."""
        return self.amplitude_delta_omega_rad_s or self.delta_omega_rad_s

    @property
    def omegas_rad_s(self) -> np.ndarray:
        """Harmonic frequencies ``w_i = w_0 + i dw``, i = 0 .. n_f - 1 [rad/s]."""
        return self.omega_0_rad_s + self.delta_omega_rad_s * np.arange(self.n_frequencies)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> BretschneiderConfig:
        """Build a configuration from a mapping (e.g. parsed YAML); unknown keys are refused.

        Parameters
        ----------
        data : Mapping
            Field names as keys; missing fields keep their defaults.
        """
        if not isinstance(data, Mapping):
            raise WaveError(f"wave configuration = {data!r}: expected a mapping")
        names = [field.name for field in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise WaveError(f"unknown wave configuration key(s) {unknown}: expected {names}")
        return cls(**dict(data))
