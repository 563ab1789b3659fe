"""The receding-horizon controller: the NLP of :mod:`degwec_mpc.transcription` built once,
solved at every step with a warm start, a wall-time limit and a fallback plan.

Public API
----------
MpcController(params, config)
    Builds the NLP once per configuration (from the compiled-library cache of
    :mod:`degwec_mpc.codegen` by default); :meth:`MpcController.solve` updates only the
    parameters (x0, u0, forecast, weights) and the warm start (the shifted previous primal
    solution, and for IPOPT its multipliers) and returns an
    :class:`~degwec_mpc.solution.MpcSolution`.
TIME_LIMIT_STATUS, BUSY_STATUS
    Statuses of a solve stopped by ``MpcConfig.time_limit_s`` and of a call made while such a
    solve still runs in the background.
MAX_ABS_EXCITATION_NM, MAX_RELATIVE_STATE
    Inputs beyond these are refused (``Input_Out_Of_Range``) instead of handed to a solver.

Each call of :meth:`~MpcController.solve` is one sampling period after the previous call.
A failed warm-started solve is retried once from a cold start (``retry_cold``); a solve that
still fails, is refused or hits the time limit returns the fallback plan of
:mod:`degwec_mpc.fallback` (the last fresh plan shifted by the periods since it, else u = 0),
and the next solve starts cold.
"""

from __future__ import annotations

import functools
import math
import subprocess
import threading
import time
import warnings
from typing import Any

import casadi as ca
import numpy as np

from degwec_mpc.codegen import cache_key, cached_library, find_compiler, jit_library
from degwec_mpc.config import MpcConfig
from degwec_mpc.fallback import fallback_plan
from degwec_mpc.solution import SOLVER_SUCCESS, MpcSolution, check_solve_inputs
from degwec_mpc.transcription import (
    INCREMENT_FUNCTION,
    Layout,
    build_nlp,
    increment_function,
    solver_options,
)
from degwec_plant.model import N_EXTENDED, discrete_step_function
from degwec_plant.params import N_STATE, ModelParams

__all__ = [
    "MpcController",
    "TIME_LIMIT_STATUS",
    "BUSY_STATUS",
    "MAX_ABS_EXCITATION_NM",
    "MAX_RELATIVE_STATE",
]

#: Largest excitation the solvers are handed [N m] (about 1e5 times the largest torque of the
#: published records); beyond it a solve is refused and counted as a failure, because an
#: interior-point solver handed such numbers may loop for minutes instead of failing.
MAX_ABS_EXCITATION_NM = 1e12
#: Largest flap state, relative to the typical magnitudes used for scaling, handed to a solver.
MAX_RELATIVE_STATE = 1e6

