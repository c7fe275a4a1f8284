r"""The QP law's back ends (:mod:`osc.qp`): each solves one step's :class:`~osc.qp.problem.QPData`.

Back ends
---------

``solver=None`` (default): one native OSQP problem kept alive across steps
(:class:`PersistentOSQP`): set up once with a fixed sparsity pattern, then ``update`` of the
matrix values and vectors, warm start, polishing on, ``algebra="builtin"`` (a second one, in
slack form, for the soft level). Where OSQP leaves a solve undecided (maximum iterations,
"solved inaccurate"), DAQP settles it if installed. ``solver="daqp"``, ``"osqp"``, ...:
``qpsolvers.solve_problem`` with that solver, rebuilt at every call (:class:`QpsolversBackend`).
Both solve the same data and agree within solver tolerance. The brake level, rare by design,
always goes through ``qpsolvers`` (DAQP, or OSQP without it).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from robots.checks import as_float, as_int
from robots.errors import InvalidValueError, UnknownNameError, short_repr

from .problem import BRAKE_REGULARISATION, HARD, QPData, Raw, soft_weight

EPS = 1e-6
"""Default absolute and relative tolerance of the persistent OSQP path (polishing then makes the
solution exact to round-off whenever it identifies the active set)."""

DAQP_PRIMAL_TOL = 1e-9
"""Primal tolerance of :class:`NativeDAQP` (DAQP's default is 1e-6)."""

_INF = 1e30
"""OSQP's infinity (``OSQP_INFTY``): an unbounded row of the persistent problem."""


class SolverUnavailableError(UnknownNameError):
    """A QP solver named for qpsolvers is not installed; the message gives the install command."""

    def __init__(self, name: object, valid) -> None:
        super().__init__("QP solver", name, valid)
        self.args = (f"{self.args[0]}; install it with `pip install qpsolvers[{name}]`",)

class _OSQPProblem:
    r"""One native OSQP problem with a fixed pattern, for the hard level (``slack=False``) or the
    soft level (``slack=True``).

    Variables ``z = u`` (n,) or ``z = (u, s)`` (n + m,). Rows ``[A~ (m); I (n); M^{-1} (n)]``, and
    with the slack ``[A~, -I]`` in the task rows, so that ``s = A~ u - b~`` and the cost
    ``1/2 (u - u1)^T N (u - u1) + 1/2 w ||s||^2``. The slack form keeps P block-diagonal (OSQP's
    scaling equilibrates the blocks, which ``N + w A~^T A~`` defeats) and always has an
    equality row, so polishing always has an active set to work on.
    """

    def __init__(self, n: int, m: int, slack: bool, settings: dict) -> None:
        import osqp
        import scipy.sparse as spa

        k = m if slack else 0
        rows, cols = np.tril_indices(n)  # (rows >= cols) in row order == upper triangle in CSC order
        self.p_idx = cols * n + rows  # flat index of P[cols, rows] = P[i <= j] by column j
        p_ptr = np.r_[0, np.cumsum(np.arange(1, n + 1)), n * (n + 1) // 2 + np.arange(1, k + 1)]
        p_ind = np.r_[cols, n + np.arange(k)]
        self.px = np.ones(len(p_ind))
        P = spa.csc_matrix((self.px.copy(), p_ind, p_ptr), shape=(n + k, n + k))
        per_col = m + 1 + n
        self.ax = np.ones((n, per_col))  # column j of A in CSC order: A~[:, j], 1, M^-1[:, j]
        self.ax_full = np.r_[self.ax.ravel(), -np.ones(k)]  # then -1 in task row i for s_i
        a_ind = np.r_[np.concatenate([np.r_[np.arange(m), m + j, m + n + np.arange(n)] for j in range(n)]),
                      np.arange(k)]  # fmt: skip
        a_ptr = np.r_[per_col * np.arange(n + 1), n * per_col + np.arange(1, k + 1)]
        A = spa.csc_matrix((self.ax_full.copy(), a_ind, a_ptr), shape=(m + 2 * n, n + k))
        self.prob = osqp.OSQP(algebra="builtin")
        lo = np.r_[np.zeros(m), -np.ones(n), -np.full(n, 10.0)]
        self.prob.setup(P, np.zeros(n + k), A, lo, -lo, **settings)
        self.n, self.m, self.k = n, m, k
        self.q = np.zeros(n + k)
        self.lo, self.up = np.empty(m + 2 * n), np.empty(m + 2 * n)
        self._box = None
        solver = getattr(self.prob, "_solver", None)
        self._solver = solver if hasattr(solver, "update_data_mat") else None

    def solve(self, data: QPData, w: float) -> Raw:
        """Update the problem with ``data`` (slack weight ``w``) and solve it, warm-started."""
        n, m, k = self.n, self.m, self.k
        self.ax[:, :m] = data.At.T
        self.ax[:, m + 1 :] = data.C  # M^-1 is symmetric: its columns are its rows
        lo, up = self.lo, self.up
        lo[:m] = data.bt
        up[:m] = data.bt
        if data.lb is not self._box:  # the torque box of a law is one array for every step
            lo[m : m + n], up[m : m + n], self._box = data.lb, data.ub, data.lb
        lo[m + n :] = data.cl
        up[m + n :] = data.cu
        if k:
            self.px[: len(self.p_idx)] = data.P.ravel()[self.p_idx]
            self.px[len(self.p_idx) :] = w
            self.ax_full[: self.ax.size] = self.ax.ravel()
            self.q[:n] = data.q
            Px, Ax, q = self.px, self.ax_full, self.q
        else:
            Px, Ax, q = data.P.ravel()[self.p_idx], self.ax.ravel(), data.q
        solver = self._solver
        if solver is None:  # another osqp release: public API
            self.prob.update(Px=Px, q=q, Ax=Ax, l=lo, u=up)
            res = self.prob.solve(raise_error=False)
            info, x = res.info, res.x
        else:
            # the osqp 1.x wrapper's update()/solve() add about 13 us of Python per step
            # (bound clipping, derivative cache, a namespace of the info); call the binding
            solver.update_data_vec(q=q, l=lo, u=up)  # no inf in them: _INF stands for it
            solver.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
            solver.solve()
            info, x = solver.info, solver.solution.x
        x = np.array(x[:n])
        finite = math.isfinite(x.sum())  # NaN and inf propagate into the sum
        return Raw(x if finite else None, finite and info.status_val == 1, info.status, int(info.iter))


class PersistentOSQP:
    """Native OSQP problems kept alive across steps (the fast default back end).

    The hard level has variables u (n,) and constraint rows ``[A~ (m); I (n); M^{-1} (n)]``, set
    up once with a dense pattern for A~ and M^{-1} and the identity for the torque box, so every
    step is an ``update(Px, q, Ax, l, u)`` plus a warm-started, polished solve. The soft level
    has a second problem of the same kind with the task slack (:class:`_OSQPProblem`), created
    at the first fallback and warm-started from the previous one.

    ``rescue``: a qpsolvers solver (default DAQP, if installed) for the rare solves OSQP leaves
    undecided (maximum iterations, "solved inaccurate"); None to disable. A primal
    infeasibility certificate is final.
    """

    def __init__(self, eps: float = EPS, max_iter: int = 4000, rescue: str | None = "daqp", **settings) -> None:
        import osqp

        eps = as_float(eps, "eps", low=0.0, high=1.0, low_open=True, unit=" (OSQP's absolute and relative tolerance)")
        max_iter = as_int(max_iter, "max_iter", 1, 10**7)

        valid = sorted(k for k in dir(osqp.ext_builtin.OSQPSettings()) if not k.startswith("_"))
        for key in settings:
            if key not in valid:
                raise UnknownNameError("OSQP setting", key, ["eps", "rescue", *valid])
        self.settings = dict(
            eps_abs=eps, eps_rel=eps, polishing=True, warm_starting=True, verbose=False, max_iter=max_iter,
            adaptive_rho_interval=25, polish_refine_iter=10, check_termination=5,  # fixed rho interval: deterministic
        )  # fmt: skip
        self.settings.update(settings)
        self._problems: dict = {}
        self.rescue = None
        if rescue is not None:
            try:
                self.rescue = QpsolversBackend(rescue)
            except SolverUnavailableError:
                pass  # no safety net: an undecided OSQP solve moves on to the next level

    def solve(self, data: QPData, level: str) -> Raw:
        m, n = data.At.shape
        slack = level != HARD
        prob = self._problems.get(slack)
        if prob is None or (prob.n, prob.m) != (n, m):
            prob = self._problems[slack] = _OSQPProblem(n, m, slack, self.settings)
        raw = prob.solve(data, soft_weight(data) if slack else 0.0)
        if raw.ok or raw.status == "primal infeasible" or self.rescue is None:
            return raw
        # undecided (maximum iterations, inaccurate): ADMM can stall on these degenerate small
        # problems, an active-set solver settles them exactly; this runs in rare steps only
        saved = self.rescue.solve(data, level)
        return saved._replace(status=f"osqp {raw.status}; {self.rescue.solver} {saved.status}")


class QpsolversBackend:
    """Any solver through ``qpsolvers.solve_problem(..., solver=name)``, rebuilt at every call."""

    def __init__(self, solver: str, **settings) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise SolverUnavailableError(solver, qpsolvers.available_solvers)
        self.solver = solver
        self.settings = settings
        if solver == "osqp" and not settings:
            self.settings = dict(eps_abs=EPS, eps_rel=EPS, polishing=True)

    def solve(self, data: QPData, level: str) -> Raw:
        r"""The same problems as :class:`PersistentOSQP`: at the soft level in ``z = (u, s)``
        with ``A~ u - s = b~`` and the cost ``1/2 u^T N u + q^T u + 1/2 w ||s||^2``."""
        import qpsolvers

        m, n = data.At.shape
        P, q, A, b, lb, ub, C = data.P, data.q, data.At, data.bt, data.lb, data.ub, data.C
        if level != HARD:
            k = m
            P = np.block([[P, np.zeros((n, k))], [np.zeros((k, n)), soft_weight(data) * np.eye(k)]])
            q, A = np.r_[q, np.zeros(k)], np.hstack([A, -np.eye(k)])
            lb, ub, C = np.r_[lb, np.full(k, -np.inf)], np.r_[ub, np.full(k, np.inf)], np.hstack([C, np.zeros((n, k))])
        G, h = np.vstack([C, -C]), np.r_[data.cu, -data.cl]
        return self.run(qpsolvers.Problem(0.5 * (P + P.T), q, G, h, A, b, lb, ub), n)

    def brake(self, data: QPData, weights=None) -> Raw:
        r"""Level ``"brake"`` (:mod:`osc.qp`) in ``z = (u, s)``: the torque within the box whose
        acceleration is nearest the joint rows, ``min ||s||^2 + mu ||M^{-1} u - M^{-1} h||^2``
        s.t. ``cl - s <= M^{-1} u <= cu + s``, ``s >= 0``; always feasible. ``weights`` (n,):
        ``||s||^2`` weighted per joint, ``s^T diag(weights) s`` (level ``"recovering"``)."""
        import qpsolvers

        n = len(data.lb)
        C, mu, eye = data.C, BRAKE_REGULARISATION, np.eye(n)
        W = eye if weights is None else np.diag(weights)
        P = 2.0 * np.block([[mu * (C.T @ C), np.zeros((n, n))], [np.zeros((n, n)), W]])
        q = np.r_[-2.0 * mu * (C.T @ data.Minv_h), np.zeros(n)]
        G, h = np.block([[C, -eye], [-C, -eye]]), np.r_[data.cu, -data.cl]
        lb, ub = np.r_[data.lb, np.zeros(n)], np.r_[data.ub, np.full(n, np.inf)]
        return self.run(qpsolvers.Problem(P, q, G, h, None, None, lb, ub), n)

    def run(self, problem, n: int) -> Raw:
        """Solve a ``qpsolvers.Problem``; the first ``n`` variables are the torques."""
        import qpsolvers

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the status goes into the result instead
            try:
                sol = qpsolvers.solve_problem(problem, solver=self.solver, **self.settings)
            except Exception as exc:  # a solver error on an infeasible problem is a status, not a crash
                return Raw(None, False, f"error: {type(exc).__name__}: {exc}", 0)
        x = None if sol.x is None else np.asarray(sol.x, dtype=float)[:n]
        finite = x is not None and x.shape == (n,) and bool(np.isfinite(x).all())
        ok = finite and bool(sol.found)
        return Raw(x if finite else None, ok, "solved" if ok else "not solved", 0)


_DAQP_STATUS = {1: "solved", 2: "solved (soft)", -1: "primal infeasible", -2: "cycling", -3: "unbounded",
                -4: "iteration limit", -5: "nonconvex", -6: "overdetermined initial active set"}  # fmt: skip
"""DAQP's exit flags as statuses (the infeasible one spelt as OSQP does)."""


class NativeDAQP:
    r"""DAQP (Arnström, Bemporad & Axehill 2022, "A dual active-set solver for embedded quadratic
    programming using recursive LDL^T updates", IEEE Transactions on Automatic Control) called
    directly, without the ``qpsolvers`` layer: an exact active-set solution, warm-started with
    the previous step's active set; ``solver="daqp-native"``.

    The same problems as :class:`PersistentOSQP`: ``z = u`` at the hard level, ``z = (u, s)`` with
    ``A~ u - s = b~`` at the soft level; simple bounds for the torque box, equality rows for the
    task, inequality rows ``cl <= M^{-1} u <= cu``. ``eps``: DAQP's primal tolerance (default
    :data:`DAQP_PRIMAL_TOL`); other settings go to ``daqp.solve``.
    """

    solver = "daqp-native"
    EQUALITY, ACTIVE = 5, 1

    def __init__(self, eps: float | None = None, **settings) -> None:
        import inspect

        import daqp

        valid = [
            k for k in inspect.signature(daqp.solve).parameters if k not in ("H", "f", "A", "bupper", "blower", "sense")
        ]
        for key in settings:
            if key not in valid:
                raise UnknownNameError("DAQP setting", key, ["eps", *valid])
        self._daqp = daqp.solve
        # the inactive rows are met to primal_tol [rad/s^2]: tight, so the state stays in S_D
        self.settings = {"primal_tol": DAQP_PRIMAL_TOL, **settings}
        if eps is not None:
            self.settings["primal_tol"] = float(eps)
        self._work: dict = {}

    def _workspace(self, n: int, m: int, slack: bool) -> dict:
        key = (n, m, slack)
        if key not in self._work:
            k = m if slack else 0
            A = np.zeros((m + n, n + k))
            if slack:
                A[:m, n:] = -np.eye(m)
            bu, bl = np.full(n + k + m + n, _INF), np.full(n + k + m + n, -_INF)
            sense = np.zeros(n + k + m + n, dtype=np.int32)
            sense[n + k : n + k + m] = self.EQUALITY
            self._work[key] = dict(H=np.zeros((n + k, n + k)), f=np.zeros(n + k), A=A, bu=bu, bl=bl, sense=sense, k=k)
        return self._work[key]

    def solve(self, data: QPData, level: str) -> Raw:
        m, n = data.At.shape
        slack = level != HARD
        w = self._workspace(n, m, slack)
        H, f, A, bu, bl, sense, k = w["H"], w["f"], w["A"], w["bu"], w["bl"], w["sense"], w["k"]
        H[:n, :n] = data.P
        f[:n] = data.q
        if slack:
            H[n:, n:] = np.diag(np.full(m, soft_weight(data)))
        A[:m, :n] = data.At
        A[m:, :n] = data.C
        nb = n + k  # simple bounds: the torques (the slacks are free)
        bu[:n], bl[:n] = data.ub, data.lb
        bu[nb : nb + m] = data.bt
        bl[nb : nb + m] = data.bt
        bu[nb + m :], bl[nb + m :] = data.cu, data.cl
        x, _, flag, info = self._daqp(H, f, A, bu, bl, sense, **self.settings)
        # warm start: the next step starts from this step's active inequalities
        lam = info["lam"]
        sense[:] = np.where(lam != 0.0, self.ACTIVE, 0)
        sense[nb : nb + m] = self.EQUALITY
        x = np.array(x[:n])
        ok = flag == 1 and math.isfinite(x.sum())
        if flag != 1:
            sense[:nb] = 0  # an unsuccessful active set is no start
            sense[nb + m :] = 0
        return Raw(x if ok else None, ok, _DAQP_STATUS.get(flag, f"daqp exit flag {flag}"), int(info["iterations"]))


def make_backend(solver: str | None = None, **settings):
    """``None``: :class:`PersistentOSQP`; ``"daqp-native"``: :class:`NativeDAQP`; another name:
    :class:`QpsolversBackend` with that solver."""
    if solver is None:
        return PersistentOSQP(**settings)
    if solver == NativeDAQP.solver:
        return NativeDAQP(**settings)
    if not isinstance(solver, str):
        raise InvalidValueError(f"solver: expected None or a qpsolvers solver name, got {short_repr(solver)}")
    return QpsolversBackend(solver, **settings)


