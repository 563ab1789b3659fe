"""``degwec simulate``: the offline closed loop (no ROS), and the scenario options it shares.

The scenario options defined here (:func:`add_scenario_arguments`,
:func:`scenario_from_args`) are reused by ``degwec run`` so both commands accept the same
flags and build the same :class:`~degwec_plant.scenario.Scenario`.
"""

from __future__ import annotations

import argparse
import json
import sys

from degwec_plant.scenario import FORECASTS, SUPERVISORS, Scenario, ScenarioError, WaveSpec

__all__ = ["add_arguments", "main", "add_scenario_arguments", "scenario_from_args",
           "print_summary", "write_summary", "check_output_arguments",
           "add_forecast_arguments", "forecast_from_args"]


def add_forecast_arguments(group, model: bool = True, forecast_error: float = 0.0) -> None:
    """The forecast model and its options (scenario commands and the experiment commands).

    ``model=False``: only the options of the models, for a command that runs several
    (``forecast-study``); ``forecast_error`` is the default of ``--forecast-error``.
    """
    d = WaveSpec(forecast="ar")
    if model:
        group.add_argument("--forecast", choices=FORECASTS, default="",
                           help="forecast model: perfect (the sea's own future), noisy "
                                "(perfect plus a random walk, --forecast-error), ar (causal: "
                                "an AR model of the past only); default: noisy with "
                                "--forecast-error > 0, else perfect")
    group.add_argument("--forecast-error", type=float, default=forecast_error, metavar="REL",
                       help="noisy: relative forecast error at the horizon end "
                            "(default %(default)s)")
    group.add_argument("--forecast-seed", type=int, default=0,
                       help="noisy: seed of the forecast error")
    group.add_argument("--ar-order", type=int, default=d.ar_order, metavar="P",
                       help="ar: number of AR coefficients (default %(default)s)")
    group.add_argument("--ar-window", type=float, default=d.ar_window_s, metavar="S",
                       help="ar: fit window of past data [s] (default %(default)s)")
    group.add_argument("--ar-fit-interval", type=float, default=d.ar_fit_interval_s,
                       metavar="S", help="ar: sampling interval of the AR model [s] "
                                         "(default %(default)s)")
    group.add_argument("--ar-refit-interval", type=float, default=d.ar_refit_interval_s,
                       metavar="S", help="ar: refit the model at every multiple of this "
                                         "time [s] (default %(default)s)")
    group.add_argument("--ar-ridge", type=float, default=d.ar_ridge, metavar="REL",
                       help="ar: ridge term of the fit, relative (default %(default)s)")


