r"""Joint position and speed limits as viable joint-acceleration bounds of the QP law
(:mod:`osc.qp`).

Joint limits as acceleration bounds (:func:`joint_acceleration_bounds`)
----------------------------------------------------------------------

The formulation is the discrete-time viability constraint of Del Prete (2018), "Joint position
and velocity bounds in discrete-time acceleration/torque control of robot manipulators", IEEE
Robotics and Automation Letters 3(1), 281-288, with a braking deceleration that stays valid
while braking.

*Step.* The plant integrates semi-implicit Euler over the control period ``T = dt`` [s]
(MuJoCo's ``Euler`` integrator): ``v' = v + a T``, ``q' = q + v' T``, a [rad/s^2] held for the step.

*Viable set.* For a braking deceleration ``D_i > 0`` [rad/s^2] per joint, **constant over the
run**, let ``S_D`` be the states with ``q_min <= q <= q_max``, ``|v| <= v_max`` and
``v_+^2 <= 2 D (q_max - q)``, ``v_-^2 <= 2 D (q - q_min)`` (per joint; ``v_+ = max(v, 0)``,
``v_- = max(-v, 0)``): from them the joint can stop before the limit braking at ``D``.

*Bounds.* Requiring ``v'^2 <= 2 D (q_max - q')`` with ``q' = q + v' T`` and solving the quadratic in
``v'`` gives the largest admissible next velocity and with it the bound on ``a``:

.. math::

    v'_{max} = \min\Big(-D T + \sqrt{(D T)^2 + 2 D d},\ v_{max}\Big),\quad d = (q_{max} - q)_+,
    \qquad a \le a_{hi} = \max\big((v'_{max} - v) / T,\ -D\big)

and symmetrically ``a >= a_lo`` for the lower limit.

*Lemma 1 (invariance; exact for the Euler step).* Let ``(q, v) in S_D``. (i) Every ``a`` in
``[a_lo, a_hi]`` gives ``(q', v') in S_D``: ``v' <= v'_max`` is ``(v' + D T)^2 <= (D T)^2 + 2 D d``,
i.e. ``v'^2 <= 2 D (d - v' T) = 2 D (q_max - q')``, and ``v' T <= d`` gives ``q' <= q_max``; the
speed and the lower side likewise. (ii) The interval meets ``[-D, D]``: ``v <= sqrt(2 D d)``
gives ``v - D T <= v'_max``, so ``a = -D`` (or any ``a`` up to ``a_hi``) is admissible, and the
clamp ``max(., -D)`` is inactive inside ``S_D``; with ``d_upper, d_lower >= 0`` also
``a_lo <= a_hi``. Hence the point ``a*`` of ``[a_lo, a_hi]`` nearest 0 has ``|a*_i| <= D_i``.

*Lemma 2 (realisability).* ``u = M a* + h`` lies in the torque box whenever

.. math::

    \sum_i |M_{ji}(q)|\, D_i \;\le\; \min\big(u_{hi,j} - h_j(q, v),\ h_j(q, v) - u_{lo,j}\big)
    \quad\text{for every joint } j\qquad (C)

*Theorem.* If the state starts in ``S_D`` and the QP keeps the joint rows at every step (levels
``"hard"`` and ``"soft"`` do, to solver tolerance), every later state is in ``S_D``: no joint
leaves its position or speed limits. The premise is checked at run time, exactly, by the QP
itself: it is the feasibility of the joint rows within the torque box, and by Lemma 2 (C) at the
current state suffices for it. Because ``D`` does not change, the set ``S_D`` a state was
certified in is the set its successors are certified in; a per-state ``D`` that shrinks while
braking (an earlier version of this module) moves that set under the state, breaks Lemma 1 and
let a joint cross its limit on steps that all reported "solved". Solver tolerance: the joint
rows hold to :data:`ACCEPT_TOL` [rad/s^2] at worst, which the planning margins below absorb.

*Choice of D* (:func:`braking_deceleration`, used by :meth:`QPLimits.from_robot`): the
largest ``D = t * d0`` (shape ``d0_i = u_lim_i / M_ii(q_home)`` [rad/s^2]) meeting (C) at a
seeded sample of the reachable set (positions uniform within the limits, speeds uniform within
``v_max``), times ``decel_fraction`` for the states between the samples. States where gravity and
Coriolis torques alone leave some joint less than :data:`MIN_SPARE` of its torque range are left
out: near them no useful ``D`` exists (on a weak arm gravity alone can exceed a torque limit),
and the run-time check covers them. A :class:`QPLimits` built by hand may give ``decel``;
without it ``D`` is computed by :func:`max_deceleration` at the first state the law sees and then
kept.

*What is reported.* :attr:`QPCommand.viable` is True when the state was in ``S_D`` and the
command meets the joint rows: then the limits hold at the next step and can be held from there.
When it is False the status says why and which joints: the state is outside ``S_D`` (a
disturbance, a plant that differs from the model, a start outside it; the law then runs level
``"recovering"``) or no torque within the bounds meets the joint rows. ``horizon_steps`` k > 1
plans with ``T = k dt``, which brakes earlier and more gently; the theorem is proved for k = 1.

The acceleration bounds are linear in ``u`` through ``qdd = M^{-1}(u - h)``:
``a_lo + M^{-1} h <= M^{-1} u <= a_hi + M^{-1} h``. The QP applies them to limits pulled in by
:data:`POSITION_MARGIN` [rad] and :data:`SPEED_MARGIN` (relative), which absorb the solver's
tolerance, so the true limits hold to the last bit in simulation.

"""

