r"""References played one after another: chained point-to-point moves and a curriculum.

Both are built from the minimum-jerk rest-to-rest move of Flash & Hogan (1985),
``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` over ``tau = t / T``, whose peaks are

.. math:: \max|\dot s| = \tfrac{15}{8}\,\frac{1}{T},\qquad \max|\ddot s| = \tfrac{10}{\sqrt3}\,\frac{1}{T^2}

(at ``tau = 1/2`` and ``tau = 1/2 - \sqrt3/6``), so a move of length ``d`` [m] stays under a speed
cap ``v`` and an acceleration cap ``a`` when ``T >= max(15 d / (8 v), sqrt(10 d / (sqrt3 a)))``
(:func:`move_duration`). A straight move between two points of a convex set stays in the set.

A :class:`Curriculum` plays each reference along its own path with a smooth time warp
``phi(t)`` whose rate ``phi' = s(t / T_r)`` rises from 0 to 1 over a ramp ``T_r`` at the start and
falls back to 0 at the end, so every item starts and ends at rest on its own path; rest-to-rest
minimum-jerk moves join the items. Position, velocity and acceleration are then continuous
everywhere. With ``r(phi)`` the item's target,

.. math:: x = r(\phi),\quad \dot x = r'(\phi)\,\phi',\quad \ddot x = r''(\phi)\,\phi'^2 + r'(\phi)\,\phi''

so the speed never exceeds the item's and the acceleration is at most
``a_r s^2 + v_r s' / T_r`` (:func:`ramp_accel_bound`; ``a_r``, ``v_r`` the item's peaks).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from robots.checks import as_array
from robots.errors import InvalidValueError

from .paths import horizon
from .references import MinimumJerk, Reference, Target

MJ_SPEED = 15.0 / 8.0
"""Peak of ``ds/dtau`` of the minimum-jerk profile [-]."""

MJ_ACCEL = 10.0 / math.sqrt(3.0)
"""Peak of ``|d^2 s / dtau^2|`` of the minimum-jerk profile [-]."""


def move_duration(distance: float, speed_max: float, accel_max: float) -> float:
    """Shortest duration [s] of a minimum-jerk move over ``distance`` [m] whose speed stays
    ``<= speed_max`` [m/s] and acceleration ``<= accel_max`` [m/s^2] (module docstring)."""
    return max(MJ_SPEED * distance / speed_max, math.sqrt(MJ_ACCEL * distance / accel_max))


def ramp_accel_bound(speed: float, accel: float, ramp_s: float, n: int = 4001) -> float:
    """Upper bound [m/s^2] on the acceleration of a reference with peak speed ``speed`` [m/s] and
    peak acceleration ``accel`` [m/s^2] played under a ramp of ``ramp_s`` [s]:
    ``max_tau accel s(tau)^2 + speed s'(tau) / ramp_s`` (module docstring), on ``n`` values of tau."""
    tau = np.linspace(0.0, 1.0, n)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    return float(np.max(accel * s**2 + speed * ds / ramp_s))


class Waypoints(Reference):
    """Minimum-jerk moves through ``points`` (shape (P, m), [m]), rest to rest, move k lasting
    ``durations[k]`` [s] (shape (P - 1,) or a scalar); holds ``points[0]`` before ``t = 0`` and
    ``points[-1]`` after ``duration`` = the sum of the durations [s]."""

    def __init__(self, points, durations) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or len(pts) < 2:
            raise InvalidValueError(f"points: expected shape (P, m) with P >= 2, got {pts.shape}")
        pts = as_array(pts, pts.shape, "points")
        P = len(pts)
        T = as_array(np.full(P - 1, float(durations)) if np.ndim(durations) == 0 else durations, (P - 1,), "durations")
        if np.any(T <= 0):
            raise InvalidValueError(f"durations: expected values > 0 s, got {T.tolist()}")
        pts.flags.writeable = False
        self.points = pts
        self.moves = [MinimumJerk(pts[k], pts[k + 1], T[k]) for k in range(P - 1)]
        self.starts = np.concatenate([[0.0], np.cumsum(T)[:-1]]).tolist()
        self.duration = float(T.sum())

    def at(self, t: float) -> Target:
        k = max(bisect.bisect_right(self.starts, t) - 1, 0)
        return self.moves[k].at(t - self.starts[k])


