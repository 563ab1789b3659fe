#!/usr/bin/env python3
"""Where one MPC step's time goes: the solve call split into Python, CasADi and fatrop parts.

    bench/profile_mpc.py                                  # the check case (seed 4, 600 s)
    bench/profile_mpc.py --wave-column seed_1_Nm --duration 300
    bench/profile_mpc.py --set tol=1e-6 --set compiler_flags=-O3,-march=native
    bench/profile_mpc.py --python                         # also cProfile the Python side
    bench/profile_mpc.py --functions                      # also time each NLP function alone

One offline closed loop (nominal plant, fixed weights) with one configuration (``MpcConfig``
with the ``--set`` overrides).  Every step records the wall time of the whole
``MpcController.solve`` call, of the solver Function's call inside it, and fatrop's own
timers of that solve (``stats()["fatrop"]``: initialisation, function evaluations,
the search direction's factorisation and solve, the rest: line search, filter, updates),
and CasADi's count of each NLP function's calls.  The table gives the median and the mean
per step of each part.  ``--python`` runs the loop once more under cProfile and lists the
Python functions of the step by their own time (cProfile slows Python down, so compare
these among themselves only).  ``--functions`` times each NLP function of the compiled
library alone, through its buffer at fixed random arguments (best of five batches).
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import sys
import time
from pathlib import Path

import _env  # noqa: F401  (says how to get into the project's environment)
import casadi as ca
import numpy as np

from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import MpcController
from degwec_plant.params import default_params
from degwec_plant.plant_sim import PlantSimulator
from degwec_plant.wave_records import WaveRecord

ROOT = Path(__file__).resolve().parent.parent
EXCERPT = ROOT / "tests" / "data" / "wave_records_excerpt.csv"
FATROP_PARTS = ("initialization_time", "eval_obj_time", "eval_grad_time", "eval_cv_time",
                "eval_jac_time", "eval_hess_time", "compute_sd_time", "duinf_time")
NLP_FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def parse_value(text: str):
    """A ``--set`` value: a number, a bool, a tuple (comma-separated) or a string."""
    if "," in text:
        return tuple(t for t in text.split(",") if t)
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def config_from(sets: list[str]) -> MpcConfig:
    changes = {}
    for item in sets:
        name, _, text = item.partition("=")
        changes[name] = parse_value(text)
    return MpcConfig(**changes)


class Recorder:
    """Wraps a controller's solver call and keeps each call's wall time and statistics."""

    def __init__(self, mpc: MpcController) -> None:
        self.rows: list[dict] = []
        self._inner = mpc._evaluate
        self._counts: dict[int, dict[str, float]] = {}
        self._mpc = mpc
        self._evaluate_s = 0.0
        mpc._evaluate = self

    def __call__(self, solver, inputs):
        self._evaluate_s = 0.0
        start = time.perf_counter()
        result, stats = self._inner(solver, inputs)
        wall = time.perf_counter() - start
        self._time_evaluations()
        extra = time.perf_counter()
        entry = self._mpc._buffers.get(id(solver))
        if entry is not None:
            entry[1].stats()  # once more, timed: what the call spent on it
        extra = time.perf_counter() - extra
        row = {"call": wall, "evaluate": self._evaluate_s, "stats": extra,
               "iter": stats.get("iter_count", 0)}
        fatrop = stats.get("fatrop", {})
        for key in FATROP_PARTS + ("time_total",):
            row[key] = fatrop.get(key, 0.0)
        before = self._counts.setdefault(id(solver), {})
        for name in NLP_FUNCTIONS:
            count = stats.get(f"n_call_{name}", 0)
            row[f"n_{name}"] = count - before.get(name, 0)
            before[name] = count
        self.rows.append(row)
        return result, stats

    def _time_evaluations(self) -> None:
        """Time the buffer's evaluation itself from the next call on (without ``stats()``)."""
        for key, entry in list(self._mpc._buffers.items()):
            solver, buffer, evaluate, slots_in, slots_out = entry
            if getattr(evaluate, "timed", False):
                continue

            def timed(evaluate=evaluate):
                start = time.perf_counter()
                evaluate()
                self._evaluate_s = time.perf_counter() - start

            timed.timed = True
            self._mpc._buffers[key] = (solver, buffer, timed, slots_in, slots_out)


