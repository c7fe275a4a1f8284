"""Learned laws in the law protocol of :mod:`osc.laws`, so that one
:class:`osc.controller.Controller` runs them exactly as it runs the analytic ones.

* :class:`LearnedTorque` -- ``u = mu(q, qd, xdd_ref)`` of a torque learner;
* :class:`LearnedRate` -- the rate source ``qd = mu(q_d, xd_ref)`` of a velocity learner, run
  through the same servo as the analytic resolved-velocity law (:class:`osc.velocity.RateServo`);
* :func:`learned_law` -- the law of any learner.

With ``explore=True`` a learned law is the learner's *behaviour* while it learns (exploration on,
fields allocated where needed, the command remembered for :meth:`~learning.learner.OnlineRWR.observe`);
with ``explore=False`` it is the pure learned law (no allocation, no learning), which reports
its support at every state and hands over to a declared fallback where it has none.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from osc.laws import PointwiseOptimal
from osc.velocity import RateCommand, RateServo
from robots.errors import UnknownNameError


class LearnedCommand(NamedTuple):
    """A learned torque command.

    Attributes:
        u: joint torques [N m], shape (n,).
        support: the largest active field's activation at the state [-] (0: no data near it).
        supported: ``support >= w_min`` (the allocation threshold by default: where a learning
            learner would allocate a new field, there are no data).
        fallback: the command is the fallback law's (the state was not supported).
    """

    u: np.ndarray
    support: float
    supported: bool
    fallback: bool


FALLBACKS = ("nominal", "posture", "none")
"""What a learned torque law does where it is not supported: ``"nominal"`` -- the analytic
point-wise optimal law of the learner's metric on the nominal model (when a model is given);
``"posture"`` -- the model-free PD posture ``u1`` with damping (no model at all); ``"none"`` --
the learned command all the same (zero where no field is active), flagged ``supported=False``."""


class LearnedTorque:
    """The law ``u = mu(q, qd, xdd_ref)`` of a torque learner, with a declared fallback where the
    learned law is not supported (:data:`FALLBACKS`). ``u1`` goes only to the ``"posture"``
    fallback (the learner's own posture is in its reward).

    Args:
        learner: a torque :class:`~learning.learner.OnlineRWR`.
        explore: the learner's behaviour while learning (exploration, allocation); with a
            fallback, unsupported states are driven by the fallback law (explored, and recorded
            as samples like babbling) instead of a field allocated from extrapolation.
        fallback: one of :data:`FALLBACKS`.
        w_min: support threshold [-] (default the fields' ``w_gen``).
    """

    def __init__(self, learner, explore: bool = False, fallback: str = "none", w_min: float | None = None) -> None:
        if fallback not in FALLBACKS:
            raise UnknownNameError("fallback", fallback, FALLBACKS)
        self.learner, self.explore, self.fallback = learner, explore, fallback
        self.metric = learner.metric
        self.w_min = learner.fields.w_gen if w_min is None else float(w_min)
        self._nominal = PointwiseOptimal(learner.metric) if fallback == "nominal" else None
        self.reset()

    def reset(self) -> None:
        self.steps = self.unsupported = self.fallbacks = 0

    def __call__(self, snap, task, xdd_ref, u1=None, target=None) -> LearnedCommand:
        if self.explore:
            if self.fallback != "none":  # behaviour in new states: the fallback, explored and recorded
                w = self.learner.support(snap)  # before act() would allocate a field here
                if w < self.w_min:
                    u = self._fallback(snap, task, xdd_ref, u1) + self.learner.explore(snap)
                    self.learner.record(snap, u)
                    return LearnedCommand(u, w, False, True)
            u = self.learner.act(snap, xdd_ref)
            w = self.learner.last_support
            return LearnedCommand(u, w, w >= self.w_min, False)
        u, w = self.learner.predict_supported(snap, xdd_ref)
        self.steps += 1
        if w >= self.w_min:
            return LearnedCommand(u, w, True, False)
        self.unsupported += 1
        if self.fallback == "none":
            return LearnedCommand(u, w, False, False)
        self.fallbacks += 1
        return LearnedCommand(self._fallback(snap, task, xdd_ref, u1), w, False, True)

    def _fallback(self, snap, task, xdd_ref, u1) -> np.ndarray:
        if self.fallback == "nominal":
            return self._nominal(snap, task, xdd_ref, self.learner.posture(snap)).u
        return np.asarray(self.learner.posture(snap) if u1 is None else u1, dtype=float)

    def summary(self) -> dict:
        """``unsupported_fraction`` and ``fallback_fraction`` of the steps since :meth:`reset`."""
        n = max(self.steps, 1)
        return {"unsupported_fraction": self.unsupported / n, "fallback_fraction": self.fallbacks / n}

    def __repr__(self) -> str:
        return f"LearnedTorque(explore={self.explore}, fallback={self.fallback!r})"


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


def learned_law(learner, explore: bool = False, k: float = 20.0, dt: float = 1e-3, fallback: str = "none"):
    """The law of ``learner``: :class:`LearnedTorque` (with ``fallback`` where unsupported), or
    for a velocity learner :class:`LearnedRate` through :func:`rate_servo` (task gain ``k``
    [1/s])."""
    if learner.output == "velocity":
        return rate_servo(learner, LearnedRate(learner, explore), k, dt)
    return LearnedTorque(learner, explore, fallback)
