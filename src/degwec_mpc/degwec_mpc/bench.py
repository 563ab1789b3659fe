"""Solver benchmark of the MPC: several configurations on one closed loop, in one process.

Public API
----------
BenchScenario
    Wave excitation, duration, horizon, weights of the closed loop (nominal plant).
run_configuration(name, scenario, params=None)
    One closed loop with one configuration; returns a :class:`BenchResult`.
run_benchmark(names, scenario, params=None, progress=None)
    Every configuration in ``names`` (the baseline first), ratios to the baseline's median.
horizon_study(name, scenario, horizons_s, params=None)
    Per-step solve time of one configuration over several horizons.
time_system(duration_s)
    Wall time of ``degwec simulate`` and ``degwec run`` for one scenario (when both exist).
format_table(results), format_horizons(rows)
    Plain-text tables.

The baseline (``"baseline"``) is :class:`degwec_mpc.baseline.BaselineController`, every other
name is a key of :data:`degwec_mpc.config.CONFIGURATIONS` (``"default"`` = ``MpcConfig()``).
Per-step solve time is the wall time of ``controller.solve`` (the whole call, Python included);
the loops of all configurations advance together, one step each in turn, so that load from
other processes affects them alike (``interleave=False`` runs them one after the other);
the first solve is reported on its own, construction (graph, derivatives, compilation or
library load) separately again.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from degwec_mpc.baseline import BaselineController
from degwec_mpc.config import CONFIGURATIONS, MpcConfig
from degwec_mpc.controller import MpcController
from degwec_plant.params import ModelParams, default_params
from degwec_plant.plant_sim import PlantSimulator

__all__ = [
    "BASELINE",
    "DEFAULT_CONFIGURATIONS",
    "BenchScenario",
    "BenchResult",
    "run_configuration",
    "run_benchmark",
    "horizon_study",
    "time_system",
    "format_table",
    "format_horizons",
    "make_controller",
]

BASELINE = "baseline"

#: Configurations measured when none are named (the IPOPT option variants ``ipopt-lbfgs`` and
#: ``ipopt-adaptive`` are selectable but not run by default).
DEFAULT_CONFIGURATIONS = ("baseline", "default", "ipopt", "fatrop-slack", "ipopt-slack",
                          "integrators", "unscaled", "sx-vm", "map-vm", "jit")


@dataclasses.dataclass(frozen=True)
class BenchScenario:
    """The closed loop every configuration runs."""

    excitation: Callable[[np.ndarray], np.ndarray]
    """Wave excitation torque ``d(t)`` [N m] for an array of times [s]."""
    label: str = "synthetic"
    """What the excitation is (reported)."""
    duration_s: float = 600.0
    """Closed-loop duration [s]."""
    horizon_s: float = 60.0
    """MPC horizon [s]."""
    step_s: float = 0.5
    """MPC step = sampling period [s]."""
    weights: tuple[float, float] = (0.6, 0.4)
    """Fixed (w1, w2)."""

    def __post_init__(self) -> None:
        for name in ("duration_s", "horizon_s", "step_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        if self.duration_s < 2 * self.step_s:
            raise ValueError(f"duration_s = {self.duration_s!r}: expected at least two steps "
                             f"({2 * self.step_s} s)")


@dataclasses.dataclass
class BenchResult:
    """Figures of one configuration's closed loop."""

    name: str
    build_s: float
    """Construction wall time (graph, derivatives, compilation or library load) [s]."""
    compile_s: float
    """Part of ``build_s`` spent compiling C code [s] (0 when a cached library was loaded)."""
    first_solve_s: float
    """Wall time of the first (cold) solve [s]."""
    median_ms: float
    p95_ms: float
    max_ms: float
    """Per-step solve time over the steps after the first [ms]."""
    iterations_median: float
    iterations_mean: float
    failures: int
    steps: int
    J1: float
    """Closed-loop J1 (integral part) [MJ]."""
    J2: float
    """Closed-loop damage [-]."""
    ratio: float = float("nan")
    """This median / the baseline's median of the same run."""
    codegen: str = ""
    """Code generation actually used."""
    error: str = ""
    """Non-empty when the configuration could not run."""

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def make_controller(name: str, params: ModelParams, horizon_s: float, step_s: float,
                    variants: Mapping[str, Mapping[str, Any]] | None = None):
    """Controller of configuration ``name``: ``"baseline"``, a key of ``variants`` (overrides
    of ``MpcConfig()``, e.g. from a benchmark script) or a key of CONFIGURATIONS."""
    if name == BASELINE:
        return BaselineController(params, MpcConfig(horizon_s=horizon_s, step_s=step_s))
    known = {**CONFIGURATIONS, **(variants or {})}
    if name not in known:
        raise ValueError(f"configuration {name!r}: expected {BASELINE!r} or one of "
                         f"{sorted(known)}")
    config = MpcConfig(horizon_s=horizon_s, step_s=step_s, **known[name])
    return MpcController(params, config)


