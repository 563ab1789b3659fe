"""Command-line options shared by ``degwec ocp/horizon-study/pareto/weight-study``.

Public API
----------
add_sweep_arguments(parser), add_wave_arguments(parser, multiple), add_loop_arguments(parser)
waves_from_args(args, default_count) -> list[WaveSpec]
mpc_options_from_args(args) -> dict
fit_duration(waves, t0, duration_s, horizon_s, step_s) -> (duration, note)
run_sweep(cases, args) -> results by key
write_table(path, rows, columns), format_table(rows, columns)
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

from degwec_cli.paths import USAGE_STATUS
from degwec_cli.simulate import add_forecast_arguments, forecast_from_args
from degwec_experiments.sweep import SweepProgress, run_cases
from degwec_mpc.config import MpcConfig
from degwec_plant.params import default_params
from degwec_plant.wave_records import WaveRecord
from degwec_plant.wave_spec import WaveSpec, make_wave_source
from degwec_ros.timegrid import DEFAULT_HORIZON_S, DEFAULT_STEP_S

__all__ = ["add_sweep_arguments", "add_wave_arguments", "add_loop_arguments",
           "waves_from_args", "mpc_options_from_args", "fit_duration", "run_sweep",
           "write_table", "format_table", "parse_floats"]


def parse_floats(text: str) -> list[float]:
    """``"10,12,60"`` -> ``[10.0, 12.0, 60.0]`` (argparse type)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected comma-separated numbers, e.g. 10,12,60") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected finite comma-separated numbers")
    return values


