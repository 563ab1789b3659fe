"""The figures of a recorded run: the overview of ``degwec report`` and its title.

:func:`overview_figure` draws, with whatever topics are present, the flap angle, the input u
(applied and planned) with the damage threshold, the excitation, J1, the sea state (from
``wave/status``, else from the schedule the run's summary names), J2 with the damage target,
the weight index where it changes and the MPC solve time; :func:`plot_run` writes it and the
solve-time histogram (:func:`solve_time_figure`, its median and p95 marked) as PNG files,
and for a run with the estimator node :func:`estimation_figure` (estimated against true
excitation, θ and δ) as ``estimation.png``; :func:`run_title` says in one or two lines what
run it was (from :func:`degwec_experiments.report_data.describe_run`).  The data side
(loading a bag, the summary, the run description) is :mod:`degwec_experiments.report_data`.

Public API: :func:`run_title`, :func:`overview_figure`, :func:`estimation_figure`,
:func:`solve_time_figure`, :func:`plot_run`, :func:`start_figure_drawing` and its
:class:`FigureDrawing`.  The style (font sizes, angles in degrees) is
:mod:`degwec_experiments.figure_style`'s, as in every figure.
"""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np

from degwec_estimator.scoring import SCORE_AFTER_S
from degwec_experiments.figure_style import (
    DEG_PER_RAD,
    STYLE,
    panel_layout,
    pyplot,
    suptitle,
    wrap_title,
)
from degwec_experiments.report_data import (
    DAMAGE_THRESHOLD_KV2,
    TopicData,
    changes,
    describe_run,
    matched_error,
    topic_series,
)
from degwec_plant.sea_schedule import SeaScheduleError, load_sea_schedule, peak_period_range
from degwec_ros import topic_names as itf

__all__ = ["run_title", "overview_figure", "estimation_figure", "solve_time_figure",
           "plot_run", "FigureDrawing", "start_figure_drawing"]


def _sea_state_series(series: dict[str, tuple[np.ndarray, np.ndarray]],
                      info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray,
                                                     np.ndarray] | None:
    """(t, Hs, Tp) of the sea over the run: from ``wave/status`` in the bag, else from the
    schedule file the run's summary names (if it can be read); None without either."""
    if "Hs_m" in series and "Tp_s" in series:
        t, hs = series["Hs_m"]
        t_tp, tp = series["Tp_s"]
        if t.size == t_tp.size:
            return t, hs, tp
    schedule_path = info.get("sea_schedule")
    clock = series.get("J2") or series.get("theta_rad")
    if not schedule_path or clock is None or not clock[0].size:
        return None
    try:
        schedule = load_sea_schedule(schedule_path)
    except SeaScheduleError:
        return None
    t = np.linspace(float(clock[0][0]), float(clock[0][-1]), 500)
    hs, tp = schedule.state(t)
    return t, hs, tp


def _sea_text(info: dict[str, Any]) -> str:
    """The sea in a few words: the record's file name and column, or the generator's seed."""
    label = str(info.get("sea") or "")
    if not label:
        return ""
    if label.startswith("bretschneider seed "):
        text = f"Bretschneider sea, seed {label.removeprefix('bretschneider seed ')}"
    else:
        record, _, column = label.rpartition(":")
        text = f"wave record {Path(record).name}, {column}" if record else label
    scale = info.get("wave_scale")
    if scale is not None and scale != 1.0:
        text += f" x{scale:g}"
    if info.get("forecast") == "ar":
        text += ", causal AR forecast"
    elif info.get("forecast_error"):
        text += f", forecast error {info['forecast_error']:g}"
    return text


def _weights_text(info: dict[str, Any]) -> str:
    mode = info.get("weights")
    if mode == "adaptive":
        text = "adaptive weights"
        if "damage_target" in info:
            text += f": J_d = {info['damage_target']:g}"
            if "target_time_s" in info:
                text += f" at t_bd = {info['target_time_s']:g} s"
        if info.get("supervisor", "heuristic") != "heuristic":
            text += f", {info['supervisor']} rule"
        return text
    if mode == "index":
        text = f"fixed weight index {info['index']}"
        return text + (f" (w2 = {info['w2']:.4g})" if "w2" in info else "")
    if mode == "fixed":
        return f"fixed weights, w2 = {info['w2']:.4g}" if "w2" in info else "fixed weights"
    if mode == "varying":
        return "varying weights"
    return ""


