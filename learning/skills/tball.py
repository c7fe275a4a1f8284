r"""T-ball on an arm: a bat on the hand swings at a ball on a tee; the ball should land in a
target zone. A joint-space DMP per joint imitates a designed swing, tracked by computed torque.

After the seed's T-ball application (Peters, Kober & Nguyen-Tuong 2008, Fig. 2; Peters & Schaal
2008, Neural Networks: imitation, then the episodic Natural Actor-Critic). The bat is a capsule
along the task frame's x axis (horizontal when the hand points down), so the wrist's last joint
and the base joint together swing it in a horizontal plane (:func:`robots.scenes.tball`).

Per-step rewards: ``-c |u_t / u_max|^2 dt`` summed over each primitive step (motor effort, the
``dt`` of the scene), and at the last step the landing term

.. math::

   r_H = -\Big(\frac{s - s^*}{\sigma_s}\Big)^2 - \Big(\frac{e}{\sigma_e}\Big)^2,

with ``s`` the landing point's distance from the tee along the desired direction and ``e`` its
lateral miss [m]. The ball is in the target zone when ``|s - s*| <= zone_depth`` and
``|e| <= zone_width``. A ball never hit lands at ``s = e = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from learning.policy_search.tasks import Settings
from learning.rwr import reward_weight
from robots.errors import InvalidValueError
from robots.scenes import TBall, tball

from .episode import Gains, Record, SceneEpisode
from .primitive import SkillTask, minimum_jerk_step

SETTINGS = Settings(sigma=2.0, batch_size=10, vanilla_rate=3.0, natural_rate=10.0, fd_delta=0.75,
                    power_variance=0.5625)  # fmt: skip
"""The methods' set-up on T-ball, in the scaled parameters (forcing units), tuned on seed 0 over
100 rollouts: the landing point moves about 7 mm per unit step of ``theta`` (Euclidean), so
exploration is small (parameter std 0.75, per-step std 2: about 0.0015 rad RMS on the joints;
four times that made FD's estimates noise) and so are the steps: Euclidean length 3 (30 made
FD and REINFORCE lose the ball), Fisher length 10 (2 gained 0.01 in 100 rollouts)."""

SWING_START = (0.0, -0.5, 0.0, -2.6, 0.0, 2.1, 0.785)
"""Joint positions [rad] of the Panda whose hand points down 0.32 m above the base plane, the bat
horizontal along the world x axis (the swing's middle)."""


@dataclass(frozen=True)
class Target:
    """Where the ball should land. ``direction``: desired horizontal direction from the tee [1],
    shape (2,); ``distance``: s* [m]; ``sigma_s``, ``sigma_e`` [m]: scales of the landing term;
    ``zone_depth``, ``zone_width`` [m]: half-sizes of the target zone; ``effort``: c [1/s];
    ``limit``: kappa [1], the weight of the excess over the arm's limits; ``temperature``: T of
    the EM methods' ``exp(R / T)`` [1] (returns near the start differ by about 0.1-1)."""

    direction: tuple[float, float] = (0.0, 1.0)
    distance: float = 0.56
    sigma_s: float = 0.1
    sigma_e: float = 0.1
    zone_depth: float = 0.05
    zone_width: float = 0.05
    effort: float = 0.05
    limit: float = 20.0
    temperature: float = 0.1


@dataclass(frozen=True)
class Stroke:
    """A designed swing: minimum-jerk moves of the base joint and of the wrist's last joint
    about ``q_mid``, from ``q_mid + back`` to ``q_mid + through``, in ``swing`` [s] after a
    ``wait`` [s] at rest, then ``follow`` [s] at rest. Offsets [rad], shape (n,)."""

    q_mid: tuple = SWING_START
    back: tuple = (-0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.65)
    through: tuple = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0, -0.65)
    wait: float = 0.1
    swing: float = 1.1
    follow: float = 0.1

    @property
    def duration(self) -> float:
        return self.wait + self.swing + self.follow

    def trajectory(self, dt: float) -> np.ndarray:
        """Joint positions at ``t_k = k dt``, shape (H+1, n) [rad]."""
        t = dt * np.arange(int(round(self.duration / dt)) + 1)
        s = minimum_jerk_step((t - self.wait) / self.swing)[:, None]
        back, through = np.asarray(self.back), np.asarray(self.through)
        return np.asarray(self.q_mid) + back + s * (through - back)


@dataclass(frozen=True)
class Flight:
    """A T-ball rollout judged. ``ret``: the return; ``landing``: the landing point (x, y) [m];
    ``along``: s [m]; ``lateral``: e [m]; ``hit``: the ball left the tee; ``in_zone``;
    ``effort``: ``sum |u/u_max|^2 dt`` [s]; ``peak_speed``, ``peak_torque`` [1]; ``aborted``;
    ``step_effort``: the effort per primitive step, shape (H,)."""

    ret: float
    landing: tuple[float, float]
    along: float
    lateral: float
    hit: bool
    in_zone: bool
    effort: float
    peak_speed: float
    peak_torque: float
    aborted: bool
    step_effort: np.ndarray


