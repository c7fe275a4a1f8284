r"""Knowing where a locally weighted prediction is valid: its support at an input ``z``.

A prediction of a :class:`~learning.fields.ReceptiveFields` bank at ``z`` blends the fields with
activation ``w_k(z) > w_active``. Two numbers say how much stands behind it:

* the **largest activation** ``w_max = max_k w_k(z)`` [-]: 1 at a field's centre,
  ``exp(-1/2)`` = 0.61 one width away along one axis. Below the bank's ``w_gen`` the allocation
  rule of RFWR (Schaal & Atkeson 1998, "Constructive incremental learning from only local
  information", Neural Computation 10(8)) would have added a field there: the input is not
  covered.
* the **effective number of samples** ``n_eff = sum_k w_k(z) m_k`` over the active fields, where
  ``m_k`` is field k's forgotten sum of sample weights. Each field's weighted sufficient
  statistics ``R_k <- lambda_k R_k + omega_k phi_k phi_k^T`` have the constant feature last
  (``phi_k[-1] = 1``), so

  .. math:: m_k = R_k[-1, -1] = \sum_i \omega_{k,i} \prod_{j > i} \lambda_{k,j},\qquad
            \omega_{k,i} = w_k(z_i)\,\omega_i,\quad \lambda_{k,j} = 1 - (1 - \lambda) w_k(z_j),

  the activation- and reward-weighted count of the samples field k was fitted to, forgotten at
  the bank's rate. Its unit is that of the sample weight ``omega`` (a count of samples when every
  ``omega_i = 1``); with constant activation and weight it tends to ``omega / (1 - lambda)``
  (1000 samples at ``lambda = 0.999``). Weighting ``m_k`` by ``w_k(z)`` discounts fields whose
  centre is far from ``z``, as a kernel density estimate counts the samples near ``z``.

A prediction is **supported** when ``w_max >= w_min`` and ``n_eff >= n_min``. Defaults:
``w_min = w_gen`` of the bank (the allocation threshold) and ``n_min = n_features`` of the bank
(``n_ctx + n_z + 1``, the parameters of one local affine model: fewer weighted samples than
parameters leave it determined by its ridge prior rather than by data).

Only the bank's public interface is used (:meth:`~learning.fields.ReceptiveFields.activations`,
``w_active``, ``w_gen``, ``n_features``, ``n_fields_``, :meth:`~learning.fields.ReceptiveFields.state`).
:func:`field_mass` copies the bank's state: call it once per batch of queries (or after each
update) and pass ``mass`` to :func:`support`, whose cost is then one activation pass.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from robots.checks import as_array
from robots.errors import InvalidValueError, ShapeError


class Support(NamedTuple):
    """The support of a prediction at one input (module docstring).

    Attributes:
        w_max: largest activation [-], 0 for an empty bank.
        n_eff: effective number of samples, in units of the sample weight.
        n_active: number of fields blended (activation above ``w_active``).
        field: index of the most active field, -1 for an empty bank.
        supported: ``w_max >= w_min and n_eff >= n_min``.
    """

    w_max: float
    n_eff: float
    n_active: int
    field: int
    supported: bool


class Supports(NamedTuple):
    """:class:`Support` of N inputs, each attribute an array shape (N,)."""

    w_max: np.ndarray
    n_eff: np.ndarray
    n_active: np.ndarray
    field: np.ndarray
    supported: np.ndarray

    @property
    def supported_fraction(self) -> float:
        """Fraction of the inputs that are supported [-] (0 for none)."""
        return float(np.mean(self.supported)) if len(self.supported) else 0.0


def field_mass(bank) -> np.ndarray:
    """Each field's forgotten sum of sample weights ``m_k = R_k[-1, -1]``, shape (K,)
    (module docstring); a copy."""
    R = bank.state(prefix="")["R"]
    return R[:, -1, -1].copy()


def support(bank, z, w_min: float | None = None, n_min: float | None = None, mass=None) -> Support:
    """The :class:`Support` of ``bank``'s prediction at ``z`` (shape (n_z,)).

    Args:
        bank: a :class:`~learning.fields.ReceptiveFields`.
        z: the input, shape (n_z,) (e.g. ``(q, qd)`` [rad, rad/s] or ``q`` [rad]).
        w_min: activation threshold in (0, 1] (default: the bank's ``w_gen``).
        n_min: effective-sample threshold >= 0, in units of the sample weight (default: the
            bank's ``n_features``).
        mass: :func:`field_mass` of the bank, shape (K,), if already computed.
    """
    w_min, n_min = _thresholds(bank, w_min, n_min)
    mass = _mass(bank, mass)
    return _support(bank.activations(z), mass, bank.w_active, w_min, n_min)


def support_many(bank, Z, w_min: float | None = None, n_min: float | None = None, mass=None) -> Supports:
    """:func:`support` at each row of ``Z`` (shape (N, n_z)): a :class:`Supports` of arrays (N,)."""
    Z = np.asarray(Z, dtype=float)
    if Z.ndim != 2:
        raise ShapeError(f"Z: expected shape (N, {bank.n_z}), got {Z.shape}")
    w_min, n_min = _thresholds(bank, w_min, n_min)
    mass = _mass(bank, mass)
    rows = [_support(bank.activations(z), mass, bank.w_active, w_min, n_min) for z in Z]
    cols = list(zip(*rows, strict=True)) if rows else [()] * len(Support._fields)
    dtypes = (float, float, int, int, bool)
    return Supports(*(np.array(c, dtype=d) for c, d in zip(cols, dtypes, strict=True)))


def _support(w: np.ndarray, mass: np.ndarray, w_active: float, w_min: float, n_min: float) -> Support:
    if len(w) == 0:
        return Support(0.0, 0.0, 0, -1, False)
    k = int(np.argmax(w))
    active = w > w_active
    w_max, n_eff = float(w[k]), float(w[active] @ mass[active])
    return Support(w_max, n_eff, int(np.count_nonzero(active)), k, w_max >= w_min and n_eff >= n_min)


def _thresholds(bank, w_min, n_min) -> tuple[float, float]:
    w_min = float(bank.w_gen if w_min is None else w_min)
    n_min = float(bank.n_features if n_min is None else n_min)
    if not 0 < w_min <= 1:
        raise InvalidValueError(f"w_min: expected an activation in (0, 1], got {w_min}")
    if not (np.isfinite(n_min) and n_min >= 0):
        raise InvalidValueError(f"n_min: expected a finite count >= 0, got {n_min}")
    return w_min, n_min


def _mass(bank, mass) -> np.ndarray:
    if mass is None:
        return field_mass(bank)
    return as_array(mass, (bank.n_fields_,), "mass")
