r"""Global-consistency diagnostics: is the learned law the analytic one? (algorithms.md 9, checks 15-16)

Each function is usable on its own from tests, the CLI and notebooks:

(a) :func:`torque_errors` -- ``||u_learned - u_analytic|| / ||u_analytic||`` at the same states,
    same reference acceleration, same metric N and the same posture ``u1``;
(b) :func:`closed_loops` -- the learned and the analytic closed loops from the same state
    (:func:`osc.evaluation.track` measures both, so the task RMS is measured identically);
(c) :func:`joint_deviation` -- ``max_t ||q_learned(t) - q_analytic(t)||_inf`` between them: the
    same redundancy resolution means the arm takes the same posture;
(d) :func:`disagreement` -- two learners (different seeds, different babbling) on shared states;
(e) the ablation without reward weighting is the same learner with ``reward=False``; every
    function above applies to it unchanged (see ``opspace learn`` and :func:`evaluate`).

The analytic reference uses the exact Pinocchio model; it is computed here, for diagnostics
only, never inside the learner.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from osc.controllers import OperationalSpaceController
from osc.evaluation import track
from osc.laws import pointwise_optimal
from osc.references import reference_acceleration
from robots.errors import SimulationError
from robots.simulation import Simulation


class States(NamedTuple):
    """Test states: time [s] (K,), q, v (K, n), and the reference acceleration there (K, m)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    xdd_ref: np.ndarray


def states_of(log, robot, reference, gains, stride: int = 1) -> States:
    """The states of a :class:`robots.Log` with the reference acceleration at each (every
    ``stride``-th step)."""
    t, q, v = log.t[::stride], log.q[::stride], log.v[::stride]
    xdd = np.empty((len(t), robot.m))
    for i in range(len(t)):
        snap = robot.kinematics(q[i], v[i])
        xdd[i] = reference_acceleration(reference.at(t[i]), snap.x, snap.xd, gains)
    return States(t, q, v, xdd)


def analytic_torques(robot, states: States, metric, posture) -> np.ndarray:
    """The exact-model point-wise optimal law ``u*`` [N m] with ``u1 = posture(snap)`` at each state, (K, n)."""
    out = np.empty_like(states.q)
    for i in range(len(states.t)):
        snap = robot.kinematics(states.q[i], states.v[i])
        out[i] = pointwise_optimal(snap, states.xdd_ref[i], metric, posture(snap)).u
    return out


def learned_torques(learner, states: States) -> np.ndarray:
    """The learned law ``mu(q, qd, xdd_ref)`` [N m] at each state (no exploration), (K, n)."""
    robot = learner.robot
    return np.array([learner.predict(robot.kinematics(q, v), x) for q, v, x in zip(*states[1:], strict=True)])


def relative(u, u_ref) -> np.ndarray:
    """``||u_i - u_ref_i|| / ||u_ref_i||`` per row, shape (K,)."""
    return np.linalg.norm(u - u_ref, axis=1) / np.maximum(np.linalg.norm(u_ref, axis=1), 1e-12)


def torque_errors(learner, states: States) -> np.ndarray:
    """(a) Relative torque error of the learned law against the analytic law (same metric, same
    ``u1``, same states), shape (K,)."""
    ua = analytic_torques(learner.robot, states, learner.metric, learner.posture)
    return relative(learned_torques(learner, states), ua)


def stats(err) -> dict:
    """``{"median", "p95", "max"}`` of an error array (NaN-safe; None when empty)."""
    err = np.asarray(err, dtype=float)
    if err.size == 0 or np.all(np.isnan(err)):
        return {"median": None, "p95": None, "max": None}
    return {
        "median": float(np.nanmedian(err)),
        "p95": float(np.nanpercentile(err, 95)),
        "max": float(np.nanmax(err)),
    }


def analytic_controller(learner, reference) -> OperationalSpaceController:
    """The exact-model analytic law with the learner's metric, posture ``u1`` and task gains."""
    return OperationalSpaceController(learner.robot, reference, learner.metric, learner.posture, learner.gains)


