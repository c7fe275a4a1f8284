"""The QP law keeps joints inside their position and speed limits (osc.qp, joint-limit section).

Oracles: the semi-implicit Euler step the viability bounds are derived for (Del Prete 2018,
IEEE RA-L), checked on its own (invariance of the viable set); the torque box, checked at every
vertex of the braking-acceleration box; and MuJoCo closed loops on arms from URDF, run without
MuJoCo's own joint limits, where positions must stay within [q_min, q_max] exactly (the QP
plans POSITION_MARGIN inside) and speeds within v_max (1 + SPEED_RTOL). A run may leave them
only after a command that said it could not certify them (``viable`` False).
"""

import functools
import itertools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robots
from osc import Constant, Controller, FigureEight, qp_law
from osc.qp import (
    BRAKE,
    HARD,
    MIN_SPARE,
    POSITION_MARGIN,
    SOFT,
    SPEED_MARGIN,
    QPLaw,
    QPLimits,
    braking_deceleration,
    max_deceleration,
)
from osc.qp.viability import _viability
from robots.errors import InvalidValueError, NonFiniteError, OpspaceError, ShapeError

SPEED_RTOL = 1e-9  # speeds: the bound holds to the solver's round-off
URDF_ARMS = {  # example-robot-data arms: (file, task frame, joints locked)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef", ()),
    "talos_left_arm": ("talos_data/robots/talos_left_arm.urdf", "arm_left_7_link", ("gripper_left_joint",)),
    "z1": ("z1_description/urdf/z1.urdf", "gripperMover", ()),
}
ARMS = ("planar3", "panda", *URDF_ARMS)
WEAK = {"talos_left_arm"}
"""Arms where no torque in the box can keep the certificate in parts of the reachable set:
Talos' gravity alone exceeds the shoulder's 22.3 N m in about 18 % of its joint range, and near
the speed limits the Coriolis torques reach twice the limits. There the law must say so (and
may then leave a limit); on the other arms every command of these runs is certified."""
STEPS = 400  # 0.4 s closed loops: long enough to reach a limit from anywhere at these speeds


@functools.cache
def arm(name):
    if name in robots.available():
        return robots.load(name)
    path, frame, lock = URDF_ARMS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a user arm's computed home may warn about its choice
        return robots.from_urdf(robots.example_robot_data_urdf(path), frame, lock_joints=lock)


def _window(robot):
    """Sampling range of each joint: its limits, or a 2 pi window for a wider one."""
    wide = robot.q_max - robot.q_min > 2 * np.pi
    return np.where(wide, -np.pi, robot.q_min), np.minimum(robot.q_max - robot.q_min, 2 * np.pi)


def viable_state(robot, D, rng):
    """A random state inside the viable set S_D of the QP's planning limits."""
    lo, span = _window(robot)
    q = lo + span * rng.uniform(0.02, 0.98, robot.nv)
    v_cap = (1 - SPEED_MARGIN) * robot.v_max
    up = np.minimum(np.sqrt(2 * D * np.maximum(robot.q_max - POSITION_MARGIN - q, 0)), v_cap)
    down = np.minimum(np.sqrt(2 * D * np.maximum(q - robot.q_min - POSITION_MARGIN, 0)), v_cap)
    s = rng.uniform(-0.95, 0.95, robot.nv)
    return q, np.where(s > 0, s * up, s * down)


def aggressive_reference(robot, kind, rng, x0):
    m = len(x0)
    if kind == "beyond_limits":  # the task point of a configuration past some joint's limit
        lo, span = _window(robot)
        q = lo + span * rng.random(robot.nv)
        k = rng.integers(robot.nv)
        q[k] = (robot.q_max[k] + 0.3) if rng.random() < 0.5 else (robot.q_min[k] - 0.3)
        return Constant(robot.forward(q)[list(robot.task_rows)])
    if kind == "out_of_reach":
        d = rng.normal(size=m)
        return Constant(x0 + 3.0 * d / np.linalg.norm(d))
    e = np.linalg.qr(rng.normal(size=(m, 2)))[0]  # a fast figure-eight in a random plane
    return FigureEight(x0, rng.uniform(0.1, 0.3), rng.uniform(0.05, 0.2), rng.uniform(0.5, 1.5), e[:, 0], e[:, 1])


