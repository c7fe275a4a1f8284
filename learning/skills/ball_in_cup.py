r"""Ball-in-a-cup (kendama) on an arm: a joint-space DMP per joint, imitated from a designed
pumping swing, tracked by computed torque, improved by policy search.

After Kober & Peters (2008, NIPS, "Policy search for motor primitives in robotics"; 2011,
Machine Learning 84: a demonstration that misses, then PoWER) as used by Peters, Kober &
Nguyen-Tuong (2008). The cup is fixed to the hand, the ball hangs on a string of length L
(:func:`robots.scenes.ball_in_cup`); neither is known to the controller.

Return of one rollout (a terminal reward, placed at the last step):

.. math::

   R = \begin{cases}
       \rho + (1 - \rho)\,\exp(-\alpha d^2) & \text{if the ball passes the rim plane moving down,}\\
       \rho\,\exp(-\beta\,\Delta z^2) & \text{otherwise,}
       \end{cases}
   \qquad \text{times } \exp(-\kappa\,e),

with ``d`` [m] the distance from the cup's axis at the best downward rim crossing (Kober &
Peters: the reward at the moment the ball passes the rim, ``exp(-alpha d^2)``), ``Delta z`` [m]
how far the ball's highest point stays below the rim (the stated shaping: without it every
rollout that never reaches the rim scores 0 and the early rollouts have no gradient), and ``e``
the excess over the arm's limits, ``max(0, max |qd|/v_max - 1)`` plus the largest excursion
beyond the position limits [rad]. A catch is the ball at rest inside the cup at the end.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from learning.policy_search.tasks import Settings
from robots.errors import InvalidValueError
from robots.scenes import BallInCup, ball_in_cup

from .episode import Gains, Record, SceneEpisode
from .primitive import SkillTask, minimum_jerk_step

SETTINGS = Settings(sigma=30.0, batch_size=20, vanilla_rate=30.0, natural_rate=1.0, fd_delta=10.0,
                    power_variance=100.0)  # fmt: skip
"""The methods' set-up on ball-in-a-cup, in the scaled parameters (forcing units): exploration
of about 0.012 rad RMS on the joints for PoWER and FD (std 10) and for the per-step methods
(std 30), 20 rollouts per gradient estimate, PoWER's variance bounded to [0.1, 10] times 100."""


@dataclass(frozen=True)
class Reward:
    """Constants of the return. alpha [1/m^2], beta [1/m^2], rho [1] (the crossing floor),
    kappa [1] (limit penalty)."""

    alpha: float = 200.0
    beta: float = 20.0
    rho: float = 0.3
    kappa: float = 10.0


@dataclass(frozen=True)
class Swing:
    r"""A designed demonstration: a horizontal pumping swing of joint 1 near the pendulum's
    frequency, then one catching move.

    ``q(t) = q0 + e_1 A min(t / t_ramp, 1) sin(omega t) w(t) + sum_j dq_j S((t - t_c) / T_c)``,
    with ``w`` fading the pumping out over ``T_c`` from ``t_c`` and ``S`` the minimum-jerk step
    (0 before, 1 after).

    Attributes:
        amplitude: A [rad]. omega: pumping frequency [rad/s] (pendulum: ``sqrt(g / L)``).
        ramp: t_ramp [s]. catch_time: t_c [s]. catch_duration: T_c [s].
        catch: joint offsets of the catching move [rad], shape (n,).
        duration: movement time [s].
    """

    amplitude: float = 0.12
    omega: float = 5.2
    ramp: float = 0.5
    catch_time: float = 3.5
    catch_duration: float = 0.4
    catch: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    duration: float = 4.5

    def trajectory(self, q0, dt: float) -> np.ndarray:
        """Joint positions at ``t_k = k dt``, shape (H+1, n) [rad]."""
        q0 = np.asarray(q0, dtype=float)
        t = dt * np.arange(int(round(self.duration / dt)) + 1)
        step = minimum_jerk_step((t - self.catch_time) / self.catch_duration)
        pump = self.amplitude * np.minimum(t / self.ramp, 1.0) * np.sin(self.omega * t) * (1.0 - step)
        q = np.tile(q0, (len(t), 1))
        q[:, 0] += pump
        return q + step[:, None] * np.asarray(self.catch, dtype=float)


CATCHING_SWING = Swing(
    amplitude=0.2184, omega=4.879, catch_time=3.5326, catch_duration=0.2964,
    catch=(0.368, -0.129, 0.0, 0.0285, 0.0, -0.1575, 0.0), duration=4.129,
)  # fmt: skip
"""A swing whose 30-basis DMP reproduction catches the ball on the Panda (d = 9 mm at the rim,
0.85 of the speed limits, 0.28 of the torque limits): found by a cross-entropy search over the
seven numbers of :class:`Swing` (pumping amplitude and frequency, catch time and duration,
offsets of joints 1, 2, 4 with joint 6 keeping the cup upright), 12 generations of 16."""

DEMONSTRATION = dataclasses.replace(CATCHING_SWING, catch=(0.308,) + CATCHING_SWING.catch[1:])
"""The demonstration: :data:`CATCHING_SWING` with the base joint's catching offset 0.06 rad
short, so that the ball passes the rim 7 cm from the cup's axis and is not caught."""


