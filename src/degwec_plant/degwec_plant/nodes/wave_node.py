"""``wave`` node: publishes the present excitation and its forecast over the MPC horizon.

The node answers every new sampling instant of the plant (the stamp of ``plant/state``): for
``t_k`` it publishes ``wave/forecast`` (trajectory_msgs/JointTrajectory, joint
``wave_excitation``, ``effort = [d(t_k + j step)]`` for j = 0..N, ``time_from_start = j step``,
stamped ``t_k``) and, while it has a subscriber (it only informs), ``wave/excitation``
(d(t_k), geometry_msgs/WrenchStamped, torque about the hinge axis y [N m]).  The sea is
either the Bretschneider generator or a recorded CSV; the forecast is perfect or noisy
(seeded, deterministic for each instant).  Reacting to the plant's instants keeps the
forecast aligned with the state in lockstep and in real time alike.

With an estimator (``state_topic`` = ``estimator/state``) the node answers the estimator's
instants instead, and the causal ``ar`` forecast fits on the excitation the estimates carry
(:class:`ReceivedExcitation`: the estimate of each instant, exactly, as the offline loop's
forecast reads the estimator's history); ``wave/excitation`` stays the true sea's.  The
perfect and noisy forecasts read the true sea whatever answers (idealised references).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from degwec_plant.excitation import WaveError
from degwec_plant.forecast_skill import SkillTracker, band_edges_for
from degwec_plant.nodes.wave_params import WAVE_PARAMS, wave_spec_from
from degwec_plant.params import load_params
from degwec_plant.wave_spec import (
    AR_FIELDS,
    FORECASTS,
    WaveSpec,
    make_forecaster,
    make_wave_source,
)
from degwec_ros import topics as itf
from degwec_ros.cdr import encode_wrench_stamped
from degwec_ros.diagnostics import NodeDiagnostics, system_hardware_id
from degwec_ros.messages import (
    OK,
    MessageError,
    header_stamp_ns,
    parse_estimate_bytes,
    status_bytes,
    trajectory_bytes,
)
from degwec_ros.node_main import run_node
from degwec_ros.params import FINAL_STEP, ParamSpec, check_change, declare_all
from degwec_ros.timegrid import (
    DEFAULT_HORIZON_S,
    DEFAULT_STEP_S,
    OffGridError,
    nanoseconds_from_seconds,
    step_index,
)

__all__ = ["WaveNode", "main", "PARAMS", "skill_values", "ReceivedExcitation"]

_AR = WaveSpec(forecast="ar")  # the AR defaults

#: Status value of a skill that no scored forecast has given yet.
NOT_SCORED = "n/a"

PARAMS = (
    ParamSpec("topic_prefix", itf.DEFAULT_NAMESPACE, "namespace prefix of all topics",
              read_only=True),
    ParamSpec("step_s", DEFAULT_STEP_S, "forecast step = MPC step [s]", low=1e-3, high=60.0,
              read_only=True),
    ParamSpec("horizon_s", DEFAULT_HORIZON_S, "forecast horizon = MPC horizon [s]", low=1e-3,
              high=36000.0, read_only=True),
    ParamSpec("params_file", "", "model parameter YAML (for Gamma_F; empty = packaged)",
              read_only=True),
    *WAVE_PARAMS,
    ParamSpec("forecast", "", "forecast model: perfect, noisy (perfect plus a random walk "
              "of forecast_error) or ar (causal: an AR model of the past, ar_*); empty: "
              "noisy if forecast_error > 0, else perfect",
              constraints=f"{', '.join(FORECASTS)} or empty", read_only=True),
    ParamSpec("forecast_error", 0.0, "noisy: relative forecast error at the horizon end",
              low=0.0, high=10.0, read_only=True),
    ParamSpec("forecast_seed", 0, "noisy: seed of the forecast error", low=0,
              read_only=True),
    ParamSpec("ar_order", _AR.ar_order, "ar: number of AR coefficients", low=1, high=10000,
              read_only=True),
    ParamSpec("ar_window_s", _AR.ar_window_s, "ar: fit window of past data [s] (at least "
              "3 x ar_order x ar_fit_interval_s)", low=1e-3, read_only=True),
    ParamSpec("ar_fit_interval_s", _AR.ar_fit_interval_s, "ar: sampling interval of the AR "
              "model [s]", low=1e-3, read_only=True),
    ParamSpec("ar_refit_interval_s", _AR.ar_refit_interval_s, "ar: the model is refitted at "
              "every multiple of this time [s]", low=1e-3, read_only=True),
    ParamSpec("ar_ridge", _AR.ar_ridge, "ar: ridge term of the fit, relative to the mean "
              "diagonal of the normal equations", low=1e-300, high=1.0, read_only=True),
    ParamSpec("publish_ahead", True, "on the state of t_k also publish the forecast of "
              "t_(k+1), so that it is waiting at the MPC when the plant gets there (saves a "
              "message hop per step in lockstep); the content is the same either way.  Not "
              "with forecast ar: a causal forecast of t_(k+1) needs d(t_(k+1)), so the state "
              "of t_k is answered with the forecast of t_k only", read_only=True),
    ParamSpec("state_topic", itf.TOPIC_STATE, f"the instants to answer: {itf.TOPIC_STATE} "
              f"(the plant's) or {itf.TOPIC_ESTIMATE} (the estimator's; the ar forecast then "
              "fits on the estimated excitation)",
              choices=(itf.TOPIC_STATE, itf.TOPIC_ESTIMATE), read_only=True),
    ParamSpec("status_every", 20, "publish wave/status every this many instants", low=1),
    FINAL_STEP,
    ParamSpec("min_forecast_subscribers", 0, "answer instants only once wave/forecast has "
              "this many matched subscribers (the MPC, a recorder; at most 10 s after the "
              "start): a forecast sent before discovery has matched a reader is lost, and the "
              "loop then waits for the plant's state resend", low=0, high=100,
              read_only=True),
)

#: Longest wait for ``min_forecast_subscribers`` after the start [s].
READERS_WAIT_S = 10.0
#: Period at which the node looks for new forecast readers [s, steady clock].
NEW_READERS_PERIOD_S = 0.1


class WaveNode(Node):
    """Excitation and forecast publisher, driven by the plant's sampling instants."""

    def __init__(self, **kwargs) -> None:
        super().__init__("wave", **kwargs)
        self._specs = declare_all(self, PARAMS)
        self._final_step = int(self.get_parameter("final_step").value)  # read-only
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        prefix = get("topic_prefix")
        self._step = float(get("step_s"))
        horizon = float(get("horizon_s"))
        n = horizon / self._step
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"horizon_s = {horizon!r}: expected a multiple of step_s "
                             f"({self._step!r})")
        self._n = int(round(n))
        self._t0 = float(get("t0"))
        params = load_params(get("params_file") or None)
        spec = wave_spec_from(self, forecast=get("forecast"),
                              forecast_error=get("forecast_error"),
                              forecast_seed=get("forecast_seed"),
                              **{field: get(field) for field in AR_FIELDS.values()})
        self._source = make_wave_source(spec, params)
        self._estimated = get("state_topic") == itf.TOPIC_ESTIMATE
        # the estimated excitation, where the causal forecast fits on it
        self._received = ReceivedExcitation(self._t0, self._step) \
            if self._estimated and spec.forecast == "ar" else None
        self._forecaster = make_forecaster(
            spec, self._received if self._received is not None else self._source,
            t_start_s=self._t0)
        self._forecast_model = spec.forecast
        # The forecasts published, scored once their truth is known (wave/status).
        self._skill = SkillTracker(self._step, self._n,
                                   band_edges_s=band_edges_for(self._n * self._step))
        self._skill_k = -1  # last instant fed to the tracker
        self._sea = spec.label  # named in wave/status, so that a recording says which sea
        # The generated sea's state (Hs, Tp) at the last instant answered, in wave/status.
        self._sea_state = getattr(self._source, "sea_state", None)
        self._status_t = self._t0
        self.add_on_set_parameters_callback(lambda ps: check_change(self._specs, ps))
        self._pub_forecast = self.create_publisher(
            JointTrajectory, itf.topic(prefix, itf.TOPIC_FORECAST), itf.STREAM)
        self._pub_excitation = self.create_publisher(
            WrenchStamped, itf.topic(prefix, itf.TOPIC_EXCITATION), itf.STREAM)
        self._pub_status = self.create_publisher(
            DiagnosticArray, itf.topic(prefix, itf.TOPIC_WAVE_STATUS), itf.STATUS)
        self.create_subscription(JointState, itf.topic(prefix, get("state_topic")),
                                 self._on_state, itf.STREAM, raw=True)
        self.counters = {"forecasts_published": 0, "excitations_published": 0,
                         "states_received": 0, "states_dropped": 0, "out_of_record": 0}
        self._last_k = -1
        self._sent: set[int] = set()
        self._readers = 0
        # A causal forecast cannot be sent one instant early (it needs d(t_(k+1))).
        self._ahead = bool(get("publish_ahead")) and spec.forecast != "ar"
        self._min_readers = int(get("min_forecast_subscribers"))
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._readers_deadline_ns = (self._steady.now().nanoseconds
                                     + nanoseconds_from_seconds(READERS_WAIT_S))
        self._held_k: int | None = None  # an instant held back until the readers match
        if self._min_readers:
            self._readers_timer = self.create_timer(0.02, self._on_readers_tick,
                                                    clock=self._steady)
        self._diagnostics = NodeDiagnostics(
            self, "forecast", system_hardware_id(prefix), self._status_report,
            progress=lambda: self.counters["states_received"], waiting_for="plant state")
        # A status at the start: a reader of wave/status (transient local) that has it knows
        # that the status publisher has matched it.
        self._publish_status(nanoseconds_from_seconds(self._t0))
        # A reader that matches later (a restarted MPC) gets the current forecasts at once,
        # not only with the next state.
        self.create_timer(NEW_READERS_PERIOD_S, self._on_new_readers_tick, clock=self._steady)
        model = spec.forecast + (f" (error {spec.forecast_error:g})"
                                 if spec.forecast == "noisy" else "")
        self.get_logger().info(f"wave ready: {spec.label}, horizon {horizon} s, forecast "
                               f"{model}{', published ahead' if self._ahead else ''}")

    def _on_state(self, data: bytes) -> None:
        # Only the instant matters here: the stamp is read without decoding the state.
        self.counters["states_received"] += 1
        try:
            if self._received is not None:  # the estimate of t_k carries d(t_k)
                stamp_ns, values, _std = parse_estimate_bytes(data)
                k = step_index(stamp_ns, self._t0, self._step)
                self._received.add(k, float(values[6]))
            else:
                k = step_index(header_stamp_ns(data, JointState), self._t0, self._step)
        except (MessageError, OffGridError) as exc:
            self.counters["states_dropped"] += 1
            self.get_logger().warning(f"ignored state: {exc}", throttle_duration_sec=5.0)
            return
        if self._held_k is not None or not self._readers_matched():
            self._held_k = k if self._held_k is None else max(self._held_k, k)
            return
        self._answer(k)

    def _readers_matched(self) -> bool:
        """True once wave/forecast has ``min_forecast_subscribers`` (or the wait is over)."""
        if not self._min_readers:
            return True
        if self._pub_forecast.get_subscription_count() >= self._min_readers:
            self._min_readers = 0  # once: a reader that goes away later never holds the loop
            return True
        if self._steady.now().nanoseconds >= self._readers_deadline_ns:
            self.get_logger().warning(
                f"answering with {self._pub_forecast.get_subscription_count()} of "
                f"{self._min_readers} expected forecast subscribers after {READERS_WAIT_S:g} s")
            self._min_readers = 0
            return True
        return False

    def _on_readers_tick(self) -> None:
        if self._held_k is not None and self._readers_matched():
            k, self._held_k = self._held_k, None
            self._answer(k)
        if not self._min_readers:
            self._readers_timer.cancel()

    def _on_new_readers_tick(self) -> None:
        """Republish the forecasts of the current instant (and the one ahead) when a reader
        has matched since the last look."""
        readers = self._pub_forecast.get_subscription_count()
        new_reader = readers > self._readers
        self._readers = readers
        if new_reader and self._last_k >= 0 and self._held_k is None:
            if self._publish_forecast(self._last_k, ahead=False) and self._ahead:
                self._publish_forecast(self._last_k + 1, ahead=True)

    def _answer(self, k: int) -> None:
        """Forecast (and the one ahead), excitation and status of instant k."""
        # A repeated state (the plant resends when no plan came, or to a new reader) gets its
        # forecast again, and so does a new reader (e.g. a restarted MPC that missed the early
        # forecast); the one ahead too, which such a reader has not had either.  The reader
        # count alone cannot tell: a killed MPC's subscription may leave the graph between
        # two looks just as its successor's joins.
        readers = self._pub_forecast.get_subscription_count()
        new_reader = readers > self._readers
        self._readers = readers
        again = k == self._last_k or new_reader
        if k not in self._sent or again:
            if not self._publish_forecast(k, ahead=False):
                return
        if self._ahead and (k + 1 not in self._sent or again):
            self._publish_forecast(k + 1, ahead=True)
        if not self.context.ok():
            return
        t_k = self._t0 + k * self._step
        stamp_ns = nanoseconds_from_seconds(t_k)
        if self._pub_excitation.get_subscription_count():  # it only informs
            self._pub_excitation.publish(encode_wrench_stamped(
                stamp_ns, itf.FLAP_JOINT,
                torque=(0.0, self._true_excitation(t_k), 0.0)))
            self.counters["excitations_published"] += 1
        if k != self._last_k and (k % int(self.get_parameter("status_every").value) == 0
                                  or k == self._final_step):
            self._status_t = t_k
            self._publish_status(stamp_ns)
        self._last_k = k

    def _true_excitation(self, t_k: float) -> float:
        """d(t_k) of the sea (not the estimate the forecast may fit on)."""
        if self._received is not None:
            return float(np.asarray(self._source.excitation(np.array([t_k])))[0])
        return self._forecaster.true_excitation(t_k)

    def _status_report(self):
        values = {**self.counters, "sea": self._sea, "forecast": self._forecast_model,
                  "forecasts_scored": self._skill.n_scored, **skill_values(self._skill)}
        if self._sea_state is not None:
            hs, tp = self._sea_state(self._status_t)
            values.update(Hs_m=f"{float(hs):.6g}", Tp_s=f"{float(tp):.6g}")
        if not self.counters["states_received"]:
            return OK, "waiting for the first plant state", values
        return OK, "running", values

    def _publish_status(self, stamp_ns: int) -> None:
        self._pub_status.publish(status_bytes(stamp_ns, self._diagnostics.name,
                                              self._diagnostics.hardware_id,
                                              *self._status_report()))

    def _publish_forecast(self, k: int, ahead: bool) -> bool:
        """Publish the forecast stamped ``t_k``; False if the sea cannot serve it."""
        t_k = self._t0 + k * self._step
        try:
            forecast = self._forecaster.forecast(t_k, self._step, self._n)
        except WaveError as exc:
            if not ahead:  # an early forecast past the record's end is simply not sent
                self.counters["out_of_record"] += 1
                self.get_logger().error(f"no forecast for t = {t_k} s: {exc}",
                                        throttle_duration_sec=5.0)
            return False
        if not self.context.ok():
            return False  # shutting down (Ctrl-C while the forecast was computed)
        self._pub_forecast.publish(trajectory_bytes(
            nanoseconds_from_seconds(t_k), [itf.EXCITATION_JOINT], self._step, forecast,
            field="effort"))
        self.counters["forecasts_published"] += 1
        if k > self._skill_k:  # each instant once, in order (a resend is the same forecast)
            self._skill.update(k * self._step, forecast)
            self._skill_k = k
        self._sent.add(k)
        self._sent.difference_update([j for j in self._sent if j < k - 4])
        return True


