"""The learn-and-compare experiment behind ``opspace learn`` (and notebook 04), in one object.

:class:`Experiment` trains learner A (babbling, then online tracking), evaluates it against
the analytic law with exploration off, trains learner B from another seed and another babbling
distribution for the two-learner disagreement, and runs the no-reward ablation (two plain
regression learners). Every figure comes from :mod:`learning.consistency`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import robots
from osc.references import default_reference

from . import consistency as cc
from .learner import Babbling, LearnedOSC, LearnerConfig, train

BABBLING_B = Babbling(amplitude=0.2, f_min=0.1, f_max=0.5, n_sines=4)
"""Learner B's babbling distribution: larger and faster excursions than the default."""


@dataclasses.dataclass
class Run:
    """One trained learner with its learning curve and final state."""

    learner: LearnedOSC
    history: object
    q: np.ndarray
    v: np.ndarray
    wall_s: float


class Experiment:
    """Learn on ``robot_name`` with ``metric`` and compare with the analytic law.

    Args:
        robot_name: a name of :func:`robots.available`.
        metric: ``"khatib"``, ``"resolved_acceleration"`` or ``"min_torque"``.
        experience_s: simulated experience per learner [s] (babbling included), rounded to
            whole reference periods so that evaluation starts at reference time 0.
        babble_s: babbling at the start [s].
        seed: learner A's seed (exploration and babbling); B uses ``seed + 1``.
        cycles: evaluation length in reference periods; the first is excluded from the RMS.
        overrides: :class:`~learning.learner.LearnerConfig` fields for every learner.
        hold_periods: reference periods (20 s on planar3) of on-policy holding at ``x_d(0)``
            after babbling, before the figure-eight (see :func:`~learning.learner.train`); part
            of ``experience_s``. Without it, resolved acceleration with seed 1 diverged 8 s
            after hand-over (slowly growing self-motion); with it the null space settles first.
    """

    def __init__(
        self,
        robot_name="planar3",
        metric="khatib",
        experience_s=360.0,
        babble_s=60.0,
        seed=0,
        cycles=5,
        overrides=None,
        hold_periods=5,
    ):
        self.robot = robots.load(robot_name)
        self.reference = default_reference(self.robot)
        period = self.reference.period
        self.babble_s = period * max(1, round(babble_s / period))
        self.track_s = period * max(1, round((experience_s - self.babble_s) / period))
        self.metric, self.seed, self.cycles = metric, int(seed), cycles
        self.warmup = 1 if cycles > 1 else 0
        # on-policy hold at the start point before the figure-eight, inside the budget
        self.hold_s = min(hold_periods * period, max(0.0, self.track_s - period))
        self.config = dataclasses.replace(LearnerConfig(metric=metric), **(overrides or {}))
        self.runs: dict[str, Run] = {}
        self.report: dict = {}

    @property
    def learner(self) -> LearnedOSC:
        """Learner A (after :meth:`run`)."""
        return self.runs["A"].learner

    def _job(self, label, seed, babbling=None, **overrides) -> dict:
        return {
            "label": label,
            "robot_name": self.robot.name,
            "config": dataclasses.replace(self.config, **overrides),
            "seed": seed,
            "babbling": babbling,
            "babble_s": self.babble_s,
            "track_s": self.track_s,
            "ramp_s": 2 * self.reference.period,
            "hold_s": self.hold_s,
        }

    def train_one(self, label, seed, babbling=None, progress=False, **overrides) -> Run:
        """Train one learner for the experiment's schedule; stored under ``self.runs[label]``."""
        run = _train(self._job(label, seed, babbling, **overrides), progress, robot=self.robot)
        self.runs[label] = run
        return run

    def train_all(self, jobs: list[dict], n_jobs: int = 1, progress=False) -> None:
        """Train several learners, in ``n_jobs`` processes when > 1 (each learner is saved to a
        temporary file by its worker and loaded here, so results equal the in-process ones)."""
        if n_jobs <= 1 or len(jobs) <= 1:
            for job in jobs:
                self.runs[job["label"]] = _train(job, progress, robot=self.robot)
            return
        import multiprocessing
        import tempfile
        from concurrent.futures import ProcessPoolExecutor
        from pathlib import Path

        with tempfile.TemporaryDirectory() as tmp:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(min(n_jobs, len(jobs)), mp_context=ctx) as pool:
                futures = []
                for i, job in enumerate(jobs):
                    job = dict(job, path=str(Path(tmp) / f"learner{i}.npz"))
                    futures.append(pool.submit(_train_worker, job, progress, i % n_jobs))
                for fut in futures:
                    label, path, hist, q, v, wall = fut.result()
                    learner = LearnedOSC.load(path, self.robot, reference=self.reference)
                    self.runs[label] = Run(learner, hist, q, v, wall)

    def run(self, second=True, ablation=True, progress=False, n_jobs=1) -> dict:
        """Train and evaluate everything; returns the JSON-ready report (keys of ``opspace learn``).
        ``n_jobs`` > 1 trains the learners in that many processes."""
        jobs = [self._job("A", self.seed)]
        if second:
            jobs.append(self._job("B", self.seed + 1, BABBLING_B))
        if ablation:
            jobs.append(self._job("plain A", self.seed, reward=False))
            if second:
                jobs.append(self._job("plain B", self.seed + 1, BABBLING_B, reward=False))
        self.train_all(jobs, n_jobs, progress)
        a = self.runs["A"]
        if a.history.diverged_at is not None:  # its final state is meaningless: start at rest at home
            a.q, a.v = self.robot.q_home.copy(), np.zeros(self.robot.nv)
        ev = cc.evaluate(a.learner, self.reference, a.q, a.v, self.cycles, self.warmup)
        r = {
            "robot": self.robot.name,
            "metric": self.metric,
            "sim_s": self.babble_s + self.track_s,
            "babble_s": self.babble_s,
            "hold_s": self.hold_s,
            "eval_cycles": self.cycles,
            "n_receptive_fields": a.learner.fields.n_fields_,
            "tau": a.learner.tau,
            "ess_fraction": a.learner.ess_fraction,
            "diverged_during_training_s": a.history.diverged_at,
            **{k: v for k, v in ev.items() if not k.startswith("_")},
        }
        self.eval_a = ev
        analytic_log = ev["_loops"].analytic.log
        shared = cc.states_of(analytic_log, self.robot, self.reference, a.learner.gains, stride=10)
        self.shared = shared
        if second:
            b = self.runs["B"]
            d = cc.stats(cc.disagreement(a.learner, b.learner, shared))
            r.update(
                two_learner_disagreement=d["p95"],
                two_learner_disagreement_median=d["median"],
                two_learner_disagreement_max=d["max"],
                learner_b_median_rel_torque_err=cc.stats(cc.torque_errors(b.learner, shared))["median"],
                learner_b_diverged_during_training_s=b.history.diverged_at,
            )
            r["learner_a_median_rel_torque_err_shared"] = cc.stats(cc.torque_errors(a.learner, shared))["median"]
            if _absent(r["learner_a_median_rel_torque_err_shared"], r["learner_b_median_rel_torque_err"]):
                r["two_learner_disagreement_note"] = NOT_MEANINGFUL
        if ablation:
            r["ablation_no_reward"] = self._ablation(a, second)
        self.report = r
        return r

    def _ablation(self, a: Run, second: bool) -> dict:
        pa = self.runs["plain A"]
        ev = cc.evaluate(pa.learner, self.reference, a.q, a.v, self.cycles, self.warmup)
        out = {k: v for k, v in ev.items() if not k.startswith("_")}
        self.eval_plain = ev
        out["torque_err_on_shared_states_median"] = cc.stats(cc.torque_errors(pa.learner, self.shared))["median"]
        out["diverged_during_training_s"] = pa.history.diverged_at
        out["n_receptive_fields"] = pa.learner.fields.n_fields_
        if second:
            pb = self.runs["plain B"]
            d = cc.stats(cc.disagreement(pa.learner, pb.learner, self.shared))
            out.update(two_learner_disagreement=d["p95"], two_learner_disagreement_median=d["median"])
            out["two_learner_disagreement_max"] = d["max"]
            out["diverged_during_training_s_b"] = pb.history.diverged_at
            eb = cc.stats(cc.torque_errors(pb.learner, self.shared))["median"]
            if _absent(out["torque_err_on_shared_states_median"], eb):
                out["two_learner_disagreement_note"] = NOT_MEANINGFUL
        return out

    def plot(self, path) -> None:
        """Learning curves, task paths and joint paths of the closed loops, and torques, to a PNG."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(2, 2, figsize=(11, 8))
        for label, run in self.runs.items():
            h = run.history.arrays()
            on = h["phase"] == 1 if len(h["t"]) else []
            if np.any(on):
                ax[0, 0].semilogy(h["t"][on], np.maximum(h["err"][on], 1e-6) * 1e3, lw=0.7, label=label)
        ax[0, 0].axvline(self.babble_s, color="k", ls=":", lw=0.8)
        ax[0, 0].set(xlabel="simulated time [s]", ylabel="task error [mm]", title="learning curves (tracking phase)")
        ax[0, 0].legend(fontsize=8)
        loops = self.eval_a["_loops"]
        xd = loops.analytic.x_desired
        ax[0, 1].plot(xd[:, 0], xd[:, 1], "g:", lw=2, label="desired")
        ax[0, 1].plot(loops.analytic.log.x[:, 0], loops.analytic.log.x[:, 1], "b-", lw=0.8, label="analytic")
        if loops.learned is not None:
            ax[0, 1].plot(loops.learned.log.x[:, 0], loops.learned.log.x[:, 1], "r--", lw=0.8, label="learned")
        ax[0, 1].set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="task paths (exploration off)")
        ax[0, 1].legend(fontsize=8)
        t = loops.analytic.log.t
        for j in range(self.robot.nv):
            ax[1, 0].plot(t, loops.analytic.log.q[:, j], "b-", lw=0.8)
            if loops.learned is not None:
                ax[1, 0].plot(loops.learned.log.t, loops.learned.log.q[:, j], "r--", lw=0.8)
        ax[1, 0].set(xlabel="t [s]", ylabel="q [rad]", title="joint paths: analytic (blue), learned (red)")
        err = self.eval_a["_torque_err"]
        ax[1, 1].semilogy(np.linspace(0, t[-1], len(err)), np.maximum(err, 1e-6) * 100, "r-", lw=0.7, label="RWR")
        if hasattr(self, "eval_plain") and len(self.eval_plain["_torque_err"]):
            e2 = self.eval_plain["_torque_err"]
            ax[1, 1].semilogy(
                np.linspace(0, t[-1], len(e2)), np.maximum(e2, 1e-6) * 100, "k-", lw=0.7, label="no reward"
            )
        ax[1, 1].set(xlabel="t [s]", ylabel="||u - u*|| / ||u*|| [%]", title="torque error along the learned loop")
        ax[1, 1].legend(fontsize=8)
        fig.suptitle(f"{self.robot.name} {self.metric}")
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)


NOT_MEANINGFUL = "a learner has no model on the shared states (torque error ~100 %): not meaningful"


def _absent(*median_errors) -> bool:
    """True when some learner predicts ~0 on the shared states (no field there, typically after
    it diverged into other states): two such laws "agree" trivially."""
    return any(e is None or e > 0.9 for e in median_errors)


def _train(job: dict, progress=False, position: int = 0, robot=None) -> Run:
    robot = robots.load(job["robot_name"]) if robot is None else robot
    reference = default_reference(robot)
    learner = LearnedOSC(robot, job["config"], seed=job["seed"], reference=reference)
    sim = robots.Simulation(robot)
    bar = _bar(job["babble_s"] + job["track_s"], job["label"], position) if progress else None
    t0 = time.perf_counter()
    hist = train(
        learner,
        sim,
        reference,
        job["babble_s"],
        job["track_s"],
        job["babbling"],
        seed=job["seed"] + 1000,
        progress=bar,
        ramp_s=job["ramp_s"],
        hold_s=job["hold_s"],
    )
    if bar is not None:
        bar.close()
    return Run(learner, hist, sim.q, sim.v, time.perf_counter() - t0)


def _train_worker(job: dict, progress: bool, position: int):
    """Process-pool entry point: train, save the learner to ``job["path"]``, return the rest."""
    run = _train(job, progress, position)
    run.learner.save(job["path"])
    return job["label"], job["path"], run.history, run.q, run.v, run.wall_s


def _bar(total_s, label, position=0):
    """A tqdm bar on stderr in simulated seconds; as a ``train`` progress callback."""
    import sys

    from tqdm import tqdm

    bar = tqdm(
        total=round(total_s),
        desc=f"learner {label:7s}",
        file=sys.stderr,
        leave=False,
        position=position,
        bar_format="{l_bar}{bar}| {n:.0f}/{total} sim s [{elapsed}<{remaining}{postfix}]",
    )

    def update(dt, learner, err):
        bar.update(dt)
        if bar.n % 1 < dt:
            bar.set_postfix(
                fields=learner.fields.n_fields_, err_mm=f"{err * 1e3:.2f}", tau=f"{learner.tau:.2g}", refresh=False
            )

    update.close = bar.close
    return update
