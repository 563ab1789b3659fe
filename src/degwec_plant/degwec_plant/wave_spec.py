"""The sea of a closed-loop scenario: where the excitation comes from and how it is forecast.

The wave and plant nodes, the offline loop and the system-level scenario
(:class:`degwec_system.scenario.Scenario`, which holds a :class:`WaveSpec`) all build the sea
and its forecaster here, so every way of running the system sees the same excitation.

Public API
----------
WaveSpec
    Where the excitation comes from (generator seed, optionally with a schedule of sea
    states, or a recorded CSV column) and how the
    forecast is made (perfect, noisy, or the causal AR forecast).
FORECASTS
    The forecast models: ``perfect``, ``noisy``, ``ar``.
ScenarioError
    An invalid setting of a scenario (raised here for the sea, by
    :mod:`degwec_system.scenario` for the rest).
make_wave_source(spec, params)
    The :class:`~degwec_plant.excitation.ExcitationSource` of a spec.
make_forecaster(spec, source, t_start_s=None)
    Its forecaster: :class:`~degwec_plant.forecasters.Forecaster` (perfect, noisy) or
    :class:`~degwec_plant.ar_forecast.ArForecaster` (ar).
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from degwec_plant.ar_forecast import ArConfig, ArForecaster, ArForecastError
from degwec_plant.forecasters import ExcitationForecaster, Forecaster
from degwec_plant.params import ModelParams
from degwec_plant.sea_schedule import SeaScheduleError, load_sea_schedule
from degwec_plant.seas import BretschneiderConfig, BretschneiderSea, ScheduledBretschneiderSea
from degwec_plant.wave_records import WaveRecord

__all__ = ["WaveSpec", "make_wave_source", "make_forecaster", "ScenarioError",
           "FORECASTS", "AR_FIELDS", "sea_height_at"]

#: The forecast models of :attr:`WaveSpec.forecast`.
FORECASTS = ("perfect", "noisy", "ar")

#: WaveSpec field of each :class:`~degwec_plant.ar_forecast.ArConfig` field.
AR_FIELDS = {"order": "ar_order", "window_s": "ar_window_s",
             "fit_interval_s": "ar_fit_interval_s", "refit_interval_s": "ar_refit_interval_s",
             "ridge": "ar_ridge"}
_AR_DEFAULTS = ArConfig()


class ScenarioError(ValueError):
    """An invalid scenario setting; the message names the field, value and expectation."""


@dataclasses.dataclass(frozen=True)
class WaveSpec:
    """Source of the wave excitation and of its forecast."""

    record: str = ""
    """CSV file with a time column and torque columns; empty: use the Bretschneider generator."""
    column: str = ""
    """Column of ``record`` (name, e.g. ``seed_4_Nm``, or 0-based index as text)."""
    seed: int = 1
    """Seed of the generated sea (ignored with a record)."""
    scale: float = 1.0
    """Factor on the generated torque [-]."""
    forecast_error: float = 0.0
    """Relative forecast error at the end of the horizon of the ``noisy`` forecast [-]."""
    forecast_seed: int = 0
    """Seed of the forecast error."""
    forecast: str = ""
    """Forecast model: ``perfect`` (the source's own future), ``noisy`` (perfect plus a
    seeded random walk of ``forecast_error``) or ``ar`` (causal: an AR model of the past,
    :mod:`degwec_plant.ar_forecast`).  Empty (the default) keeps the meaning of older
    scenarios: ``noisy`` when ``forecast_error > 0``, else ``perfect``; it is replaced by
    that name, so a spec's ``forecast`` is never empty.  ``perfect`` or ``ar`` with
    ``forecast_error > 0`` and ``noisy`` with ``forecast_error = 0`` are refused."""
    ar_order: int = _AR_DEFAULTS.order
    """``ar``: number of AR coefficients p [-]."""
    ar_window_s: float = _AR_DEFAULTS.window_s
    """``ar``: length of the fit window of past data [s]."""
    ar_fit_interval_s: float = _AR_DEFAULTS.fit_interval_s
    """``ar``: sampling interval of the AR grid [s]."""
    ar_refit_interval_s: float = _AR_DEFAULTS.refit_interval_s
    """``ar``: the model is refitted at every integer multiple of this time [s]."""
    ar_ridge: float = _AR_DEFAULTS.ridge
    """``ar``: ridge term relative to the mean diagonal of the normal equations [-], > 0."""
    sea_schedule: str = ""
    """YAML or CSV file of sea states (t_s, Hs_m, Tp_s) that the generated sea follows
    (:mod:`degwec_plant.sea_schedule`); empty: the stationary sea.  Not with a record."""

    def __post_init__(self) -> None:
        if self.record and not self.column:
            raise ScenarioError(f"wave record {self.record!r} given without a column: "
                                "expected --wave-column NAME")
        for name in ("seed", "forecast_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ScenarioError(f"{name} = {value!r}: expected an integer >= 0")
        if not (math.isfinite(self.forecast_error) and self.forecast_error >= 0):
            raise ScenarioError(
                f"forecast_error = {self.forecast_error!r}: expected a finite number >= 0")
        if not (math.isfinite(self.scale) and self.scale >= 0):
            raise ScenarioError(f"scale = {self.scale!r}: expected a finite number >= 0")
        self._check_forecast()
        if self.sea_schedule:
            if self.record:
                raise ScenarioError(f"sea schedule {self.sea_schedule!r} with wave record "
                                    f"{self.record!r}: expected a schedule only with the "
                                    "generated sea (no --wave-record)")
            try:
                load_sea_schedule(self.sea_schedule)
            except SeaScheduleError as exc:
                raise ScenarioError(str(exc)) from None

    def _check_forecast(self) -> None:
        forecast = self.forecast
        if forecast == "":
            forecast = "noisy" if self.forecast_error > 0 else "perfect"
            object.__setattr__(self, "forecast", forecast)
        if forecast not in FORECASTS:
            raise ScenarioError(f"forecast = {forecast!r}: expected one of "
                                f"{', '.join(FORECASTS)}")
        if forecast == "noisy" and self.forecast_error == 0:
            raise ScenarioError("forecast = 'noisy' with forecast_error = 0: expected a "
                                "relative error > 0 (--forecast-error REL)")
        if forecast != "noisy" and self.forecast_error > 0:
            raise ScenarioError(f"forecast_error = {self.forecast_error!r} with forecast = "
                                f"{forecast!r}: expected 0 (the error is that of the noisy "
                                "forecast)")
        if forecast != "ar":
            for name, field in AR_FIELDS.items():
                value = getattr(self, field)
                if value != getattr(_AR_DEFAULTS, name):
                    raise ScenarioError(f"{field} = {value!r} with forecast = {forecast!r}: "
                                        "expected the AR options only with forecast 'ar'")
        try:
            _ = self.ar_config
        except ArForecastError as exc:
            # ArConfig names its own fields: name the spec's instead.
            pattern = r"\b(" + "|".join(AR_FIELDS) + r")\b"
            raise ScenarioError(re.sub(pattern, lambda m: AR_FIELDS[m.group(1)],
                                       str(exc))) from None

    def perfect(self) -> WaveSpec:
        """The same sea with the perfect forecast (the ground truth's)."""
        return dataclasses.replace(self, forecast="perfect", forecast_error=0.0,
                                   **{field: getattr(_AR_DEFAULTS, name)
                                      for name, field in AR_FIELDS.items()})

    @property
    def ar_config(self) -> ArConfig:
        """The AR forecaster's settings (those of the ``ar_*`` fields)."""
        return ArConfig(**{name: getattr(self, field) for name, field in AR_FIELDS.items()})

    @property
    def label(self) -> str:
        """Short human-readable name of the sea."""
        if self.record:
            return f"{self.record}:{self.column}"
        if self.sea_schedule:
            return f"bretschneider seed {self.seed}, schedule {Path(self.sea_schedule).name}"
        return f"bretschneider seed {self.seed}"


def make_wave_source(spec: WaveSpec, params: ModelParams):
    """The excitation source a spec describes (record, generator or scheduled generator)."""
    if spec.record:
        column: str | int = int(spec.column) if spec.column.isdigit() else spec.column
        return WaveRecord.from_csv(spec.record, column)
    if spec.sea_schedule:
        return ScheduledBretschneiderSea(load_sea_schedule(spec.sea_schedule),
                                         BretschneiderConfig(scale=spec.scale), params,
                                         seed=spec.seed)
    return BretschneiderSea(BretschneiderConfig(scale=spec.scale), params, seed=spec.seed)


def sea_height_at(source, t_s: float) -> float:
    """Significant wave height [m] of the sea state of ``source`` at time ``t_s``; 0.0 (not
    known) for a source without sea state (a record).  This is what the plant reports to the
    supervisor in ``plant/costs`` and what the offline loop hands it."""
    sea_state = getattr(source, "sea_state", None)
    if sea_state is None:
        return 0.0
    return float(np.asarray(sea_state(t_s)[0], dtype=float).reshape(-1)[0])


def make_forecaster(spec: WaveSpec, source,
                    t_start_s: float | None = None) -> ExcitationForecaster | ArForecaster:
    """The forecaster of ``source`` that the spec names.

    ``t_start_s``: the first time the device has seen (a scenario's ``t0``), before which
    the causal ``ar`` forecast reads nothing (default: the source's start, 0 for a generated
    sea); the perfect and noisy forecasts ignore it.
    """
    if spec.forecast == "ar":
        return ArForecaster(source, spec.ar_config, t_start_s=t_start_s)
    return Forecaster(source, relative_error=spec.forecast_error, seed=spec.forecast_seed)
