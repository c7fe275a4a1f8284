"""Figures of the experiments, written to files (matplotlib Figure objects without pyplot: no
backend is switched, so inline plots in a notebook keep working)."""

from __future__ import annotations

import numpy as np

from opspace.plots import save_figure


def _figure(**kwargs):
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def plane_axes(x_desired: np.ndarray) -> tuple[int, int]:
    """The two task coordinates the desired path moves most in (sorted)."""
    if x_desired.shape[1] <= 2:
        return 0, 1
    i, j = np.sort(np.argsort(np.ptp(x_desired, axis=0))[-2:])
    return int(i), int(j)


def plot_learning(result, path) -> None:
    """Learning curve, task paths (desired, analytic, learned; Fig. 1b of Peters, Kober & Nguyen-Tuong 2008), joint
    paths and the error along the learned loop of an ``opspace learn`` run
    (:class:`opspace.experiments.learning.Result`), to ``path``; its region map beside it."""
    report, ev = result.report, result.evaluation
    loops = ev["_loops"]
    curve = report["curve"]
    key = "median_rel_velocity_err" if report["law"] == "resolved_velocity" else "median_rel_torque_err"
    fig = _figure(figsize=(11, 8))
    ax = fig.subplots(2, 2)
    y = np.array([np.nan if v is None else v for v in curve[key]], dtype=float)
    ax[0, 0].semilogy(np.asarray(curve["t_s"]), np.maximum(y, 1e-6) * 100, "o-", label=key)
    if key == "median_rel_torque_err":
        yd = np.array([np.nan if v is None else v for v in curve["median_rel_torque_err_dynamic"]], dtype=float)
        ax[0, 0].semilogy(np.asarray(curve["t_s"]), np.maximum(yd, 1e-6) * 100, "s--", label="against ||u* - h||")
    ax[0, 0].axvline(report["babble_s"], color="k", ls=":", lw=0.8)
    ax[0, 0].set(xlabel="simulated time [s]", ylabel="median error on test states [%]", title="learning curve")
    ax[0, 0].legend(fontsize=8)
    ana, lrn = loops.analytic, loops.learned
    xd = ana.x_desired
    i, j = plane_axes(xd)
    names = "xyz"
    ax[0, 1].plot(xd[:, i], xd[:, j], "g:", lw=3, label="desired")
    ax[0, 1].plot(ana.log.x[:, i], ana.log.x[:, j], "b-", lw=0.8, label="analytic")
    if lrn is not None:
        ax[0, 1].plot(lrn.log.x[:, i], lrn.log.x[:, j], "r--", lw=0.8, label="learned")
    ax[0, 1].set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", aspect="equal", title="task paths, exploration off")
    ax[0, 1].legend(fontsize=8)
    for k in range(ana.log.q.shape[1]):
        ax[1, 0].plot(ana.log.t, ana.log.q[:, k], "b-", lw=0.8)
        if lrn is not None:
            ax[1, 0].plot(lrn.log.t, lrn.log.q[:, k], "r--", lw=0.8)
    ax[1, 0].set(xlabel="t [s]", ylabel="q [rad]", title="joint paths: analytic (blue), learned (red)")
    err = ev["_err"]
    if len(err):
        ax[1, 1].semilogy(np.maximum(err, 1e-6) * 100, "r-", lw=0.7)
    ax[1, 1].set(xlabel="sample along the learned loop", ylabel="relative error [%]", title="learned vs analytic law")
    law = report["metric"] if report["law"] == "osc" else report["law"]
    fig.suptitle(f"{report['robot']} {law}")
    fig.tight_layout()
    save_figure(fig, path)
    if result.region_map is not None:
        plot_region_map(result, _sibling(path, "_region"))


def _sibling(path, suffix: str):
    from pathlib import Path

    p = Path(path)
    return p.with_name(p.stem + suffix + p.suffix)


def plot_region_map(result, path=None):
    """The learned-vs-analytic error over the training region (task position, colour = relative
    error, crosses: unsupported states) and the held-out trajectories' median errors of an
    ``opspace learn`` run (:class:`opspace.experiments.learning.Result`): the Figure, also
    written to ``path`` when given."""
    from matplotlib.patches import Rectangle

    report, rmap = result.report, result.region_map
    region = report["region"]
    x, err, sup = rmap["_x"], rmap["_err"], rmap["_supported"]
    i, j = plane_axes(x)
    names = "xyz"
    fig = _figure(figsize=(12, 4.8))
    ax = fig.subplots(1, 2)
    sc = ax[0].scatter(x[sup, i], x[sup, j], c=np.log10(np.maximum(err[sup], 1e-4)), s=8, cmap="viridis", vmin=-3, vmax=0)
    ax[0].scatter(x[~sup, i], x[~sup, j], c="r", marker="x", s=10, label="unsupported")
    c, h = np.asarray(region["center_m"]), np.asarray(region["size_m"]) / 2
    ax[0].add_patch(Rectangle((c[i] - h[i], c[j] - h[j]), 2 * h[i], 2 * h[j], fill=False, ls="--", color="k"))
    fig.colorbar(sc, ax=ax[0], label="log10 relative error of the learned command")
    ax[0].set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", aspect="equal",
              title=f"region map: median {100 * rmap['median']:.1f} %, supported {100 * rmap['supported_fraction']:.0f} %")  # fmt: skip
    ax[0].legend(fontsize=8)
    rows = report["heldout"]["trajectories"]
    key = "median_rel_velocity_err" if report["law"] == "resolved_velocity" else "median_rel_torque_err"
    names_t = list(rows)
    ax[1].bar(range(len(rows)), [100 * (rows[k].get(key) or np.nan) for k in names_t])
    ax[1].set_xticks(range(len(rows)), names_t, rotation=60, fontsize=7)
    ax[1].set(ylabel=f"{key} [%]", title="held-out trajectories")
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_tracking(result, path, title: str = "") -> None:
    """Desired vs actual task path and the error norm over time [mm] of a
    :class:`osc.evaluation.TrackResult`, to ``path``."""
    x_d, x, t = result.x_desired, result.log.x, result.log.t
    i, j = plane_axes(x_d)
    names = "xyz"
    fig = _figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(x_d[:, i], x_d[:, j], "g:", lw=2, label="desired")
    ax1.plot(x[:, i], x[:, j], "b-", lw=0.8, label="actual")
    ax1.set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", aspect="equal", title=title)
    ax1.legend()
    ax2.semilogy(t, np.maximum(np.linalg.norm(result.error, axis=1), 1e-12) * 1e3)
    ax2.set(xlabel="t [s]", ylabel="|x_d - x| [mm]", title="tracking error")
    fig.tight_layout()
    save_figure(fig, path)