class ReceivedExcitation:
    """The excitation estimates received with the estimator's instants, as an excitation
    source (what the causal forecast fits on when an estimator runs).

    ``excitation(t)`` is exactly the estimate received for the instant t is on (within the
    time grid's tolerance of ``t0 + k step``), linear between received instants elsewhere,
    and 0 before any was received.  The AR fit grid lies on the MPC instants with an
    estimator (the scenario refuses otherwise), so the forecast reads only received values,
    the same numbers the offline loop's forecast reads from the estimator's history.
    """

    #: Relative tolerance (of a step) within which a time is an instant's.
    TOLERANCE = 1e-6

    def __init__(self, t0: float, step_s: float) -> None:
        self.t0, self.step_s = float(t0), float(step_s)
        self._values: dict[int, float] = {}
        self._k = np.empty(0, dtype=np.int64)
        self._d = np.empty(0)

    def add(self, k: int, d: float) -> None:
        """The estimate d [N m] of instant k (a repeated instant keeps its first value)."""
        if k in self._values:
            return
        self._values[k] = d
        keys = np.array(sorted(self._values), dtype=np.int64)
        self._k, self._d = keys, np.array([self._values[int(j)] for j in keys])

    @property
    def t_start(self) -> float:
        return self.t0

    @property
    def t_end(self) -> float:
        """The latest instant received [s]."""
        return self.t0 + int(self._k[-1]) * self.step_s if self._k.size else self.t0

    def excitation(self, t) -> np.ndarray:
        times = np.asarray(t, dtype=float)
        if not self._k.size:
            return np.zeros_like(times)
        position = (times - self.t0) / self.step_s
        nearest = np.rint(position).astype(np.int64)
        out = np.interp(times, self.t0 + self._k * self.step_s, self._d)
        at = np.minimum(np.searchsorted(self._k, nearest), self._k.size - 1)
        hit = (self._k[at] == nearest) & (np.abs(position - nearest) <= self.TOLERANCE)
        return np.where(hit, self._d[at], out)


def skill_values(tracker: SkillTracker) -> dict[str, str]:
    """Status values of the skill per lead band: ``skill_0-5s`` ... (``n/a`` until scored)."""
    return {f"skill_{label.replace(' ', '')}": (f"{value:.6g}" if math.isfinite(value)
                                                 else NOT_SCORED)
            for label, value in tracker.summary().items()}


def main(args=None) -> None:
    run_node(WaveNode, "wave", args, prog="degwec-wave", summary=__doc__, params=PARAMS)


if __name__ == "__main__":
    main()
