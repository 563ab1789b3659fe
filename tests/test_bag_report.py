"""Report on a synthetic run written with the bag writer: arrays, summary JSON, plots."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import pytest

from degwec_bag import BagWriter
from degwec_bag.errors import BagFormatError
from degwec_cli import report as cli_report
from degwec_experiments import report as report_module
from degwec_experiments import report_figures
from degwec_experiments.figure_style import DEG_PER_RAD, style_faults
from degwec_experiments.report import (
    default_report_dir,
    describe_run,
    load_bag,
    summarize,
    write_report,
)
from degwec_experiments.report_figures import (
    overview_figure,
    plot_run,
    run_title,
    solve_time_figure,
)
from degwec_ros import topics as itf

pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

NS = itf.DEFAULT_NAMESPACE
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def header(t):
    sec = int(t)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)))
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id="")


def joint_state(t, names, position):
    return T["sensor_msgs/msg/JointState"](
        header=header(t), name=list(names), position=np.asarray(position, dtype=float),
        velocity=np.zeros(0), effort=np.zeros(0))


def plan(t, u, u_next, step=0.5):
    duration = T["builtin_interfaces/msg/Duration"]

    def point(value, dt):
        sec = int(dt)
        return T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array([value]), velocities=np.zeros(0), accelerations=np.zeros(0),
            effort=np.zeros(0),
            time_from_start=duration(sec=sec, nanosec=int(round((dt - sec) * 1e9))))

    return T["trajectory_msgs/msg/JointTrajectory"](
        header=header(t), joint_names=[itf.INPUT_JOINT],
        points=[point(u, 0.0), point(u_next, step), point(0.0, 60.0)])


def diagnostic(t, name, values):
    kv = T["diagnostic_msgs/msg/KeyValue"]
    st = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name=name, message="", hardware_id="",
        values=[kv(key=k, value=v) for k, v in values.items()])
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=header(t), status=[st])


def status(t, solve_ms, iterations, text, w2=0.4):
    return diagnostic(t, "mpc", {"solve_ms": f"{solve_ms:.3f}", "iterations": str(iterations),
                                 "status": text, "w1": f"{1 - w2:g}", "w2": f"{w2:g}"})


def excitation(t, d):
    vec = T["geometry_msgs/msg/Vector3"]
    wrench = T["geometry_msgs/msg/Wrench"](force=vec(x=0.0, y=0.0, z=0.0),
                                           torque=vec(x=0.0, y=d, z=0.0))
    return T["geometry_msgs/msg/WrenchStamped"](header=header(t), wrench=wrench)


STEPS = 120
SAFE_STEP = 40  # the plant applied u = 0 there instead of what the plan asked for


def u_of(k):
    if k == SAFE_STEP:
        return 0.0
    return 600.0 if k % 4 == 0 else 100.0


def write_run(bag, adaptive=True, sea="bretschneider seed 3", forecast=None, sea_state=None,
              supervisor=None):
    """60 s of a fake run at 0.5 s steps.  Adaptive: the weight index changes once at 30 s,
    J_d = 0.05, t_bd = 50 s; else fixed weights w2 = 0.4 (index 0).  At SAFE_STEP the
    applied input differs from the planned one.  ``sea_state(t) -> (Hs, Tp)``: the wave
    status carries them.  ``supervisor``: the rule the weight_ctrl status names."""
    with BagWriter(bag) as writer:
        def put(name, type_name, msg, t):
            data = bytes(STORE.serialize_cdr(msg, type_name))
            writer.write(itf.topic(NS, name), type_name, data, int(t * 1e9))

        for k in range(STEPS):
            t = 0.5 * k
            theta = 0.1 * np.sin(0.5 * t)
            u = u_of(k)
            if k in (0, 60) and (adaptive or k == 0):
                put(itf.TOPIC_WEIGHT_INDEX, "std_msgs/msg/Int32",
                    T["std_msgs/msg/Int32"](data=(6 if k == 0 else 5) if adaptive else 0), t)
            if k % 20 == 0:
                put(itf.TOPIC_WAVE_STATUS, "diagnostic_msgs/msg/DiagnosticArray",
                    diagnostic(t, "wave", {"forecasts_published": str(k), "sea": sea,
                                           **({"forecast": forecast} if forecast else {}),
                                           **({"Hs_m": f"{sea_state(t)[0]:g}",
                                               "Tp_s": f"{sea_state(t)[1]:g}"}
                                              if sea_state else {})}),
                    t)
                index = (6 if k < 60 else 5) if adaptive else 0
                put(itf.TOPIC_WEIGHT_STATUS, "diagnostic_msgs/msg/DiagnosticArray",
                    diagnostic(t, "weight_ctrl: weight index", {
                        "index": str(index), "adaptive": "true" if adaptive else "false",
                        "damage_target": "0.05", "target_time_s": "50",
                        **({"supervisor": supervisor} if supervisor else {})}), t)
            put(itf.TOPIC_EXCITATION, "geometry_msgs/msg/WrenchStamped",
                excitation(t, 1e6 * np.cos(0.5 * t)), t)
            put(itf.TOPIC_STATE, "sensor_msgs/msg/JointState",
                joint_state(t, itf.STATE_JOINT_NAMES,
                            [theta, 0.0, 0.0, 0.0, 0.0, u]), t)
            put(itf.TOPIC_PLAN, "trajectory_msgs/msg/JointTrajectory",
                plan(t, u, 600.0 if (k + 1) % 4 == 0 else 100.0), t)
            put(itf.TOPIC_COSTS, "sensor_msgs/msg/JointState",
                joint_state(t, itf.COST_JOINT_NAMES,
                            [-0.01 * k, -0.01 * k + 0.001, 1e-3 * k, u, u * (k + 1), 0.35]),
                t)
            w2 = (0.4 if k < 60 else 0.35) if adaptive else 0.4
            put(itf.TOPIC_MPC_STATUS, "diagnostic_msgs/msg/DiagnosticArray",
                status(t, 20.0 + k % 5, 10 + k % 3, "Solve_Succeeded", w2), t)
    return bag


@pytest.fixture
def synthetic_bag(tmp_path):
    return write_run(tmp_path / "synthetic"), STEPS


def test_load_bag_gives_arrays_per_topic(synthetic_bag):
    bag, steps = synthetic_bag
    data = load_bag(bag)
    costs = data[itf.topic(NS, itf.TOPIC_COSTS)]
    assert costs.names == list(itf.COST_JOINT_NAMES)
    assert costs.fields["position"].shape == (steps, 6)
    np.testing.assert_allclose(costs.t, 0.5 * np.arange(steps))
    assert costs.fields["position"][-1, 2] == pytest.approx(1e-3 * (steps - 1))
    status = data[itf.topic(NS, itf.TOPIC_MPC_STATUS)]
    assert status.fields["solve_ms"][:5].tolist() == [20.0, 21.0, 22.0, 23.0, 24.0]
    assert status.text["status"][0] == "Solve_Succeeded"
    excitation = data[itf.topic(NS, itf.TOPIC_EXCITATION)]
    assert excitation.fields["torque"][0, 1] == pytest.approx(1e6)
    plan = data[itf.topic(NS, itf.TOPIC_PLAN)]
    assert plan.fields["first_positions"][:4, 0].tolist() == [600.0, 100.0, 100.0, 100.0]


def test_summary_and_plots(synthetic_bag, tmp_path):
    bag, steps = synthetic_bag
    out = tmp_path / "report"
    summary = write_report(bag, out)
    assert (out / "overview.png").stat().st_size > 10_000
    assert (out / "mpc_solve_time.png").is_file()
    stored = json.loads((out / "summary.json").read_text())
    assert stored["final_costs"]["J2"] == pytest.approx(1e-3 * (steps - 1))
    assert stored["input"]["fraction_above_damage_threshold"] == pytest.approx(
        (steps // 4 - 1) / steps)
    assert stored["mpc"]["solve_ms"]["max"] == pytest.approx(24.0)
    assert stored["mpc"]["status_counts"] == {"Solve_Succeeded": steps}
    assert stored["weight_index"] == {"initial": 6.0, "final": 5.0, "changes": 1}
    assert summary["message_count"] == 5 * steps + 2 + 2 * steps // 20
    assert stored["run"]["weights"] == "adaptive" and stored["run"]["damage_target"] == 0.05


def test_report_tolerates_missing_topics(tmp_path):
    bag = tmp_path / "sparse"
    with BagWriter(bag) as writer:
        msg = T["std_msgs/msg/Int32"](data=3)
        writer.write(itf.topic(NS, itf.TOPIC_WEIGHT_INDEX), "std_msgs/msg/Int32",
                     bytes(STORE.serialize_cdr(msg, "std_msgs/msg/Int32")), 0)
    summary = summarize(load_bag(bag))
    assert "final_costs" not in summary and summary["weight_index"]["final"] == 3.0
    result = write_report(bag, tmp_path / "out")
    # a constant weight index is no panel: nothing to plot, the summary is still written
    assert result["files"] == [str(tmp_path / "out" / "summary.json")]
    assert (tmp_path / "out" / "summary.json").is_file()
    with BagWriter(tmp_path / "costs_only") as writer:
        for k in range(3):
            msg = joint_state(0.5 * k, itf.COST_JOINT_NAMES, [-0.1 * k, 0.0, 0.01 * k])
            writer.write(itf.topic(NS, itf.TOPIC_COSTS),
                         "sensor_msgs/msg/JointState",
                         bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/JointState")),
                         int(0.5e9 * k))
    result = write_report(tmp_path / "costs_only", tmp_path / "out2")
    assert [Path(f).name for f in result["files"]] == ["overview.png", "summary.json"]
    assert result["run"] == {"step_s": 0.5, "t_start_s": 0.0, "duration_s": 1.0,
                             "sources": ["bag"]}


# -- what the figures show -------------------------------------------------------------
def _axis(fig, ylabel_start):
    found = [ax for ax in fig.axes if ax.get_ylabel().startswith(ylabel_start)]
    return found[0] if found else None


def _by_gid(ax, gid):
    return [line for line in ax.get_lines() if line.get_gid() == gid]


def test_adaptive_run_figure(synthetic_bag):
    plt = pytest.importorskip("matplotlib.pyplot")
    bag, steps = synthetic_bag
    data = load_bag(bag)
    info = describe_run(data, bag=bag)
    assert info["sea"] == "bretschneider seed 3" and info["weights"] == "adaptive"
    assert info["damage_target"] == 0.05 and info["target_time_s"] == 50.0
    assert info["initial_index"] == 6 and info["duration_s"] == pytest.approx(59.5)
    assert info["step_s"] == 0.5 and info["horizon_s"] == 60.0 and info["sources"] == ["bag"]
    fig = overview_figure(data, info=info)
    try:
        title = fig._suptitle.get_text()
        for part in ("Bretschneider sea, seed 3", "adaptive weights", "J_d = 0.05",
                     "t_bd = 50 s", "59.5 s", "horizon 60 s", "initial index 6"):
            assert part in title, (part, title)
        j2 = _axis(fig, "damage J2")
        target, = _by_gid(j2, "damage_target")
        assert set(target.get_ydata()) == {0.05}
        t_bd, = _by_gid(j2, "target_time")
        assert set(t_bd.get_xdata()) == {50.0}
        assert _axis(fig, "weight index") is not None
        u_axis = _axis(fig, "input u")
        applied, = _by_gid(u_axis, "u_applied")
        planned, = _by_gid(u_axis, "u_planned")
        # both drawn, the plan on top; they differ where the plant applied the safe input
        assert planned.get_zorder() > applied.get_zorder()
        assert planned.get_linewidth() < applied.get_linewidth()
        labels = [text.get_text() for text in u_axis.get_legend().get_texts()]
        assert any(lbl.startswith("applied") for lbl in labels)
        assert any(lbl.startswith("planned") for lbl in labels)
        t_safe = 0.5 * SAFE_STEP
        at = np.flatnonzero(np.isclose(applied.get_xdata(), t_safe))
        pt = np.flatnonzero(np.isclose(planned.get_xdata(), t_safe))
        assert applied.get_ydata()[at].tolist() == [0.0]
        assert planned.get_ydata()[pt].tolist() == [600.0]
        # the planned series is each plan's next sample at its instant (within the run)
        np.testing.assert_allclose(planned.get_xdata(), 0.5 * np.arange(1, steps))
    finally:
        plt.close(fig)


def test_the_report_figures_keep_the_style_and_draw_theta_in_degrees(synthetic_bag):
    plt = pytest.importorskip("matplotlib.pyplot")
    bag, steps = synthetic_bag
    data = load_bag(bag)
    for fig in (overview_figure(data), solve_time_figure(data, title=run_title(
            describe_run(data, bag=bag)))):
        try:
            assert style_faults(fig) == []
        finally:
            plt.close(fig)
    fig = overview_figure(data)
    try:
        theta = _axis(fig, "flap angle")
        assert theta.get_ylabel().endswith("[deg]")
        t = 0.5 * np.arange(steps)
        np.testing.assert_allclose(theta.get_lines()[0].get_ydata(),
                                   0.1 * np.sin(0.5 * t) * DEG_PER_RAD)
    finally:
        plt.close(fig)


def test_the_solve_time_histogram_marks_the_median_and_p95(synthetic_bag):
    plt = pytest.importorskip("matplotlib.pyplot")
    bag, steps = synthetic_bag
    data = load_bag(bag)
    solve_ms = 20.0 + np.arange(steps) % 5  # what write_run recorded
    median, p95 = np.median(solve_ms), np.percentile(solve_ms, 95)
    stored = summarize(data)["mpc"]["solve_ms"]  # the same figures as the summary's
    assert (stored["median"], stored["p95"]) == pytest.approx((median, p95))
    fig = solve_time_figure(data, title="a run")
    try:
        ax = fig.axes[0]
        mark, = _by_gid(ax, "solve_median")
        np.testing.assert_allclose(mark.get_xdata(), median)
        mark, = _by_gid(ax, "solve_p95")
        np.testing.assert_allclose(mark.get_xdata(), p95)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert f"median {median:.3g} ms" in labels and f"p95 {p95:.3g} ms" in labels
        assert ax.get_title() == "a run"
    finally:
        plt.close(fig)


def test_fixed_weight_figure_has_no_index_panel_and_no_target(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    bag = write_run(tmp_path / "fixed", adaptive=False,
                    sea="/data/a_wave_record_file_with_a_rather_long_name_of_many_words"
                        "_so_that_the_title_must_wrap.csv:seed_2_Nm")
    info = describe_run(load_bag(bag))
    assert info["weights"] == "fixed" and info["w2"] == 0.4
    fig = overview_figure(load_bag(bag), info=info)
    try:
        title = fig._suptitle.get_text()
        assert title.splitlines()[1] == "fixed weights, w2 = 0.4; 59.5 s"  # wrapped at "; "
        assert "_must_wrap.csv, seed_2_Nm" in title
        assert "fixed weights, w2 = 0.4" in title and "J_d" not in title
        fig.canvas.draw()
        box = fig._suptitle.get_window_extent(fig.canvas.get_renderer())
        assert box.x0 >= 0 and box.x1 <= fig.bbox.x1  # the title fits
        assert _axis(fig, "weight index") is None
        assert not _by_gid(_axis(fig, "damage J2"), "damage_target")
        assert len(fig.axes) == 6  # theta, u, d, J1, J2, solve time
    finally:
        plt.close(fig)


def test_scenario_from_the_run_summary_next_to_the_bag(tmp_path):
    """What the bag does not say (plant, evaluation interval; the sea of a wave node that
    does not name it) comes from the summary.json of ``degwec run --out DIR``."""
    run = tmp_path / "run"
    run.mkdir()
    bag = write_run(run / "bag", sea="")
    scenario = {"wave": {"record": "", "column": "", "seed": 7, "scale": 1.0,
                         "forecast_error": 0.1, "forecast_seed": 0},
                "duration_s": 60.0, "horizon_s": 60.0, "step_s": 0.5, "plant": "nominal",
                "index": 6, "adaptive": True, "damage_target": 0.2, "target_time_s": 3000.0,
                "eval_every_s": 25.0, "w2": 0.4}
    (run / "summary.json").write_text(json.dumps({"bag": str(bag), "scenario": scenario}))
    info = describe_run(load_bag(bag), bag=bag)
    assert info["sources"] == ["bag", "summary.json"]
    assert info["sea"] == "bretschneider seed 7" and info["plant"] == "nominal"
    assert info["eval_every_s"] == 25.0 and info["forecast_error"] == 0.1
    assert info["damage_target"] == 0.05  # the bag's own value wins
    write_report(bag)
    stored = json.loads((run / "bag_report" / "summary.json").read_text())
    assert stored["run"]["plant"] == "nominal"
    # a summary of another bag is not taken
    (run / "summary.json").write_text(json.dumps({"bag": "elsewhere/other",
                                                  "scenario": scenario}))
    assert "plant" not in describe_run(load_bag(bag), bag=bag)


def test_default_output_directory_is_next_to_the_bag(synthetic_bag, tmp_path, monkeypatch,
                                                     capsys):
    bag, _ = synthetic_bag
    assert default_report_dir(bag) == tmp_path / "synthetic_report"
    assert default_report_dir(str(bag) + "/") == tmp_path / "synthetic_report"
    monkeypatch.chdir(bag)
    assert default_report_dir(".") == tmp_path / "synthetic_report"
    monkeypatch.chdir(tmp_path)
    args = argparse.Namespace(bag="synthetic", out=None, namespace=NS, no_plots=False)
    assert cli_report.main(args) == 0
    assert "wrote synthetic_report/overview.png" in capsys.readouterr().out
    assert (tmp_path / "synthetic_report" / "overview.png").is_file()
    assert (tmp_path / "synthetic_report" / "summary.json").is_file()
    # the bag directory holds only rosbag2's files
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "synthetic_0.mcap"]


def test_the_title_names_a_causal_forecast_read_from_the_wave_status(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    data = load_bag(write_run(tmp_path / "ar", adaptive=False, forecast="ar"))
    info = describe_run(data)
    assert info["forecast"] == "ar"
    fig = overview_figure(data, info=info)
    try:
        assert "Bretschneider sea, seed 3, causal AR forecast" in fig._suptitle.get_text()
    finally:
        plt.close(fig)
    perfect = describe_run(load_bag(write_run(tmp_path / "perfect", adaptive=False,
                                              forecast="perfect")))
    assert "AR" not in run_title(perfect)


def test_the_sea_state_panel_follows_the_wave_status_or_the_schedule(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    rising = write_run(tmp_path / "rising", sea="bretschneider seed 3, schedule up.csv",
                       sea_state=lambda t: (0.3 + 0.004 * t, 10.0 + 0.05 * t))
    info = describe_run(load_bag(rising))
    fig = overview_figure(load_bag(rising), info=info)
    try:
        assert "Bretschneider sea, seed 3, schedule up.csv" in fig._suptitle.get_text()
        hs_line, = _by_gid(_axis(fig, "sea state"), "sea_hs")
        np.testing.assert_allclose(hs_line.get_xdata(), [0, 10, 20, 30, 40, 50])
        np.testing.assert_allclose(hs_line.get_ydata(), 0.3 + 0.004 * hs_line.get_xdata())
        tp_line, = [line for ax in fig.axes for line in ax.get_lines()
                    if line.get_gid() == "sea_tp"]
        np.testing.assert_allclose(tp_line.get_ydata(), 10.0 + 0.05 * tp_line.get_xdata())
    finally:
        plt.close(fig)
    # a stationary sea (constant state in the status): no panel
    steady = write_run(tmp_path / "steady", sea_state=lambda t: (0.3485, 11.66))
    fig = overview_figure(load_bag(steady))
    try:
        assert not [ax for ax in fig.axes if ax.get_ylabel().startswith("sea state")]
    finally:
        plt.close(fig)
    # a bag without the state: from the schedule the run's summary names
    run = tmp_path / "run"
    run.mkdir()
    bag = write_run(run / "bag", sea="")
    schedule = tmp_path / "sea.csv"
    schedule.write_text("t_s,Hs_m,Tp_s\n10,0.3,10\n40,0.5,13\n")
    (run / "summary.json").write_text(json.dumps({"bag": str(bag), "scenario": {
        "wave": {"record": "", "column": "", "seed": 7, "sea_schedule": str(schedule)}}}))
    info = describe_run(load_bag(bag), bag=bag)
    assert info["sea"] == "bretschneider seed 7, schedule sea.csv"
    fig = overview_figure(load_bag(bag), info=info)
    try:
        hs_line, = _by_gid(_axis(fig, "sea state"), "sea_hs")
        t, hs = hs_line.get_xdata(), hs_line.get_ydata()
        np.testing.assert_allclose(hs, np.interp(t, [10, 40], [0.3, 0.5]))
        assert t[0] == 0.0 and t[-1] == pytest.approx(59.5)
    finally:
        plt.close(fig)


def test_the_title_names_the_budget_rule_read_from_the_weight_ctrl_status(tmp_path):
    budget = describe_run(load_bag(write_run(tmp_path / "budget", supervisor="budget")))
    assert budget["supervisor"] == "budget"
    assert "J_d = 0.05 at t_bd = 50 s, budget rule" in run_title(budget)
    heuristic = describe_run(load_bag(write_run(tmp_path / "heuristic",
                                                supervisor="heuristic")))
    assert "rule" not in run_title(heuristic)   # the paper's rule: the title as before


def test_figures_drawn_in_parallel_are_those_drawn_in_turn(synthetic_bag, tmp_path,
                                                           monkeypatch):
    """The report draws the figures after the overview in a forked process: the same files,
    byte for byte, as one process drawing them in turn; a drawing process that fails is
    replaced by drawing here."""
    bag, _ = synthetic_bag
    data = load_bag(bag)
    monkeypatch.setattr(report_figures, "_cores", lambda: 2)
    together = plot_run(data, tmp_path / "parallel")
    alone = plot_run(data, tmp_path / "in_turn", parallel=False)
    assert [p.name for p in together] == [p.name for p in alone] == \
        ["overview.png", "mpc_solve_time.png"]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(together, alone, strict=True))

    def broken(figures, out):  # a drawing process that dies before it answers
        import multiprocessing
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=lambda: os._exit(3))
        process.start()
        send.close()
        return process, receive

    monkeypatch.setattr(report_figures, "_start_drawing", broken)
    again = plot_run(data, tmp_path / "fallback")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in alone]


def test_the_figures_drawn_by_the_process_started_before_the_bag_is_read(synthetic_bag,
                                                                          tmp_path,
                                                                          monkeypatch):
    """``write_report`` starts the process that draws the figures before it reads the bag:
    the same files, byte for byte, as drawing them in turn; if that process fails, they are
    drawn here; a report that fails before its figures leaves no such process behind."""
    bag, _ = synthetic_bag
    monkeypatch.setattr(report_figures, "_cores", lambda: 2)
    data = load_bag(bag)
    info = describe_run(data, itf.DEFAULT_NAMESPACE, bag)
    alone = plot_run(data, tmp_path / "in_turn", title=run_title(info, bag), info=info,
                     parallel=False)
    parent = os.getpid()
    drawn_here = []
    real_draw = report_figures._draw_figures

    def draw_figures(*args, **kwargs):
        drawn_here.extend([True] if os.getpid() == parent else [])
        return real_draw(*args, **kwargs)

    drawings = []

    def started():
        drawings.append(report_figures.start_figure_drawing())
        return drawings[-1]

    monkeypatch.setattr(report_figures, "_draw_figures", draw_figures)
    monkeypatch.setattr(report_module, "start_figure_drawing", started)
    summary = write_report(bag, tmp_path / "early")
    written = [Path(f) for f in summary["files"][:-1]]
    assert [p.name for p in written] == ["overview.png", "mpc_solve_time.png"]
    assert [p.read_bytes() for p in written] == [p.read_bytes() for p in alone]
    assert drawings[-1].exitcode == 0 and not drawn_here  # all drawn there

    real_overview = report_figures.overview_figure

    def failing_there(*args, **kwargs):  # the drawing process dies once it has the data
        if os.getpid() != parent:
            os._exit(3)
        return real_overview(*args, **kwargs)

    monkeypatch.setattr(report_figures, "overview_figure", failing_there)
    again = write_report(bag, tmp_path / "fallback")
    assert drawings[-1].exitcode == 3 and drawn_here == [True]
    assert [Path(f).read_bytes() for f in again["files"][:-1]] == \
        [p.read_bytes() for p in alone]

    with pytest.raises(BagFormatError, match="no_such_bag"):
        write_report(tmp_path / "no_such_bag", tmp_path / "none")
    assert len(drawings) == 3 and drawings[-1].exitcode is not None  # ended, nothing drawn
    assert not (tmp_path / "none" / "overview.png").exists()


def test_an_interrupted_report_ends_its_drawing_process_quietly(synthetic_bag, tmp_path,
                                                                monkeypatch, capfd):
    """The drawing process leads a process group of its own, so that Ctrl-C in a terminal
    reaches only the report; the report, interrupted while it reads the bag, ends it (and
    the process it forks) without a traceback of its own."""
    bag, _ = synthetic_bag
    monkeypatch.setattr(report_figures, "_cores", lambda: 2)
    drawings = []

    def started():
        drawings.append(report_figures.start_figure_drawing())
        pid = drawings[-1]._process.pid
        assert os.getpgid(pid) == pid
        return drawings[-1]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_module, "start_figure_drawing", started)
    monkeypatch.setattr(report_module, "load_bag", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(bag, tmp_path / "interrupted")
    assert drawings and drawings[0].exitcode is not None  # ended and reaped
    assert "Traceback" not in capfd.readouterr().err