def closed_loop(robot, law, reference, q0, v0, steps=STEPS):
    """Run ``law`` in MuJoCo (no MuJoCo joint limits) from ``(q0, v0)``: states (steps + 1, n)
    and the commands."""
    ctrl = Controller(robot, law, reference)
    sim = robots.Simulation(robot)
    sim.reset(q0, v0)
    q, v, cmds = [sim.q], [sim.v], []
    for _ in range(steps):
        u = ctrl(sim.time, sim.q, sim.v)
        cmds.append(ctrl.last)
        sim.step(u)
        q.append(sim.q)
        v.append(sim.v)
    return np.array(q), np.array(v), cmds


def violations(robot, q, v):
    """Per state: a position outside [q_min, q_max] or a speed beyond v_max (1 + SPEED_RTOL)."""
    return (
        np.any(q < robot.q_min, axis=1)
        | np.any(q > robot.q_max, axis=1)
        | np.any(np.abs(v) > robot.v_max * (1 + SPEED_RTOL), axis=1)
    )


def assert_no_silent_violation(robot, q, v, cmds, label):
    """States up to the one after the first uncertified command are within the limits (the
    theorem of the module docstring); beyond it the command said so."""
    bad = violations(robot, q, v)
    uncertified = [k for k, c in enumerate(cmds) if not c.viable]
    checked = len(q) if not uncertified else uncertified[0] + 1
    assert not bad[:checked].any(), (
        f"{label}: limits left at step {int(np.flatnonzero(bad)[0])} while every command so far was certified; "
        f"worst position {max(np.max(robot.q_min - q), np.max(q - robot.q_max)):.3g} rad, "
        f"speed ratio {np.max(np.abs(v) / robot.v_max):.6f}"
    )
    return bad, uncertified


# -- the viable set and the braking deceleration ---------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), T=st.sampled_from([1e-4, 1e-3, 2e-3, 1e-2]))
def test_viable_set_is_invariant_under_every_admissible_acceleration(seed, T):
    """Lemma 1: from a state in S_D, every a in [a_lo, a_hi] keeps the Euler step in S_D, and
    a* (nearest 0) has |a*| <= D. Tolerance: 1e-12 rad, 1e-9 relative on the energy form."""
    rng = np.random.default_rng(seed)
    n = 64
    q_min, q_max = rng.uniform(-3, -0.01, n), rng.uniform(0.01, 3, n)
    v_max, D = rng.uniform(0.1, 5, n), 10.0 ** rng.uniform(-2, 3, n)
    q = rng.uniform(q_min, q_max)
    up, down = np.sqrt(2 * D * (q_max - q)), np.sqrt(2 * D * (q - q_min))
    s = rng.uniform(-1, 1, n)
    v = np.where(s > 0, s * np.minimum(up, v_max), s * np.minimum(down, v_max))
    a_lo, a_hi, inside = _viability(q, v, q_min, q_max, v_max, D, T)
    assert inside.all(), "a state of S_D was reported outside it"
    a_star = np.clip(0.0, a_lo, a_hi)
    assert np.all(a_lo <= a_hi) and np.all(np.abs(a_star) <= D * (1 + 1e-12)), "no admissible a within [-D, D]"
    for a in (a_lo, a_hi, a_star, rng.uniform(a_lo, a_hi)):
        v1 = v + a * T
        q1 = q + v1 * T
        assert np.all(q1 <= q_max + 1e-12) and np.all(q1 >= q_min - 1e-12), f"{T=}: position left"
        assert np.all(np.abs(v1) <= v_max * (1 + 1e-12)), f"{T=}: speed left"
        room = np.where(v1 > 0, q_max - q1, q1 - q_min)
        assert np.all(v1**2 <= 2 * D * room * (1 + 1e-9) + 1e-12), f"{T=}: the next state is not viable"
        _, _, inside1 = _viability(q1, v1, q_min, q_max, v_max, D, T)
        assert inside1.all(), f"{T=}: the next state is reported outside S_D"


def test_states_outside_the_viable_set_are_flagged_and_brake_at_d():
    q_min, q_max, v_max, D, T = -np.ones(3), np.ones(3), np.full(3, 5.0), np.full(3, 2.0), 1e-3
    q = np.array([0.9, -0.9, 1.2])  # 0.1 rad from a limit at 1 rad/s (stopping needs 0.25 rad); beyond
    v = np.array([1.0, -1.0, 0.0])
    a_lo, a_hi, inside = _viability(q, v, q_min, q_max, v_max, D, T)
    assert inside.tolist() == [False, False, False]
    assert a_hi[0] == pytest.approx(-2.0) and a_lo[1] == pytest.approx(2.0), "must brake at exactly D at least"


