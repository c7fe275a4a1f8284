"""Policy-search benchmarks: the unified family on the same tasks, seeds and budgets.

(a) ``dmp1d``, the 1-D primitive of the PoWER sample code (Kober & Peters 2009; targets:
PoWER >= 0.90 within 1000 rollouts, eNAC >= 0.90 within 5000, averaged over 5 seeds);
(b) ``viapoint``, a 2-D primitive imitating a straight reach that must pass a via-point;
(c) ``lqr``, where each method's final gain is compared with the exact optimum.

Returns are those of the mean policy without exploration, recorded after every update. Plots
(return versus rollouts, log x, mean over seeds with the min-max band) are written next to this
file: ``policy_search_<task>.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learning.policy_search import METHODS, make_task
from learning.policy_search import run as run_search
from opspace.plots import plot_return_curves

HERE = Path(__file__).parent
SEEDS = (0, 1, 2, 3, 4)
BUDGETS = {"dmp1d": 5000, "viapoint": 2000, "lqr": 2000}
CHECKPOINTS = (100, 1000, 2000, 5000)


def return_at(rollouts: np.ndarray, returns: np.ndarray, n: int) -> float:
    """The curve's value after at most ``n`` rollouts (the last update within the budget)."""
    return float(returns[np.searchsorted(rollouts, n, side="right") - 1])


def learning_curves(task_name: str, budget: int, seeds=SEEDS, methods=METHODS) -> dict:
    """``{method: {"rollouts": (K,), "returns": (S, K), "wall_s": float}}`` over ``seeds``."""
    task = make_task(task_name)
    out = {}
    for method in methods:
        runs = [run_search(task, method, budget, seed=seed) for seed in seeds]
        out[method] = {
            "rollouts": runs[0].rollouts,
            "returns": np.array([r.returns for r in runs]),
            "theta": np.array([r.policy.theta for r in runs]),
            "wall_s": float(sum(r.wall_s for r in runs)),
        }
    return out


def summarise(task_name: str, curves: dict, budget: int) -> dict:
    """Mean (over seeds) return at each checkpoint within the budget, and the ranking at the budget."""
    out = {}
    for method, c in curves.items():
        at = {n: [return_at(c["rollouts"], r, n) for r in c["returns"]] for n in CHECKPOINTS if n <= budget}
        out[method] = {f"return_at_{n}": float(np.mean(v)) for n, v in at.items()}
        out[method]["final_per_seed"] = [float(r[-1]) for r in c["returns"]]
        out[method]["wall_s"] = c["wall_s"]
    out["ranking_at_budget"] = sorted(curves, key=lambda m: -out[m][f"return_at_{budget}"])
    return out


def run(quick: bool = False) -> dict:
    seeds = SEEDS[:2] if quick else SEEDS
    result = {"seeds": list(seeds)}
    for task_name, budget in BUDGETS.items():
        budget = min(budget, 1000) if quick else budget
        curves = learning_curves(task_name, budget, seeds)
        summary = summarise(task_name, curves, budget)
        reference = None
        if task_name == "lqr":
            theta_opt, reference = make_task("lqr").optimum()
            summary["optimal_return"] = reference
            summary["optimal_theta"] = theta_opt.tolist()
            for method, c in curves.items():
                summary[method]["return_gap"] = reference - float(np.mean(c["returns"][:, -1]))
                summary[method]["theta_error"] = float(np.mean(np.linalg.norm(c["theta"] - theta_opt, axis=1)))
        if task_name == "dmp1d":
            summary["power_at_1000_ge_0.90"] = summary["power"]["return_at_1000"] >= 0.90
            if budget >= 5000:
                summary["enac_at_5000_ge_0.90"] = summary["enac"]["return_at_5000"] >= 0.90
        summary["budget"] = budget
        result[task_name] = summary
        if not quick:
            plot = {m: ([c["rollouts"]] * len(c["returns"]), list(c["returns"])) for m, c in curves.items()}
            title = f"{task_name}: mean of {len(seeds)} seeds (band: min-max)"
            plot_return_curves(plot, HERE / f"policy_search_{task_name}.png", title, reference)
    return {"policy_search": result}


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2, default=float))
