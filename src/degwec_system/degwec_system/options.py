"""The options of a run, defined once: name, type, default and help of every scenario option
and of every option of how the system runs.

The command line (``degwec simulate``, ``degwec run``, the experiment verbs) turns these rows
into ``argparse`` options (``--wave-record``), the launch plan into launch arguments of the
same names (``wave_record:=``); both then build the :class:`~degwec_system.scenario.Scenario`
and the :class:`~degwec_system.node_params.RunOptions` with :func:`scenario_from_options` and
:func:`run_options_from`, from a mapping of option name to value.  The defaults are those of
the dataclasses they fill (``Scenario()``, ``WaveSpec()``, ``RunOptions()``), so a default is
written in one place.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Mapping

from degwec_estimator.estimator import ESTIMATORS, MODELS
from degwec_plant.sensors import VELOCITY_OFF
from degwec_plant.wave_spec import FORECASTS, ScenarioError, WaveSpec
from degwec_system.node_params import RunOptions
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.budget import SUPERVISORS, SupervisorConfig

__all__ = ["Option", "SCENARIO_OPTIONS", "FORECAST_OPTIONS", "ESTIMATION_OPTIONS",
           "RUN_OPTIONS", "option_defaults", "scenario_from_options", "forecast_fields",
           "run_options_from", "DEFAULT_ADAPTIVE_INDEX", "parse_velocity_noise",
           "parse_plant_params", "FIELD_OPTIONS", "SCENARIO_FIELD_OPTIONS",
           "WAVE_FIELD_OPTIONS", "FORECAST_FIELDS", "RUN_FIELD_OPTIONS", "in_option_words",
           "run_options_in_words"]

#: The initial weight index of ``adaptive`` when no index is given (the paper's start, the
#: supervisor's default).
DEFAULT_ADAPTIVE_INDEX = SupervisorConfig().initial_index

_SCENARIO = Scenario()
_WAVE = WaveSpec()
_AR = WaveSpec(forecast="ar")
_RUN = RunOptions()


@dataclasses.dataclass(frozen=True)
class Option:
    """One option: ``--name-with-dashes`` on the command line, ``name:=`` in a launch."""

    name: str
    kind: str
    """``float``, ``int``, ``bool``, ``str``, ``choice``, ``float_or_empty`` (a number, or
    empty/absent for None), ``float_or_off`` (a number, or ``off`` for None) or ``pairs``
    (``NAME=FACTOR`` items: repeated on the command line, comma-separated in a launch)."""
    default: Any
    help: str
    """What it is; the command line appends its default where the text says
    ``%(default)s``."""
    group: str = ""
    """Heading of the option in ``--help``."""
    metavar: str | None = None
    choices: tuple[str, ...] = ()

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


def _o(name, kind, default, text, group, metavar=None, choices=()) -> Option:
    return Option(name, kind, default, text, group, metavar, tuple(choices))


#: The forecast model and its options (``model`` first; the experiment verbs that compare
#: models take the rest only).
FORECAST_OPTIONS = (
    _o("forecast", "choice", "", "forecast model: perfect (the sea's own future), noisy "
       "(perfect plus a random walk, --forecast-error), ar (causal: an AR model of the past "
       "only); default: noisy with --forecast-error > 0, else perfect", "forecast",
       choices=FORECASTS),
    _o("forecast_error", "float", _WAVE.forecast_error, "noisy: relative forecast error at "
       "the horizon end (default %(default)s)", "forecast", "REL"),
    _o("forecast_seed", "int", _WAVE.forecast_seed, "noisy: seed of the forecast error",
       "forecast"),
    _o("ar_order", "int", _AR.ar_order, "ar: number of AR coefficients (default %(default)s)",
       "forecast", "P"),
    _o("ar_window", "float", _AR.ar_window_s, "ar: fit window of past data [s] (default "
       "%(default)s)", "forecast", "S"),
    _o("ar_fit_interval", "float", _AR.ar_fit_interval_s, "ar: sampling interval of the AR "
       "model [s] (default %(default)s)", "forecast", "S"),
    _o("ar_refit_interval", "float", _AR.ar_refit_interval_s, "ar: refit the model at every "
       "multiple of this time [s] (default %(default)s)", "forecast", "S"),
    _o("ar_ridge", "float", _AR.ar_ridge, "ar: ridge term of the fit, relative (default "
       "%(default)s)", "forecast", "REL"),
)

#: Running from measurements: the estimator, the sensors, and a plant that differs from the
#: controller's model.
ESTIMATION_OPTIONS = (
    _o("estimator", "choice", _SCENARIO.estimator, "none: the MPC starts from the plant's full "
       "state (the paper's case); kf: from a Kalman filter that sees only the sensors (the "
       "AR forecast then fits on its excitation estimate; default %(default)s)",
       "estimation", choices=ESTIMATORS),
    _o("estimator_model", "choice", _SCENARIO.estimator_model, "excitation model of the "
       "filter: ho (bank of resonators) or rw (random walk; default %(default)s)",
       "estimation", choices=MODELS),
    _o("sensor_rate", "float", _SCENARIO.sensor_rate_hz, "sampling rate of the sensors [Hz] "
       "(default %(default)s)", "estimation", "HZ"),
    _o("angle_noise", "float", _SCENARIO.angle_noise_deg, "noise of the angle sensor [deg] "
       "(default %(default)s)", "estimation", "DEG"),
    _o("velocity_noise", "float_or_off", _SCENARIO.velocity_noise_deg_s, "noise of the "
       f"velocity sensor [deg/s], or {VELOCITY_OFF} for none (default %(default)s)",
       "estimation", "DEG_PER_S"),
    _o("plant_param", "pairs", _SCENARIO.plant_params, "NAME=FACTOR: the plant's parameter "
       "NAME is FACTOR times the controller's (model mismatch; repeatable; NAME one of "
       "inertia, stiffness, damping, capacitance_C0, leakage_R0)", "estimation",
       "NAME=FACTOR"),
)

#: Every option of one closed-loop scenario (``degwec simulate`` and ``degwec run``, the
#: launch file's scenario arguments).
SCENARIO_OPTIONS = (
    _o("wave_record", "str", _WAVE.record, "CSV of recorded excitation (time column + torque "
       "columns); default: the Bretschneider generator", "wave", "FILE"),
    _o("wave_column", "str", _WAVE.column, "column of --wave-record, e.g. seed_4_Nm", "wave",
       "NAME"),
    _o("seed", "int", _WAVE.seed, "seed of the generated sea (default %(default)s)", "wave"),
    _o("wave_scale", "float", _WAVE.scale, "factor on the generated torque (default "
       "%(default)s)", "wave"),
    _o("sea_schedule", "str", _WAVE.sea_schedule, "YAML or CSV of sea states (t_s, Hs_m, "
       "Tp_s) the generated sea follows; default: the stationary sea", "wave", "FILE"),
    *FORECAST_OPTIONS,
    _o("horizon", "float", _SCENARIO.horizon_s, "prediction horizon [s] (default "
       "%(default)s)", "MPC and plant", "S"),
    _o("step", "float", _SCENARIO.step_s, "MPC step = sampling period [s] (default "
       "%(default)s)", "MPC and plant", "S"),
    _o("duration", "float", _SCENARIO.duration_s, "simulated time [s] (default %(default)s)",
       "MPC and plant", "S"),
    _o("plant", "choice", _SCENARIO.plant, "plant integrator (default %(default)s; nominal = "
       "the MPC's model)", "MPC and plant", choices=("fine", "nominal")),
    _o("substeps", "int", _SCENARIO.substeps, "RK4 sub-steps per period of the fine plant "
       "(default %(default)s)", "MPC and plant"),
    _o("t0", "float", _SCENARIO.t0, "start time on the wave's time axis [s] (default "
       "%(default)s)", "MPC and plant", "S"),
    _o("w2", "float", _SCENARIO.w2, "fixed damage weight, w1 = 1 - w2 (default %(default)s)",
       "weights and supervisor"),
    _o("index", "int", _SCENARIO.index, "weight index 1..n_w: fixed, or initial with "
       "--adaptive", "weights and supervisor", "I"),
    _o("adaptive", "bool", _SCENARIO.adaptive, "adapt the weight index (paper's heuristic); "
       f"default index {DEFAULT_ADAPTIVE_INDEX}", "weights and supervisor"),
    _o("supervisor", "choice", _SCENARIO.supervisor, "rule of --adaptive: heuristic (the "
       "paper's) or budget (spends the remaining budget over the remaining time; default "
       "%(default)s)", "weights and supervisor", choices=SUPERVISORS),
    _o("damage_target", "float", _SCENARIO.damage_target, "damage budget J_d (default "
       "%(default)s)", "weights and supervisor", "J_D"),
    _o("target_time", "float", _SCENARIO.target_time_s, "time t_bd at which J_d may be "
       "reached [s] (default %(default)s)", "weights and supervisor", "T_BD"),
    _o("eval_every", "float", _SCENARIO.eval_every_s, "evaluation interval of the supervisor "
       "[s], a multiple of --step with --adaptive (default %(default)s)",
       "weights and supervisor", "S"),
    _o("n_weights", "int", _SCENARIO.n_weights, "number of weight pairs (default "
       "%(default)s)", "weights and supervisor"),
    *ESTIMATION_OPTIONS,
)

#: How the node system runs (``degwec run``; the launch file takes those that make sense in
#: a launch).  ``realtime`` None: lockstep simulated time.
RUN_OPTIONS = (
    _o("realtime", "float_or_empty", None, "run in real time scaled by FACTOR > 0 (e.g. 1 or "
       "10); default: lockstep simulated time, as fast as the solver", "ROS system",
       "FACTOR"),
    _o("topic_prefix", "str", None, f"namespace of all topics (default {_RUN.topic_prefix}; "
       "with --namespace NS: NS)", "ROS system"),
    _o("plan_timeout", "float", _RUN.plan_timeout_s, "lockstep: wall time the plant waits for "
       "a plan before applying u = 0 (default %(default)s)", "ROS system", "S"),
    _o("solve_time_limit", "float_or_empty", _RUN.solve_time_limit_s, "the MPC's wall-time "
       "limit per solve, 0 = none (default: none in lockstep, 2 s in real time)",
       "ROS system", "S"),
    _o("respawn_delay", "float", _RUN.respawn_delay_s, "a wave node, MPC or supervisor that "
       "dies before the scenario ends is started again after S seconds (default "
       "%(default)s); the plant's death ends the run", "supervision", "S"),
    _o("max_restarts", "int", _RUN.max_restarts, "restarts per node; one more death ends the "
       "run (default %(default)s)", "supervision", "N"),
)

_BY_NAME = {o.name: o for o in SCENARIO_OPTIONS + RUN_OPTIONS}


#: The option that sets each :class:`~degwec_plant.wave_spec.WaveSpec` field (field ->
#: option name); the forecast's are :data:`FORECAST_FIELDS`.
WAVE_FIELD_OPTIONS = {
    "record": "wave_record", "column": "wave_column", "seed": "seed", "scale": "wave_scale",
    "sea_schedule": "sea_schedule", "forecast": "forecast", "forecast_error": "forecast_error",
    "forecast_seed": "forecast_seed", "ar_order": "ar_order", "ar_window_s": "ar_window",
    "ar_fit_interval_s": "ar_fit_interval", "ar_refit_interval_s": "ar_refit_interval",
    "ar_ridge": "ar_ridge",
}
FORECAST_FIELDS = ("forecast", "forecast_error", "forecast_seed", "ar_order", "ar_window_s",
                   "ar_fit_interval_s", "ar_refit_interval_s", "ar_ridge")
#: The option that sets each other :class:`~degwec_system.scenario.Scenario` field (field
#: -> option name).
SCENARIO_FIELD_OPTIONS = {
    "duration_s": "duration", "horizon_s": "horizon", "step_s": "step", "t0": "t0",
    "plant": "plant", "substeps": "substeps", "w2": "w2", "index": "index",
    "adaptive": "adaptive", "damage_target": "damage_target",
    "target_time_s": "target_time", "eval_every_s": "eval_every", "n_weights": "n_weights",
    "supervisor": "supervisor", "estimator": "estimator",
    "estimator_model": "estimator_model", "sensor_rate_hz": "sensor_rate",
    "angle_noise_deg": "angle_noise", "velocity_noise_deg_s": "velocity_noise",
    "plant_params": "plant_param",
}
#: Both: the option of every field that an option sets, which :func:`scenario_from_options`
#: builds the scenario from and :func:`in_option_words` names in messages.
FIELD_OPTIONS = {**SCENARIO_FIELD_OPTIONS, **WAVE_FIELD_OPTIONS}


#: RunOptions field -> option name of ``degwec run`` (``check_run`` names the fields).
RUN_FIELD_OPTIONS = {
    "realtime_factor": "realtime", "solve_time_limit_s": "solve_time_limit",
    "plan_timeout_s": "plan_timeout", "respawn_delay_s": "respawn_delay",
    "max_restarts": "max_restarts", "pause_at_step": "pause_at_step",
    "foxglove_port": "foxglove", "topic_prefix": "topic_prefix", "domain_id": "domain_id",
}


def run_options_in_words(message: str, launch: bool = False) -> str:
    """A message of :func:`~degwec_system.node_params.check_run` (which names the fields of
    RunOptions and of the scenario) in the words of ``degwec run``'s options (``--respawn-delay
    -1.0``), or with ``launch`` of the launch arguments (``respawn_delay:=-1.0``)."""
    names = dict(RUN_FIELD_OPTIONS, foxglove_port="foxglove_port" if launch else "foxglove")
    flags = {field: "--" + name.replace("_", "-") for field, name in names.items()}
    return in_option_words(message, launch, flags)


def in_option_words(message: str, launch: bool = False,
                    options: Mapping[str, str] | None = None) -> str:
    """``message`` (of a :class:`~degwec_plant.wave_spec.ScenarioError`, which names the
    scenario's fields) in the words of the options a user typed: ``duration_s = 0.0``
    becomes ``--duration 0.0`` (with ``launch``: ``duration:=0.0``), a field named in the
    text (``step_s``) its option (``--step``; ``step``); a name without "_" (``seed``) only
    as ``seed = ``, unless ``options`` names it.

    ``options``: field -> option flag of a command whose options differ
    (``{"duration_s": "--window"}``; a text that is no flag says what the field is, for a
    command without its option).  A launch writes a flag ``--wave-column NAME`` as
    ``wave_column:=NAME``.
    """
    flags = {field: "--" + name.replace("_", "-") for field, name in FIELD_OPTIONS.items()}
    flags.update(options or {})

    def spelled(field: str, assigned: bool) -> str:
        flag = flags[field]
        if not launch or not flag.startswith("--"):  # not a flag: what the field is
            return flag + " " if assigned else flag
        name = flag.removeprefix("--").replace("-", "_")
        return name + ":=" if assigned else name

    fields = "|".join(sorted(map(re.escape, flags), key=len, reverse=True))
    # "field = value" for every field; a bare name only where it cannot be a plain word
    text = re.sub(rf"(?<![\w-])({fields}) = ", lambda m: spelled(m.group(1), True), message)
    bare = "|".join(re.escape(f) for f in sorted(flags, key=len, reverse=True)
                    if "_" in f or f in (options or {}))
    # (not inside a file name: "/data/duration_s.csv" stays)
    text = re.sub(rf"(?<![\w/.-])({bare})\b(?![/.-])", lambda m: spelled(m.group(1), False),
                  text)
    if launch:
        text = re.sub(r"--([a-z][a-z0-9-]*)(?: ([A-Z][A-Z_]*)\b)?",
                      lambda m: m.group(1).replace("-", "_")
                      + (f":={m.group(2)}" if m.group(2) else ""), text)
    return text


def option_defaults() -> dict[str, Any]:
    """Name -> default of every option of this module."""
    return {name: option.default for name, option in _BY_NAME.items()}


def _values(values: Mapping[str, Any]) -> dict[str, Any]:
    merged = option_defaults()
    merged.update(values)
    return merged


def forecast_fields(values: Mapping[str, Any]) -> dict[str, Any]:
    """The :class:`~degwec_plant.wave_spec.WaveSpec` forecast fields of the forecast options
    in ``values`` (missing ones take their defaults)."""
    v = _values(values)
    return {field: v[WAVE_FIELD_OPTIONS[field]] for field in FORECAST_FIELDS}


def parse_velocity_noise(text: str) -> float | None:
    """``off`` -> None (no velocity sensor), else the noise [deg/s]; ValueError naming the
    text otherwise."""
    if isinstance(text, (int, float)) or text is None:
        return text
    if text.strip().lower() == VELOCITY_OFF:
        return None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"velocity noise {text!r}: expected a number [deg/s] or "
                         f"{VELOCITY_OFF!r}") from None


def parse_plant_params(items) -> tuple[tuple[str, float], ...]:
    """``["capacitance_C0=1.1", ...]`` (or one comma-separated text) -> the pairs of
    :attr:`Scenario.plant_params`; ValueError naming the item otherwise."""
    if isinstance(items, str):
        items = [part for part in items.split(",") if part.strip()]
    pairs = []
    for item in items or ():
        if isinstance(item, tuple):
            pairs.append(item)
            continue
        name, sep, value = str(item).partition("=")
        try:
            factor = float(value)
        except ValueError:
            factor = math.nan
        if not sep or not name.strip() or not math.isfinite(factor):
            raise ValueError(f"plant parameter {item!r}: expected NAME=FACTOR, e.g. "
                             "capacitance_C0=1.1")
        pairs.append((name.strip(), factor))
    return tuple(pairs)


def scenario_from_options(values: Mapping[str, Any], launch: bool = False) -> Scenario:
    """The scenario of option values by name (missing ones take their defaults; other names
    are ignored); raises :class:`~degwec_plant.wave_spec.ScenarioError` naming the option
    (``--duration``; with ``launch`` the launch argument, ``duration:=``)."""
    try:
        return _scenario(_values(values))
    except ScenarioError as exc:
        raise ScenarioError(in_option_words(str(exc), launch)) from None


def _scenario(v: Mapping[str, Any]) -> Scenario:
    fields = {field: v[option] for field, option in SCENARIO_FIELD_OPTIONS.items()}
    if fields["adaptive"] and fields["index"] == 0:
        fields["index"] = DEFAULT_ADAPTIVE_INDEX
    fields["velocity_noise_deg_s"] = _scenario_value(parse_velocity_noise,
                                                     fields["velocity_noise_deg_s"])
    fields["plant_params"] = _scenario_value(parse_plant_params, fields["plant_params"])
    return Scenario(wave=WaveSpec(**{field: v[option]
                                     for field, option in WAVE_FIELD_OPTIONS.items()}),
                    **fields)


def _scenario_value(parse, value):
    try:
        return parse(value)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def run_options_from(values: Mapping[str, Any], **fields: Any) -> RunOptions:
    """The :class:`~degwec_system.node_params.RunOptions` of the run options in ``values``
    (missing ones take their defaults), with further ``RunOptions`` fields given by name
    (``bag``, ``namespace`` ...).  A bad ``realtime`` raises :class:`ValueError`."""
    v = _values(values)
    realtime = v["realtime"]
    if realtime is not None and not (math.isfinite(realtime) and realtime > 0):
        raise ValueError(f"--realtime {realtime!r}: expected a factor > 0 "
                         "(without --realtime the run is in lockstep)")
    namespace = fields.get("namespace", _RUN.namespace)
    return RunOptions(realtime_factor=realtime or 0.0,
                      topic_prefix=v["topic_prefix"] or namespace or _RUN.topic_prefix,
                      plan_timeout_s=v["plan_timeout"],
                      solve_time_limit_s=v["solve_time_limit"],
                      respawn_delay_s=v["respawn_delay"], max_restarts=v["max_restarts"],
                      **fields)
