"""Discretised multi-objective OCP of the DEG-WEC (paper Problem 2) and its receding-horizon
solver.

Public API
----------
MpcConfig
    Horizon, step and solver configuration (frozen, validated).  Besides the horizon it selects
    the transcription (cost form, damage form, graph type, scaling), the NLP solver (fatrop,
    the default, or IPOPT) and how the NLP functions are evaluated (a compiled library cached
    across runs, the default; JIT compilation; or CasADi's virtual machine).
MpcController
    Builds the NLP once per configuration; :meth:`MpcController.solve` updates only the
    parameters (x0, u0, forecast, weights) and the warm start (shifted previous primal and
    dual solution) and returns an :class:`MpcSolution`.
MpcSolution
    Input plan ``u[0..N]`` [kV^2], predicted extended states, solver statistics.
CONFIGURATIONS
    Named configurations measured by the benchmark (:mod:`degwec_mpc.bench`).
cache_dir(), clear_cache()
    The directory of compiled NLP libraries (``$DEGWEC_CACHE_DIR`` or ``~/.cache/degwec``),
    and a way to empty it.
CODEGEN_COUNTERS
    Process-wide counts of libraries compiled and loaded from the cache.

Transcription
-------------
Multiple shooting over the RK4 step with first-order hold (:mod:`degwec_plant.model`), written
as a discrete OCP in stage-wise form: stage ``k`` holds the state ``X_k = [x_k, u_k]`` (the
first-order hold needs the previous input as an augmented state) and the control
``V_k = u_{k+1}``; the gap-closing constraint ``X_{k+1} = f(X_k, V_k, d_k, d_{k+1})`` comes
first in each stage, then the stage's path constraints (at stage 0 the initial condition
``X_0 = [x0, u0]``).  This layout is what fatrop's structure detection expects, and IPOPT
does not mind it.

Two cost forms with the same quadrature:

``"stage"`` (default)
    The RK4 increments of the two cost integrators are summed as stage costs; the state has
    the 5 flap states (+ u).
``"integrators"``
    The integrators ``Upsilon_1, Upsilon_2`` are states (7 + u) and the objective is
    ``w1 Upsilon_1[N] + w2 Upsilon_2[N]``, as in the public example.

Two damage forms: ``"max"`` uses ``max(u - u_th, 0)^p`` directly; ``"slack"`` introduces
``s >= 0, s >= u - u_th`` at every node and midpoint and costs ``s^p``; the minimisation drives
``s`` to ``max(u - u_th, 0)``, so the optimum is the same (exact), with smooth derivatives.
Measured on the check case the slack form needs about twice the iterations (the bound
``s >= 0`` is weakly active wherever ``u < u_th``, which slows the interior point down) and
fatrop fails on some steps with it, so ``"max"`` is the default.

Derivatives
-----------
With ``graph="map"`` and code generation, the Jacobian and Hessian are assembled from one
per-stage SX derivative function mapped over the horizon (block-diagonal, see
:func:`_structured_functions`): the generated C file is small (compiles in seconds, not
minutes as the whole expanded SX graph does) and cheaper to evaluate than CasADi's
derivatives of the mapped graph.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from degwec_plant.model import (
    N_EXTENDED,
    damage_rate,
    discrete_step_function,
    energy_rate,
    flap_rhs,
    rk4_stages,
)
from degwec_plant.params import N_STATE, ModelParams

__all__ = [
    "MpcConfig",
    "MpcController",
    "MpcSolution",
    "SOLVER_SUCCESS",
    "CONFIGURATIONS",
    "CODEGEN_COUNTERS",
    "cache_dir",
    "clear_cache",
]

#: Return statuses that count as a usable solution (IPOPT, fatrop).
SOLVER_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "SOLVER_RET_SUCCESS")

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

#: Largest excitation the solvers are handed [N m] (about 1e5 times the largest torque of the
#: published records); beyond it a solve is refused and counted as a failure, because an
#: interior-point solver handed such numbers may loop for minutes instead of failing.
MAX_ABS_EXCITATION_NM = 1e12
#: Largest flap state, relative to the typical magnitudes used for scaling, handed to a solver.
MAX_RELATIVE_STATE = 1e6

#: Bumped whenever the generated NLP changes in a way the cache key would not see.
TRANSCRIPTION_VERSION = "6"

SOLVERS = ("ipopt", "fatrop")
COST_FORMS = ("stage", "integrators")
DAMAGE_FORMS = ("max", "slack")
GRAPHS = ("map", "sx")
CODEGEN_MODES = ("none", "jit", "cache")
HESSIANS = ("exact", "limited-memory")
MU_STRATEGIES = ("monotone", "adaptive")

#: Statuses of a solve stopped by ``MpcConfig.time_limit_s`` and of a call made while such a
#: solve still runs in the background.
TIME_LIMIT_STATUS = "Time_Limit_Exceeded"
BUSY_STATUS = "Solver_Busy"

#: Process-wide counters of the compiled-library cache (read by tests and the benchmark).
CODEGEN_COUNTERS = {"compiled": 0, "loaded": 0}
_CACHE_LOCK = threading.Lock()


@dataclasses.dataclass(frozen=True)
class MpcConfig:
    """Configuration of the receding-horizon MOOCP and of its solver."""

    horizon_s: float = 60.0
    """Prediction horizon N * step [s]."""
    step_s: float = 0.5
    """Discretisation step Delta of the OCP [s] (= sampling period, r = 1)."""
    max_iter: int = 3000
    """Iteration limit per solve."""
    max_cpu_time_s: float = 1e6
    """IPOPT's own CPU-time limit per solve [s] (IPOPT only)."""
    time_limit_s: float = 0.0
    """Wall-time limit per solve [s] for any solver (fatrop has no limit of its own); 0 = no
    limit.  The solve runs in a worker thread; one still running at the limit is left to
    finish in the background (its result is discarded), the step gets the fallback plan
    (status ``Time_Limit_Exceeded``) and so does every later step that comes while it still
    runs (``Solver_Busy``); the first solve after it starts cold."""
    tol: float = 1e-8
    """Convergence tolerance."""
    warm_start: bool = True
    """Shift the previous primal/dual solution and use the solver's warm-start options."""
    retry_cold: bool = True
    """After a failed warm-started solve, retry once from a cold start."""
    solver: str = "fatrop"
    """NLP solver: ``"fatrop"`` (structure-exploiting interior point, OCP structure detected
    automatically) or ``"ipopt"`` (MUMPS).  CasADi's ``sqpmethod`` with ``qrqp`` was measured
    and dropped: it failed on the closed loop and was slower."""
    cost_form: str = "stage"
    """``"stage"``: RK4 stage-cost sum on 5 (+u) states; ``"integrators"``: 7 (+u) states."""
    damage_form: str = "max"
    """``"max"``: ``max(u - u_th, 0)^p``; ``"slack"``: exact smooth slack reformulation."""
    graph: str = "map"
    """``"map"``: one SX stage function mapped over the horizon in an MX graph (fast build,
    compact generated code); ``"sx"``: the whole NLP as one expanded SX graph."""
    scaling: bool = True
    """Scale states, inputs and constraints to order one (theta ~ 0.1, z ~ 300, u ~ 1000)."""
    codegen: str = "cache"
    """``"none"``: CasADi virtual machine; ``"jit"``: compile on every construction;
    ``"cache"``: generate C, compile once into a shared library kept in :func:`cache_dir`
    (keyed by a hash of the problem and the CasADi version) and load it afterwards.  Without a
    working C compiler ``"cache"`` and ``"jit"`` fall back to ``"none"`` with a warning."""
    hessian: str = "exact"
    """``"exact"`` or ``"limited-memory"`` (IPOPT only)."""
    mu_strategy: str = "monotone"
    """IPOPT barrier strategy."""
    warm_start_mu_init: float = 1e-6
    """Initial barrier parameter of a warm-started solve (IPOPT ``mu_init``, fatrop too)."""
    warm_start_bound_push: float = 1e-6
    """IPOPT ``warm_start_bound_push``/``bound_frac`` (and fatrop ``bound_push``)."""
    warm_start_mult_bound_push: float = 1e-8
    """IPOPT ``warm_start_mult_bound_push`` and the slack pushes."""
    compiler_flags: tuple[str, ...] = ("-O2",)
    """Flags for the C compiler of ``codegen`` ``"jit"``/``"cache"``."""

    def __post_init__(self) -> None:
        for name in ("horizon_s", "step_s", "tol", "max_cpu_time_s", "warm_start_mu_init",
                     "warm_start_bound_push", "warm_start_mult_bound_push"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        n = self.horizon_s / self.step_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(
                f"horizon_s = {self.horizon_s!r} with step_s = {self.step_s!r}: expected the "
                "horizon to be a positive integer multiple of the step")
        if not (isinstance(self.time_limit_s, (int, float)) and math.isfinite(self.time_limit_s)
                and self.time_limit_s >= 0):
            raise ValueError(f"time_limit_s = {self.time_limit_s!r}: expected a finite number "
                             ">= 0 (0 = no limit)")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter = {self.max_iter!r}: expected an integer >= 1")
        for name, allowed in (("solver", SOLVERS), ("cost_form", COST_FORMS),
                              ("damage_form", DAMAGE_FORMS), ("graph", GRAPHS),
                              ("codegen", CODEGEN_MODES), ("hessian", HESSIANS),
                              ("mu_strategy", MU_STRATEGIES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} = {getattr(self, name)!r}: expected one of {allowed}")
        if self.damage_form == "slack" and self.cost_form != "stage":
            raise ValueError(
                "damage_form = 'slack' with cost_form = 'integrators': the slack reformulation "
                "needs cost_form = 'stage' (the damage is then a stage cost)")
        if self.hessian != "exact" and self.solver != "ipopt":
            raise ValueError(f"hessian = {self.hessian!r}: only IPOPT supports 'limited-memory'")

    @property
    def n_intervals(self) -> int:
        """N = horizon / step."""
        return int(round(self.horizon_s / self.step_s))

    def replace(self, **changes: Any) -> MpcConfig:
        """Return a validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)


#: Configurations measured by the benchmark (overrides of ``MpcConfig()``; ``"default"`` is
#: ``MpcConfig()`` itself).  See :mod:`degwec_mpc.bench` and the README for the figures.
CONFIGURATIONS: dict[str, dict[str, Any]] = {
    "default": {},
    "ipopt": {"solver": "ipopt"},
    "fatrop-slack": {"damage_form": "slack"},
    "ipopt-slack": {"solver": "ipopt", "damage_form": "slack"},
    "integrators": {"cost_form": "integrators"},
    "unscaled": {"scaling": False},
    "ipopt-lbfgs": {"solver": "ipopt", "hessian": "limited-memory"},
    "ipopt-adaptive": {"solver": "ipopt", "mu_strategy": "adaptive"},
    # The previous transcription: one expanded SX graph, IPOPT, CasADi's virtual machine.
    "sx-vm": {"solver": "ipopt", "graph": "sx", "codegen": "none",
              "cost_form": "integrators", "scaling": False},
    "map-vm": {"codegen": "none"},
    "jit": {"codegen": "jit"},
}
# Also selectable (not a named configuration): ``graph="sx"`` with ``codegen="cache"`` (the
# whole expanded SX graph as C code: about as fast as the structured library, but gcc needs
# minutes for it).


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
        """Empty for a fresh solution, ``"shifted"`` or ``"zero"`` for a fallback plan."""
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


# ------------------------------------------------------------------------------------------
# compiled-library cache
# ------------------------------------------------------------------------------------------
def cache_dir() -> Path:
    """Directory of compiled NLP libraries: ``$DEGWEC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/degwec``, else ``~/.cache/degwec``."""
    env = os.environ.get("DEGWEC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "degwec"


def clear_cache() -> int:
    """Delete every cached NLP library of this project; returns the number of files removed."""
    folder = cache_dir()
    removed = 0
    if folder.is_dir():
        for path in folder.glob("mpc_*.so"):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


def _compiler() -> str | None:
    name = os.environ.get("CC", "gcc")
    return shutil.which(name) or shutil.which("cc")


# ------------------------------------------------------------------------------------------
# transcription
# ------------------------------------------------------------------------------------------
class _Layout:
    """Index bookkeeping of the stage-wise decision and constraint vectors."""

    def __init__(self, n: int, config: MpcConfig, params: ModelParams) -> None:
        self.n = n
        integrators = config.cost_form == "integrators"
        self.nX = N_STATE + (2 if integrators else 0) + 1
        self.nV = 1 + (2 if config.damage_form == "slack" else 0)
        self.npath = 2 if config.damage_form == "slack" else 0
        self.iu = self.nX - 1
        stride = self.nX + self.nV
        self.stride = stride
        self.nw = n * stride + self.nX
        self.ng = n * (self.nX + self.npath) + self.nX
        # Scales: X = scale_X * X_scaled.
        if config.scaling:
            x_scale = np.maximum(np.abs(params.initial_state), 1e-2)
            y_scale = [1.0, 0.1] if integrators else []
            self.scale_X = np.concatenate([x_scale, y_scale, [params.u_max]])
            self.scale_V = np.full(self.nV, params.u_max)
        else:
            self.scale_X = np.ones(self.nX)
            self.scale_V = np.ones(self.nV)
        self.scale_path = float(params.u_max) if config.scaling else 1.0
        k = np.arange(n)
        self.X_idx = np.vstack([(k * stride)[:, None] + np.arange(self.nX)[None, :],
                                (n * stride + np.arange(self.nX))[None, :]])
        self.V_idx = (k * stride)[:, None] + self.nX + np.arange(self.nV)[None, :]
        self.u_idx = self.V_idx[:, 0]
        # Bounds (scaled).
        self.lbw = np.full(self.nw, -np.inf)
        self.ubw = np.full(self.nw, np.inf)
        self.lbw[self.u_idx] = 0.0
        self.ubw[self.u_idx] = params.u_max / self.scale_V[0]
        if self.nV > 1:
            self.lbw[self.V_idx[:, 1:].reshape(-1)] = 0.0
        self.lbg = np.zeros(self.ng)
        self.ubg = np.zeros(self.ng)
        self.equality = np.ones(self.ng, dtype=bool)
        self.path_rows = np.zeros((n, self.npath), dtype=int)
        row = 0
        for j in range(n):
            row += self.nX
            self.path_rows[j] = row + np.arange(self.npath)
            row += self.npath
            if j == 0:
                self.init_rows = row + np.arange(self.nX)
                row += self.nX
        if self.npath:
            rows = self.path_rows.reshape(-1)
            self.lbg[rows] = -params.u_damage / self.scale_path
            self.ubg[rows] = np.inf
            self.equality[rows] = False
        # Shift of the primal (and bound duals): stage k <- stage k+1, last stage repeated.
        shift_w = np.arange(self.nw)
        shift_w[: (n - 1) * stride] = np.arange(stride, n * stride)
        shift_w[(n - 1) * stride:(n - 1) * stride + self.nX] = self.X_idx[n]
        shift_w[(n - 1) * stride + self.nX:n * stride] = self.V_idx[n - 1]
        shift_w[n * stride:] = self.X_idx[n]
        self.shift_w = shift_w
        # Shift of the constraint duals: stage blocks [gap_k, path_k] (+ init after stage 0).
        blocks = []
        for j in range(n):
            start = j * (self.nX + self.npath) + (self.nX if j > 0 else 0)
            blocks.append(np.arange(start, start + self.nX + self.npath))
        shift_g = np.arange(self.ng)
        for j in range(n):
            src = blocks[min(j + 1, n - 1)]
            shift_g[blocks[j]] = src
        self.shift_g = shift_g
        self.Y_idx = self.X_idx[:, N_STATE:N_STATE + 2] if integrators else None


def _rk4_flap_energy(p: ModelParams, x, u0, u1, d0, d1, dt: float):
    """RK4-FOH step of the flap state with the energy integrand as a 6th state."""
    def rhs(p_, xe, u, d):
        xs = xe[:N_STATE]
        return ca.vertcat(flap_rhs(p_, xs, u, d), energy_rate(p_, xs, u, d))

    xe = ca.vertcat(x, 0)
    nxt = rk4_stages(p, xe, (u0, 0.5 * (u0 + u1), u1), (d0, 0.5 * (d0 + d1), d1), dt, rhs)
    return nxt[:N_STATE], nxt[N_STATE]


def _damage_increment(p: ModelParams, u0, u1, dt: float):
    """RK4 increment of the damage integrator (Simpson's rule: its rate depends on u only)."""
    return (dt / 6) * (damage_rate(p, u0) + 4 * damage_rate(p, 0.5 * (u0 + u1))
                       + damage_rate(p, u1))


def _powered(p: ModelParams, s):
    if p.damage_exponent == 2.0:
        return s * s
    if p.damage_exponent == 1.0:
        return s
    return s ** p.damage_exponent


def _stage_function(p: ModelParams, config: MpcConfig, lay: _Layout) -> ca.Function:
    """SX stage function ``(X, V, d0, d1, w, c) -> (X_next, cost, path)``, all scaled."""
    dt = config.step_s
    Xs, Vs = ca.SX.sym("X", lay.nX), ca.SX.sym("V", lay.nV)
    d0, d1, c = ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c")
    w = ca.SX.sym("w", 2)
    X = Xs * ca.DM(lay.scale_X)
    V = Vs * ca.DM(lay.scale_V)
    x, u0, u1 = X[:N_STATE], X[lay.iu], V[0]
    x_next, d_energy = _rk4_flap_energy(p, x, u0, u1, d0, d1, dt)
    path = ca.SX(0, 1)
    if config.damage_form == "slack":
        s_mid, s_end = V[1], V[2]
        d_cost = (dt / 6) * p.damage_scale * (4 * _powered(p, s_mid) + c * _powered(p, s_end))
        path = ca.vertcat(s_mid - 0.5 * (u0 + u1), s_end - u1) / lay.scale_path
    else:
        d_cost = _damage_increment(p, u0, u1, dt)
    if config.cost_form == "integrators":
        X_next = ca.vertcat(x_next, X[N_STATE] + d_energy, X[N_STATE + 1] + d_cost, u1)
        cost = ca.SX(0)
    else:
        X_next = ca.vertcat(x_next, u1)
        cost = w[0] * d_energy + w[1] * d_cost
    return ca.Function("stage", [Xs, Vs, d0, d1, w, c],
                       [X_next / ca.DM(lay.scale_X), cost, path],
                       ["X", "V", "d0", "d1", "w", "c"], ["X_next", "cost", "path"])


def _increment_function(p: ModelParams, config: MpcConfig, lay: _Layout, n: int) -> ca.Function:
    """Mapped ``(X[nX, N], V[nV, N], d[N+1]) -> [dE; dD] (2 x N)`` with the true damage."""
    return _increment_stage(p, config, lay).map(n)


def _increment_stage(p: ModelParams, config: MpcConfig, lay: _Layout) -> ca.Function:
    """``INCREMENT_FUNCTION(X, V, d0, d1) -> [dE; dD]`` of one interval (SX)."""
    Xs, Vs = ca.SX.sym("X", lay.nX), ca.SX.sym("V", lay.nV)
    d0, d1 = ca.SX.sym("d0"), ca.SX.sym("d1")
    X = Xs * ca.DM(lay.scale_X)
    u0, u1 = X[lay.iu], Vs[0] * lay.scale_V[0]
    _, d_energy = _rk4_flap_energy(p, X[:N_STATE], u0, u1, d0, d1, config.step_s)
    d_damage = _damage_increment(p, u0, u1, config.step_s)
    return ca.Function(INCREMENT_FUNCTION, [Xs, Vs, d0, d1], [ca.vertcat(d_energy, d_damage)])


#: Name of the interval cost-increment function in a compiled NLP library.
INCREMENT_FUNCTION = "mpc_increments"


def _build_nlp(p: ModelParams, config: MpcConfig, lay: _Layout) -> dict[str, Any]:
    """The NLP ``{x, p, f, g}`` in the stage-wise layout (SX or MX per ``config.graph``)."""
    n = lay.n
    sym = ca.SX if config.graph == "sx" else ca.MX
    stage = _stage_function(p, config, lay)
    W = sym.sym("w", lay.nw)
    P = sym.sym("p", N_STATE + 1 + (n + 1) + 2)
    x0, u0 = P[:N_STATE], P[N_STATE]
    d = P[N_STATE + 1:N_STATE + 2 + n]
    wts = P[N_STATE + 2 + n:]
    body = ca.reshape(W[:n * lay.stride], lay.stride, n)
    Xk = body[:lay.nX, :]
    Vk = body[lay.nX:, :]
    XN = W[n * lay.stride:]
    X_next = ca.horzcat(Xk[:, 1:], XN) if n > 1 else XN
    c = np.full(n, 2.0)
    c[-1] = 1.0
    mapped = stage.map(n)
    F, L, H = mapped(Xk, Vk, d[:n].T, d[1:].T, ca.repmat(wts, 1, n), ca.DM(c).T)
    gap = X_next - F  # fatrop expects x_{k+1} - F(x_k, u_k)
    blocks = ca.vertcat(gap, H) if lay.npath else gap
    init_value = [x0]
    if config.cost_form == "integrators":
        init_value.append(ca.DM.zeros(2))
    init_value.append(u0)
    init = Xk[:, 0] - ca.vertcat(*init_value) / ca.DM(lay.scale_X)
    g = ca.vertcat(blocks[:, 0], init, ca.vec(blocks[:, 1:]))
    f = ca.sum2(L)
    if config.cost_form == "integrators":
        f = f + wts[0] * XN[N_STATE] * lay.scale_X[N_STATE] \
            + wts[1] * XN[N_STATE + 1] * lay.scale_X[N_STATE + 1]
    if config.damage_form == "slack":
        f = f + wts[1] * (config.step_s / 6) * damage_rate(p, u0)
    return {"x": W, "p": P, "f": f, "g": g}


def _structured_functions(p: ModelParams, config: MpcConfig, lay: _Layout,
                          plugin: str) -> list[ca.Function]:
    """The NLP functions a solver plugin calls, assembled from per-stage derivatives.

    Every stage contributes a dense Jacobian block and a dense Hessian block of its own
    ``[X_k, V_k]``; the blocks are computed by one SX function mapped over the horizon and
    placed block-diagonally, so the generated C code holds each derivative once and loops over
    the stages (compact, quick to compile, and cheaper than derivatives of the whole graph).
    Names and signatures are those the plugin creates itself (``nlp_f``, ``nlp_g``,
    ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``), so ``nlpsol(name, plugin, library)`` uses
    them instead of generating its own.
    """
    n, nX, nV, npath = lay.n, lay.nX, lay.nV, lay.npath
    nz, nrow = nX + nV, nX + npath
    stage = _stage_function(p, config, lay)
    z = ca.SX.sym("z", nz)
    d0, d1, c = ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c")
    w = ca.SX.sym("w", 2)
    lam_f = ca.SX.sym("lam_f")
    lam_row = ca.SX.sym("lam_row", nrow)
    X_next, cost, path = stage(z[:nX], z[nX:], d0, d1, w, c)
    rows = ca.vertcat(X_next, path) if npath else X_next
    # Stage rows of g are [X_{k+1} - X_next; path]: their z-derivative is -dX_next, dpath.
    sign = ca.DM(np.r_[-np.ones(nX), np.ones(npath)])
    lag = lam_f * cost + ca.dot(lam_row * sign, rows)
    grad_lag, hess_lag = ca.gradient(lag, z), ca.hessian(lag, z)[0]
    args = [z, d0, d1, w, c]
    stage_jac = ca.Function("stage_jac", args, [ca.jacobian(rows * sign, z)]).map(n)
    stage_grad_f = ca.Function("stage_grad_f", args, [ca.gradient(cost, z)]).map(n)
    stage_hess = ca.Function("stage_hess", args + [lam_f, lam_row],
                             [grad_lag, ca.densify(hess_lag)]).map(n)

    nlp = _build_nlp(p, config, lay)
    W, P = ca.MX.sym("x", lay.nw), ca.MX.sym("p", nlp["p"].shape[0])
    F_nlp = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"],
                        ["f", "g"])
    f_val, g_val = F_nlp(W, P)
    d = P[N_STATE + 1:N_STATE + 2 + n]
    wts = P[N_STATE + 2 + n:]
    body = ca.reshape(W[:n * lay.stride], lay.stride, n)
    cvec = np.full(n, 2.0)
    cvec[-1] = 1.0
    margs = [body, d[:n].T, d[1:].T, ca.repmat(wts, 1, n), ca.DM(cvec).T]

    # Terminal part of the objective (integrators form): linear in X_N.
    term = ca.MX.zeros(nX)
    if config.cost_form == "integrators":
        term = ca.vertcat(ca.MX.zeros(N_STATE), wts[0] * lay.scale_X[N_STATE],
                          wts[1] * lay.scale_X[N_STATE + 1], ca.MX.zeros(1))
    grad_f = ca.vertcat(ca.vec(stage_grad_f(*margs)), term)

    # Constraint Jacobian: block diagonal stage blocks, identities, initial rows.
    blocks = ca.horzsplit(stage_jac(*margs), list(range(0, n * nz + 1, nz)))
    main = ca.horzcat(ca.diagcat(*blocks), ca.MX(n * nrow, nX))
    eye_rows, eye_cols = [], []
    for k in range(n):
        eye_rows.extend(k * nrow + np.arange(nX))
        eye_cols.extend(lay.X_idx[k + 1])
    identity = ca.DM(ca.Sparsity.triplet(n * nrow, lay.nw, eye_rows, eye_cols), 1.0)
    stages = main + identity
    init = ca.DM(ca.Sparsity.triplet(nX, lay.nw, list(range(nX)), list(lay.X_idx[0])), 1.0)
    jac_g = ca.vertcat(stages[:nrow, :], init, stages[nrow:, :])

    # Hessian of the Lagrangian and its gradient.
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lay.ng)
    stage_rows = np.concatenate([np.arange(nrow) + (k * nrow + (nX if k > 0 else 0))
                                 for k in range(n)])
    lam_rows = ca.reshape(lg[stage_rows], nrow, n)
    grads, hessians = stage_hess(*margs, ca.repmat(lf, 1, n), lam_rows)
    hblocks = ca.horzsplit(hessians, list(range(0, n * nz + 1, nz)))
    hess = ca.diagcat(*hblocks, ca.MX(nX, nX))
    lam_gap = lam_rows[:nX, :]
    grad_gamma = ca.vertcat(ca.vec(grads), lf * term)
    # +I parts of the gap rows and of the initial rows.
    shift_cols = ca.DM(ca.Sparsity.triplet(lay.nw, n * nX, eye_cols,
                                           list(range(n * nX))), 1.0)
    init_cols = ca.DM(ca.Sparsity.triplet(lay.nw, nX, list(lay.X_idx[0]), list(range(nX))),
                      1.0)
    grad_gamma = grad_gamma + ca.mtimes(shift_cols, ca.vec(lam_gap)) \
        + ca.mtimes(init_cols, lg[lay.init_rows])

    gamma = lf * f_val + ca.dot(lg, g_val)
    functions = [
        ca.Function("nlp", [W, P], [f_val, g_val], ["x", "p"], ["f", "g"]),
        ca.Function("nlp_grad", [W, P, lf, lg], [f_val, g_val, grad_gamma, ca.gradient(gamma, P)],
                    ["x", "p", "lam_f", "lam_g"], ["f", "g", "grad_gamma_x", "grad_gamma_p"]),
        ca.Function("nlp_f", [W, P], [f_val], ["x", "p"], ["f"]),
        ca.Function("nlp_g", [W, P], [g_val], ["x", "p"], ["g"]),
        ca.Function("nlp_jac_g", [W, P], [g_val, jac_g], ["x", "p"], ["g", "jac_g_x"]),
    ]
    if plugin == "ipopt":
        functions += [
            ca.Function("nlp_grad_f", [W, P], [f_val, grad_f], ["x", "p"], ["f", "grad_f_x"]),
            ca.Function("nlp_hess_l", [W, P, lf, lg], [ca.triu(hess)],
                        ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
        ]
    else:
        functions += [
            ca.Function("nlp_grad_f", [W, P], [grad_f], ["x", "p"], ["grad_f_x"]),
            ca.Function("nlp_hess_l", [W, P, lf, lg], [grad_gamma, hess],
                        ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"]),
        ]
    return functions


def _solver_options(config: MpcConfig, lay: _Layout, warm: bool) -> tuple[str, dict]:
    """Plugin name and options for a cold or warm-started solver."""
    if config.solver == "ipopt":
        ipopt = {
            "print_level": 0, "sb": "yes", "max_iter": int(config.max_iter), "tol": config.tol,
            "max_cpu_time": config.max_cpu_time_s, "linear_solver": "mumps",
            "mu_strategy": config.mu_strategy, "hessian_approximation": config.hessian,
        }
        if warm:
            ipopt.update({
                "warm_start_init_point": "yes",
                "mu_init": config.warm_start_mu_init,
                "warm_start_mult_bound_push": config.warm_start_mult_bound_push,
                "warm_start_slack_bound_push": config.warm_start_mult_bound_push,
                "warm_start_bound_push": config.warm_start_bound_push,
                "warm_start_bound_frac": config.warm_start_bound_push,
                "warm_start_slack_bound_frac": config.warm_start_mult_bound_push,
            })
        return "ipopt", {"ipopt": ipopt, "print_time": False, "calc_lam_p": False}
    if config.solver == "fatrop":
        fatrop = {"print_level": 0, "max_iter": int(config.max_iter), "tol": config.tol}
        if warm:
            fatrop.update({"mu_init": config.warm_start_mu_init,
                           "bound_push": config.warm_start_bound_push})
        return "fatrop", {"fatrop": fatrop, "structure_detection": "auto",
                          "equality": [bool(e) for e in lay.equality], "print_time": False,
                          "calc_lam_p": False}
    raise ValueError(f"solver = {config.solver!r}: expected one of {SOLVERS}")



def check_solve_inputs(x0, u0, forecast, weights, n: int, u_max: float):
    """Validated ``(x0[5], u0 clamped to [0, u_max], forecast[n+1], weights[2])`` of a solve.

    Raises ``ValueError`` naming the bad argument; shared by every controller.
    """
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    forecast = np.asarray(forecast, dtype=float).reshape(-1)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if x0.shape != (N_STATE,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 = {x0.tolist()!r}: expected {N_STATE} finite values")
    if forecast.shape != (n + 1,) or not np.all(np.isfinite(forecast)):
        raise ValueError(f"forecast has {forecast.size} samples: expected {n + 1} finite values")
    if w.shape != (2,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights = {w.tolist()!r}: expected two finite values >= 0")
    return x0, float(min(max(float(u0), 0.0), u_max)), forecast, w

class MpcController:
    """Receding-horizon MPC: the NLP is built once, each :meth:`solve` updates parameters.

    Parameters
    ----------
    params : ModelParams
    config : MpcConfig

    Attributes
    ----------
    build_time_s : float
        Wall time of the construction (graph, derivatives, compilation or library load) [s].
    compile_time_s : float
        Part of ``build_time_s`` spent compiling C code (0 when loaded from the cache) [s].
    library_path : str
        The compiled NLP library in use (empty without code generation).
    codegen_active : str
        The code-generation mode actually used (``"none"`` after a compiler fallback).
    """

    def __init__(self, params: ModelParams, config: MpcConfig | None = None) -> None:
        self.params = params
        self.config = config or MpcConfig()
        self.n = self.config.n_intervals
        self.compile_time_s = 0.0
        self.library_path = ""
        self.codegen_active = self.config.codegen
        build_start = time.perf_counter()
        self._lay = _Layout(self.n, self.config, params)
        self._build()
        self.build_time_s = time.perf_counter() - build_start
        self._previous: dict[str, np.ndarray] | None = None
        self.solves = 0
        self.failures = 0
        self.time_limit_hits = 0
        lay = self._lay
        self._param = np.zeros(N_STATE + 1 + (self.n + 1) + 2)
        self._cold_w = np.zeros(lay.nw)
        self._X0_scaled = np.zeros(lay.nX)
        self._inject_failures = 0
        self._busy: threading.Event | None = None  # set when a timed-out solve has ended
        self._state_magnitude = np.maximum(np.abs(params.initial_state), 1e-2)

    # -- construction -------------------------------------------------------------------
    def cache_key(self) -> str:
        """Hash of everything that defines the generated NLP functions."""
        cfg = self.config
        fields = {name: getattr(cfg, name) for name in (
            "horizon_s", "step_s", "solver", "cost_form", "damage_form", "graph", "scaling",
            "hessian", "compiler_flags")}
        payload = {"params": self.params.as_dict(), "config": fields,
                   "casadi": ca.__version__, "transcription": TRANSCRIPTION_VERSION}
        text = json.dumps(payload, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def _build(self) -> None:
        cfg, lay = self.config, self._lay
        self._inc = _increment_function(self.params, cfg, lay, self.n)
        self._inc_buffer = None
        self._buffers: dict[int, tuple] = {}
        mode = cfg.codegen
        if mode != "none" and _compiler() is None:
            warnings.warn(f"codegen = {mode!r}: no C compiler found (set $CC); evaluating the "
                          "NLP in CasADi's virtual machine instead", RuntimeWarning,
                          stacklevel=3)
            mode = "none"
        self.codegen_active = mode
        if mode in ("cache", "jit"):
            try:
                self._cold, self._warm = self._solvers_from_library(cached=mode == "cache")
                return
            except (OSError, RuntimeError, subprocess.SubprocessError) as err:
                warnings.warn(f"compiled NLP library unusable ({err}); evaluating the NLP in "
                              "CasADi's virtual machine instead", RuntimeWarning, stacklevel=3)
                self.codegen_active = "none"
        nlp = _build_nlp(self.params, cfg, lay)
        self._cold, self._warm = self._make_solvers(nlp, {})

    def _make_solvers(self, nlp_or_path, extra: dict) -> tuple[ca.Function, ca.Function]:
        cfg, lay = self.config, self._lay
        plugin, cold_opts = _solver_options(cfg, lay, warm=False)
        cold = ca.nlpsol("mpc_cold", plugin, nlp_or_path, {**cold_opts, **extra})
        if not cfg.warm_start:
            return cold, cold
        _, warm_opts = _solver_options(cfg, lay, warm=True)
        if warm_opts == cold_opts:
            return cold, cold
        return cold, ca.nlpsol("mpc_warm", plugin, nlp_or_path, {**warm_opts, **extra})

    def _solvers_from_library(self, cached: bool) -> tuple[ca.Function, ca.Function]:
        """Load (``cached``) or compile-then-load the NLP functions as a shared library."""
        if cached:
            folder = cache_dir()
            lib = folder / f"mpc_{self.cache_key()}.so"
            with _CACHE_LOCK:
                if lib.is_file():
                    CODEGEN_COUNTERS["loaded"] += 1
                else:
                    self._compile_library(folder, lib)
        else:
            # JIT: compiled on every construction, kept for the controller's lifetime.
            self._jit_dir = tempfile.TemporaryDirectory(prefix="degwec_jit_")
            folder = Path(self._jit_dir.name)
            lib = folder / "mpc_jit.so"
            self._compile_library(folder, lib)
        self.library_path = str(lib)
        # The costs along a prediction (MpcSolution.xi), compiled too: 0.4 -> 0.1 ms.
        self._inc = ca.external(INCREMENT_FUNCTION, str(lib)).map(self.n)
        return self._make_solvers(str(lib), {})

    def _generate_source(self, folder: Path) -> list[Path]:
        plugin, opts = _solver_options(self.config, self._lay, warm=False)
        increments = ca.CodeGenerator("increments.c", {"with_header": False})
        increments.add(_increment_stage(self.params, self.config, self._lay))
        increments.generate(str(folder) + os.sep)
        if self.config.graph == "map":
            generator = ca.CodeGenerator("nlp.c", {"with_header": False})
            for function in _structured_functions(self.params, self.config, self._lay, plugin):
                generator.add(function)
            generator.generate(str(folder) + os.sep)
        else:
            nlp = _build_nlp(self.params, self.config, self._lay)
            solver = ca.nlpsol("mpc_codegen", plugin, nlp, opts)
            cwd = os.getcwd()
            os.chdir(folder)
            try:
                solver.generate_dependencies("nlp.c")
            finally:
                os.chdir(cwd)
        return [folder / "nlp.c", folder / "increments.c"]

    def _compile_library(self, folder: Path, lib: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            sources = self._generate_source(Path(tmp))
            partial = Path(tmp) / "nlp.so"
            cmd = [_compiler() or "gcc", "-fPIC", "-shared", *self.config.compiler_flags,
                   *map(str, sources), "-o", str(partial), "-lm"]
            subprocess.run(cmd, check=True, capture_output=True, timeout=1800)
            os.replace(partial, lib)  # atomic: a reader never sees a half-written library
        self.compile_time_s = time.perf_counter() - t0
        CODEGEN_COUNTERS["compiled"] += 1

    # -- solving ------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start (the next solve is cold)."""
        self._previous = None

    @property
    def solver_busy(self) -> bool:
        """True while a solve that hit ``time_limit_s`` still runs in the background."""
        return self._busy is not None and not self._busy.is_set()

    def inject_failures(self, count: int = 1) -> None:
        """Make the next ``count`` solves report a solver failure (for tests of the fallback)."""
        self._inject_failures = int(count)

    def _set_X0(self, x0: np.ndarray, u0: float) -> np.ndarray:
        X0 = self._X0_scaled
        X0[:N_STATE] = x0
        if self.config.cost_form == "integrators":
            X0[N_STATE:N_STATE + 2] = 0.0
        X0[-1] = u0
        X0 /= self._lay.scale_X
        return X0

    def _cold_guess(self, x0: np.ndarray, u0: float) -> dict[str, np.ndarray]:
        lay = self._lay
        w = self._cold_w
        w[:] = 0.0
        w[lay.X_idx] = self._set_X0(x0, u0)[None, :]
        w[lay.X_idx[1:, lay.iu]] = 0.0
        return {"x0": w}

    def _warm_guess(self, x0: np.ndarray, u0: float) -> dict[str, np.ndarray]:
        prev = self._previous
        prev["z"][self._lay.X_idx[0]] = self._set_X0(x0, u0)
        return {"x0": prev["z"], "lam_x0": prev["lam_x"], "lam_g0": prev["lam_g"]}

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
        x0, u0, forecast, w = check_solve_inputs(x0, u0, forecast, weights, self.n,
                                                 self.params.u_max)
        if np.max(np.abs(forecast)) > MAX_ABS_EXCITATION_NM or \
                np.max(np.abs(x0) / self._state_magnitude) > MAX_RELATIVE_STATE:
            self.solves += 1
            self.failures += 1
            stats = {"return_status": "Input_Out_Of_Range", "iter_count": 0}
            return self._fallback(x0, u0, forecast, stats, 0.0, False)
        param = self._param
        param[:N_STATE] = x0
        param[N_STATE] = u0
        param[N_STATE + 1:N_STATE + 2 + self.n] = forecast
        param[N_STATE + 2 + self.n:] = w
        warm = self._previous is not None and self.config.warm_start
        start = time.perf_counter()
        limit = self.config.time_limit_s
        deadline = start + limit if limit > 0 else math.inf
        if warm:
            result, stats = self._timed_call(self._warm, param, self._warm_guess(x0, u0),
                                             deadline)
        else:
            result, stats = self._timed_call(self._cold, param, self._cold_guess(x0, u0),
                                             deadline)
        retried = False
        if not stats["success"] and warm and self.config.retry_cold \
                and stats["return_status"] not in (TIME_LIMIT_STATUS, BUSY_STATUS) \
                and time.perf_counter() < deadline:
            retried = True
            result, stats = self._timed_call(self._cold, param, self._cold_guess(x0, u0),
                                             deadline)
        elapsed = time.perf_counter() - start
        self.solves += 1
        if not stats["success"]:
            self.failures += 1
            return self._fallback(x0, u0, forecast, stats, elapsed, retried)
        z = np.asarray(result["x"]).reshape(-1)
        u = self._unpack_u(z)
        xi = functools.partial(self._unpack_xi, z.copy(), np.array(forecast, copy=True))
        lay = self._lay
        prev = {"z": z[lay.shift_w],
                "lam_x": np.asarray(result["lam_x"]).reshape(-1)[lay.shift_w],
                "lam_g": np.asarray(result["lam_g"]).reshape(-1)[lay.shift_g]}
        if lay.Y_idx is not None:
            # Integrators restart from zero each solve: remove the first interval's increment.
            prev["z"][lay.Y_idx] -= z[lay.Y_idx[1]][None, :]
        self._previous = prev
        return MpcSolution(u=u, xi=xi, status=stats["return_status"], success=True,
                           iterations=stats["iter_count"], solve_time_s=elapsed,
                           objective=float(np.asarray(result["f"]).reshape(-1)[0]),
                           retried_cold=retried)

    def _timed_call(self, solver, param: np.ndarray, guess: dict[str, Any],
                    deadline: float):
        """:meth:`_call` with the wall-time limit of ``config.time_limit_s`` (0: none).

        CasADi releases the GIL while a solver runs, so the call runs in a daemon thread and
        this thread waits until ``deadline`` (a ``time.perf_counter`` value).  A solver
        Function must not be called concurrently: while a timed-out call still runs, every
        call answers ``Solver_Busy`` at once.
        """
        if deadline == math.inf:
            return self._call(solver, param, guess)
        if self._busy is not None:
            if not self._busy.is_set():
                return None, {"success": False, "iter_count": 0, "return_status": BUSY_STATUS}
            self._busy = None
        done = threading.Event()
        out: list = []
        args = (solver, param.copy(), {k: np.array(v, copy=True) for k, v in guess.items()})

        def work() -> None:
            try:
                out.append(self._call(*args))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                out.append(exc)
            finally:
                done.set()

        threading.Thread(target=work, name="mpc-solve", daemon=True).start()
        if not done.wait(max(deadline - time.perf_counter(), 0.0)):
            self._busy = done
            self.time_limit_hits += 1
            return None, {"success": False, "iter_count": 0,
                          "return_status": TIME_LIMIT_STATUS}
        if isinstance(out[0], BaseException):
            raise out[0]
        return out[0]

    def _call(self, solver, param: np.ndarray, guess: dict[str, Any]):
        lay = self._lay
        inputs = {"p": param, "lbx": lay.lbw, "ubx": lay.ubw, "lbg": lay.lbg, "ubg": lay.ubg,
                  **guess}
        try:
            result, stats = self._evaluate(solver, inputs)
        except RuntimeError as err:  # e.g. fatrop throws on a NaN in its factorisation
            self._inject_failures = max(self._inject_failures - 1, 0)
            return None, {"success": False, "iter_count": 0,
                          "return_status": f"Solver_Exception: {str(err).splitlines()[-1]}"}
        status = stats.get("return_status", "unknown")
        if not isinstance(status, str):  # fatrop reports an integer flag
            status = str(stats.get("unified_return_status", status))
        success = bool(stats.get("success")) or status in SOLVER_SUCCESS
        if self._inject_failures > 0:
            self._inject_failures -= 1
            success, status = False, "Injected_Failure"
        out = {"success": success, "return_status": status,
               "iter_count": int(stats.get("iter_count", 0))}
        if success and not np.all(np.isfinite(np.asarray(result["x"]))):
            out["success"], out["return_status"] = False, "Non_Finite_Solution"
        return result, out

    #: Inputs of an nlpsol Function that a solve sets, and the outputs it reads.
    _SOLVER_INPUTS = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")
    _SOLVER_OUTPUTS = ("x", "f", "lam_x", "lam_g")

    def _evaluate(self, solver, inputs: dict[str, np.ndarray]):
        """``(result, stats)`` of one solver call, through the Function's buffer interface.

        CasADi converts NumPy arguments of a normal call element by element, ~0.4 ms for
        the eight vectors of ~850 values and the four results of a solve; the buffer reads
        and writes the arrays in place.  Anything that is not a CasADi Function (a test's
        wrapper) is called normally.  An input not given is zero.
        """
        if not isinstance(solver, ca.Function):
            return solver(**inputs), solver.stats()
        entry = self._buffers.get(id(solver))
        if entry is None:
            buffer, evaluate = solver.buffer()
            slots_in = [(name, solver.index_in(name), solver.nnz_in(solver.index_in(name)))
                        for name in self._SOLVER_INPUTS]
            slots_out = [(name, solver.index_out(name), solver.nnz_out(solver.index_out(name)))
                         for name in self._SOLVER_OUTPUTS]
            entry = self._buffers[id(solver)] = (solver, buffer, evaluate, slots_in, slots_out)
        _, buffer, evaluate, slots_in, slots_out = entry
        keep = []  # the arrays must live until the call returns
        for name, index, size in slots_in:
            value = inputs.get(name)
            arr = (np.zeros(size) if value is None
                   else np.ascontiguousarray(value, dtype=float).reshape(-1))
            if arr.size != size:
                raise ValueError(f"solver input {name!r} has {arr.size} values: expected "
                                 f"{size}")
            keep.append(arr)
            buffer.set_arg(index, memoryview(arr))
        result = {}
        for name, index, size in slots_out:
            result[name] = np.empty(size)
            buffer.set_res(index, memoryview(result[name]))
        evaluate()
        return result, buffer.stats()

    def _unpack_u(self, z: np.ndarray) -> np.ndarray:
        u = np.empty(self.n + 1)
        u[0] = self._param[N_STATE]
        u[1:] = z[self._lay.u_idx] * self._lay.scale_V[0]
        return u

    def _unpack_xi(self, z: np.ndarray, forecast: np.ndarray) -> np.ndarray:
        lay = self._lay
        X = z[lay.X_idx] * lay.scale_X[None, :]
        xi = np.empty((self.n + 1, N_EXTENDED))
        xi[:, :N_STATE] = X[:, :N_STATE]
        if lay.Y_idx is not None:
            xi[:, N_STATE:] = X[:, N_STATE:N_STATE + 2]
        else:
            xi[0, N_STATE:] = 0.0
            np.cumsum(self._increments(z, forecast), axis=0, out=xi[1:, N_STATE:])
        return xi

    def _increments(self, z: np.ndarray, forecast: np.ndarray) -> np.ndarray:
        """``[dE, dD]`` of every interval, (N, 2), through the function's buffer interface.

        CasADi converts NumPy arguments element by element (~0.3 ms for these four, several
        times the compiled function itself); its buffer interface reads and writes the
        arrays in place.  A matrix argument is column-major, so an (N, n) C-ordered array is
        the (n x N) matrix of one column per interval.
        """
        lay = self._lay
        args = [np.ascontiguousarray(z[lay.X_idx[:-1]]), np.ascontiguousarray(z[lay.V_idx]),
                np.ascontiguousarray(forecast[:-1]), np.ascontiguousarray(forecast[1:])]
        out = np.empty((self.n, 2))
        if self._inc_buffer is None:
            self._inc_buffer = self._inc.buffer()
        buffer, evaluate = self._inc_buffer
        for i, arg in enumerate(args):
            buffer.set_arg(i, memoryview(arg))
        buffer.set_res(0, memoryview(out))
        evaluate()
        return out

    def _fallback(self, x0, u0, forecast, stats, elapsed, retried) -> MpcSolution:
        """Shifted previous plan if there is one, else u = 0; predicted with the model."""
        status = str(stats.get("return_status", "unknown"))
        if self._previous is not None:
            z = self._previous["z"]
            u = np.concatenate([[u0], z[self._lay.u_idx] * self._lay.scale_V[0]])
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
