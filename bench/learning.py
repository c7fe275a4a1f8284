"""Benchmark of the online learners on every arm: the per-step cost of learning against the
analytic law, and the learning loop against the analytic control loop, both measured in the same
run so that the ratios hold across machines.

For each robot (``planar3``, ``panda``) and learner kind -- ``learn_osc`` (torque learner,
Khatib metric, the robot's :func:`learning.config.kind_config`) and ``learn_rv``
(resolved-velocity learner) -- a learner is first trained on the robot's own schedule over its
training region with its derived settings (:func:`opspace.experiments.learning.train_one`,
shortened; ``curriculum="figure8"`` for the single-curve preset) so that its fields exist; then,
from a state on the reference (the analytic loop's after two periods, at phase 0), with the
training fallback where the learner is not yet trusted, as in training:

* ``learner_step_us`` -- one learning step as it runs in the loop: the learned law with
  exploration (active fields, blend, exploration draw; for ``learn_rv`` inside the rate servo)
  plus :meth:`~learning.learner.OnlineRWR.observe` (relabel, reward weight, update of the
  active fields); median [us] at the trained state;
* ``khatib_us`` -- the analytic Khatib law (N = M^-1, with its posture ``u1``) on the same
  snapshot; ``analytic_us`` -- the analytic law of the same kind (Khatib, or the resolved-velocity
  servo); ``learner_step_over_khatib``, ``learner_step_over_analytic`` the ratios;
* ``learn_loop_realtime_x`` -- simulated seconds per wall second of the whole online learning
  loop (:func:`learning.training.train` with the learned law driving: simulation, snapshot,
  reference, learner); ``analytic_loop_realtime_x`` -- the same loop with the analytic law of the
  same kind and no learner, from the same state; ``learn_loop_over_analytic_loop`` the ratio of
  their wall times;
* ``learn_loop_diverged`` (the learned loop stopped early on a task error above the training's
  divergence threshold or a simulation error; its figures are then per simulated second of the
  part that ran), ``learn_loop_max_err_m``,
  ``trained_diverged_s`` (the training run's divergence time, None: none);
* ``n_receptive_fields``, ``active_fields`` (blended at the timed state), ``timed_state_supported``
  (the learned law, not the fallback, drives there), ``sim_step_us`` and
  ``kinematics_us`` (references, :func:`bench.reference_us`).

Loops are timed alternately (learned, analytic, learned, ...) and the medians kept, so a load
change on the machine hits both.
"""

from __future__ import annotations

import copy
import statistics
import time

import robots
from learning.laws import learned_law
from learning.training import DIVERGED_ERR_M, TRACKING, train
from opspace.experiments.learning import Spec, plan, train_one
from osc.catalog import make_law
from osc.controller import Controller
from osc.references import default_reference

from . import median_us, reference_us

BENCHED_LAWS = {"learn_osc": "osc", "learn_rv": "resolved_velocity"}


def _analytic_loop(robot, sim, controller, seconds: float) -> float:
    """Wall time [s] of ``seconds`` of the analytic control loop: snapshot, reference, law, step
    (the loop of :func:`learning.training.train` without the learner)."""
    steps = int(round(seconds / sim.dt))
    controller.reset()
    t0_sim = sim.time
    t0 = time.perf_counter()
    snap = robot.kinematics(sim.q, sim.v)
    for _ in range(steps):
        sim.step(controller.command(sim.time - t0_sim, snap).u)
        snap = robot.kinematics(sim.q, sim.v)
    return time.perf_counter() - t0


