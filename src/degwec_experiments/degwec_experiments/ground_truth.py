"""Ground-truth optimal control: one OCP over a long window (the paper uses 320 s).

The ground truth is Problem 2 of the paper solved once over the whole window
``[t0, t0 + window_s]`` with the true excitation (perfect knowledge of the wave), from a given
initial state and input.  It is the same transcription as the MPC (one
:class:`~degwec_mpc.controller.MpcController` whose horizon is the window), solved from a cold
start.

What the receding-horizon MPC can be compared with:

* the first solve of an MPC whose horizon equals the window *is* the OCP (same problem);
* a *shrinking-horizon* closed loop (at step k, re-solve over the remaining window
  ``[t_k, t0 + window_s]`` from the plant state) on the nominal plant applies exactly the OCP
  input (principle of optimality; up to solver tolerance and provided the solver finds the
  same optimum), see :func:`shrinking_horizon_inputs`;
* a receding-horizon closed loop with a fixed horizon looks past the window end, so it only
  shares the first applied input ``u[1]`` with the OCP when its horizon equals the window.

Public API
----------
GroundTruth
    Times, input, extended states, J1 (with and without storage), J2, solver figures.
solve_ground_truth(wave, t0, window_s, step_s, weights, x0=None, u0=0.0, mpc_options=None,
                   params=None) -> GroundTruth
shrinking_horizon_inputs(wave, t0, window_s, step_s, weights, ...) -> ndarray
write_ground_truth(gt, out_dir, stem="ocp", plot=True, sea="") -> dict of written paths
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from degwec_experiments.plots import plot_ground_truth
from degwec_mpc.config import MpcConfig
from degwec_mpc.controller import MpcController
from degwec_plant.excitation import OutOfRecordError
from degwec_plant.forecasters import forecast_window_ok
from degwec_plant.model import storage
from degwec_plant.params import N_STATE, ModelParams, default_params
from degwec_plant.plant_sim import PlantSimulator
from degwec_plant.wave_spec import WaveSpec, make_forecaster, make_wave_source

__all__ = ["GroundTruth", "solve_ground_truth", "shrinking_horizon_inputs",
           "write_ground_truth", "OCP_CSV_COLUMNS"]

OCP_CSV_COLUMNS = ("time_s", "u_kV2", "theta_rad", "delta_rad_s", "z1", "z2", "z3", "J1_MJ",
                   "J2", "d_Nm")


@dataclasses.dataclass
class GroundTruth:
    """Solution of the long-horizon OCP."""

    time_s: np.ndarray
    """Node times t0 + k step, k = 0..N [s]."""
    u: np.ndarray
    """Optimal input u[0..N] [kV^2] (u[0] is the given initial input)."""
    xi: np.ndarray
    """Extended states (N+1, 7): theta, delta, z1..z3, J1 [MJ], J2 [-] accumulated."""
    excitation: np.ndarray
    """Excitation torque at the nodes [N m]."""
    weights: tuple[float, float]
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: float
    J1_with_storage_MJ: float
    """J1 including ``Psi(T) - Psi(0)`` (eq. (3)) [MJ]."""

    @property
    def J1_MJ(self) -> float:
        """Energy cost over the window without the storage term [MJ] (negative = harvested)."""
        return float(self.xi[-1, N_STATE])

    @property
    def J2(self) -> float:
        """Damage over the window [-]."""
        return float(self.xi[-1, N_STATE + 1])

    def summary(self) -> dict[str, Any]:
        """Scalar figures (JSON friendly)."""
        return {"J1_MJ": self.J1_MJ, "J1_with_storage_MJ": self.J1_with_storage_MJ,
                "J2": self.J2, "w1": self.weights[0], "w2": self.weights[1],
                "t0_s": float(self.time_s[0]), "window_s": float(self.time_s[-1]
                                                                 - self.time_s[0]),
                "n_intervals": int(len(self.u) - 1), "status": self.status,
                "success": self.success, "iterations": self.iterations,
                "solve_time_s": self.solve_time_s, "build_time_s": self.build_time_s,
                "objective": self.objective}

    def to_dict(self) -> dict[str, Any]:
        """Summary and trajectories (lists), the form stored by the sweep."""
        return {"summary": self.summary(), "time_s": self.time_s.tolist(),
                "u_kV2": self.u.tolist(), "xi": self.xi.tolist(),
                "d_Nm": self.excitation.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> GroundTruth:
        s = data["summary"]
        return cls(time_s=np.asarray(data["time_s"]), u=np.asarray(data["u_kV2"]),
                   xi=np.asarray(data["xi"]), excitation=np.asarray(data["d_Nm"]),
                   weights=(s["w1"], s["w2"]), status=s["status"], success=s["success"],
                   iterations=s["iterations"], solve_time_s=s["solve_time_s"],
                   build_time_s=s["build_time_s"], objective=s["objective"],
                   J1_with_storage_MJ=s["J1_with_storage_MJ"])


def _n_intervals(window_s: float, step_s: float) -> int:
    if not (np.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s = {step_s!r}: expected a finite number > 0")
    n = window_s / step_s
    if not (np.isfinite(n) and n >= 1 and abs(n - round(n)) < 1e-9):
        raise ValueError(f"window_s = {window_s!r}: expected a positive multiple of step_s "
                         f"({step_s!r})")
    return int(round(n))


def _check_window(source, t0: float, step_s: float, n: int) -> None:
    """OutOfRecordError naming the window unless ``source`` covers ``[t0, t0 + n step]``."""
    if forecast_window_ok(source, t0, step_s, n):
        return
    t_start = float(getattr(source, "t_start", float("-inf")))
    t_end = float(source.t_end)
    expected = (f"t0 >= {t_start:g} s" if t0 < t_start
                else f"t0 + window <= {t_end:g} s")
    raise OutOfRecordError(f"the wave record covers [{t_start:g}, {t_end:g}] s, shorter than "
                           f"the window [{t0:g}, {t0 + n * step_s:g}] s: expected {expected}")


def _initial(params: ModelParams, x0) -> np.ndarray:
    x = params.initial_state if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    if x.shape != (N_STATE,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 = {np.asarray(x0).tolist()!r}: expected {N_STATE} finite values "
                         "[theta, delta, z1, z2, z3]")
    return np.array(x, dtype=float)


def solve_ground_truth(wave: WaveSpec, t0: float, window_s: float, step_s: float,
                       weights: Sequence[float], x0=None, u0: float = 0.0,
                       mpc_options: Mapping[str, Any] | None = None,
                       params: ModelParams | None = None) -> GroundTruth:
    """Solve the OCP over ``[t0, t0 + window_s]`` with perfect knowledge of the wave.

    Parameters
    ----------
    wave : WaveSpec
        The sea (record column or generated); its forecast error is ignored (ground truth).
    t0 : float
        Start of the window on the wave's time axis [s].
    window_s, step_s : float
        Window length and discretisation step [s]; N = window / step.
    weights : (w1, w2)
    x0 : array (5,), optional
        Initial flap state ``[theta, delta, z1, z2, z3]`` (default: the parameters' one).
    u0 : float
        Input at t0 [kV^2] (the closed loop starts from 0).
    mpc_options : mapping, optional
        Further :class:`MpcConfig` fields (solver, tolerances ...).
    """
    params = params or default_params()
    n = _n_intervals(window_s, step_s)
    x = _initial(params, x0)
    options = {"warm_start": False, **dict(mpc_options or {})}
    config = MpcConfig(horizon_s=float(window_s), step_s=float(step_s), **options)
    source = make_wave_source(wave.perfect(), params)
    _check_window(source, t0, step_s, n)
    times = float(t0) + float(step_s) * np.arange(n + 1)
    d = np.asarray(source.excitation(times), dtype=float)
    mpc = MpcController(params, config)
    w = (float(weights[0]), float(weights[1]))
    sol = mpc.solve(x, u0, d, w)
    xi = sol.xi if sol.success else mpc.predict(x, sol.u, d)
    with_storage = float(xi[-1, N_STATE]) + float(storage(params, xi[-1, :N_STATE], sol.u[-1])) \
        - float(storage(params, x, sol.u[0]))
    return GroundTruth(time_s=times, u=np.asarray(sol.u, dtype=float), xi=np.asarray(xi),
                       excitation=d, weights=w, status=sol.status, success=sol.success,
                       iterations=sol.iterations, solve_time_s=sol.solve_time_s,
                       build_time_s=mpc.build_time_s, objective=sol.objective,
                       J1_with_storage_MJ=with_storage)


def shrinking_horizon_inputs(wave: WaveSpec, t0: float, window_s: float, step_s: float,
                             weights: Sequence[float], x0=None,
                             mpc_options: Mapping[str, Any] | None = None,
                             params: ModelParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop on the nominal plant that re-solves over the *remaining* window each step.

    Returns ``(u, xi_end)``: the applied inputs u[0..N] [kV^2] (u[0] = 0) and the plant's
    extended state at the window end.  One controller is built per remaining length, so keep
    the window short (this is a verification tool, not an experiment).
    """
    params = params or default_params()
    n = _n_intervals(window_s, step_s)
    spec = wave.perfect()
    source = make_wave_source(spec, params)
    forecaster = make_forecaster(spec, source)
    _check_window(source, t0, step_s, n)
    plant = PlantSimulator(params, step_s, source.excitation, mode="nominal",
                           x0=_initial(params, x0), t0=t0)
    options = {"warm_start": False, **dict(mpc_options or {})}
    applied = [plant.u]
    for k in range(n):
        remaining = n - k
        mpc = MpcController(params, MpcConfig(horizon_s=remaining * step_s, step_s=step_s,
                                              **options))
        sol = mpc.solve(plant.x, plant.u, forecaster.forecast(plant.t, step_s, remaining),
                        tuple(weights))
        plant.advance(sol.u[1])
        applied.append(plant.u)
    return np.asarray(applied), plant.xi.copy()


def write_ground_truth(gt: GroundTruth, out_dir: str | Path, stem: str = "ocp",
                       plot: bool = True, sea: str = "") -> dict[str, str]:
    """Write ``<stem>.csv`` (trajectories), ``<stem>.json`` (summary) and ``<stem>.png``
    (titled with ``sea``, e.g. :func:`.plots.sea_title` of the wave)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": str(out / f"{stem}.csv"), "json": str(out / f"{stem}.json")}
    with open(paths["csv"], "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(OCP_CSV_COLUMNS)
        for k in range(len(gt.u)):
            writer.writerow([repr(float(v)) for v in (
                gt.time_s[k], gt.u[k], *gt.xi[k, :N_STATE + 2], gt.excitation[k])])
    Path(paths["json"]).write_text(json.dumps(gt.summary(), indent=2) + "\n")
    if plot:
        paths["png"] = str(out / f"{stem}.png")
        plot_ground_truth(gt, paths["png"], sea=sea)
    return paths
