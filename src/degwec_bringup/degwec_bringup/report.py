"""Load a recorded run into numpy arrays and write a summary JSON and PNG plots.

Notebook API::

    from degwec_bringup.report import load_bag
    data = load_bag("runs/run1")
    costs = data["/degwec/plant/costs"]
    costs.t, costs.fields["position"][:, 2]      # time [s] and J2 [-]

:func:`load_bag` decodes every message with the ``ros2msg`` schema stored in the bag
(mcap-ros2-support's decoder: no rclpy deserializer, no installed message package needed) and
turns each topic into a :class:`TopicData` with per-type numeric fields (layouts in
:mod:`degwec_ros.topics`).
:func:`summarize` condenses a run into a JSON-able dict, :func:`describe_run` says what run it
was (sea, weights, J_d and t_bd, duration; from the bag's status topics, else from the
``summary.json`` of ``degwec run --out`` next to the bag), :func:`overview_figure` /
:func:`plot_run` draw the overview (flap angle, input u applied and planned, excitation, J1,
J2 with the damage target, weight index where it changes, MPC solve time) with whatever topics
are present and :func:`run_title` as title, and :func:`write_report` does all of it for
``degwec report BAG`` (into :func:`default_report_dir`, ``<bag>_report`` next to the bag).

Public API: :class:`TopicData`, :func:`load_bag`, :func:`summarize`, :func:`describe_run`,
:func:`run_title`, :func:`overview_figure`, :func:`plot_run`, :func:`default_report_dir`,
:func:`write_report`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from degwec_bringup.bag import BagReader
from degwec_ros import topics as interfaces

__all__ = ["TopicData", "load_bag", "summarize", "describe_run", "run_title",
           "overview_figure", "plot_run", "default_report_dir", "write_report",
           "DAMAGE_THRESHOLD_KV2"]

#: Input above which the DEG accumulates damage [kV^2] (22 kV squared).
DAMAGE_THRESHOLD_KV2 = 484.0
_NS = 1e-9


@dataclass
class TopicData:
    """One topic of a bag as arrays.

    Attributes
    ----------
    topic, type
        Topic name and ``pkg/msg/Type``.
    log_time
        Receive time on the recording clock [s], shape (n,).
    stamp
        Header stamp [s] (NaN where the type has no header), shape (n,).
    names
        Joint names / diagnostic keys of the first message.
    fields
        Per-type arrays, rows = messages, NaN-padded: JointState ``position``, ``velocity``,
        ``effort`` (n, joints); JointTrajectory ``first_positions``, ``first_effort``,
        ``second_positions`` (n, joints), ``n_points``, ``second_time_from_start``,
        ``last_time_from_start`` [s] (n,); WrenchStamped ``force``, ``torque`` (n, 3);
        DiagnosticArray ``level`` (n,) and one (n,) array per numeric key of the first
        status; ``data`` for std_msgs scalars; ``clock`` [s] for rosgraph_msgs/Clock.
    text
        Non-numeric diagnostic values per key (lists of strings).
    """

    topic: str
    type: str
    log_time: np.ndarray
    stamp: np.ndarray
    names: list[str] = field(default_factory=list)
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    text: dict[str, list[str]] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Best time axis [s]: the header stamp where every message has one, else log time."""
        if self.stamp.size and np.all(np.isfinite(self.stamp)) and np.any(self.stamp != 0):
            return self.stamp
        return self.log_time

    def __len__(self) -> int:
        return int(self.log_time.size)


