r"""Exploration of the online learners: what is added to the learned command while learning.

* :class:`Gaussian`: ``eps = sigma L xi``, ``xi ~ N(0, I)``, with ``L L^T = N^{-1}`` (shaped by
  the metric, :meth:`osc.metrics.Metric.inv_factor`) or ``L = I`` (isotropic, the form of the
  papers). With shaped noise one RWR step shrinks the null-space part of the mean by
  ``1 / (1 + 2 tau sigma^2)`` for any metric; isotropic noise biases the fixed point toward a mix
  of N and I (Peters & Schaal, ICML 2007; derived in the toolbox's notes on consistency).
* :class:`HeldWhite`: white Gaussian ``sigma`` per joint, held for ``hold`` control steps (a
  learning rate below the servo rate, as on the PA-10 of Peters & Nguyen-Tuong, ICRA 2008):
  per-step noise is filtered away by a servo before it shows in the measured velocity, and
  low-pass noise makes the local fits follow the noise.

Both draw from the learner's own generator (``learner.rng``), so a seeded learner repeats.
"""

from __future__ import annotations

import numpy as np


class Gaussian:
    """``eps = scale * L xi`` [units of the output]; ``metric`` None or ``shaped=False``: ``L = I``."""

    def __init__(self, metric=None, shaped: bool = True) -> None:
        self.metric, self.shaped = metric, shaped and metric is not None

    def sample(self, learner, snap, scale: float) -> np.ndarray:
        xi = learner.rng.standard_normal(learner.n)
        return scale * (self.metric.inv_factor(snap) @ xi if self.shaped else xi)

    def __repr__(self) -> str:
        return f"Gaussian({'shaped by ' + self.metric.name if self.shaped else 'isotropic'})"


class HeldWhite:
    """White ``scale * xi`` per joint, redrawn every ``hold`` calls (held in between)."""

    def __init__(self, sigma: float, hold: int) -> None:
        self.sigma, self.hold = float(sigma), int(hold)
        self._eps = None
        self._calls = 0

    def sample(self, learner, snap, scale: float) -> np.ndarray:
        if self._calls % self.hold == 0:
            self._eps = scale * learner.rng.standard_normal(learner.n)
        self._calls += 1
        return self._eps

    def __repr__(self) -> str:
        return f"HeldWhite(sigma={self.sigma}, hold={self.hold})"