def time_function(function: ca.Function, calls: int = 2000) -> float:
    """Best wall time of one call [us] of ``function`` through its buffer, random arguments."""
    buffer, evaluate = function.buffer()
    rng = np.random.default_rng(0)
    keep = []
    for i in range(function.n_in()):
        keep.append(rng.random(function.nnz_in(i)))
        buffer.set_arg(i, memoryview(keep[-1]))
    for i in range(function.n_out()):
        keep.append(np.empty(function.nnz_out(i)))
        buffer.set_res(i, memoryview(keep[-1]))
    evaluate()
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls // 5):
            evaluate()
        best = min(best, (time.perf_counter() - start) / (calls // 5))
    return best * 1e6


def closed_loop(mpc: MpcController, excitation, duration_s: float, weights):
    plant = PlantSimulator(mpc.params, mpc.config.step_s, excitation, mode="nominal")
    offsets = mpc.config.step_s * np.arange(mpc.n + 1)
    times, fails = [], 0
    for _ in range(int(round(duration_s / mpc.config.step_s))):
        forecast = excitation(plant.t + offsets)
        start = time.perf_counter()
        sol = mpc.solve(plant.x, plant.u, forecast, weights)
        times.append(time.perf_counter() - start)
        fails += not sol.success
        plant.advance(sol.u[1])
    return np.array(times), fails, plant


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wave-record", default=str(EXCERPT), metavar="FILE")
    parser.add_argument("--wave-column", default="seed_4_Nm", metavar="NAME")
    parser.add_argument("--duration", type=float, default=600.0, metavar="S")
    parser.add_argument("--w2", type=float, default=0.4)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="an MpcConfig field, e.g. tol=1e-6 or "
                             "compiler_flags=-O3,-march=native (repeatable)")
    parser.add_argument("--python", action="store_true",
                        help="also profile the Python side with cProfile (a second loop)")
    parser.add_argument("--functions", action="store_true",
                        help="also time each NLP function of the compiled library alone")
    args = parser.parse_args(argv)
    config = config_from(args.set)
    record = WaveRecord.from_csv(args.wave_record, args.wave_column)
    weights = (1.0 - args.w2, args.w2)
    mpc = MpcController(default_params(), config)
    rec = Recorder(mpc)
    times, fails, plant = closed_loop(mpc, record.excitation, args.duration, weights)
    rows = rec.rows[2:]  # the first (cold) solve and the first warm one apart
    steps = times[2:] * 1e3
    call = np.array([r["call"] for r in rows]) * 1e3
    evaluate = np.array([r["evaluate"] for r in rows]) * 1e3
    stats_ms = np.array([r["stats"] for r in rows]) * 1e3
    steps = steps - stats_ms  # the second, timed stats() call is not part of a step
    total = np.array([r["time_total"] for r in rows]) * 1e3
    parts = {k: np.array([r[k] for r in rows]) * 1e3 for k in FATROP_PARTS}
    rest = total - sum(parts.values())
    lines = [("whole solve() call", steps),
             ("  Python in solve() (inputs, parameters, warm start, results)", steps - call),
             ("  Python around the buffer's evaluation (arguments, outputs)",
              call - evaluate - stats_ms),
             ("  the solver's stats() (its dict converted to Python)", stats_ms),
             ("  the solver Function's evaluation (CasADi nlpsol + fatrop)", evaluate),
             ("    CasADi around fatrop (set-up, copies, solver create/destroy)",
              evaluate - total),
             ("    fatrop total", total)]
    labels = {"initialization_time": "initialisation (eq. multipliers)",
              "eval_obj_time": "objective", "eval_grad_time": "objective gradient",
              "eval_cv_time": "constraint values", "eval_jac_time": "constraint Jacobian",
              "eval_hess_time": "Lagrangian Hessian",
              "compute_sd_time": "search direction (Riccati factorisation + solves)",
              "duinf_time": "dual infeasibility"}
    for key in FATROP_PARTS:
        lines.append((f"      {labels[key]}", parts[key]))
    lines.append(("      rest (line search, filter, updates, convergence test)", rest))
    mean_steps = float(np.mean(steps))
    print(f"{args.wave_column}, {args.duration:g} s, {len(steps)} warm steps; config "
          f"{args.set or 'default'}; {fails} failures; J1 {plant.J1:.7f} MJ, J2 "
          f"{plant.J2:.8f}")
    print(f"{'part':<70} {'median ms':>9} {'mean ms':>8} {'share':>6}")
    for label, values in lines:
        print(f"{label:<70} {np.median(values):9.3f} {np.mean(values):8.3f} "
              f"{np.mean(values) / mean_steps:6.1%}")
    iters = np.array([r["iter"] for r in rows])
    print(f"iterations per step: median {np.median(iters):.0f}, mean {np.mean(iters):.2f}; "
          f"p95 of the whole call {np.percentile(steps, 95):.3f} ms")
    counts = ", ".join(f"{name} {np.mean([r[f'n_{name}'] for r in rows]):.2f}"
                       for name in NLP_FUNCTIONS)
    print(f"NLP function calls per step (mean): {counts}")
    if args.functions and mpc.library_path:
        timed = ", ".join(f"{name} {time_function(ca.external(name, mpc.library_path)):.1f}"
                          for name in NLP_FUNCTIONS)
        print(f"one call of each NLP function alone [us]: {timed}")
    if args.python:
        mpc2 = MpcController(default_params(), config)
        profiler = cProfile.Profile()
        profiler.enable()
        closed_loop(mpc2, record.excitation, args.duration, weights)
        profiler.disable()
        stats = pstats.Stats(profiler, stream=sys.stdout)
        n = len(times)
        print(f"\nPython functions by own time, per step (cProfile, {n} steps):")
        entries = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:18]
        for (file, line, name), (_, calls, tottime, cumtime, _) in entries:
            where = f"{Path(file).name}:{line}({name})"
            print(f"  {where:<60} {tottime / n * 1e3:8.3f} ms own {cumtime / n * 1e3:8.3f} "
                  f"ms with callees, {calls / n:.1f} calls")
    return 0


if __name__ == "__main__":
    sys.exit(main())
