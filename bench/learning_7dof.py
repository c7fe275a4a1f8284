"""Learning curves at 7 DoF (``python -m bench.learning_7dof``; about 30 minutes of wall time, so
not part of ``opspace bench``; the per-step costs and loop speeds of every learner are in
:mod:`bench.learning`).

:func:`curves` runs the one learning experiment (:func:`opspace.experiments.learning.run`) for
the panda's resolved-velocity learner (5 min), its Khatib and resolved-acceleration learners
(10 min each) and a planar3 Khatib learner (6 min), and keeps each learner A's curve (the
median relative error on fixed test states after each probe chunk) with its report;
:func:`write_curves` writes ``bench/learning_7dof_curves.json`` and the plot
``bench/learning_7dof_curves.png``. One seed each: the spread over seeds comes from
``opspace sweep learn --seeds 0-4 ...``.
"""

from __future__ import annotations

import io
import json
import pathlib

import numpy as np

import robots
from opspace.experiments.learning import Spec
from opspace.experiments.learning import run as run_experiment
from osc.metrics import get_metric
from robots.files import save_bytes_atomic

HERE = pathlib.Path(__file__).parent

EXPERIMENTS = {
    # name: (robot, kind, metric, minutes, target, what the curve measures)
    "panda_resolved_velocity": ("panda", "resolved_velocity", None, 5.0, 0.10, "median rel. velocity err"),
    "panda_khatib": ("panda", "osc", "khatib", 10.0, 0.02, "median rel. torque err against ||u* - h||"),
    "panda_resolved_acceleration": (
        "panda",
        "osc",
        "resolved_acceleration",
        10.0,
        0.02,
        "median rel. torque err against ||u* - h||",
    ),
    "planar3_khatib": ("planar3", "osc", "khatib", 6.0, 0.02, "median rel. torque err"),
}


def curves(seed: int = 0) -> dict:
    """The curves of :data:`EXPERIMENTS` (long: ~30 min wall)."""
    out = {}
    for name, (robot_name, kind, metric, minutes, target, what) in EXPERIMENTS.items():
        spec = Spec(
            kind=kind,
            metric=None if metric is None else get_metric(metric),
            minutes=minutes,
            seed=seed,
            second=False,
            ablation=False,
        )
        r = run_experiment(robots.load(robot_name), spec).report
        out[name] = {"curve": r["curve"], "target": target, "metric": what, "report": _public(r)}
    return out


def _public(report: dict) -> dict:
    return {k: v for k, v in report.items() if k != "curve"}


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
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    save_bytes_atomic(path, buf.getvalue())


def write_curves() -> dict:
    """Run :func:`curves`; write ``bench/learning_7dof_curves.json`` and ``.png`` (atomically)."""
    from opspace.cli import _to_builtin
    from robots.files import save_text_atomic

    data = curves()
    save_text_atomic(HERE / "learning_7dof_curves.json", json.dumps(data, indent=1, default=_to_builtin) + "\n")
    plot(data, HERE / "learning_7dof_curves.png")
    return data


if __name__ == "__main__":
    write_curves()
