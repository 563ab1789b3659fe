"""One style in every experiment figure: axis labels at least as large as tick labels, no
axis offset text, angles in degrees, solve times that never read 0.0, titles broken at
their separators."""

from __future__ import annotations

import numpy as np
import pytest

from degwec_experiments.figure_style import (
    DEG_PER_RAD,
    format_duration,
    pyplot,
    style_faults,
    wrap_title,
)
from degwec_experiments.ground_truth import GroundTruth
from degwec_experiments.plots import (
    estimation_energy_figure,
    estimation_nrmse_figure,
    forecast_damage_figure,
    forecast_skill_figure,
    forecast_study_figure,
    ground_truth_figure,
    horizon_comparison_figure,
    horizon_study_figure,
    pareto_figure,
    weight_front_figure,
    weight_study_figure,
)

pytest.importorskip("matplotlib")


def _ground_truth(solve_time_s=0.004):
    t = 0.5 * np.arange(241)
    xi = np.zeros((241, 7))
    xi[:, 0] = 0.3 * np.sin(0.6 * t)
    xi[:, 5] = -0.01 * t
    # damage that barely changes far from 0: matplotlib's default would print the axis
    # as an offset ("1e-6+1.15e-1") above the panel
    xi[:, 6] = 0.115 + 1e-8 * t
    return GroundTruth(time_s=t, u=np.where(np.sin(t) > 0.9, 600.0, 0.0), xi=xi,
                       excitation=np.cos(t), weights=(0.6, 0.4), status="Solve_Succeeded",
                       success=True, iterations=16, solve_time_s=solve_time_s,
                       build_time_s=12.0, objective=-1.0, J1_with_storage_MJ=-3.0)


def _horizon_rows():
    return [{"horizon_s": h, "MAE_kV2": 20.0 / h, "MAE_interior_kV2": 15.0 / h,
             "L2_kV2_sqrt_s": 1000.0 / h, "energy_diff_pct": -40.0 / h,
             "solve_ms_median": h / 10, "solve_ms_p95": h / 5} for h in (10.0, 30.0, 60.0)]


def _every_figure():
    gt = _ground_truth()
    t = 0.5 * np.arange(1, 201)
    traces = {(w, s, jd): {"time_s": t, "J2": jd * t / 100.0, "weight_index": 6 + (t > 50),
                           "J1_MJ": -0.01 * t}
              for w in ("a", "b") for s in ("heuristic", "budget") for jd in (0.3, 0.5)}
    states = {"a": {"time_s": t, "Hs_m": 0.2 + 0.001 * t, "Tp_s": 10 + 0 * t}, "b": None}
    front = [{"wave": w, "w2": w2, "J2": 0.6 - w2, "energy_MJ": 10.0 - w2, "J1_MJ": w2 - 10}
             for w in ("a", "b") for w2 in (0.1, 0.3, 0.5)]
    adaptive = [{"wave": w, "supervisor": s, "J_d": 0.3, "J2_tbd": 0.29, "energy_MJ": 9.8}
                for w in ("a", "b") for s in ("heuristic", "budget")]
    forecast_rows = [{"wave": w, "forecast": f, "horizon_s": h, "energy_diff_pct": -h / 10,
                      "objective": -1.0 + h / 100, "skill_0-5s": 0.9, "skill_5-15s": 0.5}
                     for w in ("a", "b") for f in ("perfect", "noisy", "ar")
                     for h in (10.0, 30.0)]
    damage = {(w, f): {"time_s": t, "J2": 0.001 * t, "weight_index": 6 + (t > 50)}
              for w in ("a", "b") for f in ("perfect", "ar")}
    estimation_rows = [
        {"sensors": s, "model": m, "forecast": f, "mismatch": mm, "excitation_nrmse": 0.05,
         "energy_rel_full": 0.99, "damage_rel_full": 1.01}
        for s in ("full", "angle", "angle+rate") for m in ("ho", "rw")
        for f in ("perfect", "ar") for mm in ("none", "C0 +10 %")]
    angles = {h: gt.xi[:, 0] for h in (12.0, 60.0)}
    return {
        "ground truth": ground_truth_figure(gt, sea="wave record r.csv, seed_1_Nm"),
        "horizon study": horizon_study_figure(_horizon_rows(), title="horizons"),
        "horizon comparison": horizon_comparison_figure(
            gt, {h: gt.u for h in angles}, angles, title="horizons"),
        "pareto": pareto_figure(front, title="front"),
        "weight study": weight_study_figure(traces, title="weights", sea_states=states),
        "weight front": weight_front_figure(front, adaptive, title="front"),
        "forecast study": forecast_study_figure(forecast_rows),
        "forecast skill": forecast_skill_figure(forecast_rows),
        "forecast damage": forecast_damage_figure(damage, {"a": 0.3, "b": 0.3}),
        "estimation nrmse": estimation_nrmse_figure(estimation_rows, target=0.1),
        "estimation energy": estimation_energy_figure(estimation_rows),
    }


def test_every_experiment_figure_keeps_the_style():
    plt = pyplot()
    figures = _every_figure()
    try:
        for name, fig in figures.items():
            assert style_faults(fig) == [], name
    finally:
        for fig in figures.values():
            plt.close(fig)