def forecast_from_args(args: argparse.Namespace) -> dict:
    """The WaveSpec forecast fields of :func:`add_forecast_arguments`' options."""
    return {"forecast": args.forecast, "forecast_error": args.forecast_error,
            "forecast_seed": args.forecast_seed, "ar_order": args.ar_order,
            "ar_window_s": args.ar_window, "ar_fit_interval_s": args.ar_fit_interval,
            "ar_refit_interval_s": args.ar_refit_interval, "ar_ridge": args.ar_ridge}


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Options describing one closed-loop scenario (shared by simulate and run)."""
    d = Scenario()
    wave = parser.add_argument_group("wave")
    wave.add_argument("--wave-record", metavar="FILE", default="",
                      help="CSV of recorded excitation (time column + torque columns); "
                           "default: the Bretschneider generator")
    wave.add_argument("--wave-column", metavar="NAME", default="",
                      help="column of --wave-record, e.g. seed_4_Nm")
    wave.add_argument("--seed", type=int, default=d.wave.seed,
                      help="seed of the generated sea (default %(default)s)")
    wave.add_argument("--wave-scale", type=float, default=d.wave.scale,
                      help="factor on the generated torque (default %(default)s)")
    wave.add_argument("--sea-schedule", metavar="FILE", default="",
                      help="YAML or CSV of sea states (t_s, Hs_m, Tp_s) the generated sea "
                           "follows; default: the stationary sea")
    add_forecast_arguments(parser.add_argument_group("forecast"))
    mpc = parser.add_argument_group("MPC and plant")
    mpc.add_argument("--horizon", type=float, default=d.horizon_s, metavar="S",
                     help="prediction horizon [s] (default %(default)s)")
    mpc.add_argument("--step", type=float, default=d.step_s, metavar="S",
                     help="MPC step = sampling period [s] (default %(default)s)")
    mpc.add_argument("--duration", type=float, default=d.duration_s, metavar="S",
                     help="simulated time [s] (default %(default)s)")
    mpc.add_argument("--plant", choices=("fine", "nominal"), default=d.plant,
                     help="plant integrator (default %(default)s; nominal = the MPC's model)")
    mpc.add_argument("--substeps", type=int, default=d.substeps,
                     help="RK4 sub-steps per period of the fine plant (default %(default)s)")
    mpc.add_argument("--t0", type=float, default=d.t0, metavar="S",
                     help="start time on the wave's time axis [s] (default %(default)s)")
    weights = parser.add_argument_group("weights and supervisor")
    weights.add_argument("--w2", type=float, default=d.w2,
                         help="fixed damage weight, w1 = 1 - w2 (default %(default)s)")
    weights.add_argument("--index", type=int, default=0, metavar="I",
                         help="weight index 1..n_w: fixed, or initial with --adaptive")
    weights.add_argument("--adaptive", action="store_true",
                         help="adapt the weight index (paper's heuristic); default index 6")
    weights.add_argument("--supervisor", choices=SUPERVISORS, default=d.supervisor,
                         help="rule of --adaptive: heuristic (the paper's) or budget (spends "
                              "the remaining budget over the remaining time; default "
                              "%(default)s)")
    weights.add_argument("--damage-target", type=float, default=d.damage_target,
                         metavar="J_D", help="damage budget J_d (default %(default)s)")
    weights.add_argument("--target-time", type=float, default=d.target_time_s, metavar="T_BD",
                         help="time t_bd at which J_d may be reached [s] (default %(default)s)")
    weights.add_argument("--eval-every", type=float, default=d.eval_every_s, metavar="S",
                         help="evaluation interval of the supervisor [s] (default %(default)s)")
    weights.add_argument("--n-weights", type=int, default=d.n_weights,
                         help="number of weight pairs (default %(default)s)")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the scenario; raises :class:`ScenarioError` with the offending option."""
    index = args.index
    if args.adaptive and index == 0:
        index = 6
    return Scenario(
        wave=WaveSpec(record=args.wave_record, column=args.wave_column, seed=args.seed,
                      scale=args.wave_scale, sea_schedule=args.sea_schedule,
                      **forecast_from_args(args)),
        duration_s=args.duration, horizon_s=args.horizon, step_s=args.step, plant=args.plant,
        substeps=args.substeps, t0=args.t0, w2=args.w2, index=index, adaptive=args.adaptive,
        damage_target=args.damage_target, target_time_s=args.target_time,
        eval_every_s=args.eval_every, n_weights=args.n_weights, supervisor=args.supervisor)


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
    :class:`~degwec_bringup.cli.paths.OutputError`.
    """
    from degwec_bringup.cli.paths import check_dir, check_file

    for option, attr, check in (("--out", "out", check_dir),
                                ("--summary", "summary", check_file),
                                ("--trace", "trace", check_file),
                                ("--bag", "bag", check_dir),
                                ("--log-dir", "log_dir", check_dir)):
        value = getattr(args, attr, "")
        if value:
            check(value, option)


def write_summary(path: str, summary: dict, option: str = "--summary") -> None:
    """Write the summary JSON in one piece (see :func:`~degwec_bringup.cli.paths.replacing`)."""
    from degwec_bringup.cli.paths import replacing

    with replacing(path, option) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n")


def print_summary(summary: dict, stream=None) -> None:
    stream = stream or sys.stdout  # looked up at call time (it may have been replaced)
    s = summary
    print(f"J1 = {s['J1_MJ']:.6f} MJ (with storage {s['J1_with_storage_MJ']:.6f} MJ), "
          f"J2 = {s['J2']:.6g}, {s['mpc_steps']} steps over {s['duration_s']:g} s", file=stream)
    ms = s["solve_ms"]
    print(f"solve time median {ms['median']:.1f} ms, p95 {ms['p95']:.1f} ms, "
          f"max {ms['max']:.1f} ms; failures {s['solver_failures']}, fallbacks "
          f"{s['fallbacks']}; final index {s['final_index']} ({s['index_changes']} changes); "
          f"wall time {s['wall_time_s']:.1f} s", file=stream)
    skill = s.get("forecast_skill")
    forecast = s.get("scenario", {}).get("wave", {}).get("forecast", "perfect")
    if skill and forecast != "perfect":  # (the perfect forecast's is 1)
        bands = ", ".join(f"{band} {'n/a' if value is None else f'{value:.3f}'}"
                          for band, value in skill.items())
        print(f"forecast {forecast}: skill by lead {bands}",
              file=stream)


class _Progress:
    """Progress of a closed loop (steps done, elapsed, time left) on standard error.

    On a terminal one line rewritten in place at most twice a second; otherwise (a pipe, a
    log file) a full line every 5 s.  The time left is shown once a step has been timed.
    """

    def __init__(self, stream=None) -> None:
        import time

        self._time = time.monotonic
        self._start = self._time()
        self._last: float | None = None
        self._stream = stream or sys.stderr
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self._every = 0.5 if self._tty else 5.0

    def __call__(self, done: int, total: int) -> None:
        now = self._time()
        if done < total and self._last is not None and now - self._last < self._every:
            return
        self._last = now
        elapsed = now - self._start
        left = f"{elapsed / done * (total - done):6.1f} s" if done else "     - s"
        end = "\n" if done == total or not self._tty else "\r"
        print(f"  step {done}/{total}  elapsed {elapsed:6.1f} s  left {left}",
              end=end, file=self._stream, flush=True)


def main(args: argparse.Namespace) -> int:
    from degwec_bringup.cli.paths import replacing
    from degwec_bringup.closed_loop import run_closed_loop, write_trace_csv
    from degwec_plant.excitation import WaveError
    from degwec_plant.params import ParameterError

    try:
        scenario = scenario_from_args(args)
        check_output_arguments(args)
        result = run_closed_loop(scenario, progress=None if args.quiet else _Progress())
    except (ScenarioError, WaveError, ParameterError, ValueError) as exc:
        print(f"degwec simulate: error: {exc}", file=sys.stderr)
        return 2
    if args.summary:
        write_summary(args.summary, result.summary)
    if args.trace:
        with replacing(args.trace, "--trace") as tmp:
            write_trace_csv(tmp, result.rows)
    print_summary(result.summary)
    return 0
