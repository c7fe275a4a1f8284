"""Learned laws in the law protocol of :mod:`osc.laws`, so that one
:class:`osc.controller.Controller` runs them exactly as it runs the analytic ones.

* :class:`LearnedTorque` -- ``u = mu(q, qd, xdd_ref)`` of a torque learner;
* :class:`LearnedRate` -- the rate source ``qd = mu(q_d, xd_ref)`` of a velocity learner, run
  through the same servo as the analytic resolved-velocity law (:class:`osc.velocity.RateServo`);
* :func:`learned_law` -- the law of any learner.

With ``explore=True`` a learned law is the learner's *behaviour* while it learns (exploration on,
fields allocated where needed, the command remembered for :meth:`~learning.learner.OnlineRWR.observe`);
with ``explore=False`` it is the pure learned law (no allocation, no learning).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from osc.velocity import RateCommand, RateServo


class LearnedCommand(NamedTuple):
    """A learned torque command.

    Attributes:
        u: joint torques [N m], shape (n,).
        support: the largest active field's activation at the state [-] (0: no data near it).
    """

    u: np.ndarray
    support: float


class LearnedTorque:
    """The law ``u = mu(q, qd, xdd_ref)`` of a torque learner (``u1`` and ``target`` unused: the
    learner's own posture is in its reward)."""

    def __init__(self, learner, explore: bool = False) -> None:
        self.learner, self.explore = learner, explore
        self.metric = learner.metric

    def __call__(self, snap, task, xdd_ref, u1=None, target=None) -> LearnedCommand:
        if self.explore:
            u = self.learner.act(snap, xdd_ref)
            return LearnedCommand(u, self.learner.last_support)
        return LearnedCommand(*self.learner.predict_supported(snap, xdd_ref))

    def __repr__(self) -> str:
        return f"LearnedTorque(explore={self.explore})"


class LearnedRate:
    """The rate source ``qd = mu(q_d, xd_ref)`` [rad/s] of a velocity learner for
    :class:`osc.velocity.RateServo`."""

    def __init__(self, learner, explore: bool = False) -> None:
        self.learner, self.explore = learner, explore

    def __call__(self, kin, A, xd_ref, qd0) -> RateCommand:
        if self.explore:
            qd = self.learner.act(kin, xd_ref)
        else:
            qd = self.learner.predict(kin, xd_ref)
        return RateCommand(qd, math.nan, math.nan, 0.0, math.nan)


def rate_servo(learner, rate, k: float, dt: float = 1e-3) -> RateServo:
    """:class:`osc.velocity.RateServo` with the velocity learner's posture (``k0``, ``q_rest``)
    around ``rate``; ``k`` [1/s] the task feedback gain."""
    return RateServo(learner.robot, rate, k, learner.config.k0, learner.q_rest, dt=dt)


def learned_law(learner, explore: bool = False, k: float = 20.0, dt: float = 1e-3):
    """The law of ``learner``: :class:`LearnedTorque`, or for a velocity learner
    :class:`LearnedRate` through :func:`rate_servo` (task gain ``k`` [1/s])."""
    if learner.output == "velocity":
        return rate_servo(learner, LearnedRate(learner, explore), k, dt)
    return LearnedTorque(learner, explore)
