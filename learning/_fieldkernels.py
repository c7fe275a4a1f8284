r"""Compiled kernels of :class:`learning.fields.ReceptiveFields` (numba).

Why a compiled kernel: a step touches about ten small fields (d = 18 features, 7 outputs on the
Panda). The arithmetic is a few thousand multiply-adds per field, but NumPy pays several
microseconds per call and OpenBLAS's batched ``solve`` about 6 us per 18 x 18 system, so the
NumPy path costs 5-10x the arithmetic. These loops do the same arithmetic in one call each.

The activation-scaled forgetting keeps the ridge ``rho I`` at full strength
(``R + rho I -> lambda_k (R + rho I) + (1 - lambda_k) rho I + omega phi phi^T``): the update of
``R + rho I`` is rank-one plus a multiple of the identity, which no rank-one update of a
factor or an inverse represents exactly. So every updated field is refactorised (Cholesky),
with the fields as the innermost (SIMD) loop of the factorisation and of the two triangular
solves. Both kernels are checked against the direct solve of the normal equations in
``tests/test_fields.py``.
"""

from __future__ import annotations

import numba
import numpy as np

# strict IEEE arithmetic (no reassociation, no fused multiply-add): the kernels give the same
# bits on every CPU the JIT compiles for, so a sweep over a mixed Ray cluster stays reproducible;
# the field loops vectorise without it (each lane is a field), only the K-long pass of locate
# pays (~2 us at 500 fields)
_FAST = False


@numba.njit(cache=True, fastmath=_FAST)
def locate(z, C, D, thr, theta, idx, w, dz, A, b, B):  # pragma: no cover - compiled
    """Active fields at ``z`` and the blended affine model; see ``ReceptiveFields.locate``.

    Args: ``z`` (nz,), centres ``C`` (K, nz), metric diagonal ``D`` (nz,), ``thr`` the bound
    ``-2 ln w_active`` on ``(z - c)^T D (z - c)`` of an active field, ``theta`` (>= K, d, o).
    Writes ``idx[:n], w[:n], dz[:n]`` (buffers of length >= K) and the blend ``A`` (o, m),
    ``b`` (o,), z-slopes ``B`` (o, nz). Returns ``n``, the smallest ``(z - c)^T D (z - c)`` and
    the largest activation (0 when none is active).
    (Outputs go to the caller's buffers: each array a compiled function returns costs ~1.5 us.)
    """
    K, nz = C.shape
    d, o, m = theta.shape[1], theta.shape[2], A.shape[1]
    d2_min = np.inf
    wmax = 0.0
    n = 0
    for k in range(K):
        acc = 0.0
        for j in range(nz):
            e = z[j] - C[k, j]
            acc += e * e * D[j]
        if acc < d2_min:
            d2_min = acc
        if acc < thr:
            idx[n] = k
            w[n] = np.exp(-0.5 * acc)
            if w[n] > wmax:
                wmax = w[n]
            for j in range(nz):
                dz[n, j] = z[j] - C[k, j]
            n += 1
    A[:] = 0.0
    b[:] = 0.0
    B[:] = 0.0
    wsum = 0.0
    for a in range(n):
        wsum += w[a]
    for a in range(n):
        wn = w[a] / wsum
        th = theta[idx[a]]
        for j in range(m):
            for c in range(o):
                A[c, j] += wn * th[j, c]
        for j in range(nz):
            f = wn * dz[a, j]
            for c in range(o):
                B[c, j] += wn * th[m + j, c]
                b[c] += f * th[m + j, c]
        for c in range(o):
            b[c] += wn * th[d - 1, c]
    return n, d2_min, wmax


@numba.njit(cache=True, fastmath=_FAST)
def _cholesky(A, inv, bad):  # pragma: no cover - compiled
    """In place, for every lane ``a`` (the fields, innermost): the Cholesky factor ``L`` of the
    symmetric ``A[:, :, a]`` in its lower triangle and ``inv[p, a] = 1 / L[p, p]``; a lane that
    is not positive definite is marked in ``bad`` (its factor is then meaningless)."""
    d, k = A.shape[0], A.shape[2]
    for p in range(d):
        for q in range(p):
            for a in range(k):
                A[p, p, a] -= A[p, q, a] * A[p, q, a]
        for a in range(k):
            if not A[p, p, a] > 0.0:
                bad[a] = True
                A[p, p, a] = 1.0
            inv[p, a] = 1.0 / np.sqrt(A[p, p, a])
        for t in range(p + 1, d):
            for q in range(p):
                for a in range(k):
                    A[t, p, a] -= A[t, q, a] * A[p, q, a]
            for a in range(k):
                A[t, p, a] *= inv[p, a]


