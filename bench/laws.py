"""Per-step cost of the analytic laws, against a lean hand-inlined Khatib step (the floor).

A step is what a 1 kHz loop does at each tick: ``robot.kinematics(q, v)`` (one Pinocchio pass),
the task PD ``xdd_ref`` for a fixed target, the model-free posture ``u1`` and the law. The floor
does the same work inline with its own Pinocchio calls (computeAllTerms, computeMinverse, frame
Jacobian, Jdot v) and plain numpy (``np.linalg.solve`` for ``Lambda``), no snapshot, no
validation, no diagnostics. ``ratio = khatib_us / floor_us``; the two are measured alternately
in the same run, so the ratio holds on a loaded machine. Keys per robot (all medians [us]):
``snapshot_us``, ``pinocchio_us`` (the floor's Pinocchio calls alone), ``floor_us``,
``khatib_us``, ``resolved_acceleration_us``, ``min_torque_us``, ``resolved_velocity_us`` (its
controller call: two snapshots, the rate law and the servo), ``controller_us`` (the Khatib
controller call with the figure-eight reference), ``ratio``.
"""

from __future__ import annotations

import statistics

import numpy as np
import pinocchio as pin

import robots
from osc import Controller, default_reference, get_metric, make_law, pointwise_optimal
from osc.posture import default_posture
from osc.references import DEFAULT_GAINS, Target, reference_acceleration

from . import median_us

TORQUE_LAWS = ("khatib", "resolved_acceleration", "min_torque")


def _floor(robot, q, v, target, posture):
    """The lean Khatib step with posture, as a closure."""
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id
    lwa, zero, r = pin.LOCAL_WORLD_ALIGNED, np.zeros(robot.nv), robot.task_rows
    rows = slice(r[0], r[-1] + 1)  # a view, not a fancy-index copy (both arms: contiguous rows)
    kp, kd = DEFAULT_GAINS
    kp0, kd0, q0 = posture.kp, posture.kd, posture.q_rest
    x_d, xd_d, xdd_d = target

    def step():
        pin.computeAllTerms(model, data, q, v)
        Minv = pin.computeMinverse(model, data, q)
        J = pin.getFrameJacobian(model, data, fid, lwa)[rows]
        x = pin.updateFramePlacement(model, data, fid).translation[rows]
        h = data.nle
        pin.forwardKinematics(model, data, q, v, zero)
        Jdv = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector[rows]
        xdd = xdd_d + kd * (xd_d - J @ v) + kp * (x_d - x)
        u1 = -kp0 * (q - q0) - kd0 * v
        JMinv = J @ Minv
        y = np.linalg.solve(JMinv @ J.T, xdd - Jdv + JMinv @ (h - u1))
        return u1 + J.T @ y

    return step


def _law_step(robot, q, v, target, posture, metric):
    met = get_metric(metric)

    def step():
        s = robot.kinematics(q, v)
        xdd = reference_acceleration(target, s.x, s.J @ s.v, DEFAULT_GAINS)
        return pointwise_optimal(s, xdd, met, posture(s))

    return step


def _alternating(fns: dict, repeat: int, rounds: int = 3) -> dict:
    """Median over ``rounds`` of each function's median time, rounds interleaved."""
    samples = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            samples[k].append(median_us(fn, repeat=repeat, warmup=repeat // 10))
    return {k: statistics.median(v) for k, v in samples.items()}


def bench_robot(name: str, quick: bool = False) -> dict:
    """The timings of one robot (keys in the module docstring)."""
    robot = robots.load(name)
    q, v = robot.random_state(0)
    posture = default_posture(robot)
    snap = robot.kinematics(q, v)
    target = Target(snap.x + 0.01, np.zeros(robot.m), np.zeros(robot.m))
    floor = _floor(robot, q, v, target, posture)
    check = pointwise_optimal(snap, reference_acceleration(target, snap.x, snap.xd), "khatib", posture(snap)).u
    if np.abs(floor() - check).max() > 1e-9 * np.abs(check).max():
        raise RuntimeError(f"{name}: the floor step does not compute the Khatib law")
    ref = default_reference(robot)
    ctrl = Controller(robot, make_law("khatib", robot), ref, posture)
    rv = Controller(robot, make_law("resolved_velocity", robot), ref)
    clock = iter(range(10**9))  # strictly increasing times: the RMRC controller keeps integrating

    fns = {
        "floor_us": floor,
        **{f"{law}_us": _law_step(robot, q, v, target, posture, law) for law in TORQUE_LAWS},
        "snapshot_us": lambda: robot.kinematics(q, v),
        "controller_us": lambda: ctrl(0.5, q, v),
        "resolved_velocity_us": lambda: rv(next(clock) * 1e-3, q, v),
    }
    out = _alternating(fns, repeat=300 if quick else 2000, rounds=1 if quick else 3)
    data = robot.model.createData()
    lwa, zero, fid = pin.LOCAL_WORLD_ALIGNED, np.zeros(robot.nv), robot.frame_id

    def pinocchio_only():
        pin.computeAllTerms(robot.model, data, q, v)
        pin.computeMinverse(robot.model, data, q)
        pin.getFrameJacobian(robot.model, data, fid, lwa)
        pin.updateFramePlacement(robot.model, data, fid)
        pin.forwardKinematics(robot.model, data, q, v, zero)
        pin.getFrameClassicalAcceleration(robot.model, data, fid, lwa)

    out["pinocchio_us"] = median_us(pinocchio_only, repeat=300 if quick else 2000)
    out["ratio"] = out["khatib_us"] / out["floor_us"]
    return {k: round(val, 3) for k, val in out.items()}


def run(quick: bool = False) -> dict:
    """``{"planar3": {...}, "panda": {...}}`` (keys in the module docstring)."""
    return {name: bench_robot(name, quick) for name in ("planar3", "panda")}
