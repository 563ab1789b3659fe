"""How good an estimate was: errors against the ground truth, for summaries and studies.

Public API
----------
EstimationScore
    Accumulates the excitation estimate against the true excitation (at the sensor
    samples) and the state estimate against the true state (at the MPC instants), both from
    ``score_after_s`` on, and the estimator's cost per step; :meth:`summary` gives the
    ``estimation`` block of a run's summary.
SCORE_AFTER_S
    The settling time left out of the scores (60 s).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["EstimationScore", "SCORE_AFTER_S"]

#: Start of the scored part of a run, after the filter has settled [s from the run's start].
SCORE_AFTER_S = 60.0


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values * values))) if values.size else math.nan


class EstimationScore:
    """Errors of one run's estimates (see the module docstring)."""

    def __init__(self, t0: float, score_after_s: float = SCORE_AFTER_S) -> None:
        self.t_from = float(t0) + float(score_after_s)
        self._d_hat: list[np.ndarray] = []
        self._d_true: list[np.ndarray] = []
        self._x_hat: list[np.ndarray] = []
        self._x_true: list[np.ndarray] = []
        self._cost_ms: list[float] = []
        self.invalid_steps = 0
        """MPC instants at which the estimate was not valid (settling after a restart)."""

    def add_excitation(self, t: np.ndarray, d_hat: np.ndarray, d_true: np.ndarray) -> None:
        """Excitation estimates [N m] at times ``t`` [s] and the true values there."""
        keep = np.asarray(t) >= self.t_from - 1e-9
        if keep.any():
            self._d_hat.append(np.asarray(d_hat, dtype=float)[keep])
            self._d_true.append(np.asarray(d_true, dtype=float)[keep])

    def add_state(self, t: float, x_hat: np.ndarray, x_true: np.ndarray, valid: bool,
                  cost_s: float) -> None:
        """The state estimate at the MPC instant ``t`` [s], the true state, whether it was
        valid, and the wall time the estimator took for the period that led to it [s]."""
        self._cost_ms.append(cost_s * 1e3)
        if not valid:
            self.invalid_steps += 1
        if t >= self.t_from - 1e-9:
            self._x_hat.append(np.asarray(x_hat, dtype=float))
            self._x_true.append(np.asarray(x_true, dtype=float))

    def summary(self, counters: dict[str, Any] | None = None) -> dict[str, Any]:
        """The ``estimation`` block: ``excitation_nrmse`` (rms(d̂ − d) / rms(d)),
        ``theta_rmse_rad``, ``delta_rmse_rad_s``, ``z_nrmse`` (each radiation state's rms
        error over its rms), ``cost_ms`` (median, p95, max per step), ``invalid_steps`` and
        the estimator's ``counters``."""
        out: dict[str, Any] = {"scored_from_s": self.t_from}
        if self._d_hat:
            d_hat, d_true = np.concatenate(self._d_hat), np.concatenate(self._d_true)
            out["excitation_nrmse"] = _rms(d_hat - d_true) / _rms(d_true)
        else:
            out["excitation_nrmse"] = None
        if self._x_hat:
            xh, xt = np.array(self._x_hat), np.array(self._x_true)
            err = xh - xt
            out["theta_rmse_rad"] = _rms(err[:, 0])
            out["delta_rmse_rad_s"] = _rms(err[:, 1])
            out["z_nrmse"] = [_rms(err[:, j]) / _rms(xt[:, j]) for j in range(2, xt.shape[1])]
        else:
            out.update(theta_rmse_rad=None, delta_rmse_rad_s=None, z_nrmse=None)
        cost = np.asarray(self._cost_ms)
        out["cost_ms"] = ({"median": float(np.median(cost)), "p95": float(np.percentile(cost, 95)),
                           "max": float(cost.max())} if cost.size else None)
        out["invalid_steps"] = int(self.invalid_steps)
        if counters:
            out.update({k: v for k, v in counters.items()})
        return out
