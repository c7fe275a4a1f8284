"""Benchmark of the online learner (issue 5): per-step cost of the learned law and of learning.

Keys (planar3, Khatib metric, default :class:`learning.learner.LearnerConfig`, after a short
babbling + tracking run so the fields exist):

* ``predict_us`` -- the learned law alone, ``LearnedOSC.predict(snap, xdd)`` (activations,
  blending); snapshot excluded;
* ``predict_update_us`` -- one learning step ``command`` + ``observe``: activations, blended
  prediction, shaped exploration, reward weight and the update of the active fields;
* ``active_fields`` -- fields blended/updated at the timed state;
* ``loop_x_realtime`` -- the whole learning loop (snapshot, reference, learner, MuJoCo step
  through :class:`robots.Simulation`) as a multiple of real time, on the figure-eight;
* ``sim_step_us``, ``kinematics_us`` -- references measured in the same run:
  ``Simulation.step`` (with a ``reset`` to stay at the state) and ``Robot.kinematics`` alone.
"""

from __future__ import annotations

import time

import numpy as np

import robots
from learning.learner import LearnedOSC, train
from osc.references import default_reference, reference_acceleration

from . import median_us, reference_us


def run(quick: bool = False) -> dict:
    robot = robots.load("planar3")
    ref = default_reference(robot)
    learner = LearnedOSC(robot, seed=0, reference=ref)
    sim = robots.Simulation(robot)
    # 8 s of tracking = the soft-start ramp (two periods): the run ends at reference phase 0,
    # where the continuation below (no ramp, reference clock = sim.time) picks up
    train(learner, sim, ref, 8.0 if quick else 20.0, 8.0, seed=1)
    loop_s = 4.0 if quick else 12.0
    t0 = time.perf_counter()
    hist = train(learner, sim, ref, 0.0, loop_s, seed=2, ramp_s=0.0)  # continues tracking, still learning
    wall = time.perf_counter() - t0
    if hist.diverged_at is not None:
        loop_s = hist.diverged_at  # not expected; keeps the figure honest if it happens
    # micro-benchmarks last: repeating one sample thousands of times corrupts the model
    snap = robot.kinematics(sim.q, sim.v)
    xdd = reference_acceleration(ref.at(sim.time), snap.x, snap.xd)
    qacc = sim.qacc.copy()
    repeat = 500 if quick else 3000
    predict = median_us(lambda: learner.predict(snap, xdd), repeat)
    active = len(learner.fields.locate(np.r_[snap.q, snap.v], allocate=False).idx)

    def learn_step():
        learner.command(snap, xdd)
        learner.observe(qacc)

    step = median_us(learn_step, repeat)
    refs = reference_us(robot, snap, learner.predict(snap, xdd), repeat)
    return {
        "planar3": {
            "predict_us": predict,
            "predict_update_us": step,
            "active_fields": active,
            "n_receptive_fields": learner.fields.n_fields_,
            "loop_sim_s": loop_s,
            "loop_x_realtime": loop_s / wall,
            **refs,
        }
    }
