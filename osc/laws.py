r"""Point-wise optimal operational-space control (algorithms.md sections 2.2-2.4, 2.6).

At each instant, ``u`` minimises ``(u - u1)^T N (u - u1)`` subject to the task constraint
``A qdd = b`` with ``qdd = M^{-1}(u + F)``, ``F = -h`` (Peters, Mistry, Udwadia, Nakanishi &
Schaal 2008, eq. (2.3) of the spec):

.. math::

    u^* = u_1 + N^{-1/2} B^+ (\tilde b - \tilde A u_1),\qquad
    \tilde A = A M^{-1},\ \tilde b = b - A M^{-1} F,\ B = \tilde A N^{-1/2}

With ``A = J`` and ``b = xdd_ref - Jdot v``. The hot path uses the root-free form (2.2):
``u* = u1 + W G^{-1} (b~ - A~ u1)`` with ``W = N^{-1} A~^T`` and ``G = A~ W = B B^T``, solved
through one symmetric eigendecomposition of the small m x m matrix G. Its eigenvalues give
``sigma_min(B)`` for free, and near a singularity the variable damping of Nakamura & Hanafusa
(``lambda^2 = lambda_max^2 (1 - (sigma_min/eps)^2)`` when ``sigma_min < eps``) replaces
``G^{-1}`` by ``(G + lambda^2 I)^{-1}``, which keeps ``u`` bounded.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from robots.checks import as_vector

from .metrics import get_metric

EPS_SIGMA = 1e-3
"""Damping starts when sigma_min(B) falls below this (units of B: m/s^2 per unit of N^{1/2} u)."""
LAMBDA_MAX = 1e-2
"""Largest damping lambda (same units as sigma_min)."""


class Command(NamedTuple):
    """A motor command and its diagnostics.

    Attributes:
        u: joint torques [N m], shape (n,).
        residual: predicted task residual ``||A~ u - b~||`` [m/s^2]; round-off unless damped.
        sigma_min: smallest singular value of the task matrix ``B = A M^{-1} N^{-1/2}``.
        damping: the damping ``lambda^2`` applied (0 away from singularities).
        leakage: ``||A~ u_ns||`` [m/s^2], the task acceleration caused by the null-space term.
    """

    u: np.ndarray
    residual: float
    sigma_min: float
    damping: float
    leakage: float


def variable_damping(sigma_min: float, eps: float = EPS_SIGMA, lambda_max: float = LAMBDA_MAX) -> float:
    """Nakamura-Hanafusa variable damping ``lambda^2``: 0 for ``sigma_min >= eps``."""
    if sigma_min >= eps:
        return 0.0
    return lambda_max**2 * (1.0 - (sigma_min / eps) ** 2)


def task_terms(snap, xdd_ref, A=None, Adot_v=None):
    """``(A~, b~)`` of the task ``A qdd = xdd_ref - Adot_v`` (defaults: the snapshot's task).

    Returns ``A~ = A M^{-1}`` (m, n) and ``b~ = xdd_ref - Adot_v + A M^{-1} h`` (m,).
    """
    A = snap.J if A is None else A
    Adot_v = snap.Jdot_v if Adot_v is None else Adot_v
    xdd_ref = as_vector(xdd_ref, A.shape[0], "xdd_ref")
    At = A @ snap.Minv
    return At, xdd_ref - Adot_v + At @ snap.h


def solve_constrained(
    At, bt, W, u1, eps: float = EPS_SIGMA, lambda_max: float = LAMBDA_MAX, lam2: float | None = None
) -> Command:
    """``u = u1 + W (G + lambda^2 I)^{-1} (b~ - A~ u1)`` with ``G = A~ W``, and diagnostics.

    ``W = N^{-1} A~^T`` (n, m). Shared by every member of the point-wise optimal family and by
    the resolved-velocity laws (:mod:`osc.velocity`), where ``A~ = J``, ``b~ = xd_ref`` and
    ``W = W_v^{-1} J^T``. ``lambda^2`` is the variable damping of ``sigma_min`` (``eps``,
    ``lambda_max``) unless ``lam2`` fixes it.
    """
    G = At @ W
    evals, V = np.linalg.eigh(G)
    sigma_min = float(np.sqrt(max(evals[0], 0.0)))
    if lam2 is None:
        lam2 = variable_damping(sigma_min, eps, lambda_max)
    Vinv = V / (evals + lam2)  # columns scaled: (G + lam2 I)^{-1} = Vinv @ V.T
    Au1 = At @ u1
    y_task = Vinv @ (V.T @ bt)
    y_null = Vinv @ (V.T @ Au1)
    u_null = u1 - W @ y_null
    u = W @ y_task + u_null
    r, leak = At @ u - bt, At @ u_null  # ~round-off unless damped; kept on, they cost ~1 us
    return Command(u, math.sqrt(r @ r), sigma_min, lam2, math.sqrt(leak @ leak))


def pointwise_optimal(snap, xdd_ref, metric="khatib", u1=None, A=None, Adot_v=None) -> Command:
    r"""The point-wise optimal law for metric N, with null-space preference ``u1``.

    Args:
        snap: :class:`robots.Snapshot`.
        xdd_ref: desired task acceleration [m/s^2], shape (m,).
        metric: ``"khatib"`` (N = M^-1), ``"resolved_acceleration"`` (N = M^-2),
            ``"min_torque"`` (N = I), an SPD matrix (n, n), a callable ``snap -> N``, or a Metric.
        u1: joint-space preference [N m], shape (n,) (e.g. a posture controller); zero if omitted.
        A, Adot_v: another task's Jacobian (m, n) and ``Adot v`` (m,); default the snapshot's.

    Returns:
        :class:`Command`. Exactly ``A qdd = xdd_ref - Adot_v`` under ``qdd = M^{-1}(u - h)``
        unless damped near a singularity (then ``residual`` > 0).
    """
    n = len(snap.q)
    u1 = np.zeros(n) if u1 is None else as_vector(u1, n, "u1")
    At, bt = task_terms(snap, xdd_ref, A, Adot_v)
    W = get_metric(metric).inv_times(snap, At.T)
    return solve_constrained(At, bt, W, u1)


def khatib_classical(snap, xdd_ref, tau0=None, A=None, Adot_v=None) -> np.ndarray:
    r"""Khatib's operational-space law in its own notation (Khatib 1987):

    .. math::

        \tau = J^T(\Lambda \ddot x^* + \mu + p) + (I - J^T \bar J^T)\tau_0,\quad
        \Lambda = (J M^{-1} J^T)^{-1},\ \bar J = M^{-1} J^T \Lambda,\
        \mu = \bar J^T C\dot q - \Lambda \dot J \dot q,\ p = \bar J^T g

    Written independently of :func:`pointwise_optimal` (no shared code) so that their
    equality for N = M^{-1} is a test (spec check 1), not an assumption. Undamped.

    Returns:
        joint torques [N m], shape (n,).
    """
    J = snap.J if A is None else A
    Jdot_v = snap.Jdot_v if Adot_v is None else Adot_v
    n = len(snap.q)
    tau0 = np.zeros(n) if tau0 is None else as_vector(tau0, n, "tau0")
    xdd = as_vector(xdd_ref, J.shape[0], "xdd_ref")
    Lam = np.linalg.inv(J @ snap.Minv @ J.T)
    Jbar = snap.Minv @ J.T @ Lam
    Cv = snap.h - snap.g
    mu = Jbar.T @ Cv - Lam @ Jdot_v
    p = Jbar.T @ snap.g
    return J.T @ (Lam @ xdd + mu + p) + (np.eye(n) - J.T @ Jbar.T) @ tau0
