r"""The one training loop of the online learners, its history, and the hand-over schedule.

:func:`train` runs a behaviour -- an :class:`osc.controller.Controller` whose law either records
for the learner (babbling: :class:`~learning.babbling.Exploring`) or is the learner's own law
with exploration (:func:`~learning.laws.learned_law` with ``explore=True``) -- in a simulation
and lets the learner observe every step. One phase per call; an experiment chains phases
(babbling, an on-policy hold, tracking) and probes between them. Per step::

    command = behaviour.command(t, snap)            # the learner acts or records
    sim.step(applied)                               # applied = command.u (clipped to the limits if asked)
    snap = robot.kinematics(sim.q, sim.v)           # also the next step's snapshot
    learner.observe(sim.qacc, snap, applied)        # relabel, weight, update
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from robots.errors import InvalidValueError, SimulationError

from .relabelling import ObservationError

DIVERGED_ERR_M = 0.2
"""Task error [m] beyond which an online run counts as diverged."""
BABBLING, TRACKING = 0, 1


@dataclasses.dataclass
class History:
    """Learning curve, one row per ``every`` steps: time [s] (simulated), phase (0 babbling,
    1 tracking), task error [m], fields, tau, ESS fraction, mean sample weight since the last row."""

    t: list = dataclasses.field(default_factory=list)
    phase: list = dataclasses.field(default_factory=list)
    err: list = dataclasses.field(default_factory=list)
    fields: list = dataclasses.field(default_factory=list)
    tau: list = dataclasses.field(default_factory=list)
    ess: list = dataclasses.field(default_factory=list)
    omega: list = dataclasses.field(default_factory=list)
    diverged_at: float | None = None
    """Time [s] from the start of the phase at which tracking diverged (None: it did not)."""
    row_s: float | None = None
    """Simulated seconds per row (``every`` control steps; :func:`train` sets it)."""

    KEYS = ("t", "phase", "err", "fields", "tau", "ess", "omega")

    def arrays(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in self.KEYS}

    def add(self, t: float, phase: int, err: float, learner, omega: float) -> None:
        """Append one row: time [s], phase, task error [m], the learner's state, mean weight."""
        for key, val in zip(
            self.KEYS, (t, phase, err, learner.fields.n_fields_, learner.tau, learner.ess_fraction, omega), strict=True
        ):
            getattr(self, key).append(val)

    def extend(self, other: History) -> History:
        """Append ``other``'s rows (a later phase); its divergence, if any, is kept."""
        if self.row_s is not None and other.row_s is not None and not math.isclose(other.row_s, self.row_s):
            raise InvalidValueError(f"History.extend: rows of {other.row_s} s after rows of {self.row_s} s")
        if self.row_s is None:
            self.row_s = other.row_s
        for key in self.KEYS:
            getattr(self, key).extend(getattr(other, key))
        if other.diverged_at is not None:
            self.diverged_at = other.diverged_at
        return self


