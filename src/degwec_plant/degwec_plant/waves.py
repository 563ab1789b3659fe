"""Wave excitation torque for the DEG-WEC flap: synthesised sea, recorded sea, and forecasts.

The paper (section "Generation of the wave excitation profiles") models the excitation torque as
a superposition of ``n_f`` harmonics whose wave amplitudes follow a Bretschneider spectrum and
whose phases drift slowly so that the signal never becomes periodic::

    S_B(w) = A_B w^-5 exp(-B_B w^-4)                      [m^2 s / rad]
    w_i    = w_0 + i dw,  i = 0 .. n_f - 1                 [rad/s]
    A_i    = sqrt(2 S_B(w_i) dw_A)                         [m]
    d(t)   = scale * sum_i Gamma_F(w_i) A_i sin(w_i t + phi_i(t))   [N m]

Every quantity here is a pure function of its inputs: a :class:`BretschneiderSea` built from the
same configuration, parameters and seed gives the same torques in every process (bit-identical
with the same numpy build), at any time array, so that the plant and the forecaster can evaluate
the same sea independently.

Public API
----------
BretschneiderConfig
    Frozen, validated spectral and phase-drift settings (paper defaults).
BretschneiderSea
    Seeded synthetic sea: ``excitation(t)``, spectra, harmonic tables.
WaveRecord
    Recorded excitation torque (e.g. a CSV column), linearly interpolated.
ExcitationSource
    Protocol shared by both: ``excitation(t)`` and ``t_end`` [s].
Forecaster
    Perfect or noisy forecast of an excitation source over a horizon.
forecast_window_ok, check_forecast_window
    Whether (or assert that) a source covers a forecast window.
bretschneider_spectrum, excitation_coefficient
    The spectrum S_B(w) and the interpolated coefficient Gamma_F(w).
WaveError, RecordFormatError, OutOfRecordError
    Errors; messages name the offending value and what was expected.
MAX_RECORD_FILE_BYTES
    Default size limit of a wave-record file [bytes].

Choices that the paper leaves open (all configurable)
-----------------------------------------------------
The defaults reproduce the data generator behind the published wave records (the public
example's ``FBMStochasticWave``; see the project README), which the paper summarises as "50
harmonics with a base frequency of 0.1 Hz, A_B = 0.0032, B_B = 0.1054":

* The base frequency is the dominant-period parameter ``1 / T_wave`` = 0.1 Hz of that
  generator: its A_B = 262.9 H^2 / T^4 and B_B = 1054 / T^4 with H = 0.35 m, T = 10 s give the
  paper's values, and its 50 harmonics are spaced evenly from ``w_0 = 0.05`` rad/s to
  ``3 * 2 pi / T`` = 1.885 rad/s (``dw`` = 0.03745 rad/s, the 0.006 Hz line spacing visible
  in the records' spectra).
* ``A_i = sqrt(2 S_B(w_i) dw_A)`` with the amplitude increment ``dw_A`` =
  ``amplitude_delta_omega_rad_s`` = pi / 20 rad/s of that generator (not the line spacing);
  set it to 0 to use ``dw_A = dw``, the textbook discretisation (a sea with about half the
  torque).  With the defaults the torque's standard deviation is 1.56e6 N m, as in the
  records (1.57e6 N m).
* Gamma_F(w): ``gamma_model = "linear_fit"`` (default, as that generator) uses the least-squares
  straight line through the parameter table, also beyond its end at 1 rad/s;
  ``"table"`` interpolates linearly in the table and holds the end values outside it.
* The dominant frequency w_f is the w_i with the largest A_i (0.54 rad/s for the defaults).
* The phase drift is ``phi_i(t) = phi_i0 + sum_j a sin(nu_ij t + psi_ij)`` with ``J`` slow terms
  per harmonic: ``phi_i0`` and ``psi_ij`` uniform in [0, 2 pi), the periods ``2 pi / nu_ij``
  uniform in ``[phase_drift_period_min_s, phase_drift_period_max_s]``, and a common amplitude
  ``a = phase_drift_rad`` (the published generator uses fractional Brownian motion instead; a
  deterministic drift keeps every process able to evaluate the same sea at any time).
  Phase modulation moves no power between harmonics on average, so the variance of d stays
  ``sum_i (scale Gamma_F(w_i) A_i)^2 / 2``; it only broadens each spectral line (RMS
  instantaneous frequency deviation ``a sqrt(J/2) nu_rms``, about 0.016 rad/s with the
  defaults, less than half the line spacing).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from degwec_plant.params import ModelParams, default_params

__all__ = [
    "GAMMA_MODELS",
    "MAX_RECORD_FILE_BYTES",
    "BretschneiderConfig",
    "BretschneiderSea",
    "ExcitationSource",
    "Forecaster",
    "OutOfRecordError",
    "RecordFormatError",
    "WaveError",
    "WaveRecord",
    "bretschneider_spectrum",
    "check_forecast_window",
    "excitation_coefficient",
    "forecast_window_ok",
]

#: Largest wave-record file that :meth:`WaveRecord.from_csv` reads by default [bytes].
MAX_RECORD_FILE_BYTES = 200_000_000

# Number of (time sample x harmonic x drift term) products evaluated at once; bounds memory.
_EVAL_BLOCK_ELEMENTS = 1 << 20

# Relative slack when checking evaluation times against a record's ends, so that horizon
# times computed as t0 + k * step do not fail on the last bit of rounding.
_RECORD_TIME_SLACK = 1e-9


class WaveError(ValueError):
    """Invalid wave configuration, record or request; the message says what was expected."""


class RecordFormatError(WaveError):
    """A wave-record file (or array) that cannot be used; the message names line and column."""


class OutOfRecordError(WaveError):
    """Evaluation or forecast outside the time range covered by a wave record."""


# --------------------------------------------------------------------------------------------
# Spectrum and excitation coefficient
# --------------------------------------------------------------------------------------------

def bretschneider_spectrum(omega_rad_s: Any, A_B: float, B_B: float) -> np.ndarray:
    """Bretschneider wave-elevation spectrum ``S_B(w) = A_B w^-5 exp(-B_B w^-4)``.

    Parameters
    ----------
    omega_rad_s : array_like
        Angular frequencies w [rad/s].  Values ``<= 0`` give 0 (the limit for w -> 0+).
    A_B : float
        Spectral scale A_B [m^2 rad^4 / s^4].
    B_B : float
        Spectral shape B_B [rad^4 / s^4].

    Returns
    -------
    numpy.ndarray
        One-sided spectral density S_B(w) [m^2 s / rad], same shape as ``omega_rad_s``.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    out = np.zeros_like(w)
    pos = w > 0
    wp = w[pos]
    out[pos] = A_B * wp ** -5 * np.exp(-B_B * wp ** -4)
    return out


