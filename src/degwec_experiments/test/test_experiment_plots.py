"""The experiments' figures on made-up results: titles that name the case and fit, J1 and J2
on their own axes, legends for every line that needs one."""

from __future__ import annotations

import numpy as np
import pytest

from degwec_experiments.ground_truth import GroundTruth
from degwec_experiments.plots import (
    ground_truth_figure,
    horizon_comparison_figure,
    horizon_study_figure,
    pareto_figure,
    plot_ground_truth,
    sea_title,
    seas_title,
    weight_front_figure,
    weight_study_figure,
)
from degwec_plant.wave_spec import WaveSpec

plt = pytest.importorskip("matplotlib.pyplot")

RECORD = WaveSpec(record="some/dir/wave_records.csv", column="seed_1_Nm")


@pytest.fixture
def ground_truth():
    t = 0.5 * np.arange(641)
    xi = np.zeros((641, 7))
    xi[:, 0] = 0.3 * np.sin(0.6 * t)
    xi[:, 5] = -0.01 * t
    xi[:, 6] = 1e-4 * t
    return GroundTruth(time_s=t, u=np.where(np.sin(t) > 0.9, 600.0, 0.0), xi=xi,
                       excitation=np.cos(t), weights=(0.6, 0.4), status="Solve_Succeeded",
                       success=True, iterations=16, solve_time_s=0.55, build_time_s=12.0,
                       objective=-1.0, J1_with_storage_MJ=-3.0)


def _title(fig) -> str:
    return fig._suptitle.get_text()