def _matrix(rows: list[Iterable[float]]) -> np.ndarray:
    rows = [np.asarray(r, dtype=float).ravel() for r in rows]
    width = max((r.size for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def _stamp(msg: Any) -> float:
    header = getattr(msg, "header", None)
    if header is None:
        return math.nan
    return header.stamp.sec + header.stamp.nanosec * _NS


def _seconds(duration: Any) -> float:
    return duration.sec + duration.nanosec * _NS


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        if str(text).strip().lower() in ("true", "false"):
            return 1.0 if str(text).strip().lower() == "true" else 0.0
        return math.nan


def _extract(type_name: str, msgs: list[Any], data: TopicData) -> None:
    if not msgs:
        return
    if type_name == "sensor_msgs/msg/JointState":
        data.names = list(msgs[0].name)
        for key in ("position", "velocity", "effort"):
            data.fields[key] = _matrix([getattr(m, key) for m in msgs])
    elif type_name == "trajectory_msgs/msg/JointTrajectory":
        data.names = list(msgs[0].joint_names)
        data.fields["first_positions"] = _matrix(
            [m.points[0].positions if m.points else [] for m in msgs])
        data.fields["first_effort"] = _matrix(
            [m.points[0].effort if m.points else [] for m in msgs])
        data.fields["n_points"] = np.array([len(m.points) for m in msgs], dtype=float)
        # The second point: what a plan asks for at the next instant (the first is the input
        # already applied at its stamp).
        data.fields["second_positions"] = _matrix(
            [m.points[1].positions if len(m.points) > 1 else [] for m in msgs])
        data.fields["second_time_from_start"] = np.array(
            [_seconds(m.points[1].time_from_start) if len(m.points) > 1 else math.nan
             for m in msgs])
        data.fields["last_time_from_start"] = np.array(
            [_seconds(m.points[-1].time_from_start) if m.points else math.nan for m in msgs])
    elif type_name == "geometry_msgs/msg/WrenchStamped":
        data.fields["force"] = _matrix(
            [(m.wrench.force.x, m.wrench.force.y, m.wrench.force.z) for m in msgs])
        data.fields["torque"] = _matrix(
            [(m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) for m in msgs])
    elif type_name == "diagnostic_msgs/msg/DiagnosticArray":
        keys: list[str] = []
        for m in msgs:
            for status in m.status[:1]:
                for kv in status.values:
                    if kv.key not in keys:
                        keys.append(kv.key)
        data.names = keys
        data.fields["level"] = np.array(
            [float(int.from_bytes(m.status[0].level, "little")) if m.status
             and isinstance(m.status[0].level, bytes) else
             (float(m.status[0].level) if m.status else math.nan) for m in msgs])
        for key in keys:
            values = []
            for m in msgs:
                found = None
                if m.status:
                    for kv in m.status[0].values:
                        if kv.key == key:
                            found = kv.value
                            break
                values.append(found)
            numeric = np.array([_number(v) if v is not None else math.nan for v in values])
            if np.any(np.isfinite(numeric)):
                data.fields[key] = numeric
            else:
                data.text[key] = ["" if v is None else str(v) for v in values]
    elif type_name == "rosgraph_msgs/msg/Clock":
        data.fields["clock"] = np.array([m.clock.sec + m.clock.nanosec * _NS for m in msgs])
    elif hasattr(msgs[0], "data") and isinstance(msgs[0].data, (int, float, bool)):
        data.fields["data"] = np.array([float(m.data) for m in msgs])


class _Decoders:
    """CDR decoders of a bag's schema records (mcap-ros2-support), one per schema text."""

    def __init__(self) -> None:
        self._by_text: dict[tuple[str, bytes], Any] = {}
        self._by_record: dict[int, tuple[Any, Any]] = {}  # id(record) -> (record, decoder)

    def get(self, schema: Any) -> Any:
        """Decoder of ``schema``; ``None`` if there is none or it cannot be parsed."""
        if schema is None:
            return None
        known = self._by_record.get(id(schema))
        if known is not None and known[0] is schema:
            return known[1]
        key = (schema.name, bytes(schema.data))
        if key not in self._by_text:
            from mcap_ros2.decoder import DecoderFactory

            try:
                # a factory per schema: its cache is keyed by schema id, which is per file
                self._by_text[key] = DecoderFactory().decoder_for("cdr", schema)
            except Exception:  # noqa: BLE001 - an unparsable schema: times only
                self._by_text[key] = None
        self._by_record[id(schema)] = (schema, self._by_text[key])
        return self._by_text[key]


def load_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, TopicData]:
    """Load a bag into one :class:`TopicData` per topic (only ``topics`` if given).

    Messages that fail to decode are skipped (counted in ``TopicData.text['_dropped']``
    length); a topic whose schema is missing or cannot be parsed gets times only.

    Raises
    ------
    BagError
        If the bag cannot be opened (malformed, truncated: see ``degwec bag repair``).
    """
    with BagReader(path) as reader:
        wanted = None if topics is None else list(topics)
        types = {t.name: t.type for t in reader.topics}
        decoders = _Decoders()
        decoded: dict[str, list[Any]] = {}
        log_times: dict[str, list[int]] = {}
        dropped: dict[str, int] = {}
        for name in types:
            if wanted is not None and name not in wanted:
                continue
            decoded[name], log_times[name], dropped[name] = [], [], 0
        for message in reader.messages(topics=list(decoded)):
            decode = decoders.get(message.schema)
            if decode is None:
                log_times[message.topic].append(message.log_time_ns)
                continue
            try:
                msg = decode(message.data)
            except Exception:  # noqa: BLE001 - a malformed message is dropped, not fatal
                dropped[message.topic] += 1
                continue
            decoded[message.topic].append(msg)
            log_times[message.topic].append(message.log_time_ns)
    result: dict[str, TopicData] = {}
    for name, msgs in decoded.items():
        data = TopicData(
            topic=name, type=types[name],
            log_time=np.asarray(log_times[name], dtype=float) * _NS,
            stamp=np.array([_stamp(m) for m in msgs]) if msgs else np.full(
                len(log_times[name]), np.nan))
        _extract(types[name], msgs, data)
        if dropped[name]:
            data.text["_dropped"] = [""] * dropped[name]
        result[name] = data
    return result


# -- run quantities --------------------------------------------------------------------
def _series(data: dict[str, TopicData], namespace: str) -> dict[str, tuple[np.ndarray,
                                                                          np.ndarray]]:
    """Named (time [s], value) series of the run, for whatever topics are present."""
    def get(name: str) -> TopicData | None:
        item = data.get(interfaces.topic(namespace, name))
        return item if item is not None and len(item) else None

    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    state = get(interfaces.TOPIC_STATE) or get(interfaces.TOPIC_JOINT_STATES)
    if state is not None and state.fields.get("position") is not None \
            and state.fields["position"].shape[1] >= 1:
        out["theta_rad"] = (state.t, state.fields["position"][:, 0])
    plan = get(interfaces.TOPIC_PLAN)
    if plan is not None and plan.fields["first_positions"].shape[1] >= 1:
        out["u_plan_kV2"] = (plan.t, plan.fields["first_positions"][:, 0])
        # What each plan asks for at the next instant, at that instant: in a healthy
        # lockstep run it is what the plant applies there.
        second = plan.fields["second_positions"]
        if second.shape[1] >= 1 and np.any(np.isfinite(second[:, 0])):
            out["u_planned_kV2"] = (plan.t + plan.fields["second_time_from_start"],
                                    second[:, 0])
    costs = get(interfaces.TOPIC_COSTS)
    if costs is not None:
        pos = costs.fields["position"]
        for col, key in enumerate(("J1_MJ", "J1_with_storage_MJ", "J2", "u_applied_kV2")):
            if pos.shape[1] > col:
                out[key] = (costs.t, pos[:, col])
    excitation = get(interfaces.TOPIC_EXCITATION)
    if excitation is not None:
        torque = excitation.fields["torque"]
        spread = np.nanstd(torque, axis=0) if torque.size else np.zeros(3)
        axis = int(np.nanargmax(spread)) if np.any(np.isfinite(spread)) else 0
        out["excitation_Nm"] = (excitation.t, torque[:, axis])
    index = get(interfaces.TOPIC_WEIGHT_INDEX)
    if index is not None and "data" in index.fields:
        out["weight_index"] = (index.t, index.fields["data"])
    weights = get(interfaces.TOPIC_WEIGHTS)
    if weights is not None and weights.fields["position"].shape[1] >= 2:
        out["w2"] = (weights.t, weights.fields["position"][:, 1])
    wave = get(interfaces.TOPIC_WAVE_STATUS)
    if wave is not None:  # the generated sea's state at each status (NaN: a record)
        for key in ("Hs_m", "Tp_s"):
            if key in wave.fields and np.any(np.isfinite(wave.fields[key])):
                out[key] = (wave.t, wave.fields[key])
    status = get(interfaces.TOPIC_MPC_STATUS)
    if status is not None:
        for key in ("solve_ms", "iterations"):
            if key in status.fields:
                out[key] = (status.t, status.fields[key])
    return out


def _stats(values: np.ndarray) -> dict[str, float]:
    values = values[np.isfinite(values)]
    if not values.size:
        return {}
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "p95": float(np.percentile(values, 95)), "max": float(np.max(values)),
            "min": float(np.min(values))}