class _Loop:
    """One configuration's closed loop, advanced one step at a time."""

    def __init__(self, name: str, scenario: BenchScenario, params: ModelParams,
                 variants: Mapping[str, Mapping[str, Any]] | None = None) -> None:
        self.name, self.scenario = name, scenario
        start = time.perf_counter()
        self.mpc = make_controller(name, params, scenario.horizon_s, scenario.step_s,
                                   variants)
        self.build_s = time.perf_counter() - start
        self.plant = PlantSimulator(params, scenario.step_s, scenario.excitation,
                                    mode="nominal")
        self.offsets = scenario.step_s * np.arange(self.mpc.n + 1)
        self.steps = int(round(scenario.duration_s / scenario.step_s))
        self.times = np.empty(self.steps)
        self.iterations = np.empty(self.steps)
        self.k = 0

    def step(self) -> None:
        plant = self.plant
        forecast = self.scenario.excitation(plant.t + self.offsets)
        start = time.perf_counter()
        sol = self.mpc.solve(plant.x, plant.u, forecast, self.scenario.weights)
        self.times[self.k] = time.perf_counter() - start
        self.iterations[self.k] = sol.iterations
        plant.advance(sol.u[1])
        self.k += 1

    def result(self) -> BenchResult:
        rest = self.times[1:] * 1e3
        mpc = self.mpc
        return BenchResult(
            name=self.name, build_s=self.build_s,
            compile_s=float(getattr(mpc, "compile_time_s", 0.0)),
            first_solve_s=float(self.times[0]), median_ms=float(np.median(rest)),
            p95_ms=float(np.percentile(rest, 95)), max_ms=float(np.max(rest)),
            iterations_median=float(np.median(self.iterations)),
            iterations_mean=float(np.mean(self.iterations)), failures=int(mpc.failures),
            steps=self.steps, J1=self.plant.J1, J2=self.plant.J2,
            codegen=str(getattr(mpc, "codegen_active", "")))


def run_configuration(name: str, scenario: BenchScenario,
                      params: ModelParams | None = None,
                      variants: Mapping[str, Mapping[str, Any]] | None = None) -> BenchResult:
    """Run the closed loop of ``scenario`` with configuration ``name``."""
    loop = _Loop(name, scenario, params or default_params(), variants)
    for _ in range(loop.steps):
        loop.step()
    return loop.result()


def _failed(name: str, err: Exception) -> BenchResult:
    nan = float("nan")
    return BenchResult(name=name, build_s=nan, compile_s=nan, first_solve_s=nan, median_ms=nan,
                       p95_ms=nan, max_ms=nan, iterations_median=nan, iterations_mean=nan,
                       failures=-1, steps=0, J1=nan, J2=nan,
                       error=f"{type(err).__name__}: {err}"[:300])


def run_benchmark(names: Sequence[str], scenario: BenchScenario,
                  params: ModelParams | None = None,
                  progress: Callable[[BenchResult], None] | None = None,
                  interleave: bool = True,
                  variants: Mapping[str, Mapping[str, Any]] | None = None) -> list[BenchResult]:
    """Run every configuration (the baseline first, if listed) and fill in the ratios.

    ``variants`` names further configurations (overrides of ``MpcConfig()``) besides those of
    CONFIGURATIONS.

    With ``interleave`` (default) all closed loops advance together, one step of each in
    turn, so that a change of the machine's load during the run (other processes) affects
    every configuration alike and the ratios stay meaningful; otherwise one loop after the
    other.
    """
    names = list(dict.fromkeys(names))
    known = {**CONFIGURATIONS, **(variants or {})}
    for name in names:
        if name != BASELINE and name not in known:
            raise ValueError(f"configuration {name!r}: expected {BASELINE!r} or one of "
                             f"{sorted(known)}")
    if BASELINE in names:
        names.remove(BASELINE)
        names.insert(0, BASELINE)
    params = params or default_params()
    results: dict[str, BenchResult] = {}
    if interleave:
        loops = []
        for name in names:
            try:
                loops.append(_Loop(name, scenario, params, variants))
            except (RuntimeError, ValueError, OSError) as err:
                results[name] = _failed(name, err)
        steps = loops[0].steps if loops else 0
        for _ in range(steps):
            for loop in list(loops):
                try:
                    loop.step()
                except (RuntimeError, ValueError) as err:
                    results[loop.name] = _failed(loop.name, err)
                    loops.remove(loop)
        for loop in loops:
            results[loop.name] = loop.result()
        for name in names:
            if progress:
                progress(results[name])
    else:
        for name in names:
            try:
                results[name] = run_configuration(name, scenario, params, variants)
            except (RuntimeError, ValueError, OSError) as err:
                results[name] = _failed(name, err)
            if progress:
                progress(results[name])
    ordered = [results[name] for name in names]
    base = results.get(BASELINE)
    for r in ordered:
        if base is not None and not base.error and base.median_ms > 0:
            r.ratio = r.median_ms / base.median_ms
    return ordered


