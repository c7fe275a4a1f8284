"""Where a saved torque learner's tracking error comes from on held-out moves: along its closed
loop (from home, as ``opspace learn`` evaluates it), the task acceleration ``||J M^-1 (u - u*)||``
that the learned command ``u`` gets wrong against the analytic ``u*`` [m/s^2], split into the
rigid-body prior's part (``J M^-1 b`` against ``J M^-1 h``) and the fields' part, over the last
quarter of each move (the ``point`` move ends at rest: a static error there is the fields' bias at
zero context); the supported fraction there and both loops' task RMS.

``python -m bench.static_error MODEL.npz (--robot NAME | --urdf FILE --frame NAME) [MOVE ...]``
(moves: ``point``, ``circle``, ``figure8``; default ``point``). Prints one JSON line per move.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

import robots
from learning import consistency as cc
from learning.persistence import load
from opspace.experiments.learning import heldout_references
from osc.laws import pointwise_optimal


def split(learner, move: str) -> dict:
    """The figures of the module docstring for one named held-out ``move``."""
    robot = learner.robot
    path = cc.from_home(robot, heldout_references(robot, 0)[move])
    home = (robot.q_home, np.zeros(robot.nv))
    ev = cc.evaluate(learner, path, *home, 1, 0, 10, cycle_s=path.duration, fallback="nominal")
    states = cc.states_of(ev["_loops"].learned.log, robot, path, robot.defaults.gains, stride=10)
    rows = []
    for i in range(len(states.t) * 3 // 4, len(states.t)):
        snap = robot.kinematics(states.q[i], states.v[i])
        xdd = states.xdd_ref[i]
        u_star = pointwise_optimal(snap, xdd, learner.metric, learner.posture(snap)).u
        u = learner.predict(snap, xdd)
        b = learner.prior(snap) if learner.prior is not None else np.zeros(robot.nv)
        A = snap.J @ snap.Minv
        fields = np.linalg.norm(A @ ((u - b) - (u_star - snap.h)))
        supported = learner.query(snap, xdd).support.supported
        rows.append((np.linalg.norm(A @ (u - u_star)), np.linalg.norm(A @ (b - snap.h)), fields, supported))
    acc, prior, fields, supported = (np.array(c) for c in zip(*rows, strict=True))
    return {"move": move, "states": len(rows), "supported": float(supported.mean()),
            "task_accel_err_m_s2": float(np.median(acc)), "prior_part_m_s2": float(np.median(prior)),
            "fields_part_m_s2": float(np.median(fields)), "rmse_learned_m": ev["rmse_learned_m"],
            "rmse_analytic_m": ev["rmse_analytic_m"]}  # fmt: skip


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m bench.static_error", description=__doc__.split("\n\n")[0])
    p.add_argument("model")
    p.add_argument("moves", nargs="*", default=["point"], help="point, circle, figure8 (default point)")
    p.add_argument("--robot")
    p.add_argument("--urdf")
    p.add_argument("--frame")
    a = p.parse_intermixed_args(argv)
    robot = robots.load(a.robot) if a.robot else robots.from_urdf(a.urdf, a.frame)
    learner = load(a.model, robot, seed=0)
    for move in a.moves:
        print(json.dumps(split(learner, move)))


if __name__ == "__main__":
    main()
