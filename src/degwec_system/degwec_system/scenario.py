"""A closed-loop scenario: which sea, which horizon, which weights, how long.

The offline loop (``degwec simulate``), the node processes (``degwec run``) and the launch
file are driven by the same :class:`Scenario`, so all of them build the same sea, plant,
controller and supervisor from the same values.  The sea is a
:class:`~degwec_plant.wave_spec.WaveSpec` of the plant package; the rest of the fields are
the system's.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from degwec_estimator.estimator import (
    ESTIMATORS,
    MODELS,
    EstimatorConfig,
    EstimatorError,
)
from degwec_plant.excitation import OutOfRecordError
from degwec_plant.forecasters import forecast_window_ok
from degwec_plant.params import ModelParams
from degwec_plant.sensors import SensorConfig, SensorError
from degwec_plant.wave_spec import ScenarioError, WaveSpec
from degwec_ros.timegrid import DEFAULT_HORIZON_S, DEFAULT_STEP_S
from degwec_weight_ctrl.budget import SUPERVISORS, SupervisorConfig

__all__ = ["Scenario", "ScenarioError"]

#: Model parameters that ``plant_params`` may scale (the scalar ones of the flap and the DEG).
_SCALABLE = ("inertia", "stiffness", "damping", "capacitance_C0", "leakage_R0")

#: The supervisor's defaults (J_d, t_bd, N_p, n_w, the rule): the scenario's are the same.
_SUPERVISOR = SupervisorConfig()
_SENSORS = SensorConfig()
_ESTIMATOR = EstimatorConfig()


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One closed-loop run.  Defaults: the paper's MPC on a generated sea for 600 s."""

    wave: WaveSpec = dataclasses.field(default_factory=WaveSpec)
    duration_s: float = 600.0
    """Simulated time [s]."""
    horizon_s: float = DEFAULT_HORIZON_S
    """MPC prediction horizon [s]."""
    step_s: float = DEFAULT_STEP_S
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
    damage_target: float = _SUPERVISOR.damage_target
    """J_d of the supervisor [-]."""
    target_time_s: float = _SUPERVISOR.target_time_s
    """t_bd of the supervisor [s]."""
    eval_every_s: float = _SUPERVISOR.eval_interval_steps * _SUPERVISOR.step_s
    """Evaluation interval of the supervisor [s] (N_p = eval_every_s / step_s)."""
    n_weights: int = _SUPERVISOR.n_weights
    """Number of weight pairs of the supervisor."""
    supervisor: str = _SUPERVISOR.supervisor
    """Rule of the adaptive supervisor: ``heuristic`` (the paper's) or ``budget`` (spends the
    remaining budget over the remaining time); only used when ``adaptive``."""
    estimator: str = "none"
    """``none``: the MPC starts from the plant's full state and the forecasts read the true
    excitation (the paper's case); ``kf``: from the estimate of the Kalman filter of
    :mod:`degwec_estimator`, which sees only the sensors, and the AR forecast fits on the
    estimated excitation."""
    estimator_model: str = _ESTIMATOR.model
    """Excitation model of the filter: ``ho`` (bank of resonators) or ``rw`` (random walk)."""
    sensor_rate_hz: float = _SENSORS.rate_hz
    """Sampling rate of the sensors [Hz] (with an estimator)."""
    angle_noise_deg: float = _SENSORS.angle_noise_deg
    """Noise of the angle sensor [deg]."""
    velocity_noise_deg_s: float | None = _SENSORS.velocity_noise_deg_s
    """Noise of the velocity sensor [deg/s]; None: no velocity sensor."""
    plant_params: tuple[tuple[str, float], ...] = ()
    """Model parameters of the plant that differ from the controller's model, as
    ``(name, factor)`` pairs (``(("capacitance_C0", 1.1),)``: the plant's C0 is 10 % larger
    than the MPC and the estimator believe)."""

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
        if isinstance(self.n_weights, bool) or not isinstance(self.n_weights, int) \
                or self.n_weights < 2:
            raise ScenarioError(f"n_weights = {self.n_weights!r}: expected an integer >= 2 "
                                "(the weight pairs from the energy's to the damage's end)")
        if not (0 <= self.index <= self.n_weights):
            what = ("the start of the adaptive weights" if self.adaptive
                    else "or 0 for the fixed weights (1 - w2, w2)")
            raise ScenarioError(f"index = {self.index!r}: expected 1..{self.n_weights} ({what})")
        if self.adaptive and self.index == 0:
            raise ScenarioError("adaptive weights need an initial index: expected --index I")
        # The evaluation interval moves the index only with adaptive weights; fixed weights
        # report their predictions every round(eval_every_s / step_s) steps.
        multiples = [("horizon_s", self.horizon_s), ("duration_s", self.duration_s)]
        if self.adaptive:
            multiples.append(("eval_every_s", self.eval_every_s))
        for name, total in multiples:
            n = total / self.step_s
            if abs(n - round(n)) > 1e-9:
                raise ScenarioError(f"{name} = {total!r}: expected a multiple of step_s "
                                    f"({self.step_s!r})")
        if self.supervisor not in SUPERVISORS:
            raise ScenarioError(f"supervisor = {self.supervisor!r}: expected one of "
                                f"{', '.join(SUPERVISORS)}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ScenarioError(f"substeps = {self.substeps!r}: expected an integer >= 1")
        if self.estimator not in ESTIMATORS:
            raise ScenarioError(f"estimator = {self.estimator!r}: expected one of "
                                f"{', '.join(ESTIMATORS)}")
        if self.estimator_model not in MODELS:
            raise ScenarioError(f"estimator_model = {self.estimator_model!r}: expected one of "
                                f"{', '.join(MODELS)}")
        try:
            sensors = self.sensor_config
            _ = self.estimator_config
            per_step = sensors.samples_per_step(self.step_s) if self.estimator != "none" else 1
        except (SensorError, EstimatorError) as exc:
            raise ScenarioError(str(exc)) from None
        if self.estimator != "none":
            if self.plant != "fine":
                raise ScenarioError("estimator = 'kf' with plant = 'nominal': expected the fine "
                                    "plant (the sensors sample the state inside a period)")
            fit = self.wave.ar_fit_interval_s / self.step_s
            if self.wave.forecast == "ar" and abs(fit - round(fit)) > 1e-9:
                raise ScenarioError(
                    f"ar_fit_interval_s = {self.wave.ar_fit_interval_s!r} with estimator = "
                    f"'kf': expected a multiple of step_s ({self.step_s!r}), the instants at "
                    "which the estimator publishes the excitation it has estimated")
            if self.substeps % per_step:
                raise ScenarioError(
                    f"substeps = {self.substeps!r} with {per_step} sensor samples per step "
                    f"({sensors.rate_hz:g} Hz): expected a multiple of {per_step} (the plant "
                    "integrates at least at the sensor rate)")
        object.__setattr__(self, "plant_params", tuple(
            (str(name), float(factor)) for name, factor in self.plant_params))
        for name, factor in self.plant_params:
            if name not in _SCALABLE:
                raise ScenarioError(f"plant parameter {name!r}: expected one of "
                                    f"{', '.join(sorted(_SCALABLE))}")
            if not (math.isfinite(factor) and factor > 0):
                raise ScenarioError(f"plant parameter {name}={factor!r}: expected a factor > 0")

    @property
    def sensor_config(self) -> SensorConfig:
        """The sensors of the scenario (their noise seed is the sea's)."""
        return SensorConfig(rate_hz=self.sensor_rate_hz, angle_noise_deg=self.angle_noise_deg,
                            velocity_noise_deg_s=self.velocity_noise_deg_s,
                            seed=self.wave.seed)

    @property
    def estimator_config(self) -> EstimatorConfig:
        return EstimatorConfig(model=self.estimator_model)

    def plant_model(self, params: ModelParams) -> ModelParams:
        """The plant's parameters: the controller's ``params`` with :attr:`plant_params`
        applied."""
        if not self.plant_params:
            return params
        return params.replace(**{name: getattr(params, name) * factor
                                 for name, factor in self.plant_params})

    def check_covered(self, source, ahead_steps: int) -> None:
        """Raise :class:`~degwec_plant.excitation.OutOfRecordError` unless ``source`` covers
        the run: from ``t0`` over the duration and ``ahead_steps`` steps beyond (what the
        last forecast reads).  The message names t0, the duration and the horizon, what the
        run needs and what the record covers, and the longest duration that fits."""
        n = self.n_steps + int(ahead_steps)
        if forecast_window_ok(source, self.t0, self.step_s, n):
            return
        t_start = float(getattr(source, "t_start", float("-inf")))
        t_end = float(source.t_end)
        beyond = int(ahead_steps) * self.step_s
        what = f"the {self.duration_s:g} s duration" + (
            f" and {beyond:g} s beyond for the last {self.horizon_s:g} s forecast"
            if ahead_steps else "")
        message = (f"the wave record covers [{t_start:g}, {t_end:g}] s, shorter than the run "
                   f"needs: [{self.t0:g}, {self.t0 + n * self.step_s:g}] s from t0 = "
                   f"{self.t0:g} s, {what}")
        longest = math.floor((t_end - self.t0 - beyond) / self.step_s + 1e-9) * self.step_s
        if self.t0 < t_start:
            message += f": expected t0 >= {t_start:g} s"
        elif longest >= self.step_s:
            message += f": expected a duration of at most {longest:g} s"
        else:
            message += (f": expected a horizon shorter than the "
                        f"{t_end - self.t0:g} s of record after t0")
        raise OutOfRecordError(message)

    @property
    def n_steps(self) -> int:
        """Number of MPC steps (sampling periods) of the run."""
        return int(round(self.duration_s / self.step_s))

    @property
    def eval_interval_steps(self) -> int:
        """N_p of the supervisor (at least 1)."""
        return max(1, int(round(self.eval_every_s / self.step_s)))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (JSON/YAML friendly: lists, not tuples)."""
        out = dataclasses.asdict(self)
        out["plant_params"] = [list(pair) for pair in self.plant_params]
        return out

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
        if "plant_params" in data:
            data["plant_params"] = tuple(tuple(pair) for pair in data["plant_params"])
        return cls(wave=WaveSpec(**wave), **data)
