"""Controller objects: they hold gains, the task, the reference and the posture; the laws
themselves are the pure functions of :mod:`osc.laws`. Each is a callable ``u = c(t, q, v)``
that :func:`robots.rollout` can run, and keeps the last :class:`~osc.laws.Command` in ``last``.
"""

from __future__ import annotations

import numpy as np

from .laws import pointwise_optimal
from .metrics import get_metric
from .references import DEFAULT_GAINS, Gains, Reference, reference_acceleration


class OperationalSpaceController:
    """The point-wise optimal law tracking ``reference`` with metric ``metric``.

    Args:
        robot: :class:`robots.Robot` (its Pinocchio model is the controller's model).
        reference: a :class:`~osc.references.Reference` in the robot's default task coordinates.
        metric: see :func:`osc.laws.pointwise_optimal`.
        posture: callable ``snapshot -> u1`` [N m] (e.g. :class:`~osc.posture.ModelFreePosture`), or None.
        gains: task PD :class:`~osc.references.Gains`.
    """

    def __init__(self, robot, reference: Reference, metric="khatib", posture=None, gains: Gains = DEFAULT_GAINS):
        self.robot, self.reference, self.posture, self.gains = robot, reference, posture, gains
        self.metric = get_metric(metric)
        self.last = None
        self.last_snapshot = None

    def xdd_ref(self, t: float, snap) -> np.ndarray:
        """Desired task acceleration [m/s^2] at time ``t`` and state ``snap``."""
        return reference_acceleration(self.reference.at(t), snap.x, snap.J @ snap.v, self.gains)

    def command(self, t: float, snap):
        """The :class:`~osc.laws.Command` at time ``t`` [s] and snapshot ``snap``."""
        u1 = None if self.posture is None else self.posture(snap)
        self.last = pointwise_optimal(snap, self.xdd_ref(t, snap), self.metric, u1)
        self.last_snapshot = snap
        return self.last

    def __call__(self, t: float, q, v) -> np.ndarray:
        return self.command(t, self.robot.kinematics(q, v)).u
