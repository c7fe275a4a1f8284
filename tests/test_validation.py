"""The user errors once accepted silently or raised as raw numpy / Pinocchio / MuJoCo errors:
each now raises a named error of the package tree saying what was expected and what came."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import osc
import robots
from learning import policy_search as ps
from robots.errors import InvalidValueError, NonFiniteError, OpspaceError, ShapeError, UnknownNameError

ROBOT = robots.load("planar3")
URDF = Path(robots.__file__).parent / "planar3" / "planar3.urdf"
SNAP = ROBOT.kinematics(ROBOT.q_home)


def _rollout(u):
    return robots.rollout(robots.Simulation(ROBOT), lambda t, q, v: u, 0.002)


CASES = [
    # (label, call, error class, message pattern)
    (
        "complex u1",
        lambda: osc.pointwise_optimal(SNAP, np.zeros(2), "khatib", np.zeros(3) + 1j),
        ShapeError,
        "u1: expected a real",
    ),
    ("complex xdd_ref", lambda: osc.pointwise_optimal(SNAP, np.zeros(2) + 1j), ShapeError, "xdd_ref: expected a real"),
    ("complex q", lambda: ROBOT.kinematics(ROBOT.q_home + 1j), ShapeError, "q: expected a real"),
    (
        "1-D Constant on planar3",
        lambda: osc.Controller(ROBOT, osc.PointwiseOptimal(), osc.Constant([1.0]))(0.0, ROBOT.q_home, np.zeros(3)),
        ShapeError,
        r"target.x: expected shape \(2,\), got \(1,\)",
    ),
    (
        "1-D target for RateServo",
        lambda: osc.RateServo(ROBOT)(SNAP, None, target=osc.Constant([1.0]).at(0.0)),
        ShapeError,
        r"target.x: expected shape \(2,\), got \(1,\)",
    ),
    (
        "FigureEight a=nan",
        lambda: osc.FigureEight([1.5, 1.0], math.nan, 0.1, 2.0),
        InvalidValueError,
        "a: expected a finite",
    ),
    (
        "FigureEight zero axis",
        lambda: osc.FigureEight([1.5, 1.0], 0.1, 0.1, 2.0, e1=[0, 0]),
        InvalidValueError,
        "unit vector",
    ),
    (
        "reference at t=nan",
        lambda: osc.Circle([1.5, 1.0], 0.1, 0.1, 2.0).at(math.nan),
        InvalidValueError,
        "t: expected a finite",
    ),
    ("negative Gains", lambda: osc.Gains(-1.0, 20.0), InvalidValueError, "gains kp: expected a value >= 0"),
    ("string Gains", lambda: osc.Gains("100", 20.0), InvalidValueError, "gains kp: expected a real number"),
    (
        "negative posture kp",
        lambda: osc.ModelFreePosture(ROBOT.q_home, -1.0),
        InvalidValueError,
        "posture kp: expected values >= 0",
    ),
    (
        "negative posture kd",
        lambda: osc.ModelBasedPosture(ROBOT.q_home, 1.0, [1, -2, 1]),
        InvalidValueError,
        r"index \[1\]",
    ),
    (
        "posture kp of wrong length",
        lambda: osc.ModelFreePosture(ROBOT.q_home, [1.0, 2.0]),
        ShapeError,
        r"expected shape \(3,\)",
    ),
    ("negative RateServo gain", lambda: osc.RateServo(ROBOT, servo_kd=-1.0), InvalidValueError, "servo_kd"),
    ("string RateServo dt", lambda: osc.RateServo(ROBOT, dt="1e-3"), InvalidValueError, "dt: expected a real number"),
    (
        "NaN Jacobian in DLS",
        lambda: osc.damped_least_squares(np.full((2, 3), math.nan), np.zeros(2), 0.1),
        NonFiniteError,
        "J",
    ),
    (
        "1-D Jacobian in DLS",
        lambda: osc.damped_least_squares(np.zeros(3), np.zeros(2), 0.1),
        ShapeError,
        r"J: expected shape",
    ),
    ("string lam in DLS", lambda: osc.damped_least_squares(SNAP.J, np.zeros(2), "0.1"), InvalidValueError, "damping"),
    (
        "task_rows=[0.7]",
        lambda: robots.from_urdf(URDF, "ee", task_rows=[0.7], defaults=ROBOT.defaults),
        InvalidValueError,
        "task_rows entry: expected an integer, got 0.7",
    ),
    ("duplicate task_rows", lambda: robots.from_urdf(URDF, "ee", task_rows=[0, 0]), InvalidValueError, "distinct"),
    (
        "gravity of shape (2,)",
        lambda: robots.from_urdf(URDF, "ee", gravity=[0.0, 9.81]),
        ShapeError,
        r"gravity: expected shape \(3,\)",
    ),
    ("NaN gravity", lambda: robots.from_urdf(URDF, "ee", gravity=[0.0, math.nan, 0.0]), NonFiniteError, "gravity"),
    (
        "negative seed",
        lambda: robots.Simulation(ROBOT, seed=-1),
        InvalidValueError,
        "seed: expected None, an integer >= 0",
    ),
    ("string seed", lambda: ROBOT.random_state("abc"), InvalidValueError, "seed"),
    ("string dt", lambda: robots.Simulation(ROBOT, dt="1e-3"), InvalidValueError, "dt: expected a real number"),
    ("bool dt", lambda: robots.Simulation(ROBOT, dt=True), InvalidValueError, "dt: expected a real number"),
    (
        "friction of shape (2,)",
        lambda: robots.Simulation(ROBOT, friction=[0.1, 0.2]),
        ShapeError,
        r"friction: expected shape \(3,\)",
    ),
    ("negative friction", lambda: robots.Simulation(ROBOT, friction=[0.1, -0.2, 0.0]), InvalidValueError, "friction"),
    ("string joint_limits", lambda: robots.Simulation(ROBOT, joint_limits="no"), InvalidValueError, "True or False"),
    (
        "rollout: output of shape (2,)",
        lambda: _rollout(np.zeros(2)),
        ShapeError,
        r"controller output at step 0 .* \(3,\), got \(2,\)",
    ),
    ("rollout: scalar output", lambda: _rollout(0.0), ShapeError, r"controller output at step 0 .* got \(\)"),
    ("rollout: complex output", lambda: _rollout(np.zeros(3) + 1j), ShapeError, "controller output"),
    (
        "rollout shorter than a step",
        lambda: robots.rollout(robots.Simulation(ROBOT), lambda t, q, v: np.zeros(3), 1e-5),
        InvalidValueError,
        "at least one step",
    ),
    (
        "metric matrix of the wrong size",
        lambda: osc.pointwise_optimal(SNAP, np.zeros(2), np.eye(4)),
        InvalidValueError,
        r"\(3, 3\) for this robot, got \(4, 4\)",
    ),
    ("metric of strings", lambda: osc.get_metric([["a"]]), ShapeError, "metric N: expected a real"),
    (
        "the Metric base class",
        lambda: osc.pointwise_optimal(SNAP, np.zeros(2), osc.Metric()),
        InvalidValueError,
        "not implemented",
    ),
    (
        "a Metric class, not an instance",
        lambda: osc.get_metric(osc.metrics.Khatib),
        InvalidValueError,
        "got the class Khatib",
    ),
    ("lambda_max=-1", lambda: osc.PointwiseOptimal("khatib", lambda_max=-1.0), InvalidValueError, "lambda_max"),
    (
        "make_method('power', bogus=1)",
        lambda: ps.make_method("power", bogus=1),
        UnknownNameError,
        "valid: n_best, n_best_variance",
    ),
    (
        "make_method missing learning_rate",
        lambda: ps.make_method("enac", batch_size=5),
        InvalidValueError,
        "hyperparameters of enac: missing learning_rate",
    ),
    (
        "make_method batch_size=0",
        lambda: ps.make_method("enac", batch_size=0, learning_rate=1.0),
        InvalidValueError,
        "batch_size",
    ),
    (
        "PoWER n_best=-1 at AskTell",
        lambda: ps.AskTell(ps.PoWER(n_best=-1), ps.GaussianParameterPolicy(np.zeros(2), 1.0)),
        InvalidValueError,
        "n_best",
    ),
    ("complex theta", lambda: ps.GaussianLinearPolicy(np.zeros(3) + 1j, 1.0), ShapeError, "theta: expected a real"),
    ("string sigma", lambda: ps.GaussianLinearPolicy(np.zeros(3), "a"), ShapeError, "sigma"),
    ("string n_rollouts", lambda: ps.run(ps.make_task("lqr"), "enac", "a"), InvalidValueError, "n_rollouts"),
    ("negative run seed", lambda: ps.run(ps.make_task("lqr"), "enac", 4, seed=-1), InvalidValueError, "seed"),
    ("LQR A of the wrong size", lambda: ps.LQRTask(A=np.eye(3)), ShapeError, r"A: expected shape \(2, 2\)"),
    ("DMP string dt", lambda: ps.DMP().fit(np.zeros((10, 1)), "a"), InvalidValueError, "dt"),
    ("DMP n_dofs=-1", lambda: ps.DMP(n_dofs=-1).fit(np.zeros((10, 1)), 0.01), InvalidValueError, "n_dofs"),
]


@pytest.mark.parametrize("label, call, error, pattern", CASES, ids=[c[0] for c in CASES])
def test_user_error_raises_a_named_package_error(label, call, error, pattern):
    with pytest.raises(error, match=pattern) as exc:
        call()
    assert isinstance(exc.value, OpspaceError), f"{label=}"


def test_khatib_classical_refuses_a_singular_lambda_where_the_damped_law_works():
    # planar3 stretched out (q = 0): J M^-1 J^T is exactly singular
    snap = ROBOT.kinematics(np.zeros(3))
    with pytest.raises(InvalidValueError, match=r"singular task .* expected > 1e-12"):
        osc.khatib_classical(snap, np.ones(2))
    u = osc.pointwise_optimal(snap, np.ones(2), "khatib").u
    assert np.all(np.isfinite(u))
    # the Panda's 6-D pose task at q4 = 1e-8 (singular to round-off): refused, not 4e6 N m of garbage
    panda = robots.load("panda")
    q = np.zeros(7)
    q[3] = 1e-8
    s = panda.kinematics(q)
    with pytest.raises(InvalidValueError, match="singular task"):
        osc.khatib_classical(s, np.ones(6), None, s.J6, s.Jdot_v6)


def test_khatib_classical_unchanged_away_from_singularities():
    """Regression guard for the check's threshold: at random states the classical law equals
    the point-wise optimal one for N = M^-1 (Khatib 1987; Peters et al. 2008), to 1e-8
    relative (both undamped there)."""
    for seed in range(20):
        q, v = ROBOT.random_state(seed)
        snap = ROBOT.kinematics(q, v)
        xdd = np.array([0.3, -0.2])
        cmd = osc.pointwise_optimal(snap, xdd, "khatib")
        if cmd.damping:
            continue
        uk = osc.khatib_classical(snap, xdd)
        assert np.allclose(uk, cmd.u, rtol=1e-8, atol=1e-8 * np.abs(cmd.u).max()), f"{seed=}"


def test_valid_inputs_keep_their_values():
    """Validation converts, it does not change: ints and lists become float64 of equal value;
    a scalar posture gain broadcasts; an integral float is an index."""
    g = osc.Gains(100, 20)
    assert g == (100.0, 20.0) and type(g.kp) is float
    p = osc.ModelFreePosture([0, 1, 2], 5, [1, 2, 3])
    assert p.kp.tolist() == [5.0, 5.0, 5.0] and p.kd.tolist() == [1.0, 2.0, 3.0]
    r = robots.from_urdf(URDF, "ee", task_rows=[0.0, 1.0], gravity=[0, -9.81, 0], defaults=ROBOT.defaults)
    assert r.task_rows == (0, 1)
    sim = robots.Simulation(ROBOT, friction=0.5)
    assert sim.friction.tolist() == [0.5, 0.5, 0.5]
    a = osc.pointwise_optimal(SNAP, [1, 2]).u
    b = osc.pointwise_optimal(SNAP, np.array([1.0, 2.0])).u
    assert np.array_equal(a, b)