def summarize(data: dict[str, TopicData], namespace: str = interfaces.DEFAULT_NAMESPACE,
              bag: str | Path | None = None) -> dict[str, Any]:
    """JSON-able summary: topic counts and rates, final costs, input, flap, MPC, weights."""
    series = _series(data, namespace)
    times = [d.log_time for d in data.values() if len(d)]
    start = min((float(t[0]) for t in times), default=0.0)
    end = max((float(t[-1]) for t in times), default=0.0)
    summary: dict[str, Any] = {
        "bag": str(bag) if bag is not None else None,
        "duration_s": end - start,
        "message_count": int(sum(len(d) for d in data.values())),
        "topics": {name: {"type": d.type, "count": len(d),
                          "rate_hz": (len(d) - 1) / (d.log_time[-1] - d.log_time[0])
                          if len(d) > 1 and d.log_time[-1] > d.log_time[0] else None}
                   for name, d in sorted(data.items())},
    }
    final = {k: float(series[k][1][-1]) for k in ("J1_MJ", "J1_with_storage_MJ", "J2")
             if k in series and series[k][1].size}
    if final:
        summary["final_costs"] = final
    u_key = "u_applied_kV2" if "u_applied_kV2" in series else (
        "u_plan_kV2" if "u_plan_kV2" in series else None)
    if u_key is not None:
        u = series[u_key][1]
        finite = u[np.isfinite(u)]
        summary["input"] = {
            "source": u_key, **_stats(u),
            "fraction_above_damage_threshold": float(np.mean(finite > DAMAGE_THRESHOLD_KV2))
            if finite.size else None}
    if "theta_rad" in series:
        summary["flap"] = {"theta_max_abs_rad": float(np.nanmax(np.abs(series["theta_rad"][1])))}
    if "solve_ms" in series or "iterations" in series:
        mpc: dict[str, Any] = {}
        if "solve_ms" in series:
            mpc["solve_ms"] = _stats(series["solve_ms"][1])
        if "iterations" in series:
            mpc["iterations"] = _stats(series["iterations"][1])
        status = data.get(interfaces.topic(namespace, interfaces.TOPIC_MPC_STATUS))
        if status is not None and "status" in status.text:
            counts: dict[str, int] = {}
            for value in status.text["status"]:
                counts[value] = counts.get(value, 0) + 1
            mpc["status_counts"] = counts
        summary["mpc"] = mpc
    if "weight_index" in series:
        idx = series["weight_index"][1]
        summary["weight_index"] = {"initial": float(idx[0]), "final": float(idx[-1]),
                                   "changes": int(np.count_nonzero(np.diff(idx)))}
    return summary


