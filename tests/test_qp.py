"""The QP operational-space law (osc.qp).

Oracles: the analytic point-wise optimal law of the same metric when no bound is active; the bounds
themselves (torque box, joint limits in MuJoCo without MuJoCo's own limits); the Euler step the
viability bound is derived for.
"""

import math

import numpy as np
import pytest

import robots
from osc import Controller, PointwiseOptimal
from osc.evaluation import track
from osc.laws import pointwise_optimal
from osc.qp import (
    CLIPPED,
    HARD,
    SOFT,
    QPLaw,
    QPLimits,
    qp_law,
    SolverUnavailableError,
    joint_acceleration_bounds,
)
from osc.references import FigureEight, MinimumJerk, Reference, default_reference
from robots.errors import InvalidValueError, NonFiniteError, OpspaceError, ShapeError

ROBOTS = {name: robots.load(name) for name in ("planar3", "panda")}
BACKENDS = {"persistent-osqp": (None, {"eps": 1e-9}), "daqp": ("daqp", {})}
AGREE_RTOL = 1e-6  # QP vs analytic law with inactive bounds, relative


def _states(robot, k, seed):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        q, v = robot.random_state(rng, margin=0.1, speed=0.5)
        yield robot.kinematics(q, v), rng.normal(size=robot.m), 5.0 * rng.normal(size=robot.nv)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("metric", ["khatib", "resolved_acceleration", "min_torque"])
@pytest.mark.parametrize("name", ROBOTS)
def test_equals_analytic_law_without_active_bounds(name, metric, backend):
    robot = ROBOTS[name]
    solver, settings = BACKENDS[backend]
    # bounds that cannot bind: 1000x the torque, joint limits 100 rad and 100x the speed away
    far = QPLimits.from_robot(robot, torque_limit_scale=1e3)
    far = far._replace(q_min=far.q_min - 100.0, q_max=far.q_max + 100.0, v_max=100.0 * far.v_max)
    law = QPLaw(far, metric, solver, **settings)
    undamped = 0
    for k, (snap, xdd, u1) in enumerate(_states(robot, 12, seed=0)):
        ref = pointwise_optimal(snap, xdd, metric, u1)
        if ref.damping > 0:
            continue  # near a singularity the analytic law is damped on purpose; the QP is exact
        undamped += 1
        cmd = law(snap, None, xdd, u1)
        assert cmd.level == HARD and not cmd.fallback, f"{name=} {k=} {cmd.level=} {cmd.status=}"
        assert not cmd.active_torque.any() and not cmd.active_joint.any(), f"{name=} {k=}: a bound is active"
        rel = np.linalg.norm(cmd.u - ref.u) / np.linalg.norm(ref.u)
        assert rel <= AGREE_RTOL, f"{name=} {metric=} {backend=} {k=} {rel=:.2e}"
        assert cmd.residual <= 1e-6 * (1 + np.linalg.norm(xdd)), f"{name=} {k=} {cmd.residual=}"
    assert undamped >= 8, f"{name=} {metric=}: only {undamped} undamped states"


@pytest.mark.parametrize("name", ROBOTS)
def test_back_ends_agree_with_active_torque_bounds(name):
    robot = ROBOTS[name]
    limits = QPLimits.from_robot(robot, torque_limit_scale=0.5)
    fast, daqp = QPLaw(limits, solver=None, eps=1e-9), QPLaw(limits, solver="daqp")
    n_active = 0
    for k, (snap, xdd, u1) in enumerate(_states(robot, 10, seed=5)):
        xdd = 20.0 * xdd  # large enough to saturate some joints
        a, b = fast(snap, None, xdd, u1), daqp(snap, None, xdd, u1)
        assert a.level == b.level, f"{name=} {k=} {a.level=} {b.level=}"
        for cmd in (a, b):
            assert np.all(np.abs(cmd.u) <= limits.u_hi), f"{name=} {k=}"
        n_active += a.active_torque.any()
        rel = np.linalg.norm(a.u - b.u) / np.linalg.norm(b.u)
        tol = AGREE_RTOL if a.level == HARD else 1e-4  # the soft levels are solved to eps, unpolished
        assert rel <= tol, f"{name=} {k=} {a.level=} {rel=:.2e}"
    assert n_active >= 3, f"{name=}: only {n_active} states had an active torque bound"


