"""Motor skills on the Panda: the scenes' physics, the catch detector, the imitation start, the
feasibility of ball-in-a-cup and a short learning run (learning.skills, robots.scenes)."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from learning.skills import SceneEpisode, make_ball_in_cup
from learning.skills.ball_in_cup import CATCHING_SWING, DEMONSTRATION, ball_probe, judge
from learning.skills.learn import learn
from learning.skills.tball import make_tball
from robots.errors import InvalidValueError
from robots.scenes import BallInCup, ball_in_cup, tball

G = 9.81


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def _hold(robot, seconds: float, dt: float = 0.01):
    """A reference holding the arm at home: q_d, qd_d, qdd_d, shape (K, 7) each."""
    k = int(round(seconds / dt)) + 1
    q = np.tile(robot.q_home, (k, 1))
    return q, np.zeros_like(q), np.zeros_like(q)


def _rim(scene: SceneEpisode) -> np.ndarray:
    return scene.data.site_xpos[scene.id("site", "cup_rim")].copy()


def _untethered(panda, offset):
    """The cup scene with a free ball released at rim + offset [m] (world), the arm at home."""
    probe_scene = SceneEpisode(panda, ball_in_cup(panda))
    probe_scene.reset(panda.q_home)
    start = _rim(probe_scene) + np.asarray(offset)
    scene = SceneEpisode(panda, ball_in_cup(panda, untethered_at=start), record_every=5)
    scene.reset(panda.q_home)
    return scene


def test_string_length_is_conserved_while_swinging(panda):
    """Sum of the chain's segment lengths equals L (tolerance 1e-9 m: exact in the chain's
    generalised coordinates, so this catches a scene-building error, not drift), and the ball
    never gets farther than L from the anchor (tolerance 1e-9 m) through 1.5 s of pumping."""
    geometry = BallInCup()
    scene = SceneEpisode(panda, ball_in_cup(panda, geometry), record_every=5)
    n = geometry.n_links
    bodies = [scene.id("body", f"string_{i}") for i in range(1, n + 1)]
    ball, anchor = scene.id("site", "ball"), scene.id("site", "string_anchor")

    def probe(m, d):
        pts = np.vstack([d.xpos[bodies], d.site_xpos[ball]])
        rel = pts[-1] - d.site_xpos[anchor]
        return [np.linalg.norm(np.diff(pts, axis=0), axis=1).sum(), np.linalg.norm(rel), np.linalg.norm(rel[:2])]

    q = DEMONSTRATION.trajectory(panda.q_home, 0.01)[:151]
    qd = np.gradient(q, 0.01, axis=0)
    scene.reset(q[0])
    rec = scene.run(0.01, q, qd, np.gradient(qd, 0.01, axis=0), probe=probe)
    assert not rec.aborted
    length, reach = rec.probes[:, 0], rec.probes[:, 1]
    assert np.max(np.abs(length - geometry.string_length)) < 1e-9, f"{np.max(np.abs(length - 0.35))=}"
    assert np.max(reach) < geometry.string_length + 1e-9, f"{np.max(reach)=}"
    assert abs(reach[0] - geometry.string_length) < 1e-9  # hanging at rest: taut
    assert np.max(rec.probes[:, 2]) > 0.05, f"{np.max(rec.probes[:, 2])=}"  # the ball did swing


def test_released_ball_falls_at_g(panda):
    """A ball released 0.5 m beside the cup: the second difference of its height over the
    recorded 5 ms steps is -g (tolerance 1e-6 m/s^2), and its height after k steps follows the
    semi-implicit Euler parabola z_k = z_0 - g dt^2 k (k + 1) / 2 (tolerance 1e-9 m; read from
    qpos: MuJoCo's xpos after a step is that of the step's start)."""
    scene = _untethered(panda, (0.5, 0.0, 0.1))
    adr = scene.model.jnt_qposadr[scene.id("joint", "ball")]
    q, qd, qdd = _hold(panda, 0.3)
    rec = scene.run(0.01, q, qd, qdd, probe=lambda m, d: d.qpos[adr : adr + 3].copy())
    z, h = rec.probes[:, 2], 5 * scene.dt
    acc = np.diff(z, 2) / h**2
    assert np.max(np.abs(acc + G)) < 1e-6, f"{acc.min()=}, {acc.max()=}"
    k = 5 * np.arange(len(z))
    assert np.max(np.abs(z - (z[0] - G * scene.dt**2 * k * (k + 1) / 2))) < 1e-9
    assert np.allclose(rec.probes[:, :2], rec.probes[0, :2], atol=1e-12)


@pytest.mark.parametrize(
    "offset, caught",
    [((0.0, 0.0, 0.1), True), ((0.01, -0.01, 0.15), True), ((0.09, 0.0, 0.1), False), ((0.0, -0.12, 0.05), False)],
)
def test_a_dropped_ball_is_detected_in_the_cup_or_not(panda, offset, caught):
    """Dropped above the opening it passes the rim moving down within the cup's radius and
    rests inside; dropped beside the cup it does neither (no ball-cup contact is needed for
    the miss: its centre is 0.09-0.12 m off the axis, the cup's outer radius is 0.044 m)."""
    geometry = BallInCup()
    scene = _untethered(panda, offset)
    rec = scene.run(0.01, *_hold(panda, 0.8), probe=ball_probe(scene))
    out = judge(rec, geometry)
    assert not rec.aborted
    assert out.caught is caught, f"{offset=}: {out}"
    if caught:
        assert out.crossed and out.distance < 0.02, f"{out.distance=}"
        rest = rec.probes[-1]
        # resting on the bottom: centre one radius above it (tolerance 3 mm of contact softness)
        assert abs(rest[2] - (-geometry.cup_depth + geometry.ball_radius)) < 3e-3, f"{rest=}"
    else:
        assert out.distance > 0.08, f"{out.distance=}"


def test_dmp_imitates_the_demonstration(panda):
    """The 30-basis DMP per joint reproduces the first 3 s of pumping within 0.035 rad (joint 1
    swings +-0.22 rad; the fit is a locally weighted regression, not an interpolation); the
    0.3 s catching move, about two basis spacings (0.14 s), is smoothed: within 0.11 rad."""
    task = make_ball_in_cup(panda)
    demo = DEMONSTRATION.trajectory(panda.q_home, 0.01)
    y = task.integrate(task.theta0[None]).y[0]
    err = np.abs(y - demo).max(axis=1)
    t = task.dt * np.arange(len(err))
    assert np.max(err[t < 3.0]) < 0.035, f"{np.max(err[t < 3.0])=}"
    assert np.max(err) < 0.11, f"{np.max(err)=}"
    assert np.ptp(y[:, 0]) > 0.4


def test_imitation_start_misses_by_centimetres_and_a_catch_exists(panda):
    """The imitated demonstration passes the rim 3-12 cm from the axis and is not caught; the
    reproduced :data:`CATCHING_SWING` catches within the Panda's speed and torque limits."""
    start = make_ball_in_cup(panda)
    out = start.run_reference(start.references(start.integrate(start.theta0[None]))[0])
    assert not out.caught and out.crossed and 0.03 < out.distance < 0.12, f"{out}"
    feasible = make_ball_in_cup(panda, CATCHING_SWING)
    win = feasible.run_reference(feasible.references(feasible.integrate(feasible.theta0[None]))[0])
    assert win.caught and win.peak_speed < 1.0 and win.peak_torque < 1.0, f"{win}"
    assert win.ret > 0.9


def test_tball_start_hits_the_ball_and_misses_the_zone(panda):
    """The imitated swing hits the ball off the tee (it travels > 0.3 m along the desired
    direction) within the speed limits, short of the target zone."""
    task = make_tball(panda)
    out = task.run_reference(task.references(task.integrate(task.theta0[None]))[0])
    assert out.hit and out.along > 0.3 and out.peak_speed < 1.0, f"{out}"
    assert not out.in_zone
    r = task.step_rewards(out)
    assert r.shape == (task.horizon,) and abs(r.sum() - out.ret) < 1e-12


def test_short_learning_run_improves_the_return(panda):
    """PoWER on ball-in-a-cup from the imitation start, 30 rollouts, seed 0: the mean policy's
    return rises from 0.56 (rim passed 7 cm off the axis) by more than 0.2, and some
    exploration rollout catches the ball (the run takes about 15 s: the slowest test here)."""
    task = make_ball_in_cup(panda)
    curve = learn(task, "power", 30, seed=0, eval_every=30)
    assert curve.final_return > curve.initial_return + 0.2, f"{curve.returns=}"
    assert curve.first_success_rollout is not None, f"{curve.explored_returns=}"
    assert len(curve.explored_returns) == 30 and list(curve.rollouts) == [0, 30]


def test_bad_inputs_raise(panda):
    with pytest.raises(InvalidValueError, match="n_links"):
        ball_in_cup(panda, BallInCup(n_links=1))
    with pytest.raises(InvalidValueError, match="cup_radius"):
        ball_in_cup(panda, BallInCup(ball_radius=0.05))
    from robots.scenes import TBall

    with pytest.raises(InvalidValueError, match="tee"):
        tball(panda, TBall(tee=(0.5, 0.0, 0.01)))
    scene = SceneEpisode(panda, ball_in_cup(panda))
    with pytest.raises(InvalidValueError, match="no site named"):
        scene.id("site", "nope")
    with pytest.raises(InvalidValueError, match="reference"):
        scene.run(0.01, np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6)))
