"""Null-space preferences ``u1``: posture control (Peters et al. 2008, the shifted cost
``(u - u1)^T N (u - u1)``).

Both pull the arm toward ``q_rest`` with joint gains ``kp`` [1/s^2 or N m/rad] and ``kd``
[1/s or N m s/rad]; per-joint arrays are accepted (a light wrist needs smaller damping under
Euler at 1 ms: see :mod:`robots.defaults` for the stability condition).
"""

from __future__ import annotations

import numpy as np

from robots.checks import as_array, broadcast_vector, nonnegative
from robots.errors import ShapeError


class _Posture:
    """Args: ``q_rest`` [rad], shape (n,); ``kp``, ``kd``: scalars or shape (n,), finite and
    >= 0 (a negative gain pushes the arm away from ``q_rest``), checked once here."""

    def __init__(self, q_rest, kp=25.0, kd=10.0) -> None:
        self.q_rest = as_array(q_rest, (None,), "q_rest")
        n = len(self.q_rest)
        if n == 0:
            raise ShapeError("q_rest: expected shape (n,) with n >= 1, got (0,)")
        self.kp = nonnegative(broadcast_vector(kp, n, "posture kp"), "posture kp")
        self.kd = nonnegative(broadcast_vector(kd, n, "posture kd"), "posture kd")

    def acceleration(self, q, v) -> np.ndarray:
        """``qdd0 = -kp (q - q_rest) - kd v`` [rad/s^2]."""
        return -self.kp * (q - self.q_rest) - self.kd * v

    def __repr__(self) -> str:
        return f"{type(self).__name__}(q_rest={self.q_rest.tolist()}, kp={self.kp.tolist()}, kd={self.kd.tolist()})"


class ModelFreePosture(_Posture):
    """``u1 = -kp (q - q_rest) - kd v`` [N m]; needs no model (the learners' prior)."""

    def __call__(self, snap) -> np.ndarray:
        return -self.kp * (snap.q - self.q_rest) - self.kd * snap.v  # acceleration(), inlined: 1 kHz path


class ModelBasedPosture(_Posture):
    """``u1 = M qdd0 + h`` with ``qdd0 = -kp (q - q_rest) - kd v``: a computed-torque posture."""

    def __call__(self, snap) -> np.ndarray:
        return snap.M @ self.acceleration(snap.q, snap.v) + snap.h


def default_posture(robot, metric=None) -> ModelFreePosture:
    """The model-free posture ``u1 = -kp (q - q_home) - kd v`` [N m] with the robot's posture
    gains (:attr:`robots.Robot.defaults`: data for a registered arm, computed and stable
    under Euler for any other) for ``metric`` (a :class:`~osc.metrics.Metric`, its name, or
    None)."""
    kp, kd = robot.defaults.posture.gains(metric)
    return ModelFreePosture(robot.q_home, kp, kd)
