"""``degwec run``: the closed loop through the ROS 2 node processes (see :mod:`.runner`)."""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

from degwec_cli.paths import FAILURE_STATUS, USAGE_STATUS
from degwec_cli.simulate import (
    Progress,
    add_option,
    add_output_arguments,
    add_scenario_arguments,
    check_output_arguments,
    print_summary,
    scenario_from_args,
    write_summary,
)
from degwec_plant.excitation import WaveError
from degwec_plant.params import ParameterError
from degwec_plant.wave_spec import ScenarioError
from degwec_system.closed_loop import write_trace_csv
from degwec_system.node_params import check_run
from degwec_system.options import RUN_OPTIONS, run_options_from, run_options_in_words
from degwec_system.processes import run_system
from degwec_system.summary import print_run_figures

__all__ = ["add_arguments", "main", "RUN_OUTPUTS", "run_options_from_args"]

RUN = {option.name: option for option in RUN_OPTIONS}

#: The Foxglove WebSocket port of ``--foxglove`` without a value (foxglove_bridge's default).
FOXGLOVE_PORT = 8765

#: What a run writes into its ``--out`` directory, and the report of its bag that
#: ``degwec report DIR/bag`` writes next to it (all that ``--overwrite`` removes: a report of
#: the replaced bag must not stand next to the new one).
RUN_OUTPUTS = ("bag", "summary.json", "trace.csv", "logs", "bag_report")