# -- what the run was ------------------------------------------------------------------
def _run_summary(bag: Path | None) -> dict[str, Any] | None:
    """The ``summary.json`` that ``degwec run --out DIR`` writes next to ``DIR/bag``, if it
    belongs to ``bag`` (its ``bag`` entry names the same directory); else None."""
    if bag is None:
        return None
    path = bag.parent / "summary.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get("scenario"), dict):
        return None
    if Path(str(stored.get("bag") or "")).name != bag.name:
        return None
    return stored


def _last(item: TopicData | None, key: str) -> float | None:
    """Last finite value of a numeric status key, or None."""
    if item is None or key not in item.fields:
        return None
    values = item.fields[key][np.isfinite(item.fields[key])]
    return float(values[-1]) if values.size else None


def _changes(values: np.ndarray) -> bool:
    values = values[np.isfinite(values)]
    return bool(values.size > 1 and np.any(values != values[0]))


def describe_run(data: dict[str, TopicData], namespace: str = interfaces.DEFAULT_NAMESPACE,
                 bag: str | Path | None = None) -> dict[str, Any]:
    """What run a recording holds: sea, forecast, weights, duration, step and horizon.

    Read from the bag's own topics (``wave/status`` names the sea and the forecast model,
    ``weight_ctrl/status`` the supervisor's mode, J_d and t_bd, ``mpc/status`` the weights,
    ``plant/costs`` the
    time axis, ``mpc/plan`` the horizon); what they lack is taken from the ``summary.json``
    that ``degwec run --out DIR`` writes next to ``DIR/bag``.  Keys that neither tells are
    left out.  ``weights`` is ``fixed`` (with ``w2``), ``index`` (a fixed weight index, with
    ``index`` and ``w2``), ``adaptive`` (with ``initial_index``, ``damage_target``,
    ``target_time_s``) or ``varying`` (the weights change, controller unknown).
    """
    def get(name: str) -> TopicData | None:
        item = data.get(interfaces.topic(namespace, name))
        return item if item is not None and len(item) else None

    info: dict[str, Any] = {}
    sources: list[str] = []
    wave = get(interfaces.TOPIC_WAVE_STATUS)
    seas = [v for v in (wave.text.get("sea", []) if wave is not None else []) if v]
    if seas:
        info["sea"] = seas[-1]
    models = [v for v in (wave.text.get("forecast", []) if wave is not None else []) if v]
    if models:
        info["forecast"] = models[-1]
    series = _series(data, namespace)
    clock = series.get("J2") or series.get("theta_rad")
    if clock is not None and clock[0].size > 1:
        t = clock[0]
        steps = np.diff(t)
        steps = steps[steps > 0]
        if steps.size:
            info["step_s"] = float(np.round(np.median(steps), 9))
        info["t_start_s"] = float(t[0])
        info["duration_s"] = float(t[-1] - t[0])
    plan = get(interfaces.TOPIC_PLAN)
    if plan is not None:
        horizon = plan.fields["last_time_from_start"]
        horizon = horizon[np.isfinite(horizon)]
        if horizon.size:
            info["horizon_s"] = float(np.median(horizon))
    ctrl = get(interfaces.TOPIC_WEIGHT_STATUS)
    mpc = get(interfaces.TOPIC_MPC_STATUS)
    w2 = series.get("w2")
    w2_values = w2[1] if w2 is not None else (
        mpc.fields["w2"] if mpc is not None and "w2" in mpc.fields else np.zeros(0))
    w2_values = w2_values[np.isfinite(w2_values)]
    index = series.get("weight_index")
    if ctrl is not None and _last(ctrl, "adaptive") is not None:
        first_index = (float(index[1][0]) if index is not None
                       else ctrl.fields.get("index", np.full(1, np.nan))[0])
        if _last(ctrl, "adaptive") == 1.0:
            info["weights"] = "adaptive"
            if np.isfinite(first_index):
                info["initial_index"] = int(first_index)
            for key in ("damage_target", "target_time_s"):
                value = _last(ctrl, key)
                if value is not None:
                    info[key] = value
            rules = [v for v in ctrl.text.get("supervisor", []) if v]
            if rules:
                info["supervisor"] = rules[-1]
        elif np.isfinite(first_index) and first_index >= 1:
            info["weights"], info["index"] = "index", int(first_index)
        else:
            info["weights"] = "fixed"
    elif w2_values.size:
        info["weights"] = "varying" if _changes(w2_values) else "fixed"
    if info.get("weights") in ("fixed", "index") and w2_values.size:
        info["w2"] = float(w2_values[-1])
    if info:
        sources.append("bag")
    stored = _run_summary(Path(bag) if bag is not None else None)
    if stored is not None:
        scenario = stored["scenario"]
        wave_spec = scenario.get("wave") or {}
        known = {"sea": _sea_label(wave_spec),
                 "sea_schedule": wave_spec.get("sea_schedule") or None,
                 "duration_s": scenario.get("duration_s"),
                 "step_s": scenario.get("step_s"), "horizon_s": scenario.get("horizon_s"),
                 "plant": scenario.get("plant"),
                 "wave_scale": wave_spec.get("scale"),
                 "forecast": wave_spec.get("forecast"),
                 "forecast_error": wave_spec.get("forecast_error")}
        if scenario.get("adaptive"):
            known.update(weights="adaptive", initial_index=scenario.get("index"),
                         damage_target=scenario.get("damage_target"),
                         target_time_s=scenario.get("target_time_s"),
                         eval_every_s=scenario.get("eval_every_s"))
        elif scenario.get("index"):
            known.update(weights="index", index=scenario.get("index"))
        else:
            known.update(weights="fixed", w2=scenario.get("w2"))
        added = {k: v for k, v in known.items() if v is not None and k not in info}
        if added:
            info.update(added)
            sources.append("summary.json")
    if info:
        info["sources"] = sources
    return info


