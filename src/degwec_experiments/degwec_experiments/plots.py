"""Figures of the experiments (matplotlib, Agg backend, small PNGs), in the one style of
:mod:`degwec_experiments.figure_style` (font sizes, no axis offset, angles in degrees).

Each figure has a builder that returns the matplotlib figure (``*_figure``, for notebooks and
tests) and a ``plot_*`` that writes it as PNG and returns the path.  Titles name what was
computed: the sea (:func:`sea_title`), the window or duration and the weights.

Public API
----------
sea_title(wave) -> str, seas_title(waves) -> str
ground_truth_figure(gt, sea="") / plot_ground_truth(gt, path, sea="")
horizon_study_figure(rows, title="") / plot_horizon_study(rows, path, title="")
horizon_comparison_figure(gt, inputs_by_horizon, angles_by_horizon, title="") /
    plot_horizon_comparison(gt, inputs_by_horizon, angles_by_horizon, path, title="")
pareto_figure(rows, adaptive=None, title=...) / plot_pareto(rows, path, adaptive=None, title=...)
weight_study_figure(traces, title="", sea_states=None, budget_lines=None) /
    plot_weight_study(traces, path, title="", sea_states=None, budget_lines=None)
weight_front_figure(front, adaptive, title="") / plot_weight_front(front, adaptive, path, title="")
forecast_study_figure(rows, title="") / plot_forecast_study(rows, path, title="")
forecast_skill_figure(rows, title="") / plot_forecast_skill(rows, path, title="")
forecast_damage_figure(traces, targets, title="") /
    plot_forecast_damage(traces, targets, path, title="")
estimation_nrmse_figure(rows, title="", target=None) /
    plot_estimation_nrmse(rows, path, title="", target=None)
estimation_energy_figure(rows, title="") / plot_estimation_energy(rows, path, title="")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from degwec_experiments.figure_style import DEG_PER_RAD, format_duration, pyplot, suptitle
from degwec_experiments.skill_bands import band_edges, skill_bands, skill_column

__all__ = ["sea_title", "seas_title", "ground_truth_figure", "plot_ground_truth",
           "horizon_study_figure", "plot_horizon_study", "horizon_comparison_figure",
           "plot_horizon_comparison",
           "pareto_figure", "plot_pareto", "weight_study_figure", "plot_weight_study",
           "weight_front_figure", "plot_weight_front",
           "forecast_study_figure", "plot_forecast_study", "forecast_skill_figure",
           "plot_forecast_skill", "forecast_damage_figure", "plot_forecast_damage",
           "estimation_nrmse_figure", "plot_estimation_nrmse", "estimation_energy_figure",
           "plot_estimation_energy"]

DPI = 90

#: Input above which the DEG accumulates damage [kV^2] (drawn on the input axes).
DAMAGE_THRESHOLD_KV2 = 484.0


def _save(fig, path: str | Path) -> str:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    pyplot().close(fig)
    return str(path)


def sea_title(wave) -> str:
    """The sea of a :class:`~degwec_plant.wave_spec.WaveSpec` in a few words: the record's file
    name and column, or the generator's seed (and scale)."""
    if wave.record:
        return f"wave record {Path(wave.record).name}, {wave.column}"
    scale = f" x{wave.scale:g}" if wave.scale != 1.0 else ""
    schedule = (f", schedule {Path(wave.sea_schedule).name}"
                if getattr(wave, "sea_schedule", "") else "")
    return f"Bretschneider sea, seed {wave.seed}{scale}{schedule}"


def seas_title(waves: Sequence) -> str:
    """Several seas in a few words: the record file (the columns are in the legends) or the
    generator, else each sea."""
    records = {Path(w.record).name for w in waves}
    if len(records) == 1 and all(w.record for w in waves):
        return f"wave record {records.pop()}"
    if waves and not any(w.record for w in waves):
        return "Bretschneider sea"
    return "; ".join(sea_title(w) for w in waves)


def _threshold(ax) -> None:
    ax.axhline(DAMAGE_THRESHOLD_KV2, color="red", ls="--", lw=0.7,
               label=f"damage threshold {DAMAGE_THRESHOLD_KV2:g} kV$^2$")


