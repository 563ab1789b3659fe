"""Plant simulator: integrates the flap model over one sampling period at a time.

Public API
----------
PlantSimulator
    Holds the extended state ``[theta, delta, z1, z2, z3, J1, J2]`` and advances it with a
    first-order-hold input.  Two modes:

    ``"fine"`` (default)
        ``substeps`` RK4 sub-steps per period with the true excitation at every stage time,
        so that plant and prediction model do not share their discretisation by accident.
    ``"nominal"``
        Exactly the MPC's discrete model (one RK4-FOH step with FOH excitation), bit for bit,
        to reproduce the paper's nominal-MPC results.

The excitation is any callable ``d(t: ndarray) -> ndarray`` [N m] (see :mod:`.seas` and
:mod:`.wave_records`).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from degwec_plant.compiled import BoundFunction
from degwec_plant.model import N_EXTENDED, discrete_step_function, fine_step_function, storage
from degwec_plant.params import N_STATE, ModelParams

__all__ = ["PlantSimulator", "PLANT_MODES"]

PLANT_MODES = ("fine", "nominal")


class PlantSimulator:
    """Integrates the DEG-WEC over sampling periods with FOH input.

    Parameters
    ----------
    params : ModelParams
    step_s : float
        Sampling period [s].
    excitation : callable
        ``d(t)`` [N m] for an array of times [s].
    mode : {"fine", "nominal"}
    substeps : int
        RK4 sub-steps per period in ``"fine"`` mode.
    x0 : array (5,), optional
        Initial flap state (default: ``params.initial_state``).
    t0 : float
        Initial time [s].
    samples : int
        ``"fine"`` mode: also keep the state at ``samples`` equally spaced times of each
        period (the sensors' sample times, the last at the period's end) in
        :attr:`samples`; 0: none.  A divisor of ``substeps``.
    u_max : float, optional
        Hard bound applied to every input the plant receives [kV^2] (default: params.u_max).
    """

    def __init__(self, params: ModelParams, step_s: float,
                 excitation: Callable[[np.ndarray], np.ndarray], *, mode: str = "fine",
                 substeps: int = 10, x0=None, t0: float = 0.0, samples: int = 0) -> None:
        if mode not in PLANT_MODES:
            raise ValueError(f"plant mode = {mode!r}: expected one of {PLANT_MODES}")
        if not (np.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s = {step_s!r}: expected a finite number > 0")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps = {substeps!r}: expected an integer >= 1")
        self.params = params
        self.step_s = float(step_s)
        self.mode = mode
        self.substeps = int(substeps)
        self._excitation = excitation
        if samples and mode != "fine":
            raise ValueError(f"samples = {samples!r} with plant mode {mode!r}: expected the "
                             "fine plant (the nominal one has no state inside a period)")
        self._samples = int(samples)
        self.samples = np.zeros((N_EXTENDED, 0))
        """States at the sample times of the last period (``samples`` columns)."""
        if mode == "nominal":
            self._step = discrete_step_function(params, self.step_s)
            self._offsets = np.array([0.0, self.step_s])
        else:
            self._step = fine_step_function(params, self.step_s, self.substeps,
                                            samples=int(samples))
            self._offsets = np.arange(2 * self.substeps + 1) * (self.step_s / (2 * self.substeps))
        # evaluated through its buffer: the same numbers, without a call's conversions
        self._bound = BoundFunction(self._step)
        x0 = params.initial_state if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (N_STATE,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 = {np.asarray(x0).tolist()!r}: expected {N_STATE} finite values")
        self.t = float(t0)
        self.u = 0.0
        self.xi = np.concatenate([x0, [0.0, 0.0]])
        self._storage0 = float(storage(params, x0, 0.0))
        self.steps = 0
        self._prepared: tuple[float, np.ndarray] | None = None

    def _call_step(self, *args) -> list[np.ndarray]:
        bound = self._bound
        for arr, value in zip(bound.inputs, args, strict=True):
            arr[:] = value
        bound()
        return bound.outputs

    @property
    def x(self) -> np.ndarray:
        """Flap state ``[theta, delta, z1, z2, z3]``."""
        return self.xi[:N_STATE].copy()

    @property
    def J1(self) -> float:
        """Integral part of J1 since the start [MJ] (negative = harvested)."""
        return float(self.xi[N_STATE])

    @property
    def J2(self) -> float:
        """Accumulated damage since the start [-]."""
        return float(self.xi[N_STATE + 1])

    @property
    def J1_with_storage(self) -> float:
        """J1 of eq. (3) including ``Psi(t) - Psi(0)`` [MJ]."""
        return self.J1 + float(storage(self.params, self.xi[:N_STATE], self.u)) - self._storage0

    def clamp(self, u: float) -> float:
        """The input actually applied: finite and within ``[0, u_max]`` whatever was asked."""
        if not np.isfinite(u):
            return 0.0
        return float(min(max(u, 0.0), self.params.u_max))

    def prepare(self) -> None:
        """Evaluate the excitation of the coming period now (its stage times are known).

        The plant node calls this while it waits for the plan, so that :meth:`advance` only
        integrates (the excitation is ~0.1 ms of a ~0.3 ms step).  Optional: ``advance``
        evaluates it itself otherwise; the result is the same.
        """
        if self._prepared is None or self._prepared[0] != self.t:
            self._prepared = (self.t, np.asarray(self._excitation(self.t + self._offsets),
                                                 dtype=float))

    def advance(self, u_next: float) -> np.ndarray:
        """Advance one period with the input ramping from the current u to ``u_next``.

        Returns the new extended state.  ``u_next`` is clamped to the hard bounds.
        """
        u1 = self.clamp(u_next)
        self.prepare()
        d = self._prepared[1]
        if self.mode == "nominal":
            nxt = self._call_step(self.xi, self.u, u1, d[0], d[1])[0]
        elif self._samples:
            nxt, taken = self._call_step(self.xi, self.u, u1, d)
            # column-major (N_EXTENDED x samples), as the Function's DM result was read
            self.samples = taken.reshape(self._samples, N_EXTENDED).T.copy()
        else:
            nxt = self._call_step(self.xi, self.u, u1, d)[0]
        self.xi = nxt.copy()
        self.u = u1
        self.steps += 1
        self.t = self.t + self.step_s
        return self.xi.copy()
