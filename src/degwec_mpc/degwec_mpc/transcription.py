"""Transcription of the DEG-WEC's multi-objective OCP (paper Problem 2) into an NLP.

Public API
----------
Layout(n, config, params)
    Index bookkeeping of the stage-wise decision and constraint vectors: scales, bounds,
    which entries hold the states and the inputs, and the shifts of a warm start.
build_nlp(params, config, layout) -> {x, p, f, g}
    The NLP in the stage-wise layout; its parameter vector is ``[x0, u0, d[0..N], w1, w2]``.
structured_functions(params, config, layout, plugin) -> [Function]
    The NLP functions a solver plugin calls, with derivatives assembled per stage.
increment_stage(params, config, layout), increment_function(params, config, layout, n)
    The energy and damage increments of one interval, and of all N (the costs along a
    prediction).
solver_options(config, layout, warm) -> (plugin, options)
    The nlpsol plugin and options of a cold or warm-started solve.
INCREMENT_FUNCTION, TRANSCRIPTION_VERSION
    Name of the increment function in a compiled library; version of the generated code.

Transcription
-------------
Multiple shooting over the RK4 step with first-order hold (:mod:`degwec_plant.model`), written
as a discrete OCP in stage-wise form: stage ``k`` holds the state ``X_k = [x_k, u_k]`` (the
first-order hold needs the previous input as an augmented state) and the control
``V_k = u_{k+1}``; the gap-closing constraint ``X_{k+1} = f(X_k, V_k, d_k, d_{k+1})`` comes
first in each stage, then the stage's path constraints (at stage 0 the initial condition
``X_0 = [x0, u0]``).  This layout is what fatrop's structure detection expects, and IPOPT
does not mind it.

Two cost forms with the same quadrature:

``"stage"`` (default)
    The RK4 increments of the two cost integrators are summed as stage costs; the state has
    the 5 flap states (+ u).
``"integrators"``
    The integrators ``Upsilon_1, Upsilon_2`` are states (7 + u) and the objective is
    ``w1 Upsilon_1[N] + w2 Upsilon_2[N]``, as in the public example.

Two damage forms: ``"max"`` uses ``max(u - u_th, 0)^p`` directly; ``"slack"`` introduces
``s >= 0, s >= u - u_th`` at every node and midpoint and costs ``s^p``; the minimisation drives
``s`` to ``max(u - u_th, 0)``, so the optimum is the same (exact), with smooth derivatives.
Measured on the check case the slack form needs about twice the iterations (the bound
``s >= 0`` is weakly active wherever ``u < u_th``, which slows the interior point down) and
fatrop fails on some steps with it, so ``"max"`` is the default.

Derivatives
-----------
With ``graph="map"`` and code generation, the Jacobian and Hessian are assembled from one
per-stage SX derivative function mapped over the horizon (block-diagonal, see
:func:`structured_functions`): the generated C file is small (compiles in seconds, not
minutes as the whole expanded SX graph does) and cheaper to evaluate than CasADi's
derivatives of the mapped graph.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from degwec_mpc.config import SOLVERS, MpcConfig
from degwec_plant.model import damage_rate, energy_rate, flap_rhs, rk4_stages
from degwec_plant.params import N_STATE, ModelParams

__all__ = [
    "Layout",
    "build_nlp",
    "structured_functions",
    "increment_stage",
    "increment_function",
    "solver_options",
    "INCREMENT_FUNCTION",
    "TRANSCRIPTION_VERSION",
]

#: Bumped whenever the generated NLP changes in a way the cache key would not see.
TRANSCRIPTION_VERSION = "8"

#: Name of the interval cost-increment function in a compiled NLP library.
INCREMENT_FUNCTION = "mpc_increments"


class Layout:
    """Index bookkeeping of the stage-wise decision and constraint vectors."""

    def __init__(self, n: int, config: MpcConfig, params: ModelParams) -> None:
        self.n = n
        integrators = config.cost_form == "integrators"
        self.nX = N_STATE + (2 if integrators else 0) + 1
        self.nV = 1 + (2 if config.damage_form == "slack" else 0)
        self.npath = 2 if config.damage_form == "slack" else 0
        self.iu = self.nX - 1
        stride = self.nX + self.nV
        self.stride = stride
        self.nw = n * stride + self.nX
        self.ng = n * (self.nX + self.npath) + self.nX
        # Scales: X = scale_X * X_scaled.
        if config.scaling:
            x_scale = np.maximum(np.abs(params.initial_state), 1e-2)
            y_scale = [1.0, 0.1] if integrators else []
            self.scale_X = np.concatenate([x_scale, y_scale, [params.u_max]])
            self.scale_V = np.full(self.nV, params.u_max)
        else:
            self.scale_X = np.ones(self.nX)
            self.scale_V = np.ones(self.nV)
        self.scale_path = float(params.u_max) if config.scaling else 1.0
        k = np.arange(n)
        self.X_idx = np.vstack([(k * stride)[:, None] + np.arange(self.nX)[None, :],
                                (n * stride + np.arange(self.nX))[None, :]])
        self.V_idx = (k * stride)[:, None] + self.nX + np.arange(self.nV)[None, :]
        self.u_idx = self.V_idx[:, 0]
        # Bounds (scaled).
        self.lbw = np.full(self.nw, -np.inf)
        self.ubw = np.full(self.nw, np.inf)
        self.lbw[self.u_idx] = 0.0
        self.ubw[self.u_idx] = params.u_max / self.scale_V[0]
        if self.nV > 1:
            self.lbw[self.V_idx[:, 1:].reshape(-1)] = 0.0
        self.lbg = np.zeros(self.ng)
        self.ubg = np.zeros(self.ng)
        self.equality = np.ones(self.ng, dtype=bool)
        self.path_rows = np.zeros((n, self.npath), dtype=int)
        row = 0
        for j in range(n):
            row += self.nX
            self.path_rows[j] = row + np.arange(self.npath)
            row += self.npath
            if j == 0:
                self.init_rows = row + np.arange(self.nX)
                row += self.nX
        if self.npath:
            rows = self.path_rows.reshape(-1)
            self.lbg[rows] = -params.u_damage / self.scale_path
            self.ubg[rows] = np.inf
            self.equality[rows] = False
        # Shift of the primal (and bound duals): stage k <- stage k+1, last stage repeated.
        shift_w = np.arange(self.nw)
        shift_w[: (n - 1) * stride] = np.arange(stride, n * stride)
        shift_w[(n - 1) * stride:(n - 1) * stride + self.nX] = self.X_idx[n]
        shift_w[(n - 1) * stride + self.nX:n * stride] = self.V_idx[n - 1]
        shift_w[n * stride:] = self.X_idx[n]
        self.shift_w = shift_w
        # Shift of the constraint duals: stage blocks [gap_k, path_k] (+ init after stage 0).
        blocks = []
        for j in range(n):
            start = j * (self.nX + self.npath) + (self.nX if j > 0 else 0)
            blocks.append(np.arange(start, start + self.nX + self.npath))
        shift_g = np.arange(self.ng)
        for j in range(n):
            src = blocks[min(j + 1, n - 1)]
            shift_g[blocks[j]] = src
        self.shift_g = shift_g
        self.Y_idx = self.X_idx[:, N_STATE:N_STATE + 2] if integrators else None


def _rk4_flap_energy(p: ModelParams, x, u0, u1, d0, d1, dt: float):
    """RK4-FOH step of the flap state with the energy integrand as a 6th state."""
    def rhs(p_, xe, u, d):
        xs = xe[:N_STATE]
        return ca.vertcat(flap_rhs(p_, xs, u, d), energy_rate(p_, xs, u, d))

    xe = ca.vertcat(x, 0)
    nxt = rk4_stages(p, xe, (u0, 0.5 * (u0 + u1), u1), (d0, 0.5 * (d0 + d1), d1), dt, rhs)
    return nxt[:N_STATE], nxt[N_STATE]


def _damage_increment(p: ModelParams, u0, u1, dt: float):
    """RK4 increment of the damage integrator (Simpson's rule: its rate depends on u only)."""
    return (dt / 6) * (damage_rate(p, u0) + 4 * damage_rate(p, 0.5 * (u0 + u1))
                       + damage_rate(p, u1))


def _powered(p: ModelParams, s):
    if p.damage_exponent == 2.0:
        return s * s
    if p.damage_exponent == 1.0:
        return s
    return s ** p.damage_exponent


def _stage_function(p: ModelParams, config: MpcConfig, lay: Layout) -> ca.Function:
    """SX stage function ``(X, V, d0, d1, w, c) -> (X_next, cost, path)``, all scaled."""
    dt = config.step_s
    Xs, Vs = ca.SX.sym("X", lay.nX), ca.SX.sym("V", lay.nV)
    d0, d1, c = ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c")
    w = ca.SX.sym("w", 2)
    X = Xs * ca.DM(lay.scale_X)
    V = Vs * ca.DM(lay.scale_V)
    x, u0, u1 = X[:N_STATE], X[lay.iu], V[0]
    x_next, d_energy = _rk4_flap_energy(p, x, u0, u1, d0, d1, dt)
    path = ca.SX(0, 1)
    if config.damage_form == "slack":
        s_mid, s_end = V[1], V[2]
        d_cost = (dt / 6) * p.damage_scale * (4 * _powered(p, s_mid) + c * _powered(p, s_end))
        path = ca.vertcat(s_mid - 0.5 * (u0 + u1), s_end - u1) / lay.scale_path
    else:
        d_cost = _damage_increment(p, u0, u1, dt)
    if config.cost_form == "integrators":
        X_next = ca.vertcat(x_next, X[N_STATE] + d_energy, X[N_STATE + 1] + d_cost, u1)
        cost = ca.SX(0)
    else:
        X_next = ca.vertcat(x_next, u1)
        cost = w[0] * d_energy + w[1] * d_cost
    return ca.Function("stage", [Xs, Vs, d0, d1, w, c],
                       [X_next / ca.DM(lay.scale_X), cost, path],
                       ["X", "V", "d0", "d1", "w", "c"], ["X_next", "cost", "path"])


def increment_function(p: ModelParams, config: MpcConfig, lay: Layout, n: int) -> ca.Function:
    """Mapped ``(X[nX, N], V[nV, N], d[N+1]) -> [dE; dD] (2 x N)`` with the true damage."""
    return increment_stage(p, config, lay).map(n)


def increment_stage(p: ModelParams, config: MpcConfig, lay: Layout) -> ca.Function:
    """``INCREMENT_FUNCTION(X, V, d0, d1) -> [dE; dD]`` of one interval (SX)."""
    Xs, Vs = ca.SX.sym("X", lay.nX), ca.SX.sym("V", lay.nV)
    d0, d1 = ca.SX.sym("d0"), ca.SX.sym("d1")
    X = Xs * ca.DM(lay.scale_X)
    u0, u1 = X[lay.iu], Vs[0] * lay.scale_V[0]
    _, d_energy = _rk4_flap_energy(p, X[:N_STATE], u0, u1, d0, d1, config.step_s)
    d_damage = _damage_increment(p, u0, u1, config.step_s)
    return ca.Function(INCREMENT_FUNCTION, [Xs, Vs, d0, d1], [ca.vertcat(d_energy, d_damage)])


def build_nlp(p: ModelParams, config: MpcConfig, lay: Layout,
              stage: ca.Function | None = None) -> dict[str, Any]:
    """The NLP ``{x, p, f, g}`` in the stage-wise layout (SX or MX per ``config.graph``).

    ``stage`` replaces the stage function (same signature; :func:`structured_functions`
    passes ones that compute only the part of the outputs a function needs).
    """
    n = lay.n
    sym = ca.SX if config.graph == "sx" else ca.MX
    stage = stage or _stage_function(p, config, lay)
    W = sym.sym("w", lay.nw)
    P = sym.sym("p", N_STATE + 1 + (n + 1) + 2)
    x0, u0 = P[:N_STATE], P[N_STATE]
    d = P[N_STATE + 1:N_STATE + 2 + n]
    wts = P[N_STATE + 2 + n:]
    body = ca.reshape(W[:n * lay.stride], lay.stride, n)
    Xk = body[:lay.nX, :]
    Vk = body[lay.nX:, :]
    XN = W[n * lay.stride:]
    X_next = ca.horzcat(Xk[:, 1:], XN) if n > 1 else XN
    c = np.full(n, 2.0)
    c[-1] = 1.0
    mapped = stage.map(n)
    F, L, H = mapped(Xk, Vk, d[:n].T, d[1:].T, ca.repmat(wts, 1, n), ca.DM(c).T)
    gap = X_next - F  # fatrop expects x_{k+1} - F(x_k, u_k)
    blocks = ca.vertcat(gap, H) if lay.npath else gap
    init_value = [x0]
    if config.cost_form == "integrators":
        init_value.append(ca.DM.zeros(2))
    init_value.append(u0)
    init = Xk[:, 0] - ca.vertcat(*init_value) / ca.DM(lay.scale_X)
    g = ca.vertcat(blocks[:, 0], init, ca.vec(blocks[:, 1:]))
    f = ca.sum2(L)
    if config.cost_form == "integrators":
        f = f + wts[0] * XN[N_STATE] * lay.scale_X[N_STATE] \
            + wts[1] * XN[N_STATE + 1] * lay.scale_X[N_STATE + 1]
    if config.damage_form == "slack":
        f = f + wts[1] * (config.step_s / 6) * damage_rate(p, u0)
    return {"x": W, "p": P, "f": f, "g": g}


def structured_functions(p: ModelParams, config: MpcConfig, lay: Layout,
                          plugin: str) -> list[ca.Function]:
    """The NLP functions a solver plugin calls, assembled from per-stage derivatives.

    Every stage contributes a dense Jacobian block and a dense Hessian block of its own
    ``[X_k, V_k]``; the blocks are computed by one SX function mapped over the horizon and
    placed block-diagonally, so the generated C code holds each derivative once and loops over
    the stages (compact, quick to compile, and cheaper than derivatives of the whole graph).
    Names and signatures are those the plugin creates itself (``nlp_f``, ``nlp_g``,
    ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``), so ``nlpsol(name, plugin, library)`` uses
    them instead of generating its own.
    """
    n, nX, nV, npath = lay.n, lay.nX, lay.nV, lay.npath
    nz, nrow = nX + nV, nX + npath
    stage = _stage_function(p, config, lay)
    z = ca.SX.sym("z", nz)
    d0, d1, c = ca.SX.sym("d0"), ca.SX.sym("d1"), ca.SX.sym("c")
    w = ca.SX.sym("w", 2)
    lam_f = ca.SX.sym("lam_f")
    lam_row = ca.SX.sym("lam_row", nrow)
    X_next, cost, path = stage(z[:nX], z[nX:], d0, d1, w, c)
    rows = ca.vertcat(X_next, path) if npath else X_next
    # Stage rows of g are [X_{k+1} - X_next; path]: their z-derivative is -dX_next, dpath.
    sign = ca.DM(np.r_[-np.ones(nX), np.ones(npath)])
    lag = lam_f * cost + ca.dot(lam_row * sign, rows)
    grad_lag, hess_lag = ca.gradient(lag, z), ca.hessian(lag, z)[0]
    args = [z, d0, d1, w, c]
    stage_jac = ca.Function("stage_jac", args, [ca.jacobian(rows * sign, z)]).map(n)
    stage_grad_f = ca.Function("stage_grad_f", args, [ca.gradient(cost, z)]).map(n)
    stage_hess = ca.Function("stage_hess", args + [lam_f, lam_row],
                             [grad_lag, ca.densify(hess_lag)]).map(n)

    nlp = build_nlp(p, config, lay, stage)
    W, P = ca.MX.sym("x", lay.nw), ca.MX.sym("p", nlp["p"].shape[0])
    F_nlp = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"],
                        ["f", "g"])
    f_val, g_val = F_nlp(W, P)
    # The objective alone and the constraints alone, each from a stage function that computes
    # only its outputs (a subset of the same operations: the same numbers, fewer operations).
    stage_in = stage.sx_in()
    full = stage(*stage_in)
    only_cost = ca.Function("stage_cost", stage_in,
                            [ca.SX.zeros(full[0].shape), full[1], ca.SX.zeros(full[2].shape)])
    only_rows = ca.Function("stage_rows", stage_in, [full[0], ca.SX(0), full[2]])
    nlp_cost = build_nlp(p, config, lay, only_cost)
    nlp_rows = build_nlp(p, config, lay, only_rows)
    f_only = ca.Function("f", [nlp_cost["x"], nlp_cost["p"]], [nlp_cost["f"]])(W, P)
    g_only = ca.Function("g", [nlp_rows["x"], nlp_rows["p"]], [nlp_rows["g"]])(W, P)
    d = P[N_STATE + 1:N_STATE + 2 + n]
    wts = P[N_STATE + 2 + n:]
    body = ca.reshape(W[:n * lay.stride], lay.stride, n)
    cvec = np.full(n, 2.0)
    cvec[-1] = 1.0
    margs = [body, d[:n].T, d[1:].T, ca.repmat(wts, 1, n), ca.DM(cvec).T]

    # Terminal part of the objective (integrators form): linear in X_N.
    term = ca.MX.zeros(nX)
    if config.cost_form == "integrators":
        term = ca.vertcat(ca.MX.zeros(N_STATE), wts[0] * lay.scale_X[N_STATE],
                          wts[1] * lay.scale_X[N_STATE + 1], ca.MX.zeros(1))
    grad_f = ca.vertcat(ca.vec(stage_grad_f(*margs)), term)

    # Constraint Jacobian: block diagonal stage blocks, identities, initial rows.
    eye_rows, eye_cols = [], []
    for k in range(n):
        eye_rows.extend(k * nrow + np.arange(nX))
        eye_cols.extend(lay.X_idx[k + 1])
    identity = ca.DM(ca.Sparsity.triplet(n * nrow, lay.nw, eye_rows, eye_cols), 1.0)
    init = ca.DM(ca.Sparsity.triplet(nX, lay.nw, list(range(nX)), list(lay.X_idx[0])), 1.0)

    def assemble_jac(stage_blocks, identity, init):
        blocks = ca.horzsplit(stage_blocks, list(range(0, n * nz + 1, nz)))
        stages = ca.horzcat(ca.diagcat(*blocks), ca.DM(n * nrow, nX)) + identity
        return ca.vertcat(stages[:nrow, :], init, stages[nrow:, :])

    jac_g = _gathered(assemble_jac, [stage_jac(*margs), identity, init])

    # Hessian of the Lagrangian and its gradient.
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lay.ng)
    stage_rows = np.concatenate([np.arange(nrow) + (k * nrow + (nX if k > 0 else 0))
                                 for k in range(n)])
    lam_rows = ca.reshape(lg[stage_rows], nrow, n)
    grads, hessians = stage_hess(*margs, ca.repmat(lf, 1, n), lam_rows)
    hess = _gathered(lambda h: ca.diagcat(*ca.horzsplit(h, list(range(0, n * nz + 1, nz))),
                                          ca.DM(nX, nX)), [hessians])
    # +I parts of the gap rows and of the initial rows: the multipliers of X_1..X_N and X_0.
    lam_gap = ca.vec(lam_rows[:nX, :])
    lam_init = lg[lay.init_rows]
    plus_identity = _gathered(
        lambda gap, first: ca.DM(ca.Sparsity.triplet(lay.nw, n * nX, eye_cols,
                                                     list(range(n * nX))), 1.0) @ gap
        + ca.DM(ca.Sparsity.triplet(lay.nw, nX, list(lay.X_idx[0]), list(range(nX))), 1.0)
        @ first, [lam_gap, lam_init])
    grad_gamma = ca.vertcat(ca.vec(grads), lf * term) + plus_identity

    gamma = lf * f_val + ca.dot(lg, g_val)
    functions = [
        ca.Function("nlp", [W, P], [f_val, g_val], ["x", "p"], ["f", "g"]),
        ca.Function("nlp_grad", [W, P, lf, lg], [f_val, g_val, grad_gamma, ca.gradient(gamma, P)],
                    ["x", "p", "lam_f", "lam_g"], ["f", "g", "grad_gamma_x", "grad_gamma_p"]),
        ca.Function("nlp_f", [W, P], [f_only], ["x", "p"], ["f"]),
        ca.Function("nlp_g", [W, P], [g_only], ["x", "p"], ["g"]),
        ca.Function("nlp_jac_g", [W, P], [g_only, jac_g], ["x", "p"], ["g", "jac_g_x"]),
    ]
    if plugin == "ipopt":
        functions += [
            ca.Function("nlp_grad_f", [W, P], [f_only, grad_f], ["x", "p"], ["f", "grad_f_x"]),
            ca.Function("nlp_hess_l", [W, P, lf, lg], [ca.triu(hess)],
                        ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
        ]
    else:
        functions += [
            ca.Function("nlp_grad_f", [W, P], [grad_f], ["x", "p"], ["grad_f_x"]),
            ca.Function("nlp_hess_l", [W, P, lf, lg], [grad_gamma, hess],
                        ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"]),
        ]
    return functions


def _gathered(assemble, parts: list) -> ca.MX:
    """``assemble(*parts)`` computed as one copy of the parts' nonzeros into its sparsity.

    ``assemble`` may only rearrange nonzeros (splits, concatenations, sums of matrices that
    do not overlap, products with permutation-like 0/1 matrices); it is called once on
    matrices of the parts' sparsities holding the numbers of their nonzeros, which tells
    where each nonzero of the result comes from.  The generated code is then a single
    indexed copy instead of a chain of sparse operations (projections, sums, slices).
    """
    sizes = [int(part.nnz()) for part in parts]
    offsets = np.cumsum([0] + sizes)
    base = float(2 ** 30)  # far from any constant the assembly might add by mistake
    coded = assemble(*[ca.DM(part.sparsity(), base + np.arange(o, o + size, dtype=float))
                       for part, o, size in zip(parts, offsets[:-1], sizes, strict=True)])
    coded = ca.DM(coded)
    index = np.asarray(coded.nonzeros(), dtype=float) - base
    if not np.array_equal(np.sort(index), np.arange(offsets[-1])):
        raise ValueError("assemble must place every nonzero of the parts exactly once (and "
                         "nothing else)")
    index = index.astype(int)
    source = ca.vertcat(*[ca.sparsity_cast(ca.MX(part), ca.Sparsity.dense(size, 1))
                          for part, size in zip(parts, sizes, strict=True)])
    if not np.array_equal(index, np.arange(offsets[-1])):
        source = source[index.tolist()]
    return ca.sparsity_cast(source, coded.sparsity())


def solver_options(config: MpcConfig, lay: Layout, warm: bool) -> tuple[str, dict]:
    """Plugin name and options for a cold or warm-started solver."""
    if config.solver == "ipopt":
        ipopt = {
            "print_level": 0, "sb": "yes", "max_iter": int(config.max_iter), "tol": config.tol,
            "max_cpu_time": config.max_cpu_time_s, "linear_solver": "mumps",
            "mu_strategy": config.mu_strategy, "hessian_approximation": config.hessian,
        }
        if warm:
            ipopt.update({
                "warm_start_init_point": "yes",
                "mu_init": config.warm_start_mu_init,
                "warm_start_mult_bound_push": config.warm_start_mult_bound_push,
                "warm_start_slack_bound_push": config.warm_start_mult_bound_push,
                "warm_start_bound_push": config.warm_start_bound_push,
                "warm_start_bound_frac": config.warm_start_bound_push,
                "warm_start_slack_bound_frac": config.warm_start_mult_bound_push,
            })
        return "ipopt", {"ipopt": ipopt, "print_time": False, "calc_lam_p": False}
    if config.solver == "fatrop":
        fatrop = {"print_level": 0, "max_iter": int(config.max_iter), "tol": config.tol}
        if warm:
            fatrop.update({"mu_init": config.warm_start_mu_init,
                           "bound_push": config.warm_start_bound_push,
                           "barrier_tol_factor": config.warm_start_barrier_tol_factor})
        fatrop.update(dict(config.fatrop_options))
        return "fatrop", {"fatrop": fatrop, "structure_detection": "auto",
                          "equality": [bool(e) for e in lay.equality], "print_time": False,
                          "calc_lam_p": False}
    raise ValueError(f"solver = {config.solver!r}: expected one of {SOLVERS}")
