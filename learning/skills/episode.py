r"""One episode of a motor skill: a joint trajectory tracked by computed torque in a MuJoCo scene.

The controller knows only the arm's Pinocchio model (plus, optionally, a payload estimate at the
task point); the scene's objects (cup, string, ball, bat) are unmodelled loads. The joint-space
computed-torque law (Craig 1989, ch. 10; Siciliano et al. 2009, eq. 8.57):

.. math::

   u = M(q)\,\big(\ddot q_d + K_d(\dot q_d - \dot q) + K_p(q_d - q)\big) + h(q, \dot q),
   \qquad K_p = \omega_n^2,\; K_d = 2\zeta\omega_n,

clipped to the torque limits at the actuator, at the scene's time step (1 kHz). The reference
``(q_d, qd_d, qdd_d)`` is sampled at the primitive's step and held piecewise-linearly in
between. Shapes: ``n`` arm joints, ``K`` reference samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.checks import as_array
from robots.errors import InvalidValueError, SimulationError


@dataclass(frozen=True)
class Gains:
    """Computed-torque gains: natural frequency ``omega_n`` [rad/s] and damping ratio ``zeta`` [1]."""

    omega_n: float = 40.0
    zeta: float = 1.0


class ComputedTorque:
    r"""``u = clip(M (qdd_d + Kd (qd_d - qd) + Kp (q_d - q)) + h, -u_max, u_max)`` from one
    Pinocchio snapshot of ``robot`` per step (the model the controller believes in).

    Args:
        robot: :class:`robots.Robot` whose ``kinematics`` gives ``M`` and ``h``.
        gains: :class:`Gains`.
    """

    def __init__(self, robot, gains: Gains = Gains()) -> None:
        if not (gains.omega_n > 0 and gains.zeta > 0):
            raise InvalidValueError(f"gains: expected omega_n > 0 rad/s and zeta > 0, got {gains}")
        self.robot = robot
        self.kp = gains.omega_n**2
        self.kd = 2.0 * gains.zeta * gains.omega_n
        self.u_max = np.asarray(robot.u_max, dtype=float)

    def unclipped(self, q, v, q_d, qd_d, qdd_d) -> np.ndarray:
        """The law before the torque limits [N m], shape (n,); state and reference shape (n,) each."""
        s = self.robot.kinematics(q, v)
        return s.M @ (qdd_d + self.kd * (qd_d - s.v) + self.kp * (q_d - s.q)) + s.h

    def __call__(self, q, v, q_d, qd_d, qdd_d) -> np.ndarray:
        """Torque [N m], shape (n,), clipped to ``robot.u_max``."""
        return np.clip(self.unclipped(q, v, q_d, qd_d, qdd_d), -self.u_max, self.u_max)


@dataclass(frozen=True)
class Record:
    """What an episode recorded. ``t`` [s], shape (K,); ``qpos``: the scene's full ``qpos`` at
    ``t`` (for rendering), shape (K, nq); ``probes``: the scene-specific values returned by the
    probe at ``t``, shape (K, p); ``peak_speed``: ``max_t |qd_i| / v_max_i`` [1];
    ``peak_torque``: ``max_t |u_i| / u_max_i`` of the unclipped command [1]; ``peak_range``: the
    largest excursion beyond the position limits [rad] (0 within); ``aborted``: the simulation
    became unstable (MuJoCo warning or non-finite state) and stopped early; ``effort``:
    ``sum_t |u_t / u_max|^2 dt`` [s]."""

    t: np.ndarray
    qpos: np.ndarray
    probes: np.ndarray
    peak_speed: float
    peak_torque: float
    peak_range: float
    effort: float
    aborted: bool
    effort_trace: np.ndarray


class SceneEpisode:
    """Runs reference trajectories on a compiled scene whose first ``n`` joints are the arm's.

    Args:
        robot: the arm (limits and the controller's model, see ``controller_robot``).
        mjcf: the scene's MJCF text (e.g. :func:`robots.scenes.ball_in_cup`).
        gains: computed-torque gains.
        controller_robot: the model the controller uses (default ``robot``; e.g.
            ``robot.with_payload(m)`` for a payload estimate of a held object).
        record_every: keep one sample in ``record_every`` steps [1].
    """

    def __init__(self, robot, mjcf: str, gains: Gains = Gains(), controller_robot=None, record_every: int = 10):
        self.robot = robot
        self.model = mujoco.MjModel.from_xml_string(mjcf)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.n = robot.nv
        self.control = ComputedTorque(robot if controller_robot is None else controller_robot, gains)
        self.record_every = int(record_every)

    def id(self, kind: str, name: str) -> int:
        """MuJoCo id of the object ``name`` of ``kind`` ("body", "site", "geom", "joint")."""
        obj = {"body": mujoco.mjtObj.mjOBJ_BODY, "site": mujoco.mjtObj.mjOBJ_SITE,
               "geom": mujoco.mjtObj.mjOBJ_GEOM, "joint": mujoco.mjtObj.mjOBJ_JOINT}[kind]  # fmt: skip
        i = mujoco.mj_name2id(self.model, obj, name)
        if i < 0:
            raise InvalidValueError(f"the scene has no {kind} named {name!r}")
        return i

    def reset(self, q0) -> None:
        """Arm at ``q0`` [rad], shape (n,), everything at rest, objects at their model positions."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[: self.n] = as_array(q0, (self.n,), "q0")
        mujoco.mj_forward(self.model, self.data)

    def run(self, ref_dt: float, q_d, qd_d, qdd_d, hold: float = 0.0, probe=None, stop=None) -> Record:
        """Track the reference from the current state, then hold its last sample for ``hold`` [s].

        Args:
            ref_dt: sample time of the reference [s] (a multiple of the scene's step).
            q_d, qd_d, qdd_d: reference [rad, rad/s, rad/s^2], shape (K, n) each.
            probe: ``probe(model, data) -> array (p,)`` called at every recorded step.
            stop: ``stop(model, data) -> bool`` checked at every recorded step: end early.
        """
        q_d, qd_d, qdd_d = (np.asarray(a, dtype=float) for a in (q_d, qd_d, qdd_d))
        if q_d.ndim != 2 or q_d.shape[1] != self.n or qd_d.shape != q_d.shape or qdd_d.shape != q_d.shape:
            raise InvalidValueError(f"reference: expected three arrays of shape (K, {self.n}), got "
                                    f"{q_d.shape}, {qd_d.shape}, {qdd_d.shape}")  # fmt: skip
        sub = int(round(ref_dt / self.dt))
        if sub < 1 or abs(sub * self.dt - ref_dt) > 1e-9:
            raise InvalidValueError(f"ref_dt: expected a multiple of the scene step {self.dt} s, got {ref_dt}")
        m, d, n = self.model, self.data, self.n
        # the reference at every scene step, piecewise-linear between samples, then held at rest
        k_ref = q_d.shape[0]
        n_hold = int(round(hold / self.dt))
        steps = (k_ref - 1) * sub + n_hold
        pos = np.minimum(np.arange(steps + 1) / sub, k_ref - 1)
        i = np.minimum(pos.astype(int), k_ref - 2)
        a = (pos - i)[:, None]
        ref = [(1 - a) * x[i] + a * x[i + 1] for x in (q_d, qd_d, qdd_d)]
        ref[1][(k_ref - 1) * sub + 1 :] = 0.0
        ref[2][(k_ref - 1) * sub + 1 :] = 0.0
        qr, vr, ar = ref
        u_raw = np.zeros((steps, n))
        vs = np.zeros((steps, n))
        qs = np.zeros((steps, n))
        ts, qpos, probes = [], [], []
        aborted = False
        u_max, control = self.control.u_max, self.control
        done = steps
        for k in range(steps + 1):
            if k % self.record_every == 0:
                ts.append(d.time)
                qpos.append(d.qpos.copy())
                if probe is not None:
                    probes.append(probe(m, d))
                if stop is not None and stop(m, d):
                    done = k
                    break
            if k == steps:
                break
            q, v = d.qpos[:n].copy(), d.qvel[:n].copy()
            qs[k], vs[k] = q, v
            u = control.unclipped(q, v, qr[k], vr[k], ar[k])
            u_raw[k] = u
            d.qfrc_applied[:n] = np.clip(u, -u_max, u_max)
            mujoco.mj_step(m, d)
            if not (math.isfinite(d.qvel.sum()) and not d.warning.number.any()):
                aborted, done = True, k + 1
                break
        u_raw, vs, qs = u_raw[:done], vs[:done], qs[:done]
        v_max = np.asarray(self.robot.v_max, dtype=float)
        q_lo, q_hi = np.asarray(self.robot.q_min), np.asarray(self.robot.q_max)
        ratio = lambda x: float(np.max(x)) if x.size else 0.0  # noqa: E731
        peak_v, peak_u = ratio(np.abs(vs) / v_max), ratio(np.abs(u_raw) / u_max)
        peak_q = ratio(np.maximum(qs - q_hi, q_lo - qs))
        trace = np.sum((np.clip(u_raw, -u_max, u_max) / u_max) ** 2, axis=1) * self.dt
        return Record(
            t=np.array(ts),
            qpos=np.array(qpos),
            probes=np.array(probes) if probes else np.zeros((len(ts), 0)),
            peak_speed=peak_v,
            peak_torque=peak_u,
            peak_range=max(peak_q, 0.0),
            effort=float(trace.sum()),
            aborted=aborted,
            effort_trace=trace,
        )


def require_stable(record: Record) -> Record:
    """``record`` if it ran to the end; otherwise raise :class:`SimulationError`."""
    if record.aborted:
        raise SimulationError(f"the scene became unstable at t = {record.t[-1]:.3f} s")
    return record
