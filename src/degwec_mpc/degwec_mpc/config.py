"""Configuration of the MPC: horizon, step, transcription, solver and code generation.

Public API
----------
MpcConfig
    Horizon, step and solver configuration (frozen, validated).  Besides the horizon it selects
    the transcription (cost form, damage form, graph type, scaling; see
    :mod:`degwec_mpc.transcription`), the NLP solver (fatrop, the default, or IPOPT) and how
    the NLP functions are evaluated (a compiled library cached across runs, the default, see
    :mod:`degwec_mpc.codegen`; JIT compilation; or CasADi's virtual machine).
CONFIGURATIONS
    Named configurations measured by the benchmark (:mod:`degwec_mpc.bench`).
SOLVERS, COST_FORMS, DAMAGE_FORMS, GRAPHS, CODEGEN_MODES, HESSIANS, MU_STRATEGIES
    The values each choice of :class:`MpcConfig` accepts.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from degwec_ros.timegrid import DEFAULT_HORIZON_S, DEFAULT_STEP_S

__all__ = [
    "MpcConfig",
    "CONFIGURATIONS",
    "SOLVERS",
    "COST_FORMS",
    "DAMAGE_FORMS",
    "GRAPHS",
    "CODEGEN_MODES",
    "HESSIANS",
    "MU_STRATEGIES",
]

SOLVERS = ("ipopt", "fatrop")
COST_FORMS = ("stage", "integrators")
DAMAGE_FORMS = ("max", "slack")
GRAPHS = ("map", "sx")
CODEGEN_MODES = ("none", "jit", "cache")
HESSIANS = ("exact", "limited-memory")
MU_STRATEGIES = ("monotone", "adaptive")


@dataclasses.dataclass(frozen=True)
class MpcConfig:
    """Configuration of the receding-horizon MOOCP and of its solver."""

    horizon_s: float = DEFAULT_HORIZON_S
    """Prediction horizon N * step [s]."""
    step_s: float = DEFAULT_STEP_S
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
    """Shift the previous solution (primal; for IPOPT also the multipliers) and use the
    solver's warm-start options."""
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
    ``"cache"``: generate C, compile once into a shared library kept in
    :func:`degwec_mpc.codegen.cache_dir` (keyed by a hash of the problem and the CasADi
    version) and load it afterwards.  Without a working C compiler ``"cache"`` and ``"jit"``
    fall back to ``"none"`` with a warning."""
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
    warm_start_barrier_tol_factor: float = 1000.0
    """fatrop ``barrier_tol_factor`` of a warm-started solve: a barrier problem counts as
    solved, and the barrier parameter falls, once its error is below this factor times the
    barrier parameter (fatrop's default is 10).  A warm start begins next to the solution,
    so the barrier parameter can fall from ``warm_start_mu_init`` to its final value after
    the first iterations; the convergence tolerance ``tol`` is the same (measurements:
    docs/tuning_log.md)."""
    compiler_flags: tuple[str, ...] = ("-O2",)
    """Flags for the C compiler of ``codegen`` ``"jit"``/``"cache"``."""
    fatrop_options: tuple[tuple[str, Any], ...] = ()
    """Further options handed to fatrop, as ``(name, value)`` pairs (fatrop only)."""

    def __post_init__(self) -> None:
        for name in ("horizon_s", "step_s", "tol", "max_cpu_time_s", "warm_start_mu_init",
                     "warm_start_bound_push", "warm_start_mult_bound_push",
                     "warm_start_barrier_tol_factor"):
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
        if not all(isinstance(o, tuple) and len(o) == 2 and isinstance(o[0], str)
                   for o in self.fatrop_options):
            raise ValueError(f"fatrop_options = {self.fatrop_options!r}: expected (name, value) "
                             "pairs")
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
#: ``MpcConfig()`` itself).  See :mod:`degwec_mpc.bench` and docs/performance.md for the figures.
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
