"""Tasks: Jacobians and Jdot v against finite differences, the SO(3)-log orientation error at large
angles (up to and at 180 degrees), and tasks plugged into the laws and the controller."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import robots
from osc import Constant, Controller, PointwiseOptimal, pointwise_optimal
from osc.evaluation import track
from osc.references import Target
from osc.tasks import Pose, PoseTarget, Position, default_task, get_task, orientation_error
from robots.errors import InvalidValueError, UnknownNameError

PANDA = robots.load("panda")
PLANAR3 = robots.load("planar3")
SEEDS = st.integers(0, 2**32 - 1)


def _fd_velocity(robot, task, q, v, h=1e-6):
    """Central finite difference of the task coordinates along v; rotations on SO(3)."""
    a, b = robot.kinematics(q - h * v), robot.kinematics(q + h * v)
    lin = (b.pos - a.pos) / (2 * h)
    ang = pin.log3(b.R @ a.R.T) / (2 * h)  # world-axes angular velocity
    return np.concatenate([lin, ang])[list(task.rows)]


@pytest.mark.parametrize("robot, task_name", [(PLANAR3, "planar_position"), (PANDA, "position"), (PANDA, "pose")])
@settings(max_examples=20, deadline=None)
@given(seed=SEEDS)
def test_jacobian_and_jdot_v_match_finite_differences(robot, task_name, seed):
    # central differences, h = 1e-6 rad: truncation ~1e-12, round-off ~1e-10; tolerance 1e-7 absolute
    task = get_task(task_name)
    q, v = robot.random_state(seed)
    snap = robot.kinematics(q, v)
    assert np.abs(task.velocity(snap) - _fd_velocity(robot, task, q, v)).max() < 1e-7, f"{task_name=} {seed=} J"
    # Jdot v = d/dt (J(q + t v) v) at t = 0 (classical acceleration at qdd = 0)
    h = 1e-6
    Jv = [get_task(task_name).jacobian(robot.kinematics(q + s * h * v)) @ v for s in (-1, 1)]
    assert np.abs((Jv[1] - Jv[0]) / (2 * h) - task.jdot_v(snap)).max() < 1e-6, f"{task_name=} {seed=} Jdot v"


ANGLES = [0.0, 1e-8, 0.5, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-6, np.pi - 1e-9, np.pi]


@pytest.mark.parametrize("angle", ANGLES)
def test_orientation_error_is_the_so3_log_at_large_angles(angle):
    # oracle: scipy's rotation vector. exp(e) R == R_d to 1e-12; |e| == angle to 1e-12; the axis
    # matches scipy's up to sign (at exactly pi both signs are valid logs)
    rng = np.random.default_rng(int(angle * 1e6))
    R = Rotation.random(random_state=rng).as_matrix()
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R_d = Rotation.from_rotvec(angle * axis).as_matrix() @ R
    e = orientation_error(R_d, R)
    assert np.abs(pin.exp3(e) @ R - R_d).max() < 1e-12, f"{angle=} exp(e) R != R_d"
    assert abs(np.linalg.norm(e) - angle) < 1e-12, f"{angle=} {np.linalg.norm(e)=}"
    oracle = Rotation.from_matrix(R_d @ R.T).as_rotvec()
    sign = 1.0 if angle < np.pi else np.sign(e @ oracle)
    assert np.abs(e - sign * oracle).max() < 1e-6 + 1e-12 / max(np.pi - angle, 1e-12), f"{angle=} {e=} {oracle=}"


def test_orientation_error_is_in_world_axes():
    # a small rotation about world z applied on the left of R gives e = angle * z, whatever R is
    R = Rotation.from_euler("xyz", [0.4, -1.1, 2.0]).as_matrix()
    R_d = Rotation.from_rotvec([0, 0, 0.01]).as_matrix() @ R
    assert np.abs(orientation_error(R_d, R) - [0, 0, 0.01]).max() < 1e-15


def test_pose_task_error_and_coordinates():
    snap = PANDA.kinematics(PANDA.q_home)
    pose = Pose()
    x = pose.coordinates(snap)
    assert np.abs(pose.error(snap, x)).max() < 1e-14, "zero error at the current pose"
    assert pose.dim == 6 and pose.jacobian(snap).shape == (6, 7) and pose.jdot_v(snap).shape == (6,)
    shifted = x + np.array([0.01, 0, 0, 0, 0, 0])
    assert np.abs(pose.error(snap, shifted) - [0.01, 0, 0, 0, 0, 0]).max() < 1e-14, "error = x_d - x"


@pytest.mark.parametrize("robot", [PLANAR3, PANDA])
def test_default_task_matches_the_snapshot_task(robot):
    # the default task (snapshot fast path) and the same task built explicitly give the same u
    task = default_task(robot)
    explicit = type(task)()
    assert task.from_snapshot and not explicit.from_snapshot
    q, v = robot.random_state(4)
    snap = robot.kinematics(q, v)
    assert np.array_equal(task.jacobian(snap), snap.J) and np.array_equal(task.jdot_v(snap), snap.Jdot_v)
    ref = Constant(snap.x + 0.01)
    a = Controller(robot, PointwiseOptimal("khatib"), ref).command(0.0, snap).u
    b = Controller(robot, PointwiseOptimal("khatib"), ref, task=explicit).command(0.0, snap).u
    assert np.abs(a - b).max() < 1e-12, f"{robot.name=}"


def test_pose_task_in_the_law_satisfies_the_6d_constraint():
    # A = J6, Adot_v = Jdot_v6: the realised 6-D acceleration equals xdd_ref to 1e-9 (pin.aba)
    q, v = PANDA.random_state(9)
    snap = PANDA.kinematics(q, v)
    pose = Pose()
    xdd = np.random.default_rng(9).normal(size=6)
    cmd = pointwise_optimal(snap, xdd, "khatib", A=pose.jacobian(snap), Adot_v=pose.jdot_v(snap), eps=pose.eps_sigma)
    assert cmd.damping == 0.0, f"{cmd.sigma_min=}"
    u = cmd.u
    qdd = pin.aba(PANDA.model, PANDA.model.createData(), q, v, u)
    assert np.abs(pose.jacobian(snap) @ qdd + pose.jdot_v(snap) - xdd).max() < 1e-9


def test_pose_regulation_from_150_degrees():
    # closed loop: hold the position and turn the hand 150 degrees about the world vertical
    # (through the tool point). The orientation error must shrink from 2.6 rad to < 1e-3 rad in 3 s
    # (omega_n = 10 rad/s) while the position stays within 5 mm; PD with the SO(3) log is stable
    # at large angles
    snap = PANDA.kinematics(PANDA.q_home)
    R_d = Rotation.from_rotvec([0, 0, np.radians(150)]).as_matrix() @ snap.R
    ref = PoseTarget(Constant(snap.pos), R_d)
    ctrl = Controller(PANDA, PointwiseOptimal("khatib"), ref, task="pose")
    res = track(PANDA, ctrl, ref, cycles=3, warmup_cycles=0, task="pose", cycle_s=1.0)
    err = res.error
    assert np.linalg.norm(err[0, 3:]) > 2.5
    assert np.linalg.norm(err[-1, 3:]) < 1e-3, f"{np.linalg.norm(err[-1, 3:])=}"
    assert np.abs(err[:, :3]).max() < 5e-3, f"{np.abs(err[:, :3]).max()=}"


def test_reference_acceleration_of_a_task():
    snap = PANDA.kinematics(PANDA.q_home)
    task = Position()
    target = Target(snap.pos.copy(), np.zeros(3), np.array([1.0, 2.0, 3.0]))
    assert np.array_equal(task.reference_acceleration(snap, target), [1.0, 2.0, 3.0]), "zero error -> xdd_d"


def test_task_errors():
    with pytest.raises(UnknownNameError, match="pose") as exc:
        get_task("orientation")
    assert set(exc.value.valid) == {"planar_position", "position", "pose"}
    with pytest.raises(InvalidValueError, match="rotation matrix"):
        PoseTarget(Constant(np.zeros(3)), np.ones((3, 3)))
    with pytest.raises(InvalidValueError, match="rotation matrix"):
        PoseTarget(Constant(np.zeros(3)), np.eye(2))
