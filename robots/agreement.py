"""Pinocchio versus MuJoCo on the same states: the proof that the two models are one robot."""

from __future__ import annotations

import mujoco
import numpy as np

from .robot import Robot

QUANTITIES = ("M", "h", "x", "J", "Jdot_v")


def mujoco_terms(robot: Robot, mj_model, mj_data, q: np.ndarray, v: np.ndarray) -> dict:
    """MuJoCo's M, h (``qfrc_bias``), site position, 6 x n Jacobian ``[jacp; jacr]`` and the
    6-D ``Jdot v`` (``mj_jacDot``) at ``(q, v)``; all in world axes at the task site."""
    n = robot.nv
    mj_data.qpos[:], mj_data.qvel[:] = q, v
    mj_data.qacc[:] = 0.0
    mujoco.mj_forward(mj_model, mj_data)
    M = np.zeros((n, n))
    mujoco.mj_fullM(mj_model, mj_data, M)
    jac, jacd = np.zeros((6, n)), np.zeros((6, n))
    mujoco.mj_jacSite(mj_model, mj_data, jac[:3], jac[3:], robot.site_id)
    point = mj_data.site_xpos[robot.site_id].copy()
    body = mj_model.site_bodyid[robot.site_id]
    mujoco.mj_jacDot(mj_model, mj_data, jacd[:3], jacd[3:], point, body)
    return dict(M=M, h=mj_data.qfrc_bias.copy(), x=point, J=jac, Jdot_v=jacd @ v)


def max_abs_differences(robot: Robot, n_states: int = 100, seed=0) -> dict[str, float]:
    """Largest absolute Pinocchio-MuJoCo difference of each quantity over random states.

    Compares the full 3-D position, the full 6 x n Jacobian and the full 6-D ``Jdot v``
    (the default task uses a subset of their rows). SI units.
    """
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(robot.mj_model)
    worst = dict.fromkeys(QUANTITIES, 0.0)
    for _ in range(n_states):
        q, v = robot.random_state(rng, margin=0.0, speed=1.0)
        snap = robot.kinematics(q, v)
        mj = mujoco_terms(robot, robot.mj_model, data, q, v)
        pin_terms = dict(M=snap.M, h=snap.h, x=snap.pos, J=snap.J6, Jdot_v=snap.Jdot_v6)
        for key in QUANTITIES:
            worst[key] = max(worst[key], float(np.max(np.abs(pin_terms[key] - mj[key]))))
    return worst
