"""The schedule of sea states (degwec_plant.sea_schedule) and the scheduled sea
(degwec_plant.seas.ScheduledBretschneiderSea)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from degwec_plant.sea_schedule import (
    MAX_OUTSIDE_VARIANCE,
    SeaSchedule,
    SeaScheduleError,
    load_sea_schedule,
    peak_period_range,
    sea_state_of,
    spectrum_parameters,
)
from degwec_plant.seas import (
    BretschneiderConfig,
    BretschneiderSea,
    ScheduledBretschneiderSea,
    bretschneider_spectrum,
)
from degwec_plant.wave_spec import ScenarioError, WaveSpec, make_wave_source

SHIPPED = Path(__file__).resolve().parents[1] / "config" / "seas"
PAPER_HS, PAPER_TP = sea_state_of(0.0032, 0.1054)


# ---- conversion and the representable peak periods --------------------------------------

def test_the_papers_spectrum_is_hs_0_3485_m_and_tp_11_66_s():
    assert PAPER_HS == pytest.approx(0.3485, abs=5e-5)
    assert PAPER_TP == pytest.approx(11.66, abs=5e-3)
    A_B, B_B = spectrum_parameters(PAPER_HS, PAPER_TP)
    assert A_B == pytest.approx(0.0032, rel=1e-14) and B_B == pytest.approx(0.1054, rel=1e-14)
    # 4 sqrt(m0) = Hs and the peak at 2 pi / Tp, numerically on a fine grid
    w = np.linspace(0.05, 40.0, 400001)
    S = bretschneider_spectrum(w, A_B, B_B)
    m0 = float(np.sum(S) * (w[1] - w[0]))
    assert 4 * math.sqrt(m0) == pytest.approx(PAPER_HS, rel=1e-4)
    assert w[np.argmax(S)] == pytest.approx(2 * math.pi / PAPER_TP, abs=1e-4)


def test_the_peak_period_range_follows_the_stated_rule():
    tp_min, tp_max = peak_period_range()
    assert tp_min == pytest.approx(7.406, abs=1e-3) and tp_max == pytest.approx(31.45, abs=0.01)
    cfg = BretschneiderConfig()
    w_last = cfg.omegas_rad_s[-1]
    w_p = 2 * math.pi / tp_min  # at Tp_min exactly 5 % of the variance lies above w_last
    assert 1 - math.exp(-1.25 * (w_p / w_last) ** 4) == pytest.approx(MAX_OUTSIDE_VARIANCE,
                                                                       rel=1e-9)
    assert 2 * math.pi / tp_max == pytest.approx(cfg.omega_0_rad_s
                                                 + 4 * cfg.delta_omega_rad_s, rel=1e-12)
    # a finer grid of more harmonics represents shorter periods
    wide = BretschneiderConfig(n_frequencies=80)
    assert peak_period_range(wide)[0] < tp_min


# ---- the schedule ----------------------------------------------------------------------------

def test_state_is_linear_between_points_and_held_outside():
    s = SeaSchedule(((100.0, 0.3, 10.0), (200.0, 0.5, 12.0), (400.0, 0.5, 12.0)))
    hs, tp = s.state([0.0, 100.0, 150.0, 200.0, 300.0, 1e6])
    np.testing.assert_allclose(hs, [0.3, 0.3, 0.4, 0.5, 0.5, 0.5], rtol=1e-15)
    np.testing.assert_allclose(tp, [10.0, 10.0, 11.0, 12.0, 12.0, 12.0], rtol=1e-15)
    grid = np.arange(12.0).reshape(3, 4) * 40.0
    assert s.state(grid)[0].shape == (3, 4) and np.ndim(s.state(150.0)[0]) == 0
    assert not s.is_constant() and SeaSchedule(((0, 0.3, 10.0),)).is_constant()


@pytest.mark.parametrize("points, expected", [
    ((), "no points"),
    (((0, 0.3, 10.0), (0, 0.4, 10.0)), r"point 2: t_s = 0.0: expected a time after"),
    (((0, 0.3, 10.0), (-5, 0.4, 10.0)), r"point 2: t_s = -5.0"),
    (((0, 0.0, 10.0),), r"point 1: Hs_m = 0.0: expected a height > 0"),
    (((0, -0.2, 10.0),), r"Hs_m = -0.2"),
    (((0, 0.3, 5.0),), r"point 1: Tp_s = 5.0: expected a peak period in \[7.406, 31.45\] s"),
    (((0, 0.3, 40.0),), r"Tp_s = 40.0"),
    (((0, float("nan"), 10.0),), r"Hs_m = nan: expected a finite number"),
    (((0, 0.3),), r"point 1: \(0, 0.3\): expected \(t_s, Hs_m, Tp_s\)"),
    (((0, "0.3", 10.0),), r"Hs_m = '0.3': expected a finite number"),
])
def test_bad_points_are_refused_naming_the_point(points, expected):
    with pytest.raises(SeaScheduleError, match=expected):
        SeaSchedule(points, source="x.yaml")


# ---- files -----------------------------------------------------------------------------------

def test_yaml_and_csv_files_load_alike(tmp_path):
    (tmp_path / "a.yaml").write_text("description: a test\npoints:\n"
                                     "  - {t_s: 0, Hs_m: 0.3, Tp_s: 10}\n"
                                     "  - {t_s: 60.5, Hs_m: 0.45, Tp_s: 12.5}\n")
    (tmp_path / "a.csv").write_text("# comment\nt_s,Hs_m,Tp_s\n0,0.3,10\n\n60.5,0.45,12.5\n")
    a, b = load_sea_schedule(tmp_path / "a.yaml"), load_sea_schedule(tmp_path / "a.csv")
    assert a.points == b.points == ((0.0, 0.3, 10.0), (60.5, 0.45, 12.5))
    assert a.description == "a test" and b.description == ""


@pytest.mark.parametrize("name, text, expected", [
    ("s.yaml", "points: []\n", r"s.yaml: points = \[\]: expected a non-empty list"),
    ("s.yaml", "- 1\n- 2\n", r"s.yaml: list: expected a mapping with points:"),
    ("s.yaml", "points:\n  - {t_s: 0, Hs_m: 0.3, Tp_s: 10}\nseed: 3\n",
     r"unknown key\(s\) \['seed'\]: expected \['description', 'points'\]"),
    ("s.yaml", "points:\n  - {t_s: 0, Hs_m: 0.3}\n",
     r"s.yaml, point 1: \['Hs_m', 't_s'\]: expected the keys \['t_s', 'Hs_m', 'Tp_s'\]"),
    ("s.yaml", "points:\n  - {t_s: 0, Hs_m: 0.3, Tp_s: 10, Hs: 1}\n", r"point 1: "),
    ("s.yaml", "points: [\n", r"s.yaml, line \d+: not valid YAML"),
    ("s.yaml", "points:\n  - {t_s: 0, Hs_m: 0.3, Tp_s: 10}\n  - {t_s: 0, Hs_m: 0.3, "
     "Tp_s: 10}\n", r"s.yaml, point 2: t_s = 0.0"),
    ("s.csv", "t_s,Hs,Tp_s\n0,0.3,10\n", r"s.csv, line 1: header 't_s,Hs,Tp_s': expected "
     r"t_s,Hs_m,Tp_s"),
    ("s.csv", "t_s,Hs_m,Tp_s\n0,0.3\n", r"s.csv, line 2: '0,0.3': expected 3 values"),
    ("s.csv", "t_s,Hs_m,Tp_s\n0,0.3,10\n5,high,10\n",
     r"s.csv, line 3: Hs_m = 'high': expected a number"),
    ("s.csv", "t_s,Hs_m,Tp_s\n0,0.3,10\n5,0.3,3\n", r"s.csv, point 2: Tp_s = 3.0"),
    ("s.csv", "", r"s.csv: empty: expected the header"),
    ("s.txt", "t_s,Hs_m,Tp_s\n0,0.3,10\n", r"s.txt: suffix '.txt': expected .yaml, .yml"),
])
def test_bad_files_are_refused_in_one_line_naming_the_file(tmp_path, name, text, expected):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(SeaScheduleError, match=expected) as info:
        load_sea_schedule(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_missing_or_binary_file_is_refused(tmp_path):
    with pytest.raises(SeaScheduleError, match=r"missing.yaml: no such file"):
        load_sea_schedule(tmp_path / "missing.yaml")
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(SeaScheduleError, match=r"b.csv: not UTF-8 text"):
        load_sea_schedule(tmp_path / "b.csv")
    with pytest.raises(SeaScheduleError, match=r"not a file"):
        load_sea_schedule(tmp_path)


def test_the_shipped_schedules_load_and_stay_in_the_papers_range():
    files = sorted(SHIPPED.glob("*.yaml")) + sorted(SHIPPED.glob("*.csv"))
    assert len(files) >= 4
    for path in files:
        s = load_sea_schedule(path)
        hs, tp = np.array(s.points)[:, 1], np.array(s.points)[:, 2]
        assert 0.2 <= hs.min() and hs.max() <= 0.6, path.name
        assert 8.0 <= tp.min() and tp.max() <= 14.0, path.name
    assert any(load_sea_schedule(p).t_last_s >= 4 * 3600 for p in files)


# ---- the scheduled sea ------------------------------------------------------------------------

@pytest.mark.parametrize("seed, scale", [(1, 1.0), (7, 0.5)])
def test_a_constant_schedule_at_the_papers_state_is_the_stationary_sea(seed, scale):
    cfg = BretschneiderConfig(scale=scale)
    stationary = BretschneiderSea(cfg, seed=seed)
    scheduled = ScheduledBretschneiderSea(
        SeaSchedule(((0.0, PAPER_HS, PAPER_TP), (500.0, PAPER_HS, PAPER_TP))), cfg, seed=seed)
    t = np.linspace(-100.0, 4000.0, 8001)
    d0, d1 = stationary.excitation(t), scheduled.excitation(t)
    assert np.max(np.abs(d1 - d0)) <= 1e-12 * np.max(np.abs(d0))
    assert scheduled.rms_Nm == pytest.approx(stationary.rms_Nm, rel=1e-12)
    np.testing.assert_allclose(scheduled.amplitudes, stationary.amplitudes, rtol=1e-12)


def test_a_held_segment_is_the_stationary_sea_of_its_state():
    schedule = SeaSchedule(((100.0, 0.3, 10.0), (400.0, 0.5, 13.0)))
    sea = ScheduledBretschneiderSea(schedule, seed=4)
    for (hs, tp), t in (((0.3, 10.0), np.linspace(-50, 100, 301)),
                        ((0.5, 13.0), np.linspace(400, 900, 1001))):
        A_B, B_B = spectrum_parameters(hs, tp)
        reference = BretschneiderSea(BretschneiderConfig(A_B=A_B, B_B=B_B), seed=4)
        d = sea.excitation(t)
        assert np.max(np.abs(d - reference.excitation(t))) <= 1e-12 * np.max(np.abs(d))


def _line_spectrum(sea, t0, t1, step=0.25):
    """Elevation variance per harmonic line, measured from d(t) on [t0, t1) (Hann window),
    in the textbook convention dw_A = dw (the generator's dw_A scales it by dw_A / dw)."""
    cfg = sea.config
    w, dw = sea.omegas, cfg.delta_omega_rad_s
    t = np.arange(t0, t1, step)
    window = np.hanning(t.size)
    spectrum = np.fft.rfft(sea.excitation(t) * window)
    f = np.fft.rfftfreq(t.size, step) * 2 * np.pi
    power = 2 * np.abs(spectrum) ** 2 / t.size ** 2 / np.mean(window ** 2)
    line = np.round((f - w[0]) / dw).astype(int)
    inside = (line >= 0) & (line < w.size)
    torque = np.bincount(line[inside], weights=power[inside], minlength=w.size)
    return torque / (cfg.scale * sea.excitation_coefficients) ** 2 \
        * dw / cfg.amplitude_increment_rad_s


def test_each_held_segment_has_the_spectrum_it_prescribes():
    # Two states held for 1600 s each.  Tolerances: Hs 4 %: the harmonics' sum misses
    # 0.3-0.7 % of m0 (midpoint rule and the tail above the last line), and the variance of
    # one 1600 s window scatters by about 3.5 % (1 sigma) from seed to seed, 1.3 % for the
    # mean of 8 seeds measured here.  Tp: the measured peak is a line of the grid, so it is
    # within half a line spacing of 2 pi / Tp, plus one line for the flat top of the measured
    # spectrum.
    schedule = SeaSchedule(((0.0, 0.3, 10.0), (1600.0, 0.3, 10.0), (2000.0, 0.5, 13.0),
                            (3600.0, 0.5, 13.0)))
    segments = ((0.0, 1600.0, 0.3, 10.0), (2000.0, 3600.0, 0.5, 13.0))
    seas = [ScheduledBretschneiderSea(schedule, seed=seed) for seed in range(1, 9)]
    dw = seas[0].config.delta_omega_rad_s
    for t0, t1, hs, tp in segments:
        lines = np.mean([_line_spectrum(sea, t0, t1) for sea in seas], axis=0)
        assert 4 * math.sqrt(lines.sum()) == pytest.approx(hs, rel=0.04)
        w_peak = seas[0].omegas[int(np.argmax(lines))]
        assert abs(w_peak - 2 * math.pi / tp) <= 1.5 * dw


def test_no_torque_step_where_the_state_changes():
    # A steep change: Hs doubles within 10 s.  Across each change point the torque moves by
    # no more than the stationary sea moves in the same tiny time step anywhere.
    schedule = SeaSchedule(((100.0, 0.3, 10.0), (110.0, 0.6, 13.5)))
    sea = ScheduledBretschneiderSea(schedule, seed=2)
    A_B, B_B = spectrum_parameters(0.6, 13.5)
    steady = BretschneiderSea(BretschneiderConfig(A_B=A_B, B_B=B_B), seed=2)
    h = 1e-6
    t = np.linspace(0.0, 300.0, 30001)
    typical = np.max(np.abs(steady.excitation(t + h) - steady.excitation(t)))
    for t_change in (100.0, 110.0):
        jump = abs(float(sea.excitation(t_change + h / 2) - sea.excitation(t_change - h / 2)))
        assert jump <= typical
        # left and right limits agree: the difference shrinks with h
        small = abs(float(sea.excitation(t_change + 1e-9) - sea.excitation(t_change - 1e-9)))
        assert small <= 1e-2 * jump + 1e-6 * sea.rms_Nm


def test_the_scheduled_sea_is_seeded_and_independent_of_the_other_times():
    schedule = load_sea_schedule(SHIPPED / "storm_3000s.yaml")
    a = ScheduledBretschneiderSea(schedule, seed=5)
    b = ScheduledBretschneiderSea(schedule, seed=5)
    other = ScheduledBretschneiderSea(schedule, seed=6)
    t = np.linspace(0.0, 3000.0, 6001)
    d = a.excitation(t)
    assert np.array_equal(d, b.excitation(t))
    assert not np.allclose(d, other.excitation(t))
    # The same values, bit for bit, however the times are grouped or ordered.
    rng = np.random.default_rng(0)
    order = rng.permutation(t.size)
    assert np.array_equal(a.excitation(t[order]), d[order])
    assert np.array_equal(np.array([float(a.excitation(x)) for x in t[::97]]), d[::97])
    assert np.array_equal(a.excitation(t[1200:1321]), d[1200:1321])  # one forecast window
    assert np.array_equal(a.excitation(t[:6000].reshape(3, -1)), d[:6000].reshape(3, -1))


def test_sea_state_and_the_long_run_figures():
    schedule = SeaSchedule(((0.0, 0.3, 10.0), (1000.0, 0.5, 13.0)))
    sea = ScheduledBretschneiderSea(schedule, seed=1)
    hs, tp = sea.sea_state([0.0, 500.0, 2000.0])
    np.testing.assert_allclose(hs, [0.3, 0.4, 0.5])
    np.testing.assert_allclose(tp, [10.0, 11.5, 13.0])
    # the variance is the time mean over the schedule's span of the instantaneous one
    t = np.linspace(0.0, 1000.0, 2001)
    inst = 0.5 * np.sum((sea.excitation_coefficients * sea.amplitudes_at(t)) ** 2, axis=1)
    assert sea.variance_Nm2 == pytest.approx(np.trapezoid(inst, t) / 1000.0, rel=1e-3)
    # the stationary sea reports its constant state
    hs0, tp0 = BretschneiderSea().sea_state(np.zeros(2))
    np.testing.assert_allclose(hs0, PAPER_HS)
    np.testing.assert_allclose(tp0, PAPER_TP)
    with pytest.raises(SeaScheduleError, match=r"Tp_s = 7.5"):  # a narrower grid refuses it
        ScheduledBretschneiderSea(SeaSchedule(((0.0, 0.3, 7.5),)),
                                  BretschneiderConfig(n_frequencies=45))


# ---- the scenario ---------------------------------------------------------------------------

def test_wave_spec_builds_the_scheduled_sea_and_refuses_bad_combinations(tmp_path):
    path = SHIPPED / "calming_3000s.csv"
    spec = WaveSpec(seed=3, sea_schedule=str(path))
    assert spec.label == "bretschneider seed 3, schedule calming_3000s.csv"
    source = make_wave_source(spec, None)
    assert isinstance(source, ScheduledBretschneiderSea) and source.seed == 3
    assert type(make_wave_source(WaveSpec(seed=3), None)) is BretschneiderSea
    with pytest.raises(ScenarioError, match=r"with wave record 'r.csv': expected a schedule "
                                            r"only with the generated sea"):
        WaveSpec(record="r.csv", column="d", sea_schedule=str(path))
    with pytest.raises(ScenarioError, match=r"nope.yaml: no such file"):
        WaveSpec(sea_schedule=str(tmp_path / "nope.yaml"))
