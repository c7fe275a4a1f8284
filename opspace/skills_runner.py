"""Motor-skill experiments: tasks on the Panda, rollouts and seeds in worker processes, curves,
plots and videos.

``python -m opspace.skills_runner TASK [--budget N] [--methods M ...] [--seeds A-B]`` runs the
comparison of the benchmark (every method on the evaluation seeds of :data:`COMPARISON`, from
1000 on, disjoint from the tuning seeds 0-9) and writes ``bench/skills_<task>.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from opspace.experiments.video import render_video
from opspace.processes import WorkerPool
from robots.files import save_text_atomic

TASKS = ("ball_in_cup", "tball")
BENCH = Path(__file__).resolve().parents[1] / "bench"
ALL_METHODS = ("power", "erwr", "enac", "fd", "reinforce", "gpomdp", "random")
COMPARISON = {
    "ball_in_cup": {"budget": 200, "seeds": {m: range(1000, 1020 if m == "power" else 1010) for m in ALL_METHODS}},
    "tball": {"budget": 500, "seeds": {m: range(1000, 1010) for m in ALL_METHODS}},
}
"""The benchmark: per task the rollout budget and the evaluation seeds of each method (from 1000
on; every setting was chosen on seeds 0-9)."""


GRADIENT_METHODS = ("fd", "enac", "reinforce", "gpomdp")
"""The methods run on a reduced parameter set (:class:`learning.skills.primitive.Reduced`):
their estimates are regressions or averages over a few tens of rollouts per step."""


def make_task(name: str, robot=None, method: str | None = None):
    """The skill ``name`` (one of :data:`TASKS`) on the Panda (or ``robot``), default settings;
    for a method of :data:`GRADIENT_METHODS` in the task's reduced parameter set (the joints
    that move, bases tied in runs of the task module's ``GRADIENT_GROUP``)."""
    import robots
    from learning.skills import ball_in_cup, make_ball_in_cup, tball
    from learning.skills.primitive import Reduced, subspace
    from learning.skills.tball import make_tball
    from robots.errors import UnknownNameError

    if name not in TASKS:
        raise UnknownNameError("skill task", name, TASKS)
    robot = robots.load("panda") if robot is None else robot
    task = make_ball_in_cup(robot) if name == "ball_in_cup" else make_tball(robot)
    if method in GRADIENT_METHODS:
        group = (ball_in_cup if name == "ball_in_cup" else tball).GRADIENT_GROUP
        task = Reduced(task, *subspace(task, group))
    return task


# -- worker processes ----------------------------------------------------------------------
_WORKER: dict = {}


def _init_worker(task_name: str) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER["task"] = make_task(task_name)
    _WORKER["name"] = task_name


def _rollout(reference):
    return _WORKER["task"].run_reference(reference)


def _learn(job):
    from learning.skills.learn import learn

    method, seed, budget, eval_every = job
    task = make_task(_WORKER["name"], _WORKER["task"].robot, method)
    return learn(task, method, budget, seed=seed, eval_every=eval_every)


class PoolRunner:
    """``task.runner`` executing a batch of references in ``workers`` processes (each builds the
    scene once). Use as a context manager; ``workers <= 1`` runs in this process."""

    def __init__(self, task_name: str, workers: int) -> None:
        pool = workers > 1
        self.pool = WorkerPool(workers, initializer=_init_worker, initargs=(task_name,)) if pool else None

    def __call__(self, references):
        return list(self.pool.map(_rollout, references))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.pool is not None:
            self.pool.__exit__(*exc)  # left by an exception: the workers are stopped, not waited for