GAMMA_MODELS = ("linear_fit", "table")


def excitation_coefficient(params: ModelParams, omega_rad_s: Any,
                           model: str = "table") -> np.ndarray:
    """Excitation coefficient Gamma_F(w) from the table of ``params``.

    ``model="table"``: linear interpolation in ``params.gamma_omega`` / ``params.gamma_values``;
    outside the table the first or last value is held constant (no extrapolation).
    ``model="linear_fit"``: the least-squares straight line through the table, everywhere
    (what the published wave generator uses; the table is nearly linear).

    Parameters
    ----------
    params : ModelParams
        Model parameters holding the table.
    omega_rad_s : array_like
        Angular frequencies w [rad/s].
    model : {"table", "linear_fit"}

    Returns
    -------
    numpy.ndarray
        Gamma_F(w) [N m / m], same shape as ``omega_rad_s``.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    if model == "linear_fit":
        slope, intercept = np.polyfit(params.gamma_omega, params.gamma_values, 1)
        return slope * w + intercept
    if model != "table":
        raise WaveError(f"gamma model = {model!r}: expected one of {list(GAMMA_MODELS)}")
    return np.interp(w, params.gamma_omega, params.gamma_values)


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------

def _check_real(name: str, value: Any, *, low: float, strict: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise WaveError(f"{name} = {value!r}: expected a real number")
    relation = ">" if strict else ">="
    if not math.isfinite(value) or (value <= low if strict else value < low):
        raise WaveError(f"{name} = {value!r}: expected a finite number {relation} {low:g}")


def _check_int(name: str, value: Any, *, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise WaveError(f"{name} = {value!r}: expected an integer >= {low}")
    if value < low:
        raise WaveError(f"{name} = {value!r}: expected an integer >= {low}")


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
        _check_int("n_frequencies", self.n_frequencies, low=1)
        _check_real("omega_0_rad_s", self.omega_0_rad_s, low=0.0, strict=True)
        _check_real("delta_omega_rad_s", self.delta_omega_rad_s, low=0.0, strict=True)
        _check_real("amplitude_delta_omega_rad_s", self.amplitude_delta_omega_rad_s, low=0.0,
                    strict=False)
        if self.gamma_model not in GAMMA_MODELS:
            raise WaveError(f"gamma_model = {self.gamma_model!r}: expected one of "
                            f"{list(GAMMA_MODELS)}")
        _check_real("A_B", self.A_B, low=0.0, strict=True)
        _check_real("B_B", self.B_B, low=0.0, strict=True)
        _check_real("scale", self.scale, low=0.0, strict=False)
        _check_real("phase_drift_rad", self.phase_drift_rad, low=0.0, strict=False)
        _check_int("phase_drift_terms", self.phase_drift_terms, low=1)
        _check_real("phase_drift_period_min_s", self.phase_drift_period_min_s, low=0.0,
                    strict=True)
        _check_real("phase_drift_period_max_s", self.phase_drift_period_max_s, low=0.0,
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


# --------------------------------------------------------------------------------------------
# Sources
# --------------------------------------------------------------------------------------------

@runtime_checkable
class ExcitationSource(Protocol):
    """Anything that yields the excitation torque d(t) up to a final time."""

    @property
    def t_end(self) -> float:
        """Last time at which ``excitation`` may be evaluated [s] (``math.inf`` if none)."""
        ...

    def excitation(self, t: Any) -> np.ndarray:
        """Excitation torque d(t) [N m] at times ``t`` [s], same shape as ``t``.

        A pure function of each time: the value at a time must not depend on the other
        times of the call (a :class:`Forecaster` caches values by time).
        """
        ...


def _times(t: Any) -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = float(arr[~np.isfinite(arr)].ravel()[0])
        raise WaveError(f"time {bad!r} s: expected finite times")
    return arr


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float, copy=True)
    arr.setflags(write=False)
    return arr


class BretschneiderSea:
    """Seeded synthetic sea: the excitation torque of the paper's Bretschneider model.

    The random draws (in this order: initial phases ``phi_i0``, drift phases ``psi_ij``, drift
    periods) come from ``numpy.random.default_rng(seed)``; the torque is then a deterministic
    function of time.

    Parameters
    ----------
    config : BretschneiderConfig, optional
        Spectrum and drift settings (default: paper defaults).
    params : ModelParams, optional
        Model parameters holding the Gamma_F table (default: the packaged parameters).
    seed : int, optional
        Non-negative seed; equal seeds give equal seas, different seeds different ones.
    """

    t_start: float = -math.inf
    """No start time: the sea can be evaluated at any time [s]."""
    t_end: float = math.inf
    """No end time [s]."""

    def __init__(self, config: BretschneiderConfig | None = None,
                 params: ModelParams | None = None, seed: int = 0) -> None:
        if config is None:
            config = BretschneiderConfig()
        if not isinstance(config, BretschneiderConfig):
            raise WaveError(f"config = {config!r}: expected a BretschneiderConfig")
        _check_int("seed", seed, low=0)
        self._config = config
        self._params = default_params() if params is None else params
        self._seed = int(seed)

        cfg = config
        omegas = cfg.omegas_rad_s
        amplitudes = np.sqrt(2.0 * bretschneider_spectrum(omegas, cfg.A_B, cfg.B_B)
                             * cfg.amplitude_increment_rad_s)
        gammas = excitation_coefficient(self._params, omegas, cfg.gamma_model)
        rng = np.random.default_rng(self._seed)
        n, j = cfg.n_frequencies, cfg.phase_drift_terms
        phi0 = rng.uniform(0.0, 2.0 * math.pi, size=n)
        psi = rng.uniform(0.0, 2.0 * math.pi, size=(n, j))
        periods = rng.uniform(cfg.phase_drift_period_min_s, cfg.phase_drift_period_max_s,
                              size=(n, j))

        self._omegas = _readonly(omegas)
        self._amplitudes = _readonly(amplitudes)
        self._gammas = _readonly(gammas)
        self._torque_amplitudes = _readonly(cfg.scale * gammas * amplitudes)
        self._phi0 = _readonly(phi0)
        self._drift_phase = _readonly(psi)
        self._drift_rate = _readonly(2.0 * math.pi / periods)

    # ---- harmonic tables -----------------------------------------------------------------
    @property
    def config(self) -> BretschneiderConfig:
        """The configuration this sea was built from."""
        return self._config

    @property
    def params(self) -> ModelParams:
        """The model parameters providing Gamma_F."""
        return self._params

    @property
    def seed(self) -> int:
        """The seed of the random phases."""
        return self._seed

    @property
    def omegas(self) -> np.ndarray:
        """Harmonic frequencies w_i (n_f,) [rad/s], read-only."""
        return self._omegas

    @property
    def amplitudes(self) -> np.ndarray:
        """Wave amplitudes ``A_i = sqrt(2 S_B(w_i) dw_A)`` (n_f,) [m], read-only."""
        return self._amplitudes

    @property
    def excitation_coefficients(self) -> np.ndarray:
        """Gamma_F(w_i) (n_f,) [N m / m], read-only."""
        return self._gammas

    @property
    def torque_amplitudes(self) -> np.ndarray:
        """Torque amplitudes ``scale Gamma_F(w_i) A_i`` (n_f,) [N m], read-only."""
        return self._torque_amplitudes

    @property
    def initial_phases(self) -> np.ndarray:
        """Constant part phi_i0 of the phases (n_f,) [rad], read-only."""
        return self._phi0

    @property
    def drift_phases(self) -> np.ndarray:
        """Phases psi_ij of the phase-drift terms (n_f, J) [rad], read-only."""
        return self._drift_phase

    @property
    def drift_periods_s(self) -> np.ndarray:
        """Periods ``2 pi / nu_ij`` of the phase-drift terms (n_f, J) [s]."""
        return 2.0 * math.pi / self._drift_rate

    @property
    def dominant_frequency_rad_s(self) -> float:
        """Dominant frequency w_f: the w_i with the largest A_i [rad/s]."""
        return float(self._omegas[int(np.argmax(self._amplitudes))])

    @property
    def dominant_frequency_hz(self) -> float:
        """Dominant frequency w_f / (2 pi) [Hz]."""
        return self.dominant_frequency_rad_s / (2.0 * math.pi)

    @property
    def variance_Nm2(self) -> float:
        """Long-run variance of d: ``sum_i (scale Gamma_F(w_i) A_i)^2 / 2`` [N^2 m^2]."""
        return float(0.5 * np.sum(self._torque_amplitudes ** 2))

    @property
    def rms_Nm(self) -> float:
        """Long-run RMS (= standard deviation, d has zero mean) of d [N m]."""
        return math.sqrt(self.variance_Nm2)

    # ---- spectra --------------------------------------------------------------------------
    def spectrum(self, omega_rad_s: Any) -> np.ndarray:
        """Wave-elevation spectrum S_B(w) [m^2 s / rad] at angular frequencies w [rad/s]."""
        return bretschneider_spectrum(omega_rad_s, self._config.A_B, self._config.B_B)

    def torque_spectrum(self, omega_rad_s: Any) -> np.ndarray:
        """One-sided PSD of d, ``scale^2 Gamma_F(w)^2 S_B(w) dw_A / dw`` [N^2 m^2 s / rad].

        Integrated over a band of w it gives the torque variance that the harmonics inside the
        band carry (to the accuracy of the midpoint rule with step dw).  The factor
        ``dw_A / dw`` is 1 for the textbook discretisation.
        """
        cfg = self._config
        gamma = excitation_coefficient(self._params, omega_rad_s, cfg.gamma_model)
        ratio = cfg.amplitude_increment_rad_s / cfg.delta_omega_rad_s
        return cfg.scale ** 2 * gamma ** 2 * self.spectrum(omega_rad_s) * ratio

    # ---- time domain ----------------------------------------------------------------------
    def phases(self, t: Any) -> np.ndarray:
        """Phases ``phi_i(t)`` [rad] at times ``t`` [s]; shape ``np.shape(t) + (n_f,)``."""
        arr = _times(t)
        flat = arr.reshape(-1)
        out = np.empty((flat.size, self._omegas.size))
        for lo, hi in self._blocks(flat.size):
            out[lo:hi] = self._phases_flat(flat[lo:hi])
        return out.reshape(arr.shape + (self._omegas.size,))

    def excitation(self, t: Any) -> np.ndarray:
        """Excitation torque d(t) [N m] at times ``t`` [s] (any shape, vectorised).

        Parameters
        ----------
        t : array_like
            Times [s]; any finite value is allowed (the sea has no start or end).

        Returns
        -------
        numpy.ndarray
            d(t) [N m], same shape as ``t`` (0-d for a scalar).
        """
        arr = _times(t)
        flat = arr.reshape(-1)
        out = np.empty(flat.size)
        for lo, hi in self._blocks(flat.size):
            tb = flat[lo:hi]
            arg = tb[:, None] * self._omegas[None, :] + self._phases_flat(tb)
            # A row-wise sum, not a matrix-vector product: BLAS rounds a row differently
            # depending on how many rows it gets, and d(t) must not depend on which other
            # times it is evaluated with (the forecast cache relies on it).
            out[lo:hi] = (np.sin(arg) * self._torque_amplitudes).sum(axis=1)
        return out.reshape(arr.shape)

    def _phases_flat(self, tb: np.ndarray) -> np.ndarray:
        drift = np.sin(tb[:, None, None] * self._drift_rate[None] + self._drift_phase[None])
        return self._phi0[None, :] + self._config.phase_drift_rad * drift.sum(axis=-1)

    def _blocks(self, n: int):
        per_sample = self._omegas.size * (1 + self._config.phase_drift_terms)
        block = max(1, _EVAL_BLOCK_ELEMENTS // per_sample)
        for lo in range(0, n, block):
            yield lo, min(n, lo + block)

    def __repr__(self) -> str:
        return f"BretschneiderSea(config={self._config!r}, seed={self._seed})"


def _not_text(path: Path) -> str:
    """Message for a wave record that is not UTF-8 text: where the first bad byte is."""
    data = path.read_bytes()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        where = f"byte 0x{data[exc.start]:02x} at offset {exc.start}, line {line}"
    else:  # pragma: no cover - only called after a decoding error
        where = "undecodable bytes"
    return (f"wave record {str(path)!r} is not UTF-8 text ({where}): expected a CSV text "
            "file of a time column and torque columns, not a binary file")


class WaveRecord:
    """A recorded excitation torque, linearly interpolated between its samples.

    Parameters
    ----------
    time_s : array_like
        Strictly increasing sample times [s], at least 2, finite.
    torque_Nm : array_like
        Excitation torque at those times [N m], finite.
    column : str, optional
        Name of the record (e.g. the CSV column it came from).
    columns : sequence of str, optional
        Names of all torque columns of the source file (default: ``[column]``).
    origin : str, optional
        Where the record came from, used in error messages.
    """

    def __init__(self, time_s: Any, torque_Nm: Any, column: str = "torque_Nm",
                 columns: Any = None, origin: str = "wave record") -> None:
        t = np.asarray(time_s, dtype=float)
        d = np.asarray(torque_Nm, dtype=float)
        if t.ndim != 1 or d.shape != t.shape:
            raise RecordFormatError(
                f"{origin}: time has shape {t.shape} and torque has shape {d.shape}: expected "
                "two 1-D arrays of the same length")
        _validate_samples(t, d, origin=origin, column=column, lines=None)
        self._t = _readonly(t)
        self._d = _readonly(d)
        self._column = str(column)
        self._columns = tuple(str(c) for c in (columns if columns is not None else [column]))
        self._origin = origin

    @classmethod
    def from_csv(cls, path: str | Path, column: str | int | None = None, *,
                 max_bytes: int = MAX_RECORD_FILE_BYTES) -> WaveRecord:
        """Load one torque column of a CSV wave-record file.

        Format: comma-separated; the first column is time [s], every further column a torque
        [N m]; an optional header line of column names (e.g. ``time_s,seed_1_Nm,...``); blank
        lines and lines starting with ``#`` are skipped.  Values are parsed with ``float`` only.

        Parameters
        ----------
        path : str or pathlib.Path
            The CSV file.
        column : str or int, optional
            Torque column by header name (``"seed_4_Nm"``) or by 0-based file-column index
            (``4`` is the fifth column; 0 is the time column and is refused).  Default: the
            first torque column.  Without a header the names are ``column_1``, ``column_2``...
        max_bytes : int, optional
            Refuse files larger than this [bytes].

        Raises
        ------
        RecordFormatError
            Missing, unreadable or oversized file, not UTF-8 text (a binary file, another
            encoding), malformed or non-finite value (with line number and column), unsorted
            or duplicate times, fewer than 2 rows, unknown column.
        """
        path = Path(path)
        origin = str(path)
        if not path.is_file():
            raise RecordFormatError(f"wave record {origin!r} does not exist or is not a file")
        size = path.stat().st_size
        if size > max_bytes:
            raise RecordFormatError(
                f"wave record {origin!r} is {size} bytes: expected at most {max_bytes} bytes "
                "(pass max_bytes= to read larger files)")
        try:
            with path.open("r", newline="", encoding="utf-8-sig") as stream:
                reader = csv.reader(stream)
                try:
                    return cls._parse(reader, column, origin)
                except csv.Error as exc:
                    raise RecordFormatError(
                        f"{origin}, line {reader.line_num}: not readable as CSV ({exc}): "
                        "expected comma-separated numbers, a time column and torque "
                        "columns") from None
        except UnicodeDecodeError:
            raise RecordFormatError(_not_text(path)) from None
        except OSError as exc:
            raise RecordFormatError(f"wave record {origin!r} cannot be read: "
                                    f"{exc.strerror or exc}") from None

    @classmethod
    def _parse(cls, reader: Any, column: str | int | None, origin: str) -> WaveRecord:
        header: list[str] | None = None
        col_index: int | None = None
        col_name = ""
        times: list[float] = []
        values: list[float] = []
        lines: list[int] = []
        n_fields = 0
        for row in reader:
            line = reader.line_num
            if not row or all(not field.strip() for field in row):
                continue
            if row[0].lstrip().startswith("#"):
                continue
            if header is None:
                if _is_numeric_row(row):
                    header = ["time"] + [f"column_{k}" for k in range(1, len(row))]
                    numeric_first = True
                else:
                    header = [field.strip() for field in row]
                    numeric_first = False
                n_fields = len(header)
                if n_fields < 2:
                    raise RecordFormatError(
                        f"{origin}, line {line}: found {n_fields} column: expected a time "
                        "column and at least one torque column")
                _check_header(header, origin, line)
                col_index, col_name = _select_column(header, column, origin)
                if not numeric_first:
                    continue
            if len(row) != n_fields:
                raise RecordFormatError(
                    f"{origin}, line {line}: found {len(row)} fields: expected {n_fields} "
                    f"(one per header column {header})")
            times.append(_parse_value(row[0], origin, line, header[0]))
            values.append(_parse_value(row[col_index], origin, line, col_name))
            lines.append(line)
        if header is None:
            raise RecordFormatError(f"{origin}: no data: expected a header and >= 2 rows")
        t = np.array(times)
        d = np.array(values)
        _validate_samples(t, d, origin=origin, column=col_name, lines=lines,
                          time_name=header[0])
        return cls(t, d, column=col_name, columns=header[1:], origin=origin)

    # ---- properties ----------------------------------------------------------------------
    @property
    def t_start(self) -> float:
        """First sample time [s]."""
        return float(self._t[0])

    @property
    def t_end(self) -> float:
        """Last sample time [s]."""
        return float(self._t[-1])

    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s], read-only."""
        return self._t

    @property
    def torque_Nm(self) -> np.ndarray:
        """Recorded torque at the sample times [N m], read-only."""
        return self._d

    @property
    def column(self) -> str:
        """Name of the loaded torque column."""
        return self._column

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of all torque columns of the source (the time column excluded)."""
        return self._columns

    @property
    def rms_Nm(self) -> float:
        """RMS of the recorded samples [N m]."""
        return float(np.sqrt(np.mean(self._d ** 2)))

    # ---- evaluation ----------------------------------------------------------------------
    def covers(self, t_first: float, t_last: float) -> bool:
        """Whether ``[t_first, t_last]`` [s] lies within the recorded time range."""
        slack = _RECORD_TIME_SLACK * max(1.0, abs(self.t_start), abs(self.t_end))
        return bool(t_first >= self.t_start - slack and t_last <= self.t_end + slack)

    def excitation(self, t: Any) -> np.ndarray:
        """Linearly interpolated torque d(t) [N m] at times ``t`` [s], same shape as ``t``.

        Raises
        ------
        OutOfRecordError
            If any time lies outside ``[t_start, t_end]`` (up to rounding slack).
        """
        arr = _times(t)
        if arr.size:
            lo, hi = float(arr.min()), float(arr.max())
            if not self.covers(lo, hi):
                bad = lo if lo < self.t_start else hi
                raise OutOfRecordError(
                    f"{self._origin} ({self._column}): requested time {bad!r} s lies outside "
                    f"the recorded range [{self.t_start!r}, {self.t_end!r}] s")
        return np.interp(arr, self._t, self._d)

    def __repr__(self) -> str:
        return (f"WaveRecord({self._origin!r}, column={self._column!r}, "
                f"t=[{self.t_start:g}, {self.t_end:g}] s, n={self._t.size})")


def _is_numeric_row(row: list[str]) -> bool:
    try:
        for field in row:
            float(field)
    except ValueError:
        return False
    return True


def _check_header(header: list[str], origin: str, line: int) -> None:
    seen: set[str] = set()
    for k, name in enumerate(header):
        if not name:
            raise RecordFormatError(f"{origin}, line {line}: column {k} has an empty name: "
                                    "expected a name for every column")
        if name in seen:
            raise RecordFormatError(f"{origin}, line {line}: column name {name!r} appears "
                                    "twice: expected unique names")
        seen.add(name)


def _select_column(header: list[str], column: str | int | None,
                   origin: str) -> tuple[int, str]:
    available = ", ".join(header[1:])
    if column is None:
        return 1, header[1]
    if isinstance(column, bool):
        raise RecordFormatError(f"column = {column!r}: expected a column name or index")
    if isinstance(column, numbers.Integral):
        index = int(column)
        if index == 0:
            raise RecordFormatError(
                f"{origin}: column 0 ({header[0]!r}) is the time column: expected a torque "
                f"column index 1..{len(header) - 1} or a name ({available})")
        if not 1 <= index < len(header):
            raise RecordFormatError(
                f"{origin}: column index {index} does not exist: expected 1..{len(header) - 1} "
                f"(available torque columns: {available})")
        return index, header[index]
    if isinstance(column, str):
        if column == header[0]:
            raise RecordFormatError(
                f"{origin}: column {column!r} is the time column: expected one of the torque "
                f"columns ({available})")
        if column not in header:
            raise RecordFormatError(
                f"{origin}: column {column!r} not found; available torque columns: {available}")
        return header.index(column), column
    raise RecordFormatError(f"column = {column!r}: expected a column name (str) or index (int)")


def _parse_value(text: str, origin: str, line: int, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise RecordFormatError(
            f"{origin}, line {line}, column {name!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise RecordFormatError(
            f"{origin}, line {line}, column {name!r}: value {text.strip()!r} is not finite: "
            "expected a finite number")
    return value


#: A sample interval longer than this many median intervals is a gap in a record (refused).
MAX_GAP_FACTOR = 2.0


def _validate_samples(t: np.ndarray, d: np.ndarray, *, origin: str, column: str,
                      lines: list[int] | None, time_name: str = "time") -> None:
    def where(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"sample {k}"

    if t.size < 2:
        raise RecordFormatError(
            f"{origin}: {t.size} data row(s): expected at least 2 to interpolate")
    for name, arr in ((time_name, t), (column, d)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            k = int(bad[0])
            raise RecordFormatError(
                f"{origin}, {where(k)}, column {name!r}: value {float(arr[k])!r} is not finite: "
                "expected a finite number")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        kind = "duplicate time" if steps[k - 1] == 0 else "time goes backwards"
        raise RecordFormatError(
            f"{origin}, {where(k)}: {kind}: {time_name} = {float(t[k])!r} s after "
            f"{float(t[k - 1])!r} s on "
            f"{where(k - 1)}: expected strictly increasing times")
    median = float(np.median(steps))
    limit = MAX_GAP_FACTOR * median
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        k = int(gaps[0]) + 1
        raise RecordFormatError(
            f"{origin}, {where(k)}: gap in the record: {time_name} jumps from "
            f"{float(t[k - 1])!r} s ({where(k - 1)}) to {float(t[k])!r} s, "
            f"{float(steps[k - 1]):.6g} s where the median step is {median:.6g} s: expected "
            f"no step longer than {MAX_GAP_FACTOR:g} x the median (a gap would be bridged by "
            "a straight line that no sea produces)")


# --------------------------------------------------------------------------------------------
# Forecast
# --------------------------------------------------------------------------------------------

def _horizon_times(t0: float, step_s: float, n_intervals: int) -> np.ndarray:
    if isinstance(t0, bool) or not isinstance(t0, numbers.Real) or not math.isfinite(t0):
        raise WaveError(f"t0 = {t0!r}: expected a finite time [s]")
    _check_real("step_s", step_s, low=0.0, strict=True)
    _check_int("n_intervals", n_intervals, low=1)
    return float(t0) + float(step_s) * np.arange(int(n_intervals) + 1)


def forecast_window_ok(source: ExcitationSource, t0: float, step_s: float,
                       n_intervals: int) -> bool:
    """Whether ``source`` covers the forecast window ``[t0, t0 + n_intervals * step_s]``.

    Parameters
    ----------
    source : ExcitationSource
        The excitation source; ``t_start`` is taken as ``-inf`` when absent.
    t0 : float
        Forecast start (the present) [s].
    step_s : float
        Forecast step [s], > 0.
    n_intervals : int
        Number of intervals N >= 1 (N + 1 samples).
    """
    times = _horizon_times(t0, step_s, n_intervals)
    covers = getattr(source, "covers", None)
    if callable(covers):
        return bool(covers(times[0], times[-1]))
    t_start = float(getattr(source, "t_start", -math.inf))
    return bool(times[0] >= t_start and times[-1] <= float(source.t_end))


def check_forecast_window(source: ExcitationSource, t0: float, step_s: float,
                          n_intervals: int) -> None:
    """Raise :class:`OutOfRecordError` unless :func:`forecast_window_ok` holds.

    The message names the window, the source's time range and, for a record too short for
    the horizon, the latest start time that still fits.
    """
    if forecast_window_ok(source, t0, step_s, n_intervals):
        return
    t_start = float(getattr(source, "t_start", -math.inf))
    t_end = float(source.t_end)
    times = _horizon_times(t0, step_s, n_intervals)
    window_end = float(times[-1])
    horizon = window_end - float(t0)
    slack = _RECORD_TIME_SLACK * max(1.0, abs(t_start), abs(t_end))
    message = (f"forecast window [{float(t0):.9g}, {window_end:.9g}] s ({n_intervals} x "
               f"{float(step_s):.9g} s) is not covered by the source's time range "
               f"[{t_start:.9g}, {t_end:.9g}] s")
    if t_end - t_start < horizon - slack:
        message += (f": the record lasts {t_end - t_start:.9g} s, shorter than the "
                    f"{horizon:.9g} s horizon")
    elif window_end > t_end:
        message += (f": the latest start with this horizon is "
                    f"{max(t_start, t_end - horizon):.9g} s")
    raise OutOfRecordError(message)


class Forecaster:
    """Forecast of the excitation torque over a horizon, perfect or with a noise model.

    Noise model (``relative_error > 0``): the forecast error is a discrete random walk in lead
    time, ``e_0 = 0`` and ``e_k = sigma sqrt(1/N) sum_{j=1..k} xi_j`` with independent standard
    normal ``xi_j``, so its standard deviation is ``sigma sqrt(k / N)``: zero at k = 0 (the
    present is measured), growing with lead time, and ``sigma = relative_error * RMS(d)`` at
    the end of the horizon (k = N).  The ``xi_j`` come from a generator seeded with
    ``(seed, round(t0 * 1e6))``, so a forecast is a deterministic function of
    ``(seed, t0, step_s, n_intervals)``: two processes make identical forecasts.  Forecasts at
    different ``t0`` have independent errors.

    Parameters
    ----------
    source : ExcitationSource
        The true excitation (a :class:`BretschneiderSea` or a :class:`WaveRecord`).
    relative_error : float, optional
        Error standard deviation at the end of the horizon relative to RMS(d) [-], >= 0.
    seed : int, optional
        Non-negative seed of the forecast error.
    rms_Nm : float, optional
        RMS(d) [N m]; default: ``source.rms_Nm`` (required only when relative_error > 0).

    Notes
    -----
    Successive forecasts of a receding horizon share all but one of their sample times, so
    the true values of the last two forecast windows are kept and reused where a sample
    time is the same float.  A forecast then evaluates the source at one new time instead
    of N + 1: for the Bretschneider sea and N = 120 about 0.08 ms instead of 0.7 ms per
    step.  The values are those of the source itself (its ``excitation`` is a pure function
    of each time), so a forecast equals an uncached one exactly.
    """

    def __init__(self, source: ExcitationSource, relative_error: float = 0.0, seed: int = 0,
                 rms_Nm: float | None = None) -> None:
        if not callable(getattr(source, "excitation", None)) or not hasattr(source, "t_end"):
            raise WaveError(f"source = {source!r}: expected an ExcitationSource (excitation(t) "
                            "and t_end)")
        _check_real("relative_error", relative_error, low=0.0, strict=False)
        _check_int("seed", seed, low=0)
        if rms_Nm is None:
            rms_Nm = getattr(source, "rms_Nm", None)
            if rms_Nm is None and relative_error > 0:
                raise WaveError(f"source {source!r} has no rms_Nm: pass rms_Nm= for a noisy "
                                "forecast")
        if rms_Nm is not None:
            _check_real("rms_Nm", rms_Nm, low=0.0, strict=False)
        self._source = source
        self._relative_error = float(relative_error)
        self._seed = int(seed)
        self._rms = float(rms_Nm) if rms_Nm is not None else 0.0
        self._windows: list[tuple[np.ndarray, np.ndarray]] = []

    @property
    def source(self) -> ExcitationSource:
        """The forecast excitation source."""
        return self._source

    @property
    def relative_error(self) -> float:
        """Error standard deviation at the horizon end relative to RMS(d) [-]."""
        return self._relative_error

    @property
    def seed(self) -> int:
        """Seed of the forecast error."""
        return self._seed

    @property
    def error_std_end_Nm(self) -> float:
        """Error standard deviation at the end of the horizon, sigma [N m]."""
        return self._relative_error * self._rms

    def error_std(self, n_intervals: int) -> np.ndarray:
        """Standard deviation of the forecast error at k = 0..N, ``sigma sqrt(k/N)`` [N m]."""
        _check_int("n_intervals", n_intervals, low=1)
        k = np.arange(int(n_intervals) + 1)
        return self.error_std_end_Nm * np.sqrt(k / int(n_intervals))

    def forecast(self, t0: float, step_s: float, n_intervals: int) -> np.ndarray:
        """Forecast ``d(t0 + k step_s)``, k = 0..N [N m].

        Parameters
        ----------
        t0 : float
            The present [s].
        step_s : float
            Forecast step [s], > 0.
        n_intervals : int
            Number of intervals N >= 1.

        Returns
        -------
        numpy.ndarray
            (N + 1,) forecast torque [N m]; entry 0 is the true present value.

        Raises
        ------
        OutOfRecordError
            If the source does not cover the window.
        """
        check_forecast_window(self._source, t0, step_s, n_intervals)
        times = _horizon_times(t0, step_s, n_intervals)
        values = self._true_values(times)
        if self._relative_error == 0.0 or self._rms == 0.0:
            return values
        t0_key = round(float(t0) * 1e6) % (1 << 64)
        rng = np.random.default_rng(np.random.SeedSequence([self._seed, t0_key]))
        n = int(n_intervals)
        walk = np.concatenate([[0.0], np.cumsum(rng.standard_normal(n))])
        return values + self.error_std_end_Nm / math.sqrt(n) * walk

    def true_excitation(self, t: float) -> float:
        """The true d(t) [N m] (no forecast error), from the cache when ``t`` was a sample
        time of a recent forecast (e.g. the present of the last one)."""
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
            raise WaveError(f"t = {t!r}: expected a finite time [s]")
        return float(self._true_values(np.array([float(t)]), keep=False)[0])

    def _true_values(self, times: np.ndarray, keep: bool = True) -> np.ndarray:
        """d at ``times`` (increasing), reusing the values of the last two windows."""
        values = np.empty(times.size)
        todo = np.ones(times.size, dtype=bool)
        for known_t, known_d in self._windows:
            at = np.minimum(np.searchsorted(known_t, times), known_t.size - 1)
            hit = todo & (known_t[at] == times)
            values[hit] = known_d[at[hit]]
            todo &= ~hit
        if todo.any():
            values[todo] = np.asarray(self._source.excitation(times[todo]),
                                      dtype=float).reshape(-1)
        if keep:
            self._windows = [(times, values.copy()), *self._windows[:1]]
        return values

    def __repr__(self) -> str:
        return (f"Forecaster({self._source!r}, relative_error={self._relative_error!r}, "
                f"seed={self._seed})")
