r"""The QP operational-space law (:mod:`osc.qp`): its limits, its command and the law itself.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from robots.checks import as_array, as_vector, expect_type, readonly
from robots.errors import InvalidValueError, NonFiniteError, ShapeError, short_repr
from robots.robot import Robot, Snapshot

from ..controller import ROBOT_EXPECTED, SNAPSHOT_EXPECTED
from ..laws import solve_constrained, task_terms
from ..metrics import get_metric
from ..tasks import Task
from .backends import QpsolversBackend, make_backend
from .problem import BRAKE, CLIPPED, HARD, RECOVERING, SOFT, QPData, Raw
from .viability import ACCEPT_TOL, DECEL_FRACTION, POSITION_MARGIN, _Viability, braking_deceleration, max_deceleration

ACTIVE_TOL = 1e-7
"""A bound is reported active within this relative distance of it."""

SPEED_MARGIN = 1e-3
"""... and below ``(1 - SPEED_MARGIN) v_max`` (dimensionless)."""

VIOLATION_RTOL = 1e-9
"""A speed counts as over its limit beyond ``v_max (1 + VIOLATION_RTOL)``: the bound holds to the
solver's round-off, not to the last bit."""

RECOVERY_WEIGHT = 1e4
"""Weight of the rows of the joints still inside the viable set against those outside it at level
``"recovering"`` (dimensionless): the joints outside brake as hard as the torque box allows once
the joints inside keep their rows (else braking one joint whips its neighbours out of theirs)."""


class QPLimits(NamedTuple):
    """The bounds of the QP law.

    Attributes:
        u_lo, u_hi: torque bounds [N m], shape (n,), ``u_lo < u_hi``.
        q_min, q_max: joint position limits [rad], shape (n,), ``q_min <= q_max`` (infinite for
            an unlimited joint).
        v_max: joint speed limits [rad/s], shape (n,), > 0.
        dt: control period [s] (the step the acceleration is held for), finite > 0; equal to
            the simulation's step for the guarantee of :mod:`osc.qp.viability`.
        horizon_steps: integer k >= 1; the acceleration bounds look ``T = k dt`` ahead.
        decel_fraction: share (0, 1] of the deceleration meeting condition (C) used as ``D``.
        decel: braking deceleration ``D`` [rad/s^2], shape (n,), > 0, constant over a run; None:
            computed at the first state the law sees (:func:`max_deceleration`).

    Sequences are accepted; :meth:`checked` (which :class:`QPLaw` applies) validates every
    field and returns float arrays.
    """

    u_lo: np.ndarray
    u_hi: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    dt: float = 1e-3
    horizon_steps: int = 1
    decel_fraction: float = DECEL_FRACTION
    decel: np.ndarray | None = None

    @classmethod
    def from_robot(
        cls,
        robot,
        torque_limit_scale: float = 1.0,
        dt: float = 1e-3,
        horizon_steps: int = 1,
        decel_fraction: float = DECEL_FRACTION,
        seed: int = 0,
    ) -> QPLimits:
        """The robot's limits, torque limits scaled by ``torque_limit_scale`` (> 0, dimensionless),
        with ``decel`` from :func:`braking_deceleration` (``seed`` of its samples)."""
        expect_type(robot, Robot, "robot", ROBOT_EXPECTED)
        _positive("torque_limit_scale", torque_limit_scale)
        u = torque_limit_scale * np.asarray(robot.u_max, dtype=float)
        limits = cls(-u, u.copy(), robot.q_min.copy(), robot.q_max.copy(), robot.v_max.copy(), dt, horizon_steps,
                     decel_fraction).checked()  # fmt: skip
        D = braking_deceleration(robot, limits.u_lo, limits.u_hi, limits.v_max, limits.decel_fraction, seed=seed)
        return limits._replace(decel=D)

    def checked(self) -> QPLimits:
        """These limits validated (raises :class:`InvalidValueError`, :class:`ShapeError`,
        :class:`NonFiniteError` saying what is expected), as float64 arrays."""
        try:
            u_lo = np.array(self.u_lo, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"limits.u_lo: expected a real vector [N m], got {short_repr(self.u_lo)}") from exc
        if u_lo.ndim != 1 or len(u_lo) == 0:
            raise ShapeError(f"limits.u_lo: expected shape (n,) with n >= 1, got {u_lo.shape}")
        n = len(u_lo)
        u_lo, u_hi, v_max = (as_array(getattr(self, k), (n,), f"limits.{k}") for k in ("u_lo", "u_hi", "v_max"))
        q_min, q_max = (_limit_vector(getattr(self, k), n, f"limits.{k}") for k in ("q_min", "q_max"))
        for label, bad, want in (
            ("u_lo < u_hi", ~(u_lo < u_hi), "torque bounds"),
            ("q_min <= q_max", ~(q_min <= q_max), "position limits"),
            ("v_max > 0", ~(v_max > 0), "speed limits"),
        ):
            if bad.any():
                raise InvalidValueError(
                    f"limits: expected {label} ({want}), violated at joints {np.flatnonzero(bad).tolist()}"
                )
        dt = _positive("limits.dt", self.dt)
        k = self.horizon_steps
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InvalidValueError(f"limits.horizon_steps: expected an integer >= 1, got {short_repr(k)}")
        frac = self.decel_fraction
        if not (_is_real(frac) and math.isfinite(frac) and 0 < frac <= 1):
            raise InvalidValueError(f"limits.decel_fraction: expected a real value in (0, 1], got {short_repr(frac)}")
        decel = self.decel
        if decel is not None:
            decel = as_array(decel, (n,), "limits.decel")
            if np.any(decel <= 0):
                raise InvalidValueError(f"limits.decel: expected values > 0 rad/s^2, got {decel.tolist()}")
        arrays = (u_lo, u_hi, q_min, q_max, v_max) + (() if decel is None else (decel,))
        for arr in arrays:  # the law caches what it derives from them
            readonly(arr)
        return QPLimits(u_lo, u_hi, q_min, q_max, v_max, dt, int(k), float(frac), decel)