class _Warped(Reference):
    """``reference`` over ``[0, length]`` of its own time, played with a ramp of ``ramp_s`` [s] at
    both ends (module docstring); lasts ``duration = length + ramp_s`` [s]."""

    def __init__(self, reference: Reference, length: float, ramp_s: float) -> None:
        self.reference, self.length = reference, float(length)
        self.ramp_s = min(float(ramp_s), self.length)
        self.duration = self.length + self.ramp_s
        self._rate = MinimumJerk(np.zeros(1), np.ones(1), self.ramp_s)

    def _phase(self, t: float) -> tuple[float, float, float]:
        """``phi`` [s], ``phi'`` [-], ``phi''`` [1/s] at ``t``."""
        r, W = self.ramp_s, self.duration
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= W:
            return self.length, 0.0, 0.0
        if r <= t <= W - r:
            return r / 2 + (t - r), 1.0, 0.0
        u, sign = (t, 1.0) if t < r else (W - t, -1.0)
        tau = u / r
        area = r * tau**4 * (2.5 - 3 * tau + tau**2)  # r * integral_0^tau s
        rate = self._rate.at(u)
        phi = area if sign > 0 else self.length - area
        return phi, float(rate.x[0]), sign * float(rate.xd[0])

    def at(self, t: float) -> Target:
        phi, dphi, ddphi = self._phase(t)
        tg = self.reference.at(phi)
        return Target(tg.x, tg.xd * dphi, tg.xdd * dphi**2 + tg.xd * ddphi)


class Curriculum(Reference):
    """References played one after another, joined by rest-to-rest minimum-jerk moves.

    Args:
        references: the items, each a :class:`~osc.references.Reference` of the same dimension m.
        transition_s: duration [s] of each joining move; a scalar or one per move (``n - 1``, plus
            one first if ``start`` is given).
        durations: how much of each item's own time [s] to play (default: one period, or its
            ``duration`` when it is not periodic); a scalar or one per item.
        ramp_s: the time-warp ramp [s] at both ends of each item (default ``transition_s``'s first
            value); a scalar or one per item. An item shorter than its ramp is played with a ramp
            of its own length and no cruise.
        start: a position [m] shape (m,) to move from first (e.g. where the arm is), or None.

    Attributes: ``duration`` (total [s]), ``period = inf``, ``items`` (the pieces, in order) and
    ``boundaries`` (the times [s] where pieces meet, shape (pieces - 1,)).
    """

    def __init__(self, references, transition_s=2.0, durations=None, ramp_s=None, start=None) -> None:
        refs = list(references)
        n = len(refs)
        if n == 0:
            raise InvalidValueError("references: expected at least one reference, got none")
        n_moves = n - 1 + (start is not None)
        moves_T = _per_item(transition_s, n_moves, "transition_s")
        lengths = [horizon(r) for r in refs] if durations is None else _per_item(durations, n, "durations")
        ramps = _per_item(np.atleast_1d(transition_s)[0] if ramp_s is None else ramp_s, n, "ramp_s")
        warped = [_Warped(r, L, T) for r, L, T in zip(refs, lengths, ramps, strict=True)]
        firsts = [w.at(0.0).x for w in warped]
        m = len(firsts[0])
        for k, x0 in enumerate(firsts):
            if len(x0) != m:
                raise InvalidValueError(f"references[{k}]: expected dimension m = {m} as references[0], got {len(x0)}")
        pieces: list[Reference] = []
        if start is not None:
            pieces.append(MinimumJerk(as_array(start, (m,), "start"), firsts[0], moves_T[0]))
        for k, w in enumerate(warped):
            pieces.append(w)
            if k + 1 < n:
                T = moves_T[k + (start is not None)]
                pieces.append(MinimumJerk(w.at(w.duration).x, firsts[k + 1], T))
        lengths = [p.duration for p in pieces]
        self.items = tuple(pieces)
        self._starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]]).tolist()
        self.boundaries = np.array(self._starts[1:])
        self.boundaries.flags.writeable = False
        self.duration = float(sum(lengths))

    def at(self, t: float) -> Target:
        k = max(bisect.bisect_right(self._starts, t) - 1, 0)
        return self.items[k].at(t - self._starts[k])


def _per_item(value, n: int, name: str) -> list[float]:
    """``value`` (a scalar or ``n`` values) as ``n`` finite floats > 0."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.repeat(arr, n)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidValueError(f"{name}: expected a value > 0 s or {n} of them, got {np.asarray(value).tolist()}")
    return arr.tolist()
