"""The plan an MPC publishes when a solve fails, is late or raises: one rule for the
controller (:class:`degwec_mpc.controller.MpcController`) and the MPC node.

Public API
----------
fallback_plan(fresh, steps, u0, n, u_max) -> (u, kind)
    The fallback plan ``steps`` sampling periods after the last fresh plan ``fresh``.
SHIFTED, ZERO
    The two kinds of fallback plan (``MpcSolution.fallback``).

The rule
--------
A plan ``u[0..N]`` solved at step ``j`` gives the input at ``t_j + i step``.  At step
``k = j + m`` (``m >= 1``) the same plan, read on the new grid ``t_k + i step``, is
``u[m + i]``; past its horizon it is held at its last value ``u[N]``.  The first value is the
input actually applied at ``t_k`` (``u0``, which the first-order hold fixes).  So the fallback
at step ``k`` is::

    [u0, fresh[m + 1], ..., fresh[N], fresh[N], ..., fresh[N]]     ("shifted")

with ``fresh`` the last plan that came from a successful solve (fallback plans are derived
from it, never from one another).  When no fresh plan exists, or it is so old that none of its
samples lies ahead of ``t_k`` (``m >= N``), the plan is ``[u0, 0, ..., 0]`` (``"zero"``: the
plant's safe input).  Every value is clipped to ``[0, u_max]``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SHIFTED", "ZERO", "fallback_plan"]

#: ``MpcSolution.fallback`` of a plan shifted from the last fresh one.
SHIFTED = "shifted"
#: ``MpcSolution.fallback`` of the zero plan.
ZERO = "zero"


def fallback_plan(fresh: np.ndarray | None, steps: int, u0: float, n: int,
                  u_max: float) -> tuple[np.ndarray, str]:
    """``(u[0..n], kind)``: the fallback plan ``steps`` periods after the fresh plan ``fresh``.

    Parameters
    ----------
    fresh : array (n+1,) or None
        The last plan of a successful solve [kV^2] (None: there is none).
    steps : int
        Sampling periods since that plan (``>= 1``; ignored when ``fresh`` is None).
    u0 : float
        Input applied at the current instant [kV^2]: the plan's first value.
    n : int
        Number of intervals N of the horizon.
    u_max : float
        Largest input [kV^2]; every value is clipped to ``[0, u_max]``.

    See the module docstring for the rule.
    """
    if fresh is not None:
        fresh = np.asarray(fresh, dtype=float).reshape(-1)
        if fresh.size != n + 1:
            raise ValueError(f"fresh plan has {fresh.size} values: expected n + 1 = {n + 1}")
        if int(steps) != steps or steps < 1:
            raise ValueError(f"steps = {steps!r}: expected an integer >= 1")
    if fresh is None or steps >= n:
        u = np.zeros(n + 1)
        kind = ZERO
    else:
        u = fresh[np.minimum(np.arange(n + 1) + int(steps), n)]
        kind = SHIFTED
    u[0] = u0
    return np.clip(u, 0.0, u_max), kind
