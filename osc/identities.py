r"""The identities every analytic law must satisfy: Khatib (1987), Hsu, Hauser & Sastry (1989) and
the minimum-torque law as members of the point-wise optimal family (Peters et al. 2008), square-root
invariance, constraint satisfaction, point-wise optimality, null-space purity, resolved velocity
(Whitney 1969; Liegeois 1977; Nakamura & Hanafusa 1986) and the QP form.

Each identity compares the hot-path law (root-free, one ``eigh``) against an independent closed
form built from ``numpy.linalg.pinv``, ``scipy.linalg.sqrtm``, a Cholesky factor, Pinocchio's
``aba`` or MuJoCo's measured acceleration. The oracles live here, not in the laws, and are slow
on purpose.

:data:`IDENTITIES` is a plain registry ``name -> Identity(check, tol, doc)``. A check is
``check(case) -> float``: the residual at one random :class:`Case` (dimensionless relative
errors unless its doc says otherwise), or NaN where the identity's premise does not hold at that
case (the QP form at a state where one of its bounds binds): the case is skipped and counted.
:func:`identity_residuals` takes the worst over the ``n_states`` cases evaluated; ``opspace
validate`` reports it and fails when ``value > tol`` or no case could be evaluated. Adding an
identity is one decorated function::

    @identity("qp_vs_analytic", tol=1e-6, doc="QP with inactive bounds == the analytic law, relative")
    def _qp_vs_analytic(case):
        ...
        return relative(u_qp, u_analytic)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import scipy.linalg

from robots.errors import InvalidValueError, UnknownNameError

from .laws import khatib_classical, pointwise_optimal
from .metrics import NAMED, get_metric
from .velocity import EPS_RATE, LAMBDA_MAX_RATE, damped_least_squares, pseudoinverse_rate, resolved_velocity


@dataclasses.dataclass
class Case:
    """One random test case on ``robot``.

    Attributes:
        robot: :class:`robots.Robot`.
        snap: :class:`robots.Snapshot` at a random state within limits.
        xdd_ref: random desired task acceleration [m/s^2], shape (m,), entries ~ N(0, 1).
        u1: random null-space preference [N m], shape (n,), entries ~ N(0, 5^2).
        N: a random SPD metric, shape (n, n) (for the custom-metric cases).
        rng: ``numpy.random.Generator`` for perturbations.
    """

    robot: object
    snap: object
    xdd_ref: np.ndarray
    u1: np.ndarray
    N: np.ndarray
    rng: np.random.Generator


def make_case(robot, rng) -> Case:
    """A random :class:`Case` from ``rng`` (a seed or ``numpy.random.Generator``).

    The identities hold for the exact (undamped) laws, so states where any metric's law or the
    resolved-velocity law would damp (close to a singularity) are redrawn.
    """
    rng = np.random.default_rng(rng)
    n, m = robot.nv, robot.m
    for _ in range(MAX_DRAWS):
        q, v = robot.random_state(rng)
        snap = robot.kinematics(q, v)
        X = rng.normal(size=(n, n))
        case = Case(robot, snap, rng.normal(size=m), 5.0 * rng.normal(size=n), X @ X.T + n * np.eye(n), rng)
        laws = [pointwise_optimal(snap, case.xdd_ref, metric_arg(case, k)) for k in METRICS]
        if all(c.damping == 0.0 for c in laws) and resolved_velocity(snap, np.zeros(m)).damping == 0.0:
            return case
    rank = np.linalg.matrix_rank(robot.kinematics(robot.q_home).J)
    raise InvalidValueError(
        f"{robot.name}: no state away from a singularity in {MAX_DRAWS} random draws: expected a task "
        f"Jacobian of full row rank {m} somewhere, rank {rank} at home (task rows {robot.task_rows}: "
        "choose rows the arm can move, e.g. 0,1 for an arm in the x-y plane)"
    )


MAX_DRAWS = 1000
"""Random states :func:`make_case` draws before it concludes the task is singular everywhere."""


@dataclasses.dataclass(frozen=True)
class Identity:
    """A registered identity: ``check(case) -> residual`` must stay ``<= tol``."""

    check: Callable[[Case], float]
    tol: float
    doc: str


IDENTITIES: dict[str, Identity] = {}
"""Registry of the identities (name -> :class:`Identity`)."""


def identity(name: str, tol: float, doc: str):
    """Decorator registering ``check(case) -> float`` as identity ``name`` with tolerance ``tol``."""

    def register(check):
        IDENTITIES[name] = Identity(check, tol, doc)
        return check

    return register


def relative(a, b) -> float:
    """``||a - b|| / max(||b||, 1e-300)`` (Euclidean / Frobenius)."""
    return float(np.linalg.norm(np.asarray(a) - b) / max(np.linalg.norm(b), 1e-300))


# ---- oracles (independent closed forms; slow on purpose) -----------------------------------


def task_matrices(case: Case):
    """``(A~, b~) = (J M^-1, xdd_ref - Jdot v + J M^-1 h)`` by explicit ``inv(M)``."""
    s = case.snap
    Minv = np.linalg.inv(s.M)
    At = s.J @ Minv
    return At, case.xdd_ref - s.Jdot_v + At @ s.h


def law_with_root(At, bt, Ninv_half, u1) -> np.ndarray:
    r"""``u = u1 + R (A~ R)^+ (b~ - A~ u1)`` for a factor ``R R^T = N^{-1}``."""
    return u1 + Ninv_half @ np.linalg.pinv(At @ Ninv_half) @ (bt - At @ u1)


def metric_matrix(case: Case, metric) -> np.ndarray:
    """N as a matrix: a named metric's, or ``case.N`` for ``"custom"``."""
    return case.N if metric == "custom" else get_metric(metric).matrix(case.snap)


