"""The robots package: hand-derived planar oracle, Simulation, mismatch options, bad input."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robots
from robots import Log, ModelFileError, NonFiniteError, ShapeError, Simulation, SimulationError, UnknownNameError
from robots.agreement import mujoco_terms

L, MASS, G0 = 1.0, 1.0, 9.81  # planar3 parameters of robots/planar3/README.md


def planar_oracle(q):
    """Planar 3R arm by hand: FK, J, and M, g from the link centre-of-mass Jacobians."""
    th = np.cumsum(q)
    c, s = np.cos(th), np.sin(th)
    x = np.array([L * c.sum(), L * s.sum()])
    J = np.zeros((2, 3))
    for j in range(3):
        J[0, j] = -L * s[j:].sum()
        J[1, j] = L * c[j:].sum()
    M, g = np.zeros((3, 3)), np.zeros(3)
    izz = MASS * L**2 / 12
    for i in range(3):
        Jc = np.zeros((2, 3))  # linear Jacobian of the centre of mass of link i
        for j in range(i + 1):
            Jc[0, j] = -L * s[j:i].sum() - 0.5 * L * s[i]
            Jc[1, j] = L * c[j:i].sum() + 0.5 * L * c[i]
        Jw = np.array([[1.0] * (i + 1) + [0.0] * (2 - i)])  # angular Jacobian (about z)
        M += MASS * Jc.T @ Jc + izz * Jw.T @ Jw
        g += MASS * G0 * Jc[1]  # gradient of the potential m g y_c (gravity along -y)
    return x, J, M, g


angles = st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3).map(np.array)


@settings(max_examples=100, deadline=None)
@given(q=angles, v=st.lists(st.floats(-5, 5), min_size=3, max_size=3).map(np.array))
def test_planar3_matches_hand_derived_model(q, v):
    robot = robots.load("planar3")
    snap = robot.kinematics(q, v)
    x, J, M, g = planar_oracle(q)
    tol = 1e-12  # exact formulas on both sides: round-off only
    assert np.allclose(snap.x, x, atol=tol, rtol=0), "x"
    assert np.allclose(snap.J, J, atol=tol, rtol=0), "J"
    assert np.allclose(snap.M, M, atol=tol, rtol=0), "M"
    assert np.allclose(snap.g, g, atol=1e-11, rtol=0), "g"
    # Jdot v = d/dt J(q(t)) v: central difference of the hand-derived J along v
    eps = 1e-6
    jdv = (planar_oracle(q + eps * v)[1] - planar_oracle(q - eps * v)[1]) @ v / (2 * eps)
    assert np.allclose(snap.Jdot_v, jdv, atol=1e-6 * (1 + np.abs(jdv).max())), "Jdot_v"  # O(eps^2) truncation
    # the plane is the world's x-y plane: no motion out of it
    assert np.allclose(snap.J6[2], 0.0) and np.allclose(snap.J6[3:5], 0.0), "out-of-plane J rows"


def test_hand_oracle_agrees_with_mujoco_too():
    robot = robots.load("planar3")
    data = mujoco.MjData(robot.mj_model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v = robot.random_state(rng)
        x, J, M, g = planar_oracle(q)
        mj = mujoco_terms(robot, robot.mj_model, data, q, np.zeros(3))
        assert np.allclose(mj["x"][:2], x, atol=1e-12) and np.allclose(mj["J"][:2], J, atol=1e-12)
        assert np.allclose(mj["M"], M, atol=1e-12) and np.allclose(mj["h"], g, atol=1e-11)  # v = 0: h = g


@pytest.mark.parametrize("name", robots.available())
def test_jdot_v_matches_finite_difference(name):
    robot = robots.load(name)
    q, v = robot.random_state(7)
    snap = robot.kinematics(q, v)
    eps = 1e-6
    Jp, Jm = (robot.kinematics(pin.integrate(robot.model, q, s * eps * v)).J6 for s in (1, -1))
    fd = (Jp - Jm) @ v / (2 * eps)
    assert np.allclose(snap.Jdot_v6, fd, atol=1e-6), f"{name=}"  # central difference, O(eps^2)


@pytest.mark.parametrize("name", robots.available())
def test_snapshot_is_read_only_and_consistent(name):
    robot = robots.load(name)
    q, v = robot.random_state(1)
    snap = robot.kinematics(q, v)
    q[0] += 1.0  # the caller's array is copied, not aliased
    assert snap.q[0] != q[0]
    for field in snap._fields:
        with pytest.raises(ValueError):
            getattr(snap, field)[...] = 0.0
    assert np.allclose(snap.M @ snap.Minv, np.eye(robot.nv), atol=1e-10)
    assert np.array_equal(snap.M, snap.M.T) or np.allclose(snap.M, snap.M.T, atol=1e-14)
    assert np.allclose(snap.J, snap.J6[list(robot.task_rows)])
    assert np.allclose(snap.h, pin.rnea(robot.model, robot.model.createData(), snap.q, snap.v, np.zeros(robot.nv)))


@pytest.mark.parametrize("name", robots.available())
def test_random_state_within_limits_and_seeded(name):
    robot = robots.load(name)
    q1, v1 = robot.random_state(5)
    q2, v2 = robot.random_state(np.random.default_rng(5))
    assert np.array_equal(q1, q2) and np.array_equal(v1, v2)
    for seed in range(50):
        q, v = robot.random_state(seed, margin=0.0, speed=1.0)
        assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)
        assert np.all(np.abs(v) <= robot.v_max)


def test_named_robots_have_documented_parameters():
    panda = robots.load("panda")
    assert panda.nv == 7 and panda.m == 3 and panda.task_frame == "panda_hand_tcp"
    assert np.allclose(panda.u_max, [87, 87, 87, 87, 12, 12, 12])  # Franka datasheet, via the URDF
    assert np.allclose(panda.kinematics(panda.q_home).x, [0.307, 0.0, 0.487], atol=1e-3)  # the Franka "ready" pose
    planar = robots.load("planar3")
    assert planar.nv == 3 and planar.m == 2
    assert np.allclose(planar.kinematics(planar.q_home).x, [1.5, 1.0], atol=1e-3)  # its home, the region centre


@pytest.mark.parametrize("name", robots.available())
def test_simulation_qacc_is_the_acceleration_the_command_produced(name):
    robot = robots.load(name)
    sim = Simulation(robot)
    rng = np.random.default_rng(0)
    q, v = robot.random_state(rng)
    sim.reset(q, v)
    data = robot.model.createData()
    for _ in range(20):
        q, v = sim.q, sim.v
        u = rng.uniform(-0.2, 0.2, robot.nv) * robot.u_max
        sim.step(u)
        expected = pin.aba(robot.model, data, q, v, u)
        assert np.allclose(sim.qacc, expected, rtol=1e-9, atol=1e-9), f"{name=}"
    assert sim.time == pytest.approx(20 * sim.dt)


@pytest.mark.parametrize("name", robots.available())
def test_gravity_compensation_holds_still_for_one_second(name):
    robot = robots.load(name)
    sim = Simulation(robot)
    log = robots.rollout(sim, lambda t, q, v: robot.kinematics(q, v).g, 1.0)  # a MuJoCo warning would raise
    assert len(log.t) == 1000
    assert np.abs(log.q - robot.q_home).max() < 1e-10  # exact model: only round-off drift


def test_mismatch_options_change_the_plant_by_the_expected_amount():
    robot = robots.load("panda")
    rng = np.random.default_rng(2)
    q, v = robot.random_state(rng)
    u = robot.kinematics(q, v).h  # the nominal model's idea of "hold still"
    nominal = pin.aba(robot.model, robot.model.createData(), q, v, u)
    assert np.allclose(nominal, 0.0, atol=1e-9)

    true = robot.with_payload(1.0)
    sim = Simulation(robot, payload=1.0)
    sim.reset(q, v)
    sim.step(u)
    expected = pin.aba(true.model, true.model.createData(), q, v, u)
    assert np.allclose(sim.qacc, expected, atol=1e-9)
    assert np.linalg.norm(sim.qacc) > 1.0  # +1 kg at the tool point is not a no-op

    c = 0.5
    sim = Simulation(robot, friction=c)
    sim.reset(q, v)
    sim.step(u)
    assert np.allclose(sim.qacc, robot.kinematics(q, v).Minv @ (-c * v), atol=1e-9)

    a = 0.1
    sim = Simulation(robot, armature=a)
    sim.reset(q, v)
    sim.step(u + np.ones(7))  # 1 N m on every joint
    expected = np.linalg.solve(robot.kinematics(q, v).M + a * np.eye(7), np.ones(7))
    assert np.allclose(sim.qacc, expected, atol=1e-9)

    noisy = [Simulation(robot, torque_noise=2.0, seed=9) for _ in range(2)]
    for s in noisy:
        s.reset(q, v)
        s.step(u)
    assert np.array_equal(noisy[0].qacc, noisy[1].qacc)  # seeded
    assert not np.allclose(noisy[0].qacc, 0.0, atol=1e-3)
    assert noisy[0].mismatched and not Simulation(robot).mismatched


def test_user_arm_from_urdf_gets_the_same_guarantees():
    from robots.agreement import max_abs_differences

    path = robots.example_robot_data_urdf("ur_description/urdf/ur5_robot.urdf")
    ur5 = robots.from_urdf(path, "tool0", name="ur5")
    assert ur5.nv == 6
    diff = max_abs_differences(ur5, n_states=30, seed=0)
    assert max(diff.values()) < 1e-8, diff
    robots.rollout(Simulation(ur5), lambda t, q, v: ur5.kinematics(q, v).g, 0.2)


def test_log_round_trip_and_corrupt_file(tmp_path):
    robot = robots.load("planar3")
    log = robots.rollout(Simulation(robot), lambda t, q, v: np.zeros(3), 0.05)
    path = tmp_path / "run.npz"
    log.save(path)
    back = Log.load(path)
    for f in Log.FIELDS:
        assert np.array_equal(getattr(back, f), getattr(log, f)), f
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temporary behind
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ModelFileError, match="not a readable"):
        Log.load(path)
    with pytest.raises(ModelFileError, match="no such file"):
        Log.load(tmp_path / "missing.npz")


# ---- bad input: errors from one tree, messages that say what was expected and what is valid


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(UnknownNameError, match=r"unknown robot 'pandas'; valid: panda, planar3"):
        robots.load("pandas")
    path = robots.example_robot_data_urdf("panda_description/urdf/panda.urdf")
    with pytest.raises(UnknownNameError, match=r"unknown frame 'tcp'; valid: .*panda_hand_tcp"):
        robots.from_urdf(path, "tcp")
    with pytest.raises(UnknownNameError, match=r"unknown joint 'finger'; valid: .*panda_finger_joint1"):
        robots.from_urdf(path, "panda_hand_tcp", lock_joints=["finger"])


def test_wrong_shapes_and_non_finite_values():
    robot = robots.load("panda")
    with pytest.raises(ShapeError, match=r"q: expected shape \(7,\), got \(3,\)"):
        robot.kinematics(np.zeros(3))
    with pytest.raises(NonFiniteError, match="v: expected finite values"):
        robot.kinematics(np.zeros(7), np.full(7, np.nan))
    sim = Simulation(robot)
    with pytest.raises(ShapeError, match=r"u: expected shape \(7,\), got \(6,\)"):
        sim.step(np.zeros(6))
    with pytest.raises(NonFiniteError):
        sim.step(np.array([np.inf] + [0.0] * 6))
    assert isinstance(ShapeError("x"), robots.OpspaceError) and isinstance(ShapeError("x"), ValueError)


def test_diverging_simulation_names_step_and_time():
    robot = robots.load("planar3")
    sim = Simulation(robot)
    with pytest.raises(SimulationError, match=r"at step \d+ \(t = [0-9.]+ s\)"):
        for _ in range(100):
            sim.step(np.full(3, 1e300))


def test_simulations_with_different_steps_do_not_interfere():
    # each Simulation owns its MuJoCo model: a second one with another dt must not change the first
    robot = robots.load("planar3")
    fine = robots.Simulation(robot, dt=1e-3)
    robots.Simulation(robot, dt=5e-3)
    fine.step(np.zeros(3))
    assert fine.time == pytest.approx(1e-3, abs=1e-15)


@pytest.mark.parametrize("name", robots.available())
def test_task_kinematics_is_the_kinematics_without_dynamics(name):
    """The same Pinocchio routines give the same numbers: x, J, pos, R equal bit for bit to
    :meth:`Robot.kinematics` at rest, at 50 random configurations; no dynamics in it."""
    robot = robots.load(name)
    rng = np.random.default_rng(4)
    for _ in range(50):
        q = rng.uniform(robot.q_min, robot.q_max)
        full, kin = robot.kinematics(q), robot.task_kinematics(q)
        for field in ("q", "pos", "R", "J6", "x", "J", "Jdot_v", "v"):
            assert np.array_equal(getattr(full, field), getattr(kin, field)), field
        assert kin.M is None and kin.Minv is None and kin.h is None and kin.g is None
        assert not kin.J.flags.writeable
    with pytest.raises(ShapeError):
        robot.task_kinematics(np.zeros(robot.nv + 1))
    with pytest.raises(NonFiniteError):
        robot.task_kinematics(np.full(robot.nv, np.nan))