def ground_truth_figure(gt, sea: str = ""):
    """Input, flap angle, accumulated J1 and J2 (each on its own axes) of the ground truth."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(8, 7.5), sharex=True, constrained_layout=True)
    t = gt.time_s
    axes[0].plot(t, gt.u, lw=0.8, label="u")
    _threshold(axes[0])
    axes[0].set_ylabel("input u [kV$^2$]")
    axes[0].legend(loc="upper left")
    axes[1].plot(t, gt.xi[:, 0] * DEG_PER_RAD, lw=0.8)
    axes[1].set_ylabel("flap angle\ntheta [deg]")
    axes[2].plot(t, gt.xi[:, 5], lw=1.0, color="tab:green")
    axes[2].set_ylabel("accumulated J1 [MJ]\n(< 0: harvested)")
    axes[3].plot(t, gt.xi[:, 6], lw=1.0, color="tab:red")
    axes[3].set_ylabel("accumulated\ndamage J2 [-]")
    axes[3].set_xlabel("time [s]")
    where = ", ".join(part for part in (
        sea, f"[{t[0]:g}, {t[-1]:g}] s", f"w2 = {gt.weights[1]:g}") if part)
    suptitle(fig, f"ground-truth OCP: {where}\nJ1 = {gt.J1_MJ:.4f} MJ, J2 = {gt.J2:.4g}; "
              f"{gt.status} after {gt.iterations} iterations, solve "
              f"{format_duration(gt.solve_time_s)}")
    return fig


def plot_ground_truth(gt, path: str | Path, sea: str = "") -> str:
    """Write :func:`ground_truth_figure` to ``path``."""
    return _save(ground_truth_figure(gt, sea), path)


def horizon_study_figure(rows: Sequence[Mapping[str, Any]], title: str = ""):
    """Deviation from the ground truth, energy difference and solve time per horizon."""
    plt = pyplot()
    h = np.array([r["horizon_s"] for r in rows])
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True, constrained_layout=True)
    axes[0].plot(h, [r["MAE_kV2"] for r in rows], "o-", label="MAE, whole window")
    axes[0].plot(h, [r["MAE_interior_kV2"] for r in rows], "s--",
                 label="MAE, window minus longest horizon")
    axes[0].set_ylabel("mean |u_MPC - u_OCP| [kV$^2$]")
    ax2 = axes[0].twinx()
    ax2.plot(h, [r["L2_kV2_sqrt_s"] for r in rows], "^:", color="tab:red",
             label="L2 norm (right axis)")
    ax2.set_ylabel("L2 norm [kV$^2$ s$^{1/2}$]", color="tab:red")
    handles = axes[0].get_lines() + ax2.get_lines()
    axes[0].legend(handles, [line.get_label() for line in handles], loc="upper right")
    axes[1].plot(h, [r["energy_diff_pct"] for r in rows], "o-", label="this study")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].axhline(-0.5, color="tab:gray", lw=0.7, ls="--", label="-0.5 % (the paper at 60 s)")
    axes[1].set_ylabel("(E_MPC - E_OCP)/E_OCP [%]")
    axes[1].legend(loc="lower right")
    axes[2].plot(h, [r["solve_ms_median"] for r in rows], "o-", label="median")
    axes[2].plot(h, [r["solve_ms_p95"] for r in rows], "s--", label="p95")
    axes[2].set_ylabel("solve time per step [ms]")
    axes[2].set_xlabel("prediction horizon [s]")
    axes[2].legend(loc="best")
    suptitle(fig, title or "MPC against the ground-truth OCP")
    return fig


def plot_horizon_study(rows: Sequence[Mapping[str, Any]], path: str | Path,
                       title: str = "") -> str:
    """Write :func:`horizon_study_figure` to ``path``."""
    return _save(horizon_study_figure(rows, title), path)


def horizon_comparison_figure(gt, inputs: Mapping[float, np.ndarray],
                              angles: Mapping[float, np.ndarray], title: str = ""):
    """Input and flap angle (``angles`` [rad], drawn in degrees) of MPCs with a few horizons
    next to the ground truth, a column per horizon."""
    plt = pyplot()
    hs = sorted(inputs)
    # at least 9 in wide: one column leaves the title room for its line
    fig, axes = plt.subplots(2, len(hs), figsize=(max(9.0, 5 * len(hs)), 5.4), sharex=True,
                             squeeze=False, constrained_layout=True)
    t = gt.time_s
    for j, h in enumerate(hs):
        axes[0, j].plot(t, gt.u, color="k", lw=1.2, label="OCP")
        axes[0, j].plot(t, inputs[h], color="tab:orange", lw=0.8, label=f"MPC {h:g} s")
        axes[0, j].set_title(f"horizon {h:g} s")
        axes[0, j].set_ylabel("input u [kV$^2$]")
        axes[0, j].legend(loc="best")
        axes[1, j].plot(t, gt.xi[:, 0] * DEG_PER_RAD, color="k", lw=1.2, label="OCP")
        axes[1, j].plot(t, np.asarray(angles[h], dtype=float) * DEG_PER_RAD,
                        color="tab:orange", lw=0.8, label="MPC")
        axes[1, j].set_ylabel("flap angle theta [deg]")
        axes[1, j].set_xlabel("time [s]")
    suptitle(fig, title or "MPC against the ground-truth OCP")
    return fig


def plot_horizon_comparison(gt, inputs: Mapping[float, np.ndarray],
                            angles: Mapping[float, np.ndarray], path: str | Path,
                            title: str = "") -> str:
    """Write :func:`horizon_comparison_figure` to ``path``."""
    return _save(horizon_comparison_figure(gt, inputs, angles, title), path)


def pareto_figure(rows: Sequence[Mapping[str, Any]],
                  adaptive: Sequence[Mapping[str, Any]] | None = None,
                  title: str = "fixed-weight MPC"):
    """J1 against J2 per wave, the extreme weights named; optional adaptive runs as stars
    with their damage target J_d as a dashed line of the same colour."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    waves = sorted({r["wave"] for r in rows})
    for wave in waves:
        items = sorted((r for r in rows if r["wave"] == wave), key=lambda r: r["w2"])
        line, = ax.plot([r["J1_MJ"] for r in items], [r["J2"] for r in items], "o-", ms=4,
                        label=f"fixed weights, {wave}")
        # right of the end points: a front runs from its top left (smallest damage weight)
        # to its bottom right, so nothing of it lies there
        for r in (items[0], items[-1]) if len(items) > 1 else items[:1]:
            ax.annotate(f"w2 = {r['w2']:.3g}", (r["J1_MJ"], r["J2"]), xytext=(7, 0),
                        textcoords="offset points", fontsize=7, va="center",
                        color=line.get_color())
    for a in adaptive or []:
        star, = ax.plot(a["J1_MJ"], a["J2"], "*", ms=12,
                        label=f"adaptive, J_d = {a['J_d']:g} (dashed), {a['wave']}")
        ax.axhline(a["J_d"], color=star.get_color(), lw=0.8, ls="--")
    if adaptive:
        # Zoom on the damage budgets: the extreme weights lie far outside.
        top = 2.0 * max(a["J_d"] for a in adaptive)
        shown = [r["J1_MJ"] for r in rows if r["J2"] <= top] + [a["J1_MJ"] for a in adaptive]
        pad = 0.05 * (max(shown) - min(shown) or 1.0)
        ax.set_ylim(-0.02 * top, top)
        ax.set_xlim(min(shown) - pad, max(shown) + pad)
    else:  # room for the weights' names right of the fronts
        low, high = ax.get_xlim()
        ax.set_xlim(low, high + 0.12 * (high - low))
    ax.set_xlabel("J1 [MJ] (negative = harvested)")
    ax.set_ylabel("damage J2 [-]")
    suptitle(fig, title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return fig


def plot_pareto(rows: Sequence[Mapping[str, Any]], path: str | Path,
                adaptive: Sequence[Mapping[str, Any]] | None = None,
                title: str = "fixed-weight MPC") -> str:
    """Write :func:`pareto_figure` to ``path``."""
    return _save(pareto_figure(rows, adaptive, title), path)


#: Line style of each weight supervisor in the weight-study figures.
SUPERVISOR_STYLES = {"heuristic": dict(ls="-", marker="*"),
                     "budget": dict(ls="-.", marker="P")}


def _supervisor_style(name: str) -> dict[str, str]:
    return SUPERVISOR_STYLES.get(name, dict(ls=":", marker="X"))


def _sea_state_axes(ax, state: Mapping[str, Sequence[float]] | None) -> None:
    """Hs on ``ax`` and Tp on a twin axis (or a note that a record has no known sea state)."""
    if state is None:
        ax.text(0.5, 0.5, "recorded sea:\nsea state not known", ha="center", va="center",
                transform=ax.transAxes, fontsize=8, color="tab:gray")
        ax.set_yticks([])
        return
    ax.plot(state["time_s"], state["Hs_m"], color="k", lw=1.2, label="Hs")
    hs = np.asarray(state["Hs_m"], dtype=float)
    ax.set_ylim(0.0, 1.15 * float(hs.max()))
    twin = ax.twinx()
    twin.plot(state["time_s"], state["Tp_s"], color="tab:purple", lw=1.0, ls="--", label="Tp")
    tp = np.asarray(state["Tp_s"], dtype=float)
    twin.set_ylim(0.0, 1.15 * float(tp.max()))
    twin.tick_params(axis="y", colors="tab:purple")
    handles = ax.get_lines() + twin.get_lines()
    ax.legend(handles, [h.get_label() for h in handles], loc="lower right")


def weight_study_figure(traces: Mapping[tuple[str, str, float], Mapping[str, Sequence[float]]],
                        title: str = "",
                        sea_states: Mapping[str, Mapping[str, Sequence[float]] | None]
                        | None = None,
                        budget_lines: Mapping[float, tuple[float, float]] | None = None):
    """The paper's Fig. 4 with the sea on top: sea state (Hs, and Tp dashed on the right axis;
    with ``sea_states`` by wave), damage (each J_d dashed, the budget line dotted when
    ``budget_lines`` gives ``{J_d: (t_start, t_bd)}``), weight index and energy over time, a
    column per sea.  ``traces`` by (wave, supervisor, J_d): colour per J_d, line style per
    supervisor."""
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    waves = sorted({key[0] for key in traces})
    targets = sorted({key[2] for key in traces})
    colours = {jd: f"C{i}" for i, jd in enumerate(targets)}
    top = 1 if sea_states is not None else 0
    fig, axes = plt.subplots(3 + top, len(waves), figsize=(4.2 * len(waves) + 0.6,
                                                            7.4 + 1.8 * top),
                             sharex=True, squeeze=False, constrained_layout=True)
    for j, wave in enumerate(waves):
        if top:
            _sea_state_axes(axes[0, j], sea_states.get(wave))
        for (w, supervisor, target), tr in sorted(traces.items()):
            if w != wave:
                continue
            t = np.asarray(tr["time_s"])
            style = dict(color=colours[target], ls=_supervisor_style(supervisor)["ls"])
            axes[top, j].plot(t, tr["J2"], lw=1.0, label=f"{supervisor}, J_d = {target:g}",
                              **style)
            axes[top + 1, j].step(t, tr["weight_index"], where="post", lw=1.0, **style)
            axes[top + 2, j].plot(t, -np.asarray(tr["J1_MJ"]), lw=1.0, **style)
        for target in targets:
            axes[top, j].axhline(target, color=colours[target], lw=0.6, ls="--")
            if budget_lines and target in budget_lines:
                t_start, t_bd = budget_lines[target]
                axes[top, j].plot([t_start, t_bd], [0.0, target], color=colours[target],
                                  lw=0.6, ls=":")
        axes[0, j].set_title(wave)
        axes[top + 1, j].yaxis.set_major_locator(MaxNLocator(integer=True))
        axes[-1, j].set_xlabel("time [s]")
    if top:
        axes[0, 0].set_ylabel("sea state: Hs [m]\n(Tp [s] dashed, right)")
    axes[top, 0].set_ylabel("damage J2 [-]")
    axes[top + 1, 0].set_ylabel("weight index [-]")
    axes[top + 2, 0].set_ylabel("energy -J1 [MJ]")
    note = "J_d dashed" + (", budget line dotted" if budget_lines else "")
    axes[top, 0].legend(loc="upper left", title=note)
    if title:
        suptitle(fig, title)
    return fig


def plot_weight_study(traces: Mapping[tuple[str, str, float], Mapping[str, Sequence[float]]],
                      path: str | Path, title: str = "",
                      sea_states: Mapping[str, Mapping[str, Sequence[float]] | None]
                      | None = None,
                      budget_lines: Mapping[float, tuple[float, float]] | None = None) -> str:
    """Write :func:`weight_study_figure` to ``path``."""
    return _save(weight_study_figure(traces, title, sea_states, budget_lines), path)


def weight_front_figure(front: Sequence[Mapping[str, Any]],
                        adaptive: Sequence[Mapping[str, Any]], title: str = ""):
    """The paper's Fig. 5 for every sea: the fixed-weight front (J1 against J2) of each sea in
    its own panel, with the adaptive runs of that sea on it (marker per supervisor, colour per
    J_d, J_d as a dashed line of the same colour).  ``front``: rows of
    :func:`~degwec_experiments.pareto.front_rows`; ``adaptive``: rows of
    :func:`~degwec_experiments.weight_study.adaptive_rows`."""
    plt = pyplot()
    waves = sorted({r["wave"] for r in front})
    targets = sorted({a["J_d"] for a in adaptive})
    colours = {jd: f"C{i + 1}" for i, jd in enumerate(targets)}
    fig, axes = plt.subplots(1, len(waves), figsize=(4.4 * len(waves) + 0.6, 4.8),
                             squeeze=False, constrained_layout=True)
    for j, wave in enumerate(waves):
        ax = axes[0, j]
        items = sorted((r for r in front if r["wave"] == wave), key=lambda r: r["w2"])
        ax.plot([-r["energy_MJ"] for r in items], [r["J2"] for r in items], "o-", ms=3.5,
                color="C0", label="fixed weights")
        mine = [a for a in adaptive if a["wave"] == wave]
        for a in mine:
            marker = _supervisor_style(a["supervisor"])["marker"]
            ax.plot(-a["energy_MJ"], a["J2_tbd"], marker, ms=11, color=colours[a["J_d"]],
                    mec="k", mew=0.5, label=f"{a['supervisor']}, J_d = {a['J_d']:g}")
        for jd in targets:
            ax.axhline(jd, color=colours[jd], lw=0.8, ls="--")
        if mine:  # zoom on the budgets: the extreme weights lie far outside
            high = 2.0 * max(targets)
            shown = ([-r["energy_MJ"] for r in items if r["J2"] <= high]
                     + [-a["energy_MJ"] for a in mine])
            pad = 0.05 * (max(shown) - min(shown) or 1.0)
            ax.set_ylim(-0.02 * high, high)
            ax.set_xlim(min(shown) - pad, max(shown) + pad)
        ax.set_title(wave)
        ax.set_xlabel("J1 [MJ] (negative = harvested)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    axes[0, 0].set_ylabel("damage J2 [-] (adaptive: at t_bd)")
    suptitle(fig, title or "adaptive weights against the fixed-weight front")
    return fig


def plot_weight_front(front: Sequence[Mapping[str, Any]],
                      adaptive: Sequence[Mapping[str, Any]], path: str | Path,
                      title: str = "") -> str:
    """Write :func:`weight_front_figure` to ``path``."""
    return _save(weight_front_figure(front, adaptive, title), path)


#: Line style per forecast model (the same in every forecast-study figure).
FORECAST_STYLES = {"perfect": dict(color="k", marker="o", ls="-"),
                   "noisy": dict(color="tab:orange", marker="s", ls="--"),
                   "ar": dict(color="tab:blue", marker="^", ls="-")}


def _models_of(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    seen = [r["forecast"] for r in rows]
    return sorted(set(seen), key=seen.index)


def forecast_study_figure(rows: Sequence[Mapping[str, Any]], title: str = ""):
    """Energy relative to the perfect forecast and the objective against the horizon, one
    line per forecast model, a column per sea (rows of
    :func:`~degwec_experiments.forecast_study.study_rows`)."""
    plt = pyplot()
    waves = sorted({r["wave"] for r in rows})
    fig, axes = plt.subplots(2, len(waves), figsize=(4.2 * len(waves) + 0.6, 6.4),
                             sharex=True, squeeze=False, constrained_layout=True)
    for j, wave in enumerate(waves):
        for model in _models_of(rows):
            items = sorted((r for r in rows if r["wave"] == wave and r["forecast"] == model),
                           key=lambda r: r["horizon_s"])
            h = [r["horizon_s"] for r in items]
            style = FORECAST_STYLES.get(model, {})
            axes[0, j].plot(h, [r["energy_diff_pct"] for r in items], ms=4, label=model,
                            **style)
            axes[1, j].plot(h, [r["objective"] for r in items], ms=4, label=model, **style)
        axes[0, j].axhline(0.0, color="tab:gray", lw=0.5)
        axes[0, j].set_title(wave)
        axes[1, j].set_xlabel("prediction horizon [s]")
        axes[0, j].grid(True, alpha=0.3)
        axes[1, j].grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("energy against the perfect forecast\n(E - E_perfect)/|E_perfect| [%]")
    axes[1, 0].set_ylabel("objective w1 J1 + w2 J2\n(lower is better)")
    axes[0, 0].legend(loc="best")
    suptitle(fig, title or "closed loops with perfect, noisy and AR forecasts")
    return fig


def plot_forecast_study(rows: Sequence[Mapping[str, Any]], path: str | Path,
                        title: str = "") -> str:
    """Write :func:`forecast_study_figure` to ``path``."""
    return _save(forecast_study_figure(rows, title), path)


def forecast_skill_figure(rows: Sequence[Mapping[str, Any]], title: str = ""):
    """Forecast skill ``1 - RMSE/RMS`` per lead band of the forecasts the MPC received, one
    line per model at the longest horizon, a column per sea."""
    plt = pyplot()

    waves = sorted({r["wave"] for r in rows})
    longest = max(r["horizon_s"] for r in rows)
    shown = [r for r in rows if r["horizon_s"] == longest]
    # the bands of the longest horizon (the others end at shorter horizons)
    bands = [b for b in skill_bands(shown)
             if any(np.isfinite(r[skill_column(b)]) for r in shown)]
    fig, axes = plt.subplots(1, len(waves), figsize=(4.2 * len(waves) + 0.6, 3.8),
                             sharey=True, squeeze=False, constrained_layout=True)
    mids = [0.5 * sum(band_edges(b)) for b in bands]
    for j, wave in enumerate(waves):
        ax = axes[0, j]
        for model in _models_of(rows):
            row = next((r for r in shown if r["wave"] == wave and r["forecast"] == model),
                       None)
            if row is None:
                continue
            ax.plot(mids, [row[skill_column(b)] for b in bands], ms=4, label=model,
                    **FORECAST_STYLES.get(model, {}))
        for b in bands:
            ax.axvline(band_edges(b)[1], color="tab:gray", lw=0.4, ls=":")
        ax.axhline(0.0, color="tab:gray", lw=0.6)
        ax.set_title(wave)
        ax.set_xlabel("lead time [s] (band centres; dotted: band edges)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("skill 1 - RMSE/RMS [-]")
    axes[0, 0].legend(loc="best")
    suptitle(fig, title or f"forecast skill against lead time, horizon {longest:g} s")
    return fig


def plot_forecast_skill(rows: Sequence[Mapping[str, Any]], path: str | Path,
                        title: str = "") -> str:
    """Write :func:`forecast_skill_figure` to ``path``."""
    return _save(forecast_skill_figure(rows, title), path)


def forecast_damage_figure(traces: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                           targets: Mapping[str, float], title: str = ""):
    """Adaptive runs: damage (J_d dashed) and weight index over time, one line per forecast
    model, a column per sea; ``traces`` by (wave, model), ``targets`` J_d by wave."""
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    waves = sorted({w for w, _ in traces})
    fig, axes = plt.subplots(2, len(waves), figsize=(4.2 * len(waves) + 0.6, 5.6),
                             sharex=True, squeeze=False, constrained_layout=True)
    for j, wave in enumerate(waves):
        for (w, model), tr in traces.items():
            if w != wave:
                continue
            style = {k: v for k, v in FORECAST_STYLES.get(model, {}).items() if k != "marker"}
            axes[0, j].plot(tr["time_s"], tr["J2"], lw=1.0, label=model, **style)
            axes[1, j].step(tr["time_s"], tr["weight_index"], where="post", lw=1.0, **style)
        axes[0, j].axhline(targets[wave], color="red", lw=0.7, ls="--",
                           label=f"J_d = {targets[wave]:g}")
        axes[0, j].set_title(wave)
        axes[1, j].yaxis.set_major_locator(MaxNLocator(integer=True))
        axes[1, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("damage J2 [-]")
    axes[1, 0].set_ylabel("weight index [-]")
    axes[0, 0].legend(loc="upper left")
    suptitle(fig, title or "adaptive weights with each forecast")
    return fig


def plot_forecast_damage(traces: Mapping[tuple[str, str], Mapping[str, Sequence[float]]],
                         targets: Mapping[str, float], path: str | Path,
                         title: str = "") -> str:
    """Write :func:`forecast_damage_figure` to ``path``."""
    return _save(forecast_damage_figure(traces, targets, title), path)


#: Colours of the estimator's excitation models.
ESTIMATOR_COLORS = {"ho": "tab:blue", "rw": "tab:orange"}


def _estimation_groups(rows: Sequence[Mapping[str, Any]]):
    """Sensor sets, models and mismatches of estimation rows (reference rows left out), in
    the rows' order."""
    est = [r for r in rows if r["sensors"] != "full"]

    def ordered(key):
        seen = [r[key] for r in est]
        return sorted(set(seen), key=seen.index)

    return est, ordered("sensors"), ordered("model"), ordered("mismatch")


def _bars(ax, x: float, width: float, values: Sequence[float], **style) -> None:
    """One bar at the mean of the finite ``values`` and a dot for each of them."""
    vals = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if not vals.size:
        return
    ax.bar(x, float(vals.mean()), width, alpha=0.75, edgecolor="k", lw=0.4, **style)
    ax.plot(np.full(vals.size, x), vals, "k.", ms=3)


def _points(ax, x: float, width: float, values: Sequence[float], color: str, marker: str,
            label: str | None) -> None:
    """A marker for each of the finite ``values`` at ``x`` and a bar across ``width`` at
    their mean (ratios near 1, where bars from 0 would show nothing)."""
    vals = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if not vals.size:
        return
    ax.plot(np.full(vals.size, x), vals, ls="none", marker=marker, ms=4, color=color,
            mfc="none", label=label)
    ax.hlines(float(vals.mean()), x - 0.4 * width, x + 0.4 * width, color=color, lw=2.0)


def estimation_nrmse_figure(rows: Sequence[Mapping[str, Any]], title: str = "",
                            target: float | None = None):
    """Excitation NRMSE per sensor set (bars per estimator model: the mean over seas and
    forecasts, dots: each run), a column per plant mismatch (rows of
    :func:`~degwec_experiments.estimation_study.study_rows`); ``target`` dashed."""
    plt = pyplot()
    est, sensors, models, mismatches = _estimation_groups(rows)
    fig, axes = plt.subplots(1, len(mismatches), figsize=(1.1 * len(sensors) * len(mismatches)
                                                          + 2.4, 3.8),
                             sharey=True, squeeze=False, constrained_layout=True)
    width = 0.8 / max(1, len(models))
    for j, mismatch in enumerate(mismatches):
        ax = axes[0, j]
        for i, name in enumerate(sensors):
            for m, model in enumerate(models):
                values = [r["excitation_nrmse"] for r in est if r["sensors"] == name
                          and r["model"] == model and r["mismatch"] == mismatch]
                _bars(ax, i + (m - (len(models) - 1) / 2) * width, width, values,
                      color=ESTIMATOR_COLORS.get(model, "tab:gray"),
                      label=model if i == 0 else None)
        if target is not None:
            ax.axhline(target, color="red", lw=0.8, ls="--", label=f"target {target:g}")
        ax.set_xticks(range(len(sensors)), sensors)
        ax.set_title(f"mismatch {mismatch}")
        ax.set_xlabel("sensor set")
        ax.grid(True, axis="y", alpha=0.3)
    axes[0, 0].set_ylabel("excitation NRMSE\nrms(d_hat - d) / rms(d) [-]")
    axes[0, 0].legend(loc="best", title="model")
    suptitle(fig, title or "excitation estimate per sensor set and model")
    return fig


def plot_estimation_nrmse(rows: Sequence[Mapping[str, Any]], path: str | Path,
                          title: str = "", target: float | None = None) -> str:
    """Write :func:`estimation_nrmse_figure` to ``path``."""
    return _save(estimation_nrmse_figure(rows, title, target), path)


def estimation_energy_figure(rows: Sequence[Mapping[str, Any]], title: str = "",
                             energy_target: float = 0.98, damage_band: float = 0.05):
    """Energy and damage relative to full information per sensor set, a column of markers
    per (model, forecast) (colour: the model, marker: the forecast; one per sea, the bar:
    their mean), a column of panels per plant mismatch; the energy target and the damage
    band dashed."""
    plt = pyplot()
    est, sensors, models, mismatches = _estimation_groups(rows)
    forecasts = sorted({r["forecast"] for r in est}, key=[r["forecast"] for r in est].index)
    series = [(m, f) for m in models for f in forecasts]
    fig, axes = plt.subplots(2, len(mismatches),
                             figsize=(1.3 * len(sensors) * len(mismatches) + 2.4, 6.0),
                             sharex=True, sharey="row", squeeze=False, constrained_layout=True)
    width = 0.8 / max(1, len(series))
    for j, mismatch in enumerate(mismatches):
        for row, key in enumerate(("energy_rel_full", "damage_rel_full")):
            ax = axes[row, j]
            for i, name in enumerate(sensors):
                for s, (model, forecast) in enumerate(series):
                    values = [r[key] for r in est if r["sensors"] == name
                              and r["model"] == model and r["forecast"] == forecast
                              and r["mismatch"] == mismatch]
                    _points(ax, i + (s - (len(series) - 1) / 2) * width, width, values,
                            color=ESTIMATOR_COLORS.get(model, "tab:gray"),
                            marker=FORECAST_STYLES.get(forecast, {}).get("marker", "o"),
                            label=f"{model}, {forecast}" if i == 0 else None)
            ax.axhline(1.0, color="tab:gray", lw=0.6)
            if row == 0:
                ax.axhline(energy_target, color="red", lw=0.8, ls="--",
                           label=f"target {energy_target:g}")
                ax.set_title(f"mismatch {mismatch}")
            else:
                for edge in (1.0 - damage_band, 1.0 + damage_band):
                    ax.axhline(edge, color="red", lw=0.8, ls="--")
                ax.set_xlabel("sensor set")
            ax.grid(True, axis="y", alpha=0.3)
        axes[1, j].set_xticks(range(len(sensors)), sensors)
    axes[0, 0].set_ylabel("energy / full information [-]")
    axes[1, 0].set_ylabel("damage J2 / full information [-]")
    axes[0, 0].legend(loc="lower left", title="model, forecast")
    suptitle(fig, title or "controlling from measurements against full information")
    return fig


def plot_estimation_energy(rows: Sequence[Mapping[str, Any]], path: str | Path,
                           title: str = "") -> str:
    """Write :func:`estimation_energy_figure` to ``path``."""
    return _save(estimation_energy_figure(rows, title), path)