@pytest.mark.parametrize("name", ARMS)
def test_braking_box_is_within_the_torque_box(name):
    """Lemma 2: with D from max_deceleration at a state, every vertex a of the box [-D, D]
    gives u = M a + h within the torque bounds (so does every point of it). Tolerance 1e-9 N m."""
    robot = arm(name)
    rng = np.random.default_rng(1)
    lo, span = _window(robot)
    u = robot.u_max
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=robot.nv)))
    checked = 0
    for _ in range(20):
        snap = robot.kinematics(lo + span * rng.random(robot.nv), rng.uniform(-0.3, 0.3, robot.nv) * robot.v_max)
        if np.any(np.abs(snap.h) >= u):
            continue  # gravity alone exceeds a limit here (a weak arm): no braking box exists
        D = max_deceleration(snap, -u, u, fraction=1.0)
        torques = corners * D @ snap.M.T + snap.h
        assert np.all(np.abs(torques) <= u + 1e-9), f"{name=}: a braking vertex needs {np.abs(torques).max():.3g} N m"
        checked += 1
    assert checked >= 10, f"{name=}: only {checked} controllable states"


@pytest.mark.parametrize("name", ARMS)
def test_braking_deceleration_is_seeded_positive_and_meets_c_at_home(name):
    robot = arm(name)
    u = robot.u_max
    a = braking_deceleration(robot, -u, u, robot.v_max, seed=3)
    assert np.array_equal(a, braking_deceleration(robot, -u, u, robot.v_max, seed=3)), "not reproducible"
    assert np.all(a > 0) and np.all(np.isfinite(a))
    home = robot.kinematics(robot.q_home)
    assert np.all(np.abs(home.M) @ a + np.abs(home.h) <= u), f"{name=}: (C) fails at home"
    # fewer samples cannot give a smaller D (the minimum is over a subset), at home it is the largest
    assert np.all(braking_deceleration(robot, -u, u, robot.v_max, samples=0) >= a)
    assert QPLimits.from_robot(robot).decel is not None and 0 < MIN_SPARE < 1


# -- closed loops in MuJoCo ------------------------------------------------------------------------
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(ARMS),
    kind=st.sampled_from(["beyond_limits", "out_of_reach", "figure8"]),
    seed=st.integers(0, 2**32 - 1),
    solver=st.sampled_from([None, "daqp-native"]),
)
def test_closed_loop_keeps_position_and_speed_limits(name, kind, seed, solver):
    """Random arm, random state inside S_D, aggressive reference, either fast back end: zero
    position and speed violations while the commands are certified; on all but the WEAK arms
    they always are, hence zero violations."""
    robot = arm(name)
    law = qp_law(robot, solver=solver)
    rng = np.random.default_rng(seed)
    q0, v0 = viable_state(robot, law.decel, rng)
    reference = aggressive_reference(robot, kind, rng, robot.kinematics(q0).x.copy())
    q, v, cmds = closed_loop(robot, law, reference, q0, v0)
    label = f"{name=} {kind=} {seed=} {solver=}"
    bad, uncertified = assert_no_silent_violation(robot, q, v, cmds, label)
    if name in WEAK:
        if uncertified:
            assert "limits not certified" in cmds[uncertified[0]].status, f"{label}: {cmds[uncertified[0]].status}"
        return
    assert not uncertified, f"{label}: {len(uncertified)} uncertified steps, first: {cmds[uncertified[0]].status}"
    assert not bad.any()
    assert np.array_equal(law.decel, qp_law(robot).decel), "D changed during the run"


def test_issue_case_planar3_target_beyond_reach_holds_joint_2_at_its_limit():
    """Constant([-2.9, -0.5]) with the default limits: an earlier per-state D shrank while
    braking and joint 2 crossed q_min at step 354 by 4.8 mrad."""
    robot = arm("planar3")
    law = qp_law(robot)
    q, v, cmds = closed_loop(robot, law, Constant([-2.9, -0.5]), robot.q_home, np.zeros(3), steps=1600)
    assert not violations(robot, q, v).any(), f"worst below q_min: {np.max(robot.q_min - q):.3g} rad"
    assert all(c.viable for c in cmds) and {c.level for c in cmds} <= {HARD, SOFT}
    gap = q[:, 1].min() - robot.q_min[1]  # joint 2 (index 1) settles at its planning limit
    assert gap < 2 * POSITION_MARGIN, f"joint 2 stayed {gap:.3g} rad from its limit: the test is vacuous"


