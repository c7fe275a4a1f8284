r"""One step's QP of the QP law (:mod:`osc.qp`) as its back ends see it: the data, a back end's
answer, the fallback levels and the soft level's task weight.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

SOFT_WEIGHT = 1e3
"""Relative weight of the task in the soft fallback (dimensionless, the fallbacks of :mod:`osc.qp`)."""

HARD, SOFT, BRAKE, RECOVERING, CLIPPED = "hard", "soft", "brake", "recovering", "clipped"
LEVELS = (HARD, SOFT, BRAKE, RECOVERING, CLIPPED)

BRAKE_REGULARISATION = 1e-6
"""Weight of ``||M^{-1}(u - h)||^2`` against the joint-row violation at level ``"brake"``."""


class QPData(NamedTuple):
    """One step's QP in torque space (what both back ends solve).

    ``P`` (n, n) and ``q`` (n,) of the cost ``1/2 u^T P u + q^T u``; task ``At u = bt`` (m, n),
    (m,); torque box ``lb <= u <= ub``; joint rows ``cl <= C u <= cu`` with ``C = M^{-1}``;
    the joint-acceleration bounds ``a_lo``, ``a_hi`` and ``Minv_h = M^{-1} h`` [rad/s^2] (n,);
    ``inside`` bool (n,): each joint's state is in the viable set ``S_D``.
    """

    P: np.ndarray
    q: np.ndarray
    At: np.ndarray
    bt: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    C: np.ndarray
    cl: np.ndarray
    cu: np.ndarray
    a_lo: np.ndarray
    a_hi: np.ndarray
    Minv_h: np.ndarray
    inside: np.ndarray


class Raw(NamedTuple):
    """What a back end returns: a finite candidate ``x`` (n,) or None, ``ok`` (solved to
    tolerance), ``status``, ``iterations``. A candidate that is not ``ok`` may still be
    accepted at the soft level if it meets the bounds (:meth:`QPLaw.__call__`)."""

    x: np.ndarray | None
    ok: bool
    status: str
    iterations: int


def soft_weight(data: QPData, weight: float | None = None) -> float:
    """``w = weight tr(N) / tr(A~ A~^T)`` (``weight`` default :data:`SOFT_WEIGHT`)."""
    weight = SOFT_WEIGHT if weight is None else weight
    return weight * float(np.trace(data.P)) / max(float(np.sum(data.At * data.At)), 1e-300)