@pytest.mark.parametrize("name", ROBOTS)
def test_tight_torque_limits_on_a_fast_figure_eight(name):
    robot = ROBOTS[name]
    base = default_reference(robot, "figure8")
    ref = FigureEight(base.center, base.a, base.b, 1.0 if name == "planar3" else 1.2, base.e1, base.e2)
    # the analytic law needs more than half the torque here: the test is not vacuous
    analytic = track(robot, Controller(robot, PointwiseOptimal("khatib"), ref), ref, cycles=1)
    assert analytic.metrics["max_abs_torque_over_limit"] > 0.5, f"{name=} {analytic.metrics}"
    ctrl = Controller(robot, qp_law(robot, "khatib", torque_limit_scale=0.5), ref)
    result = track(robot, ctrl, ref, cycles=2, warmup_cycles=1)  # RMS over the second cycle
    m = result.metrics
    assert np.all(np.abs(result.log.u) <= 0.5 * robot.u_max), f"{name=}"
    assert m["max_abs_torque_over_limit"] <= 0.5 + 1e-9 and m["limit_violations"] == 0, f"{name=} {m}"
    assert m["torque_limit_scale"] == 0.5
    assert m["qp_fallback_steps"] > 0 and m["qp_max_residual"] > 0, f"{name=}: the bounds never bound"
    assert np.isfinite(m["rmse_m"]) and m["rmse_m"] < 0.5, f"{name=} {m['rmse_m']=}"
    print(f"{name}: torque-limited figure-eight RMS {m['rmse_m'] * 1e3:.2f} mm in cycle 2 (analytic, unlimited, "
          f"cycle 1: {analytic.metrics['rmse_m'] * 1e3:.2f} mm), {m['qp_fallback_steps']} fallback steps")  # fmt: skip


class _OutAndBack(Reference):
    def __init__(self, start, goal, move_s, hold_s):
        self.out, self.back, self.t_back = (
            MinimumJerk(start, goal, move_s),
            MinimumJerk(goal, start, move_s),
            move_s + hold_s,
        )

    def at(self, t):
        return self.out.at(t) if t < self.t_back else self.back.at(t - self.t_back)


def test_joint_position_limit_holds_in_mujoco_and_the_arm_recovers():
    robot = ROBOTS["panda"]
    x0 = robot.kinematics(robot.q_home).x.copy()
    # toward the base: the analytic law drives joint 2 0.06 rad below its lower limit
    ref = _OutAndBack(x0, x0 + np.array([-0.25, 0.0, 0.0]), 1.5, 0.5)
    sim = robots.Simulation(robot, joint_limits=False)  # MuJoCo does not help
    analytic = robots.rollout(sim, Controller(robot, PointwiseOptimal("khatib"), ref), 2.0)
    assert analytic.q[:, 1].min() < robot.q_min[1] - 0.03, "the analytic law no longer crosses: move the target"
    ctrl = Controller(robot, qp_law(robot, "khatib"), ref)
    sim = robots.Simulation(robot, joint_limits=False)
    log = robots.rollout(sim, ctrl, 4.0)
    assert np.all(log.q >= robot.q_min) and np.all(log.q <= robot.q_max), "a joint crossed its limit"
    assert log.q[:, 1].min() < robot.q_min[1] + 1e-3, "joint 2 never reached its limit: the test is vacuous"
    assert np.all(np.abs(log.v) <= robot.v_max), "a speed limit was exceeded"
    err = np.linalg.norm(log.x[-1] - ref.at(log.t[-1]).x)
    assert err < 1e-4, f"no recovery after the target moved back: {err=:.2e} m"


