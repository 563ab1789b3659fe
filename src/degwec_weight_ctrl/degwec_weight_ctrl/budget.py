"""Budget supervisor: spend the remaining damage budget over the remaining time.

A second rule for the ``weight_ctrl`` supervisor, next to the paper's heuristic
(:mod:`.heuristic`), selected with ``supervisor = "budget"``.  Pure core (no rclpy import).
It moves the same discrete weight index over the same weight set (so index histories, plots
and the fixed-weight front stay comparable) and evaluates at the same steps (``k > 0``,
``k % N_p == 0``), so the node announces the weights one step ahead exactly as with the
heuristic.

The law
-------
At an evaluation at ``t_k`` with accumulated damage ``J2``, aim ``a`` (``budget_aim``), gain
``K`` (``budget_gain``), clip ``s`` (``budget_max_step``), window ``W`` steps
(``budget_window_steps``) and sensitivity ``g`` (``budget_sensitivity``):

1. after the target time (``t_k >= t_bd``): hold;
2. budget spent (``J2 >= a J_d``): index 1 (the most damage weight);
3. applied input over the last ``N_p`` samples below the activity threshold (a calm sea, or
   the MPC not acting): hold, as the heuristic does;
4. else the damage rate the remaining budget allows,
   ``r* = (a J_d - J2) / max(t_bd - t_k, T_min)`` (``T_min``: ``budget_min_remaining_s``), is
   compared with the measured rate at the current index,

       r = sum_j dJ2_j / sum_j dt_j exp(g (i_j - i)) (H_j / H)^q
                                                        over the periods of the last W steps,

   where ``i_j`` is the index that was in force over period ``j`` and ``i`` the current one
   (``g = d ln(rate) / d index``: the window's damage is converted to the current index, so
   that a change made inside the window is not answered again by the next evaluation), and
   ``H_j``, ``H`` are the significant wave heights of the sea state at the end of period
   ``j`` and now, with ``q = d ln(rate) / d ln(Hs)`` (``budget_sea_exponent``): the window's
   damage is converted to the present sea as well, so that a calm part of the window does not
   hide a sea that has risen (the factor is 1 where a height is not known, 0, and on a
   stationary sea).  The index moves by ``round(K ln(r* / r))`` (halves away from zero)
   clipped to ``+-s`` and to ``1..n_w``; no damage at all in the window (``r = 0``) moves it
   up by ``s``.

Gains (defaults): ``a = 0.97``, ``K = 1.5``, ``s = 2``, ``W = 2000`` steps, ``g = 0.45``,
``q = 8``, ``T_min = 300`` s.  ``i_max`` (``budget_max_index``) keeps the rule off the largest
energy weights, where the damage comes in bursts that no rate measured over a window
foresees.  The sea state is an input of the rule: the significant wave height of the sea state
at each step (a wave buoy's reading; the simulated plant reports its sea's, see
``plant/costs``).  Why the law has this form, and the measurements and runs the gains come
from, are in ``docs/tuning_log.md``.

The settings are those of :class:`~.heuristic.WeightControllerConfig` plus ``supervisor``,
``t_start_s`` and the ``budget_*`` gains: :class:`SupervisorConfig` (the heuristic ignores the
additions, so one configuration serves both rules and the node).

Public API
----------
SUPERVISORS
    The rule names, ``("heuristic", "budget")``.
SupervisorConfig
    WeightControllerConfig + ``supervisor``, ``t_start_s`` and the budget law's gains.
BudgetController
    The budget rule (same interface as :class:`~.heuristic.WeightController`).
BudgetState
    ControllerState + the index in force at each recorded sample.
make_supervisor(config), supervisor_from_state(config, state), state_from_dict(data)
    The rule of ``config.supervisor``, fresh or restored.
load_config(path, node_name="weight_ctrl")
    Read a SupervisorConfig from a ROS parameter YAML file.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import itertools
import math
import os
from collections.abc import Mapping
from typing import Any

from degwec_weight_ctrl.heuristic import (
    ACTION_DECREASE,
    ACTION_HOLD,
    ACTION_INCREASE,
    ACTION_NONE,
    ControllerState,
    DamageSample,
    Decision,
    WeightController,
    WeightControllerConfig,
    is_integer,
    is_real,
)
from degwec_weight_ctrl.heuristic import load_config as _load_config

__all__ = [
    "SUPERVISORS",
    "BudgetController",
    "BudgetState",
    "SupervisorConfig",
    "load_config",
    "make_supervisor",
    "state_from_dict",
    "supervisor_from_state",
]

#: The supervisor rules: the paper's heuristic and the budget law of this module.
SUPERVISORS = ("heuristic", "budget")


@dataclasses.dataclass(frozen=True)
class SupervisorConfig(WeightControllerConfig):
    """Settings of either supervisor rule (validated on construction).

    The fields of :class:`~.heuristic.WeightControllerConfig` keep their meaning; the
    additions below are used by the budget rule only.
    """

    supervisor: str = "heuristic"
    """Rule: ``heuristic`` (the paper's) or ``budget`` (:class:`BudgetController`)."""
    t_start_s: float = 0.0
    """Time of step ``k = 0`` [s] (start of the budget line reported in the reasons)."""
    budget_aim: float = 0.97
    """``a``: the budget rule steers to ``a * J_d`` at ``t_bd`` [-]."""
    budget_gain: float = 1.5
    """``K``: index steps per unit of ``ln(r* / r)``."""
    budget_max_step: int = 2
    """``s``: largest index move per evaluation."""
    budget_window_steps: int = 2000
    """``W``: MPC steps over which the damage rate is measured (may exceed ``N_p``; the
    default is 1000 s at 0.5 s steps)."""
    budget_sensitivity: float = 0.45
    """``g = d ln(damage rate) / d index`` used to convert the window's damage to the
    current index; 0 = no conversion."""
    budget_sea_exponent: float = 8.0
    """``q = d ln(damage rate) / d ln(Hs)`` used to convert the window's damage to the
    present sea state; 0 = no conversion."""
    budget_max_index: int = 14
    """Highest index the rule moves to (clipped to ``n_weights``): the least damage weight it
    will use."""
    budget_min_remaining_s: float = 300.0
    """The allowed rate spreads the remaining budget over at least this time [s], so that an
    underspent budget is not rushed in the last minutes; 0 = the true remaining time."""

    def __post_init__(self) -> None:
        super().__post_init__()
        real, whole = is_real, is_integer
        checks = (
            ("supervisor", self.supervisor in SUPERVISORS,
             f"one of {', '.join(SUPERVISORS)}"),
            ("t_start_s", real(self.t_start_s), "a finite number [s]"),
            ("budget_aim", real(self.budget_aim) and 0.0 < self.budget_aim <= 1.5,
             "a number in (0, 1.5]"),
            ("budget_gain", real(self.budget_gain) and 0.0 < self.budget_gain <= 100.0,
             "a number in (0, 100]"),
            ("budget_max_step", whole(self.budget_max_step) and self.budget_max_step >= 1,
             "an integer >= 1"),
            ("budget_window_steps",
             whole(self.budget_window_steps) and self.budget_window_steps >= 1,
             "an integer >= 1"),
            ("budget_sensitivity",
             real(self.budget_sensitivity) and 0.0 <= self.budget_sensitivity <= 10.0,
             "a number in [0, 10]"),
            ("budget_sea_exponent",
             real(self.budget_sea_exponent) and 0.0 <= self.budget_sea_exponent <= 20.0,
             "a number in [0, 20]"),
            ("budget_max_index", whole(self.budget_max_index) and self.budget_max_index >= 1,
             "an integer >= 1"),
            ("budget_min_remaining_s",
             real(self.budget_min_remaining_s) and self.budget_min_remaining_s >= 0.0,
             "a finite number >= 0 [s]"),
        )
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"{name} must be {expected}, got {getattr(self, name)!r}")


