"""Benchmark of learning at 7 DoF (issue 6): per-step costs on the panda and, unless ``quick``,
samples-to-target learning curves.

Per-step keys under ``"panda"`` (after a short training run so the fields exist; medians [us]):

* ``osc_predict_us``, ``osc_predict_update_us`` -- :class:`learning.panda.ProjectedOSC`
  (fields over q, width 0.1 rad, Khatib): the learned law alone, and ``command`` + ``observe``
  (activations, blend, shaped exploration, projected null-space weight, update);
* ``rate_predict_us``, ``rate_predict_update_us`` -- :class:`learning.velocity.LearnedRate`
  (width 0.05 rad): ``predict``, and ``command`` + ``observe``;
* ``osc_loop_x_realtime``, ``rate_loop_x_realtime`` -- the whole learning loops (snapshots,
  learner, servo, MuJoCo step) as multiples of real time;
* ``sim_step_us``, ``kinematics_us`` -- references measured in the same run.

``python -m bench.learning_7dof`` also runs the experiments of :mod:`learning.experiments7`
(resolved velocity 5 min, Khatib and resolved acceleration 10 min) and a planar3 Khatib run for
comparison (:func:`curves`, about 15 minutes of wall time, so not part of ``opspace bench``),
and writes the curves and reports to ``bench/learning_7dof_curves.json`` and the plot to
``bench/learning_7dof_curves.png``.
"""

from __future__ import annotations

import json
import pathlib
import time

import numpy as np

import robots
from learning.experiments7 import osc_experiment, velocity_experiment
from learning.panda import CartesianBabbling, ProjectedOSC, train_osc
from learning.velocity import LearnedRate, train_rate
from osc.references import default_reference, reference_acceleration

from . import median_us, reference_us

HERE = pathlib.Path(__file__).parent


def _costs(quick: bool) -> dict:
    robot = robots.load("panda")
    ref = default_reference(robot)
    repeat = 300 if quick else 2000
    out = {}
    # operational space
    learner = ProjectedOSC(robot, None, 0, field_space="q", width_q=0.1, sigma=0.5)
    sim = robots.Simulation(robot)
    train_osc(learner, sim, ref, 12.0, 0.0, CartesianBabbling(), 1.0, seed=1)
    loop_s = 4.0 if quick else 8.0
    t0 = time.perf_counter()
    hist = train_osc(learner, sim, ref, 0.0, loop_s, seed=1)
    wall = time.perf_counter() - t0
    out["osc_loop_x_realtime"] = (hist.diverged_at or loop_s) / wall
    snap = robot.kinematics(sim.q, sim.v)
    xdd = reference_acceleration(ref.at(sim.time), snap.x, snap.xd)
    qacc = sim.qacc.copy()
    out["osc_predict_us"] = median_us(lambda: learner.predict(snap, xdd), repeat)

    def osc_step():
        learner.command(snap, xdd)
        learner.observe(qacc)

    out["osc_predict_update_us"] = median_us(osc_step, repeat)
    out["osc_n_receptive_fields"] = learner.fields.n_fields_
    out["osc_active_fields"] = len(learner.fields.locate(snap.q, allocate=False).idx)
    # resolved velocity
    rate = LearnedRate(robot, seed=0)
    sim = robots.Simulation(robot)
    train_rate(rate, sim, ref, 8.0, 0.0)
    t0 = time.perf_counter()
    hist, _ = train_rate(rate, sim, ref, 0.0, loop_s)
    wall = time.perf_counter() - t0
    out["rate_loop_x_realtime"] = (hist.diverged_at or loop_s) / wall
    s1 = robot.kinematics(sim.q, sim.v)
    xd = s1.J @ s1.v
    out["rate_predict_us"] = median_us(lambda: rate.predict(s1.q, xd), repeat)

    def rate_step():
        rate.command(s1.q, xd)
        rate.observe(s1)

    out["rate_predict_update_us"] = median_us(rate_step, repeat)
    out["rate_n_receptive_fields"] = rate.fields.n_fields_
    out.update(reference_us(robot, snap, learner.predict(snap, xdd), repeat))
    return out


def curves(seed: int = 0) -> dict:
    """The learning curves of the 7-DoF experiments and a planar3 reference run (long: ~30 min wall)."""
    from learning import consistency as cc
    from learning.learner import LearnedOSC, train

    out = {}
    rv = velocity_experiment(minutes=5.0, seed=seed)
    out["panda_resolved_velocity"] = {
        "curve": rv["curve"],
        "target": 0.10,
        "stretch": 0.05,
        "metric": "median rel. velocity err",
        "report": _public(rv),
    }
    for metric in ("khatib", "resolved_acceleration"):
        r = osc_experiment(metric=metric, minutes=10.0, seed=seed)
        out[f"panda_{metric}"] = {
            "curve": r["curve"],
            "target": 0.02,
            "metric": "median rel. torque err against ||u* - h||",
            "report": _public(r),
        }
    # planar3: the issue-5 learner and schedule, probed the same way
    robot = robots.load("planar3")
    ref = default_reference(robot)
    learner = LearnedOSC(robot, seed=seed, reference=ref)
    sim = robots.Simulation(robot)
    res = cc.closed_loops(learner, ref, robot.q_home, np.zeros(robot.nv), 2).analytic
    st = cc.states_of(res.log, robot, ref, learner.gains, stride=20)
    curve = {"t_s": [], "samples": [], "median_rel_torque_err": []}
    train(learner, sim, ref, 60.0, 0.0, seed=seed + 1000)
    for _ in range(5):
        train(learner, sim, ref, 0.0, 60.0, seed=seed + 1000)
        curve["t_s"].append(sim.time)
        curve["samples"].append(learner.samples)
        curve["median_rel_torque_err"].append(cc.stats(cc.torque_errors(learner, st))["median"])
    out["planar3_khatib"] = {"curve": curve, "target": 0.02, "metric": "median rel. torque err (of ||u*||)"}
    return out


def _public(report: dict) -> dict:
    return {k: v for k, v in report.items() if not k.startswith("_")}


def plot(data: dict, path) -> None:
    """Samples-to-target curves, one line per experiment, targets dotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    for name, d in data.items():
        c = d["curve"]
        key = next(
            k for k in ("median_rel_velocity_err", "median_rel_torque_err_dynamic", "median_rel_torque_err") if k in c
        )
        y = np.array([np.nan if v is None else v for v in c[key]], dtype=float)
        line = ax.semilogy(np.array(c["samples"]) / 1e3, y * 100, "o-", ms=3, label=f"{name} ({d['metric']})")[0]
        ax.axhline(d["target"] * 100, color=line.get_color(), ls=":", lw=0.8)
    ax.set(xlabel="samples [thousands] (1 kHz: = simulated seconds)", ylabel="median relative error [%]")
    ax.set_title("samples to target: learned law vs analytic law (targets dotted)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(quick: bool = False) -> dict:
    return {"panda": _costs(quick)}


def write_curves() -> dict:
    """Run :func:`curves`; write ``bench/learning_7dof_curves.json`` and ``.png``."""
    data = curves()
    (HERE / "learning_7dof_curves.json").write_text(json.dumps(data, indent=1) + "\n")
    plot(data, HERE / "learning_7dof_curves.png")
    return data


if __name__ == "__main__":
    write_curves()