def metric_arg(case: Case, metric):
    """What :func:`pointwise_optimal` takes for ``metric`` (``case.N`` for ``"custom"``)."""
    return case.N if metric == "custom" else metric


METRICS = (*NAMED, "custom")
"""Metrics every metric-wise identity runs over."""


# ---- checks 1-7 -----------------------------------------------------------------------------


@identity("khatib_equivalence", 1e-10, "general law, N = M^-1 == Khatib's classical form (relative)")
def _khatib(case: Case) -> float:
    u = pointwise_optimal(case.snap, case.xdd_ref, "khatib", case.u1).u
    return relative(u, khatib_classical(case.snap, case.xdd_ref, case.u1))


@identity("hsu_equivalence", 1e-10, "N = M^-2, u1 = M qdd0 + h == M[J^+(xdd-Jdv) + (I-J^+J)qdd0] + h")
def _hsu(case: Case) -> float:
    s = case.snap
    qdd0 = case.u1  # any joint acceleration [rad/s^2] serves as the posture acceleration
    Jp = np.linalg.pinv(s.J)
    oracle = s.M @ (Jp @ (case.xdd_ref - s.Jdot_v) + (np.eye(len(s.q)) - Jp @ s.J) @ qdd0) + s.h
    return relative(pointwise_optimal(s, case.xdd_ref, "resolved_acceleration", s.M @ qdd0 + s.h).u, oracle)


@identity("min_torque_equivalence", 1e-10, "N = I == (JM^-1)^+ b~ + (I - (JM^-1)^+ JM^-1) u1")
def _min_torque(case: Case) -> float:
    At, bt = task_matrices(case)
    P = np.linalg.pinv(At)
    oracle = P @ bt + (np.eye(len(case.u1)) - P @ At) @ case.u1
    return relative(pointwise_optimal(case.snap, case.xdd_ref, "min_torque", case.u1).u, oracle)


@identity("sqrt_invariance", 1e-10, "sqrtm(N)^-1, chol(N^-1) and root-free forms agree, every metric")
def _sqrt_invariance(case: Case) -> float:
    At, bt = task_matrices(case)
    worst = 0.0
    for metric in METRICS:
        # the roots of N^-1 in closed form (M^2, M, I; a custom N is well conditioned): inverting an
        # N = M^-2 of cond(M)^2 ~ 1e8 (a 7-DoF arm with a light wrist) would lose 8 digits in the oracle
        Ninv = np.linalg.inv(case.N) if metric == "custom" else get_metric(metric).inv_times(case.snap, np.eye(len(case.u1)))
        root_free = pointwise_optimal(case.snap, case.xdd_ref, metric_arg(case, metric), case.u1).u
        via_sqrtm = law_with_root(At, bt, np.real(scipy.linalg.sqrtm(Ninv)), case.u1)
        via_chol = law_with_root(At, bt, np.linalg.cholesky(Ninv), case.u1)
        worst = max(worst, relative(via_sqrtm, root_free), relative(via_chol, root_free))
    return worst