@dataclasses.dataclass(frozen=True)
class BudgetState(ControllerState):
    """Restorable state of a :class:`BudgetController`: the heuristic's state plus the index
    in force over the period that ended at each sample (same order as ``samples``)."""

    indices: tuple[int, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-friendly mapping (inverse of :func:`state_from_dict`)."""
        return {**super().to_dict(), "indices": [int(i) for i in self.indices]}


def state_from_dict(data: Mapping[str, Any]) -> ControllerState:
    """Parse a saved state of either rule (``indices`` present: a :class:`BudgetState`).

    Raises
    ------
    ValueError
        Naming a malformed entry.
    """
    base = ControllerState.from_dict(data)
    if "indices" not in data:
        return base
    try:
        indices = tuple(int(i) for i in data["indices"])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"malformed weight controller state indices "
                         f"{data['indices']!r}: {exc}") from exc
    if len(indices) != len(base.samples):
        raise ValueError(f"weight controller state has {len(indices)} indices for "
                         f"{len(base.samples)} samples: expected one per sample")
    return BudgetState(index=base.index, samples=base.samples, evaluations=base.evaluations,
                       changes=base.changes, indices=indices)


def _round_half_away(x: float) -> int:
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


class BudgetController(WeightController):
    """The budget rule (module docstring) with the interface of
    :class:`~.heuristic.WeightController`: ``update``, ``may_change_at``, ``snapshot``,
    ``from_state``, ``reconfigure``, ``weight_set``, ``index`` ...

    Examples
    --------
    >>> cfg = SupervisorConfig(supervisor="budget", eval_interval_steps=2, step_s=1.0,
    ...                        damage_target=1.0, target_time_s=100.0, budget_window_steps=2)
    >>> ctrl = BudgetController(cfg)
    >>> [ctrl.update(k, float(k), 0.05 * k, 100.0).index for k in range(5)]
    [6, 6, 4, 4, 2]
    """

    def __init__(self, config: SupervisorConfig | None = None) -> None:
        config = config if config is not None else SupervisorConfig(supervisor="budget")
        if not isinstance(config, SupervisorConfig):
            raise ValueError(  # noqa: TRY004 (one exception type for every bad setting)
                f"BudgetController needs a SupervisorConfig, got {type(config).__name__}")
        super().__init__(config)
        self._samples = collections.deque(maxlen=self._history_length(config))
        self._indices: collections.deque[int] = collections.deque(
            maxlen=self._history_length(config))

    @staticmethod
    def _history_length(config: SupervisorConfig) -> int:
        return max(config.eval_interval_steps, config.budget_window_steps) + 1

    def snapshot(self) -> BudgetState:
        """State from which :meth:`from_state` continues exactly where this one stands."""
        return BudgetState(index=self._index, samples=tuple(self._samples),
                           evaluations=self._evaluations, changes=self._changes,
                           indices=tuple(self._indices))

    @classmethod
    def from_state(cls, config: SupervisorConfig, state: ControllerState) -> BudgetController:
        """A controller that takes over from a recorded ``state``; a plain ControllerState
        (no indices) counts its samples as taken at the recorded index.

        Raises
        ------
        ValueError
            As :meth:`~.heuristic.WeightController.from_state`, or if the indices do not
            match the samples.
        """
        ctrl = cls(config)
        ctrl._index = ctrl._weight_set.check_index(state.index)
        steps = [s.step_index for s in state.samples]
        if any(b <= a for a, b in itertools.pairwise(steps)):
            raise ValueError(f"recorded samples must have increasing step indices, got {steps}")
        indices = getattr(state, "indices", ()) or (ctrl._index,) * len(state.samples)
        if len(indices) != len(state.samples):
            raise ValueError(f"{len(indices)} recorded indices for {len(state.samples)} "
                             "samples: expected one per sample")
        for i in indices:
            ctrl._weight_set.check_index(i)
        ctrl._samples.extend(state.samples)
        ctrl._indices.extend(indices)
        ctrl._evaluations = int(state.evaluations)
        ctrl._changes = int(state.changes)
        return ctrl

    def reconfigure(self, config: SupervisorConfig) -> None:
        """Switch to new settings at run time, keeping index (clipped) and history."""
        if not isinstance(config, SupervisorConfig):
            raise ValueError(  # noqa: TRY004
                f"BudgetController needs a SupervisorConfig, got {type(config).__name__}")
        super().reconfigure(config)
        n = self._history_length(config)
        self._samples = collections.deque(self._samples, maxlen=n)
        self._indices = collections.deque(
            (min(i, config.n_weights) for i in self._indices), maxlen=n)

    def _converted_rate(self, pairs, sea_hs_m: float) -> float:
        """Damage over the periods of ``pairs`` per second at the current index and in the
        present sea state (significant wave height ``sea_hs_m``, 0 = not known)."""
        cfg: SupervisorConfig = self._config  # type: ignore[assignment]
        q = cfg.budget_sea_exponent if sea_hs_m > 0.0 else 0.0
        damage_sum = 0.0
        weighted_s = 0.0
        for (before, _), (after, index_in_force) in itertools.pairwise(pairs):
            damage_sum += after.damage - before.damage
            period_s = ((after.step_index - before.step_index) * cfg.step_s
                        * math.exp(cfg.budget_sensitivity * (index_in_force - self._index)))
            if q > 0.0 and after.sea_hs_m > 0.0 and after.sea_hs_m != sea_hs_m:
                period_s *= (after.sea_hs_m / sea_hs_m) ** q
            weighted_s += period_s
        return damage_sum / weighted_s

    def _decide(self, now: DamageSample) -> Decision:
        # The index in force over the period that ended at t_k: the one before this decision.
        self._indices.append(self._index)
        cfg: SupervisorConfig = self._config  # type: ignore[assignment]
        n_p = cfg.eval_interval_steps
        k = now.step_index
        i = self._index

        result = functools.partial(self._decision, now)
        skipped = self._no_evaluation(now)
        if skipped is not None:
            return skipped
        pairs = [(s, j) for s, j in zip(self._samples, self._indices, strict=True)
                 if k - cfg.budget_window_steps <= s.step_index <= k]
        if len(pairs) < 2:
            return result(i, ACTION_NONE, f"skip: no damage history within the last "
                                          f"{cfg.budget_window_steps} steps")
        rate = self._converted_rate(pairs, now.sea_hs_m)
        remaining_s = max(cfg.target_time_s - now.time_s, 0.0)
        predicted = now.damage + rate * remaining_s
        activity = sum(s.u_applied_kV2 for s in self._samples if k - n_p < s.step_index <= k)
        self._evaluations += 1
        numbers = {"predicted_damage": predicted, "damage_rate_per_s": rate,
                   "activity_kV2": activity}
        aim = cfg.budget_aim * cfg.damage_target

        def hold(reason: str) -> Decision:
            return result(i, ACTION_HOLD, reason, True, **numbers)

        def move(index: int, reason: str) -> Decision:
            # up to the highest index the rule uses (an index above it is only left downwards)
            top = max(min(cfg.n_weights, cfg.budget_max_index), i)
            capped = index > top and top < cfg.n_weights
            index = min(max(index, 1), top)
            if index == i:
                return hold(f"hold: {reason}, index already {i}"
                            + (" (budget_max_index)" if capped else ""))
            action = ACTION_DECREASE if index < i else ACTION_INCREASE
            return result(index, action, f"{action}: {reason}", True, **numbers)

        if not cfg.adaptive:
            return hold(f"hold: adaptation off (predicted {predicted:.4g}, aim {aim:.4g})")
        if remaining_s <= 0.0:
            return hold(f"hold: target time {cfg.target_time_s:g} s reached")
        if now.damage >= aim:
            return move(1, f"budget spent (J2 {now.damage:.4g} >= aim {aim:.4g})")
        if activity < cfg.activity_threshold_kV2:
            return hold(f"hold: activity {activity:.4g} kV^2 < threshold "
                        f"{cfg.activity_threshold_kV2:.4g} kV^2")
        allowed = (aim - now.damage) / max(remaining_s, cfg.budget_min_remaining_s)
        span_s = cfg.target_time_s - cfg.t_start_s  # > 0 here: t_start_s <= t_k < t_bd
        line = aim * (now.time_s - cfg.t_start_s) / span_s if span_s > 0.0 else aim
        where = f"J2 {now.damage:.4g} vs line {line:.4g}"
        if rate <= 0.0:
            return move(i + cfg.budget_max_step,
                        f"no damage in the window, allowed rate {allowed:.4g}/s ({where})")
        steps = _round_half_away(cfg.budget_gain * math.log(allowed / rate))
        steps = min(max(steps, -cfg.budget_max_step), cfg.budget_max_step)
        reason = f"rate {rate:.4g}/s vs allowed {allowed:.4g}/s ({where})"
        if steps == 0:
            return hold(f"hold: {reason}")
        return move(i + steps, reason)


def make_supervisor(config: WeightControllerConfig) -> WeightController:
    """The rule of ``config.supervisor`` (a plain WeightControllerConfig: the heuristic)."""
    if getattr(config, "supervisor", "heuristic") == "budget":
        return BudgetController(config)  # type: ignore[arg-type]
    return WeightController(config)


def supervisor_from_state(config: WeightControllerConfig,
                          state: ControllerState) -> WeightController:
    """The rule of ``config.supervisor``, taking over from ``state``."""
    if getattr(config, "supervisor", "heuristic") == "budget":
        return BudgetController.from_state(config, state)  # type: ignore[arg-type]
    return WeightController.from_state(config, state)


def load_config(path: str | os.PathLike[str],
                node_name: str = "weight_ctrl") -> SupervisorConfig:
    """Settings of either rule from a ROS 2 parameter YAML file, as the node reads them
    (:func:`~.heuristic.load_config` with the fields of :class:`SupervisorConfig`).

    Raises
    ------
    ValueError
        If the file is not a ROS parameter file or a setting is invalid.
    """
    return _load_config(path, node_name, config_type=SupervisorConfig)  # type: ignore[return-value]