@dataclass
class TBallTask(SkillTask):
    """T-ball as a policy-search task (see the module docstring).

    Attributes (beyond :class:`SkillTask`): ``geometry`` (:class:`robots.scenes.TBall`),
    ``target`` (:class:`Target`), ``flight`` [s]: time after the movement for the ball to land.
    """

    name: str = "tball"
    geometry: TBall = field(default_factory=TBall)
    target: Target = field(default_factory=Target)
    demo: Stroke = field(default_factory=Stroke)
    flight: float = 0.8

    def scene_mjcf(self) -> str:
        return tball(self.robot, self.geometry)

    def build(self):
        scene = SceneEpisode(self.robot, self.scene_mjcf(), self.gains, None, 10)
        ball = scene.id("body", "ball")
        tee_top = self.geometry.tee[2]
        floor = self.geometry.ball_radius + 2e-3

        def probe(m, d):
            return d.xpos[ball].copy()

        def landed(m, d):  # on the floor, or at rest on the tee after the swing
            return d.xpos[ball][2] < min(floor, tee_top - 0.05)

        return scene, probe, landed

    def simulate(self, built, q_d, qd_d, qdd_d) -> tuple[Record, Flight]:
        scene, probe, landed = built
        scene.reset(q_d[0])
        record = scene.run(self.dt, q_d, qd_d, qdd_d, hold=self.flight, probe=probe, stop=landed)
        return record, self.judge(record, scene)

    def judge(self, record: Record, scene: SceneEpisode) -> Flight:
        """The landing point, the zone and the return of one recorded rollout."""
        tgt, tee = self.target, np.asarray(self.geometry.tee)
        u = np.asarray(tgt.direction, dtype=float)
        if u.shape != (2,) or not np.linalg.norm(u) > 0:
            raise InvalidValueError(f"target.direction: expected a non-zero (2,) vector, got {tgt.direction}")
        u = u / np.linalg.norm(u)
        end = record.probes[-1]
        hit = bool(np.linalg.norm(end[:2] - tee[:2]) > 0.02)
        # where the ball crossed the floor plane (its lowest point on a floor contact is z = radius)
        delta = end[:2] - tee[:2] if hit else np.zeros(2)
        along, lateral = float(delta @ u), float(delta @ np.array([-u[1], u[0]]))
        landing = tee[:2] + delta
        ball_term = -(((along - tgt.distance) / tgt.sigma_s) ** 2) - (lateral / tgt.sigma_e) ** 2
        ball_term -= tgt.limit * (max(0.0, record.peak_speed - 1.0) + record.peak_range)
        step_effort = self._step_effort(record, scene)
        ret = ball_term - tgt.effort * float(step_effort.sum())
        if record.aborted:
            ret = ball_term - 100.0  # an unstable simulation is never a good swing
        in_zone = bool(hit and abs(along - tgt.distance) <= tgt.zone_depth and abs(lateral) <= tgt.zone_width
                       and record.peak_speed <= 1.0)  # fmt: skip
        return Flight(float(ret), (float(landing[0]), float(landing[1])), along, lateral, hit, in_zone,
                      record.effort, record.peak_speed, record.peak_torque, record.aborted, step_effort)  # fmt: skip

    def _step_effort(self, record: Record, scene: SceneEpisode) -> np.ndarray:
        # primitive step k covers scene steps [k sub, (k + 1) sub); the flight after the
        # movement is charged to the last step
        sub = int(round(self.dt / scene.dt))
        trace = record.effort_trace
        out = np.zeros(self.horizon)
        n_full = min(len(trace) // sub, self.horizon)
        out[:n_full] = trace[: n_full * sub].reshape(n_full, sub).sum(axis=1)
        out[-1] += trace[n_full * sub :].sum()
        return out

    def positive_rewards(self, rewards: np.ndarray) -> np.ndarray:
        """For PoWER and eRWR: the return ``R <= 0`` as ``exp(R / T)`` at the last step, the
        transformation of returns into improper probabilities (Dayan & Hinton 1997), with the
        temperature ``T = target.temperature``."""
        out = np.zeros_like(rewards)
        tau = 1.0 / self.target.temperature
        out[:, -1] = [reward_weight(-ret, tau) for ret in rewards.sum(axis=1)]
        return out

    def success(self, outcome: Flight) -> bool:
        return outcome.in_zone

    def step_rewards(self, outcome: Flight) -> np.ndarray:
        r = -self.target.effort * outcome.step_effort
        r[-1] += outcome.ret + self.target.effort * float(outcome.step_effort.sum())
        return r


def make_tball(robot, demo: Stroke | None = None, n_bases: int = 10, gains: Gains | None = None, **kw) -> TBallTask:
    """The task on ``robot`` imitating ``demo`` (default :class:`Stroke`)."""
    demo = Stroke() if demo is None else demo
    kw.setdefault("settings", SETTINGS)
    gains = Gains() if gains is None else gains
    return TBallTask.imitating(robot, demo.trajectory(0.01), 0.01, n_bases, gains, demo=demo, **kw)