@identity("constraint_aba", 1e-9, "||J aba(q, v, u) + Jdot v - xdd_ref|| [m/s^2], every metric")
def _constraint_aba(case: Case) -> float:
    r, s = case.robot, case.snap
    worst = 0.0
    for metric in METRICS:
        u = pointwise_optimal(s, case.xdd_ref, metric_arg(case, metric), case.u1).u
        qdd = pin.aba(r.model, r.model.createData(), s.q, s.v, u)
        worst = max(worst, float(np.linalg.norm(s.J @ qdd + s.Jdot_v - case.xdd_ref)))
    return worst


@identity("constraint_mujoco", 1e-6, "MuJoCo's measured J qacc + Jdot v == xdd_ref (relative), every metric")
def _constraint_mujoco(case: Case) -> float:
    from robots.simulation import Simulation

    s = case.snap
    sim = Simulation(case.robot)
    worst = 0.0
    for metric in METRICS:
        u = pointwise_optimal(s, case.xdd_ref, metric_arg(case, metric), case.u1).u
        sim.reset(s.q, s.v)
        sim.step(u)
        worst = max(worst, relative(s.J @ sim.qacc + s.Jdot_v, case.xdd_ref))
    return worst


@identity("pointwise_optimality", 1e-10, "cost(u* + d) >= cost(u*) for random d in ker(J M^-1) (relative)")
def _optimality(case: Case) -> float:
    r"""Worst relative decrease of ``(u - u1)^T N (u - u1)`` over 20 random null-space ``d``
    scaled like ``u* - u1``; also the first-order term ``2 d^T N (u* - u1)``, which must vanish."""
    At, _ = task_matrices(case)
    basis = scipy.linalg.null_space(At)
    worst = 0.0
    for metric in METRICS:
        N = metric_matrix(case, metric)
        e = pointwise_optimal(case.snap, case.xdd_ref, metric_arg(case, metric), case.u1).u - case.u1
        c0 = e @ N @ e
        for _ in range(20):
            d = basis @ case.rng.normal(size=basis.shape[1])
            d *= np.linalg.norm(e) / np.linalg.norm(d)
            decrease = c0 - (e + d) @ N @ (e + d)
            first_order = abs(2 * d @ N @ e) / max(np.sqrt(c0 * (d @ N @ d)), 1e-300)
            worst = max(worst, decrease / c0, first_order)
    return worst


@identity("nullspace_purity", 1e-10, "||J M^-1 u_ns|| / (||J M^-1|| (||u_ns|| + ||u_a|| + ||u_b||)), projected u1, every metric")
def _purity(case: Case) -> float:
    """``u_ns = u_a - u_b``, the law with ``u1`` minus the law without: the projected ``u1`` term.

    Normalised by the operands too: a difference carries their round-off, so where ``u1`` barely
    moves the law (``||u_ns||`` 4e-7 of ``||u_a||`` on planar3, seed 11807750) the ratio to
    ``||u_ns||`` alone measures the subtraction's round-off (1.2e-10), not the law's purity.
    """
    At, _ = task_matrices(case)
    s, worst, scale = case.snap, 0.0, np.linalg.norm(At, 2)
    for metric in METRICS:
        N = metric_arg(case, metric)
        u_a, u_b = pointwise_optimal(s, case.xdd_ref, N, case.u1).u, pointwise_optimal(s, case.xdd_ref, N).u
        size = np.linalg.norm(u_a - u_b) + np.linalg.norm(u_a) + np.linalg.norm(u_b)
        worst = max(worst, float(np.linalg.norm(At @ (u_a - u_b)) / max(scale * size, 1e-300)))
    return worst


# ---- resolved velocity (Whitney 1969; Liegeois 1977; Nakamura & Hanafusa 1986) ---------------


def _rate_case(case: Case):
    """A random task velocity [m/s] and null-space velocity [rad/s] for the rate identities."""
    return case.rng.normal(size=case.robot.m), case.rng.normal(size=case.robot.nv)


