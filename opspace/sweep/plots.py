"""Plots of a sweep (:mod:`opspace.sweep`): the learning curves of its jobs over seeds."""

from __future__ import annotations

import io
import re
from collections.abc import Iterable

import numpy as np

from robots.files import save_bytes_atomic

from .runners import SweepResult

# -- plotting ------------------------------------------------------------------------------------

X_NAMES = re.compile(r"^(curve_.*|t|t_s|time_s|samples|rollouts|steps|iterations|episodes)$")


def curves(results: Iterable) -> dict:
    """The curves the job results share: ``{path: (x_name, x, [y per job])}``. A curve is a list
    of numbers beside a same-length increasing list that is equal in every job (its x axis; a
    name such as ``curve_*``, ``t_s`` or ``samples`` is preferred)."""
    results = [r for r in results if isinstance(r, dict)]
    out: dict = {}
    if not results:
        return out

    def walk(dicts, prefix):
        first = dicts[0]
        lists = {}
        for k in first:
            if k.startswith("_"):
                continue
            vs = [d.get(k) for d in dicts]
            if all(isinstance(x, dict) for x in vs):
                walk(vs, f"{prefix}{k}.")
            elif all(_numeric_list(x) for x in vs):
                lists[k] = [np.array([np.nan if e is None else e for e in x], dtype=float) for x in vs]
        xs = [
            k
            for k, arrs in lists.items()
            if len(arrs[0]) > 1
            and all(len(a) == len(arrs[0]) and np.array_equal(a, arrs[0]) for a in arrs)
            and np.all(np.diff(arrs[0]) > 0)
        ]
        xs.sort(key=lambda k: (not X_NAMES.match(k), k))
        for k, arrs in lists.items():
            if k in xs[:1] or (X_NAMES.match(k) and k in xs):
                continue
            for xk in xs:
                if xk != k and all(len(a) == len(lists[xk][0]) for a in arrs):
                    out[f"{prefix}{k}"] = (xk, lists[xk][0], arrs)
                    break

    walk(results, "")
    return out


def _numeric_list(x) -> bool:
    return (
        isinstance(x, list)
        and len(x) > 1
        and all(e is None or (isinstance(e, (int, float)) and not isinstance(e, bool)) for e in x)
    )


def plot(agg_result: SweepResult, path) -> list[str]:
    """One panel per curve: per group the mean across seeds, the min-max band and each seed
    thinly. Writes ``path`` (PNG, matplotlib Agg); returns the curve names (empty: no curve,
    nothing written)."""
    by_group: dict[tuple, list] = {}
    for rec, job in zip(agg_result.records, agg_result.grid.jobs(), strict=True):
        if rec["ok"]:
            by_group.setdefault(job.group, []).append(rec["result"])
    per_group = {g: curves(rs) for g, rs in by_group.items()}
    names = sorted({k for c in per_group.values() for k in c})
    if not names:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(names), figsize=(5.5 * len(names), 4.2), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        for i, (group, cs) in enumerate(per_group.items()):
            if name not in cs:
                continue
            xk, x, ys = cs[name]
            y = np.vstack(ys)
            colour = f"C{i % 10}"
            label = ", ".join(f"{k}={v}" for k, v in group) or "mean"
            with np.errstate(all="ignore"):
                ax.plot(x, np.nanmean(y, axis=0), color=colour, lw=1.8, label=f"{label} (n={len(ys)})")
                ax.fill_between(x, np.nanmin(y, axis=0), np.nanmax(y, axis=0), color=colour, alpha=0.2, lw=0)
            for row in y:
                ax.plot(x, row, color=colour, lw=0.4, alpha=0.6)
        ax.set(xlabel=xk, ylabel=name, title=f"{name}: mean, min-max over seeds")
        ax.legend(fontsize=7)
    fig.suptitle(f"opspace sweep {agg_result.grid.command}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    save_bytes_atomic(path, buf.getvalue())
    return names

