"""Figures of the commands (matplotlib Figure objects, no pyplot; files written atomically).

:func:`plot_region` draws the region's box, the task paths of a set of references in it and,
optionally, the task points and joint states a run visited; :func:`plot_return_curves` the
learning curves of episodic policy search.
"""

from __future__ import annotations

import io
import itertools

import numpy as np

from osc.paths import horizon, sample
from robots.errors import ShapeError
from robots.files import save_bytes_atomic


def plot_region(
    region,
    references=(),
    path=None,
    visited_x=None,
    visited_q=None,
    q_limits=None,
    joint_names=None,
    labels=None,
    title: str | None = None,
    n_samples: int = 400,
):
    """Draw ``region`` with the task paths of ``references`` and what a run visited; write a PNG.

    Args:
        region: an :class:`osc.region.Region` (dimension m = 2 drawn in the plane, m = 3 in 3-D).
        references: references of dimension m, each drawn over one period or its duration.
        path: the PNG file to write (atomically), or None to only return the figure.
        visited_x: task points visited [m], shape (N, m), drawn as dots, or None.
        visited_q: joint states visited [rad], shape (N, n), drawn per joint in a second panel, or None.
        q_limits: ``(q_min, q_max)`` [rad], each shape (n,), marked in the joint panel, or None.
        joint_names: n names for the joint panel, or None.
        labels: one legend label per reference, or None (the class names).
        title: the figure title, or None.
        n_samples: samples per reference path.

    Returns: the matplotlib Figure (not attached to pyplot; display it with ``IPython.display``).
    """
    from matplotlib.figure import Figure  # no pyplot: no backend switch, inline notebook plots keep working

    m = region.m
    if m not in (2, 3):
        raise ShapeError(f"region: expected a task of dimension 2 or 3 to draw, got m = {m}")
    refs = list(references)
    labels = [type(r).__name__ for r in refs] if labels is None else list(labels)
    if len(labels) != len(refs):
        raise ShapeError(f"labels: expected {len(refs)} labels, one per reference, got {len(labels)}")
    fig = Figure(figsize=(11 if visited_q is not None else 6.5, 5.5))
    ncols = 2 if visited_q is not None else 1
    ax = fig.add_subplot(1, ncols, 1, projection="3d" if m == 3 else None)
    _draw_box(ax, region)
    for ref, label in zip(refs, labels, strict=True):
        x = sample(ref, np.linspace(0.0, horizon(ref), n_samples)).x
        if x.shape[1] != m:
            raise ShapeError(f"{label}: expected a reference of dimension m = {m}, got {x.shape[1]}")
        ax.plot(*x.T, lw=1.0, label=label)
    if visited_x is not None:
        vx = np.asarray(visited_x, dtype=float)
        if vx.ndim != 2 or vx.shape[1] != m:
            raise ShapeError(f"visited_x: expected shape (N, {m}), got {vx.shape}")
        ax.scatter(*vx.T, s=2, c="k", alpha=0.3, label="visited")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if m == 3:
        ax.set_zlabel("z [m]")
        ax.set_box_aspect(region.size.copy())  # metres equal on every axis (matplotlib writes into it)
    else:
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(
        f"region {' x '.join(f'{s:.2f}' for s in region.size)} m, "
        f"caps {region.speed_max:g} m/s, {region.accel_max:g} m/s$^2$"
    )
    if refs or visited_x is not None:
        ax.legend(fontsize=7, loc="upper right")
    if visited_q is not None:
        _draw_joints(fig.add_subplot(1, 2, 2), np.asarray(visited_q, dtype=float), q_limits, joint_names)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_return_curves(curves: dict, path, title: str = "", reference: float | None = None) -> None:
    """Return versus rollouts (log x), to ``path``: per method the mean over seeds and the min-max band.

    ``curves``: ``{label: (list of rollout arrays, list of return arrays)}``, one pair per seed
    (a method's seeds share the rollout grid). With a ``reference`` (the exact optimum) the gap
    ``reference - return`` is plotted instead, on log-log axes.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    for label, (xs, ys) in curves.items():
        x = np.maximum(np.asarray(xs[0]), 1)
        y = np.asarray(ys, dtype=float).reshape(len(ys), -1)
        if reference is not None:
            y = np.maximum(reference - y, 1e-6)
        (line,) = ax.plot(x, y.mean(axis=0), label=label)
        if len(y) > 1:
            ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=line.get_color(), alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_xlabel("rollouts")
    ax.set_ylabel("return of the mean policy")
    if reference is not None:
        ax.set_yscale("log")
        ax.set_ylabel("exact optimum - return of the mean policy")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def save_figure(fig, path, dpi: int = 100) -> None:
    """Write ``fig`` to ``path`` atomically (rendered in memory first: a reader never sees half a
    file, a full disk or a read-only file is a one-line :class:`~robots.errors.ModelFileError`),
    in the format of the suffix (``.png``, ``.pdf``, ``.svg``)."""
    from pathlib import Path

    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower() or "png", dpi=dpi)
    save_bytes_atomic(path, buf.getvalue())


def _draw_box(ax, region) -> None:
    """The box's edges: 4 in the plane, 12 in 3-D (the corner pairs that differ in one axis)."""
    corners = np.array(list(itertools.product(*zip(region.lo, region.hi, strict=True))))
    for i, j in itertools.combinations(range(len(corners)), 2):
        if np.count_nonzero(corners[i] != corners[j]) == 1:
            ax.plot(*np.stack([corners[i], corners[j]]).T, color="0.4", lw=1.5)


def _draw_joints(ax, q: np.ndarray, q_limits, joint_names) -> None:
    """Distribution of each joint's visited positions (violins), with its limits if given."""
    if q.ndim != 2 or len(q) == 0:
        raise ShapeError(f"visited_q: expected shape (N, n) with N >= 1, got {q.shape}")
    n = q.shape[1]
    names = [f"q{j}" for j in range(n)] if joint_names is None else list(joint_names)
    if len(names) != n:
        raise ShapeError(f"joint_names: expected {n} names, got {len(names)}")
    pos = np.arange(n)
    ax.violinplot([q[:, j] for j in range(n)], positions=pos, showextrema=True)
    if q_limits is not None:
        lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in q_limits)
        ax.scatter(pos, lo, marker="_", s=300, c="r", label="limits")
        ax.scatter(pos, hi, marker="_", s=300, c="r")
        ax.legend(fontsize=7)
    ax.set_xticks(pos, names, rotation=45 if n > 4 else 0, fontsize=8)
    ax.set_ylabel("q [rad]")
    ax.set_title(f"joint states visited ({len(q)} samples)")
