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

Why: on a stationary sea a constant weight (a constant Lagrange multiplier of the damage
budget) is optimal when the future is known, so the rule should settle on one index and stay
there, and only move when the sea's damage rate is really different from what the budget
allows.  ``r*`` re-plans the whole remaining budget at every evaluation (an overspend or an
underspend so far is spread over the time that is left, which makes the law integrate its
error).  The damage comes in bursts (wave groups, and more of them at a high index), so a
rate over one interval says little: the default window is 1000 s (2000 steps), and
the conversion by ``g`` makes such a long window usable (without it the window would answer
an index change for as long as the old index is in it).  Rounding gives a dead band of
``+-0.5 / K`` in ``ln(r* / r)``.  With ``K = 1 / g`` (about 2.2) one evaluation would correct
a rate error fully; ``K = 1.5`` corrects about two thirds, which averages the noise of the
estimate.  The aim ``a = 0.97`` keeps the end in the middle of the accepted band
``[0.9, 1.03] J_d``.

Gains (defaults): ``a = 0.97``, ``K = 1.5``, ``s = 2``, ``W = 2000`` steps, ``g = 0.45``,
``q = 8``, ``T_min = 300`` s.
``g`` is measured: fixed-index runs on the generated sea of seed 1 (3000 s, nominal plant)
give J2 = 0.134 at index 8 and 0.456 at index 11, ``ln(0.456 / 0.134) / 3 = 0.41``; the
fixed-weight front of the published record of seed 1 gives 0.43-0.57 per index step.  The
window, the clip and the gain were tuned on the generated seas of seeds 1 and 2 only (J_d
0.3 and 0.5, t_bd = 3000 s, evaluation every 25 s, initial index 6): a window of 200 steps
ended at 0.97-1.08 J_d, 2000 steps at 0.97-1.00, 6000 steps at 0.96-0.99; with
``T_min = 300`` s (found on seed 3, where the rule rushed an underspent budget into a late
storm: 1.45 J_d) 2000 steps end at 0.97-0.99 and 6000 steps at 0.94-0.98, and on seed 4
(not used for tuning) 2000 steps end at 0.98-1.01, 6000 steps at 0.79-0.86 (an early storm
that the whole-run window remembers).  A prior that pretends the initial index spends the
budget evenly (tried against the quick climb of the first minutes) made the end worse
(0.96-1.04) and was dropped.

``q`` is measured as well: fixed-index runs (indices 8 and 11, 1500 s, seed 2, nominal
plant) on seven constant sea states with Hs 0.25-0.5 m and Tp 9.5-12.5 s give
``ln J2 = c + 0.42 i + 8.1 ln Hs + 0.7 ln Tp`` (residuals within +-0.43) for the six states
with noticeable damage; the peak period adds little there, so only Hs is used.  The damage
is steep in Hs (at Tp 11.66 s: 0.0017, 0.048 and 0.29 at index 8 for Hs 0.25, 0.35 and
0.45 m), so without the conversion a window that holds a calm spell reports a rate far below
that of a sea that has risen since, and one that holds a rough spell a rate far above that
of a sea that has calmed.  The seventh state, a short-period calm (Hs 0.25 m, Tp 9.5 s), has
600 times less damage than the same height at 11.66 s, far below the fit: converted from
such a calm, a rate is still too low, one reason for ``i_max`` below.  On seed 1 with the
schedules of ``bench/seas/`` and ``config/seas/`` (``i_max`` = 15) the conversion moved the
end from 0.64/0.60 to 0.76/0.71 J_d after a drop of the sea (J_d 0.3/0.5) and from
0.96 to 0.99-1.00 with two rough spells, kept the storm and the rising sea in the band, and
did not change the climb below.  The sea state is an input of the rule, the significant wave
height of the sea state at each step (a wave buoy's reading; the simulated plant reports its
sea's, see ``plant/costs``).

``i_max`` keeps the rule off the largest energy weight, where the damage comes in bursts
that no rate measured over a window foresees: on the paper's sea (the fixed-weight fronts of
the generated seeds 1 and 3) the largest damage within one 25 s evaluation interval is
0.29-0.30 at index 15, 0.19-0.20 at 14, 0.12-0.16 at 13 and 0.08-0.10 at 12, while index 15
harvests 0.6 % more than 14 for 1.6 times the damage.  A calm sea (no damage) raises the
index to the top, and a sea that then rises meets the device there: on a calm of 1200 s
that climbs to Hs 0.45 m (``bench/seas/check_climb.csv``) one interval at index 15 cost
0.34, and the run ended at 1.18 J_d for J_d = 0.3.  ``i_max`` = 12, 13 and 14 were compared
on those schedules and on the stationary seeds 1-5 (docs/experiments.md): 12 underspends
where the budget can only be spent at a high index between rough spells (0.63-0.84 J_d),
14 ended every one of those runs at or below 1.03 J_d.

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