@numba.njit(cache=True, fastmath=_FAST)
def leverage(R, idx, phi, ridge, out):  # pragma: no cover - compiled
    """``out[a] = phi_a^T (R_i + rho I)^{-1} phi_a`` for the fields ``i = idx[a]`` with their
    feature vectors ``phi`` (k, d), by Cholesky and one triangular solve (``||L^{-1} phi||^2``);
    NaN where ``R_i + rho I`` is not positive definite (only possible with ``rho = 0``): the
    caller solves those another way."""
    k, d = phi.shape
    A = np.empty((d, d, k))
    y = np.empty((d, k))
    for a in range(k):
        i = idx[a]
        for p in range(d):
            for q in range(p + 1):
                A[p, q, a] = R[i, p, q]
            A[p, p, a] += ridge
            y[p, a] = phi[a, p]
    bad = np.zeros(k, np.bool_)
    inv = np.empty((d, k))
    _cholesky(A, inv, bad)
    for a in range(k):
        out[a] = 0.0
    for p in range(d):  # L y = phi, row by row, and the squared norm of y
        for q in range(p):
            for a in range(k):
                y[p, a] -= A[p, q, a] * y[q, a]
        for a in range(k):
            y[p, a] *= inv[p, a]
            out[a] += y[p, a] * y[p, a]
    for a in range(k):
        if bad[a]:
            out[a] = np.nan


@numba.njit(cache=True, fastmath=_FAST)
def update(R, r, theta, theta0, n_updates, idx, w, dz, s, y, weight, forgetting, ridge, w_update):  # pragma: no cover
    """In place, for the fields ``idx`` with activation ``w > w_update`` (offsets ``dz``): the
    forgotten statistics ``R, r``, ``theta = (R + rho I)^{-1} (r + rho theta0)`` by Cholesky,
    and the update counts. Returns how many of them had an ``R + rho I`` that is not positive
    definite (only possible with ``rho = 0``; their ``theta`` is left as it was): the caller
    solves those another way."""
    d, o, m = R.shape[1], r.shape[2], s.shape[0]
    sel = np.flatnonzero(w > w_update)
    k = sel.shape[0]
    phi = np.empty((d, k))
    lam = np.empty(k)
    om = np.empty(k)
    for a in range(k):
        wa = w[sel[a]]
        lam[a] = 1.0 - (1.0 - forgetting) * wa
        om[a] = weight * wa
        for p in range(m):
            phi[p, a] = s[p]
        for p in range(d - 1 - m):
            phi[m + p, a] = dz[sel[a], p]
        phi[d - 1, a] = 1.0
    # the normal equations, fields innermost: L (in A's lower triangle) and right-hand sides
    A = np.empty((d, d, k))
    X = np.empty((d, o, k))
    for a in range(k):
        i, la, oa = idx[sel[a]], lam[a], om[a]
        for p in range(d):
            fp = oa * phi[p, a]
            for q in range(d):
                v = la * R[i, p, q] + fp * phi[q, a]
                R[i, p, q] = v
                A[p, q, a] = v
            A[p, p, a] += ridge
            for c in range(o):
                v = la * r[i, p, c] + fp * y[c]
                r[i, p, c] = v
                X[p, c, a] = v + ridge * theta0[i, p, c]
        n_updates[i] += 1
    bad = np.zeros(k, np.bool_)
    inv = np.empty((d, k))
    _cholesky(A, inv, bad)
    for t in range(2 * d):  # L Z = X (t < d), then L^T theta = Z, in place in X
        forward = t < d
        p = t if forward else 2 * d - 1 - t
        for q in range(0, p) if forward else range(p + 1, d):
            lane = A[p, q] if forward else A[q, p]  # L[p, q] or L^T[p, q] of every field
            for c in range(o):
                for a in range(k):
                    X[p, c, a] -= lane[a] * X[q, c, a]
        for c in range(o):
            for a in range(k):
                X[p, c, a] *= inv[p, a]
    for a in range(k):
        if not bad[a]:
            i = idx[sel[a]]
            for p in range(d):
                for c in range(o):
                    theta[i, p, c] = X[p, c, a]
    return bad.sum()