def test_issue_case_talos_arm_fast_figure_eight():
    """Talos left arm, 15 cm figure-eight: an earlier version left a limit by 0.58 rad from
    step 456 on, at level soft with status solved."""
    robot = arm("talos_left_arm")
    x0 = robot.kinematics(robot.q_home).x.copy()
    ref = FigureEight(x0, 0.15, 0.15, 4.0, np.eye(3)[1], np.eye(3)[2])
    q, v, cmds = closed_loop(robot, qp_law(robot), ref, robot.q_home, np.zeros(robot.nv), steps=1000)
    assert not violations(robot, q, v).any()
    assert all(c.viable for c in cmds), next(c.status for c in cmds if not c.viable)
    assert sum(c.level == SOFT for c in cmds) > 100, "the limits never bound: the test is vacuous"


def test_no_torque_can_hold_then_the_command_says_so():
    """A tenth of planar3's torque cannot hold the stretched arm up against gravity: the QP
    brakes (level brake), reports the joints it cannot certify, and any violation comes after
    such a report."""
    robot = arm("planar3")
    law = qp_law(robot, torque_limit_scale=0.1)
    q0 = np.array([0.0, 0.0, 0.0])  # stretched out horizontally: gravity needs ~3x the torque
    q, v, cmds = closed_loop(robot, law, Constant(robot.kinematics(q0).x.copy()), q0, np.zeros(3), steps=300)
    bad, uncertified = assert_no_silent_violation(robot, q, v, cmds, "planar3 at 0.1 torque")
    assert uncertified, "the arm cannot be held, yet every command claimed the limits"
    first = cmds[uncertified[0]]
    assert "limits not certified" in first.status and "joints" in first.status, first.status
    assert any(c.level == BRAKE for c in cmds), {c.level for c in cmds}
    assert all(np.all(np.abs(c.u) <= law.limits.u_hi) for c in cmds), "a torque bound was exceeded"


def test_a_start_outside_the_viable_set_is_reported():
    robot = arm("panda")
    law = qp_law(robot)
    q0 = robot.q_home.copy()
    q0[1] = robot.q_max[1] - 0.01
    v0 = np.zeros(7)
    v0[1] = 2.0  # 2 rad/s, 0.01 rad from the limit: no braking stops it in time
    cmd = Controller(robot, law, Constant(robot.kinematics(q0).x.copy())).command(0.0, robot.kinematics(q0, v0))
    assert not cmd.viable and "joints [1] outside the viable set" in cmd.status, cmd.status
    assert cmd.qdd[1] <= -law.decel[1] * (1 - 1e-6), "it must brake at least at D"


def test_decel_given_or_fixed_at_the_first_state():
    robot = arm("planar3")
    base = QPLimits.from_robot(robot)
    law = QPLaw(base._replace(decel=None))
    assert law.decel is None
    ref = Constant(robot.kinematics(robot.q_home).x.copy())
    closed_loop(robot, law, ref, robot.q_home, np.zeros(3), steps=5)
    first = law.decel.copy()
    snap = robot.kinematics(robot.q_home)
    assert np.array_equal(first, max_deceleration(snap, base.u_lo, base.u_hi, base.decel_fraction))
    closed_loop(robot, law, ref, robot.q_home + 0.5, np.ones(3), steps=5)
    assert np.array_equal(law.decel, first), "D must not change once fixed"
    given_d = QPLaw(base._replace(decel=[1.0, 2.0, 3.0]))
    assert given_d.decel.tolist() == [1.0, 2.0, 3.0] and given_d.decel.dtype == np.float64


# -- validation of QPLimits ------------------------------------------------------------------------
def _limits(**change):
    n = 3
    fields = dict(u_lo=[-5.0] * n, u_hi=[5.0] * n, q_min=[-1.0] * n, q_max=[1.0] * n, v_max=[2.0] * n)
    fields.update(change)
    return QPLimits(**fields)