def _sea_label(wave: dict[str, Any]) -> str | None:
    """``WaveSpec.label`` of a stored wave specification."""
    if wave.get("record"):
        return f"{wave['record']}:{wave.get('column', '')}"
    if "seed" in wave:
        schedule = wave.get("sea_schedule") or ""
        return f"bretschneider seed {wave['seed']}" + (
            f", schedule {Path(schedule).name}" if schedule else "")
    return None


def _sea_state_series(series: dict[str, tuple[np.ndarray, np.ndarray]],
                      info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray,
                                                     np.ndarray] | None:
    """(t, Hs, Tp) of the sea over the run: from ``wave/status`` in the bag, else from the
    schedule file the run's summary names (if it can be read); None without either."""
    if "Hs_m" in series and "Tp_s" in series:
        t, hs = series["Hs_m"]
        t_tp, tp = series["Tp_s"]
        if t.size == t_tp.size:
            return t, hs, tp
    schedule_path = info.get("sea_schedule")
    clock = series.get("J2") or series.get("theta_rad")
    if not schedule_path or clock is None or not clock[0].size:
        return None
    from degwec_plant.sea_schedule import SeaScheduleError, load_sea_schedule

    try:
        schedule = load_sea_schedule(schedule_path)
    except SeaScheduleError:
        return None
    t = np.linspace(float(clock[0][0]), float(clock[0][-1]), 500)
    hs, tp = schedule.state(t)
    return t, hs, tp