class ClosedLoops(NamedTuple):
    """(b) Both closed loops from the same state: :class:`osc.evaluation.TrackResult` each
    (``learned`` is None when its run raised a simulation error)."""

    learned: object
    analytic: object


def closed_loops(learner, reference, q0, v0, cycles: float = 5, warmup_cycles: float = 1) -> ClosedLoops:
    """(b) Run the learned law (exploration off) and the analytic law from ``(q0, v0)`` at
    reference time 0 for ``cycles`` periods, each in a fresh simulation of ``learner.robot``."""
    results = []
    for ctrl in (_Learned(learner, reference), analytic_controller(learner, reference)):
        sim = Simulation(learner.robot)
        sim.reset(q0, v0)
        try:
            results.append(track(learner.robot, ctrl, reference, cycles, sim=sim, warmup_cycles=warmup_cycles))
        except SimulationError:
            results.append(None)
    return ClosedLoops(*results)


class _Learned:
    """The learned law as a controller ``u(t, q, v)`` on ``reference``."""

    def __init__(self, learner, reference):
        self.learner, self.reference = learner, reference

    def __call__(self, t, q, v):
        snap = self.learner.robot.kinematics(q, v)
        xdd = reference_acceleration(self.reference.at(t), snap.x, snap.xd, self.learner.gains)
        return self.learner.predict(snap, xdd)


def joint_deviation(log_a, log_b) -> float:
    """(c) ``max_t max_i |q_a(t) - q_b(t)|`` [rad] over the common length of two logs."""
    k = min(len(log_a.q), len(log_b.q))
    return float(np.max(np.abs(log_a.q[:k] - log_b.q[:k]))) if k else math.nan


def time_to_divergence(result, threshold_m: float = 0.2) -> float | None:
    """Time [s] at which a closed loop's task error first exceeds ``threshold_m`` (None: never)."""
    e = np.linalg.norm(result.error, axis=1)
    bad = np.flatnonzero(~(e <= threshold_m))
    return float(result.log.t[bad[0]]) if len(bad) else None


def disagreement(learner_a, learner_b, states: States) -> np.ndarray:
    """(d) ``||u_a - u_b|| / ||u_analytic||`` of two learned laws on shared states, shape (K,)."""
    ua = analytic_torques(learner_a.robot, states, learner_a.metric, learner_a.posture)
    return np.linalg.norm(learned_torques(learner_a, states) - learned_torques(learner_b, states), axis=1) / np.maximum(
        np.linalg.norm(ua, axis=1), 1e-12
    )


def evaluate(learner, reference, q0, v0, cycles: float = 5, warmup_cycles: float = 1, stride: int = 10) -> dict:
    """(a)-(c) for one learner: closed loops from ``(q0, v0)``, torque errors along the learned
    closed loop (every ``stride``-th step), task RMS of both, joint deviation. JSON-ready dict;
    also returns the loops under ``"_loops"`` and the errors under ``"_torque_err"``."""
    loops = closed_loops(learner, reference, q0, v0, cycles, warmup_cycles)
    out = {"rmse_analytic_m": loops.analytic.metrics["rmse_m"]}
    if loops.learned is None:
        out.update(rmse_learned_m=None, joint_dev_rad=None, time_to_divergence_s=0.0)
        err = np.array([])
    else:
        own = states_of(loops.learned.log, learner.robot, reference, learner.gains, stride)
        err = torque_errors(learner, own)
        out.update(
            rmse_learned_m=loops.learned.metrics["rmse_m"],
            joint_dev_rad=joint_deviation(loops.learned.log, loops.analytic.log),
            time_to_divergence_s=time_to_divergence(loops.learned),
        )
    s = stats(err)
    out.update(median_rel_torque_err=s["median"], p95_rel_torque_err=s["p95"], max_rel_torque_err=s["max"])
    out["_loops"], out["_torque_err"] = loops, err
    return out