from __future__ import annotations

import numpy as np

from robots.checks import as_array, expect_type
from robots.robot import Robot

from ..controller import ROBOT_EXPECTED

DECEL_FRACTION = 0.5
"""Share of the braking deceleration meeting condition (C) on the samples used as ``D``
(dimensionless; covers the states between the samples)."""

MIN_DECEL = 1e-3
"""Floor of ``D`` [rad/s^2]: a joint with no torque to spare still gets a finite bound."""

MIN_SPARE = 0.25
"""Sampled states where ``h`` leaves some joint less than this share of its torque range on
either side are left out of the choice of ``D`` (dimensionless; module docstring)."""

DECEL_SAMPLES = 512
"""Seeded states of the reachable set :func:`braking_deceleration` checks condition (C) at."""

ACCEPT_TOL = 1e-3
"""Bound tolerance [N m, rad/s^2] of an inexact soft solution (see ``QPLaw._meets_bounds``)."""

POSITION_MARGIN = 1e-4
"""The QP keeps joints this far [rad] inside their position limits (absorbs solver tolerance)."""


def _spare(h, u_lo, u_hi) -> np.ndarray:
    """Torque [N m] left on the tighter side of each joint's box once ``h`` is paid, shape (n,)."""
    return np.minimum(u_hi - h, h - u_lo)


def _scale_meeting_c(M, h, u_lo, u_hi, shape) -> float:
    """Largest ``t >= 0`` with ``|M| (t shape) <= spare``: condition (C) for ``D = t shape``."""
    need = np.abs(M) @ shape
    return float(max(np.min(_spare(h, u_lo, u_hi) / need), 0.0))


def _decel_shape(M, u_lo, u_hi) -> np.ndarray:
    """``d0_i = u_lim_i / M_ii`` [rad/s^2]: each joint's own scale (``u_lim = min(-u_lo, u_hi)``,
    at least a small positive torque so that a one-sided box still gets a shape)."""
    u_lim = np.maximum(np.minimum(-u_lo, u_hi), 1e-9 * (u_hi - u_lo))
    return u_lim / np.diag(M)