#: Statuses of a solve stopped by ``MpcConfig.time_limit_s`` and of a call made while such a
#: solve still runs in the background.
TIME_LIMIT_STATUS = "Time_Limit_Exceeded"
#: Status of a step without a solve because the state estimate is not valid (:meth:`hold`).
ESTIMATE_INVALID_STATUS = "Estimate_Invalid"
BUSY_STATUS = "Solver_Busy"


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
        self._lay = Layout(self.n, self.config, params)
        self._build()
        self.build_time_s = time.perf_counter() - build_start
        self._previous: dict[str, np.ndarray] | None = None
        # The last fresh plan and the call that solved it (for the fallback plan).
        self._calls = 0
        self._fresh_u: np.ndarray | None = None
        self._fresh_call = 0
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
        # CasADi's fatrop interface starts a solve from the primal guess alone (its
        # multipliers come from fatrop's own initialisation), so a dual guess is only
        # shifted and handed over to IPOPT.
        self._dual_guess = self.config.solver != "fatrop"

    # -- construction -------------------------------------------------------------------
    def cache_key(self) -> str:
        """Hash of everything that defines the generated NLP functions
        (:func:`degwec_mpc.codegen.cache_key`)."""
        return cache_key(self.params, self.config)

    def _build(self) -> None:
        cfg, lay = self.config, self._lay
        self._inc = increment_function(self.params, cfg, lay, self.n)
        self._inc_buffer = None
        self._buffers: dict[int, tuple] = {}
        mode = cfg.codegen
        if mode != "none" and find_compiler() is None:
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
        nlp = build_nlp(self.params, cfg, lay)
        self._cold, self._warm = self._make_solvers(nlp, {})

    def _make_solvers(self, nlp_or_path, extra: dict) -> tuple[ca.Function, ca.Function]:
        cfg, lay = self.config, self._lay
        plugin, cold_opts = solver_options(cfg, lay, warm=False)
        cold = ca.nlpsol("mpc_cold", plugin, nlp_or_path, {**cold_opts, **extra})
        if not cfg.warm_start:
            return cold, cold
        _, warm_opts = solver_options(cfg, lay, warm=True)
        if warm_opts == cold_opts:
            return cold, cold
        return cold, ca.nlpsol("mpc_warm", plugin, nlp_or_path, {**warm_opts, **extra})

    def _solvers_from_library(self, cached: bool) -> tuple[ca.Function, ca.Function]:
        """Load (``cached``) or compile-then-load the NLP functions as a shared library."""
        if cached:
            lib, self.compile_time_s = cached_library(self.params, self.config, self._lay)
        else:
            # JIT: compiled on every construction, kept for the controller's lifetime.
            self._jit_dir, lib, self.compile_time_s = jit_library(self.params, self.config,
                                                                  self._lay)
        self.library_path = str(lib)
        # The costs along a prediction (MpcSolution.xi), compiled too: 0.4 -> 0.1 ms.
        self._inc = ca.external(INCREMENT_FUNCTION, str(lib)).map(self.n)
        return self._make_solvers(str(lib), {})

    # -- solving ------------------------------------------------------------------------
    def warm_up(self) -> float:
        """Solve twice (cold, then warm) from the model's initial state with no excitation
        and forget both: the first solve of a run then costs its iterations, not the first
        touch of the solver's code and memory (docs/performance.md has what that is worth
        in real time).  Every later result is the same bit for bit: each call builds a new
        fatrop solver, and nothing else carries over (the warm start, the counters and the
        last fresh plan are restored).  Returns the wall time taken [s]."""
        start = time.perf_counter()
        saved = (self._calls, self._fresh_u, self._fresh_call, self.solves, self.failures,
                 self.time_limit_hits, self._inject_failures)
        self._inject_failures = 0
        try:
            for _ in range(2):
                self.solve(self.params.initial_state, 0.0, np.zeros(self.n + 1), (0.5, 0.5))
        finally:
            (self._calls, self._fresh_u, self._fresh_call, self.solves, self.failures,
             self.time_limit_hits, self._inject_failures) = saved
            self._previous = None
        return time.perf_counter() - start

    def reset(self) -> None:
        """Forget the warm start (the next solve is cold); the last fresh plan, which a
        fallback plan is shifted from, stays."""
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
        if not self._dual_guess:
            return {"x0": prev["z"]}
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

        Every call is one sampling period after the previous one: a fallback plan is the last
        fresh plan shifted by the number of calls since it (:mod:`degwec_mpc.fallback`).
        """
        self._calls += 1
        x0, u0, forecast, w = check_solve_inputs(x0, u0, forecast, weights, self.n,
                                                 self.params.u_max)
        if np.abs(forecast).max() > MAX_ABS_EXCITATION_NM or \
                (np.abs(x0) / self._state_magnitude).max() > MAX_RELATIVE_STATE:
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
        prev = {"z": z[lay.shift_w]}
        if self._dual_guess:
            prev["lam_x"] = np.asarray(result["lam_x"]).reshape(-1)[lay.shift_w]
            prev["lam_g"] = np.asarray(result["lam_g"]).reshape(-1)[lay.shift_g]
        if lay.Y_idx is not None:
            # Integrators restart from zero each solve: remove the first interval's increment.
            prev["z"][lay.Y_idx] -= z[lay.Y_idx[1]][None, :]
        self._previous = prev
        self._fresh_u, self._fresh_call = u.copy(), self._calls
        return MpcSolution(u=u, xi=xi, status=stats["return_status"], success=True,
                           iterations=stats["iter_count"], solve_time_s=elapsed,
                           objective=float(np.asarray(result["f"]).reshape(-1)[0]),
                           retried_cold=retried)

    def hold(self, x0, u0: float, forecast, status: str) -> MpcSolution:
        """The fallback plan of this step without a solve, reported with ``status`` (e.g.
        ``Estimate_Invalid``: the state the solve would start from is not known); counted
        like a step, not as a solver failure."""
        self._calls += 1
        x0, u0, forecast, _ = check_solve_inputs(x0, u0, forecast, (0.5, 0.5), self.n,
                                                 self.params.u_max)
        return self._fallback(x0, u0, forecast, {"return_status": status, "iter_count": 0},
                              0.0, False)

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
        if success and not np.isfinite(np.asarray(result["x"])).all():
            out["success"], out["return_status"] = False, "Non_Finite_Solution"
        return result, out

    #: Inputs of an nlpsol Function that a solve sets, and the outputs it reads.
    _SOLVER_INPUTS = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")
    _SOLVER_OUTPUTS = ("x", "f", "lam_x", "lam_g")

    def _evaluate(self, solver, inputs: dict[str, np.ndarray]):
        """``(result, stats)`` of one solver call, through the Function's buffer interface.

        CasADi converts NumPy arguments of a normal call element by element, ~0.4 ms for
        the eight vectors of ~850 values and the four results of a solve; the buffer reads
        and writes arrays in place.  Each solver Function keeps its own input and output
        arrays, registered with its buffer once: a call copies the inputs into them, and the
        results it returns are those arrays (valid until the next call of the same solver).
        Anything that is not a CasADi Function (a test's wrapper) is called normally.  An
        input not given is zero.
        """
        if not isinstance(solver, ca.Function):
            return solver(**inputs), solver.stats()
        entry = self._buffers.get(id(solver))
        if entry is None:
            buffer, evaluate = solver.buffer()
            slots_in = []
            for name in self._SOLVER_INPUTS:
                index = solver.index_in(name)
                arr = np.zeros(solver.nnz_in(index))
                buffer.set_arg(index, memoryview(arr))
                slots_in.append((name, arr))
            outputs = {}
            for name in self._SOLVER_OUTPUTS:
                index = solver.index_out(name)
                outputs[name] = np.empty(solver.nnz_out(index))
                buffer.set_res(index, memoryview(outputs[name]))
            entry = self._buffers[id(solver)] = (solver, buffer, evaluate, slots_in, outputs)
        _, buffer, evaluate, slots_in, outputs = entry
        for name, arr in slots_in:
            value = inputs.get(name)
            if value is None:
                arr.fill(0.0)
                continue
            value = np.asarray(value, dtype=float).reshape(-1)
            if value.size != arr.size:
                raise ValueError(f"solver input {name!r} has {value.size} values: expected "
                                 f"{arr.size}")
            arr[:] = value
        try:
            evaluate()
        except SystemError as exc:
            # Ctrl-C inside the compiled solver: the call returns with the interrupt pending,
            # which Python reports as a SystemError caused by it; pass the interrupt on.
            if isinstance(exc.__cause__, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            raise
        return outputs, buffer.stats()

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
        """The fallback plan of :func:`degwec_mpc.fallback.fallback_plan` (the last fresh
        plan shifted by the periods since it, else u = 0), predicted with the model."""
        status = str(stats.get("return_status", "unknown"))
        u, kind = fallback_plan(self._fresh_u, self._calls - self._fresh_call, u0, self.n,
                                self.params.u_max)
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
