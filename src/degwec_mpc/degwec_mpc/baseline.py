"""The straightforward transcription of the MPC: the benchmark's reference point.

Public API
----------
BaselineController
    Same interface as :class:`degwec_mpc.controller.MpcController` (``solve``, ``reset``,
    ``predict``, ``n``, ``solves``, ``failures``, ``build_time_s``), built the way the public
    example builds it: ``casadi.Opti`` with MX variables, the extended 7-state model (cost
    integrators as states), the RK4-FOH step written inline for every interval, ``u[0]`` and
    the initial state fixed by equality constraints, IPOPT with MUMPS.  From the second solve
    on, IPOPT starts from the previous primal and dual solution with ``warm_start_init_point``
    and the example's warm-start options.  A failed solve gives the zero plan, as the example
    does.
EXAMPLE_WARM_START_OPTIONS
    Those IPOPT options.

It is kept as the point every configuration of :mod:`degwec_mpc.bench` is compared with (the
product's default is :class:`~degwec_mpc.controller.MpcController`).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from degwec_mpc.config import MpcConfig
from degwec_mpc.solution import SOLVER_SUCCESS, MpcSolution, check_solve_inputs
from degwec_plant.model import N_EXTENDED, discrete_step_function, rk4_foh_step
from degwec_plant.params import N_STATE, ModelParams

__all__ = ["BaselineController", "EXAMPLE_WARM_START_OPTIONS"]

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


class BaselineController:
    """Opti/MX transcription with IPOPT + MUMPS and the example's warm start.

    Parameters
    ----------
    params : ModelParams
    config : MpcConfig
        Only ``horizon_s``, ``step_s``, ``tol``, ``max_iter``, ``max_cpu_time_s`` and
        ``warm_start`` are used.
    """

    def __init__(self, params: ModelParams, config: MpcConfig | None = None) -> None:
        self.params = params
        self.config = config or MpcConfig()
        self.n = self.config.n_intervals
        self.compile_time_s = 0.0
        self.library_path = ""
        self.codegen_active = "none"
        start = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - start
        self.solves = 0
        self.failures = 0
        self._warm = False
        self._step_cache: ca.Function | None = None

    def _ipopt_options(self, warm: bool) -> dict:
        cfg = self.config
        options = {"print_level": 0, "sb": "yes", "max_iter": int(cfg.max_iter), "tol": cfg.tol,
                   "max_cpu_time": cfg.max_cpu_time_s, "linear_solver": "mumps"}
        if warm:
            options.update(EXAMPLE_WARM_START_OPTIONS)
        return options

    def _build(self) -> None:
        n, p, dt = self.n, self.params, self.config.step_s
        opti = ca.Opti()
        X = opti.variable(N_EXTENDED, n + 1)
        U = opti.variable(n + 1)
        self._xi0 = opti.parameter(N_EXTENDED)
        self._u0 = opti.parameter()
        self._d = opti.parameter(n + 1)
        self._w = opti.parameter(2)
        opti.minimize(self._w[0] * X[N_STATE, n] + self._w[1] * X[N_STATE + 1, n])
        opti.subject_to(X[:, 0] == self._xi0)
        opti.subject_to(U[0] == self._u0)
        for k in range(n):
            nxt = rk4_foh_step(p, X[:, k], U[k], U[k + 1], self._d[k], self._d[k + 1], dt)
            opti.subject_to(X[:, k + 1] == nxt)
        opti.subject_to(opti.bounded(0.0, U, p.u_max))
        opti.solver("ipopt", {"print_time": False}, self._ipopt_options(False))
        self._opti, self._X, self._U = opti, X, U
        # Constraint order: X[:, 0] (7), U[0] (1), N gaps (7 each), N + 1 bounds.
        ng = N_EXTENDED + 1 + n * N_EXTENDED + n + 1
        shift = np.arange(ng)
        gaps = N_EXTENDED + 1
        shift[gaps:gaps + (n - 1) * N_EXTENDED] += N_EXTENDED
        bounds = gaps + n * N_EXTENDED
        shift[bounds:bounds + n] += 1
        self._shift_g = shift
        self._cold_x = None

    def reset(self) -> None:
        """Forget the warm start (the next solve is cold)."""
        if self._warm:
            self._opti.solver("ipopt", {"print_time": False}, self._ipopt_options(False))
            self._warm = False
        self._opti.set_initial(self._opti.x, 0.0)
        self._opti.set_initial(self._opti.lam_g, 0.0)

    def solve(self, x0, u0: float, forecast, weights) -> MpcSolution:
        """Solve Problem 2 from ``x0`` with ``u[0] = u0`` (see ``MpcController.solve``)."""
        x0, u0, forecast, w = check_solve_inputs(x0, u0, forecast, weights, self.n,
                                                 self.params.u_max)
        opti = self._opti
        start = time.perf_counter()
        xi0 = np.concatenate([x0, [0.0, 0.0]])
        opti.set_value(self._xi0, xi0)
        opti.set_value(self._u0, u0)
        opti.set_value(self._d, forecast)
        opti.set_value(self._w, w)
        if not self._warm:
            opti.set_initial(self._X, np.tile(xi0[:, None], (1, self.n + 1)))
            opti.set_initial(self._U, 0.0)
        sol = opti.solve_limited()
        stats = opti.stats()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success")) or status in SOLVER_SUCCESS
        u = np.asarray(sol.value(self._U), dtype=float).reshape(-1)
        xi = np.asarray(sol.value(self._X), dtype=float).T
        if success and self.config.warm_start:
            # Shift the previous solution by one interval (last interval repeated); the
            # integrators restart from zero.
            x_shift = np.hstack([xi[1:].T, xi[-1:].T])
            x_shift[N_STATE:, :] -= xi[1, N_STATE:][:, None]
            opti.set_initial(self._X, x_shift)
            opti.set_initial(self._U, np.r_[u[1:], u[-1]])
            lam_g = np.asarray(sol.value(opti.lam_g)).reshape(-1)
            opti.set_initial(opti.lam_g, lam_g[self._shift_g])
            if not self._warm:
                opti.solver("ipopt", {"print_time": False}, self._ipopt_options(True))
                self._warm = True
        elapsed = time.perf_counter() - start
        self.solves += 1
        iterations = int(stats.get("iter_count", 0))
        if not success or not np.all(np.isfinite(u)):
            self.failures += 1
            self.reset()
            u = np.zeros(self.n + 1)
            u[0] = u0
            return MpcSolution(u=u, xi=self.predict(x0, u, forecast), status=status,
                               success=False, iterations=iterations, solve_time_s=elapsed,
                               objective=float("nan"), fallback="zero")
        return MpcSolution(u=u, xi=xi, status=status, success=True, iterations=iterations,
                           solve_time_s=elapsed, objective=float(sol.value(opti.f)))

    def predict(self, x0, u, forecast) -> np.ndarray:
        """Simulate the prediction model over the horizon for a given input plan."""
        if self._step_cache is None:
            self._step_cache = discrete_step_function(self.params, self.config.step_s)
        xi = np.zeros((self.n + 1, N_EXTENDED))
        xi[0, :N_STATE] = x0
        for k in range(self.n):
            xi[k + 1] = np.asarray(self._step_cache(xi[k], u[k], u[k + 1], forecast[k],
                                                    forecast[k + 1])).reshape(-1)
        return xi
