r"""QP operational-space control with torque, joint-position and joint-velocity limits
(the point-wise optimal law of Peters et al. 2008 as a QP with the limits inside).

The point-wise optimal problem of :mod:`osc.laws` with the limits inside it:

.. math::

    \min_u\ (u - u_1)^T N (u - u_1)\quad\text{s.t.}\quad
    \tilde A u = \tilde b,\quad u_{lo} \le u \le u_{hi},\quad
    a_{lo} \le M^{-1}(u - h) \le a_{hi}

with ``A~ = J M^{-1}`` and ``b~ = xdd_ref - Jdot v + J M^{-1} h`` from :func:`osc.laws.task_terms`
and N from :mod:`osc.metrics`. Without an active bound the minimiser is the analytic law (2.3),
so this law *is* the analytic law until a limit binds.


Fallbacks (never silent, never NaN)
-----------------------------------

1. ``"hard"``: the problem above.
2. ``"soft"``: if (1) is infeasible, the task becomes a weighted cost within all bounds,
   ``min w ||A~ u - b~||^2 + (u - u1)^T N (u - u1)``, with ``w = soft_weight tr(N) / tr(A~ A~^T)``
   (dimensionless ``soft_weight``; the ratio makes it independent of the metric's units). The
   joint rows stay: this level keeps the theorem's premise.
3. ``"brake"``: if the joint rows and the torque box are inconsistent, no torque can keep the
   certificate: the task is dropped and the command brakes, the torque within the box whose
   acceleration is nearest the joint rows, ``min ||s||^2`` over ``a_lo - s <= M^{-1}(u - h) <=
   a_hi + s``, ``s >= 0`` [rad/s^2] (plus ``1e-6 ||M^{-1}(u - h)||^2`` to make it unique).
   ``viable`` is then False and the status names the joints.
4. ``"recovering"``: the state is outside ``S_D`` (a disturbance, a model error, a start
   outside it), so the theorem's premise is lost and the problem above may not even admit the
   braking it needs. The task is dropped and the slack QP of level (3) runs with other rows
   (:meth:`osc.qp.viability._Viability.recovery`): a joint beyond its braking curve is asked for the next velocity
   ``v'_max`` without the clamp at ``-D`` (back onto the curve in one step, which no torque may
   give: the QP then brakes it as hard as the torque box allows); a joint past a limit by ``e``
   is asked for ``v' <= -min(v_r(e + POSITION_MARGIN), v_max)`` with ``v_r`` the speed that
   braking at ``D`` stops within the given distance (the braking curve mirrored: back inside at
   the largest speed that can still stop at the limit, so it does not cross to the far side);
   every other joint is asked to keep its speed (``qdd`` = the admissible acceleration nearest
   0), weighted :data:`RECOVERY_WEIGHT` times more. The braking is then that of the one joint
   with the others held, the largest deceleration ``a`` with ``u = h - a M e_j`` in the box
   (what the tests compute on their own). Letting the others move within their rows instead
   brakes planar3's first joint from 9 rad/s toward its upper limit in 1.14 instead of 1.90
   rad but toward its lower one in 1.62 instead of 1.38 rad: the whipped joints leave their own
   braking curves and compete for the torque. ``viable`` is False and the status names the
   joints braking   and the joints driven back.
5. ``"clipped"``: should every solver fail, the torque ``M a* + h`` of the nearest admissible
   acceleration, clipped to the torque box.

A target far out of reach keeps the law at level ``"soft"`` on every step, and must: the PD
acceleration ``kp e`` (5000 m/s^2 for 50 m at kp = 100 1/s^2) needs 9 to 11 (planar3) and
75 (Panda, at home) times the torque box for the task equality alone, so the hard problem has no solution;
the soft level is the least-squares task within every bound. A reference that should not
saturate the torques is the reference's business (a bounded error, a feasible path), not the QP's.

A level is accepted when its solve reports "solved"; at the soft level an inexact solve (maximum
iterations, "solved inaccurate") is also accepted if it meets the bounds to :data:`ACCEPT_TOL`.
The soft level solves the task in slack form (see :class:`osc.qp.backends._OSQPProblem`), polished as well.

The :class:`QPCommand` says which level ran (``fallback`` is True beyond level 1), the task
residual, the active bounds, whether the limits are certified and the solver status.


Modules: :mod:`~osc.qp.viability` (the joint limits as acceleration bounds, with the
invariance proof), :mod:`~osc.qp.problem` (one step's data and the levels),
:mod:`~osc.qp.backends` (the solvers), :mod:`~osc.qp.law` (:class:`QPLaw`).
"""

from .backends import (
    DAQP_PRIMAL_TOL,
    EPS,
    NativeDAQP,
    PersistentOSQP,
    QpsolversBackend,
    SolverUnavailableError,
    make_backend,
)
from .law import (
    ACTIVE_TOL,
    RECOVERY_WEIGHT,
    SPEED_MARGIN,
    VIOLATION_RTOL,
    QPCommand,
    QPLaw,
    QPLimits,
    analytic_agreement,
    qp_law,
)
from .problem import (
    BRAKE,
    BRAKE_REGULARISATION,
    CLIPPED,
    HARD,
    LEVELS,
    RECOVERING,
    SOFT,
    SOFT_WEIGHT,
    QPData,
    Raw,
    soft_weight,
)
from .viability import (
    ACCEPT_TOL,
    DECEL_FRACTION,
    DECEL_SAMPLES,
    MIN_DECEL,
    MIN_SPARE,
    POSITION_MARGIN,
    braking_deceleration,
    joint_acceleration_bounds,
    max_deceleration,
)

__all__ = [
    "ACCEPT_TOL",
    "ACTIVE_TOL",
    "BRAKE",
    "BRAKE_REGULARISATION",
    "CLIPPED",
    "DAQP_PRIMAL_TOL",
    "DECEL_FRACTION",
    "DECEL_SAMPLES",
    "EPS",
    "HARD",
    "LEVELS",
    "MIN_DECEL",
    "MIN_SPARE",
    "NativeDAQP",
    "POSITION_MARGIN",
    "PersistentOSQP",
    "QPCommand",
    "QPData",
    "QPLaw",
    "QPLimits",
    "QpsolversBackend",
    "RECOVERING",
    "RECOVERY_WEIGHT",
    "Raw",
    "SOFT",
    "SOFT_WEIGHT",
    "SPEED_MARGIN",
    "SolverUnavailableError",
    "VIOLATION_RTOL",
    "analytic_agreement",
    "braking_deceleration",
    "joint_acceleration_bounds",
    "make_backend",
    "max_deceleration",
    "qp_law",
    "soft_weight",
]