def run_title(info: dict[str, Any], bag: str | Path | None = None) -> str:
    """Two-line figure title of a run: sea, weights and duration, then the details."""
    first = [part for part in (_sea_text(info), _weights_text(info)) if part]
    if "duration_s" in info:
        first.append(f"{info['duration_s']:g} s")
    details = []
    if info.get("weights") == "adaptive":
        if "initial_index" in info:
            details.append(f"initial index {info['initial_index']}")
        if info.get("eval_every_s"):
            details.append(f"evaluation every {info['eval_every_s']:g} s")
    if "horizon_s" in info:
        details.append(f"horizon {info['horizon_s']:g} s")
    if "step_s" in info:
        details.append(f"step {info['step_s']:g} s")
    if info.get("plant"):
        details.append(f"{info['plant']} plant")
    if bag is not None:
        path = Path(bag)
        details.append(f"bag {path.parent.name}/{path.name}" if path.parent.name
                       else f"bag {path.name}")
    lines = ["; ".join(first) or "DEG-WEC run", ", ".join(details)]
    return "\n".join(line for line in lines if line)


# -- figures ---------------------------------------------------------------------------
def _time_axis(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[float, str]:
    """Offset and label of the plots' time axis: sim time as it is, wall-clock log time
    (a recording without sim time) from the first message."""
    starts = [float(t[0]) for t, _ in series.values() if t.size]
    start = min(starts, default=0.0)
    if start < 1e6:  # sim time (a wall-clock epoch is ~1.7e9 s)
        return 0.0, "sim time [s]"
    return start, "time since the first message [s]"


def _overview_panels(series: dict[str, tuple[np.ndarray, np.ndarray]],
                     info: dict[str, Any]) -> tuple[list[str], str | None, str | None, Any]:
    """The overview's panels for ``series`` (:func:`topic_series`), with the key of the
    applied input, the key of the weight index (None when it never changes) and the sea
    state series (None for a stationary sea); no panels: nothing to plot."""
    u_applied = "u_applied_kV2" if "u_applied_kV2" in series else None
    if u_applied is None and "u_plan_kV2" in series:
        u_applied = "u_plan_kV2"  # each plan's first sample is the input applied then
    index_key = next((k for k in ("weight_index", "w2")
                      if k in series and changes(series[k][1])), None)
    sea_state = _sea_state_series(series, info)
    if sea_state is not None and not (info.get("sea_schedule") or changes(sea_state[1])
                                      or changes(sea_state[2])):
        sea_state = None  # a stationary sea: nothing to show
    panels = [name for name, present in (
        ("theta", "theta_rad" in series),
        ("u", u_applied is not None or "u_planned_kV2" in series),
        ("d", "excitation_Nm" in series),
        ("J1", "J1_MJ" in series or "J1_with_storage_MJ" in series),
        ("sea", sea_state is not None),
        ("J2", "J2" in series),
        ("index", index_key is not None),
        ("solve", "solve_ms" in series)) if present]
    return panels, u_applied, index_key, sea_state


def overview_figure(data: dict[str, TopicData],
                    namespace: str = itf.DEFAULT_NAMESPACE,
                    info: dict[str, Any] | None = None, title: str = ""):
    """The overview as a matplotlib figure (None if the bag holds nothing to plot).

    One panel per present quantity: flap angle; input u (applied by the plant, and what the
    plans asked for at each instant, drawn on top); excitation; J1; the sea state Hs and Tp
    (a scheduled sea: from ``wave/status``, else from the schedule the run's summary names);
    J2 (with the damage
    target J_d, and t_bd, when the weights are adaptive); the weight index (only when it
    changes); MPC solve time.  ``info`` is :func:`describe_run` (computed if None).
    """
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    series = topic_series(data, namespace)
    info = describe_run(data, namespace) if info is None else info
    panels, u_applied, index_key, sea_state = _overview_panels(series, info)
    if not panels:
        return None
    shown = {k: v for k, v in series.items() if k != "u_planned_kV2"} or series
    offset, time_label = _time_axis(shown)
    t_end = max(float(t[-1]) for t, _ in shown.values() if t.size)
    # placed by panel_layout at the end (fixed margins: see its docstring)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(10, 1.9 * len(panels) + 1.2))
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        def line(key, label, scale=1.0, ax=ax, **style):
            t, v = series[key]
            return ax.plot(t - offset, v * scale, label=label, **style)[0]

        if panel == "theta":
            line("theta_rad", "theta", DEG_PER_RAD, lw=0.9)
            ax.set_ylabel("flap angle\ntheta [deg]")
        elif panel == "u":
            if u_applied is not None:
                line(u_applied, "applied (plant)", lw=2.6, color="tab:orange", alpha=0.55,
                     zorder=2, gid="u_applied")
            if "u_planned_kV2" in series:
                t, v = series["u_planned_kV2"]
                if u_applied is not None:  # not the plan for an instant after the run
                    keep = t <= series[u_applied][0][-1] + 1e-9
                    t, v = t[keep], v[keep]
                ax.plot(t - offset, v, label="planned (mpc/plan, for that instant)", lw=0.8,
                        color="tab:blue", zorder=3, gid="u_planned")
            ax.axhline(DAMAGE_THRESHOLD_KV2, color="red", ls="--", lw=0.8,
                       label=f"damage threshold {DAMAGE_THRESHOLD_KV2:g} kV$^2$")
            ax.set_ylabel("input u [kV$^2$]")
        elif panel == "d":
            line("excitation_Nm", "d", 1e-6, lw=0.9)
            ax.set_ylabel("excitation\ntorque d [MN m]")
        elif panel == "J1":
            for key, label in (("J1_MJ", "J1"), ("J1_with_storage_MJ", "J1 + storage")):
                if key in series:
                    line(key, label, lw=0.9)
            final = series["J1_MJ"][1][-1] if "J1_MJ" in series else math.nan
            if math.isfinite(final):
                harvested = f"{-final:.3f} MJ harvested" if final < 0 else "none harvested"
                ax.text(0.99, 0.95, f"J1 = -harvested energy: {harvested}; J1 + storage adds "
                        "the energy held in flap and DEG charge (it jumps with each pulse)",
                        transform=ax.transAxes, ha="right", va="top", fontsize=6.5,
                        color="0.3", bbox={"facecolor": "white", "edgecolor": "none",
                                           "alpha": 0.8, "pad": 1.0})
            ax.set_ylabel("J1 [MJ]\n(< 0: harvested)")
        elif panel == "sea":
            t, hs, tp = sea_state
            ax.plot(t - offset, hs, lw=1.0, color="tab:blue", label="Hs", gid="sea_hs")
            ax.set_ylabel("sea state\nHs [m]")
            ax.set_ylim(0.0, 1.3 * float(np.nanmax(hs)))
            right = ax.twinx()
            right.plot(t - offset, tp, lw=1.0, color="tab:green", ls="--", label="Tp",
                       gid="sea_tp")
            right.set_ylabel("Tp [s]")
            # Tp on the range of peak periods a schedule may have, Hs from 0: two curves
            # that change together are not drawn onto one line
            low, high = peak_period_range()
            right.set_ylim(low, max(high, 1.05 * float(np.nanmax(tp))))
            ax.legend(handles=ax.get_lines() + right.get_lines(), loc="upper left", ncol=2,
                      framealpha=0.9)
        elif panel == "J2":
            line("J2", "J2", lw=1.0)
            target = info.get("damage_target") if info.get("weights") == "adaptive" else None
            if target is not None:
                t_bd = info.get("target_time_s")
                label = f"damage target J_d = {target:g}" + (
                    f" (at t_bd = {t_bd:g} s)" if t_bd is not None else "")
                ax.axhline(target, color="tab:red", ls="--", lw=0.9, label=label,
                           gid="damage_target")
                if t_bd is not None and t_bd <= t_end + 1e-9:
                    ax.axvline(t_bd - offset, color="tab:red", ls=":", lw=0.9,
                               label="t_bd", gid="target_time")
            ax.set_ylabel("damage J2 [-]")
        elif panel == "index":
            t, v = series[index_key]
            # a latched value holds until the end of the run
            ax.step(np.append(t, max(t_end, t[-1])) - offset, np.append(v, v[-1]),
                    where="post", lw=1.0, label=index_key)
            if index_key == "weight_index":
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
                ax.set_ylabel("weight index [-]")
            else:
                ax.set_ylabel("damage weight w2 [-]")
        elif panel == "solve":
            line("solve_ms", "solve", lw=0.9)
            ax.set_ylabel("MPC solve\ntime [ms]")
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1 and panel != "sea":
            # One legend row in headroom above the data, so that it hides none of it.
            low, high = ax.get_ylim()
            ax.set_ylim(low, high + 0.3 * (high - low))
            ax.legend(loc="upper left", ncol=len(ax.get_lines()),
                      framealpha=0.9)
    axes[-1, 0].set_xlabel(time_label)
    suptitle(fig, title or run_title(info))
    panel_layout(fig, right_label="sea" in panels)
    return fig


#: Panels of :func:`estimation_figure`: (true series, estimate, its std, label, unit, scale).
_ESTIMATION_PANELS = (
    ("excitation_Nm", "d_hat_Nm", "d_hat_std_Nm", "excitation torque d", "MN m", 1e-6),
    ("theta_rad", "theta_hat_rad", "theta_hat_std_rad", "flap angle theta", "deg",
     DEG_PER_RAD),
    ("delta_rad_s", "delta_hat_rad_s", "delta_hat_std_rad_s", "angular velocity delta",
     "deg/s", DEG_PER_RAD))


def estimation_figure(data: dict[str, TopicData],
                      namespace: str = itf.DEFAULT_NAMESPACE,
                      info: dict[str, Any] | None = None, title: str = ""):
    """Estimated against true excitation, θ and δ of a run with the estimator node (None
    without its topics).

    One pair of panels per quantity whose estimate is in the bag: the true series
    (``wave/excitation``, ``plant/state``) and the estimate with its ±2σ band, and below it
    the error estimate − truth at the times of the truth (the estimate interpolated between
    its samples: exact at the MPC instants, where it has one).  The legend gives the error's
    RMS over the run (normalised by the truth's RMS for the excitation).
    """
    plt = pyplot()

    series = topic_series(data, namespace)
    panels = [p for p in _ESTIMATION_PANELS if p[1] in series]
    if not panels:
        return None
    info = describe_run(data, namespace) if info is None else info
    offset, time_label = _time_axis({k: v for k, v in series.items()
                                     if k != "u_planned_kV2"})
    fig, axes = plt.subplots(2 * len(panels), 1, sharex=True, squeeze=False,
                             figsize=(10, 2.6 * len(panels) + 1.0),
                             gridspec_kw={"height_ratios": [2, 1] * len(panels)})
    for n, (true_key, est_key, std_key, label, unit, scale) in enumerate(panels):
        ax, err_ax = axes[2 * n, 0], axes[2 * n + 1, 0]
        t_est, v_est = series[est_key]
        if true_key in series:
            t_true, v_true = series[true_key]
            ax.plot(t_true - offset, v_true * scale, color="k", lw=1.0, label="true",
                    gid=f"{true_key}_true")
        if std_key in series:
            t_std, std = series[std_key]
            if t_std.size == t_est.size:
                ax.fill_between(t_est - offset, (v_est - 2 * std) * scale,
                                (v_est + 2 * std) * scale, color="tab:blue", alpha=0.25,
                                lw=0, label="estimate ± 2σ")
        ax.plot(t_est - offset, v_est * scale, color="tab:blue", lw=0.8, label="estimate",
                gid=f"{est_key}")
        ax.set_ylabel(f"{label}\n[{unit}]")
        ax.grid(True, alpha=0.3)
        low, high = ax.get_ylim()  # the legend in headroom above the data
        ax.set_ylim(low, high + 0.3 * (high - low))
        ax.legend(loc="upper left", ncol=3, framealpha=0.9)
        matched = (matched_error(series[true_key], (t_est, v_est))
                   if true_key in series else None)
        if matched is not None:
            t_err, err, truth = matched
            # scored as the run's summary scores it: from SCORE_AFTER_S after the start
            scored = t_err >= float(t_est[0]) + SCORE_AFTER_S
            if not scored.any():
                scored = np.ones_like(t_err, dtype=bool)
            rms = float(np.sqrt(np.mean(err[scored] ** 2)))
            after = f" after {SCORE_AFTER_S:g} s"
            if est_key == "d_hat_Nm":
                ref = float(np.sqrt(np.mean(truth[scored] ** 2)))
                what = f"error, NRMSE {rms / ref:.3g}{after}" if ref > 0 else "error"
            else:
                what = f"error, RMS {rms * scale:.3g} {unit}{after}"
            err_ax.plot(t_err - offset, err * scale, color="tab:red", lw=0.7, label=what,
                        gid=f"{est_key}_error")
            err_ax.axhline(0.0, color="tab:gray", lw=0.5)
            err_ax.legend(loc="upper left", framealpha=0.9)
        err_ax.set_ylabel(f"error\n[{unit}]")
        err_ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(time_label)
    what = "estimated against true excitation and state"
    suptitle(fig, f"{what}\n{title or run_title(info)}")
    panel_layout(fig)
    return fig


def solve_time_figure(data: dict[str, TopicData],
                      namespace: str = itf.DEFAULT_NAMESPACE, title: str = ""):
    """Histogram of the MPC's solve times with their median and p95 as vertical lines, the
    legend giving their values (those of the report's summary); None without solve times."""
    plt = pyplot()
    series = topic_series(data, namespace)
    if "solve_ms" not in series:
        return None
    values = series["solve_ms"][1]
    values = values[np.isfinite(values)]
    if not values.size:
        return None
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    ax.hist(values, bins=min(50, max(5, values.size // 10)), color="tab:blue", alpha=0.8,
            label=f"{values.size} solves")
    median, p95 = float(np.median(values)), float(np.percentile(values, 95))
    ax.axvline(median, color="k", lw=1.2, label=f"median {median:.3g} ms", gid="solve_median")
    ax.axvline(p95, color="tab:red", lw=1.2, ls="--", label=f"p95 {p95:.3g} ms",
               gid="solve_p95")
    ax.set_xlabel("MPC solve time [ms]")
    ax.set_ylabel("steps")
    ax.legend(loc="upper right", framealpha=0.9)
    if title:
        ax.set_title(wrap_title(title, fig, STYLE["axes.titlesize"]))
    ax.grid(True, alpha=0.3)
    return fig


#: How the report writes its figures: zlib level 1, the same pixels as the default level 6
#: written faster, for somewhat larger files (docs/performance.md).
_PNG = {"dpi": 110, "pil_kwargs": {"compress_level": 1}}


def plot_run(data: dict[str, TopicData], out_dir: str | Path,
             namespace: str = itf.DEFAULT_NAMESPACE, title: str = "",
             info: dict[str, Any] | None = None, parallel: bool = True,
             drawing: FigureDrawing | None = None) -> list[Path]:
    """Write ``overview.png`` (:func:`overview_figure`), ``mpc_solve_time.png`` (histogram)
    if the MPC status is present and ``estimation.png`` (:func:`estimation_figure`) if the
    estimator's topics are; returns the written paths (in that order).

    ``parallel``: on a machine with more than one core, the figures after the overview are
    drawn by a forked process while this one draws the overview (same files; if that
    process fails, they are drawn here).  ``drawing`` (:func:`start_figure_drawing`,
    started before the bag was read): that process draws them instead, in the same way;
    if it fails, they are drawn here.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    info = describe_run(data, namespace) if info is None else info
    title = title or run_title(info)
    if drawing is not None and drawing.send(data, out, namespace, info, title):
        names = drawing.result()
        if names is not None:
            return [out / name for name in names]
    return [out / name for name in _draw_figures(data, out, namespace, info, title, parallel)]


def _draw_figures(data: dict[str, TopicData], out: Path, namespace: str,
                  info: dict[str, Any], title: str, parallel: bool) -> list[str]:
    """:func:`plot_run`'s drawing in this process (and a fork of it): the names written."""
    pyplot()  # styled, before a fork: the drawing process inherits it
    overview = overview_figure(data, namespace, info, title)
    if overview is None:
        return []
    rest = [("mpc_solve_time.png", lambda: solve_time_figure(data, namespace, title)),
            ("estimation.png", lambda: estimation_figure(data, namespace, info, title))]
    child = _start_drawing(rest, out) if parallel and _cores() > 1 else None
    _save(overview, out / "overview.png")
    names = _finish_drawing(child)
    if names is None:  # drawn here: sequentially, or the drawing process failed
        names = [name for name, build in rest if _draw(build, out / name)]
    return ["overview.png", *names]


class FigureDrawing:
    """A forked process that imports and styles matplotlib at once, then draws the figures
    of the data that :meth:`send` gives it as :func:`plot_run` does (the overview, and the
    other figures in a fork of it); :func:`start_figure_drawing` starts it.  Its import
    happens while this process reads the bag."""

    def __init__(self, process, jobs, answers) -> None:
        self._process, self._jobs, self._answers = process, jobs, answers
        self._answered = False

    @property
    def exitcode(self) -> int | None:
        return self._process.exitcode

    def send(self, data, out: Path, namespace: str, info: dict[str, Any],
             title: str) -> bool:
        """Hand the figures over; False (and the process ended) if they cannot be sent,
        e.g. data that cannot be pickled."""
        try:
            self._jobs.send((data, out, namespace, info, title))
        except Exception:  # noqa: BLE001 - anything that stops the hand-over: drawn here
            self.close()
            return False
        return True

    def result(self) -> list[str] | None:
        """The names of the files it wrote; None if it failed."""
        try:
            names = self._answers.recv()
            self._answered = True
        except (EOFError, OSError):  # it died before it answered (its traceback: stderr)
            names = None
        self.close()
        return names if self._process.exitcode == 0 else None

    def close(self) -> None:
        """End the process: at once if it has not answered (nothing was sent, or this
        process was interrupted), with the process it forked."""
        for end in (self._jobs, self._answers):
            end.close()
        if not self._answered and self._process.is_alive():
            try:
                os.killpg(self._process.pid, signal.SIGTERM)  # its own group (see draw)
            except (ProcessLookupError, PermissionError):
                pass
        self._process.join()


def start_figure_drawing() -> FigureDrawing | None:
    """Start the process of :class:`FigureDrawing`; None on one core or where processes
    cannot be forked (then :func:`plot_run` draws here)."""
    if _cores() < 2:
        return None
    import multiprocessing

    try:
        context = multiprocessing.get_context("fork")
    except ValueError:
        return None
    jobs_in, jobs_out = context.Pipe(duplex=False)
    answers_in, answers_out = context.Pipe(duplex=False)

    def draw() -> None:
        # A process group of its own (with the process it forks): Ctrl-C in a terminal
        # reaches only the report, which then ends this group (close).
        _own_group()
        jobs_out.close()
        answers_in.close()
        pyplot()
        try:
            job = jobs_in.recv()
        except (EOFError, OSError):  # nothing to draw: the report ended before its figures
            return
        answers_out.send(_draw_figures(*job, parallel=True))

    # not a daemon: it forks the process of the figures after the overview; it ends when
    # this process closes its pipe or ends
    process = context.Process(target=draw, daemon=False)
    try:
        process.start()
    except OSError:
        return None
    _own_group(process.pid)  # here as well: whichever runs first, no Ctrl-C in between
    jobs_in.close()
    answers_out.close()
    return FigureDrawing(process, jobs_out, answers_in)


def _own_group(pid: int = 0) -> None:
    """Make process ``pid`` (0: this one) the leader of a process group of its own."""
    try:
        os.setpgid(pid, pid)
    except (AttributeError, OSError):  # not POSIX, or it has exited already
        pass


def _save(fig, path: Path) -> Path:
    fig.savefig(path, **_PNG)
    pyplot().close(fig)
    return path


def _draw(build, path: Path) -> bool:
    """Draw and write one figure; False if there is nothing to draw."""
    fig = build()
    if fig is None:
        return False
    _save(fig, path)
    return True


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _start_drawing(figures, out: Path):
    """A forked process that draws ``figures`` ((name, build) pairs) into ``out`` and sends
    back the names it wrote; None where processes cannot be forked."""
    import multiprocessing

    try:
        context = multiprocessing.get_context("fork")
    except ValueError:
        return None
    receive, send = context.Pipe(duplex=False)

    def draw() -> None:
        send.send([name for name, build in figures if _draw(build, out / name)])

    process = context.Process(target=draw, daemon=True)
    try:
        process.start()
    except OSError:
        return None
    send.close()
    return process, receive


def _finish_drawing(child) -> list[str] | None:
    """The names the drawing process wrote, None without one or if it failed."""
    if child is None:
        return None
    process, receive = child
    try:
        names = receive.recv()
    except (EOFError, OSError):  # it died before it answered (its traceback is on stderr)
        names = None
    finally:
        receive.close()
        process.join()
    return names if process.exitcode == 0 else None