def _sea_text(info: dict[str, Any]) -> str:
    """The sea in a few words: the record's file name and column, or the generator's seed."""
    label = str(info.get("sea") or "")
    if not label:
        return ""
    if label.startswith("bretschneider seed "):
        text = f"Bretschneider sea, seed {label.removeprefix('bretschneider seed ')}"
    else:
        record, _, column = label.rpartition(":")
        text = f"wave record {Path(record).name}, {column}" if record else label
    scale = info.get("wave_scale")
    if scale is not None and scale != 1.0:
        text += f" x{scale:g}"
    if info.get("forecast") == "ar":
        text += ", causal AR forecast"
    elif info.get("forecast_error"):
        text += f", forecast error {info['forecast_error']:g}"
    return text


def _weights_text(info: dict[str, Any]) -> str:
    mode = info.get("weights")
    if mode == "adaptive":
        text = "adaptive weights"
        if "damage_target" in info:
            text += f": J_d = {info['damage_target']:g}"
            if "target_time_s" in info:
                text += f" at t_bd = {info['target_time_s']:g} s"
        if info.get("supervisor", "heuristic") != "heuristic":
            text += f", {info['supervisor']} rule"
        return text
    if mode == "index":
        text = f"fixed weight index {info['index']}"
        return text + (f" (w2 = {info['w2']:.4g})" if "w2" in info else "")
    if mode == "fixed":
        return f"fixed weights, w2 = {info['w2']:.4g}" if "w2" in info else "fixed weights"
    if mode == "varying":
        return "varying weights"
    return ""


def run_title(info: dict[str, Any], bag: str | Path | None = None) -> str:
    """Two-line figure title of a run: sea, weights and duration, then the details."""
    first = [part for part in (_sea_text(info), _weights_text(info)) if part]
    if "duration_s" in info:
        first.append(f"{info['duration_s']:g} s")
    details = []
    if info.get("weights") == "adaptive":
        if "initial_index" in info:
            details.append(f"initial index {info['initial_index']}")
        if info.get("eval_every_s"):
            details.append(f"evaluation every {info['eval_every_s']:g} s")
    if "horizon_s" in info:
        details.append(f"horizon {info['horizon_s']:g} s")
    if "step_s" in info:
        details.append(f"step {info['step_s']:g} s")
    if info.get("plant"):
        details.append(f"{info['plant']} plant")
    if bag is not None:
        path = Path(bag)
        details.append(f"bag {path.parent.name}/{path.name}" if path.parent.name
                       else f"bag {path.name}")
    lines = ["; ".join(first) or "DEG-WEC run", ", ".join(details)]
    return "\n".join(line for line in lines if line)


# -- figures ---------------------------------------------------------------------------
def _wrapped(text: str, fig, fontsize: float) -> str:
    """``text`` with each line wrapped to the figure's width (a title never runs off), at
    its "; " separators where possible."""
    import textwrap

    width = max(20, int(fig.get_figwidth() * 72.0 / (0.6 * fontsize)))
    out: list[str] = []
    for line in text.splitlines():
        current = ""
        for part in line.split("; "):
            joined = f"{current}; {part}" if current else part
            if len(joined) <= width or not current:
                current = joined
            else:
                out.append(current + ";")
                current = part
        out.extend(textwrap.wrap(current, width) or [""])
    return "\n".join(out)