BAD_LIMITS = {
    "dt zero": (dict(dt=0.0), InvalidValueError, "limits.dt: expected a finite real value > 0"),
    "dt negative": (dict(dt=-1e-3), InvalidValueError, "limits.dt"),
    "dt nan": (dict(dt=float("nan")), InvalidValueError, "limits.dt"),
    "dt inf": (dict(dt=float("inf")), InvalidValueError, "limits.dt"),
    "dt string": (dict(dt="0.001"), InvalidValueError, "limits.dt"),
    "dt bool": (dict(dt=True), InvalidValueError, "limits.dt"),
    "horizon zero": (dict(horizon_steps=0), InvalidValueError, "horizon_steps: expected an integer >= 1"),
    "horizon float": (dict(horizon_steps=1.5), InvalidValueError, "horizon_steps"),
    "horizon bool": (dict(horizon_steps=True), InvalidValueError, "horizon_steps"),
    "fraction zero": (
        dict(decel_fraction=0.0),
        InvalidValueError,
        r"decel_fraction: expected a real value in \(0, 1\]",
    ),
    "fraction above 1": (dict(decel_fraction=1.5), InvalidValueError, "decel_fraction"),
    "fraction nan": (dict(decel_fraction=float("nan")), InvalidValueError, "decel_fraction"),
    "u shape": (dict(u_hi=[5.0, 5.0]), ShapeError, r"limits.u_hi: expected shape \(3,\), got \(2,\)"),
    "u nan": (dict(u_lo=[-5.0, float("nan"), -5.0]), NonFiniteError, "limits.u_lo"),
    "u order": (
        dict(u_lo=[-5.0, 6.0, -5.0]),
        InvalidValueError,
        r"u_lo < u_hi \(torque bounds\), violated at joints \[1\]",
    ),
    "u scalar": (dict(u_lo=-5.0), ShapeError, r"limits.u_lo: expected shape \(n,\)"),
    "u strings": (dict(u_lo=["a", "b", "c"]), ShapeError, "limits.u_lo: expected a real vector"),
    "u complex": (dict(u_hi=[5 + 1j, 5.0, 5.0]), ShapeError, "limits.u_hi"),
    "q order": (dict(q_min=[2.0, -1.0, -1.0]), InvalidValueError, r"q_min <= q_max .* joints \[0\]"),
    "q nan": (dict(q_max=[1.0, float("nan"), 1.0]), NonFiniteError, "limits.q_max: expected no NaN"),
    "q shape": (dict(q_max=[1.0]), ShapeError, "limits.q_max"),
    "v zero": (dict(v_max=[2.0, 0.0, 2.0]), InvalidValueError, r"v_max > 0 .* joints \[1\]"),
    "v inf": (dict(v_max=[2.0, float("inf"), 2.0]), NonFiniteError, "limits.v_max"),
    "decel shape": (dict(decel=[1.0]), ShapeError, "limits.decel"),
    "decel zero": (dict(decel=[1.0, 0.0, 1.0]), InvalidValueError, "limits.decel: expected values > 0"),
}


@pytest.mark.parametrize("case", BAD_LIMITS)
def test_bad_limits_are_clear_errors(case):
    change, error, message = BAD_LIMITS[case]
    with pytest.raises(error, match=message) as info:
        QPLaw(_limits(**change))
    assert isinstance(info.value, OpspaceError)


def test_lists_are_accepted_and_converted():
    law = QPLaw(
        _limits(q_min=[-np.inf, -1.0, -1.0], q_max=[np.inf, 1, 1], dt=np.float64(2e-3), horizon_steps=np.int64(2))
    )
    lim = law.limits
    for field in ("u_lo", "u_hi", "q_min", "q_max", "v_max"):
        value = getattr(lim, field)
        assert isinstance(value, np.ndarray) and value.dtype == np.float64 and value.shape == (3,), field
    assert type(lim.dt) is float and type(lim.horizon_steps) is int and lim.dt == 2e-3
    robot = arm("planar3")
    cmd = law(robot.kinematics([0.5, 0.2, -0.3]), None, np.zeros(2))  # an unlimited joint 0 works
    assert np.all(np.isfinite(cmd.u)) and cmd.viable
    with pytest.raises(InvalidValueError, match="torque_limit_scale"):
        QPLimits.from_robot(robot, torque_limit_scale=-1.0)
    with pytest.raises(InvalidValueError, match="limits.dt"):
        QPLimits.from_robot(robot, dt=0.0)
