"""Figures of the experiments (matplotlib, Agg backend, small PNGs).

Public API
----------
plot_ground_truth(gt, path)
plot_horizon_study(rows, path)
plot_horizon_comparison(gt, inputs_by_horizon, states_by_horizon, path)
plot_pareto(rows, path, adaptive=None)
plot_weight_study(traces, targets, path)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["plot_ground_truth", "plot_horizon_study", "plot_horizon_comparison",
           "plot_pareto", "plot_weight_study"]

DPI = 90


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> str:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return str(path)


def plot_ground_truth(gt, path: str | Path) -> str:
    """Input, flap angle and accumulated costs of the ground-truth OCP."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    t = gt.time_s
    axes[0].plot(t, gt.u, lw=0.8)
    axes[0].set_ylabel("u [kV$^2$]")
    axes[0].set_title(f"ground-truth OCP, w2 = {gt.weights[1]:g}: J1 = {gt.J1_MJ:.4f} MJ, "
                      f"J2 = {gt.J2:.4g} ({gt.status}, {gt.solve_time_s:.1f} s)")
    axes[1].plot(t, gt.xi[:, 0], lw=0.8)
    axes[1].set_ylabel("theta [rad]")
    axes[2].plot(t, gt.xi[:, 5], lw=1.0, label="J1 [MJ]")
    axes[2].plot(t, gt.xi[:, 6], lw=1.0, label="J2 [-]")
    axes[2].legend(loc="best")
    axes[2].set_xlabel("time [s]")
    return _save(fig, path)


def plot_horizon_study(rows: Sequence[Mapping[str, Any]], path: str | Path) -> str:
    """Deviation from the ground truth, energy difference and solve time per horizon."""
    plt = _pyplot()
    h = np.array([r["horizon_s"] for r in rows])
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True, constrained_layout=True)
    axes[0].plot(h, [r["MAE_kV2"] for r in rows], "o-", label="MAE, whole window")
    axes[0].plot(h, [r["MAE_interior_kV2"] for r in rows], "s--",
                 label="MAE, window minus longest horizon")
    axes[0].set_ylabel("mean |u_MPC - u_OCP| [kV$^2$]")
    ax2 = axes[0].twinx()
    ax2.plot(h, [r["L2_kV2_sqrt_s"] for r in rows], "^:", color="tab:red", label="L2 norm")
    ax2.set_ylabel("L2 norm [kV$^2$ s$^{1/2}$]", color="tab:red")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("MPC vs ground-truth OCP (nominal plant)")
    axes[1].plot(h, [r["energy_diff_pct"] for r in rows], "o-")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].axhline(-0.5, color="tab:gray", lw=0.5, ls="--")
    axes[1].set_ylabel("(E_MPC - E_OCP)/E_OCP [%]")
    axes[2].plot(h, [r["solve_ms_median"] for r in rows], "o-", label="median")
    axes[2].plot(h, [r["solve_ms_p95"] for r in rows], "s--", label="p95")
    axes[2].set_ylabel("solve time [ms]")
    axes[2].set_xlabel("prediction horizon [s]")
    axes[2].legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def plot_horizon_comparison(gt, inputs: Mapping[float, np.ndarray],
                            angles: Mapping[float, np.ndarray], path: str | Path) -> str:
    """Input and flap angle of MPCs with a few horizons next to the ground truth."""
    plt = _pyplot()
    hs = sorted(inputs)
    fig, axes = plt.subplots(2, len(hs), figsize=(5 * len(hs), 5), sharex=True, squeeze=False,
                             constrained_layout=True)
    t = gt.time_s
    for j, h in enumerate(hs):
        axes[0, j].plot(t, gt.u, color="k", lw=1.2, label="OCP")
        axes[0, j].plot(t, inputs[h], color="tab:orange", lw=0.8, label=f"MPC {h:g} s")
        axes[0, j].set_title(f"horizon {h:g} s")
        axes[0, j].set_ylabel("u [kV$^2$]")
        axes[0, j].legend(loc="upper right", fontsize=8)
        axes[1, j].plot(t, gt.xi[:, 0], color="k", lw=1.2, label="OCP")
        axes[1, j].plot(t, angles[h], color="tab:orange", lw=0.8, label="MPC")
        axes[1, j].set_ylabel("theta [rad]")
        axes[1, j].set_xlabel("time [s]")
    return _save(fig, path)


def plot_pareto(rows: Sequence[Mapping[str, Any]], path: str | Path,
                adaptive: Sequence[Mapping[str, Any]] | None = None,
                title: str = "fixed-weight MPC") -> str:
    """J1 against J2 per wave; optional adaptive runs as stars."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    waves = sorted({r["wave"] for r in rows})
    for wave in waves:
        items = sorted((r for r in rows if r["wave"] == wave), key=lambda r: r["w2"])
        ax.plot([r["J1_MJ"] for r in items], [r["J2"] for r in items], "o-", ms=4,
                label=f"fixed w2, {wave}")
    for a in adaptive or []:
        ax.plot(a["J1_MJ"], a["J2"], "*", ms=12,
                label=f"adaptive J_d = {a['J_d']:g}, {a['wave']}")
        ax.axhline(a["J_d"], color="tab:gray", lw=0.6, ls="--")
    if adaptive:
        # Zoom on the damage budgets: the extreme weights lie far outside.
        top = 2.0 * max(a["J_d"] for a in adaptive)
        shown = [r["J1_MJ"] for r in rows if r["J2"] <= top] + [a["J1_MJ"] for a in adaptive]
        pad = 0.05 * (max(shown) - min(shown) or 1.0)
        ax.set_ylim(-0.02 * top, top)
        ax.set_xlim(min(shown) - pad, max(shown) + pad)
    ax.set_xlabel("J1 [MJ] (negative = harvested)")
    ax.set_ylabel("J2 [-]")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="best")
    return _save(fig, path)


def plot_weight_study(traces: Mapping[tuple[str, float], Mapping[str, Sequence[float]]],
                      path: str | Path) -> str:
    """Paper's three-row figure: damage, weight index and energy over time, a column per sea."""
    plt = _pyplot()
    waves = sorted({w for w, _ in traces})
    fig, axes = plt.subplots(3, len(waves), figsize=(4.2 * len(waves), 7), sharex=True,
                             squeeze=False, constrained_layout=True)
    for j, wave in enumerate(waves):
        for (w, target), tr in sorted(traces.items()):
            if w != wave:
                continue
            t = np.asarray(tr["time_s"])
            line, = axes[0, j].plot(t, tr["J2"], lw=1.0, label=f"J_d = {target:g}")
            axes[0, j].axhline(target, color=line.get_color(), lw=0.6, ls="--")
            axes[1, j].step(t, tr["weight_index"], where="post", lw=1.0, color=line.get_color())
            axes[2, j].plot(t, -np.asarray(tr["J1_MJ"]), lw=1.0, color=line.get_color())
        axes[0, j].set_title(wave, fontsize=9)
        axes[0, j].legend(fontsize=8, loc="upper left")
        axes[2, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("damage J2 [-]")
    axes[1, 0].set_ylabel("weight index")
    axes[2, 0].set_ylabel("energy -J1 [MJ]")
    return _save(fig, path)
