"""What a solve of an MPC controller takes and returns, shared by every controller
(:class:`degwec_mpc.controller.MpcController`, :class:`degwec_mpc.baseline.BaselineController`).

Public API
----------
MpcSolution
    Input plan ``u[0..N]`` [kV^2], predicted extended states, solver statistics.
check_solve_inputs(x0, u0, forecast, weights, n, u_max) -> (x0, u0, forecast, weights)
    The validated arguments of a solve; a clear ``ValueError`` for a bad one.
SOLVER_SUCCESS
    Return statuses that count as a usable solution.
"""

from __future__ import annotations

import numpy as np

from degwec_plant.params import N_STATE

__all__ = ["MpcSolution", "SOLVER_SUCCESS", "check_solve_inputs"]

#: Return statuses that count as a usable solution (IPOPT, fatrop).
SOLVER_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "SOLVER_RET_SUCCESS")


class MpcSolution:
    """Result of one MPC solve.

    ``xi`` may be given as a zero-argument callable: it is then evaluated on first access
    and kept.  The controller does so for the costs along the prediction (0.1 ms for N = 120
    with the compiled library, 0.4 ms without): the closed loop never reads them, and the MPC
    node reads them only after it has published the plan, while the plant integrates.
    """

    __slots__ = ("u", "_xi", "status", "success", "iterations", "solve_time_s", "objective",
                 "fallback", "retried_cold")

    def __init__(self, u: np.ndarray, xi, status: str, success: bool, iterations: int,
                 solve_time_s: float, objective: float, fallback: str = "",
                 retried_cold: bool = False) -> None:
        self.u = u
        """Input plan u[0..N] [kV^2]; u[0] is the input being applied at the plan's start."""
        self._xi = xi
        self.status = status
        """Solver return status (or the fallback's reason when the plan is not fresh)."""
        self.success = success
        self.iterations = iterations
        self.solve_time_s = solve_time_s
        self.objective = objective
        self.fallback = fallback
        """Empty for a fresh solution, ``"shifted"`` or ``"zero"`` for a fallback plan
        (:mod:`degwec_mpc.fallback`)."""
        self.retried_cold = retried_cold

    @property
    def xi(self) -> np.ndarray:
        """Predicted extended states, shape (N+1, 7); rows ``[theta, delta, z, Y1, Y2]``."""
        if callable(self._xi):
            self._xi = self._xi()
        return self._xi

    def __repr__(self) -> str:
        return (f"MpcSolution(status={self.status!r}, success={self.success}, iterations="
                f"{self.iterations}, solve_time_s={self.solve_time_s:.6f}, fallback="
                f"{self.fallback!r}, u[:3]={np.asarray(self.u)[:3].tolist()!r})")


def check_solve_inputs(x0, u0, forecast, weights, n: int, u_max: float):
    """Validated ``(x0[5], u0 clamped to [0, u_max], forecast[n+1], weights[2])`` of a solve.

    Raises ``ValueError`` naming the bad argument; shared by every controller.
    """
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    forecast = np.asarray(forecast, dtype=float).reshape(-1)
    w = np.asarray(weights, dtype=float).reshape(-1)
    # (array methods: a few microseconds less per check than the np.all/np.any functions)
    if x0.shape != (N_STATE,) or not np.isfinite(x0).all():
        raise ValueError(f"x0 = {x0.tolist()!r}: expected {N_STATE} finite values")
    if forecast.shape != (n + 1,) or not np.isfinite(forecast).all():
        raise ValueError(f"forecast has {forecast.size} samples: expected {n + 1} finite values")
    if w.shape != (2,) or not np.isfinite(w).all() or (w < 0).any():
        raise ValueError(f"weights = {w.tolist()!r}: expected two finite values >= 0")
    return x0, float(min(max(float(u0), 0.0), u_max)), forecast, w
