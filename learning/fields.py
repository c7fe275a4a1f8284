r"""Locally weighted affine models over Gaussian receptive fields (Schaal & Atkeson 1998, RFWR;
Vijayakumar, D'Souza & Schaal 2005, LWPR; per-field reward weighting as in Peters & Schaal 2008).

A bank of K fields over an input ``z`` (the joint state ``(q, qd)``, or ``q`` alone, or any
vector). Field k has centre ``c_k`` and diagonal metric ``D`` (``D = diag(1 / width^2)``):

.. math::

    w_k(z) = \exp(-\tfrac12 (z - c_k)^T D (z - c_k)),\qquad
    \mu_k(z, s) = \theta_k^T \phi_k,\quad \phi_k = [s;\ z - c_k;\ 1]

``s`` is the context the model is linear in (the task acceleration for operational-space
control, the task velocity for a resolved-velocity learner; extra linear inputs such as ``qd``
may be appended by the caller). Predictions blend the fields with ``w_k > w_active`` by
normalised activation, ``mu = sum w_k mu_k / sum w_k``. A field is allocated at ``z`` when no
field has ``w_k >= w_gen`` (RFWR/LWPR rule), initialised with the blended neighbours'
linearisation at its centre.

Each field keeps exponentially forgotten weighted sufficient statistics with activation-scaled
forgetting ``lambda_k = 1 - (1 - lambda) w_k`` and a ridge toward its initial parameters
(plain forgetting RLS winds up on periodic data: along a periodic orbit most ``z - c`` directions
are unexcited, and its inverse grows like ``lambda^-n`` there):

.. math::

    R_k \leftarrow \lambda_k R_k + \omega_k \phi_k\phi_k^T,\quad
    r_k \leftarrow \lambda_k r_k + \omega_k \phi_k y^T,\quad
    \theta_k = (R_k + \rho I)^{-1}(r_k + \rho\,\theta_{0,k}),\quad \omega_k = w_k \cdot \omega

Only the active fields are touched in a step (blended above ``w_active``, updated above
``w_update``): one pass over the centres finds them, and exponentials, blending and updates
are computed for the active fields only. Every updated field is refactorised: with the ridge
held at full strength, ``R_k + rho I`` changes by ``lambda_k``, a rank-one term and
``(1 - lambda_k) rho I``, which no rank-one update represents exactly. Both steps run as
compiled kernels (:mod:`learning._fieldkernels`, numba, a dependency: the whole learner step
1.6-1.7x faster than the NumPy path, the same results to rounding); where numba cannot be
imported, as a few batched NumPy calls.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from robots.checks import as_array, as_vector
from robots.errors import InvalidValueError, ModelFileError, ShapeError

from .rwr import solve_normal


class Local(NamedTuple):
    """The active fields at one input ``z`` and the blended affine model there.

    Attributes:
        idx: indices of the active fields, shape (k,).
        w: their activations, shape (k,).
        dz: ``z - c_k`` for each, shape (k, dz).
        A: blended context coefficients, ``mu = A s + b``, shape (n_out, n_ctx).
        b: blended offset at ``z``, shape (n_out,).
        allocated: whether a field was allocated for this ``z``.
        support: the largest activation at ``z`` [-] (0 where no field is active).
    """

    idx: np.ndarray
    w: np.ndarray
    dz: np.ndarray
    A: np.ndarray
    b: np.ndarray
    allocated: bool
    support: float = 0.0

    def predict(self, s: np.ndarray) -> np.ndarray:
        """Blended prediction ``A s + b``, shape (n_out,), for context ``s`` (n_ctx,)."""
        return self.A @ s + self.b


class ReceptiveFields:
    r"""A growing bank of locally weighted affine models (see the module docstring).

    Args:
        widths: field widths along each input coordinate, shape (dz,) or scalar; ``D = diag(widths^-2)``.
        n_ctx: context dimension (the model is linear in it).
        n_out: output dimension.
        w_gen: allocate a field when no activation reaches this (0 < w_gen < 1).
        w_active: fields with activation above this are blended.
        w_update: fields with activation above this are updated (>= w_active; a field at
            ``w_k < 0.01`` would gain ``< 1 %`` of a sample and forget ``< 1 %`` of ``1 - lambda``).
        forgetting: ``lambda`` in (0, 1]; the per-step forgetting of a field is ``1 - (1 - lambda) w_k``.
        ridge: ``rho >= 0`` toward each field's initial parameters.
        capacity: initial array capacity (it doubles as needed).

    Learned attributes: ``centres_`` (K, dz), ``theta_`` (K, d, n_out), ``n_fields_``.
    """

    def __init__(
        self,
        widths,
        n_ctx: int,
        n_out: int,
        w_gen: float = 0.3,
        w_active: float = 1e-3,
        w_update: float = 1e-2,
        forgetting: float = 0.999,
        ridge: float = 1e-2,
        capacity: int = 64,
    ) -> None:
        self.widths = widths
        self.n_ctx = n_ctx
        self.n_out = n_out
        self.w_gen = w_gen
        self.w_active = w_active
        self.w_update = w_update
        self.forgetting = forgetting
        self.ridge = ridge
        self.capacity = capacity
        self._setup()

    def _setup(self) -> None:
        widths = np.atleast_1d(np.asarray(self.widths, dtype=float))
        if widths.ndim != 1 or not np.all(np.isfinite(widths)) or np.any(widths <= 0):
            raise InvalidValueError(f"widths: expected finite values > 0, got {self.widths}")
        if not (0 < self.w_active <= self.w_update < self.w_gen < 1):
            raise InvalidValueError(
                f"expected 0 < w_active <= w_update < w_gen < 1, got {self.w_active}, {self.w_update}, {self.w_gen}"
            )
        if not 0 < self.forgetting <= 1 or self.ridge < 0:
            raise InvalidValueError(f"expected 0 < forgetting <= 1 and ridge >= 0, got {self.forgetting}, {self.ridge}")
        if self.n_ctx < 0 or self.n_out < 1:
            raise InvalidValueError(f"expected n_ctx >= 0 and n_out >= 1, got {self.n_ctx}, {self.n_out}")
        self.n_z = len(widths)
        self.D_ = 1.0 / widths**2
        self._d2_gen = -2.0 * math.log(self.w_gen)  # activation thresholds as bounds on (z - c)^T D (z - c)
        self._d2_active = -2.0 * math.log(self.w_active)
        self.n_features = self.n_ctx + self.n_z + 1
        self.n_fields_ = 0
        self._alloc(max(int(self.capacity), 1))

    def _alloc(self, cap: int) -> None:
        d, o, K = self.n_features, self.n_out, self.n_fields_
        new = {
            "centres_": np.zeros((cap, self.n_z)),
            "theta_": np.zeros((cap, d, o)),
            "theta0_": np.zeros((cap, d, o)),
            "R_": np.zeros((cap, d, d)),
            "r_": np.zeros((cap, d, o)),
            "n_updates_": np.zeros(cap),
        }
        for key, arr in new.items():
            if K:
                arr[:K] = self.__dict__[f"_{key}"][:K]
            self.__dict__[f"_{key}"] = arr

    # learned state, trimmed to the allocated fields (views: cheap, and read-only to callers)
    centres_ = property(lambda self: _ro(self._centres_[: self.n_fields_]))
    theta_ = property(lambda self: _ro(self._theta_[: self.n_fields_]))
    n_updates_ = property(lambda self: _ro(self._n_updates_[: self.n_fields_]))

    @property
    def nbytes(self) -> int:
        """Memory [bytes] of the learned state of the allocated fields (centres, parameters,
        initial parameters, statistics, counts; the spare capacity of the arrays not counted)."""
        K, d, o = self.n_fields_, self.n_features, self.n_out
        return 8 * K * (self.n_z + 3 * d * o + d * d + 1)

    def activations(self, z) -> np.ndarray:
        """``w_k(z)`` of every field, shape (K,)."""
        z = as_vector(z, self.n_z, "z")
        dz = z - self._centres_[: self.n_fields_]
        return np.exp(-0.5 * ((dz * dz) @ self.D_))

    def locate(self, z, allocate: bool = True) -> Local:
        """The active fields at ``z`` (allocating one first if none reaches ``w_gen``) and the
        blended affine model there. ``z`` shape (dz,)."""
        z = as_vector(z, self.n_z, "z")
        idx, w, dz, A, b, B, d2_min, wmax = self._locate(z, allocate)
        # max_k w_k < w_gen  <=>  min_k (z - c_k)^T D (z - c_k) > -2 ln w_gen
        if allocate and d2_min > self._d2_gen:
            self._add_field(z, A, b, B)
            idx, w, dz, A, b, B, d2_min, wmax = self._locate(z, False)
            return Local(idx, w, dz, A, b, True, wmax)
        return Local(idx, w, dz, A, b, False, wmax)

    def _locate(self, z, need_min: bool):
        """``(idx, w, dz, A, b, B, d2_min, w_max)``: active fields, their activations and offsets,
        the blend ``mu = A s + b`` with z-slopes ``B``, (if ``need_min``, else inf) the smallest
        ``(z - c)^T D (z - c)``, and the largest activation (0: none active). Active:
        ``w_k > w_active``, i.e. ``d2_k < -2 ln w_active``."""
        K = self.n_fields_
        thr = self._d2_active
        m, nz, o = self.n_ctx, self.n_z, self.n_out
        kernels = _kernels()
        if kernels:
            idx, w, dz = np.empty(K, np.int64), np.empty(K), np.empty((K, nz))
            A, b, B = np.empty((o, m)), np.empty(o), np.empty((o, nz))
            n, d2_min, wmax = kernels[0](z, self._centres_[:K], self.D_, thr, self._theta_, idx, w, dz, A, b, B)
            return idx[:n], w[:n], dz[:n], A, b, B, d2_min, wmax
        diff = z - self._centres_[:K]
        d2 = (diff * diff) @ self.D_
        d2_min = float(d2.min()) if need_min and K else math.inf
        idx = np.flatnonzero(d2 < thr)
        k = len(idx)
        if k == 0:
            return idx, np.empty(0), diff[idx], np.zeros((o, m)), np.zeros(o), np.zeros((o, nz)), d2_min, 0.0
        w = np.exp(-0.5 * d2[idx])
        dz = diff[idx]
        wn = w / w.sum()
        th = self._theta_[idx]  # (k, d, o)
        mean = (wn @ th.reshape(k, -1)).reshape(self.n_features, o)  # blended parameters
        # offset at z: sum_k wn_k theta_k^T [0; dz_k; 1]
        b = mean[-1] + (wn[:, None] * dz).ravel() @ th[:, m : m + nz].reshape(k * nz, o)
        return idx, w, dz, mean[:m].T, b, mean[m : m + nz].T, d2_min, float(w.max())

    def _add_field(self, z, A, b, B) -> None:
        if self.n_fields_ == len(self._centres_):
            self._alloc(2 * len(self._centres_))
        k = self.n_fields_
        theta0 = np.concatenate([A.T, B.T, b[None, :]], axis=0)
        self._centres_[k] = z
        self._theta_[k] = theta0
        self._theta0_[k] = theta0
        self._R_[k] = 0.0
        self._r_[k] = 0.0
        self._n_updates_[k] = 0
        self.n_fields_ += 1

    def effective_samples(self, idx) -> np.ndarray:
        """Forgotten sum of sample weights ``m_k = R_k[-1, -1]`` of fields ``idx`` (the constant
        feature's diagonal: ``sum_i w_k(z_i) omega_i prod_{j > i} lambda_{k,j}``, a count of samples
        when every ``omega_i = 1``), shape like ``idx``; a copy (:mod:`learning.support`)."""
        return self._R_[: self.n_fields_][np.asarray(idx, dtype=np.int64), -1, -1].copy()

    def samples_at(self, local: Local, s) -> np.ndarray:
        r"""The number of samples behind each active field's prediction at its query,
        ``n_k = 1 / (phi_k^T (R_k + rho I)^{-1} phi_k)`` with ``phi_k = [s; z - c_k; 1]``, shape (k,)
        (0 for fields below ``w_update``, which are never fitted to the query's data).

        ``sigma^2 phi^T (R + rho I)^{-1} phi`` is the variance of a ridge least-squares
        prediction at ``phi`` (``sigma^2`` the noise variance), so ``n_k`` is the count of samples
        at ``phi`` that would pin it as well (Cook & Weisberg 1982, "Residuals and Influence in
        Regression", the leverage): ``m_k`` (:meth:`effective_samples`) at the centre of the
        field's data, a count of ``rho`` where ``phi`` leaves the span of what the field saw
        (the prediction is then its initial extrapolation)."""
        s = as_vector(s, self.n_ctx, "s")
        sel = local.w > self.w_update
        out = np.zeros(len(local.idx))
        if not sel.any():
            return out
        idx, dz = local.idx[sel], local.dz[sel]
        phi = np.empty((len(idx), self.n_features))
        phi[:, : self.n_ctx] = s
        phi[:, self.n_ctx : -1] = dz
        phi[:, -1] = 1.0
        kernels = _kernels()
        quad = np.empty(len(idx))
        if kernels:
            kernels[2](self._R_, idx, phi, self.ridge, quad)
        bad = ~np.isfinite(quad) if kernels else np.ones(len(idx), bool)
        if bad.any():
            A = self._R_[idx[bad]] + self.ridge * np.eye(self.n_features)
            quad[bad] = np.einsum("ki,ki->k", phi[bad], np.linalg.solve(A, phi[bad, :, None])[:, :, 0])
        out[sel] = 1.0 / np.maximum(quad, 1e-300)
        return out

    def predict(self, z, s) -> np.ndarray:
        """Blended prediction ``mu(z, s)``, shape (n_out,); no allocation, no update.
        Zero where no field is active."""
        return self.locate(z, allocate=False).predict(as_vector(s, self.n_ctx, "s"))

    def update(self, local: Local, s, y, weight: float = 1.0) -> None:
        """Update the active fields of ``local`` with the sample ``(s, y)`` and weight ``omega``.

        Args:
            local: from :meth:`locate` at the sample's ``z``.
            s: context, shape (n_ctx,).
            y: target output, shape (n_out,).
            weight: the sample weight ``omega >= 0`` (e.g. a transformed reward).
        """
        if weight <= 0:
            return
        kernels = _kernels()
        if kernels:
            s, y = np.asarray(s, dtype=float), np.asarray(y, dtype=float)
            R, r, theta, theta0 = self._R_, self._r_, self._theta_, self._theta0_
            n_bad = kernels[1](
                R,
                r,
                theta,
                theta0,
                self._n_updates_,
                local.idx,
                local.w,
                local.dz,
                s,
                y,
                float(weight),
                self.forgetting,
                self.ridge,
                self.w_update,
            )
            if n_bad:  # R + rho I singular (rho = 0): least squares for the updated fields
                i = local.idx[local.w > self.w_update]
                theta[i] = solve_normal(R[i], r[i], self.ridge, theta0[i])
            return
        sel = local.w > self.w_update
        if not sel.any():
            return
        idx, w, dz = local.idx[sel], local.w[sel], local.dz[sel]
        k = len(idx)
        phi = np.empty((k, self.n_features))
        phi[:, : self.n_ctx] = s
        phi[:, self.n_ctx : -1] = dz
        phi[:, -1] = 1.0
        lam = (1.0 - (1.0 - self.forgetting) * w)[:, None, None]
        omphi = (weight * w)[:, None] * phi
        R = lam * self._R_[idx] + omphi[:, :, None] * phi[:, None, :]
        r = lam * self._r_[idx] + omphi[:, :, None] * y
        self._R_[idx], self._r_[idx] = R, r
        self._theta_[idx] = solve_normal(R, r, self.ridge, self._theta0_[idx])
        self._n_updates_[idx] += 1

    # -- persistence ---------------------------------------------------------------------------
    STATE = ("centres", "theta", "theta0", "R", "r", "n_updates")

    def state(self, prefix: str = "rf_") -> dict:
        """Arrays that :meth:`from_state` restores exactly (hyperparameters included)."""
        K = self.n_fields_
        out = {f"{prefix}{k}": self.__dict__[f"_{k}_"][:K].copy() for k in self.STATE}
        out[f"{prefix}widths"] = 1.0 / np.sqrt(self.D_)
        out[f"{prefix}hyper"] = np.array(
            [self.n_ctx, self.n_out, self.w_gen, self.w_active, self.w_update, self.forgetting, self.ridge], dtype=float
        )
        return out

    @classmethod
    def from_state(cls, arrays: dict, prefix: str = "rf_") -> ReceptiveFields:
        """Rebuild a bank from :meth:`state`; inconsistent arrays raise ModelFileError."""
        try:
            n_ctx, n_out, w_gen, w_act, w_upd, lam, rho = arrays[f"{prefix}hyper"].tolist()
            bank = cls(arrays[f"{prefix}widths"], int(n_ctx), int(n_out), w_gen, w_act, w_upd, lam, rho)
            K = len(arrays[f"{prefix}centres"])
            d, o = bank.n_features, bank.n_out
            shapes = {
                "centres": (K, bank.n_z),
                "theta": (K, d, o),
                "theta0": (K, d, o),
                "R": (K, d, d),
                "r": (K, d, o),
                "n_updates": (K,),
            }
            vals = {k: as_array(arrays[f"{prefix}{k}"], s, f"{prefix}{k}") for k, s in shapes.items()}
        except (KeyError, ValueError, ShapeError, InvalidValueError) as exc:
            raise ModelFileError(f"receptive fields: inconsistent saved state ({exc})") from exc
        bank.n_fields_ = 0
        bank._alloc(max(K, 1))
        for k, v in vals.items():
            bank.__dict__[f"_{k}_"][:K] = v
        bank.n_fields_ = K
        return bank

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(widths={np.round(1 / np.sqrt(self.D_), 4).tolist()}, n_ctx={self.n_ctx}, "
            f"n_out={self.n_out}, w_gen={self.w_gen}, fields={self.n_fields_})"
        )


def _ro(a: np.ndarray) -> np.ndarray:
    a = a.view()
    a.flags.writeable = False
    return a


_KERNELS = None  # None: not looked for yet; False: NumPy path; else (locate, update, leverage) compiled


def _kernels():
    global _KERNELS
    if _KERNELS is None:
        try:
            from . import _fieldkernels
        except ImportError:  # numba not installed: the NumPy path, same results
            _KERNELS = False
        else:
            _KERNELS = (_fieldkernels.locate, _fieldkernels.update, _fieldkernels.leverage)
    return _KERNELS
