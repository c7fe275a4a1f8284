"""A sweep's figures over seeds (:mod:`opspace.sweep`): per group of jobs the mean, the spread, the
Student-t interval and the worst of every numeric figure, and their table."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from .runners import SweepResult

# a figure whose name matches is better when higher (returns, speeds, times until divergence);
# every other figure (errors, costs, counts of failures) is better when lower
HIGHER_IS_BETTER = re.compile(
    r"return|reward|realtime|success|min_sigma|time_to_divergence|diverged_(during|at)|(?<!un)supported|ess_fraction"
)


# -- aggregation ---------------------------------------------------------------------------------


def figures(result, prefix: str = "") -> dict:
    """The numeric figures of a job's JSON, flattened: ``{"ablation_no_reward.rmse_learned_m": 0.003}``.
    Keys starting with ``_``, booleans, strings, lists and the seed itself are not figures;
    ``None`` (e.g. "never diverged") is kept as a missing value."""
    out: dict = {}
    if not isinstance(result, dict):
        return out
    for k, v in result.items():
        name = f"{prefix}{k}"
        if k.startswith("_") or (not prefix and k == "seed"):
            continue
        if isinstance(v, dict):
            out.update(figures(v, name + "."))
        elif v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
            out[name] = v
    return out


def higher_is_better(name: str) -> bool:
    """Whether a larger value of figure ``name`` is better (:data:`HIGHER_IS_BETTER`); decides ``worst``."""
    return bool(HIGHER_IS_BETTER.search(name.rsplit(".", 1)[-1]))


def summarise(values: Sequence, name: str = "") -> dict:
    """Mean, sample std (ddof 1), Student-t 95 % interval of the mean, worst, min, max over the
    finite values of ``values``; ``values`` itself (None for a missing one); ``n`` the finite count."""
    from scipy import stats

    vals = [None if v is None else float(v) for v in values]
    x = np.array([v for v in vals if v is not None and math.isfinite(v)], dtype=float)
    n = len(x)
    out = {"n": n, "values": vals, "mean": None, "std": None, "ci95": None, "worst": None, "min": None, "max": None}
    if n == 0:
        return out
    mean = float(x.mean())
    out.update(mean=mean, min=float(x.min()), max=float(x.max()))
    out["worst"] = out["min"] if higher_is_better(name) else out["max"]
    if n >= 2:
        std = 0.0 if x.min() == x.max() else float(x.std(ddof=1))  # no rounding noise for equal values
        out["std"] = std
        if std > 0:
            lo, hi = stats.t.interval(0.95, n - 1, loc=mean, scale=std / math.sqrt(n))
            out["ci95"] = [float(lo), float(hi)]
        else:
            out["ci95"] = [mean, mean]
    return out


def aggregate(result: SweepResult) -> dict:
    """The aggregate table: per group of jobs (all parameters but the seed), each figure's
    :func:`summarise` over the group's successful jobs, in seed order."""
    groups: dict[tuple, list] = {}
    for rec, job in zip(result.records, result.grid.jobs(), strict=True):
        groups.setdefault(job.group, []).append((job, rec))
    table = []
    for group, members in groups.items():
        ok = [(j, r) for j, r in members if r["ok"]]
        figs = [figures(r["result"]) for _, r in ok]
        names = sorted({k for f in figs for k in f})
        table.append(
            {
                "params": dict(group),
                "seeds": [j.params.get("seed") for j, _ in ok],
                "job_seeds": [j.seed for j, _ in ok],
                "n_ok": len(ok),
                "failed": [
                    {"seed": j.params.get("seed"), "error": r["error"], "argv": r["argv"]}
                    for j, r in members
                    if not r["ok"]
                ],
                "figures": {k: summarise([f.get(k) for f in figs], k) for k in names},
            }
        )
    return {
        "sweep": result.grid.spec(),
        "out": str(result.out),
        "backend": result.backend,
        "n_jobs": len(result.records),
        "n_run": result.n_run,
        "n_reused": result.n_reused,
        "n_failed": result.n_failed,
        "groups": table,
    }


def table_text(agg: dict) -> str:
    """The aggregate as text: one block per group, one row per figure."""
    g = agg["sweep"]
    lines = [
        f"sweep {g['command']}: {agg['n_jobs']} jobs ({agg['n_run']} run, {agg['n_reused']} reused, "
        f"{agg['n_failed']} failed; backend {agg['backend']}) in {agg['out']}"
    ]
    for grp in agg["groups"]:
        params = ", ".join(f"{k}={v}" for k, v in grp["params"].items()) or "(no varied option)"
        lines.append("")
        seeds = "no seed axis" if all(x is None for x in grp["seeds"]) else f"seeds {grp['seeds']}"
        lines.append(f"{params}: {grp['n_ok']} ok, {seeds}")
        for f in grp["failed"]:
            lines.append(f"  FAILED seed {f['seed']}: {f['error']}")
        if not grp["figures"]:
            continue
        w = max(len(k) for k in grp["figures"])
        lines.append(f"  {'figure':{w}s} {'mean':>11s} {'std':>10s} {'95 % interval':>23s} {'worst':>11s}  per seed")
        for k, s in grp["figures"].items():
            ci = "-" if s["ci95"] is None else f"[{_g(s['ci95'][0])}, {_g(s['ci95'][1])}]"
            per = " ".join(_g(v) for v in s["values"])
            lines.append(f"  {k:{w}s} {_g(s['mean']):>11s} {_g(s['std']):>10s} {ci:>23s} {_g(s['worst']):>11s}  {per}")
    return "\n".join(lines)


def _g(v) -> str:
    return "-" if v is None else f"{v:.4g}"
