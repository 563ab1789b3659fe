"""Discretised multi-objective OCP of the DEG-WEC (paper Problem 2) and its receding-horizon solver.

Public API
----------
MpcConfig
    Horizon, step and solver configuration (frozen, validated).
MpcController
    Builds the NLP once per configuration; :meth:`MpcController.solve` updates only the
    parameters (x0, u0, forecast, weights) and the warm start (shifted previous primal and
    dual solution) and returns an :class:`MpcSolution`.
MpcSolution
    Input plan ``u[0..N]`` [kV^2], predicted extended states, solver statistics.

The transcription is multiple shooting over the RK4-FOH step of :mod:`degwec_plant.model`:
decision variables ``u[1..N]`` and ``xi[1..N]``; ``u[0]`` is fixed to the input being applied;
``0 <= u <= u_max``; objective ``w1 * Upsilon_1[N] + w2 * Upsilon_2[N]``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from degwec_plant.model import N_EXTENDED, discrete_step_function
from degwec_plant.params import N_STATE, ModelParams

__all__ = ["MpcConfig", "MpcController", "MpcSolution", "SOLVER_SUCCESS"]

#: IPOPT return statuses that count as a usable solution.
SOLVER_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

#: IPOPT options of the public example's warm start (used from the second solve on).
EXAMPLE_WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-6,
    "warm_start_mult_bound_push": 1e-8,
    "warm_start_slack_bound_push": 1e-8,
    "warm_start_bound_push": 1e-6,
    "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_frac": 1e-8,
}


@dataclasses.dataclass(frozen=True)
class MpcConfig:
    """Configuration of the receding-horizon MOOCP."""

    horizon_s: float = 60.0
    """Prediction horizon N * step [s]."""
    step_s: float = 0.5
    """Discretisation step Delta of the OCP [s] (= sampling period, r = 1)."""
    max_iter: int = 3000
    """IPOPT iteration limit per solve."""
    max_cpu_time_s: float = 1e6
    """IPOPT wall-time limit per solve [s]."""
    tol: float = 1e-8
    """IPOPT convergence tolerance."""
    warm_start: bool = True
    """Shift the previous primal/dual solution and use IPOPT's warm-start options."""
    retry_cold: bool = True
    """After a failed warm-started solve, retry once from a cold start."""

    def __post_init__(self) -> None:
        for name in ("horizon_s", "step_s", "tol", "max_cpu_time_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        n = self.horizon_s / self.step_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(
                f"horizon_s = {self.horizon_s!r} with step_s = {self.step_s!r}: expected the "
                "horizon to be a positive integer multiple of the step")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter = {self.max_iter!r}: expected an integer >= 1")

    @property
    def n_intervals(self) -> int:
        """N = horizon / step."""
        return int(round(self.horizon_s / self.step_s))


@dataclasses.dataclass
class MpcSolution:
    """Result of one MPC solve."""

    u: np.ndarray
    """Input plan u[0..N] [kV^2]; u[0] is the input being applied at the plan's start."""
    xi: np.ndarray
    """Predicted extended states, shape (N+1, 7); rows ``[theta, delta, z, Y1, Y2]``."""
    status: str
    """Solver return status (or ``"fallback_*"`` when the plan is not a fresh solution)."""
    success: bool
    iterations: int
    solve_time_s: float
    objective: float
    fallback: str = ""
    """Empty for a fresh solution, ``"shifted"`` or ``"zero"`` for a fallback plan."""
    retried_cold: bool = False


