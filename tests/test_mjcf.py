"""The MJCF generated from a Pinocchio model (robots.mjcf).

Oracles: the Pinocchio model the MJCF is written from (limits, masses and the joint-space
inertia must carry over bit for bit or to round-off), MuJoCo's own joint-limit constraint
(a joint pushed into its limit stays there), and MuJoCo's compiler (what it would refuse is
refused first with a message from the package).
"""

import mujoco
import numpy as np
import pytest

import robots
from robots.errors import InvalidValueError, OpspaceError
from robots.mjcf import build_mjcf, compile_mjcf

PENETRATION_TOL = 0.05  # [rad]: MuJoCo's soft joint-limit constraint lets a pushed joint sink a little
PUSH = 0.2  # share of each joint's torque limit pushing it toward its upper limit
TWO_LINK = """<robot name="two">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="{mass}"/><inertia {inertia}/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="2" effort="10"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="{axis}"/><limit lower="-1" upper="1" velocity="2" effort="10"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
</robot>"""
HOME = (0.3, 0.6)  # [rad], away from the straight (singular) arm
GOOD = {"mass": "1.0", "inertia": 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"', "axis": "0 0 1"}


def _two_link(tmp_path, **change):
    path = tmp_path / "two.urdf"
    path.write_text(TWO_LINK.format(**{**GOOD, **change}))
    return path


@pytest.mark.parametrize("name", robots.available())
def test_joint_limits_compile_step_and_hold_on_every_registered_robot(name):
    robot = robots.load(name)
    sim = robots.Simulation(robot, joint_limits=True)
    m = sim.model
    assert np.all(m.jnt_limited == 1), f"{name=}"
    assert np.array_equal(m.jnt_range[:, 0], robot.q_min) and np.array_equal(m.jnt_range[:, 1], robot.q_max), name
    # push every joint toward its upper limit on top of gravity: 1 s of steps without a MuJoCo
    # warning (Simulation.step raises on one), settled at the limits; without them the same
    # push carries some joint far beyond (the oracle that the limits act)
    free = robots.Simulation(robot)
    for s in (sim, free):
        for _ in range(1000):
            s.step(robot.kinematics(s.q).g + PUSH * robot.u_max)
    q = sim.q
    assert np.all(q <= robot.q_max + PENETRATION_TOL) and np.all(q >= robot.q_min - PENETRATION_TOL), f"{name=} {q=}"
    assert sim.n_constraints > 0, f"{name=}: no limit was reached, the test is vacuous"
    assert np.max(free.q - robot.q_max) > 0.5, f"{name=}: the push does not reach beyond the limits"


@pytest.mark.parametrize("name", robots.available())
def test_generated_model_carries_the_pinocchio_numbers(name):
    robot = robots.load(name)
    m = robot.mj_model
    masses = [robot.model.inertias[j].mass for j in range(1, robot.model.njoints)]
    assert np.array_equal(m.body_mass[1:], masses), f"{name=}: masses must be bit-exact"
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, _ = robot.random_state(rng)
        sim = robots.Simulation(robot)
        sim.reset(q)
        M = np.zeros((robot.nv, robot.nv))
        mujoco.mj_fullM(sim.model, sim.data, M)
        ref = robot.kinematics(q).M
        assert np.allclose(M, ref, rtol=1e-9, atol=1e-12), f"{name=}: max |dM| = {np.abs(M - ref).max():.2e}"


def test_an_unaligned_axis_is_carried_over(tmp_path):
    robot = robots.from_urdf(_two_link(tmp_path, axis="1 1 0"), "tip", q_home=HOME)
    assert robot.mj_model.jnt_axis[1] == pytest.approx([2**-0.5, 2**-0.5, 0.0], abs=1e-15)
    robots.Simulation(robot, joint_limits=True).step(np.zeros(2))


BAD = {
    "zero mass": ({"mass": "0"}, "expected a finite mass > 0 kg, got 0.0"),
    "negative mass": ({"mass": "-1"}, "expected a finite mass > 0 kg, got -1.0"),
    "negative inertia": (
        {"inertia": 'ixx="-0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'},
        "expected a positive-definite inertia",
    ),
    "zero inertia": ({"inertia": 'ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"'}, "positive-definite"),
    "triangle inequality": (
        {"inertia": 'ixx="0.001" iyy="0.001" izz="0.01" ixy="0" ixz="0" iyz="0"'},
        "violate the triangle inequality A \\+ B >= C",
    ),
    "zero axis": ({"axis": "0 0 0"}, "joint 'j2': expected a finite non-zero axis"),
}


@pytest.mark.parametrize("case", BAD)
def test_models_mujoco_would_refuse_are_package_errors(tmp_path, case):
    change, message = BAD[case]
    with pytest.raises(InvalidValueError, match=message) as info:
        robots.from_urdf(_two_link(tmp_path, **change), "tip", q_home=HOME)
    assert isinstance(info.value, OpspaceError)
    if "axis" not in case:
        assert "body of joint 'j2'" in str(info.value) and "<inertial>" in str(info.value), f"{case=}"


def test_compile_errors_are_wrapped_with_the_model_name(tmp_path):
    robot = robots.from_urdf(_two_link(tmp_path), "tip", q_home=HOME)
    text = build_mjcf(robot.model, "two", "tip").replace('mass="1.0"', 'mass="oops"', 1)
    with pytest.raises(InvalidValueError, match=r"two: MuJoCo cannot compile .*mass"):
        compile_mjcf(text, "two")
    assert compile_mjcf(build_mjcf(robot.model, "two", "tip", joint_limits=True)).njnt == 2