def _parse_ints(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected comma-separated integers, e.g. 1,2,3") from None


def _domain_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a ROS domain id 0..232")
    return value


def add_sweep_arguments(parser: argparse.ArgumentParser, default_out: str) -> None:
    """Output directory, parallelism, distributed engine, ROS backend."""
    g = parser.add_argument_group("sweep")
    g.add_argument("--out", metavar="DIR", default=default_out,
                   help="output directory; case results in DIR/cases/ are reused by reruns "
                        "(default %(default)s)")
    g.add_argument("--jobs", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="parallel worker processes (default: the number of cores, "
                        "%(default)s; 1 = in this process)")
    g.add_argument("--dask-scheduler", metavar="ADDRESS", default="",
                   help="hand the cases to this dask.distributed scheduler "
                        "(e.g. tcp://scheduler-host:8786) instead of local processes")
    g.add_argument("--ros", action="store_true",
                   help="run each closed loop through the ROS 2 node processes (one bag per "
                        "case under DIR/bags/)")
    g.add_argument("--domain-id", type=_domain_id, default=None, metavar="N",
                   help="ROS_DOMAIN_ID of the --ros cases (default: the exported "
                        "ROS_DOMAIN_ID, else the ROS default 0); cases that run at the same "
                        "time share it, each in a ROS namespace of its own")
    g.add_argument("--mpc-option", action="append", default=[], metavar="FIELD=VALUE",
                   help="an MpcConfig field for every MPC, e.g. solver=fatrop (repeatable)")
    g.add_argument("--no-plots", action="store_true", help="write tables only")
    g.add_argument("--quiet", action="store_true", help="no progress output")


def add_wave_arguments(parser: argparse.ArgumentParser, multiple: bool,
                       forecast: bool = True) -> None:
    """The sea: a record (one or several columns) or the generator (one or several seeds);
    with ``forecast`` also the forecast model of the closed loops (``--forecast`` ...)."""
    g = parser.add_argument_group("wave")
    g.add_argument("--wave-record", metavar="FILE", default="",
                   help="CSV of recorded excitation (time column + torque columns); "
                        "default: the Bretschneider generator")
    if multiple:
        g.add_argument("--wave-columns", metavar="A,B,...", default="",
                       help="columns of --wave-record (default: the first ones of the file)")
        g.add_argument("--seeds", type=_parse_ints, default=None, metavar="S1,S2,...",
                       help="seeds of the generated sea (default: 1,2,...)")
    else:
        g.add_argument("--wave-column", metavar="NAME", default="",
                       help="column of --wave-record (default: the first one)")
        g.add_argument("--seed", type=int, default=1, help="seed of the generated sea")
    g.add_argument("--wave-scale", type=float, default=1.0, metavar="FACTOR",
                   help="factor on the generated torque (default %(default)s)")
    g.add_argument("--sea-schedule", metavar="FILE", default="",
                   help="YAML or CSV of sea states (t_s, Hs_m, Tp_s) the generated sea "
                        "follows; default: the stationary sea")
    if forecast:
        add_forecast_arguments(parser.add_argument_group("forecast"))


def add_loop_arguments(parser: argparse.ArgumentParser, duration: float,
                       horizon: bool = True) -> None:
    """MPC horizon (unless ``horizon`` is false: a command with a list of them)/step, plant,
    start time, duration."""
    g = parser.add_argument_group("closed loop")
    g.add_argument("--duration", type=float, default=duration, metavar="S",
                   help="simulated time [s] (default %(default)s; shortened to fit a record, "
                        "see the note printed)")
    if horizon:
        g.add_argument("--horizon", type=float, default=DEFAULT_HORIZON_S, metavar="S",
                       help="MPC prediction horizon [s] (default %(default)s)")
    g.add_argument("--step", type=float, default=DEFAULT_STEP_S, metavar="S",
                   help="MPC step = sampling period [s] (default %(default)s)")
    g.add_argument("--plant", choices=("nominal", "fine"), default="nominal",
                   help="plant (default %(default)s: the MPC's model, the paper's nominal MPC)")
    g.add_argument("--t0", type=float, default=0.0, metavar="S",
                   help="start time on the wave's time axis [s] (default %(default)s)")


def _record_columns(path: str) -> list[str]:
    """Torque columns of a wave record (read and checked by the record loader, whose errors
    name the file and the line)."""
    return list(WaveRecord.from_csv(path).columns)


def waves_from_args(args: argparse.Namespace, default_count: int) -> list[WaveSpec]:
    """The wave specs the options name (record columns or generator seeds)."""
    scale = args.wave_scale
    forecast = {}
    if hasattr(args, "forecast"):
        forecast = forecast_from_args(args)
    if args.wave_record:
        if not Path(args.wave_record).is_file():
            raise ValueError(f"--wave-record {args.wave_record!r}: no such file")
        if hasattr(args, "wave_columns"):
            columns = [c for c in args.wave_columns.split(",") if c] or \
                _record_columns(args.wave_record)[:default_count]
        else:
            columns = [args.wave_column or _record_columns(args.wave_record)[0]]
        return [WaveSpec(record=args.wave_record, column=c, scale=scale,
                         sea_schedule=args.sea_schedule, **forecast)
                for c in columns]
    seeds = args.seeds if hasattr(args, "seeds") else [args.seed]
    seeds = seeds or list(range(1, default_count + 1))
    return [WaveSpec(seed=s, scale=scale, sea_schedule=args.sea_schedule, **forecast)
            for s in seeds]


def mpc_options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``--mpc-option FIELD=VALUE`` as typed MpcConfig fields (validated)."""
    fields = {f.name: f for f in dataclasses.fields(MpcConfig)}
    defaults = MpcConfig()
    out: dict[str, Any] = {}
    for item in args.mpc_option:
        name, sep, text = item.partition("=")
        if not sep or name not in fields or name in ("horizon_s", "step_s"):
            allowed = sorted(set(fields) - {"horizon_s", "step_s"})
            raise ValueError(f"--mpc-option {item!r}: expected FIELD=VALUE with FIELD one of "
                             f"{allowed}")
        current = getattr(defaults, name)
        try:
            if isinstance(current, bool):
                if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(text)
                value: Any = text.lower() in ("true", "1", "yes")
            elif isinstance(current, int):
                value = int(text)
            elif isinstance(current, float):
                value = float(text)
            elif isinstance(current, tuple):
                value = tuple(v for v in text.split(",") if v)
            else:
                value = text
        except ValueError:
            raise ValueError(f"--mpc-option {item!r}: {text!r} is not a valid "
                             f"{type(current).__name__}") from None
        out[name] = value
    MpcConfig(**out)  # validate now, not in a worker
    return out


def fit_duration(waves: Sequence[WaveSpec], t0: float, duration_s: float, horizon_s: float,
                 step_s: float) -> tuple[float, str]:
    """Shorten ``duration_s`` so that every forecast of the run stays inside the records.

    The last solve happens at ``t0 + duration - step`` and needs the excitation up to
    ``+ horizon``; a 3000 s record with a 60 s horizon and a 0.5 s step therefore allows
    2940.5 s, which is rounded down to whole seconds (2940 s).  The generated sea has no end.
    Returns ``(duration, note)`` with an empty note when nothing changed.
    """
    params = default_params()
    limit = duration_s
    end = math.inf
    for wave in waves:
        if not wave.record:
            continue
        source = make_wave_source(wave, params)
        end = min(end, float(source.t_end))
        latest = float(source.t_end) - horizon_s + step_s - t0
        limit = min(limit, math.floor(latest / step_s + 1e-9) * step_s)
    if limit >= duration_s:
        return duration_s, ""
    if limit <= 0:
        raise ValueError(f"the wave record ends at {end:g} s, before --t0 {t0:g} s plus the "
                         f"{horizon_s:g} s horizon and one {step_s:g} s step: expected --t0 "
                         f"<= {end - horizon_s - step_s:g} s or a shorter horizon")
    # Keep whole seconds for readable figures.
    limit = float(math.floor(limit))
    return limit, (f"note: --duration {duration_s:g} s with a {horizon_s:g} s horizon needs the "
                   f"record beyond its end; running {limit:g} s instead")


def run_sweep(cases, args: argparse.Namespace) -> dict[str, dict]:
    """Run ``cases`` with the sweep options of ``args``."""
    return run_cases(cases, args.out, jobs=args.jobs, dask_scheduler=args.dask_scheduler,
                     progress=None if args.quiet else SweepProgress(),
                     domain_id=args.domain_id)


def write_table(path: str | Path, rows: Sequence[Mapping[str, Any]],
                columns: Sequence[str]) -> None:
    """CSV of ``rows`` with ``columns`` (and a JSON twin next to it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for r in rows:
            writer.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in columns])
    path.with_suffix(".json").write_text(json.dumps(list(rows), indent=1) + "\n")


def format_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """Fixed-width text table."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.5g}" if math.isfinite(v) else "-"
        return str(v)

    cells = [[cell(r[c]) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def error(command: str, exc: BaseException, status: int = USAGE_STATUS) -> int:
    """Print ``degwec COMMAND: error: EXC`` and return ``status`` (default: a bad option)."""
    print(f"degwec {command}: error: {exc}", file=sys.stderr)
    return status
