"""Controller objects: they hold gains, the task, the reference and the posture; the laws
themselves are the pure functions of :mod:`osc.laws` and :mod:`osc.velocity`. Each is a callable
``u = c(t, q, v)`` that :func:`robots.rollout` can run, and keeps the last command (with its
diagnostics) in ``last``.
"""

from __future__ import annotations

import numpy as np

from robots.errors import UnknownNameError

from .laws import pointwise_optimal
from .metrics import get_metric
from .references import DEFAULT_GAINS, Gains, Reference, reference_acceleration
from .tasks import get_task


class OperationalSpaceController:
    """The point-wise optimal law tracking ``reference`` with metric ``metric``.

    Args:
        robot: :class:`robots.Robot` (its Pinocchio model is the controller's model).
        reference: a :class:`~osc.references.Reference` in the task's coordinates.
        metric: see :func:`osc.laws.pointwise_optimal`.
        posture: callable ``snapshot -> u1`` [N m] (e.g. :class:`~osc.posture.ModelFreePosture`), or None.
        gains: task PD :class:`~osc.references.Gains`.
        task: a :class:`~osc.tasks.Task` or its name; None (default) uses the robot's default
            task straight from the snapshot (``snap.x``, ``snap.J``, ``snap.Jdot_v``).
    """

    def __init__(
        self, robot, reference: Reference, metric="khatib", posture=None, gains: Gains = DEFAULT_GAINS, task=None
    ):
        self.robot, self.reference, self.posture, self.gains = robot, reference, posture, gains
        self.metric = get_metric(metric)
        self.task = None if task is None else get_task(task)
        self.last = None
        self.last_snapshot = None

    def xdd_ref(self, t: float, snap) -> np.ndarray:
        """Desired task acceleration [m/s^2] at time ``t`` and state ``snap``."""
        if self.task is None:
            return reference_acceleration(self.reference.at(t), snap.x, snap.J @ snap.v, self.gains)
        return self.task.reference_acceleration(snap, self.reference.at(t), self.gains)

    def command(self, t: float, snap):
        """The :class:`~osc.laws.Command` at time ``t`` [s] and snapshot ``snap``."""
        u1 = None if self.posture is None else self.posture(snap)
        task = self.task
        if task is None:
            self.last = pointwise_optimal(snap, self.xdd_ref(t, snap), self.metric, u1)
        else:
            A, Adot_v = task.jacobian(snap), task.jdot_v(snap)
            xdd = self.xdd_ref(t, snap)
            self.last = pointwise_optimal(snap, xdd, self.metric, u1, A, Adot_v, task.eps_sigma)
        self.last_snapshot = snap
        return self.last

    def __call__(self, t: float, q, v) -> np.ndarray:
        return self.command(t, self.robot.kinematics(q, v)).u


ANALYTIC_LAWS = ("resolved_velocity", "resolved_acceleration", "khatib", "min_torque")
"""Names accepted by :func:`analytic_controller`."""


def analytic_controller(robot, law: str, reference: Reference, task=None, gains: Gains = DEFAULT_GAINS):
    """The default controller of each analytic law, as ``opspace track`` runs it.

    ``"resolved_velocity"``: :class:`~osc.velocity.ResolvedVelocityController` (W = I, servo
    K_P = 400, K_D = 40); the others: :class:`OperationalSpaceController` with that metric and
    :func:`~osc.posture.default_posture`.
    """
    from .posture import default_posture
    from .velocity import ResolvedVelocityController

    if law == "resolved_velocity":
        return ResolvedVelocityController(robot, reference, task=task)
    if law not in ANALYTIC_LAWS:
        raise UnknownNameError("law", law, ANALYTIC_LAWS)
    return OperationalSpaceController(robot, reference, law, default_posture(robot, law), gains, task)
