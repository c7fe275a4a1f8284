"""T-ball with a lateral scale that makes the target zone the optimum of the published objective.

With the default ``sigma_e = 0.1 m`` the distance objective ``s / sigma_s - (e / sigma_e)^2``
pays 10 cm more distance with a 10 cm lateral miss (random search sends the ball 0.92 m, 10-12 cm
off the line, out of the 5-cm zone). At ``sigma_e = 0.03 m`` a miss at the zone's edge (5 cm)
costs 2.8 units, as much as 28 cm of distance: this runs the episodic methods on that task and
counts their evaluations in the zone.

``python -m bench.skills_tball_zone [--sigma-e 0.03] [--methods random power] [--seeds 1000-1004]
[--episodes 500] --out F.json`` (one process; a 1.3-s T-ball episode takes 0.2-0.6 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from learning.skills.learn import learn
from opspace.cli import _to_builtin
from opspace.skills_runner import curve_report, make_task
from robots.files import save_text_atomic


def run(method: str, seed: int, episodes: int, sigma_e: float) -> dict:
    """One method on one seed with the lateral scale ``sigma_e`` [m]: ``opspace skill``'s report
    plus ``sigma_e``, the evaluations in the zone and the first one."""
    task = make_task("tball", method=method)
    inner = getattr(task, "task", task)  # a gradient method's reduced set wraps the task
    inner.target = dataclasses.replace(inner.target, sigma_e=sigma_e)
    curve = learn(task, method, episodes, seed=seed, eval_every=25)
    report = curve_report(curve)
    s = np.asarray(report["curve_successes"], dtype=bool)
    report.update(sigma_e=sigma_e, evaluations_in_zone=int(s.sum()), evaluations=len(s),
                  first_zone_evaluation=next((int(x) for x, ok in zip(report["curve_rollouts"], s, strict=True) if ok), None))  # fmt: skip
    return report


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m bench.skills_tball_zone", description=__doc__.split("\n\n")[0])
    p.add_argument("--sigma-e", type=float, default=0.03)
    p.add_argument("--methods", nargs="+", default=["random", "power"])
    p.add_argument("--seeds", default="1000-1004")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    lo, _, hi = a.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    runs = []
    for method in a.methods:
        for seed in seeds:
            r = run(method, seed, a.episodes, a.sigma_e)
            runs.append(r)
            keys = ("method", "seed", "final_return", "evaluations_in_zone", "evaluations", "first_zone_evaluation")
            print(json.dumps({k: r[k] for k in keys}), file=sys.stderr)
            save_text_atomic(a.out, json.dumps({"sigma_e": a.sigma_e, "runs": runs}, indent=1, default=_to_builtin) + "\n")


if __name__ == "__main__":
    main()
