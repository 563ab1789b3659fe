"""The skeleton the experiment commands share (``horizon-study``, ``pareto``, ``weight-study``,
``forecast-study``).

Every study runs the same steps: check its options and name its seas, check the output
directory, fit the duration to the wave records, make the cases, run the sweep, write the
tables and plots into the output directory, print the results and the name of the main table.
:class:`Study` runs them in that order; a command subclasses it, declares its arguments and
supplies its seas, cases, outputs and printed lines.

Exit status (:mod:`degwec_cli.main`): 2 for a bad option or input found before the sweep
starts (nothing is run or written), 1 for a failure while working (a case that failed, a
write that failed).

Public API: :class:`Study`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from degwec_cli.paths import FAILURE_STATUS, USAGE_STATUS, check_dir, writing_into
from degwec_cli.study_options import fit_duration, run_sweep
from degwec_experiments.sweep import Case, SweepError
from degwec_plant.wave_spec import WaveSpec
from degwec_system.options import in_option_words

__all__ = ["Study"]


class Study:
    """One experiment command; :meth:`main` is its ``degwec`` entry point.

    A subclass sets :attr:`command` and :attr:`table` and implements :meth:`add_arguments`,
    :meth:`seas`, :meth:`cases`, :meth:`write` and :meth:`report`; the steps of one run share
    the instance (``self.waves``, ``self.duration`` and whatever the hooks keep), so a command
    makes a new instance per run.
    """

    #: The command's name in messages (``degwec NAME: error: ...``).
    command = ""
    #: The main table in the output directory, named in the last printed line.
    table = ""
    #: Whether ``--duration`` is shortened to what the wave records allow (:meth:`horizon_s`).
    fits_duration = True

    def __init__(self) -> None:
        self.waves: list[WaveSpec] = []
        self.duration: float = 0.0

    # ---- the command's parts -------------------------------------------------------------
    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare the command's options."""
        raise NotImplementedError

    def seas(self, args: argparse.Namespace) -> list[WaveSpec]:
        """Check the command's own options and return its seas (ValueError: a bad one)."""
        raise NotImplementedError

    def horizon_s(self, args: argparse.Namespace) -> float:
        """The longest MPC horizon of the study [s], which the records must cover."""
        return args.horizon

    def cases(self, args: argparse.Namespace) -> Sequence[Case]:
        """The sweep's cases (ValueError: a bad option); ``self.waves`` and ``self.duration``
        are set."""
        raise NotImplementedError

    def write(self, args: argparse.Namespace, out: Path, results: dict[str, Any]) -> None:
        """Write the tables and, unless ``--no-plots``, the plots into ``out``."""
        raise NotImplementedError

    def report(self, args: argparse.Namespace) -> None:
        """Print the results (after :meth:`write`)."""
        raise NotImplementedError

    def option_names(self, args: argparse.Namespace) -> dict[str, str]:
        """The option of a scenario field where the command's differs from ``degwec
        simulate``'s (:func:`~degwec_system.options.in_option_words`): the AR forecaster's
        settings by their ``--ar-*`` options, J_d by ``--targets``, several seeds or
        columns, a list of horizons, a window for the duration, what the supervisor's
        evaluation interval is for a command without that option."""
        names = {}
        if hasattr(args, "ar_order"):  # the AR forecaster's own names (ArConfig)
            for name, dest, what in (("order", "ar_order", "the AR order"),
                                     ("window_s", "ar_window", "the AR fit window"),
                                     ("fit_interval_s", "ar_fit_interval",
                                      "the AR fit interval"),
                                     ("refit_interval_s", "ar_refit_interval",
                                      "the AR refit interval"),
                                     ("ridge", "ar_ridge", "the AR ridge term")):
                names[name] = "--" + dest.replace("_", "-") if hasattr(args, dest) else what
        if hasattr(args, "seeds"):
            names.update(seed="--seeds", column="--wave-columns")
        for field, dest in (("damage_target", "targets"), ("damage_target", "target"),
                            ("index", "initial_index"), ("supervisor", "supervisors")):
            if hasattr(args, dest) and field not in names:
                names[field] = "--" + dest.replace("_", "-")
        if hasattr(args, "horizons") and not hasattr(args, "horizon"):
            names["horizon_s"] = "--horizons"
        if hasattr(args, "window") and not hasattr(args, "duration"):
            names["duration_s"] = "--window"
        if not hasattr(args, "eval_every"):
            names["eval_every_s"] = "the supervisor's evaluation interval"
        return names

    # ---- the skeleton --------------------------------------------------------------------
    def error(self, exc: BaseException | str, status: int) -> int:
        """Print ``degwec COMMAND: error: EXC`` and return ``status``."""
        print(f"degwec {self.command}: error: {exc}", file=sys.stderr)
        return status

    def main(self, args: argparse.Namespace) -> int:
        """Run the study: 0 done, 2 a bad option or input, 1 a failed case or write."""
        try:
            self.waves = self.seas(args)
            check_dir(args.out, "--out")
            self.duration = getattr(args, "duration", 0.0)
            if self.fits_duration:
                self.duration, note = fit_duration(self.waves, args.t0, args.duration,
                                                   self.horizon_s(args), args.step)
                if note:
                    print(note, file=sys.stderr)
            cases = list(self.cases(args))
        except ValueError as exc:  # the scenario's fields and the cores' arguments: options
            return self.error(in_option_words(str(exc), options=self.option_names(args)),
                              USAGE_STATUS)
        except OSError as exc:
            return self.error(exc, USAGE_STATUS)
        try:
            results = run_sweep(cases, args)
        except (SweepError, OSError) as exc:
            return self.error(exc, FAILURE_STATUS)
        with writing_into(args.out, "--out") as out:
            before = _stamps(out)
            self.write(args, out, results)
        self.report(args)
        written = sorted(name for name, stamp in _stamps(out).items()
                         if before.get(name) != stamp)
        print(f"wrote into {out}: {', '.join(written) if written else 'nothing new'}")
        return 0


def _stamps(folder: Path) -> dict[str, tuple[int, int]]:
    """Size and modification time of every file below ``folder`` (its own results and the
    cases' stay apart: ``cases/`` is not listed), by relative path."""
    out = {}
    for path in folder.rglob("*"):
        rel = path.relative_to(folder)
        if path.is_file() and rel.parts[0] != "cases":
            st = path.stat()
            out[rel.as_posix()] = (st.st_size, st.st_mtime_ns)
    return out