def _is_real(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def _positive(label: str, x) -> float:
    if not (_is_real(x) and math.isfinite(x) and x > 0):
        raise InvalidValueError(f"{label}: expected a finite real value > 0, got {short_repr(x)}")
    return float(x)


def _limit_vector(x, n: int, label: str) -> np.ndarray:
    """A position-limit vector: real, shape (n,), never NaN (infinite for an unlimited joint)."""
    arr = np.array(x, dtype=np.float64) if not isinstance(x, np.ndarray) else x.astype(np.float64)
    if arr.shape != (n,):
        raise ShapeError(f"{label}: expected shape ({n},), got {arr.shape}")
    if np.isnan(arr).any():
        raise NonFiniteError(f"{label}: expected no NaN, got NaN at {np.flatnonzero(np.isnan(arr)).tolist()}")
    return arr


class QPCommand(NamedTuple):
    """A QP motor command and its diagnostics (``residual`` NaN, ``active_torque``,
    ``active_joint``, ``qdd`` and ``viable`` None -- not checked -- from a law built with
    ``diagnostics=False``).

    Attributes:
        u: joint torques [N m], shape (n,), always finite and within the torque bounds.
        residual: task residual ``||A~ u - b~||`` [m/s^2] (solver tolerance at level "hard").
        fallback: True when the hard task could not be met (level is not "hard").
        level: ``"hard"``, ``"soft"``, ``"brake"``, ``"recovering"`` or ``"clipped"``.
        active_torque: bool, shape (n,): torque bound active.
        active_joint: bool, shape (n,): joint acceleration bound (position/velocity limit)
            active; at levels "brake" and "clipped", violated.
        qdd: predicted joint acceleration ``M^{-1}(u - h)`` [rad/s^2], shape (n,).
        status: solver status of the accepted solve (e.g. ``"solved"``), followed by
            ``"; limits not certified: ..."`` with the joints and the reason when not ``viable``.
        iterations: solver iterations of the accepted solve (0 when not reported).
        solve_time: wall time of all solves of this step [s].
        viable: the state was in the viable set ``S_D`` and ``qdd`` meets the joint rows: the
            position and speed limits hold at the next step and can be held from there.
    """

    u: np.ndarray
    residual: float
    fallback: bool
    level: str
    active_torque: np.ndarray
    active_joint: np.ndarray
    qdd: np.ndarray
    status: str
    iterations: int
    solve_time: float
    viable: bool = True

class QPLaw:
    r"""The QP operational-space law with one back end kept across steps.

    Args:
        limits: :class:`QPLimits` (e.g. ``QPLimits.from_robot(robot, torque_limit_scale=0.5)``).
        metric: as in :func:`osc.laws.pointwise_optimal`.
        solver: None for the persistent native OSQP, or a qpsolvers solver name (``"daqp"``,
            ``"osqp"``, ...); a missing one raises :class:`SolverUnavailableError`.
        torque_limit_scale: recorded in :meth:`summary` (the scale the limits were built with).
        diagnostics: compute the command's residual, active sets, ``qdd`` and viability (about a
            tenth of the step); False returns ``u``, ``level`` and the solver's status alone
            (the others NaN / None: the limits are not certified) for a loop that reads only the
            torque.
        **settings: solver settings (persistent OSQP: ``eps``, ``max_iter`` or OSQP settings).
    """

    def __init__(
        self,
        limits: QPLimits,
        metric="khatib",
        solver: str | None = None,
        torque_limit_scale: float | None = None,
        diagnostics: bool = True,
        **settings,
    ) -> None:
        if not isinstance(limits, QPLimits):
            raise InvalidValueError(f"limits: expected a QPLimits, got {type(limits).__name__}")
        self.limits = limits = limits.checked()
        self._u_mid = 0.5 * (limits.u_hi + limits.u_lo)
        self._u_half_in = (0.5 - ACTIVE_TOL) * (limits.u_hi - limits.u_lo)
        pm = np.minimum(POSITION_MARGIN, 0.25 * (limits.q_max - limits.q_min))
        self._joint_limits = (limits.q_min + pm, limits.q_max - pm, (1.0 - SPEED_MARGIN) * limits.v_max)
        self._decel = limits.decel
        self._bounds = None
        self.metric = get_metric(metric)
        self.backend = make_backend(solver, **settings)
        self._braker = None
        self.torque_limit_scale = torque_limit_scale
        if not isinstance(diagnostics, bool):
            raise InvalidValueError(f"diagnostics: expected True or False, got {short_repr(diagnostics)}")
        self.diagnostics = diagnostics
        self.reset()

    @property
    def decel(self) -> np.ndarray | None:
        """The braking deceleration ``D`` [rad/s^2], shape (n,), in use (None before the first
        step when the limits gave none)."""
        return self._decel

    def data(self, snap, xdd_ref, u1, A=None, Adot_v=None) -> QPData:
        """The :class:`QPData` at ``snap`` for ``xdd_ref`` [m/s^2] (m,) and ``u1`` [N m] (n,);
        ``A``, ``Adot_v``: another task as in :func:`osc.laws.task_terms`."""
        lim = self.limits
        At, bt = task_terms(snap, xdd_ref, A, Adot_v)
        N = self.metric.matrix(snap)
        if self._bounds is None:  # fixed once: a D that changes while braking breaks the invariance
            if self._decel is None:
                self._decel = max_deceleration(snap, lim.u_lo, lim.u_hi, lim.decel_fraction)
            self._bounds = _Viability(*self._joint_limits, self._decel, lim.dt * lim.horizon_steps)
        a_lo, a_hi, inside = self._bounds(snap.q, snap.v)
        Minv_h = snap.Minv @ snap.h
        # cost (u - u1)^T N (u - u1) == 2 (1/2 u^T N u - (N u1)^T u) + const: same minimiser
        return QPData(N, -(N @ u1), At, bt, lim.u_lo, lim.u_hi, snap.Minv, a_lo + Minv_h, a_hi + Minv_h, a_lo, a_hi,
                      Minv_h, inside)  # fmt: skip

    @staticmethod
    def _meets_bounds(x, data: QPData, level: str) -> bool:
        """An inexact soft solution (max iterations, "solved inaccurate") is still used if it
        meets the torque box to :data:`ACCEPT_TOL` [N m] and the joint rows to ACCEPT_TOL
        [rad/s^2]: within the speed and position margins the bounds carry."""
        ok = np.all(x >= data.lb - ACCEPT_TOL) and np.all(x <= data.ub + ACCEPT_TOL)
        if level == SOFT:
            Cx = data.C @ x
            ok = ok and np.all(Cx >= data.cl - ACCEPT_TOL) and np.all(Cx <= data.cu + ACCEPT_TOL)
        return bool(ok)

    def __call__(self, snap, task, xdd_ref, u1=None, target=None) -> QPCommand:
        """The :class:`QPCommand` at ``snap`` (:class:`robots.Snapshot`) for ``task`` (None: the
        snapshot's default task) and ``xdd_ref`` [m/s^2], shape (m,), with posture ``u1`` [N m],
        shape (n,) (zero if omitted): the law protocol of :mod:`osc.laws`."""
        if task is not None and not isinstance(task, Task):
            expect_type(task, Task, "task", "an osc task (osc.get_task) or None")
        cmd = self._solve(snap, xdd_ref, u1, *((None, None) if task is None else task.constraint(snap)))
        self._steps += 1
        self._fallbacks += cmd.fallback
        self._max_residual = max(self._max_residual, cmd.residual)
        return cmd

    def reset(self) -> None:
        """Zero the counters of :meth:`summary`."""
        self._steps = self._fallbacks = 0
        self._max_residual = 0.0

    def summary(self) -> dict:
        """Counts since :meth:`reset`, JSON-ready: ``qp_fallback_steps`` (steps where the hard
        task was infeasible), ``qp_max_residual`` [m/s^2], ``qp_steps``, ``torque_limit_scale``
        (``u_hi`` over the robot's limits, when the limits came from :meth:`QPLimits.from_robot`)."""
        residual = self._max_residual if self.diagnostics else None
        out = {"qp_fallback_steps": self._fallbacks, "qp_max_residual": residual, "qp_steps": self._steps}
        if self.torque_limit_scale is not None:
            out["torque_limit_scale"] = self.torque_limit_scale
        return out

    def _solve(self, snap, xdd_ref, u1, A, Adot_v) -> QPCommand:
        if type(snap) is not Snapshot:
            expect_type(snap, Snapshot, "snap", SNAPSHOT_EXPECTED)
        n = len(snap.q)
        if n != len(self.limits.u_lo):
            raise InvalidValueError(f"snapshot: expected {len(self.limits.u_lo)} joints (the limits'), got {n}")
        u1 = np.zeros(n) if u1 is None else as_vector(u1, n, "u1")
        data = self.data(snap, xdd_ref, u1, A, Adot_v)
        t0 = time.perf_counter()
        raw = None
        if not data.inside.all():  # outside the viable set: the theorem's premise is lost
            level, raw = RECOVERING, self._recover(snap, data)
        else:
            for level in (HARD, SOFT):
                raw = self.backend.solve(data, level)
                if raw.ok or (level == SOFT and raw.x is not None and self._meets_bounds(raw.x, data, level)):
                    break
            else:  # no torque within the box meets the joint rows (or no solver says so): brake
                level, raw = BRAKE, self._brake(data, raw.status)
        if raw.x is not None:  # the clip removes solver-tolerance overshoot only
            u = np.minimum(np.maximum(raw.x, data.lb), data.ub)
            status, iters = raw.status, raw.iterations
        else:
            level = CLIPPED
            a_star = np.clip(0.0, data.a_lo, data.a_hi)  # the admissible acceleration nearest 0
            u = np.clip(snap.M @ a_star + snap.h, data.lb, data.ub)
            status, iters = f"all QP levels failed (last: {raw.status})", raw.iterations
        solve_time = time.perf_counter() - t0
        if not self.diagnostics:
            return QPCommand(u, math.nan, level != HARD, level, None, None, None, status, iters, solve_time, None)
        r = data.At @ u - data.bt
        qdd = data.C @ u - data.Minv_h  # M^-1 (u - h)
        # active: within ACTIVE_TOL of the bound, relative to the torque range / to 1 + |qdd|
        active_u = np.abs(u - self._u_mid) >= self._u_half_in
        gap = np.minimum(qdd - data.a_lo, data.a_hi - qdd)  # >= 0 inside the joint bounds
        tol = np.abs(qdd) * ACTIVE_TOL + ACTIVE_TOL
        # at the levels that could not keep the joint rows, report the violated ones instead
        active_j = gap <= tol if level in (HARD, SOFT) else gap < -tol
        viable = bool(data.inside.all()) and float(gap.min()) >= -ACCEPT_TOL
        if not viable:
            status = f"{status}; limits not certified: {_uncertified(data.inside, gap >= -ACCEPT_TOL)}"
        residual = math.sqrt(r.dot(r))
        return QPCommand(u, residual, level != HARD, level, active_u, active_j, qdd, status, iters, solve_time, viable)

    def _slack_backend(self) -> QpsolversBackend:
        if self._braker is None:
            import qpsolvers

            self._braker = QpsolversBackend("daqp" if "daqp" in qpsolvers.available_solvers else "osqp")
        return self._braker

    def _brake(self, data: QPData, why: str) -> Raw:
        """Level ``"brake"`` through qpsolvers (DAQP if installed, else OSQP): rare steps only."""
        raw = self._slack_backend().brake(data)
        return raw._replace(status=f"brake ({self._braker.solver} {raw.status}) after soft: {why}")

    def _recover(self, snap, data: QPData) -> Raw:
        """Level ``"recovering"`` (:mod:`osc.qp`): the joints outside ``S_D`` get the rows of
        :meth:`~osc.qp.viability._Viability.recovery`, weighted 1 against :data:`RECOVERY_WEIGHT` for the others,
        in the slack QP of level ``"brake"``; the task is dropped."""
        out = ~data.inside
        r_lo, r_hi = self._bounds.recovery(snap.q, snap.v)
        held = np.clip(0.0, data.a_lo, data.a_hi)  # the joints inside keep their speeds if they can
        a_lo, a_hi = np.where(out, r_lo, held), np.where(out, r_hi, held)
        rows = data._replace(cl=a_lo + data.Minv_h, cu=a_hi + data.Minv_h)
        raw = self._slack_backend().brake(rows, np.where(out, 1.0, RECOVERY_WEIGHT))
        past = (snap.q > self._joint_limits[1]) | (snap.q < self._joint_limits[0])
        what = [f"joints {np.flatnonzero(m).tolist()} {why}" for m, why in
                ((out & ~past, "braking"), (out & past, "past a limit, driven back")) if m.any()]  # fmt: skip
        return raw._replace(status=f"recovering ({self._braker.solver} {raw.status}): {', '.join(what)}")


def _uncertified(inside, met) -> str:
    """Which joints lost the certificate, and why (for :attr:`QPCommand.status`)."""
    parts = []
    if not inside.all():
        parts.append(f"joints {np.flatnonzero(~inside).tolist()} outside the viable set (cannot stop braking at D)")
    if not met.all():
        parts.append(f"no torque within the bounds meets the joint bounds of joints {np.flatnonzero(~met).tolist()}")
    return "; ".join(parts)


def qp_law(robot, metric="khatib", torque_limit_scale: float = 1.0, dt: float = 1e-3, solver=None, **settings):
    """:class:`QPLaw` with ``QPLimits.from_robot(robot, torque_limit_scale, dt)``: the QP law
    of a robot's own limits (torque bounds ``torque_limit_scale * u_max`` [N m])."""
    limits = QPLimits.from_robot(robot, torque_limit_scale, dt)
    return QPLaw(limits, metric, solver, torque_limit_scale=torque_limit_scale, **settings)


def analytic_agreement(
    snap, xdd_ref, u1, metrics=("khatib", "resolved_acceleration", "min_torque"), solver=None
) -> float:
    r"""The worst relative difference ``||u_QP - u*|| / ||u*||`` over ``metrics`` between the QP
    law (bounds that cannot bind; persistent OSQP at ``eps = 1e-9`` unless ``solver`` names a
    qpsolvers solver) and the analytic point-wise optimal law (Peters et al. 2008), undamped (the QP solves
    the exact problem; near a singularity the analytic law's damping would differ on purpose).

    NaN when a bound is active or the QP falls back: the premise of the agreement does not hold
    there (the identity of :mod:`osc.identities` skips and counts such states).
    """
    limits = QPLimits(-1e6 * np.ones(len(snap.q)), 1e6 * np.ones(len(snap.q)), *_far_joint_limits(snap))
    settings = {"eps": 1e-9} if solver is None else {}
    At, bt = task_terms(snap, xdd_ref)
    worst = 0.0
    for metric in metrics:
        cmd = QPLaw(limits, metric, solver, **settings)(snap, None, xdd_ref, u1)
        if cmd.fallback or cmd.active_torque.any() or cmd.active_joint.any():
            return math.nan
        ref = solve_constrained(At, bt, get_metric(metric).inv_times(snap, At.T), u1, lam2=0.0).u
        worst = max(worst, float(np.linalg.norm(cmd.u - ref) / max(np.linalg.norm(ref), 1e-300)))
    return worst


def _far_joint_limits(snap):
    """Joint limits 1000 rad and 10^4 rad/s away from ``snap``: bounds that bind only for an
    acceleration of order 10^7 rad/s^2 (a light arm under a random posture torque reaches 10^5)."""
    q, v = np.asarray(snap.q), np.asarray(snap.v)
    return q - 1e3, q + 1e3, np.abs(v) + 1e4
