r"""Motor babbling: the behaviours that bootstrap an online learner before its own law drives.

Relabelled samples are valid whatever the behaviour (Peters & Schaal, IJRR 2008), so a bootstrap
needs no analytic model. Each babbler is a law of the :mod:`osc.laws` protocol, run by an
:class:`osc.controller.Controller`, and :class:`Exploring` adds the learner's exploration and
records the command for the learner:

* :class:`JointBabbling` -- a model-free joint PID ``u = kp e + kd de/dt + ki int e``,
  ``e = q_b - q``, toward random sums of sinusoids around ``q_rest``; the integral term removes
  the gravity sag of a PD, so the learned law takes over on the reference;
* :class:`CartesianBabbling` -- Cartesian impedance ``u = u1 + J^T (K (x_b - x) + D (xd_b - xd)
  + K_I int(x_b - x)) + tau_n`` toward the reference plus smooth random offsets; for N = M^-1
  its data lie on the Khatib resolution of ``u1``, and the optional joint-space pull
  ``tau_n = k_n (q_n(t) - q)`` puts them on a *wrong* null-space resolution (the test of the
  reward's power to repair an inconsistent bootstrap);
* :class:`TransposeRate` -- the rate bootstrap of a velocity learner,
  ``qd = qd0 + g J^T (xd_ref - J qd0)`` with ``g = 1 / lambda_max(J J^T)`` (kinematics only).

Babblers keep their own clock (``dt`` per call) and reset with the controller.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from osc.velocity import RateCommand


class BabbleCommand(NamedTuple):
    """A babbling torque [N m], shape (n,)."""

    u: np.ndarray


def _sines(rng, amplitude, f_min, f_max, n_sines, dim):
    a = rng.uniform(0, amplitude, (n_sines, dim)) / math.sqrt(n_sines)
    w = 2 * math.pi * rng.uniform(f_min, f_max, (n_sines, dim))
    ph = rng.uniform(0, 2 * math.pi, (n_sines, dim))
    return a, w, ph


@dataclasses.dataclass(frozen=True)
class JointBabbling:
    """Joint-PID babbling (module docstring): ``n_sines`` sinusoids per joint, amplitudes uniform
    in [0, amplitude] rad (divided by sqrt(n_sines)), frequencies in [f_min, f_max] Hz; gains
    ``kp`` [N m/rad], ``kd`` [N m s/rad], ``ki`` [N m/(rad s)], scalars or per joint (a computed
    arm's are stable by construction, :func:`robots.defaults.babbling_gains`); a linear window of ``ramp_s`` [s]
    ramps the excursion in and out so the arm starts and ends at rest near ``q_rest``."""

    amplitude: float = 0.15
    f_min: float = 0.05
    f_max: float = 0.4
    n_sines: int = 3
    kp: float | tuple = 300.0
    kd: float | tuple = 35.0
    ki: float | tuple = 300.0
    ramp_s: float = 2.0

    def variant(self) -> JointBabbling:
        """Another babbling distribution for a second learner: larger and faster excursions."""
        return dataclasses.replace(
            self, amplitude=self.amplitude * 4 / 3, f_min=2 * self.f_min, f_max=self.f_max + 0.1, n_sines=self.n_sines + 1
        )

    def law(self, q_rest, duration_s: float, rng, dt: float = 1e-3) -> JointBabbler:
        return JointBabbler(self, np.asarray(q_rest, dtype=float), duration_s, rng, dt)


class JointBabbler:
    """The law of a :class:`JointBabbling` plan (``task``, ``xdd_ref``, ``u1``, ``target`` unused)."""

    metric = None

    def __init__(self, spec: JointBabbling, q_rest, duration_s, rng, dt) -> None:
        self.spec, self.q_rest, self.duration, self.dt = spec, q_rest, float(duration_s), float(dt)
        self.a, self.w, self.ph = _sines(rng, spec.amplitude, spec.f_min, spec.f_max, spec.n_sines, len(q_rest))
        self.kp, self.kd, self.ki = (np.asarray(g, dtype=float) for g in (spec.kp, spec.kd, spec.ki))
        self.reset()

    def reset(self) -> None:
        self.steps = 0
        self.e_int = np.zeros(len(self.q_rest))

    def target(self, t: float):
        """Joint target [rad] and its velocity [rad/s] at babbling time ``t`` [s]."""
        s = self.spec
        ramp = min(1.0, t / s.ramp_s, max(0.0, (self.duration - t) / s.ramp_s))
        return (
            self.q_rest + ramp * (self.a * np.sin(self.w * t + self.ph)).sum(0),
            ramp * (self.a * self.w * np.cos(self.w * t + self.ph)).sum(0),
        )

    def __call__(self, snap, task=None, xdd_ref=None, u1=None, target=None) -> BabbleCommand:
        qb, qdb = self.target(self.steps * self.dt)
        self.steps += 1
        self.e_int += (qb - snap.q) * self.dt
        return BabbleCommand(self.kp * (qb - snap.q) + self.kd * (qdb - snap.v) + self.ki * self.e_int)


@dataclasses.dataclass(frozen=True)
class CartesianBabbling:
    """Cartesian-impedance babbling (module docstring) toward ``x_b = x_d(t) + offset(t)``,
    the offset ``n_sines`` random sinusoids per axis (amplitudes up to ``amplitude`` [m],
    ``f_min``-``f_max`` [Hz]).

    Attributes:
        stiffness, damping, integral: ``K`` [N/m], ``D`` [N s/m], ``K_I`` [N/(m s)].
        null_amplitude: amplitude [rad] of the joint-space motion ``q_n`` (0 and no offset: none).
        null_offset: constant offset [rad] of ``q_n`` on every joint (random signs).
        null_gain: ``k_n`` [N m/rad] of ``tau_n = k_n (q_n - q)``, scalar or per joint (n,).
    """

    amplitude: float = 0.04
    f_min: float = 0.05
    f_max: float = 0.3
    n_sines: int = 3
    stiffness: float = 1500.0
    damping: float = 80.0
    integral: float = 3000.0
    null_amplitude: float = 0.0
    null_offset: float = 0.0
    null_gain: float | tuple = 20.0

    def variant(self) -> CartesianBabbling:
        """Another bootstrap for a second learner: 1.5 x the null-space amplitude, 2 x its pull."""
        gain = tuple(2 * np.atleast_1d(np.asarray(self.null_gain, dtype=float)))
        return dataclasses.replace(self, null_amplitude=1.5 * self.null_amplitude, null_gain=gain)

    def law(self, q_rest, m: int, rng, dt: float = 1e-3) -> CartesianBabbler:
        return CartesianBabbler(self, np.asarray(q_rest, dtype=float), m, rng, dt)


class CartesianBabbler:
    """The law of a :class:`CartesianBabbling` plan; reads the reference ``target`` and ``u1``."""

    metric = None

    def __init__(self, spec: CartesianBabbling, q_rest, m, rng, dt) -> None:
        self.spec, self.q_rest, self.dt = spec, q_rest, float(dt)
        n = len(q_rest)
        self.a, self.w, self.ph = _sines(rng, spec.amplitude, spec.f_min, spec.f_max, spec.n_sines, m)
        self.an, self.wn, self.phn = _sines(rng, spec.null_amplitude, spec.f_min, spec.f_max, spec.n_sines, n)
        self.d = spec.null_offset * rng.choice([-1.0, 1.0], n)
        self.null_gain = np.asarray(spec.null_gain, dtype=float)
        self.pull = spec.null_amplitude > 0 or spec.null_offset > 0
        self.m = m
        self.reset()

    def reset(self) -> None:
        self.steps = 0
        self.e_int = np.zeros(self.m)

    def __call__(self, snap, task, xdd_ref, u1, target) -> BabbleCommand:
        t = self.steps * self.dt
        self.steps += 1
        s = self.spec
        x_b = target.x + (self.a * np.sin(self.w * t + self.ph)).sum(0)
        xd_b = target.xd + (self.a * self.w * np.cos(self.w * t + self.ph)).sum(0)
        self.e_int += (x_b - snap.x) * self.dt
        f = s.stiffness * (x_b - snap.x) + s.damping * (xd_b - snap.xd) + s.integral * self.e_int
        u = u1 + snap.J.T @ f
        if self.pull:
            q_n = self.q_rest + self.d + (self.an * np.sin(self.wn * t + self.phn)).sum(0)
            u = u + self.null_gain * (q_n - snap.q)
        return BabbleCommand(u)


class TransposeRate:
    r"""Rate bootstrap ``qd = qd0 + g J^T (xd_ref - J qd0)``, ``g = 1 / lambda_max(J J^T)``
    [rad/s]: kinematics only, no inverse of ``J``. Its null-space component is ``P_N qd0``, the
    same as Liegeois' law for W = I; its task-space map is wrong by ``I - g J J^T``, which the
    relabelled data correct."""

    needs_dynamics = False

    def __call__(self, kin, A, xd_ref, qd0) -> RateCommand:
        g = 1.0 / np.linalg.eigvalsh(A @ A.T)[-1]
        return RateCommand(qd0 + g * (A.T @ (xd_ref - A @ qd0)), math.nan, math.nan, 0.0, math.nan)


class Exploring:
    """A babbling law with the learner's exploration added (scale ``scale``, default the
    learner's; ``shape`` another metric's ``inv_factor`` instead of the learner's noise shape)
    and the command recorded for :meth:`~learning.learner.OnlineRWR.observe` (``rewarded``:
    weight its sample by the reward)."""

    def __init__(self, law, learner, scale=None, shape=None, rewarded: bool = True) -> None:
        self.law, self.learner, self.shape, self.rewarded = law, learner, shape, rewarded
        self.scale = learner.sigma if scale is None else scale
        self.metric = learner.metric

    def reset(self) -> None:
        if hasattr(self.law, "reset"):
            self.law.reset()

    def __call__(self, snap, task, xdd_ref, u1, target) -> BabbleCommand:
        u = self.law(snap, task, xdd_ref, u1, target).u
        if self.scale > 0:
            if self.shape is None:
                u = u + self.learner.explore(snap, self.scale)
            else:
                u = u + self.scale * (self.shape.inv_factor(snap) @ self.learner.rng.standard_normal(len(u)))
        self.learner.record(snap, u, self.scale, self.rewarded)
        return BabbleCommand(u)


class ExploringRate:
    """A rate bootstrap with the velocity learner's (held) exploration added."""

    def __init__(self, rate, learner) -> None:
        self.rate, self.learner = rate, learner

    @property
    def needs_dynamics(self) -> bool:
        # the exploration of a velocity learner is white (no metric): only the rate may need M
        return getattr(self.rate, "needs_dynamics", True)

    def __call__(self, kin, A, xd_ref, qd0) -> RateCommand:
        cmd = self.rate(kin, A, xd_ref, qd0)
        return cmd._replace(qd=cmd.qd + self.learner.explore(kin))
