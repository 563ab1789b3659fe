"""A closed-loop scenario: which sea, which horizon, which weights, how long.

The offline loop (``degwec simulate``) and the ROS runner (``degwec run``) are driven by the
same :class:`Scenario`, so both build the same sea, plant and controller from the same values.

Public API
----------
WaveSpec
    Where the excitation comes from (generator seed or a recorded CSV column) and how the
    forecast is made (perfect or noisy).
Scenario
    Everything a closed-loop run needs, validated; ``to_dict``/``from_dict`` for JSON/YAML.
make_wave_source(spec, params)
    The :class:`~degwec_plant.excitation.ExcitationSource` of a spec.
make_forecaster(spec, source)
    Its :class:`~degwec_plant.forecasters.Forecaster`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from degwec_plant.forecasters import ExcitationForecaster, Forecaster
from degwec_plant.params import ModelParams
from degwec_plant.seas import BretschneiderConfig, BretschneiderSea
from degwec_plant.wave_records import WaveRecord

__all__ = ["WaveSpec", "Scenario", "make_wave_source", "make_forecaster", "ScenarioError"]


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
    """Relative forecast error at the end of the horizon (0 = perfect forecast)."""
    forecast_seed: int = 0
    """Seed of the forecast error."""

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

    @property
    def label(self) -> str:
        """Short human-readable name of the sea."""
        return f"{self.record}:{self.column}" if self.record else f"bretschneider seed {self.seed}"


def make_wave_source(spec: WaveSpec, params: ModelParams):
    """The excitation source a spec describes (record or generator)."""
    if spec.record:
        column: str | int = int(spec.column) if spec.column.isdigit() else spec.column
        return WaveRecord.from_csv(spec.record, column)
    return BretschneiderSea(BretschneiderConfig(scale=spec.scale), params, seed=spec.seed)


def make_forecaster(spec: WaveSpec, source) -> ExcitationForecaster:
    """Perfect or noisy forecaster of ``source`` as the spec says."""
    return Forecaster(source, relative_error=spec.forecast_error, seed=spec.forecast_seed)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One closed-loop run.  Defaults: the paper's MPC on a generated sea for 600 s."""

    wave: WaveSpec = dataclasses.field(default_factory=WaveSpec)
    duration_s: float = 600.0
    """Simulated time [s]."""
    horizon_s: float = 60.0
    """MPC prediction horizon [s]."""
    step_s: float = 0.5
    """MPC step = sampling period [s]."""
    plant: str = "fine"
    """``fine`` (sub-stepped, true excitation) or ``nominal`` (the MPC's discrete model)."""
    substeps: int = 10
    """RK4 sub-steps per period of the fine plant."""
    t0: float = 0.0
    """Start time on the wave's time axis [s]."""
    w2: float = 0.4
    """Fixed damage weight (w1 = 1 - w2) when neither ``index`` nor ``adaptive`` is set."""
    index: int = 0
    """Weight index 1..n_w (0 = use ``w2``); initial index when adaptive."""
    adaptive: bool = False
    """Run the weight-index supervisor (the paper's heuristic)."""
    damage_target: float = 0.35
    """J_d of the supervisor [-]."""
    target_time_s: float = 3000.0
    """t_bd of the supervisor [s]."""
    eval_every_s: float = 25.0
    """Evaluation interval of the supervisor [s] (N_p = eval_every_s / step_s)."""
    n_weights: int = 15
    """Number of weight pairs of the supervisor."""

    def __post_init__(self) -> None:
        for name in ("duration_s", "horizon_s", "step_s", "target_time_s", "eval_every_s",
                     "damage_target"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ScenarioError(f"{name} = {value!r}: expected a finite number > 0")
        if self.plant not in ("fine", "nominal"):
            raise ScenarioError(f"plant = {self.plant!r}: expected 'fine' or 'nominal'")
        if not (0.0 <= self.w2 <= 1.0):
            raise ScenarioError(f"w2 = {self.w2!r}: expected a number in [0, 1]")
        if not (0 <= self.index <= self.n_weights):
            raise ScenarioError(
                f"index = {self.index!r}: expected 1..{self.n_weights} (or 0 to use --w2)")
        if self.adaptive and self.index == 0:
            raise ScenarioError("adaptive weights need an initial index: expected --index I")
        for name, total in (("horizon_s", self.horizon_s), ("duration_s", self.duration_s),
                            ("eval_every_s", self.eval_every_s)):
            n = total / self.step_s
            if abs(n - round(n)) > 1e-9:
                raise ScenarioError(f"{name} = {total!r}: expected a multiple of step_s "
                                    f"({self.step_s!r})")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ScenarioError(f"substeps = {self.substeps!r}: expected an integer >= 1")

    @property
    def n_steps(self) -> int:
        """Number of MPC steps (sampling periods) of the run."""
        return int(round(self.duration_s / self.step_s))

    @property
    def eval_interval_steps(self) -> int:
        """N_p of the supervisor."""
        return int(round(self.eval_every_s / self.step_s))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (JSON/YAML friendly)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Inverse of :meth:`to_dict`; unknown keys are refused by name."""
        data = dict(data)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ScenarioError(f"unknown scenario key(s) {unknown}: expected {sorted(names)}")
        wave = data.pop("wave", {}) or {}
        wave_names = {f.name for f in dataclasses.fields(WaveSpec)}
        unknown = sorted(set(wave) - wave_names)
        if unknown:
            raise ScenarioError(f"unknown wave key(s) {unknown}: expected {sorted(wave_names)}")
        return cls(wave=WaveSpec(**wave), **data)
