"""Horizon study: receding-horizon MPC with several horizons against the ground-truth OCP.

For one wave window ``[t0, t0 + window_s]`` (the paper: 320 s) the ground truth is the OCP over
the whole window (:mod:`.ground_truth`); each horizon H gives a closed loop over the same
window on the nominal plant (the prediction model is the plant, as in the paper), from the
same initial state and u = 0.  The deviation of the applied input from the OCP input is
measured on the node grid ``t0 + k step``, k = 0..N:

``MAE``
    mean |u_MPC - u_OCP| [kV^2] (what the public example's figure plots);
``L2``
    sqrt(sum (u_MPC - u_OCP)^2 step) [kV^2 s^0.5], the L2 norm of the difference;
``RMS``
    L2 / sqrt(window) [kV^2].

and on the interior ``[t0, t0 + window - max(H)]`` as well, because the OCP knows the window
ends (it needs no reserve at the end) while the MPC always looks H past the present.  The
energy difference is ``(E_MPC - E_OCP) / E_OCP`` with the harvested energy
``E = -J1`` at the window end (negative = the MPC harvested less).  The OCP minimises
``w1 J1 + w2 J2``, not J1 alone, so an MPC may harvest more while it accumulates more damage.
The objective gap ``(w1 J1 + w2 J2)_MPC - (w1 J1 + w2 J2)_OCP`` relative to the OCP's is the
fair measure of optimality (it is >= 0 when the OCP found the global optimum).

Public API
----------
PAPER_HORIZONS_S
    10..42 s in steps of 2 s, then 45, 47, ..., 77 s (the horizons of the public example).
horizon_cases(wave, horizons_s, window_s, t0, step_s, w2, ...) -> (ocp_case, {H: case})
deviation(u_mpc, u_ocp, step_s) -> dict
analyse(gt, results_by_horizon, step_s, window_s) -> list of row dicts
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from degwec_experiments.ground_truth import GroundTruth
from degwec_experiments.sweep import Case, closed_loop_case, ocp_case, wave_name
from degwec_plant.wave_spec import WaveSpec
from degwec_system.scenario import Scenario

__all__ = ["PAPER_HORIZONS_S", "horizon_cases", "deviation", "analyse", "ROW_COLUMNS"]

PAPER_HORIZONS_S: tuple[float, ...] = tuple(float(h) for h in (
    *range(10, 43, 2), 45, 47, 50, 52, 55, 57, 60, 62, 65, 67, 70, 72, 75, 77))

ROW_COLUMNS = ("horizon_s", "MAE_kV2", "L2_kV2_sqrt_s", "RMS_kV2", "MAE_interior_kV2",
               "L2_interior_kV2_sqrt_s", "J1_MJ", "J1_OCP_MJ", "energy_diff_pct",
               "J2", "J2_OCP", "objective_gap_pct", "solve_ms_median", "solve_ms_p95",
               "solve_ms_max", "fallbacks")


def horizon_cases(wave: WaveSpec, horizons_s: Sequence[float], *, window_s: float = 320.0,
                  t0: float = 0.0, step_s: float = 0.5, w2: float = 0.4,
                  mpc_options: Mapping[str, Any] | None = None,
                  ocp_options: Mapping[str, Any] | None = None,
                  ros: bool = False) -> tuple[Case, dict[float, Case]]:
    """The ground-truth case and one nominal closed-loop case per horizon."""
    gt = ocp_case(wave, t0, window_s, step_s, (1.0 - w2, w2),
                  label=f"ocp {wave_name(wave)} t0={t0:g} T={window_s:g} w2={w2:g}",
                  mpc_options=ocp_options)
    loops = {}
    for h in horizons_s:
        scenario = Scenario(wave=wave, duration_s=window_s, horizon_s=float(h), step_s=step_s,
                            plant="nominal", t0=t0, w2=w2)
        loops[float(h)] = closed_loop_case(
            scenario, label=f"horizon {h:g} s {wave_name(wave)} w2={w2:g}",
            mpc_options=mpc_options, ros=ros)
    return gt, loops


def deviation(u_mpc: np.ndarray, u_ocp: np.ndarray, step_s: float) -> dict[str, float]:
    """MAE, L2 norm and RMS of ``u_mpc - u_ocp`` on a common grid."""
    diff = np.asarray(u_mpc, dtype=float) - np.asarray(u_ocp, dtype=float)
    if diff.size == 0:
        return {"MAE": float("nan"), "L2": float("nan"), "RMS": float("nan")}
    l2 = float(np.sqrt(np.sum(diff ** 2) * step_s))
    return {"MAE": float(np.mean(np.abs(diff))), "L2": l2,
            "RMS": float(np.sqrt(np.mean(diff ** 2)))}


def closed_loop_inputs(result: Mapping[str, Any]) -> np.ndarray:
    """Applied input on the node grid, u[0] = 0 included, from a stored closed-loop result."""
    return np.concatenate([[0.0], np.asarray(result["trace"]["u_kV2"], dtype=float)])


def analyse(gt: GroundTruth, results: Mapping[float, Mapping[str, Any]],
            step_s: float) -> list[dict[str, float]]:
    """One row per horizon (see :data:`ROW_COLUMNS`), ordered by horizon."""
    window = float(gt.time_s[-1] - gt.time_s[0])
    longest = max(results) if results else 0.0
    n_interior = int(round(max(window - longest, 0.0) / step_s)) + 1
    w1, w2 = gt.weights
    ocp_objective = w1 * gt.J1_MJ + w2 * gt.J2
    rows = []
    for h in sorted(results):
        res = results[h]
        u = closed_loop_inputs(res)
        full = deviation(u, gt.u, step_s)
        inner = deviation(u[:n_interior], gt.u[:n_interior], step_s)
        s = res["summary"]
        rows.append({
            "horizon_s": float(h), "MAE_kV2": full["MAE"], "L2_kV2_sqrt_s": full["L2"],
            "RMS_kV2": full["RMS"], "MAE_interior_kV2": inner["MAE"],
            "L2_interior_kV2_sqrt_s": inner["L2"], "J1_MJ": s["J1_MJ"],
            "J1_OCP_MJ": gt.J1_MJ,
            "energy_diff_pct": 100.0 * (gt.J1_MJ - s["J1_MJ"]) / abs(gt.J1_MJ),
            "J2": s["J2"], "J2_OCP": gt.J2,
            "objective_gap_pct": 100.0 * (w1 * s["J1_MJ"] + w2 * s["J2"] - ocp_objective)
            / abs(ocp_objective),
            "solve_ms_median": s["solve_ms"]["median"],
            "solve_ms_p95": s["solve_ms"]["p95"], "solve_ms_max": s["solve_ms"]["max"],
            "fallbacks": s.get("fallbacks", 0)})
    return rows