def _fits(fig) -> bool:
    """The title lies inside the figure and overlaps no axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig._suptitle.get_window_extent(renderer)
    inside = box.x0 >= 0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1
    clear = all(not box.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)
    return inside and clear


def test_sea_titles():
    assert sea_title(RECORD) == "wave record wave_records.csv, seed_1_Nm"
    assert sea_title(WaveSpec(seed=4)) == "Bretschneider sea, seed 4"
    assert sea_title(WaveSpec(seed=4, scale=1.5)) == "Bretschneider sea, seed 4 x1.5"
    two = WaveSpec(record="some/dir/wave_records.csv", column="seed_2_Nm")
    assert seas_title([RECORD, two]) == "wave record wave_records.csv"
    assert seas_title([WaveSpec(seed=1), WaveSpec(seed=2)]) == "Bretschneider sea"
    assert seas_title([RECORD, WaveSpec(seed=2)]) == (
        "wave record wave_records.csv, seed_1_Nm; Bretschneider sea, seed 2")


def test_ground_truth_figure_has_j1_and_j2_on_their_own_axes(ground_truth, tmp_path):
    fig = ground_truth_figure(ground_truth, sea=sea_title(RECORD))
    try:
        labels = [ax.get_ylabel() for ax in fig.axes]
        j1 = [ax for ax, label in zip(fig.axes, labels, strict=True) if "J1" in label]
        j2 = [ax for ax, label in zip(fig.axes, labels, strict=True) if "J2" in label]
        assert len(j1) == 1 and len(j2) == 1 and j1[0] is not j2[0]
        assert "[MJ]" in j1[0].get_ylabel() and "[-]" in j2[0].get_ylabel()
        np.testing.assert_allclose(j1[0].get_lines()[0].get_ydata(), ground_truth.xi[:, 5])
        np.testing.assert_allclose(j2[0].get_lines()[0].get_ydata(), ground_truth.xi[:, 6])
        assert j2[0].get_ylim()[1] < 0.1  # not squashed next to J1's scale
        title = _title(fig)
        for part in ("ground-truth OCP", "wave_records.csv, seed_1_Nm", "[0, 320] s",
                     "w2 = 0.4", "J1 = -3.2000 MJ", "J2 = 0.032", "Solve_Succeeded"):
            assert part in title, (part, title)
        assert _fits(fig)
    finally:
        plt.close(fig)
    path = plot_ground_truth(ground_truth, tmp_path / "ocp.png", sea="x")
    assert (tmp_path / "ocp.png").stat().st_size > 10_000 and path.endswith("ocp.png")


def _rows():
    return [{"horizon_s": h, "MAE_kV2": 20.0 / h, "MAE_interior_kV2": 15.0 / h,
             "L2_kV2_sqrt_s": 1000.0 / h, "energy_diff_pct": -40.0 / h,
             "solve_ms_median": h / 10, "solve_ms_p95": h / 5} for h in (10.0, 30.0, 60.0)]


def test_horizon_figures_name_the_case_and_the_l2_norm(ground_truth):
    title = ("MPC against the ground-truth OCP\nwave record wave_records.csv, seed_1_Nm, "
             "[0, 320] s, w2 = 0.4, nominal plant")
    fig = horizon_study_figure(_rows(), title=title)
    try:
        assert _title(fig) == title and _fits(fig)
        legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert any("L2" in text for text in legend) and len(legend) == 3
        assert any("paper" in t.get_text() for t in fig.axes[1].get_legend().get_texts())
    finally:
        plt.close(fig)
    u = {12.0: ground_truth.u * 0.9, 60.0: ground_truth.u}
    theta = {h: ground_truth.xi[:, 0] for h in u}
    fig = horizon_comparison_figure(ground_truth, u, theta, title=title)
    try:
        assert _title(fig) == title and _fits(fig)
        assert [ax.get_title() for ax in fig.axes[:2]] == ["horizon 12 s", "horizon 60 s"]
    finally:
        plt.close(fig)


def test_a_long_title_is_wrapped_to_fit():
    long = "fixed-weight MPC: " + ", ".join(f"wave record r{i}.csv" for i in range(12))
    fig = pareto_figure([{"wave": "a", "w2": 0.1, "J1_MJ": -2.0, "J2": 0.3},
                         {"wave": "a", "w2": 0.9, "J1_MJ": -1.9, "J2": 0.01}], title=long)
    try:
        assert _title(fig).count("\n") >= 1 and _fits(fig)
        assert _title(fig).replace("\n", " ") == long
    finally:
        plt.close(fig)


def test_pareto_figure_marks_the_weights_and_colours_each_target_like_its_run():
    rows = [{"wave": w, "w2": w2, "J1_MJ": -3.0 + w2 + k, "J2": 0.5 * (1 - w2) ** 3}
            for k, w in enumerate(("seed_1", "seed_2")) for w2 in (0.01, 0.3, 0.6, 0.99)]
    adaptive = [{"wave": "seed_1", "J_d": 0.1, "J1_MJ": -2.6, "J2": 0.09},
                {"wave": "seed_1", "J_d": 0.2, "J1_MJ": -2.7, "J2": 0.18}]
    fig = pareto_figure(rows, adaptive, title="adaptive against fixed weights")
    try:
        ax = fig.axes[0]
        names = sorted(t.get_text() for t in ax.texts)
        assert names == ["w2 = 0.01", "w2 = 0.01", "w2 = 0.99", "w2 = 0.99"]
        for a in adaptive:
            star, = [line for line in ax.get_lines() if line.get_marker() == "*"
                     and line.get_ydata()[0] == a["J2"]]
            target, = [line for line in ax.get_lines() if line.get_linestyle() == "--"
                       and set(line.get_ydata()) == {a["J_d"]}]
            assert target.get_color() == star.get_color()
        assert ax.get_ylabel() == "damage J2 [-]" and _fits(fig)
    finally:
        plt.close(fig)


def test_weight_study_figure():
    t = 0.5 * np.arange(1, 601)
    traces = {(wave, sup, jd): {"time_s": t, "J2": jd * t / 330.0,
                                "weight_index": 6 + (t > 100) + (t > 200 + 100 * jd),
                                "J1_MJ": -0.01 * t}
              for wave in ("seed_1", "seed_2") for sup in ("heuristic", "budget")
              for jd in (0.3, 0.5)}
    title = ("adaptive weights: wave record wave_records.csv, 300 s\n"
             "t_bd = 300 s, evaluation every 25 s, initial index 6")
    fig = weight_study_figure(traces, title=title)
    try:
        assert _title(fig) == title and _fits(fig)
        top = fig.axes[0]
        assert top.get_title() == "seed_1"
        dashed = sorted(line.get_ydata()[0] for line in top.get_lines()
                        if line.get_linestyle() == "--")
        assert dashed == [0.3, 0.5]
        # one line per (supervisor, J_d): colour by J_d, style by supervisor
        runs = [line for line in top.get_lines() if line.get_label().startswith(("heur", "bud"))]
        assert len(runs) == 4
        assert {line.get_linestyle() for line in runs} == {"-", "-."}
        assert len({line.get_color() for line in runs}) == 2
        index_axis = fig.axes[2]
        assert index_axis.get_ylabel() == "weight index [-]"
        assert all(float(v).is_integer() for v in index_axis.get_yticks())
    finally:
        plt.close(fig)


def test_weight_study_figure_shows_the_sea_state_and_the_budget_line():
    t = 0.5 * np.arange(1, 601)
    traces = {(wave, "budget", 0.3): {"time_s": t, "J2": 0.3 * t / 300.0,
                                      "weight_index": 6 + (t > 100), "J1_MJ": -0.01 * t}
              for wave in ("storm, seed 3", "seed_1")}
    states = {"storm, seed 3": {"time_s": t, "Hs_m": 0.2 + 0.001 * t, "Tp_s": 10 + 0 * t},
              "seed_1": None}   # a record: no known sea state
    fig = weight_study_figure(traces, title="changing seas", sea_states=states,
                              budget_lines={0.3: (0.0, 300.0)})
    try:
        assert _fits(fig)
        sea = fig.axes[0]   # first column is "seed_1" (sorted): the record's note
        assert sea.get_title() == "seed_1" and "not known" in sea.texts[0].get_text()
        storm = [ax for ax in fig.axes if ax.get_title() == "storm, seed 3"][0]
        np.testing.assert_allclose(storm.get_lines()[0].get_ydata(), 0.2 + 0.001 * t)
        damage = [ax for ax in fig.axes if ax.get_ylabel() == "damage J2 [-]"][0]
        dotted = [line for line in damage.get_lines() if line.get_linestyle() == ":"]
        assert [list(line.get_xydata()[-1]) for line in dotted] == [[300.0, 0.3]]
    finally:
        plt.close(fig)


def test_weight_front_figure_has_a_panel_per_sea():
    front = [{"wave": w, "w2": w2, "J2": 0.6 - w2, "energy_MJ": 10.0 - w2}
             for w in ("a", "b") for w2 in (0.1, 0.3, 0.5)]
    adaptive = [{"wave": w, "supervisor": s, "J_d": 0.3, "J2_tbd": 0.29, "energy_MJ": 9.8}
                for w in ("a", "b") for s in ("heuristic", "budget")]
    fig = weight_front_figure(front, adaptive, title="front")
    try:
        assert [ax.get_title() for ax in fig.axes] == ["a", "b"] and _fits(fig)
        markers = {line.get_marker() for line in fig.axes[0].get_lines()}
        assert {"*", "P", "o"} <= markers
    finally:
        plt.close(fig)
