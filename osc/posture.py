"""Null-space preferences ``u1`` (algorithms.md section 2.3): posture control.

Both pull the arm toward ``q_rest`` with joint gains ``kp`` [1/s^2 or N m/rad] and ``kd``
[1/s or N m s/rad]; per-joint arrays are accepted (the Panda's light wrist needs smaller
damping under Euler at 1 ms: ``K_D dt / m > 2`` is unstable, spec section 11).
"""

from __future__ import annotations

import numpy as np

from robots.checks import as_vector


class _Posture:
    def __init__(self, q_rest, kp=25.0, kd=10.0) -> None:
        self.q_rest = as_vector(q_rest, len(np.atleast_1d(q_rest)), "q_rest")
        n = len(self.q_rest)
        self.kp = as_vector(np.broadcast_to(np.asarray(kp, float), (n,)), n, "kp")
        self.kd = as_vector(np.broadcast_to(np.asarray(kd, float), (n,)), n, "kd")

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


PANDA_POSTURE_KD = (10.0, 10.0, 10.0, 10.0, 2.0, 2.0, 0.5)
"""Per-joint posture damping [N m s/rad] that is stable under Euler at 1 ms (spec section 11)."""


def default_posture(robot, metric=None, kp: float | None = None) -> ModelFreePosture:
    """The model-free posture ``u1 = -kp (q - q_home) - kd v`` used by the default controllers.

    ``kp`` [N m/rad] defaults to 25 (spec sections 5.2 and 11), except for the panda under
    ``metric="min_torque"``: there it is 100. The minimum-norm task torque of N = I pushes
    the light wrist joints hard along the null space (its joint acceleration carries
    ``M^-2``), and with ``kp = 25`` the arm wanders up to 3.9 rad from home for about seven
    4-s cycles before it settles; ``kp = 100`` keeps the excursion to 1.2 rad and the orbit is
    periodic after one cycle (``opspace track --robot panda --law min_torque``).
    planar3: ``kd = 10`` (spec section 5.2); panda: ``kd =`` :data:`PANDA_POSTURE_KD`. Any
    other arm: ``kd_i = min(10, 0.2 M_ii(q_home) / 1 ms)``, which keeps ``kd dt / M_ii`` well
    below the Euler bound of 2 on light distal joints.
    """
    if kp is None:
        kp = 100.0 if (robot.name == "panda" and metric == "min_torque") else 25.0
    if robot.name == "panda":
        kd = PANDA_POSTURE_KD
    elif robot.name == "planar3":
        kd = 10.0
    else:
        kd = np.minimum(10.0, 0.2 * np.diag(robot.kinematics(robot.q_home).M) / 1e-3)
    return ModelFreePosture(robot.q_home, kp, kd)