def test_limits_hold_when_the_target_is_out_of_reach_and_fast():
    """0.6 m in 1 s, beyond the Panda's reach: the analytic law exceeds the speed limits by
    50 %; the QP falls back to the soft task for hundreds of steps and keeps every limit."""
    robot = ROBOTS["panda"]
    x0 = robot.kinematics(robot.q_home).x.copy()
    ref = _OutAndBack(x0, x0 + np.array([0.6, 0.0, 0.0]), 1.0, 0.5)
    ctrl = Controller(robot, qp_law(robot, "khatib"), ref)
    log = robots.rollout(robots.Simulation(robot, joint_limits=False), ctrl, 3.5)
    s = ctrl.summary()
    assert np.all(np.abs(log.v) <= robot.v_max) and np.all(log.q >= robot.q_min) and np.all(log.q <= robot.q_max)
    assert s["qp_fallback_steps"] > 100 and s["qp_max_residual"] > 1.0, s
    assert np.linalg.norm(log.x[-1] - ref.at(log.t[-1]).x) < 1e-4, "no recovery after the target came back"


def test_speed_limit_holds_in_mujoco():
    robot = ROBOTS["planar3"]
    limits = QPLimits.from_robot(robot)._replace(v_max=np.full(3, 0.8))
    x0 = robot.kinematics(robot.q_home).x.copy()
    ref = MinimumJerk(x0, x0 + np.array([-0.5, 0.3]), 0.6)
    ctrl = Controller(robot, QPLaw(limits, "khatib"), ref)
    log = robots.rollout(robots.Simulation(robot), ctrl, 1.5)
    assert np.abs(log.v).max() <= 0.8, f"{np.abs(log.v).max()=}"
    assert np.abs(log.v).max() > 0.79, "the speed limit never bound: the test is vacuous"


@pytest.mark.parametrize("backend", BACKENDS)
def test_infeasible_task_falls_back_to_the_soft_task(backend):
    robot = ROBOTS["panda"]
    solver, settings = BACKENDS[backend]
    law = QPLaw(QPLimits.from_robot(robot, torque_limit_scale=0.5), "khatib", solver, **settings)
    for snap, xdd, u1 in _states(robot, 3, seed=7):
        cmd = law(snap, None, 1e3 * xdd, u1)  # 1000 m/s^2 is beyond half the torque
        assert cmd.fallback and cmd.level == SOFT, f"{cmd.level=} {cmd.status=}"
        assert cmd.residual > 1.0 and np.isfinite(cmd.u).all()
        assert np.all(np.abs(cmd.u) <= law.limits.u_hi) and cmd.active_torque.any()
        # the soft task still helps: it reduces the residual of doing nothing (u = h)
        At = snap.J @ snap.Minv
        assert cmd.residual < np.linalg.norm(At @ snap.h - (1e3 * xdd - snap.Jdot_v + At @ snap.h))


def test_inconsistent_bounds_still_give_a_finite_bounded_command():
    robot = ROBOTS["panda"]
    law = QPLaw(QPLimits.from_robot(robot, torque_limit_scale=0.01))  # gravity alone needs more
    snap = robot.kinematics(robot.q_home, np.full(7, 1.0))
    cmd = law(snap, None, np.zeros(3))
    assert cmd.fallback and cmd.level != HARD and cmd.level != CLIPPED, cmd.level
    assert np.isfinite(cmd.u).all() and np.all(np.abs(cmd.u) <= law.limits.u_hi)
    assert cmd.residual > 0


def test_viability_bound_never_demands_more_than_the_available_deceleration():
    rng = np.random.default_rng(11)
    n, T = 200, 1e-3
    q_min, q_max, v_max = np.full(n, -1.0), np.full(n, 1.0), np.full(n, 2.0)
    q = rng.uniform(-1.2, 1.2, n)  # some beyond a limit
    v = rng.uniform(-3.0, 3.0, n)  # some beyond the speed limit
    D = rng.uniform(0.5, 50.0, n)
    lo, hi = joint_acceleration_bounds(q, v, q_min, q_max, v_max, D, T)
    assert np.all(lo <= hi) and np.all(hi >= -D - 1e-12) and np.all(lo <= D + 1e-12)
    # from viable states, braking at D is allowed, and the Euler step stays inside the limits
    viable = (np.abs(v) <= v_max) & (q >= q_min) & (q <= q_max)
    viable &= np.where(v > 0, v**2 <= 2 * D * (q_max - q), v**2 <= 2 * D * (q - q_min))
    assert viable.sum() > 20
    brake = -np.sign(v) * D
    ok = (lo - 1e-9 <= brake) & (brake <= hi + 1e-9)
    assert np.all(ok[viable]), "braking at D was not allowed from a viable state"
    for a in (lo, hi):
        v1 = v + a * T
        q1 = q + v1 * T
        assert np.all((q1 <= q_max + 1e-12)[viable] & (q1 >= q_min - 1e-12)[viable])
        assert np.all(np.abs(v1[viable]) <= v_max[viable] + 1e-12)
        # and the next state is viable again
        room = np.where(v1 > 0, q_max - q1, q1 - q_min)
        assert np.all((v1**2 <= 2 * D * room + 1e-9)[viable])