EPILOG = """\
ROS domain: --domain-id, else the exported ROS_DOMAIN_ID, else the ROS default (0); the
first line printed names it with the command that inspects the running system from
another terminal. DDS discovery stays on this host unless --network.

Supervision: a wave node, MPC or supervisor process that dies before the scenario ends is
started again after --respawn-delay (at most --max-restarts per node; the supervisor
resumes from its state file in the log directory); the summary counts the restarts and
the steps without a plan in time (outage_steps). The plant is the clock: its death ends
the run. A node that dies during the start-up ends the run too.

Exit status: 0 the scenario completed (restarts included), 1 an error (a node died for
good, the recording failed), 2 a bad option, 130 interrupted (Ctrl-C, SIGTERM); the
summary is written in every case.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    add_scenario_arguments(parser)
    system = parser.add_argument_group("ROS system")
    add_option(system, RUN["realtime"])
    system.add_argument("--out", metavar="DIR", default="",
                        help="write everything of the run here: DIR/bag (recording), "
                             "DIR/summary.json, DIR/trace.csv, DIR/logs/; a DIR that holds "
                             "a previous run is refused unless --overwrite")
    system.add_argument("--overwrite", action="store_true",
                        help="replace the previous run in --out DIR (only what a run writes "
                             "there: bag, summary.json, trace.csv, logs/, and the report "
                             "bag_report/ of that bag) or the --bag DIR")
    system.add_argument("--bag", metavar="DIR", default="",
                        help="record all topics into this rosbag2 (MCAP) directory")
    system.add_argument("--domain-id", type=int, default=None, metavar="N",
                        help="ROS_DOMAIN_ID of the run (default: the exported ROS_DOMAIN_ID, "
                             "else the ROS default 0)")
    system.add_argument("--network", action="store_true",
                        help="allow DDS discovery beyond this host (default: localhost only)")
    add_option(system, RUN["topic_prefix"])
    system.add_argument("--namespace", default="", metavar="NS",
                        help="run every node in the ROS namespace NS (nodes NS/plant ..., "
                             "topics NS/plant/state ..., /clock remapped to NS/clock), so "
                             "that several runs share a domain without seeing each other")
    add_option(system, RUN["plan_timeout"])
    add_option(system, RUN["solve_time_limit"])
    system.add_argument("--log-dir", default="", metavar="DIR",
                        help="directory for the nodes' logs (default: a temporary directory)")
    supervision = parser.add_argument_group("supervision")
    add_option(supervision, RUN["respawn_delay"])
    add_option(supervision, RUN["max_restarts"])
    supervision.add_argument("--no-respawn", action="store_true",
                             help="fail fast: the death of any node ends the run (exit 1)")
    supervision.add_argument("--pause-at-step", type=int, default=-1, metavar="K",
                             help="debugging: the plant pauses once instant K is published; "
                                  "resume with 'ros2 param set /plant hold false' (NS/plant "
                                  "with --namespace), Enter on this terminal or SIGUSR1 to "
                                  "this process (the ways are printed)")
    system.add_argument("--foxglove", type=int, nargs="?", const=FOXGLOVE_PORT, default=None,
                        metavar="PORT",
                        help="also serve every topic to Foxglove (degwec-foxglove) on "
                             f"ws://127.0.0.1:PORT (default {FOXGLOVE_PORT}; 0: any free "
                             "port); the address is printed on the first lines")
    add_output_arguments(parser)


def _fail(text: str, status: int = USAGE_STATUS) -> int:
    """Print ``degwec run: error: TEXT`` and return ``status`` (default: a bad option)."""
    print(f"degwec run: error: {text}", file=sys.stderr)
    return status


def _previous_run(out: Path) -> list[str]:
    """What of an earlier run is in ``out``."""
    return [name for name in RUN_OUTPUTS if (out / name).exists()]


#: Files a run writes into a bag directory and into its log directory.
_BAG_FILES = re.compile(r"^(metadata\.yaml|.*\.mcap)$")
_LOG_FILES = re.compile(r"^(.*\.log|fastdds_discovery\.xml|weight_ctrl_state\.json(\.tmp)?)$")
#: Files ``degwec report`` writes into its default directory ``<bag>_report``.
_REPORT_FILES = re.compile(r"^(overview\.png|mpc_solve_time\.png|summary\.json)$")


def _foreign(path: Path, pattern: re.Pattern) -> list[str]:
    """Entries of a directory a run does not write (all of them for a file)."""
    if not path.is_dir() or path.is_symlink():
        return [path.name]
    return sorted(p.name for p in path.iterdir() if not (p.is_file() and pattern.match(p.name)))


def _check_removable(paths: list[Path], bag: str) -> str:
    """Why ``--overwrite`` must not remove one of ``paths`` ("" if it may)."""
    for path in paths:
        if path.name in ("summary.json", "trace.csv") and path.is_file():
            continue
        pattern = {"logs": _LOG_FILES, "bag_report": _REPORT_FILES}.get(path.name, _BAG_FILES)
        if path == Path(bag) or path.name in ("bag", "logs", "bag_report"):
            foreign = _foreign(path, pattern)
            if not foreign:
                continue
            return (f"--overwrite: {path} holds what a run does not write "
                    f"({', '.join(foreign[:3])}): expected only a previous run's output "
                    "there; move it away yourself")
        return f"--overwrite: {path} is not what a run writes; move it away yourself"
    return ""


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink()


def _notifier(quiet: bool):
    def notify(kind: str, text: str) -> None:
        if kind == "start" and quiet:
            return
        lead = "" if kind == "start" or quiet else "\n"  # below a progress line
        print(f"{lead}degwec run: {text}", file=sys.stderr, flush=True)
    return notify


def run_options_from_args(args: argparse.Namespace):
    """The :class:`~degwec_system.node_params.RunOptions` of ``degwec run``'s parsed options;
    a bad ``--realtime`` raises ValueError."""
    return run_options_from(vars(args), bag=args.bag, domain_id=args.domain_id,
                            network=args.network, namespace=args.namespace,
                            log_dir=args.log_dir, respawn=not args.no_respawn,
                            pause_at_step=args.pause_at_step, foxglove_port=args.foxglove)


def main(args: argparse.Namespace) -> int:
    replace: list[Path] = []
    if args.out:
        out = Path(args.out)
        previous = _previous_run(out)
        if previous and not args.overwrite:
            return _fail(f"{out} holds a previous run ({', '.join(previous)}): expected a new "
                         "--out directory, or --overwrite to replace that run")
        replace = [out / name for name in previous]
        args.bag = args.bag or str(out / "bag")
        args.summary = args.summary or str(out / "summary.json")
        args.trace = args.trace or str(out / "trace.csv")
        args.log_dir = args.log_dir or str(out / "logs")
    if args.overwrite and args.bag and Path(args.bag).exists():
        replace.append(Path(args.bag))
    try:
        scenario = scenario_from_args(args)
        check_output_arguments(args)
        options = run_options_from_args(args)
        try:
            check_run(scenario, options)  # before anything of a previous run is removed
        except WaveError:  # in the words of the sea already
            raise
        except ValueError as exc:  # it names the fields: say the options
            raise ValueError(run_options_in_words(str(exc))) from None
        replace = list(dict.fromkeys(replace))
        refused = _check_removable(replace, args.bag)
    except (ScenarioError, WaveError, ParameterError, ValueError, OSError) as exc:
        return _fail(str(exc))
    if refused:
        return _fail(refused)
    try:
        for path in replace:
            _remove(path)
    except OSError as exc:
        return _fail(f"cannot replace the previous run: {exc}", FAILURE_STATUS)
    try:
        summary = run_system(scenario, options,
                             progress=None if args.quiet else Progress(),
                             notify=_notifier(args.quiet))
    except (ScenarioError, WaveError, ParameterError, ValueError) as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(str(exc), FAILURE_STATUS)
    rows = summary.pop("rows")
    if args.summary:
        write_summary(args.summary, summary)
    if args.trace:
        write_trace_csv(args.trace, rows)
    print_summary(summary)
    print_run_figures(summary)
    if summary["bag"]:
        print(f"recording: {summary['bag']}")
    if summary.get("recorder_error"):
        print(f"degwec run: recording failed: {summary['recorder_error']}", file=sys.stderr)
    if summary.get("foxglove", {}).get("error"):
        print(f"degwec run: live view: {summary['foxglove']['error']}", file=sys.stderr)
    if summary.get("recorder_note"):
        print(f"degwec run: note: {summary['recorder_note']}", file=sys.stderr)
    if summary["error"]:
        print(f"degwec run: error: {summary['error']}", file=sys.stderr)
        return 1
    if summary.get("recorder_error"):
        return 1
    if summary["interrupted"]:
        print("degwec run: interrupted; the summary holds what was gathered", file=sys.stderr)
        return 130
    return 0