def max_deceleration(snap, u_lo, u_hi, fraction: float = DECEL_FRACTION) -> np.ndarray:
    r"""Braking deceleration ``D`` [rad/s^2], shape (n,), meeting condition (C) at ``snap`` alone:
    ``fraction * t d0`` with the largest ``t`` and ``d0`` of :func:`_decel_shape`; at least
    :data:`MIN_DECEL`. ``u_lo``, ``u_hi``: torque bounds [N m], shape (n,).

    It certifies (C) at this one state only; :func:`braking_deceleration` checks a sample of the
    reachable set."""
    shape = _decel_shape(snap.M, u_lo, u_hi)
    return np.maximum(fraction * _scale_meeting_c(snap.M, snap.h, u_lo, u_hi, shape) * shape, MIN_DECEL)


def braking_deceleration(
    robot, u_lo, u_hi, v_max, fraction: float = DECEL_FRACTION, samples: int = DECEL_SAMPLES, seed: int = 0
) -> np.ndarray:
    r"""Constant braking deceleration ``D`` [rad/s^2], shape (n,), for :class:`QPLimits`.

    ``D = fraction * t * d0`` with ``d0_i = u_lim_i / M_ii(q_home)`` and ``t`` the largest scale
    meeting condition (C) of the module docstring at ``q_home`` at rest and at ``samples``
    seeded states: positions uniform within the limits (a window of ``2 pi`` for a joint whose
    range is wider), speeds uniform within ``v_max`` [rad/s]. Sampled states where ``h`` leaves
    some joint less than :data:`MIN_SPARE` of its torque range are left out (counted in
    nothing: the run-time check reports them if the loop gets there). At least
    :data:`MIN_DECEL`.

    Args:
        robot: :class:`robots.Robot` (its Pinocchio model gives M and h).
        u_lo, u_hi: torque bounds [N m], shape (n,).
        v_max: speed limits [rad/s], shape (n,).
        fraction: share (0, 1] of the scale used.
        samples: number of sampled states (>= 0).
        seed: seed of the samples.
    """
    expect_type(robot, Robot, "robot", ROBOT_EXPECTED)
    n = robot.nv
    u_lo, u_hi, v_max = (as_array(x, (n,), k) for x, k in ((u_lo, "u_lo"), (u_hi, "u_hi"), (v_max, "v_max")))
    home = robot.kinematics(robot.q_home)
    shape = _decel_shape(home.M, u_lo, u_hi)
    span = np.minimum(robot.q_max - robot.q_min, 2.0 * np.pi)
    lo = np.where(robot.q_max - robot.q_min > 2.0 * np.pi, -np.pi, robot.q_min)
    rng = np.random.default_rng(seed)
    t = _scale_meeting_c(home.M, home.h, u_lo, u_hi, shape)
    floor = MIN_SPARE * (u_hi - u_lo)
    for _ in range(int(samples)):
        snap = robot.kinematics(lo + span * rng.random(n), v_max * rng.uniform(-1.0, 1.0, n))
        if np.all(_spare(snap.h, u_lo, u_hi) >= floor):
            t = min(t, _scale_meeting_c(snap.M, snap.h, u_lo, u_hi, shape))
    return np.maximum(fraction * t * shape, MIN_DECEL)