def test_bad_input_is_an_error_not_a_nan():
    robot = ROBOTS["planar3"]
    law = QPLaw(QPLimits.from_robot(robot))
    snap = robot.kinematics(robot.q_home)
    with pytest.raises(ShapeError, match=r"expected shape \(2,\), got \(3,\)"):
        law(snap, None, np.zeros(3))
    with pytest.raises(NonFiniteError):
        law(snap, None, np.array([np.nan, 0.0]))
    with pytest.raises(ShapeError):
        law(snap, None, np.zeros(2), u1=np.zeros(7))
    with pytest.raises(InvalidValueError, match="expected 3 joints"):
        law(ROBOTS["panda"].kinematics(ROBOTS["panda"].q_home), None, np.zeros(3))
    with pytest.raises(InvalidValueError, match="torque_limit_scale"):
        QPLimits.from_robot(robot, torque_limit_scale=0.0)
    with pytest.raises(InvalidValueError, match="horizon_steps"):
        QPLimits.from_robot(robot, horizon_steps=0)
    with pytest.raises(InvalidValueError, match="QPLimits"):
        QPLaw(robot.u_max)


def test_missing_solver_names_the_install_command():
    robot = ROBOTS["planar3"]
    with pytest.raises(SolverUnavailableError, match=r"pip install qpsolvers\[no_such_solver\]") as info:
        QPLaw(QPLimits.from_robot(robot), solver="no_such_solver")
    assert isinstance(info.value, OpspaceError) and "daqp" in str(info.value)  # lists the installed ones


def test_law_summary_counts_and_resets():
    robot = ROBOTS["planar3"]
    ctrl = Controller(robot, qp_law(robot, torque_limit_scale=0.5), default_reference(robot))
    ctrl(0.0, robot.q_home, np.zeros(3))
    s = ctrl.summary()
    assert s["qp_steps"] == 1 and s["qp_fallback_steps"] == 0 and s["torque_limit_scale"] == 0.5
    ctrl.reset()
    assert ctrl.summary()["qp_steps"] == 0


@pytest.mark.parametrize("name", ["planar3", "panda"])
def test_a_lean_qp_law_gives_the_same_torques_without_its_diagnostics(name):
    """diagnostics=False skips the residual, active sets, qdd and viability, nothing else: over
    a closed loop where the torque bounds bind, the same torques bit for bit."""
    robot = ROBOTS[name]
    base = default_reference(robot, "figure8")
    fast = FigureEight(base.center, base.a, base.b, 1.2, base.e1, base.e2)  # half the torque binds
    logs, laws = [], [qp_law(robot, torque_limit_scale=0.5), qp_law(robot, torque_limit_scale=0.5, diagnostics=False)]
    for law in laws:
        logs.append(robots.rollout(robots.Simulation(robot), Controller(robot, law, fast), 0.6))
    assert np.array_equal(logs[0].u, logs[1].u)
    cmd = Controller(robot, laws[1], fast).command(0.0, robot.kinematics(robot.q_home))
    assert math.isnan(cmd.residual) and cmd.active_torque is None and cmd.qdd is None and cmd.viable is None
    assert laws[1].summary()["qp_max_residual"] is None and laws[0].summary()["qp_max_residual"] >= 0
    with pytest.raises(InvalidValueError, match="diagnostics"):
        qp_law(robot, diagnostics="no")
