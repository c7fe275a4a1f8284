r"""Operational-space learning at 7 DoF (algorithms.md 4.4-4.7, 9 check 17, 11): the weight,
the bootstrap and the schedule that scale :class:`~learning.learner.LearnedOSC` to the Panda.

**Projected null-space weight** (:class:`ProjectedOSC`). The sample cost
``c = (u - u1)^T N (u - u1)`` minus its minimum over every torque with the same *nominal* task
image ``A~ u`` (``A~ = J M^-1``):

.. math::

    c - c^* = \|u - u_1\|_N^2 - r^T (\tilde A N^{-1} \tilde A^T)^{-1} r,\quad r = \tilde A (u - u_1)

i.e. the N-norm of the N-orthogonal null-space component of ``u - u1`` (spec 4.6 items 1-2).
With the exact model ``A~ u = xdd - Jdot v + J M^-1 h`` is a function of the regression inputs,
so ``c*`` is the spec-11 baseline ``c*(q, qd, xdd)`` and does not bias the affine fixed point
(spec 4.6 item 3); unlike it, it needs neither ``h`` nor the realised ``xdd``: it uses only
``J`` and the nominal ``M`` that ``N = M^-1`` needs anyway. On a wrong plant (payload,
friction: errors in ``h``) it has no context-dependent offset -- the offset that stalled the
prototype's learning (spec 11, "Wrong model"). ``tau`` is fixed by the exploration scale,
``tau sigma^2 = tau_sigma2``; with shaped noise the null-space part of ``c - c*`` is then
``sigma^2 chi^2_{n-m}``, so the weights keep a useful spread whatever the task error.

**Cartesian-impedance bootstrap** (:class:`CartesianBabbling`, spec 11):
``u = u1 + J^T (K (x_b - x) + D (xd_b - xd) + K_I int(x_b - x)) + tau_n + eps`` toward the
reference plus smooth random offsets (the integral term holds the arm against gravity without a
model). For ``N = M^-1`` this lies on the Khatib resolution with preference ``u1`` (``u - u1``
is in the range of ``J^T``), so alone it proves nothing about consistency; ``tau_n = k_n
(q_n(t) - q)``, a joint-space pull toward ``q_n = q_rest + d + sum of random sinusoids``
(amplitudes up to ``null_amplitude``, an optional constant offset ``|d_i| = null_offset``), puts
the data on a *wrong* null-space resolution: on average the preference ``u1 - k_n (q - q_rest)``
instead of ``u1``, a stiffer posture (the consistency test of issue 6, item 2). With the default
``k_n = 20`` N m/rad the analytic Khatib closed loop of that preference deviates 0.15 rad from
the true one on the figure-eight. (A constant offset of 0.1-0.3 rad moved the babbled region
away from the analytic loop's states, and every learner diverged 1.5-40 s after hand-over.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from osc.metrics import get_metric
from osc.references import reference_acceleration
from robots.errors import InvalidValueError, SimulationError

from .learner import History, LearnedOSC

DIVERGED_ERR_M = 0.2
"""Task error [m] beyond which an online run counts as diverged."""


class ProjectedOSC(LearnedOSC):
    r""":class:`~learning.learner.LearnedOSC` weighted by the projected null-space cost (module
    docstring), ``omega = exp(-tau (c - c*))`` with ``tau = tau_sigma2 / sigma^2``.

    Args:
        robot, config, seed, reference, gains, overrides: as for :class:`LearnedOSC`.
        tau_sigma2: ``tau sigma^2`` [-] (spec 11: ~0.5 worked).
        u_clip: clip commands to the robot's torque limits (the label is the applied torque).
    """

    def __init__(self, robot, config=None, seed=None, tau_sigma2: float = 0.5, u_clip: bool = True, **kwargs):
        super().__init__(robot, config, seed, **kwargs)
        if not (math.isfinite(tau_sigma2) and tau_sigma2 > 0):
            raise InvalidValueError(f"tau_sigma2: expected a finite value > 0, got {tau_sigma2}")
        self.tau_sigma2, self.u_clip = tau_sigma2, u_clip
        self.u_max = np.where(robot.u_max > 0, robot.u_max, np.inf)
        self._c_mean = None

    def null_cost(self, snap, u) -> float:
        """``c - c*`` [cost units] of torque ``u`` [N m] at ``snap`` (module docstring)."""
        e = u - self.posture(snap)
        At = snap.J @ snap.Minv
        W = self.metric.inv_times_task(snap, snap.J, At)
        r = At @ e
        return float(e @ self.metric.matrix(snap) @ e) - float(r @ np.linalg.solve(At @ W, r))

    def _weight(self, snap, u, mu_y) -> float:
        sigma = max(self.config.sigma, 1e-6)
        self.tau = self.tau_sigma2 / sigma**2
        c = max(self.null_cost(snap, u), 0.0)
        b = self.config.beta
        # centre the exponent on a slow running mean of c - c*: a constant shift, so no bias,
        # but the weights stay O(1) against the ridge when every sample is far off (babbling)
        self._c_mean = c if self._c_mean is None else b * self._c_mean + (1 - b) * c
        clip = self.config.exponent_clip
        omega = math.exp(max(-clip, min(clip, -self.tau * (c - self._c_mean))))
        self._E0, self._E1, self._E2 = b * self._E0 + 1.0, b * self._E1 + omega, b * self._E2 + omega * omega
        return omega

    def clip(self, snap, u) -> np.ndarray:
        """``u`` clipped to the torque limits [N m]; re-records the pending sample if clipped."""
        if not self.u_clip:
            return u
        uc = np.clip(u, -self.u_max, self.u_max)
        if np.any(uc != u):
            self.record(snap, uc)
        return uc


@dataclasses.dataclass
class CartesianBabbling:
    """Cartesian-impedance babbling (module docstring) toward ``x_b = x_ref(t) + offset(t)``,
    the offset a sum of ``n_sines`` random sinusoids per axis (amplitudes up to ``amplitude``
    [m], ``f_min``-``f_max`` [Hz]).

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

    def plan(self, reference, q_rest, rng):
        """``t -> (x_b, xd_b, q_n)``: task target [m], its velocity [m/s], joint target [rad]."""
        m, n = len(reference.at(0.0).x), len(q_rest)
        a = rng.uniform(0, self.amplitude, (self.n_sines, m)) / math.sqrt(self.n_sines)
        w = 2 * math.pi * rng.uniform(self.f_min, self.f_max, (self.n_sines, m))
        ph = rng.uniform(0, 2 * math.pi, (self.n_sines, m))
        an = rng.uniform(0, self.null_amplitude, (self.n_sines, n)) / math.sqrt(self.n_sines)
        wn = 2 * math.pi * rng.uniform(self.f_min, self.f_max, (self.n_sines, n))
        phn = rng.uniform(0, 2 * math.pi, (self.n_sines, n))
        d = self.null_offset * rng.choice([-1.0, 1.0], n)

        def target(t):
            tg = reference.at(t)
            s = np.sin(w * t + ph)
            x_b = tg.x + (a * s).sum(0)
            xd_b = tg.xd + (a * w * np.cos(w * t + ph)).sum(0)
            return x_b, xd_b, q_rest + d + (an * np.sin(wn * t + phn)).sum(0)

        return target