def run_comparison(task_name: str, budget: int | None = None, workers: int = 1, methods=None, eval_every=None,
                   on_result=None, seeds=None):  # fmt: skip
    """Every (method, seed) of :data:`COMPARISON` for ``task_name`` (or ``methods`` and
    ``seeds``, a sequence of ints, for all of them), seed-major, in ``workers`` processes.
    ``on_result(curves)`` is called with the curves so far after each job (e.g. to save them).
    Returns ``{method: [Curve per seed]}``."""
    from concurrent.futures import as_completed

    spec = COMPARISON[task_name]
    budget = int(budget or spec["budget"])
    eval_every = int(eval_every or max(budget // 20, 1))
    methods = list(spec["seeds"]) if methods is None else list(methods)
    per = {m: list(spec["seeds"].get(m, range(1000, 1010)) if seeds is None else seeds) for m in methods}
    order = sorted({s for v in per.values() for s in v})
    jobs = [(m, s, budget, eval_every) for s in order for m in methods if s in per[m]]
    out: dict = {}
    with WorkerPool(max(workers, 1), initializer=_init_worker, initargs=(task_name,)) as pool:
        futures = {pool.submit(_learn, job): job for job in jobs}
        for future in as_completed(futures):
            curve = future.result()
            out.setdefault(curve.method, []).append(curve)
            out[curve.method].sort(key=lambda c: c.seed)
            if on_result is not None:
                on_result(out)
    return {m: out[m] for m in methods if m in out}


# -- reports -------------------------------------------------------------------------------
def curve_report(curve) -> dict:
    """The JSON keys of one run."""
    return {
        "task": curve.task,
        "method": curve.method,
        "seed": curve.seed,
        "first_success_rollout": curve.first_success_rollout,
        "success_rate_final": curve.success_rate_final(),
        "initial_return": curve.initial_return,
        "final_return": curve.final_return,
        "rollout_s": curve.rollout_s,
        "wall_s": curve.wall_s,
        "curve_rollouts": curve.rollouts,
        "curve_returns": curve.returns,
        "curve_successes": curve.successes.astype(int),
        "explored_returns": curve.explored_returns,
        "theta": curve.theta,
    }


def first_reliable(curve, level: float = 0.9, window: int = 3) -> int | None:
    """Rollouts until the mean policy succeeded in ``window`` consecutive evaluations (rate >= level)."""
    s = curve.successes.astype(float)
    for k in range(len(s) - window + 1):
        if s[k : k + window].mean() >= level:
            return int(curve.rollouts[k])
    return None


def summary(curves: dict) -> dict:
    """Per method, over seeds: first success (mean, worst, how many seeds), final success rate,
    initial and final return (mean, worst), rollouts to reliable success."""
    out = {}
    for method, runs in curves.items():
        first = [c.first_success_rollout for c in runs]
        got = [f for f in first if f is not None]
        reliable = [first_reliable(c) for c in runs]
        rel = [r for r in reliable if r is not None]
        final = [c.final_return for c in runs]
        at = {}
        for k in (50, 100, 200, 500):  # the mean policy's success at k rollouts (where evaluated)
            hits = [bool(c.successes[np.flatnonzero(c.rollouts == k)[0]]) for c in runs if k in c.rollouts]
            if len(hits) == len(runs):
                at[str(k)] = int(sum(hits))
        out[method] = {
            "seeds": len(runs),
            "seed_list": [c.seed for c in runs],
            "first_success_per_seed": first,
            "first_success_mean": float(np.mean(got)) if got else None,
            "first_success_median": _median_with_misses(first),
            "first_success_worst": None if len(got) < len(runs) or not got else int(max(got)),
            "mean_policy_success_seeds_at": at,
            "seeds_with_success": len(got),
            "seeds_first_success_within_100": sum(f <= 100 for f in got),
            "final_success_seeds": int(sum(bool(c.successes[-1]) for c in runs)),
            "success_rate_final_mean": float(np.mean([c.success_rate_final() for c in runs])),
            "reliable_rollouts_mean": float(np.mean(rel)) if rel else None,
            "reliable_rollouts_worst": int(max(rel)) if rel else None,
            "seeds_reliable": len(rel),
            "initial_return": float(np.mean([c.initial_return for c in runs])),
            "final_return_mean": float(np.mean(final)),
            "final_return_worst": float(np.min(final)),
            "rollout_s": float(np.mean([c.rollout_s for c in runs])),
        }
    return out


def _median_with_misses(first: list) -> float | None:
    """The median first success over seeds, a seed without one counted as beyond every other
    (None if half or more have none)."""
    keys = sorted(np.inf if f is None else f for f in first)
    m = float(np.median(keys)) if keys else np.inf
    return m if np.isfinite(m) else None


def plot_curves(curves: dict, path, title: str = "") -> None:
    """Return and success rate of the mean policy against rollouts: per method the mean over
    seeds with the min-max band (return) and the fraction of seeds succeeding."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(10, 4))
    for method, runs in curves.items():
        x = runs[0].rollouts
        y = np.array([c.returns for c in runs])
        s = np.array([c.successes for c in runs], dtype=float)
        label = f"{method} ({len(runs)} seeds)"
        (line,) = ax_r.plot(x, y.mean(axis=0), label=label)
        ax_r.fill_between(x, y.min(axis=0), y.max(axis=0), color=line.get_color(), alpha=0.15, lw=0)
        ax_s.plot(x, s.mean(axis=0), color=line.get_color(), label=label)
    ax_r.set_xlabel("rollouts")
    ax_r.set_ylabel("return of the mean policy")
    ax_s.set_xlabel("rollouts")
    ax_s.set_ylabel("fraction of seeds whose mean policy succeeds")
    ax_s.set_ylim(-0.05, 1.05)
    for ax in (ax_r, ax_s):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record_video(task, theta, path, fps: int = 30, width: int = 480, height: int = 360):
    """Run the mean policy ``theta`` once and write its video (:func:`opspace.experiments.video.render_video`), the arm
    drawn with its STL meshes; returns the rollout's outcome."""
    from robots.render import with_meshes

    traj = task.integrate(np.asarray(theta, dtype=float)[None])
    rec, outcome = task.run_record(task.references(traj)[0])
    xml = with_meshes(task.robot, task.scene_mjcf(), task.robot.urdf_path)
    render_video(xml, rec.qpos, rec.t, path, fps, width, height)
    return outcome


def filmstrip(task, thetas: dict, path, times, width: int = 320, height: int = 240, camera=None) -> None:
    """One row of frames per labelled parameter vector (``{label: theta}``) at ``times`` [s],
    the Panda with its STL meshes, saved as a PNG (rendered in this process: needs
    ``MUJOCO_GL=egl`` set before ``mujoco`` was imported)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robots.render import frames, model_with_meshes

    model = model_with_meshes(task.robot, task.scene_mjcf(), task.robot.urdf_path)
    fig, axes = plt.subplots(len(thetas), len(times), figsize=(3 * len(times), 2.4 * len(thetas)), squeeze=False)
    for row, (label, theta) in zip(axes, thetas.items(), strict=True):
        rec, _ = task.run_record(task.references(task.integrate(np.asarray(theta, dtype=float)[None]))[0])
        picks = [min(int(np.searchsorted(rec.t, s)), len(rec.t) - 1) for s in times]
        images = frames(model, rec.qpos[picks], None, 30, width, height, camera)
        for ax, image, s in zip(row, images, times, strict=True):
            ax.imshow(image)
            ax.set_title(f"{label}, t = {s:.1f} s", fontsize=8)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("task", choices=TASKS)
    p.add_argument("--budget", type=int)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--methods", nargs="*")
    p.add_argument("--seeds", help="evaluation seeds for every method, e.g. 1000-1009 (default: COMPARISON's)")
    p.add_argument("--out", help="JSON path (default bench/skills_<task>.json; the PNG beside it)")
    args = p.parse_args(argv)
    stem = Path(args.out).with_suffix("") if args.out else BENCH / f"skills_{args.task}"
    seeds = None
    if args.seeds:
        from .sweep import parse_seeds

        seeds = parse_seeds(args.seeds)
    from .cli import _to_builtin

    def save(curves) -> dict:
        report = {"summary": summary(curves), "runs": {m: [curve_report(c) for c in cs] for m, cs in curves.items()}}
        text = json.dumps(report, indent=1, sort_keys=True, default=_to_builtin)
        save_text_atomic(stem.with_suffix(".json"), text + "\n")
        plot_curves(curves, stem.with_suffix(".png"), title=f"{args.task} on the Panda")
        return report

    report = save(run_comparison(args.task, args.budget, args.workers, args.methods, on_result=save, seeds=seeds))
    print(json.dumps(report["summary"], indent=1, default=_to_builtin))
    return 0


if __name__ == "__main__":
    sys.exit(main())