class MpcController:
    """Receding-horizon MPC: the NLP is built once, each :meth:`solve` updates parameters.

    Parameters
    ----------
    params : ModelParams
    config : MpcConfig
    """

    def __init__(self, params: ModelParams, config: MpcConfig | None = None) -> None:
        self.params = params
        self.config = config or MpcConfig()
        self.n = self.config.n_intervals
        build_start = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - build_start
        self._previous: dict[str, np.ndarray] | None = None
        self.solves = 0
        self.failures = 0

    # -- construction -------------------------------------------------------------------
    def _build(self) -> None:
        n, p = self.n, self.params
        step = discrete_step_function(p, self.config.step_s)
        u_var = ca.SX.sym("u", n)
        x_var = ca.SX.sym("xi", N_EXTENDED, n)
        xi0 = ca.SX.sym("xi0", N_EXTENDED)
        u0 = ca.SX.sym("u0")
        d = ca.SX.sym("d", n + 1)
        w = ca.SX.sym("w", 2)
        u_all = ca.vertcat(u0, u_var)
        constraints = []
        prev = xi0
        for k in range(n):
            nxt = step(prev, u_all[k], u_all[k + 1], d[k], d[k + 1])
            constraints.append(nxt - x_var[:, k])
            prev = x_var[:, k]
        objective = w[0] * x_var[N_STATE, n - 1] + w[1] * x_var[N_STATE + 1, n - 1]
        # Decision vector ordered stage by stage: [u1, xi1, u2, xi2, ...].
        z = ca.vertcat(*[ca.vertcat(u_var[k], x_var[:, k]) for k in range(n)])
        nlp = {"x": z, "p": ca.vertcat(xi0, u0, d, w), "f": objective,
               "g": ca.vertcat(*constraints)}
        self._nz = z.shape[0]
        self._ng = n * N_EXTENDED
        self._lbz = np.full(self._nz, -np.inf)
        self._ubz = np.full(self._nz, np.inf)
        stride = 1 + N_EXTENDED
        self._u_idx = np.arange(n) * stride
        self._lbz[self._u_idx] = 0.0
        self._ubz[self._u_idx] = p.u_max
        self._x_idx = (np.arange(n) * stride)[:, None] + 1 + np.arange(N_EXTENDED)[None, :]
        base = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(self.config.max_iter), "ipopt.tol": self.config.tol,
            "ipopt.max_cpu_time": self.config.max_cpu_time_s,
        }
        self._cold = ca.nlpsol("mpc_cold", "ipopt", nlp, base)
        warm = dict(base)
        warm.update({"ipopt." + k: v for k, v in EXAMPLE_WARM_START_OPTIONS.items()})
        self._warm = ca.nlpsol("mpc_warm", "ipopt", nlp, warm) if self.config.warm_start \
            else self._cold

    # -- solving ------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start (the next solve is cold)."""
        self._previous = None

    def _initial_guess(self, x0: np.ndarray, u0: float) -> dict[str, np.ndarray]:
        prev = self._previous
        if prev is None or not self.config.warm_start:
            z = np.zeros(self._nz)
            z[self._x_idx] = np.concatenate([x0, [0.0, 0.0]])[None, :]
            z[self._u_idx] = 0.0
            return {"x0": z}
        return {"x0": prev["z_shift"], "lam_x0": prev["lam_x_shift"],
                "lam_g0": prev["lam_g_shift"]}

    def _shift(self, z: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray,
               xi_pred: np.ndarray) -> dict[str, np.ndarray]:
        stride = 1 + N_EXTENDED
        z_shift = np.concatenate([z[stride:], z[-stride:]])
        lam_x_shift = np.concatenate([lam_x[stride:], lam_x[-stride:]])
        lam_g_shift = np.concatenate([lam_g[N_EXTENDED:], lam_g[-N_EXTENDED:]])
        # Integrators restart from zero each solve: remove the first interval's increment.
        offsets = xi_pred[1, N_STATE:]
        for k in range(self.n):
            z_shift[self._x_idx[k, N_STATE:]] -= offsets
        return {"z_shift": z_shift, "lam_x_shift": lam_x_shift, "lam_g_shift": lam_g_shift}

    def solve(self, x0, u0: float, forecast, weights) -> MpcSolution:
        """Solve Problem 2 from flap state ``x0`` with ``u[0] = u0``.

        Parameters
        ----------
        x0 : array (5,)
            Current flap state ``[theta, delta, z1, z2, z3]``.
        u0 : float
            Input being applied at the current instant [kV^2].
        forecast : array (N+1,)
            Excitation torque at ``t0 + k step`` [N m], k = 0..N.
        weights : (w1, w2)
            Weights of J1 (energy) and J2 (damage).
        """
        x0 = np.asarray(x0, dtype=float).reshape(-1)
        forecast = np.asarray(forecast, dtype=float).reshape(-1)
        w = np.asarray(weights, dtype=float).reshape(-1)
        if x0.shape != (N_STATE,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 = {x0.tolist()!r}: expected {N_STATE} finite values")
        if forecast.shape != (self.n + 1,) or not np.all(np.isfinite(forecast)):
            raise ValueError(
                f"forecast has {forecast.size} samples: expected {self.n + 1} finite values")
        if w.shape != (2,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights = {w.tolist()!r}: expected two finite values >= 0")
        u0 = float(min(max(float(u0), 0.0), self.params.u_max))
        xi0 = np.concatenate([x0, [0.0, 0.0]])
        param = np.concatenate([xi0, [u0], forecast, w])
        warm = self._previous is not None and self.config.warm_start
        solver = self._warm if warm else self._cold
        start = time.perf_counter()
        result, stats = self._call(solver, param, self._initial_guess(x0, u0))
        retried = False
        if not stats["success"] and warm and self.config.retry_cold:
            retried = True
            result, stats = self._call(self._cold, param, self._initial_guess_cold(x0))
        elapsed = time.perf_counter() - start
        self.solves += 1
        if not stats["success"]:
            self.failures += 1
            return self._fallback(x0, u0, forecast, stats, elapsed, retried)
        z = np.asarray(result["x"]).reshape(-1)
        sol = self._unpack(z, xi0, u0)
        self._previous = self._shift(z, np.asarray(result["lam_x"]).reshape(-1),
                                     np.asarray(result["lam_g"]).reshape(-1), sol[1])
        return MpcSolution(u=sol[0], xi=sol[1], status=stats["return_status"], success=True,
                           iterations=int(stats.get("iter_count", 0)), solve_time_s=elapsed,
                           objective=float(result["f"]), retried_cold=retried)

    def _initial_guess_cold(self, x0: np.ndarray) -> dict[str, np.ndarray]:
        saved, self._previous = self._previous, None
        guess = self._initial_guess(x0, 0.0)
        self._previous = saved
        return guess

    def _call(self, solver, param: np.ndarray, guess: dict[str, Any]):
        result = solver(p=param, lbx=self._lbz, ubx=self._ubz, lbg=0.0, ubg=0.0, **guess)
        stats = dict(solver.stats())
        stats["success"] = bool(stats.get("success")) or \
            stats.get("return_status") in SOLVER_SUCCESS
        return result, stats

    def _unpack(self, z: np.ndarray, xi0: np.ndarray, u0: float):
        u = np.concatenate([[u0], z[self._u_idx]])
        xi = np.vstack([xi0[None, :], z[self._x_idx]])
        return u, xi

    def _fallback(self, x0, u0, forecast, stats, elapsed, retried) -> MpcSolution:
        """Shifted previous plan if there is one, else u = 0; predicted with the model."""
        status = str(stats.get("return_status", "unknown"))
        if self._previous is not None:
            z = self._previous["z_shift"]
            u = np.concatenate([[u0], z[self._u_idx]])
            kind = "shifted"
        else:
            u = np.zeros(self.n + 1)
            u[0] = u0
            kind = "zero"
        u = np.clip(u, 0.0, self.params.u_max)
        xi = self.predict(x0, u, forecast)
        # The next solve starts cleanly from a cold start.
        self._previous = None
        return MpcSolution(u=u, xi=xi, status=status, success=False,
                           iterations=int(stats.get("iter_count", 0)), solve_time_s=elapsed,
                           objective=float("nan"), fallback=kind, retried_cold=retried)

    def predict(self, x0, u, forecast) -> np.ndarray:
        """Simulate the prediction model over the horizon for a given input plan."""
        step = self._step_fn()
        xi = np.zeros((self.n + 1, N_EXTENDED))
        xi[0, :N_STATE] = x0
        for k in range(self.n):
            xi[k + 1] = np.asarray(step(xi[k], u[k], u[k + 1], forecast[k],
                                        forecast[k + 1])).reshape(-1)
        return xi

    def _step_fn(self) -> ca.Function:
        if not hasattr(self, "_step_cache"):
            self._step_cache = discrete_step_function(self.params, self.config.step_s)
        return self._step_cache