def train_osc(
    learner: ProjectedOSC,
    sim,
    reference,
    babble_s: float = 60.0,
    track_s: float = 300.0,
    babbling: CartesianBabbling | None = None,
    sigma_babble: float | None = None,
    seed=None,
    every: int = 100,
    callback=None,
    babble_noise=None,
) -> History:
    """Babble (:class:`CartesianBabbling`) for ``babble_s`` then learn online while tracking
    ``reference`` for ``track_s`` [s], exploration on throughout (``sigma_babble`` while
    babbling, default the learner's sigma). The reference clock runs from the start (the babbler
    follows it), so the tracking phase starts on the reference.

    ``callback(k, learner, sim)`` runs every ``every`` steps (e.g. a mid-run payload change).
    ``babble_noise``: a metric (name or :class:`~osc.metrics.Metric`) whose ``inv_factor``
    shapes the babbling noise instead of the learner's (``L = M`` of N = M^-2 all but starves
    the light wrist, whose inverse model then stays unidentified).
    Stops early on divergence (``History.diverged_at``, reference time).
    """
    robot, dt = learner.robot, sim.dt
    bab = babbling or CartesianBabbling()
    noise = None if babble_noise is None else get_metric(babble_noise)
    plan = bab.plan(reference, learner.posture.q_rest, np.random.default_rng(seed))
    learner.reference = reference
    sigma_track = learner.config.sigma
    hist = History()
    n_b, n_t = int(round(babble_s / dt)), int(round(track_s / dt))
    e_int = np.zeros(robot.m)
    t0 = sim.time
    for k in range(n_b + n_t):
        t = sim.time - t0
        snap = robot.kinematics(sim.q, sim.v)
        target = reference.at(t)
        err = float(np.linalg.norm(target.x - snap.x))
        if k < n_b:
            learner.config.sigma = sigma_track if sigma_babble is None else sigma_babble
            x_b, xd_b, q_n = plan(t)
            e_int += (x_b - snap.x) * dt
            f = bab.stiffness * (x_b - snap.x) + bab.damping * (xd_b - snap.xd) + bab.integral * e_int
            u = learner.posture(snap) + snap.J.T @ f
            if bab.null_amplitude > 0 or bab.null_offset > 0:
                u = u + np.asarray(bab.null_gain, dtype=float) * (q_n - snap.q)
            if noise is not None and learner.config.sigma > 0:
                u = u + learner.config.sigma * (noise.inv_factor(snap) @ learner.rng.standard_normal(robot.nv))
            elif learner.config.sigma > 0:
                u = learner._explore(snap, u, None, None, None, True)
            learner.record(snap, u)
        else:
            learner.config.sigma = sigma_track
            if not err <= DIVERGED_ERR_M:
                hist.diverged_at = t
                break
            u = learner.command(snap, reference_acceleration(target, snap.x, snap.xd, learner.gains))
        u = learner.clip(snap, u)
        try:
            sim.step(u)
        except SimulationError:
            hist.diverged_at = t
            break
        learner.observe(sim.qacc)
        if k % every == every - 1:
            hist.add(sim.time, int(k >= n_b), err, learner)
            if callback is not None:
                callback(k, learner, sim)
    learner.config.sigma = sigma_track
    return hist
