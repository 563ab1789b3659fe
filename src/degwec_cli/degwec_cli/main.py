"""``degwec``: the project's command line (simulate, run, record, replay, report, bench ...).

Each sub-command lives in its own module which provides ``add_arguments(parser)`` and
``main(args) -> int``; this module only registers them and imports them lazily, so that
``degwec --help`` stays fast and a broken optional dependency only affects its own command.

Exit status: 0 success; 2 a bad option or input (one line naming it, nothing run or written);
1 a failure while working (a failed solve, a bag that cannot be read, a write that failed);
130 interrupted (Ctrl-C); 141 standard output closed early (``degwec bag info BAG | head``,
which ends quietly, like the shell's tools killed by SIGPIPE).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from degwec_cli.paths import OutputError

__all__ = ["main", "COMMANDS", "BROKEN_PIPE_STATUS", "Parser"]

#: Exit status when the reader of standard output went away (128 + SIGPIPE, as the shell
#: reports for a tool that a closed pipe ended).
BROKEN_PIPE_STATUS = 141

#: sub-command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("degwec_cli.simulate",
                 "offline closed loop (no ROS): MPC + plant + waves"),
    "bench": ("degwec_cli.bench",
              "solver benchmark of the MPC (configurations, horizons)"),
    "run": ("degwec_cli.run", "the closed loop through the ROS 2 node processes"),
    "record": ("degwec_cli.record", "record the system's topics into a rosbag2 MCAP bag"),
    "replay": ("degwec_cli.replay", "replay a bag with its recorded timing"),
    "bag": ("degwec_cli.bag", "inspect (info) or recover (repair) a bag directory"),
    "report": ("degwec_cli.report", "summary JSON and plots of a recorded run"),
    "ocp": ("degwec_cli.ocp", "ground-truth optimal control problem over a long window"),
    "horizon-study": ("degwec_cli.horizon_study",
                      "MPC horizons against the ground-truth OCP (deviation, energy, time)"),
    "pareto": ("degwec_cli.pareto", "fixed-weight Pareto fronts over a list of weights"),
    "weight-study": ("degwec_cli.weight_study",
                     "adaptive weight controller vs damage targets and the fixed front"),
    "forecast-study": ("degwec_cli.forecast_study",
                       "closed loops with perfect, noisy and AR forecasts per sea and horizon"),
    "estimation-study": ("degwec_cli.estimation_study",
                         "closed loops from measurements (sensors, estimator) against full "
                         "information"),
}


class Parser(argparse.ArgumentParser):
    """The parser of ``degwec`` and of every verb: a usage error is two lines on standard
    error, ``degwec <verb>: error: ...`` and ``see 'degwec <verb> --help'``, with exit status
    2 (argparse prints the whole usage block first).  Sub-parsers are of this class too."""

    def error(self, message: str):
        """Print the two lines and exit with status 2."""
        sys.stdout.flush()
        self.exit(2, f"{self.prog}: error: {message}\nsee '{self.prog} --help'\n")


def _register(name: str, module: str, help_text: str, subparsers) -> None:
    parser = subparsers.add_parser(name, help=help_text, description=help_text)
    mod = importlib.import_module(module)
    mod.add_arguments(parser)
    parser.set_defaults(_module=mod)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = Parser(
        prog="degwec",
        description="Multi-objective MPC of a dielectric-elastomer wave energy converter.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        if command is None or name == command:
            _register(name, module, help_text, sub)
        else:
            sub.add_parser(name, help=help_text)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        status = _run(list(sys.argv[1:] if argv is None else argv))
        sys.stdout.flush()  # a closed pipe shows here at the latest, not at interpreter exit
    except BrokenPipeError:
        return _closed_pipe()
    return status


def _run(argv: list[str]) -> int:
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit:  # --help, usage errors: their text must reach a closed pipe here too
        sys.stdout.flush()
        raise
    if not getattr(args, "_module", None):
        parser.print_help()
        return 2
    try:
        return int(args._module.main(args) or 0)
    except OutputError as exc:
        print(f"degwec {args.command}: error: {exc}", file=sys.stderr)
        return exc.status
    except KeyboardInterrupt:
        print(f"degwec {args.command}: interrupted", file=sys.stderr)
        return 130


def _closed_pipe() -> int:
    """End quietly after a broken pipe (Python's documented idiom): point standard output and
    error at the null device so that the interpreter's last flush has nowhere to fail."""
    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
        except (AttributeError, OSError, ValueError):
            continue  # a replaced stream (tests) has no descriptor to redirect
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, fd)
        finally:
            os.close(devnull)
    return BROKEN_PIPE_STATUS


if __name__ == "__main__":
    sys.exit(main())
