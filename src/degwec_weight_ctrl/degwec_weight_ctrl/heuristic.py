"""Weight-index heuristic: steer the accumulated DEG damage to a budget at a target time.

This is the pure numerical core of the ``weight_ctrl`` supervisor (no rclpy import).  It
implements the rule of the paper's section "Adaptive weight selection" with the details of the
public example (reference README):

* ``n_w`` weights ``w = linspace(w_min, w_max, n_w)``; the 1-based index ``i`` selects
  ``(w1, w2) = (w_i, 1 - w_i)``, so a LOWER index puts MORE weight on damage.  (The paper's
  text orders the set by increasing damage weight but still decreases the index when the
  damage runs ahead; the public example, followed here, orders it by increasing energy
  weight, which makes "decrease the index" mean "protect the DEG".)
* At MPC step ``k`` (time ``t_k``) the controller receives the accumulated damage
  ``J2(t_k)`` and the input applied over the period that ended at ``t_k``.  At an evaluation
  (``k > 0`` and ``k % N_p == 0``)::

      rate       = (J2(t_k) - J2(t_{k - N_p})) / (N_p * step)           [1/s]
      prediction = J2(t_k) + rate * max(t_bd - t_k, 0)                  [-]

  - if the sum of the applied input over the last ``N_p`` samples (the periods that end at
    ``t_{k-N_p+1} .. t_k``) is below the activity threshold: no change;
  - else if ``prediction > J_d`` and ``i > 1``: ``i -= 1`` (allowed at every evaluation);
  - else if ``prediction < c_d * J_d`` and ``i < n_w`` and ``k % (2 N_p) == 0``: ``i += 1``.

  The new index applies to the MPC solve at the same step ``t_k``: the decision is taken with
  the costs of ``t_k`` before the MPC solves at ``t_k``.
* With adaptation off the index never changes (predictions are still computed for monitoring).

Differences from the public example script (``StochasticWaveMPCDamageController.m``), on
purpose: the example takes the damage difference over ``N_p - 1`` intervals but divides by
``N_p`` intervals, sums the activity over ``N_p - 1`` samples, uses the remaining time
``t_bd - t_k + step`` and applies the new weights only from the next solve on.  Here the
difference, the activity sum and the division all span the same ``N_p`` intervals, the
remaining time is ``t_bd - t_k`` (clipped at zero after the target time, so that the
prediction is then simply the current damage), and the decision applies at ``t_k``.

Robustness: when the sample at ``k - N_p`` is missing (a dropped message, a restart with a
short history, a longer interval set at run time) the rate is taken over the oldest sample
that is available inside the interval; with no earlier sample at all, the evaluation is
skipped and says so.  Evaluations happen only at steps that are multiples of ``N_p``; a missed
evaluation step is not made up later.

Public API
----------
WeightSet
    The discrete weight pairs; ``pair(index) -> (w1, w2)``.
WeightControllerConfig
    Frozen, validated settings (every bad value is refused with a message naming it).
WeightController
    The state machine: ``update(step_index, time_s, damage, u_applied) -> Decision``,
    ``may_change_at(step_index)``,
    ``snapshot() -> ControllerState`` and ``WeightController.from_state(config, state)``.
Decision, DamageSample, ControllerState
    Result of one update, one recorded sample, and a restorable snapshot.
replay(config, samples)
    Run a fresh controller over a recorded ``(k, t_k, J2, u)`` sequence.
load_config(path, node_name="weight_ctrl")
    Read the settings from a ROS parameter YAML file (``--ros-args --params-file``).
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import itertools
import math
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import yaml

from degwec_ros.timegrid import DEFAULT_STEP_S

__all__ = [
    "ACTION_DECREASE",
    "ACTION_HOLD",
    "ACTION_INCREASE",
    "ACTION_NONE",
    "ControllerState",
    "DamageSample",
    "Decision",
    "WeightController",
    "WeightControllerConfig",
    "WeightSet",
    "load_config",
    "replay",
]

#: Decision actions: no evaluation at this step / evaluated, index kept / index lowered
#: (more damage weight) / index raised (more energy weight).
ACTION_NONE = "none"
ACTION_HOLD = "hold"
ACTION_DECREASE = "decrease"
ACTION_INCREASE = "increase"


def is_integer(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(float(value)))


@dataclasses.dataclass(frozen=True)
class WeightSet:
    """The ``n_w`` discrete weight pairs ``(w1, w2) = (w_i, 1 - w_i)``, ``i = 1..n_w``.

    Parameters
    ----------
    values
        Energy weights ``w_i`` [-], strictly increasing, each in ``(0, 1)``, at least two.
        Index 1 (the smallest ``w1``) puts the most weight on damage.
    """

    values: tuple[float, ...]

    def __post_init__(self) -> None:
        values = tuple(float(v) for v in self.values)
        if len(values) < 2:
            raise ValueError(f"WeightSet needs at least 2 weights, got {len(values)}")
        for i, v in enumerate(values, start=1):
            if not (math.isfinite(v) and 0.0 < v < 1.0):
                raise ValueError(f"weight {i} must be in (0, 1), got {v!r}")
        if any(b <= a for a, b in itertools.pairwise(values)):
            raise ValueError(f"weights must be strictly increasing, got {values!r}")
        object.__setattr__(self, "values", values)

    @classmethod
    def linspace(cls, n_weights: int = 15, w_min: float = 0.05,
                 w_max: float = 0.95) -> WeightSet:
        """Evenly spaced energy weights ``linspace(w_min, w_max, n_weights)``.

        Raises
        ------
        ValueError
            If ``n_weights < 2`` or not ``0 < w_min < w_max < 1``.
        """
        if not is_integer(n_weights) or n_weights < 2:
            raise ValueError(f"n_weights must be an integer >= 2, got {n_weights!r}")
        if not (is_real(w_min) and is_real(w_max) and 0.0 < w_min < w_max < 1.0):
            raise ValueError(
                f"weights need 0 < w_min < w_max < 1, got w_min={w_min!r}, w_max={w_max!r}")
        return cls(tuple(np.linspace(float(w_min), float(w_max), int(n_weights)).tolist()))

    @property
    def n_weights(self) -> int:
        """Number of weight pairs ``n_w``."""
        return len(self.values)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def w1(self) -> np.ndarray:
        """Energy weights of all pairs, index ``i`` at position ``i - 1`` [-]."""
        return np.array(self.values)

    @property
    def w2(self) -> np.ndarray:
        """Damage weights ``1 - w1`` of all pairs [-]."""
        return 1.0 - np.array(self.values)

    def check_index(self, index: int) -> int:
        """Return ``index`` as int if it is a valid 1-based index, else raise ValueError."""
        if not is_integer(index) or not 1 <= index <= self.n_weights:
            raise ValueError(
                f"weight index must be an integer in 1..{self.n_weights}, got {index!r}")
        return int(index)

    def pair(self, index: int) -> tuple[float, float]:
        """Weights ``(w1, w2)`` of the 1-based ``index`` (energy weight, damage weight)."""
        w1 = self.values[self.check_index(index) - 1]
        return w1, 1.0 - w1


@dataclasses.dataclass(frozen=True)
class WeightControllerConfig:
    """Settings of the weight-index heuristic (validated on construction).

    Use :func:`dataclasses.replace` to derive a changed configuration; it is validated again.
    """

    n_weights: int = 15
    """Number of weight pairs ``n_w`` (>= 2)."""
    w_min: float = 0.05
    """Smallest energy weight ``w1`` (index 1, most damage weight) [-]."""
    w_max: float = 0.95
    """Largest energy weight ``w1`` (index ``n_w``, least damage weight) [-]."""
    initial_index: int = 6
    """Index at start, 1-based; in fixed mode the index used throughout."""
    eval_interval_steps: int = 50
    """``N_p``: MPC steps between evaluations (interval ``N_p * step_s`` seconds)."""
    step_s: float = DEFAULT_STEP_S
    """MPC step (sampling period) [s]."""
    damage_target: float = 0.35
    """``J_d``: damage budget to reach at the target time [-]."""
    target_time_s: float = 3000.0
    """``t_bd``: time at which the damage should reach ``J_d`` [s], on the same time axis
    as the ``time_s`` passed to :meth:`WeightController.update`."""
    c_d: float = 0.8
    """Increase band: the index is raised when the prediction is below ``c_d * J_d``."""
    activity_threshold_kV2: float = 50.0
    """No change when the applied input summed over the interval is below this [kV^2]."""
    increase_every_evaluations: int = 2
    """Raise the index only at steps that are multiples of this many intervals."""
    adaptive: bool = True
    """``False``: fixed index (adaptation off); predictions are still computed."""

    def __post_init__(self) -> None:
        WeightSet.linspace(self.n_weights, self.w_min, self.w_max)  # validates the set
        if not is_integer(self.initial_index) or not 1 <= self.initial_index <= self.n_weights:
            raise ValueError(f"initial_index must be an integer in 1..{self.n_weights} "
                             f"(n_weights), got {self.initial_index!r}")
        if not is_integer(self.eval_interval_steps) or self.eval_interval_steps < 1:
            raise ValueError(
                f"eval_interval_steps must be an integer >= 1, got {self.eval_interval_steps!r}")
        if not is_real(self.step_s) or self.step_s <= 0.0:
            raise ValueError(f"step_s must be a finite number > 0 [s], got {self.step_s!r}")
        if not is_real(self.damage_target) or self.damage_target <= 0.0:
            raise ValueError(
                f"damage_target must be a finite number > 0, got {self.damage_target!r}")
        if not is_real(self.target_time_s) or self.target_time_s <= 0.0:
            raise ValueError(
                f"target_time_s must be a finite number > 0 [s], got {self.target_time_s!r}")
        if not is_real(self.c_d) or not 0.0 <= self.c_d <= 1.0:
            raise ValueError(f"c_d must be a number in [0, 1], got {self.c_d!r}")
        if not is_real(self.activity_threshold_kV2) or self.activity_threshold_kV2 < 0.0:
            raise ValueError("activity_threshold_kV2 must be a finite number >= 0 [kV^2], "
                             f"got {self.activity_threshold_kV2!r}")
        if (not is_integer(self.increase_every_evaluations)
                or self.increase_every_evaluations < 1):
            raise ValueError("increase_every_evaluations must be an integer >= 1, "
                             f"got {self.increase_every_evaluations!r}")
        if not isinstance(self.adaptive, (bool, np.bool_)):
            # one exception type for every bad setting, so callers catch ValueError only
            raise ValueError(f"adaptive must be a bool, got {self.adaptive!r}")  # noqa: TRY004

    @property
    def weight_set(self) -> WeightSet:
        """The weight pairs ``linspace(w_min, w_max, n_weights)``."""
        return WeightSet.linspace(self.n_weights, self.w_min, self.w_max)

    @property
    def eval_interval_s(self) -> float:
        """Evaluation interval ``N_p * step_s`` [s]."""
        return self.eval_interval_steps * self.step_s

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> WeightControllerConfig:
        """Build from a mapping (e.g. parsed YAML); unknown keys are refused by name."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown weight controller setting(s) {unknown}; "
                             f"expected some of {sorted(names)}")
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping of all settings (inverse of :meth:`from_mapping`)."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class DamageSample:
    """One MPC step as seen by the controller."""

    step_index: int
    """MPC step ``k``."""
    time_s: float
    """Time ``t_k`` [s]."""
    damage: float
    """Accumulated damage ``J2(t_k)`` [-]."""
    u_applied_kV2: float
    """Input applied over the period ending at ``t_k`` (one sample) [kV^2]."""
    sea_hs_m: float = 0.0
    """Significant wave height of the sea state at ``t_k`` [m]; 0 = not known (the heuristic
    does not use it; the budget rule converts its measured damage rate with it)."""