class _Viability:
    """The bounds of :func:`joint_acceleration_bounds` for fixed limits, ``D`` and ``T``: the
    constants are built once, so a step costs the state-dependent operations only (both sides
    at once on 2n-vectors ``[upper; lower]``; each numpy call costs about 1 us)."""

    def __init__(self, q_min, q_max, v_max, decel, T: float) -> None:
        n = len(decel)
        D2 = np.concatenate((decel, decel))
        self.n = n
        self.DT = D2 * T
        self.neg_DT = -self.DT
        self.DT2 = self.DT * self.DT
        self.two_D = 2.0 * D2
        self.v_cap = np.concatenate((v_max, v_max))
        self.lim = np.concatenate((q_max, -q_min))
        self.sign = np.concatenate((-np.ones(n), np.ones(n)))
        self.inv_T = 1.0 / T
        self.tol = -ACCEPT_TOL * T

    def __call__(self, q, v):
        """``(a_lo, a_hi, inside)`` at ``(q, v)``; ``inside`` bool (n,): the joint's state is in
        the viable set ``S_D`` (room on both sides and the clamp at ``-D`` inactive), to the
        speed ``ACCEPT_TOL T`` [rad/s] a solver tolerance of :data:`ACCEPT_TOL` leaves."""
        n, sign = self.n, self.sign
        room = self.lim + sign * np.concatenate((q, q))  # q_max - q; q - q_min
        w = np.sqrt(np.maximum(room, 0.0) * self.two_D + self.DT2)
        w -= self.DT
        np.minimum(w, self.v_cap, out=w)  # v'_max of each side
        w += sign * np.concatenate((v, v))  # v'_max - v; v'_max + v
        # inside S_D up to what the solver leaves: joint rows met to ACCEPT_TOL [rad/s^2] over
        # one step (the planning margins absorb it); room compared as room / T [rad/s]
        ok = np.minimum(w - self.neg_DT, room * self.inv_T) >= self.tol
        np.maximum(w, self.neg_DT, out=w)  # the clamp at -D, inactive inside S_D
        w *= self.inv_T
        hi = w[:n]
        # the sides conflict only in a range narrower than one step's travel: then a_lo = a_hi
        return np.minimum(-w[n:], hi), hi, ok[:n] & ok[n:]

    def recovery(self, q, v):
        """``(r_lo, r_hi)`` [rad/s^2], shape (n,): the rows of level ``"recovering"`` (module
        docstring). A side with room keeps the next-velocity bound ``v'_max`` without the clamp at
        ``-D`` (a joint beyond its braking curve is asked to get back onto it in one step, so the
        slack QP brakes it as hard as the torque box allows); a side whose limit is passed by
        ``e`` asks for ``v' <= -min(v_r(e + POSITION_MARGIN), v_max)``, ``v_r(d) = -D T + sqrt((D
        T)^2 + 2 D d)``: back inside at the largest speed from which braking at ``D`` still stops
        the joint within the distance left (the mirror image of the viable set)."""
        n, sign = self.n, self.sign
        room = self.lim + sign * np.concatenate((q, q))
        past = room < 0.0
        d = np.where(past, POSITION_MARGIN - room, room)
        w = np.minimum(np.sqrt(d * self.two_D + self.DT2) - self.DT, self.v_cap)
        w = np.where(past, -w, w) + sign * np.concatenate((v, v))
        w *= self.inv_T
        hi = w[:n]
        return np.minimum(-w[n:], hi), hi


def _viability(q, v, q_min, q_max, v_max, decel, T: float):
    """``(a_lo, a_hi, inside)`` of :class:`_Viability` built for one call."""
    return _Viability(q_min, q_max, v_max, decel, T)(q, v)


def joint_acceleration_bounds(q, v, q_min, q_max, v_max, decel, T: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Viable joint-acceleration bounds ``(a_lo, a_hi)`` [rad/s^2], each shape (n,).

    Args:
        q, v: joint positions [rad] and velocities [rad/s], shape (n,).
        q_min, q_max, v_max: limits [rad], [rad], [rad/s], shape (n,).
        decel: braking deceleration ``D`` [rad/s^2], shape (n,), > 0 (constant over a run).
        T: step [s] the acceleration is held for (semi-implicit Euler).

    .. math::

        a_{hi} = \max\Big(\min\big(\tfrac{-DT + \sqrt{(DT)^2 + 2D(q_{max}-q)_+} - v}{T},
                 \tfrac{v_{max} - v}{T}\big),\ -D\Big)

    and symmetrically ``a_lo`` (Del Prete 2018); derivation and the invariance
    lemma in the module docstring. ``a_lo <= a_hi`` always.
    """
    a_lo, a_hi, _ = _viability(q, v, q_min, q_max, v_max, decel, T)
    return a_lo, a_hi

