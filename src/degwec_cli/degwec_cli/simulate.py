"""``degwec simulate``: the offline closed loop (no ROS), and the scenario options it shares.

The scenario options defined here (:func:`add_scenario_arguments`,
:func:`scenario_from_args`) are reused by ``degwec run`` so both commands accept the same
flags and build the same :class:`~degwec_system.scenario.Scenario`.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from degwec_cli.paths import check_dir, check_file, replacing
from degwec_plant.excitation import WaveError
from degwec_plant.params import ParameterError
from degwec_plant.wave_spec import ScenarioError
from degwec_system.closed_loop import run_closed_loop, write_trace_csv
from degwec_system.options import (
    FORECAST_OPTIONS,
    SCENARIO_OPTIONS,
    Option,
    forecast_fields,
    scenario_from_options,
)
from degwec_system.scenario import Scenario

__all__ = ["add_arguments", "main", "add_scenario_arguments", "scenario_from_args", "add_option",
           "print_summary", "write_summary", "check_output_arguments",
           "add_forecast_arguments", "forecast_from_args", "Progress"]


def add_option(group, option: Option, **overrides) -> None:
    """One row of :mod:`degwec_system.options` as an argparse option (``--name-with-dashes``,
    dest ``name``)."""
    kw: dict = {"dest": option.name, "default": option.default, "help": option.help}
    if option.kind == "bool":
        kw["action"] = "store_true"
    elif option.kind == "choice":
        kw["choices"] = option.choices
    elif option.kind == "pairs":
        kw["action"] = "append"
        kw["default"] = None
    elif option.kind == "float_or_off":
        kw["type"] = str
    else:
        kw["type"] = {"int": int, "str": str}.get(option.kind, float)
    if option.metavar and option.kind != "bool":
        kw["metavar"] = option.metavar
    kw.update(overrides)
    group.add_argument(option.flag, **kw)


def add_forecast_arguments(group, model: bool = True, forecast_error: float = 0.0) -> None:
    """The forecast model and its options (scenario commands and the experiment commands).

    ``model=False``: only the options of the models, for a command that runs several
    (``forecast-study``); ``forecast_error`` is the default of ``--forecast-error``.
    """
    for option in FORECAST_OPTIONS:
        if option.name == "forecast" and not model:
            continue
        overrides = {"default": forecast_error} if option.name == "forecast_error" else {}
        add_option(group, option, **overrides)


def forecast_from_args(args: argparse.Namespace) -> dict:
    """The WaveSpec forecast fields of :func:`add_forecast_arguments`' options."""
    return forecast_fields(vars(args))


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Options describing one closed-loop scenario (shared by simulate and run)."""
    groups: dict[str, object] = {}
    for option in SCENARIO_OPTIONS:
        if option.group not in groups:
            groups[option.group] = parser.add_argument_group(option.group)
        add_option(groups[option.group], option)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the scenario; raises :class:`ScenarioError` with the offending option."""
    return scenario_from_options(vars(args))


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--summary", metavar="FILE", default="",
                        help="write the summary JSON here")
    parser.add_argument("--trace", metavar="FILE", default="",
                        help="write the per-step trace CSV here")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_output_arguments(parser)


def check_output_arguments(args: argparse.Namespace) -> None:
    """Refuse, before the run, output options naming paths that cannot be created.

    Checks ``--summary`` and ``--trace`` (files) and, where the command has them, ``--out``,
    ``--bag`` and ``--log-dir`` (directories); raises
    :class:`~degwec_cli.paths.OutputError`.
    """
    for option, attr, check in (("--out", "out", check_dir),
                                ("--summary", "summary", check_file),
                                ("--trace", "trace", check_file),
                                ("--bag", "bag", check_dir),
                                ("--log-dir", "log_dir", check_dir)):
        value = getattr(args, attr, "")
        if value:
            check(value, option)


def write_summary(path: str, summary: dict, option: str = "--summary") -> None:
    """Write the summary JSON in one piece (see :func:`~degwec_cli.paths.replacing`)."""
    with replacing(path, option) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n")


def weights_text(summary: dict) -> str:
    """How the weights were set in a run: ``fixed weights w2 = 0.4``, ``fixed index 8`` or
    ``final index 8 (3 changes)``."""
    scenario = summary.get("scenario", {})
    if not scenario.get("adaptive"):
        index = scenario.get("index", 0)
        return f"fixed index {index}" if index else f"fixed weights w2 = {scenario.get('w2', 0):g}"
    return f"final index {summary['final_index']} ({summary['index_changes']} changes)"


def energy_text(summary: dict) -> str:
    """J1 with what it means: ``J1 = -3.665674 MJ: 3.665674 MJ harvested (...)``.

    J1 is minus the energy harvested (< 0 when the DEG harvests).  J1 + ΔΨ adds the change
    of the energy stored in the flap and in the DEG's charge, Ψ(t) − Ψ(0), which jumps with
    every input pulse and is zero when nothing is harvested."""
    j1 = summary["J1_MJ"]
    harvested = f"{-j1:.6f} MJ harvested" if j1 < 0 else "none harvested"
    return (f"J1 = {j1:.6f} MJ: {harvested} (J1 < 0 harvests; J1 + ΔΨ = "
            f"{summary['J1_with_storage_MJ']:.6f} MJ counts the change of the energy stored "
            "in the flap and the DEG's charge)")