def horizon_study(name: str, scenario: BenchScenario, horizons_s: Sequence[float],
                  params: ModelParams | None = None) -> list[dict[str, float]]:
    """Per-step solve time of configuration ``name`` for each horizon.

    The loops of all horizons advance together, one step each in turn (as in
    :func:`run_benchmark`), so that the machine's load affects them alike.  Besides the
    median per step, the median time per solver iteration is reported: the iteration count
    itself grows a little with the horizon, the cost of an iteration is what a
    structure-exploiting solver keeps linear in N.
    """
    params = params or default_params()
    loops = [_Loop(name, dataclasses.replace(scenario, horizon_s=float(h)), params)
             for h in horizons_s]
    for _ in range(loops[0].steps if loops else 0):
        for loop in loops:
            loop.step()
    rows = []
    for loop in loops:
        r = loop.result()
        n = loop.mpc.n
        per_iter = loop.times[1:] * 1e3 / np.maximum(loop.iterations[1:], 1)
        rows.append({"horizon_s": loop.scenario.horizon_s, "N": n, "median_ms": r.median_ms,
                     "p95_ms": r.p95_ms, "iterations_median": r.iterations_median,
                     "ms_per_iteration": float(np.median(per_iter)),
                     "median_us_per_interval": 1e3 * r.median_ms / n,
                     "build_s": r.build_s, "compile_s": r.compile_s, "failures": r.failures})
    return rows


def time_system(duration_s: float, extra_args: Sequence[str] = ()) -> dict[str, Any]:
    """Wall time of ``degwec simulate`` and ``degwec run`` for the same scenario.

    Returns ``{"simulate_s", "run_s", "ratio"}``, or ``{"error": ...}`` when a command fails.
    Both run as subprocesses of the ``degwec`` command (package degwec_cli, which depends on
    this package: it is not imported here), with the scenario options ``extra_args``; the run
    is in the exported ``ROS_DOMAIN_ID`` (the ROS default when unset), like any ``degwec
    run``.
    """
    out: dict[str, Any] = {"duration_s": duration_s}
    for command in ("simulate", "run"):
        cmd = [sys.executable, "-m", "degwec_cli.main", command, "--duration",
               str(duration_s), *extra_args]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
        out[f"{command}_s"] = time.perf_counter() - start
        if proc.returncode != 0:
            out["error"] = f"{command} exited {proc.returncode}: {proc.stderr[-300:]}"
            return out
    out["ratio"] = out["run_s"] / out["simulate_s"]
    return out


def _fmt(value: float, spec: str) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, spec)


def format_table(results: Sequence[BenchResult]) -> str:
    """The benchmark table (one row per configuration)."""
    header = (f"{'configuration':<14} {'build s':>8} {'compile s':>9} {'first ms':>9} "
              f"{'median ms':>9} {'p95 ms':>8} {'max ms':>8} {'iter':>5} {'fail':>4} "
              f"{'J1 MJ':>11} {'J2':>10} {'ratio':>7}")
    lines = [header, "-" * len(header)]
    for r in results:
        if r.error:
            lines.append(f"{r.name:<14} error: {r.error}")
            continue
        lines.append(
            f"{r.name:<14} {_fmt(r.build_s, '8.2f')} {_fmt(r.compile_s, '9.2f')} "
            f"{_fmt(r.first_solve_s * 1e3, '9.1f')} {_fmt(r.median_ms, '9.2f')} "
            f"{_fmt(r.p95_ms, '8.2f')} {_fmt(r.max_ms, '8.1f')} "
            f"{_fmt(r.iterations_median, '5.0f')} {r.failures:>4d} {_fmt(r.J1, '11.6f')} "
            f"{_fmt(r.J2, '10.7f')} {_fmt(r.ratio, '7.4f')}")
    return "\n".join(lines)


def format_horizons(rows: Sequence[dict[str, float]]) -> str:
    """The horizon study table, with linear fits of the per-step and per-iteration times."""
    header = (f"{'horizon s':>9} {'N':>4} {'median ms':>9} {'p95 ms':>8} {'iter':>5} "
              f"{'ms/iter':>8} {'us/interval':>11}")
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(f"{r['horizon_s']:9.1f} {r['N']:4d} {r['median_ms']:9.2f} "
                     f"{r['p95_ms']:8.2f} {r['iterations_median']:5.0f} "
                     f"{r['ms_per_iteration']:8.3f} {r['median_us_per_interval']:11.1f}")
    if len(rows) >= 2:
        n = np.array([r["N"] for r in rows], dtype=float)
        for key, label in (("median_ms", "per step"), ("ms_per_iteration", "per iteration")):
            t = np.array([r[key] for r in rows])
            slope, intercept = np.polyfit(n, t, 1)
            exponent = np.polyfit(np.log(n), np.log(t), 1)[0]
            lines.append(f"{label}: {intercept:.3f} ms + {slope * 1e3:.2f} us * N; log-log "
                         f"slope {exponent:.2f} (1 = linear in N)")
    return "\n".join(lines)