@identity("rmrc_pseudoinverse", 1e-10, "W = I law (undamped) == J^+ xd + (I - J^+ J) qd0 (relative)")
def _rmrc_pinv(case: Case) -> float:
    xd, qd0 = _rate_case(case)
    J = case.snap.J
    Jp = np.linalg.pinv(J)
    oracle = Jp @ xd + (np.eye(len(qd0)) - Jp @ J) @ qd0
    return relative(resolved_velocity(case.snap, xd, "identity", qd0, damping=0.0).qd, oracle)


@identity("rmrc_inertia_weighted", 1e-10, "W = M law (undamped) == Jbar xd + (I - Jbar J) qd0 (relative)")
def _rmrc_inertia(case: Case) -> float:
    xd, qd0 = _rate_case(case)
    s = case.snap
    Minv = np.linalg.inv(s.M)
    Jbar = Minv @ s.J.T @ np.linalg.inv(s.J @ Minv @ s.J.T)
    oracle = Jbar @ xd + (np.eye(len(qd0)) - Jbar @ s.J) @ qd0
    return relative(resolved_velocity(s, xd, "inertia", qd0, damping=0.0).qd, oracle)


@identity("dls_zero_damping", 1e-10, "DLS with lambda = 0 == J^+ xd away from singularities (relative)")
def _dls_zero(case: Case) -> float:
    xd, _ = _rate_case(case)
    return relative(damped_least_squares(case.snap.J, xd, 0.0).qd, np.linalg.pinv(case.snap.J) @ xd)


@identity("dls_bounded", 1.0, "variable-damping ||qd|| * 2 lambda_max / ||xd|| at a rank-deficient J")
def _dls_bounded(case: Case) -> float:
    """The robot's J with its smallest singular value set to 1e-12 (an exact singularity); the
    DLS bound ``||qd|| <= ||xd|| / (2 lambda)`` must hold, so the ratio is <= 1."""
    xd, _ = _rate_case(case)
    U, sig, Vt = np.linalg.svd(case.snap.J, full_matrices=False)
    sig[-1] = 1e-12
    J = (U * sig) @ Vt
    xd = xd + 10 * U[:, -1]  # push hard along the lost direction
    cmd = pseudoinverse_rate(J, xd)
    if cmd.damping < LAMBDA_MAX_RATE**2 * (1 - (1e-12 / EPS_RATE) ** 2) * (1 - 1e-12):
        return np.inf  # the variable damping did not engage
    return float(np.linalg.norm(cmd.qd) * 2 * LAMBDA_MAX_RATE / np.linalg.norm(xd))


@identity("qp_vs_analytic", 1e-6, "QP law (exact active-set DAQP), bounds inactive == the analytic law, 3 metrics")
def _qp_vs_analytic(case: Case) -> float:
    from .qp import analytic_agreement  # keep this module light: osc.qp pulls in the solvers

    # the formulation, solved exactly; the persistent OSQP back end's own accuracy depends on
    # cond(N) (1e-3 relative under N = M^-2 on the xArm7, cond(M) ~ 1e4): opspace validate
    # reports it beside the identities
    return analytic_agreement(case.snap, case.xdd_ref, case.u1, solver="daqp-native")


def identity_residuals(robot, n_states: int = 20, seed=0, names=None) -> dict:
    """The worst residual of each identity over ``n_states`` random cases.

    Args:
        robot: :class:`robots.Robot`.
        n_states: random states (>= 1).
        seed: int or ``numpy.random.Generator``.
        names: identities to run (default all of :data:`IDENTITIES`).

    Returns:
        ``{name: {"value": worst residual (None if no case was evaluated), "tol": tolerance,
        "ok": value <= tol, "skipped": cases where the identity's premise did not hold}}``.
    """
    if n_states < 1:
        raise InvalidValueError(f"n_states: expected >= 1, got {n_states}")
    names = list(IDENTITIES) if names is None else list(names)
    unknown = [n for n in names if n not in IDENTITIES]
    if unknown:
        raise UnknownNameError("identity", unknown[0], IDENTITIES)
    rng = np.random.default_rng(seed)
    cases = [make_case(robot, rng) for _ in range(n_states)]
    out = {}
    for name in names:
        ident = IDENTITIES[name]
        values = np.array([ident.check(c) for c in cases], dtype=float)
        done = values[~np.isnan(values)]
        value = float(done.max()) if done.size else None
        ok = value is not None and value <= ident.tol
        out[name] = {"value": value, "tol": ident.tol, "ok": bool(ok), "skipped": int(values.size - done.size)}
    return out
