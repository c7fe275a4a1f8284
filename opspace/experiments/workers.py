"""Training several learners, in worker processes when asked; progress bars on stderr.

What one job trains is the caller's ``train(robot, plan, label, seed, babbling, config,
progress)``, and ``rebuild(plan)`` gives a worker its robot: both module-level functions, so
that they reach a spawned worker by name (this module imports no experiment)."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from learning.persistence import load
from opspace.processes import WorkerPool


def bar(total_s: float, label: str, position: int = 0):
    """A tqdm bar on stderr in simulated seconds, as a :func:`learning.training.train` progress
    callback (``bar.close()`` ends it)."""
    from tqdm import tqdm

    b = tqdm(
        total=round(total_s),
        desc=f"learner {label:7s}",
        file=sys.stderr,
        leave=False,
        position=position,
        bar_format="{l_bar}{bar}| {n:.0f}/{total} sim s [{elapsed}<{remaining}{postfix}]",
    )

    def update(dt, learner, err):
        b.update(min(dt, b.total - b.n))  # sums of 0.1-s steps overshoot the total by rounding
        if b.n % 1 < dt:
            fields, err_mm, tau = learner.fields.n_fields_, f"{err * 1e3:.2f}", f"{learner.tau:.2g}"
            b.set_postfix(fields=fields, err_mm=err_mm, tau=tau, refresh=False)

    update.close = b.close
    return update


def _train(train, robot, plan, job: dict, progress: bool, position: int = 0):
    progress_cb = bar(plan.babble_s + plan.track_s, job["label"], position) if progress else None
    try:
        return train(robot, plan, job["label"], job["seed"], job["babbling"], job["config"], progress_cb)
    finally:
        if progress_cb is not None:
            progress_cb.close()


def _worker(train, rebuild, plan, job: dict, progress: bool, position: int, path: str):
    """Process-pool entry point: rebuild the robot, train, save the learner to ``path`` (the
    learner holds Pinocchio and MuJoCo models, which are rebuilt rather than pickled)."""
    run = _train(train, rebuild(plan), plan, job, progress, position)
    run.learner.save(path)
    run.learner = None
    return run


def train_all(robot, plan, jobs: list[dict], train, rebuild, n_jobs: int = 1, progress: bool = False) -> dict:
    """``{label: Run}`` of every job (``train`` and ``rebuild``: the module docstring), in
    ``n_jobs`` spawned processes when > 1 (the results equal the in-process ones: every learner
    is seeded by its job)."""
    if n_jobs <= 1 or len(jobs) <= 1:
        return {job["label"]: _train(train, robot, plan, job, progress) for job in jobs}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        with WorkerPool(min(n_jobs, len(jobs))) as pool:  # Ctrl-C or an error stops the workers at once
            paths = [str(Path(tmp) / f"learner{i}.npz") for i in range(len(jobs))]
            futures = [
                (job, pool.submit(_worker, train, rebuild, plan, job, progress, i % n_jobs, paths[i]))
                for i, job in enumerate(jobs)
            ]
            for i, (job, fut) in enumerate(futures):
                run = fut.result()
                run.learner = load(paths[i], robot, seed=job["seed"])
                out[job["label"]] = run
    return out