def test_style_faults_finds_small_labels_and_offsets():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        ax.plot(np.arange(10), 0.115 + 1e-6 * np.arange(10))
        ax.ticklabel_format(useOffset=True)
        ax.set_ylabel("damage J2 [-]", fontsize=5)
        ax.tick_params(labelsize=9)
        faults = style_faults(fig)
        assert any("label 'damage J2 [-]' 5 pt < ticks 9 pt" in f for f in faults), faults
        assert any("offset text" in f for f in faults), faults
    finally:
        plt.close(fig)


@pytest.mark.parametrize("values", [0.115 + 1e-8 * np.arange(50), 3e-7 * np.arange(50),
                                    2e6 + np.arange(50)])
def test_no_axis_offset_or_multiplier_above_a_panel(values):
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, sharex=True, layout="constrained")  # room for the digits
    try:
        axes[1].plot(np.arange(50), values)
        axes[1].set_ylabel("damage J2 [-]")
        assert style_faults(fig) == []
    finally:
        plt.close(fig)


def test_angles_are_drawn_in_degrees():
    plt = pyplot()
    gt = _ground_truth()
    fig = ground_truth_figure(gt)
    try:
        theta, = [ax for ax in fig.axes if "theta" in ax.get_ylabel()]
        assert theta.get_ylabel().endswith("[deg]")
        np.testing.assert_allclose(theta.get_lines()[0].get_ydata(), gt.xi[:, 0] * DEG_PER_RAD)
    finally:
        plt.close(fig)
    mpc = 0.9 * gt.xi[:, 0]
    fig = horizon_comparison_figure(gt, {60.0: gt.u}, {60.0: mpc})
    try:
        theta, = [ax for ax in fig.axes if "theta" in ax.get_ylabel()]
        assert theta.get_ylabel().endswith("[deg]")
        ocp, loop = theta.get_lines()
        np.testing.assert_allclose(ocp.get_ydata(), gt.xi[:, 0] * DEG_PER_RAD)
        np.testing.assert_allclose(loop.get_ydata(), mpc * DEG_PER_RAD)
    finally:
        plt.close(fig)


@pytest.mark.parametrize("seconds, text", [
    (0.0, "< 0.01 ms"), (4e-6, "< 0.01 ms"), (3.4e-5, "0.034 ms"), (0.00412, "4.1 ms"),
    (0.0123, "12 ms"), (0.456, "456 ms"), (3.21, "3.2 s"), (75.4, "75 s")])
def test_durations_show_their_digits(seconds, text):
    assert format_duration(seconds) == text


@pytest.mark.parametrize("solve_time_s, shown", [(0.004, "solve 4 ms"), (0.04, "solve 40 ms"),
                                                 (12.3, "solve 12 s")])
def test_the_ocp_title_never_says_solve_0_0_s(solve_time_s, shown):
    plt = pyplot()
    fig = ground_truth_figure(_ground_truth(solve_time_s))
    try:
        title = fig._suptitle.get_text()
        assert shown in title and "0.0 s" not in title, title
    finally:
        plt.close(fig)


def test_a_title_breaks_at_its_separators():
    plt = pyplot()
    fig = plt.figure(figsize=(4, 3))
    try:
        text = ("MPC against the ground-truth OCP\nwave record wave_records_excerpt.csv, "
                "seed_4_Nm, [0, 120] s, w2 = 0.4, nominal plant")
        wrapped = wrap_title(text, fig, 10.0)
        lines = wrapped.splitlines()
        assert lines[0] == "MPC against the ground-truth OCP" and len(lines) > 2
        # every break is after a separator: no line starts inside "w2 = 0.4" or "[0, 120] s"
        assert all(line.endswith(",") for line in lines[1:-1]), lines
        assert " ".join(lines[1:]) == text.splitlines()[1]
    finally:
        plt.close(fig)


def test_the_horizon_comparison_of_one_horizon_fits_its_title_on_a_line():
    plt = pyplot()
    gt = _ground_truth()
    title = ("MPC against the ground-truth OCP\nwave record wave_records_excerpt.csv, "
             "seed_4_Nm, [0, 120] s, w2 = 0.4, nominal plant")
    fig = horizon_comparison_figure(gt, {60.0: gt.u}, {60.0: gt.xi[:, 0]}, title=title)
    try:
        assert fig._suptitle.get_text() == title
    finally:
        plt.close(fig)


def test_style_faults_finds_labels_cut_off_or_over_their_ticks():
    """The guard of the report's fixed margins (panel_layout): a label pushed off the figure
    by long tick labels, and a label drawn over them, are faults."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4, 3))
    try:
        ax.plot(np.arange(50), 0.115 + 1e-8 * np.arange(50))  # tick labels of 10 digits
        ax.set_ylabel("damage J2 [-]")
        assert any("runs off the figure" in f for f in style_faults(fig))
        fig.subplots_adjust(left=0.45)
        ax.yaxis.set_label_coords(-0.05, 0.5)  # onto the tick labels
        assert any("overlaps its tick labels" in f for f in style_faults(fig))
    finally:
        plt.close(fig)