def print_summary(summary: dict, stream=None) -> None:
    stream = stream or sys.stdout  # looked up at call time (it may have been replaced)
    s = summary
    print(f"{energy_text(s)}, J2 = {s['J2']:.6g}, {s['mpc_steps']} steps over "
          f"{s['duration_s']:g} s", file=stream)
    ms = s["solve_ms"]
    print(f"solve time median {ms['median']:.1f} ms, p95 {ms['p95']:.1f} ms, "
          f"max {ms['max']:.1f} ms; failures {s['solver_failures']}, fallbacks "
          f"{s['fallbacks']}; {weights_text(s)}; wall time {s['wall_time_s']:.1f} s",
          file=stream)
    skill = s.get("forecast_skill")
    forecast = s.get("scenario", {}).get("wave", {}).get("forecast", "perfect")
    if skill and forecast != "perfect":  # (the perfect forecast's is 1)
        bands = ", ".join(f"{band} {'n/a' if value is None else f'{value:.3f}'}"
                          for band, value in skill.items())
        print(f"forecast {forecast}: skill by lead {bands}",
              file=stream)
    estimation = s.get("estimation")
    if estimation:
        nrmse = estimation.get("excitation_nrmse")
        cost = estimation.get("cost_ms") or {}
        print(f"estimation ({estimation.get('estimator', 'kf')}; {estimation.get('sensors')}): "
              f"excitation NRMSE {'n/a' if nrmse is None else f'{nrmse:.4f}'}, theta RMSE "
              f"{_deg(estimation.get('theta_rmse_rad'))}, {cost.get('median', 0.0):.2f} ms a "
              f"step, restarts {estimation.get('restarts', 0)}", file=stream)


def _deg(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 180.0 / 3.141592653589793:.4f}°"


class Progress:
    """Progress of a closed loop (steps done, elapsed, time left) on standard error.

    On a terminal one line rewritten in place at most twice a second; otherwise (a pipe, a
    log file) a full line every 5 s.  The time left is estimated from the steps after the
    first one (the first holds the start-up: the solver's build, the nodes' discovery), so
    it is shown from the second reported step on.
    """

    def __init__(self, stream=None) -> None:
        self._time = time.monotonic
        self._start = self._time()
        self._last: float | None = None
        self._first: tuple[int, float] | None = None
        self._stream = stream or sys.stderr
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self._every = 0.5 if self._tty else 5.0

    def __call__(self, done: int, total: int) -> None:
        now = self._time()
        if done > 0 and self._first is None:
            self._first = (done, now)
        if done < total and self._last is not None and now - self._last < self._every:
            return
        self._last = now
        elapsed = now - self._start
        left = "     - s"
        if self._first is not None and done > self._first[0]:
            rate = (now - self._first[1]) / (done - self._first[0])
            left = f"{rate * (total - done):6.1f} s"
        end = "\n" if done == total or not self._tty else "\r"
        print(f"  step {done}/{total}  elapsed {elapsed:6.1f} s  left {left}",
              end=end, file=self._stream, flush=True)


class Interruption:
    """Ctrl-C and SIGTERM of a closed loop, polled between steps.

    Inside the compiled solver a Python exception cannot be raised: CasADi checks for pending
    signals there and may answer an interrupt as a failed solve, so the loop would go on with
    a fallback plan.  The handlers only set a flag, and :meth:`check` (called after every
    step, with the progress) raises :class:`KeyboardInterrupt` in Python, between two steps,
    where nothing is half done.
    """

    def __init__(self) -> None:
        self.signal: int | None = None
        self.step = 0
        self._previous: dict = {}

    def __enter__(self) -> Interruption:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _note(self, signum, frame) -> None:
        self.signal = signum

    def progress(self, then=None):
        """A progress callback that checks for an interruption after calling ``then``."""
        def call(done: int, total: int) -> None:
            self.step = done
            if then is not None:
                then(done, total)
            if self.signal is not None:
                raise KeyboardInterrupt
        return call


def main(args: argparse.Namespace) -> int:
    try:
        scenario = scenario_from_args(args)
        check_output_arguments(args)
    except (ScenarioError, WaveError, ParameterError, ValueError) as exc:
        print(f"degwec simulate: error: {exc}", file=sys.stderr)
        return 2
    interruption = Interruption()
    try:
        with interruption:
            result = run_closed_loop(scenario, progress=interruption.progress(
                None if args.quiet else Progress()))
    except (ScenarioError, WaveError, ParameterError, ValueError) as exc:
        print(f"degwec simulate: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        unwritten = [f for f in (args.summary, args.trace) if f]
        lead = "\n" if not args.quiet and sys.stderr.isatty() else ""  # below the progress
        print(f"{lead}degwec simulate: interrupted after step {interruption.step} of "
              f"{scenario.n_steps}" + (f"; not written: {', '.join(unwritten)}"
                                       if unwritten else ""), file=sys.stderr)
        return 130
    if args.summary:
        write_summary(args.summary, result.summary)
    if args.trace:
        with replacing(args.trace, "--trace") as tmp:
            write_trace_csv(tmp, result.rows)
    print_summary(result.summary)
    return 0