def _time_axis(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[float, str]:
    """Offset and label of the plots' time axis: sim time as it is, wall-clock log time
    (a recording without sim time) from the first message."""
    starts = [float(t[0]) for t, _ in series.values() if t.size]
    start = min(starts, default=0.0)
    if start < 1e6:  # sim time (a wall-clock epoch is ~1.7e9 s)
        return 0.0, "sim time [s]"
    return start, "time since the first message [s]"


def overview_figure(data: dict[str, TopicData],
                    namespace: str = interfaces.DEFAULT_NAMESPACE,
                    info: dict[str, Any] | None = None, title: str = ""):
    """The overview as a matplotlib figure (None if the bag holds nothing to plot).

    One panel per present quantity: flap angle; input u (applied by the plant, and what the
    plans asked for at each instant, drawn on top); excitation; J1; the sea state Hs and Tp
    (a scheduled sea: from ``wave/status``, else from the schedule the run's summary names);
    J2 (with the damage
    target J_d, and t_bd, when the weights are adaptive); the weight index (only when it
    changes); MPC solve time.  ``info`` is :func:`describe_run` (computed if None).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    series = _series(data, namespace)
    info = describe_run(data, namespace) if info is None else info
    u_applied = "u_applied_kV2" if "u_applied_kV2" in series else None
    if u_applied is None and "u_plan_kV2" in series:
        u_applied = "u_plan_kV2"  # each plan's first sample is the input applied then
    index_key = next((k for k in ("weight_index", "w2")
                      if k in series and _changes(series[k][1])), None)
    sea_state = _sea_state_series(series, info)
    if sea_state is not None and not (info.get("sea_schedule") or _changes(sea_state[1])
                                      or _changes(sea_state[2])):
        sea_state = None  # a stationary sea: nothing to show
    panels = [name for name, present in (
        ("theta", "theta_rad" in series),
        ("u", u_applied is not None or "u_planned_kV2" in series),
        ("d", "excitation_Nm" in series),
        ("J1", "J1_MJ" in series or "J1_with_storage_MJ" in series),
        ("sea", sea_state is not None),
        ("J2", "J2" in series),
        ("index", index_key is not None),
        ("solve", "solve_ms" in series)) if present]
    if not panels:
        return None
    shown = {k: v for k, v in series.items() if k != "u_planned_kV2"} or series
    offset, time_label = _time_axis(shown)
    t_end = max(float(t[-1]) for t, _ in shown.values() if t.size)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(10, 1.9 * len(panels) + 1.2))
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        def line(key, label, scale=1.0, ax=ax, **style):
            t, v = series[key]
            return ax.plot(t - offset, v * scale, label=label, **style)[0]

        if panel == "theta":
            line("theta_rad", "theta", 180.0 / math.pi, lw=0.9)
            ax.set_ylabel("flap angle\ntheta [deg]", fontsize=8)
        elif panel == "u":
            if u_applied is not None:
                line(u_applied, "applied (plant)", lw=2.6, color="tab:orange", alpha=0.55,
                     zorder=2, gid="u_applied")
            if "u_planned_kV2" in series:
                t, v = series["u_planned_kV2"]
                if u_applied is not None:  # not the plan for an instant after the run
                    keep = t <= series[u_applied][0][-1] + 1e-9
                    t, v = t[keep], v[keep]
                ax.plot(t - offset, v, label="planned (mpc/plan, for that instant)", lw=0.8,
                        color="tab:blue", zorder=3, gid="u_planned")
            ax.axhline(DAMAGE_THRESHOLD_KV2, color="red", ls="--", lw=0.8,
                       label=f"damage threshold {DAMAGE_THRESHOLD_KV2:g} kV$^2$")
            ax.set_ylabel("input u [kV$^2$]", fontsize=8)
        elif panel == "d":
            line("excitation_Nm", "d", 1e-6, lw=0.9)
            ax.set_ylabel("excitation\ntorque d [MN m]", fontsize=8)
        elif panel == "J1":
            for key, label in (("J1_MJ", "J1"), ("J1_with_storage_MJ", "J1 + storage")):
                if key in series:
                    line(key, label, lw=0.9)
            ax.set_ylabel("J1 [MJ]\n(< 0: harvested)", fontsize=8)
        elif panel == "sea":
            t, hs, tp = sea_state
            ax.plot(t - offset, hs, lw=1.0, color="tab:blue", label="Hs", gid="sea_hs")
            ax.set_ylabel("sea state\nHs [m]", fontsize=8)
            ax.set_ylim(0.0, 1.3 * float(np.nanmax(hs)))
            right = ax.twinx()
            right.plot(t - offset, tp, lw=1.0, color="tab:green", ls="--", label="Tp",
                       gid="sea_tp")
            right.set_ylabel("Tp [s]", fontsize=8)
            right.set_ylim(0.0, 1.3 * float(np.nanmax(tp)))
            ax.legend(handles=ax.get_lines() + right.get_lines(), fontsize=7,
                      loc="upper left", ncol=2, framealpha=0.9)
        elif panel == "J2":
            line("J2", "J2", lw=1.0)
            target = info.get("damage_target") if info.get("weights") == "adaptive" else None
            if target is not None:
                t_bd = info.get("target_time_s")
                label = f"damage target J_d = {target:g}" + (
                    f" (at t_bd = {t_bd:g} s)" if t_bd is not None else "")
                ax.axhline(target, color="tab:red", ls="--", lw=0.9, label=label,
                           gid="damage_target")
                if t_bd is not None and t_bd <= t_end + 1e-9:
                    ax.axvline(t_bd - offset, color="tab:red", ls=":", lw=0.9,
                               label="t_bd", gid="target_time")
            ax.set_ylabel("damage J2 [-]", fontsize=8)
        elif panel == "index":
            t, v = series[index_key]
            # a latched value holds until the end of the run
            ax.step(np.append(t, max(t_end, t[-1])) - offset, np.append(v, v[-1]),
                    where="post", lw=1.0, label=index_key)
            if index_key == "weight_index":
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
                ax.set_ylabel("weight index [-]", fontsize=8)
            else:
                ax.set_ylabel("damage weight w2 [-]", fontsize=8)
        elif panel == "solve":
            line("solve_ms", "solve", lw=0.9)
            ax.set_ylabel("MPC solve\ntime [ms]", fontsize=8)
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1 and panel != "sea":
            # One legend row in headroom above the data, so that it hides none of it.
            low, high = ax.get_ylim()
            ax.set_ylim(low, high + 0.3 * (high - low))
            ax.legend(fontsize=7, loc="upper left", ncol=len(ax.get_lines()),
                      framealpha=0.9)
    axes[-1, 0].set_xlabel(time_label)
    fig.suptitle(_wrapped(title or run_title(info), fig, 10.0), fontsize=10)
    fig.tight_layout()
    return fig


def plot_run(data: dict[str, TopicData], out_dir: str | Path,
             namespace: str = interfaces.DEFAULT_NAMESPACE, title: str = "",
             info: dict[str, Any] | None = None) -> list[Path]:
    """Write ``overview.png`` (:func:`overview_figure`) and, if the MPC status is present,
    ``mpc_solve_time.png`` (histogram); returns the written paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    info = describe_run(data, namespace) if info is None else info
    title = title or run_title(info)
    written: list[Path] = []
    fig = overview_figure(data, namespace, info, title)
    if fig is None:
        return written
    path = out / "overview.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    series = _series(data, namespace)
    if "solve_ms" in series:
        values = series["solve_ms"][1]
        values = values[np.isfinite(values)]
        if values.size:
            fig, ax = plt.subplots(figsize=(7, 4))
            ax.hist(values, bins=min(50, max(5, values.size // 10)))
            ax.set_xlabel("MPC solve time [ms]")
            ax.set_ylabel("steps")
            ax.set_title(_wrapped(title, fig, 8.0), fontsize=8)
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            path = out / "mpc_solve_time.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def default_report_dir(bag: str | Path) -> Path:
    """``<bag>_report`` next to the bag directory (a bag directory holds only rosbag2's
    files, so the report never goes inside it)."""
    bag = Path(bag)
    if bag.name in ("", ".", ".."):
        bag = bag.resolve()
    return bag.with_name(bag.name + "_report")


def write_report(bag: str | Path, out_dir: str | Path | None = None,
                 namespace: str = interfaces.DEFAULT_NAMESPACE,
                 plots: bool = True) -> dict[str, Any]:
    """Load ``bag``, write ``summary.json`` and the plots into ``out_dir`` (default
    :func:`default_report_dir`: ``<bag>_report`` next to the bag); returns the summary (with
    the written file names)."""
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else default_report_dir(bag)
    data = load_bag(bag)
    summary = summarize(data, namespace=namespace, bag=bag)
    info = describe_run(data, namespace, bag)
    summary["run"] = info
    out.mkdir(parents=True, exist_ok=True)
    files = [str(p) for p in plot_run(data, out, namespace, title=run_title(info, bag),
                                      info=info)] if plots else []
    summary["files"] = files + [str(out / "summary.json")]
    summary = _clean(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                      encoding="utf-8")
    return summary


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