def bench_kind(robot_name: str, kind: str, quick: bool = False, curriculum: str = "region") -> dict:
    robot = robots.load(robot_name)
    reference = default_reference(robot)
    # the robot's schedule, its online phase cut to the hand-over and a few periods: the timings
    # need fields and statistics like a learner's, not a finished learner; over the region (the
    # default of `opspace learn`, its derived settings) the loops run as training does, the
    # training fallback driving where the learner is not yet trusted
    preset = dict(second=False, ablation=False, curriculum=curriculum, heldout=0)
    first = plan(robot, Spec(kind=kind, **preset))
    babble_s = min(first.babble_s, 20.0) if quick else first.babble_s
    track_s = first.hold_s + first.ramp_s + first.reference_period * (1 if quick else 3)
    spec = Spec(kind=kind, minutes=(babble_s + track_s) / 60.0, babble_s=babble_s, **preset)
    p = plan(robot, spec)
    run = train_one(robot, p, "A", 0, p.babbling, p.config)
    learner = run.learner
    dt = 1e-3
    law = learned_law(learner, explore=True, dt=dt, fallback=p.train_fallback)
    analytic = make_law("resolved_velocity" if kind == "resolved_velocity" else "khatib", robot)
    khatib = make_law("khatib", robot)
    # the timed loops start on the reference: the analytic Khatib loop run for two whole
    # periods from home ends at its phase 0 (training itself ends wherever its curriculum was)
    lead_in = robots.Simulation(robot)
    _analytic_loop(robot, lead_in, Controller(robot, khatib, reference), 2 * reference.period)
    q0, v0 = lead_in.q, lead_in.v
    # the loops, alternately, each from that state over the same simulation settings
    loop_s = 2.0 if quick else 4.0
    learn_wall, analytic_wall, learned_sim, worst_err = [], [], [], 0.0
    for _ in range(2 if quick else 3):
        sim = robots.Simulation(robot)
        sim.reset(q0, v0)
        trial = copy.deepcopy(learner)  # each round learns from the same state
        t0 = time.perf_counter()
        # a diverging learner stops the loop (its cost is then timed per simulated second of
        # what ran; the flag below says so)
        behaviour = Controller(robot, learned_law(trial, explore=True, dt=dt, fallback=p.train_fallback), reference, None)
        hist = train(trial, sim, behaviour, loop_s, TRACKING)
        learn_wall.append(time.perf_counter() - t0)
        learned_sim.append(max(hist.diverged_at, dt) if hist.diverged_at is not None else loop_s)
        worst_err = max(worst_err, max(hist.err, default=0.0))
        sim = robots.Simulation(robot)
        sim.reset(q0, v0)
        analytic_wall.append(_analytic_loop(robot, sim, Controller(robot, analytic, reference), loop_s))
    lw, aw = statistics.median(learn_wall), statistics.median(analytic_wall)
    # per-step costs last: repeating one sample thousands of times corrupts the model
    sim = robots.Simulation(robot)
    sim.reset(q0, v0)
    ctrl = Controller(robot, law, reference, None)
    snap = robot.kinematics(sim.q, sim.v)
    target = reference.at(0.0)
    xdd = ctrl.task.reference_acceleration(snap, target, ctrl.gains)
    sim.step(law(snap, ctrl.task, xdd, None, target).u)
    next_snap = robot.kinematics(sim.q, sim.v)
    qacc = sim.qacc.copy()
    learner.observe(qacc, next_snap)
    supported = bool(learner.query(snap, xdd).support.supported)  # before the repeats corrupt the model
    repeat = 500 if quick else 3000

    def learn_step():
        law(snap, ctrl.task, xdd, None, target)
        learner.observe(qacc, next_snap)

    kh_ctrl = Controller(robot, khatib, reference)
    u1 = kh_ctrl.posture(snap)
    an_ctrl = Controller(robot, analytic, reference)
    u1_an = None if an_ctrl.posture is None else an_ctrl.posture(snap)
    out = {"learner_step_us": median_us(learn_step, repeat)}
    out["khatib_us"] = median_us(lambda: khatib(snap, kh_ctrl.task, xdd, u1, target), repeat)
    out["analytic_us"] = median_us(lambda: analytic(snap, an_ctrl.task, xdd, u1_an, target), repeat)
    out["learner_step_over_khatib"] = out["learner_step_us"] / out["khatib_us"]
    out["learner_step_over_analytic"] = out["learner_step_us"] / out["analytic_us"]
    out["learn_loop_realtime_x"] = statistics.median(learned_sim) / lw
    out["analytic_loop_realtime_x"] = loop_s / aw
    out["learn_loop_over_analytic_loop"] = (lw / statistics.median(learned_sim)) / (aw / loop_s)
    # a simulation error cut the loop short, or the task error passed the training's threshold
    out["learn_loop_diverged"] = any(s < loop_s for s in learned_sim) or worst_err > DIVERGED_ERR_M
    out["learn_loop_max_err_m"] = worst_err
    out["trained_diverged_s"] = run.history.diverged_at
    out["n_receptive_fields"] = learner.fields.n_fields_
    out["active_fields"] = len(learner.fields.locate(learner.inputs.z(snap), allocate=False).idx)
    out["timed_state_supported"] = supported
    out.update(reference_us(robot, snap, law(snap, ctrl.task, xdd, None, target).u, repeat))
    return out


def run(quick: bool = False) -> dict:
    """``{"planar3": {"learn_osc": {...}, "learn_rv": {...}}, "panda": {...}}`` (keys in the module docstring)."""
    return {name: {key: bench_kind(name, kind, quick) for key, kind in BENCHED_LAWS.items()} for name in ("planar3", "panda")}


KERNEL_KEYS = ("learner_step_us", "khatib_us", "learner_step_over_khatib", "learn_loop_realtime_x",
               "analytic_loop_realtime_x", "n_receptive_fields", "active_fields")  # fmt: skip


def compiled_against_numpy(robot_name: str, kind: str = "osc", rounds: int = 2) -> dict:
    """``{"compiled": [...], "numpy": [...]}``: :func:`bench_kind` (quick) with the receptive
    fields' compiled kernels and with their NumPy path, alternately ``rounds`` times each
    (:data:`KERNEL_KEYS` of every round): what the numba dependency buys for a whole learner."""
    import learning.fields as fields_mod

    out = {"compiled": [], "numpy": []}
    try:
        for _ in range(rounds):
            for path in out:
                fields_mod._KERNELS = None if path == "compiled" else False  # None: look for numba again
                r = bench_kind(robot_name, kind, quick=True)
                out[path].append({k: r[k] for k in KERNEL_KEYS})
    finally:
        fields_mod._KERNELS = None
    return out


if __name__ == "__main__":
    import json
    import sys

    if "--kernels" in sys.argv:  # python -m bench.learning --kernels
        print(json.dumps({name: compiled_against_numpy(name) for name in ("planar3", "panda")}, indent=1))
    else:
        print(json.dumps(run(quick=True), indent=1))