@dataclasses.dataclass(frozen=True)
class Decision:
    """Outcome of :meth:`WeightController.update` for one step."""

    step_index: int
    """MPC step ``k`` the decision belongs to (applies to the solve at ``t_k``)."""
    time_s: float
    """Time ``t_k`` [s]."""
    index: int
    """Weight index to use from ``t_k`` on (1-based)."""
    previous_index: int
    """Index before this update."""
    w1: float
    """Energy weight of ``index`` [-]."""
    w2: float
    """Damage weight of ``index`` [-]."""
    evaluated: bool
    """True at evaluation steps where a prediction was made."""
    action: str
    """One of ``"none"`` (no evaluation), ``"hold"``, ``"decrease"``, ``"increase"``."""
    reason: str
    """Human-readable explanation, e.g. ``"decrease: predicted 0.41 > J_d 0.35"``."""
    predicted_damage: float = math.nan
    """Predicted damage at the target time [-] (NaN when not evaluated)."""
    damage_rate_per_s: float = math.nan
    """Damage rate over the last interval [1/s] (NaN when not evaluated)."""
    activity_kV2: float = math.nan
    """Applied input summed over the last interval [kV^2] (NaN when not evaluated)."""

    @property
    def changed(self) -> bool:
        """True if the index changed at this step."""
        return self.index != self.previous_index


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """Restorable state of a :class:`WeightController` (index and recent damage history)."""

    index: int
    """Current weight index (1-based)."""
    samples: tuple[DamageSample, ...] = ()
    """Recent samples, oldest first (at most ``N_p + 1`` are needed)."""
    evaluations: int = 0
    """Evaluations made so far."""
    changes: int = 0
    """Index changes made so far."""

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-friendly mapping (inverse of :meth:`from_dict`)."""
        return {
            "index": int(self.index),
            "evaluations": int(self.evaluations),
            "changes": int(self.changes),
            "samples": [[s.step_index, s.time_s, s.damage, s.u_applied_kV2, s.sea_hs_m]
                        for s in self.samples],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ControllerState:
        """Parse :meth:`to_dict` output; raises ValueError naming a malformed entry.

        A sample is ``[k, t, J2, u]`` or ``[k, t, J2, u, Hs]`` (states saved before the sea
        state was an input have no Hs: 0, not known)."""
        try:
            samples = tuple(_sample_from_list(row) for row in data.get("samples", ()))
            return cls(index=int(data["index"]), samples=samples,
                       evaluations=int(data.get("evaluations", 0)),
                       changes=int(data.get("changes", 0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed weight controller state {dict(data)!r}: {exc}") from exc


def _sample_from_list(row) -> DamageSample:
    values = list(row)
    if len(values) not in (4, 5):
        raise ValueError(f"sample {values!r}: expected [k, t_s, J2, u_kV2] or "
                         "[k, t_s, J2, u_kV2, Hs_m]")
    k, t, j2, u, *hs = values
    return DamageSample(int(k), float(t), float(j2), float(u), float(hs[0]) if hs else 0.0)


class WeightController:
    """The weight-index state machine over (step, time, damage, applied input).

    Parameters
    ----------
    config
        Settings; defaults to :class:`WeightControllerConfig` ``()``.

    Examples
    --------
    >>> ctrl = WeightController(WeightControllerConfig(eval_interval_steps=2, step_s=1.0,
    ...                                                target_time_s=100.0))
    >>> [ctrl.update(k, float(k), 0.01 * k, 100.0).index for k in range(5)]
    [6, 6, 5, 5, 4]
    """

    def __init__(self, config: WeightControllerConfig | None = None) -> None:
        self._config = config if config is not None else WeightControllerConfig()
        self._weight_set = self._config.weight_set
        self._index = self._config.initial_index
        self._samples: collections.deque[DamageSample] = collections.deque(
            maxlen=self._config.eval_interval_steps + 1)
        self._evaluations = 0
        self._changes = 0
        self._last_decision: Decision | None = None

    # ------------------------------------------------------------------ state access
    @property
    def config(self) -> WeightControllerConfig:
        """Current settings."""
        return self._config

    @property
    def weight_set(self) -> WeightSet:
        """The weight pairs."""
        return self._weight_set

    @property
    def index(self) -> int:
        """Current weight index (1-based)."""
        return self._index

    @property
    def weights(self) -> tuple[float, float]:
        """Current ``(w1, w2)``."""
        return self._weight_set.pair(self._index)

    @property
    def history(self) -> tuple[DamageSample, ...]:
        """Recent samples, oldest first (the last ``N_p + 1`` steps)."""
        return tuple(self._samples)

    @property
    def evaluations(self) -> int:
        """Number of evaluations made (steps where a prediction was computed)."""
        return self._evaluations

    @property
    def changes(self) -> int:
        """Number of index changes made."""
        return self._changes

    @property
    def last_decision(self) -> Decision | None:
        """The most recent :class:`Decision` (None before the first update)."""
        return self._last_decision

    @property
    def last_step_index(self) -> int | None:
        """Step index of the most recent sample (None before the first update)."""
        return self._samples[-1].step_index if self._samples else None

    def snapshot(self) -> ControllerState:
        """State from which :meth:`from_state` continues exactly where this one stands."""
        return ControllerState(index=self._index, samples=tuple(self._samples),
                               evaluations=self._evaluations, changes=self._changes)

    @classmethod
    def from_state(cls, config: WeightControllerConfig,
                   state: ControllerState) -> WeightController:
        """A controller that takes over from a recorded ``state`` (not from scratch).

        Raises
        ------
        ValueError
            If the recorded index does not exist in ``config``'s weight set or the recorded
            samples are not in strictly increasing step order.
        """
        ctrl = cls(config)
        ctrl._index = ctrl._weight_set.check_index(state.index)
        steps = [s.step_index for s in state.samples]
        if any(b <= a for a, b in itertools.pairwise(steps)):
            raise ValueError(f"recorded samples must have increasing step indices, got {steps}")
        ctrl._samples.extend(state.samples)
        ctrl._evaluations = int(state.evaluations)
        ctrl._changes = int(state.changes)
        return ctrl

    def reconfigure(self, config: WeightControllerConfig) -> None:
        """Switch to new settings at run time, keeping index (clipped) and history.

        ``initial_index`` of the new settings is ignored (the current index is kept); the
        index is clipped into ``1..n_weights`` if the weight set shrank.
        """
        self._config = config
        self._weight_set = config.weight_set
        self._index = min(max(self._index, 1), config.n_weights)
        self._samples = collections.deque(self._samples, maxlen=config.eval_interval_steps + 1)

    def may_change_at(self, step_index: int) -> bool:
        """True if :meth:`update` at ``step_index`` could change the index.

        Only evaluation steps (``k > 0``, ``k % N_p == 0``) of an adaptive controller can;
        at every other step the index of the step before holds, so the weights of such a
        step are known one step ahead (the supervisor node announces them early).
        """
        cfg = self._config
        return (cfg.adaptive and step_index > 0
                and step_index % cfg.eval_interval_steps == 0)

    # ------------------------------------------------------------------ the rule
    def update(self, step_index: int, time_s: float, damage: float,
               u_applied: float, sea_hs_m: float = 0.0) -> Decision:
        """Record MPC step ``k`` and decide the index for the solve at ``t_k``.

        Parameters
        ----------
        step_index
            ``k`` >= 0, strictly increasing from call to call (gaps are allowed).
        time_s
            ``t_k`` [s], same time axis as ``target_time_s``.
        damage
            Accumulated damage ``J2(t_k)`` [-].
        u_applied
            Input applied over the period that ended at ``t_k`` (one sample) [kV^2].
        sea_hs_m
            Significant wave height of the sea state at ``t_k`` [m], >= 0; 0 = not known.
            Recorded with the sample; the heuristic does not use it.

        Returns
        -------
        Decision
            Index and weights to use from ``t_k`` on, with the reason.

        Raises
        ------
        ValueError
            For a negative or non-increasing ``step_index`` or a non-finite value; the
            controller state is unchanged then.
        """
        if not is_integer(step_index) or step_index < 0:
            raise ValueError(f"step_index must be an integer >= 0, got {step_index!r}")
        last = self.last_step_index
        if last is not None and step_index <= last:
            raise ValueError(
                f"step_index must increase, got {step_index} after {last}")
        for name, value in (("time_s", time_s), ("damage", damage), ("u_applied", u_applied)):
            if not is_real(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if not is_real(sea_hs_m) or sea_hs_m < 0.0:
            raise ValueError(f"sea_hs_m must be a finite number >= 0 [m] (0 = not known), "
                             f"got {sea_hs_m!r}")
        sample = DamageSample(int(step_index), float(time_s), float(damage), float(u_applied),
                              float(sea_hs_m))
        self._samples.append(sample)
        decision = self._decide(sample)
        if decision.changed:
            self._changes += 1
        self._index = decision.index
        self._last_decision = decision
        return decision

    def _decision(self, now: DamageSample, index: int, action: str, reason: str,
                  evaluated: bool = False, **numbers: float) -> Decision:
        """The :class:`Decision` of step ``now`` that moves the current index to ``index``."""
        w1, w2 = self._weight_set.pair(index)
        return Decision(step_index=now.step_index, time_s=now.time_s, index=index,
                        previous_index=self._index, w1=w1, w2=w2, evaluated=evaluated,
                        action=action, reason=reason, **numbers)

    def _no_evaluation(self, now: DamageSample) -> Decision | None:
        """The decision of a step that is not an evaluation step (None at one)."""
        k, n_p = now.step_index, self._config.eval_interval_steps
        if k == 0 or k % n_p != 0:
            return self._decision(now, self._index, ACTION_NONE,
                                  f"no evaluation at step {k} (every {n_p} steps)")
        return None

    def _decide(self, now: DamageSample) -> Decision:
        cfg = self._config
        n_p = cfg.eval_interval_steps
        k = now.step_index
        i = self._index

        result = functools.partial(self._decision, now)
        skipped = self._no_evaluation(now)
        if skipped is not None:
            return skipped

        window = [s for s in self._samples if k - n_p <= s.step_index < k]
        if not window:
            return result(i, ACTION_NONE,
                          f"skip: no damage history within the last {n_p} steps")
        reference = window[0]
        span_s = (k - reference.step_index) * cfg.step_s
        rate = (now.damage - reference.damage) / span_s
        remaining_s = max(cfg.target_time_s - now.time_s, 0.0)
        predicted = now.damage + rate * remaining_s
        activity = sum(s.u_applied_kV2 for s in self._samples
                       if k - n_p < s.step_index <= k)
        self._evaluations += 1
        numbers = {"predicted_damage": predicted, "damage_rate_per_s": rate,
                   "activity_kV2": activity}
        j_d = cfg.damage_target
        low = cfg.c_d * j_d
        increase_step = k % (cfg.increase_every_evaluations * n_p) == 0

        def hold(reason: str) -> Decision:
            return result(i, ACTION_HOLD, reason, True, **numbers)

        if not cfg.adaptive:
            return hold(f"hold: adaptation off (predicted {predicted:.4g}, J_d {j_d:.4g})")
        if activity < cfg.activity_threshold_kV2:
            return hold(f"hold: activity {activity:.4g} kV^2 < threshold "
                        f"{cfg.activity_threshold_kV2:.4g} kV^2")
        if predicted > j_d:
            if i > 1:
                return result(i - 1, ACTION_DECREASE,
                              f"decrease: predicted {predicted:.4g} > J_d {j_d:.4g}",
                              True, **numbers)
            return hold(f"hold: predicted {predicted:.4g} > J_d {j_d:.4g} "
                        "but index already 1")
        if predicted < low:
            if not increase_step:
                return hold(f"hold: predicted {predicted:.4g} < c_d*J_d {low:.4g}, "
                            f"increase only every {cfg.increase_every_evaluations} "
                            "evaluations")
            if i < cfg.n_weights:
                return result(i + 1, ACTION_INCREASE,
                              f"increase: predicted {predicted:.4g} < c_d*J_d {low:.4g}",
                              True, **numbers)
            return hold(f"hold: predicted {predicted:.4g} < c_d*J_d {low:.4g} "
                        f"but index already {cfg.n_weights}")
        return hold(f"hold: predicted {predicted:.4g} within [c_d*J_d {low:.4g}, "
                    f"J_d {j_d:.4g}]")


def replay(config: WeightControllerConfig,
           samples: Iterable[tuple[int, float, float, float]]) -> list[Decision]:
    """Run a fresh controller over ``(step_index, time_s, damage, u_applied)`` tuples."""
    ctrl = WeightController(config)
    return [ctrl.update(*s) for s in samples]


def load_config(path: str | os.PathLike[str], node_name: str = "weight_ctrl",
                config_type: type[WeightControllerConfig] = WeightControllerConfig,
                ) -> WeightControllerConfig:
    """Settings from a ROS 2 parameter YAML file, as the node would read them.

    The ``ros__parameters`` of the wildcard entry (``/**``) are merged with those of an entry
    for ``node_name`` (with or without a leading ``/``); keys that are not settings of the
    heuristic (``topic_prefix``, ``use_sim_time``, ...) are ignored, missing ones keep their
    defaults.  ``config_type`` (a subclass with more settings, e.g. the supervisor
    configuration of :mod:`.budget`) is the class built, with its fields.

    Raises
    ------
    ValueError
        If the file is not a ROS parameter file or a setting is invalid.
    """
    with open(path, encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: expected a mapping of node names to ros__parameters")
    merged: dict[str, Any] = {}
    for key in ("/**", node_name.lstrip("/"), "/" + node_name.lstrip("/")):
        entry = data.get(key)
        if entry is None:
            continue
        params = entry.get("ros__parameters") if isinstance(entry, Mapping) else None
        if not isinstance(params, Mapping):
            raise ValueError(f"{path}: entry {key!r} has no ros__parameters mapping")
        merged.update(params)
    names = {f.name for f in dataclasses.fields(config_type)}
    try:
        return config_type(**{k: v for k, v in merged.items() if k in names})
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