def train(
    learner,
    sim,
    behaviour,
    duration_s: float,
    phase: int = TRACKING,
    clip_torques: bool = False,
    every: int = 100,
    progress=None,
    callback=None,
    diverged_err: float = DIVERGED_ERR_M,
) -> History:
    """Run ``behaviour`` for ``duration_s`` [s] from ``sim``'s state, the learner observing
    every step (module docstring); the behaviour's clock starts at 0.

    Args:
        learner: :class:`~learning.learner.OnlineRWR`.
        sim: :class:`robots.Simulation` (the plant; it may differ from ``learner.robot``).
        behaviour: :class:`osc.controller.Controller` (reset here).
        phase: :data:`BABBLING` or :data:`TRACKING`; only tracking stops on divergence (task
            error above ``diverged_err`` [m], or a simulation error; ``History.diverged_at``).
        clip_torques: clip commands to the robot's torque limits; the learner is told the
            torque really applied.
        every: steps per history row; ``progress(dt_sim, learner, err)`` and
            ``callback(step, learner, sim)`` run then.
    """
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise InvalidValueError(f"duration_s: expected a finite value >= 0 s, got {duration_s}")
    robot, dt = learner.robot, sim.dt
    u_max = np.where(robot.u_max > 0, robot.u_max, np.inf)
    hist = History(row_s=every * dt)
    behaviour.reset()
    t0 = sim.time
    snap = robot.kinematics(sim.q, sim.v)
    omega_sum, err = 0.0, 0.0
    for k in range(int(round(duration_s / dt))):
        t = sim.time - t0
        u = behaviour.command(t, snap).u
        err = float(np.linalg.norm(behaviour.last_target.x - snap.x))
        if phase == TRACKING and not err <= diverged_err:
            hist.diverged_at = t
            break
        applied = np.minimum(np.maximum(u, -u_max), u_max) if clip_torques else u
        try:
            sim.step(applied)
        except SimulationError:
            hist.diverged_at = t if phase == TRACKING else 0.0
            break
        snap = robot.kinematics(sim.q, sim.v)
        try:
            omega_sum += learner.observe(sim.qacc, snap, applied if clip_torques else None)
        except ObservationError:  # the arm blew up without a MuJoCo warning: diverged
            hist.diverged_at = t if phase == TRACKING else 0.0
            break
        if k % every == every - 1:
            hist.add(sim.time, phase, err, learner, omega_sum / every)
            omega_sum = 0.0
            if progress is not None:
                progress(every * dt, learner, err)
            if callback is not None:
                callback(k, learner, sim)
    return hist


class SoftStart:
    r"""``reference`` on a clock that starts at rest: ``x_d(s(t))`` with
    ``s'(t) = (1 - cos(pi t / T)) / 2`` for ``t < T`` (``T = ramp_s``), then ``s = t - T / 2``.

    Desired velocity and acceleration start at zero (``xd = x_d' s'``,
    ``xdd = x_d'' s'^2 + x_d' s''``), so the learned law takes over from babbling without the
    step in ``xdd_ref`` (``K_d |xd_d(0)|``, about 18 m/s^2 on the planar figure-eight) that
    would throw the arm out of the babbled states. With ``T`` two periods, the phase after the
    ramp is that of ``reference`` at the same time modulo a period.
    """

    def __init__(self, reference, ramp_s: float) -> None:
        if not (math.isfinite(ramp_s) and ramp_s >= 0):
            raise InvalidValueError(f"ramp_s: expected a finite value >= 0 s, got {ramp_s}")
        self.reference, self.ramp_s = reference, float(ramp_s)
        self.period = getattr(reference, "period", math.inf)

    def at(self, t: float):
        T = self.ramp_s
        if t >= T:
            return self.reference.at(t - T / 2)
        a = math.pi * t / T
        s = t / 2 - T / (2 * math.pi) * math.sin(a)
        sd, sdd = (1 - math.cos(a)) / 2, math.pi / (2 * T) * math.sin(a)
        tg = self.reference.at(s)
        return type(tg)(tg.x, tg.xd * sd, tg.xdd * sd * sd + tg.xd * sdd)


class Handover:
    """The reference of the first tracking phase: hold ``reference``'s start point at rest for
    ``hold_s`` [s] (on-policy learning in a calm regime: the reward settles the null space before
    the arm moves), then ``reference`` through a :class:`SoftStart` of ``ramp_s`` [s]."""

    def __init__(self, reference, hold_s: float, ramp_s: float) -> None:
        self.reference, self.hold_s = reference, float(hold_s)
        self.start = SoftStart(reference, ramp_s) if ramp_s > 0 else reference
        tg = reference.at(0.0)
        self._hold = type(tg)(tg.x, np.zeros_like(tg.xd), np.zeros_like(tg.xdd))
        self.period = math.inf

    def at(self, t: float):
        return self._hold if t < self.hold_s else self.start.at(t - self.hold_s)


class Shifted:
    """``reference`` from time ``offset`` [s] on: ``at(t) = reference.at(t + offset)`` (a later
    chunk of one continuous schedule)."""

    def __init__(self, reference, offset: float) -> None:
        self.reference, self.offset = reference, float(offset)
        self.period = getattr(reference, "period", math.inf)

    def at(self, t: float):
        return self.reference.at(t + self.offset)
