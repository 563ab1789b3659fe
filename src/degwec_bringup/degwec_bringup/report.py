"""Load a recorded run into numpy arrays and write a summary JSON and PNG plots.

Notebook API::

    from degwec_bringup.report import load_bag
    data = load_bag("runs/run1")
    costs = data["/degwec/plant/costs"]
    costs.t, costs.fields["position"][:, 2]      # time [s] and J2 [-]

:func:`load_bag` decodes every message (rclpy's deserializer) and turns each topic into a
:class:`TopicData` with per-type numeric fields (layouts in :mod:`degwec_plant.interfaces`).
:func:`summarize` condenses a run into a JSON-able dict, :func:`plot_run` draws the overview
(flap angle, input u, excitation, J1, J2, weight index, MPC solve time) with whatever topics
are present, and :func:`write_report` does both for ``degwec report BAG``.

Public API: :class:`TopicData`, :func:`load_bag`, :func:`summarize`, :func:`plot_run`,
:func:`write_report`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from degwec_plant import interfaces

from .bag import BagReader
from .bag.ros_glue import message_class
from .bag.schema import SchemaError

__all__ = ["TopicData", "load_bag", "plot_run", "summarize", "write_report",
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
        ``effort`` (n, joints); JointTrajectory ``first_positions``, ``first_effort``
        (n, joints), ``n_points`` (n,); WrenchStamped ``force``, ``torque`` (n, 3);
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


def load_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, TopicData]:
    """Load a bag into one :class:`TopicData` per topic (only ``topics`` if given).

    Messages that fail to decode are skipped (counted in ``TopicData.text['_dropped']``
    length); a topic whose type is not installed gets times only.

    Raises
    ------
    BagError
        If the bag cannot be opened (malformed, truncated: see ``degwec bag repair``).
    """
    from rclpy.serialization import deserialize_message

    with BagReader(path) as reader:
        wanted = None if topics is None else list(topics)
        types = {t.name: t.type for t in reader.topics}
        classes: dict[str, Any] = {}
        decoded: dict[str, list[Any]] = {}
        log_times: dict[str, list[int]] = {}
        dropped: dict[str, int] = {}
        for name, type_name in types.items():
            if wanted is not None and name not in wanted:
                continue
            try:
                classes[name] = message_class(type_name)
            except SchemaError:
                classes[name] = None
            decoded[name], log_times[name], dropped[name] = [], [], 0
        for message in reader.messages(topics=list(decoded)):
            cls = classes.get(message.topic)
            if cls is None:
                log_times[message.topic].append(message.log_time_ns)
                continue
            try:
                msg = deserialize_message(message.data, cls)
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


_PANELS = (
    ("flap angle theta [deg]", (("theta_rad", "theta", 180.0 / math.pi),)),
    ("input u [kV$^2$]", (("u_plan_kV2", "u (plan)", 1.0), ("u_applied_kV2", "u applied", 1.0))),
    ("excitation torque [MN m]", (("excitation_Nm", "d", 1e-6),)),
    ("J1 [MJ]", (("J1_MJ", "J1", 1.0), ("J1_with_storage_MJ", "J1 + storage", 1.0))),
    ("J2 damage [-]", (("J2", "J2", 1.0),)),
    ("weight index [-]", (("weight_index", "index", 1.0),)),
    ("MPC solve time [ms]", (("solve_ms", "solve", 1.0),)),
)


def plot_run(data: dict[str, TopicData], out_dir: str | Path,
             namespace: str = interfaces.DEFAULT_NAMESPACE, title: str = "") -> list[Path]:
    """Write ``overview.png`` (one panel per present quantity) and, if the MPC status is
    present, ``mpc_solve_time.png`` (histogram); returns the written paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    series = _series(data, namespace)
    panels = [(label, [(k, n, s) for k, n, s in keys if k in series])
              for label, keys in _PANELS]
    panels = [(label, keys) for label, keys in panels if keys]
    written: list[Path] = []
    if not panels:
        return written
    t0 = min(float(series[k][0][0]) for _, keys in panels for k, _, _ in keys
             if series[k][0].size)
    t_end = max(float(series[k][0][-1]) for _, keys in panels for k, _, _ in keys
                if series[k][0].size)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(10, 1.9 * len(panels) + 0.8))
    for ax, (label, keys) in zip(axes[:, 0], panels, strict=True):
        for key, name, scale in keys:
            t, v = series[key]
            if key == "weight_index":  # a latched value holds until the end of the run
                ax.step(np.append(t, max(t_end, t[-1])) - t0, np.append(v, v[-1]) * scale,
                        where="post", label=name)
            else:
                ax.plot(t - t0, v * scale, label=name, lw=0.9)
        if label.startswith("input"):
            ax.axhline(DAMAGE_THRESHOLD_KV2, color="red", ls="--", lw=0.8,
                       label="damage threshold")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        if len(keys) > 1 or label.startswith("input"):
            ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or "DEG-WEC run")
    fig.tight_layout()
    path = out / "overview.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    if "solve_ms" in series:
        values = series["solve_ms"][1]
        values = values[np.isfinite(values)]
        if values.size:
            fig, ax = plt.subplots(figsize=(6, 3.5))
            ax.hist(values, bins=min(50, max(5, values.size // 10)))
            ax.set_xlabel("MPC solve time [ms]")
            ax.set_ylabel("steps")
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            path = out / "mpc_solve_time.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written


def write_report(bag: str | Path, out_dir: str | Path | None = None,
                 namespace: str = interfaces.DEFAULT_NAMESPACE,
                 plots: bool = True) -> dict[str, Any]:
    """Load ``bag``, write ``summary.json`` and the plots into ``out_dir`` (default
    ``<bag>/report``); returns the summary (with the written file names)."""
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else bag / "report"
    data = load_bag(bag)
    summary = summarize(data, namespace=namespace, bag=bag)
    out.mkdir(parents=True, exist_ok=True)
    files = [str(p) for p in plot_run(data, out, namespace, title=bag.name)] if plots else []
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