@dataclass(frozen=True)
class Outcome:
    """A ball-in-a-cup rollout judged. ``ret``: the return R; ``crossed``: the ball passed the rim
    plane moving down; ``distance``: ``d`` at the best such crossing [m] (inf if none);
    ``gap``: ``Delta z`` [m]; ``caught``: ball inside the cup at the end; ``peak_speed``,
    ``peak_torque``: ``max |qd|/v_max``, ``max |u|/u_max`` [1]; ``aborted``."""

    ret: float
    crossed: bool
    distance: float
    gap: float
    caught: bool
    peak_speed: float
    peak_torque: float
    aborted: bool


def ball_probe(scene: SceneEpisode):
    """``probe(model, data)``: the ball centre relative to the rim centre, in the cup frame [m], (3,)."""
    ball, rim, cup = scene.id("site", "ball"), scene.id("site", "cup_rim"), scene.id("body", "cup")

    def probe(m, d):
        return d.xmat[cup].reshape(3, 3).T @ (d.site_xpos[ball] - d.site_xpos[rim])

    return probe


def judge(record: Record, geometry: BallInCup, reward: Reward = Reward(), settle: int = 20) -> Outcome:
    """The return and the catch of one recorded rollout (probes from :func:`ball_probe`).

    Args:
        record: the rollout; ``record.probes`` shape (K, 3), ball relative to rim, cup frame [m].
        geometry: the scene's geometry (cup radius and depth).
        settle: recorded samples at the end over which the ball must stay inside the cup.
    """
    p = record.probes
    z = p[:, 2]
    down = np.flatnonzero((z[:-1] > 0.0) & (z[1:] <= 0.0))
    # the crossing point, linear between the two samples around it
    a = z[down] / (z[down] - z[down + 1])
    xy = p[down, :2] + a[:, None] * (p[down + 1, :2] - p[down, :2])
    dist = np.linalg.norm(xy, axis=1)
    crossed = bool(len(dist))
    best = float(dist.min()) if crossed else float("inf")
    gap = max(0.0, -float(z.max()))
    r = (
        reward.rho + (1 - reward.rho) * np.exp(-reward.alpha * best**2)
        if crossed
        else reward.rho * np.exp(-reward.beta * gap**2)
    )
    excess = max(0.0, record.peak_speed - 1.0) + record.peak_range
    r = 0.0 if record.aborted else float(r * np.exp(-reward.kappa * excess))
    tail = p[-int(settle) :]
    inner = geometry.cup_radius - 0.5 * geometry.ball_radius
    caught = bool(
        not record.aborted
        and np.all(np.linalg.norm(tail[:, :2], axis=1) < inner)
        and np.all(tail[:, 2] < 0.0)
        and np.all(tail[:, 2] > -geometry.cup_depth)
    )
    return Outcome(r, crossed, best, gap, caught, record.peak_speed, record.peak_torque, record.aborted)


@dataclass
class BallInCupTask(SkillTask):
    """Ball-in-a-cup as a policy-search task (see the module docstring for the return).

    Attributes (beyond :class:`SkillTask`): ``geometry`` (:class:`robots.scenes.BallInCup`),
    ``reward`` (:class:`Reward`), ``payload`` [kg]: the controller's estimate of the cup's mass
    at the task point (gravity compensation of the held object), ``hold`` [s] after the movement
    before the catch is judged.
    """

    name: str = "ball_in_cup"
    geometry: BallInCup = field(default_factory=BallInCup)
    reward: Reward = field(default_factory=Reward)
    demo: Swing = None
    payload: float = 0.05
    hold: float = 0.6

    def success(self, outcome: Outcome) -> bool:
        return outcome.caught

    def scene_mjcf(self) -> str:
        return ball_in_cup(self.robot, self.geometry)

    def build(self):
        controller = self.robot.with_payload(self.payload) if self.payload > 0 else self.robot
        scene = SceneEpisode(self.robot, self.scene_mjcf(), self.gains, controller, 5)
        return scene, ball_probe(scene)

    def simulate(self, scene_and_probe, q_d, qd_d, qdd_d) -> tuple[Record, Outcome]:
        scene, probe = scene_and_probe
        scene.reset(q_d[0])
        record = scene.run(self.dt, q_d, qd_d, qdd_d, hold=self.hold, probe=probe)
        return record, judge(record, self.geometry, self.reward)


def make_ball_in_cup(robot, demo: Swing | None = None, n_bases: int = 30, gains: Gains | None = None, **kw):
    """The task on ``robot`` imitating ``demo`` (default :data:`DEMONSTRATION`) from the arm's home."""
    if n_bases < 2:
        raise InvalidValueError(f"n_bases: expected >= 2, got {n_bases}")
    demo = DEMONSTRATION if demo is None else demo
    kw.setdefault("settings", SETTINGS)
    gains = Gains() if gains is None else gains
    return BallInCupTask.imitating(robot, demo.trajectory(robot.q_home, 0.01), 0.01, n_bases, gains, demo=demo, **kw)
