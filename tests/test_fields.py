"""Receptive fields: activations, allocation, blending, local fits, active-only updates, persistence.

Every test runs on both paths of :mod:`learning.fields`: the compiled kernels (numba, when
installed) and the NumPy fallback.
"""

import numpy as np
import pytest

import learning.fields as fields_mod
from learning.fields import ReceptiveFields
from robots.errors import InvalidValueError, ModelFileError, ShapeError


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def path(request, monkeypatch):
    fields_mod._KERNELS = None
    kernels = fields_mod._kernels()
    if request.param == "compiled" and not kernels:
        pytest.fail("numba, a dependency, cannot be imported: the compiled kernels are untested")
    monkeypatch.setattr(fields_mod, "_KERNELS", kernels if request.param == "compiled" else False)
    return request.param


def _bank(**kw):
    return ReceptiveFields(widths=[0.2, 0.2, 1.0], n_ctx=2, n_out=2, **kw)


def test_activation_is_the_gaussian_of_the_spec():
    bank = _bank()
    bank.locate(np.zeros(3))
    z = np.array([0.1, -0.05, 0.3])
    D = np.diag([25.0, 25.0, 1.0])
    assert bank.activations(z)[0] == pytest.approx(np.exp(-0.5 * z @ D @ z), rel=1e-14)


def test_allocation_only_when_no_field_is_active_enough():
    bank = _bank(w_gen=0.3)
    assert bank.locate(np.zeros(3)).allocated and bank.n_fields_ == 1
    assert not bank.locate(np.array([0.05, 0.0, 0.0])).allocated  # w = exp(-0.5 * 0.0625) > 0.3
    assert bank.locate(np.array([0.4, 0.0, 0.0])).allocated  # w = exp(-2) < 0.3
    assert bank.n_fields_ == 2
    np.testing.assert_array_equal(bank.centres_[1], [0.4, 0.0, 0.0])
    with pytest.raises(ValueError):
        bank.centres_[0, 0] = 1.0  # learned state is read-only to callers


def test_one_field_recovers_an_affine_map_exactly():
    rng = np.random.default_rng(0)
    A, B, b = rng.standard_normal((2, 2)), rng.standard_normal((2, 3)), rng.standard_normal(2)
    bank = _bank(ridge=1e-9, forgetting=1.0)
    c = np.zeros(3)
    bank.locate(c)
    for _ in range(300):
        z = rng.normal(0, 0.05, 3)
        s = rng.standard_normal(2)
        loc = bank.locate(z, allocate=False)
        bank.update(loc, s, A @ s + B @ (z - c) + b, weight=rng.uniform(0.1, 1))
    z, s = rng.normal(0, 0.05, 3), rng.standard_normal(2)
    np.testing.assert_allclose(bank.predict(z, s), A @ s + B @ z + b, atol=1e-6)


def test_blending_is_the_normalised_activation_average():
    rng = np.random.default_rng(1)
    bank = _bank()
    for zc in ([0, 0, 0], [0.3, 0, 0], [0, 0.3, 0]):
        loc = bank.locate(np.array(zc, float))
        for _ in range(5):
            bank.update(loc, rng.standard_normal(2), rng.standard_normal(2), 1.0)
    z, s = np.array([0.12, 0.1, 0.2]), rng.standard_normal(2)
    w = bank.activations(z)
    mus = [th.T @ np.r_[s, z - c, 1.0] for th, c in zip(bank.theta_, bank.centres_, strict=True)]
    expect = sum(wk * mk for wk, mk in zip(w, mus, strict=True)) / w.sum()
    np.testing.assert_allclose(bank.predict(z, s), expect, rtol=1e-12)


def test_a_new_field_continues_the_blended_prediction_at_its_centre():
    rng = np.random.default_rng(2)
    bank = _bank(w_gen=0.3)
    loc = bank.locate(np.zeros(3))
    for _ in range(50):
        bank.update(loc, rng.standard_normal(2), rng.standard_normal(2), 1.0)
    z, s = np.array([0.35, 0.0, 0.0]), rng.standard_normal(2)
    before = bank.predict(z, s)
    assert bank.locate(z).allocated
    np.testing.assert_allclose(bank.predict(z, s), before, rtol=1e-10, atol=1e-12)


def test_only_active_fields_are_updated():
    bank = _bank()
    for x in np.arange(20) * 3.0:  # far apart: each allocation makes a new isolated field
        bank.locate(np.array([x, 0.0, 0.0]))
    assert bank.n_fields_ == 20
    R_before = bank._R_[: bank.n_fields_].copy()
    loc = bank.locate(np.array([30.0, 0.0, 0.0]), allocate=False)
    assert loc.idx.tolist() == [10]
    bank.update(loc, np.ones(2), np.ones(2), 1.0)
    changed = np.flatnonzero(np.any(bank._R_[: bank.n_fields_] != R_before, axis=(1, 2)))
    assert changed.tolist() == [10]
    assert bank.n_updates_.tolist() == [0] * 10 + [1] + [0] * 9


@pytest.mark.parametrize("ridge", [1e-2, 0.0])
def test_samples_at_a_context_is_the_inverse_ridge_leverage(ridge):
    # n_k = 1 / (phi^T (R_k + rho I)^-1 phi), against the pseudo-inverse where rho = 0 leaves
    # R_k singular (few samples in a field: the compiled path hands those to the NumPy solve)
    rng = np.random.default_rng(4)
    bank = _bank(ridge=ridge, w_update=1e-3)
    for n in range(300):
        z = rng.normal(0, 0.2, 3)
        bank.update(bank.locate(z), rng.standard_normal(2), rng.standard_normal(2), rng.uniform(0.1, 1))
    for _ in range(20):
        z, s = rng.normal(0, 0.2, 3), rng.standard_normal(2)
        loc = bank.locate(z, allocate=False)
        got = bank.samples_at(loc, s)
        for k, (i, dz) in enumerate(zip(loc.idx, loc.dz, strict=True)):
            phi = np.r_[s, dz, 1.0]
            expect = 1.0 / (phi @ np.linalg.pinv(bank._R_[i] + ridge * np.eye(6)) @ phi)
            assert got[k] == (pytest.approx(expect, rel=1e-9) if loc.w[k] > bank.w_update else 0.0)


def test_state_round_trip_gives_identical_predictions_and_corrupt_state_is_an_error():
    rng = np.random.default_rng(3)
    bank = _bank()
    for _ in range(200):
        z = rng.normal(0, 0.3, 3)
        bank.update(bank.locate(z), rng.standard_normal(2), rng.standard_normal(2), 1.0)
    copy = ReceptiveFields.from_state(bank.state())
    for _ in range(20):
        z, s = rng.normal(0, 0.3, 3), rng.standard_normal(2)
        np.testing.assert_array_equal(copy.predict(z, s), bank.predict(z, s))
    bad = bank.state()
    bad["rf_theta"] = bad["rf_theta"][:, :-1]
    with pytest.raises(ModelFileError, match="inconsistent"):
        ReceptiveFields.from_state(bad)


def test_bad_inputs():
    with pytest.raises(InvalidValueError, match="widths"):
        ReceptiveFields([0.1, -1.0], 1, 1)
    with pytest.raises(InvalidValueError, match="w_update < w_gen"):
        ReceptiveFields([0.1], 1, 1, w_gen=0.001)
    bank = _bank()
    with pytest.raises(ShapeError, match=r"expected shape \(3,\), got \(2,\)"):
        bank.locate(np.zeros(2))
    assert np.all(bank.predict(np.zeros(3), np.zeros(2)) == 0)  # no field yet: zero


class DirectBank:
    """The normal equations of every field written out, one field at a time, with no shortcut:
    ``R_k <- lambda_k R_k + omega w_k phi phi^T``, ``r_k`` alike, ``theta_k`` by ``numpy.linalg.solve``."""

    def __init__(self, widths, n_ctx, lam, rho, w_act, w_upd, w_gen):
        self.D = 1 / np.asarray(widths, float) ** 2
        self.m, self.lam, self.rho, self.w_act, self.w_upd, self.w_gen = n_ctx, lam, rho, w_act, w_upd, w_gen
        self.c, self.R, self.r, self.th0, self.th = [], [], [], [], []

    def w(self, z):
        return np.array([np.exp(-0.5 * (z - c) @ (self.D * (z - c))) for c in self.c])

    def blend(self, z):
        w = self.w(z) if self.c else np.zeros(0)
        act = np.flatnonzero(w > self.w_act)
        wn = w[act] / w[act].sum()
        theta = sum(wk * self.th[k] for wk, k in zip(wn, act, strict=True))
        b = sum(wk * self.th[k].T @ np.r_[np.zeros(self.m), z - self.c[k], 1] for wk, k in zip(wn, act, strict=True))
        return w, act, theta, b

    def step(self, z, s, y, omega):
        if not self.c or self.w(z).max() < self.w_gen:
            _, act, theta, b = self.blend(z) if self.c else (None, [], None, None)
            n_out = len(y)
            th0 = np.zeros((self.m + len(z) + 1, n_out)) if len(act) == 0 else np.vstack([theta[:-1], b])
            self.c.append(z.copy())
            self.R.append(np.zeros((len(th0), len(th0))))
            self.r.append(np.zeros_like(th0))
            self.th0.append(th0)
            self.th.append(th0.copy())
        w = self.w(z)
        for k in np.flatnonzero(w > self.w_upd):
            phi = np.r_[s, z - self.c[k], 1.0]
            lam_k = 1 - (1 - self.lam) * w[k]
            self.R[k] = lam_k * self.R[k] + omega * w[k] * np.outer(phi, phi)
            self.r[k] = lam_k * self.r[k] + omega * w[k] * np.outer(phi, y)
            A = self.R[k] + self.rho * np.eye(len(phi))
            self.th[k] = np.linalg.solve(A, self.r[k] + self.rho * self.th0[k])


def test_fast_path_matches_the_direct_normal_equations():
    """2000 random updates of a 7-DoF-sized bank (z 14-D, context 3, output 7) with strong
    forgetting (lambda = 0.99) and allocation along a drifting input: every field's R, r,
    theta, the active set, the activations and the blended model agree with
    :class:`DirectBank`. Tolerance: 1e-9 relative to the largest entry (the direct solve and a
    Cholesky solve of systems with condition numbers up to ~1e5 differ by ~1e-12)."""
    rng = np.random.default_rng(11)
    widths = np.r_[np.full(7, 0.3), np.full(7, 1.0)]
    hyper = dict(w_gen=0.3, w_active=1e-3, w_update=1e-2)
    bank = ReceptiveFields(widths, 3, 7, forgetting=0.99, ridge=1e-2, capacity=4, **hyper)
    ref = DirectBank(widths, 3, 0.99, 1e-2, 1e-3, 1e-2, 0.3)
    z = np.zeros(14)
    worst = 0.0
    for t in range(2000):
        z = z + 0.05 * widths * rng.standard_normal(14)  # a random walk: fields keep being allocated
        s, y, omega = rng.standard_normal(3), rng.standard_normal(7), rng.uniform(0, 2)
        loc = bank.locate(z)
        ref.step(z, s, y, omega)
        bank.update(loc, s, y, omega)
        if t % 50 == 0 or t > 1990:
            w, act, theta, b = ref.blend(z + 0.01 * widths)
            got = bank.locate(z + 0.01 * widths, allocate=False)
            assert got.idx.tolist() == act.tolist(), t
            np.testing.assert_allclose(got.w, w[act], rtol=1e-12)
            for name, a, e in (("A", got.A, theta[:3].T), ("b", got.b, b)):
                np.testing.assert_allclose(a, e, rtol=0, atol=1e-9 * (1 + np.abs(e).max()), err_msg=f"{name} {t=}")
    assert bank.n_fields_ == len(ref.c) > 20, "the walk must allocate many fields"
    for k in range(bank.n_fields_):
        for name, a, e in (
            ("R", bank._R_[k], ref.R[k]),
            ("r", bank._r_[k], ref.r[k]),
            ("theta", bank.theta_[k], ref.th[k]),
        ):
            scale = 1 + np.abs(e).max()
            worst = max(worst, np.abs(a - e).max() / scale)
            np.testing.assert_allclose(a, e, rtol=0, atol=1e-9 * scale, err_msg=f"{name} of field {k}")
    assert worst < 1e-9


def test_zero_ridge_singular_fields_fall_back_to_least_squares():
    bank = _bank(ridge=0.0, forgetting=1.0)
    loc = bank.locate(np.zeros(3))
    s, y = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    bank.update(loc, s, y, 1.0)  # one sample: R = phi phi^T has rank one
    phi = np.r_[s, np.zeros(3), 1.0]
    expect = np.linalg.lstsq(np.outer(phi, phi), np.outer(phi, y), rcond=None)[0]
    np.testing.assert_allclose(bank.theta_[0], expect, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bank.predict(np.zeros(3), s), y, rtol=1e-10)  # the minimum-norm fit is exact


def test_compiled_and_numpy_paths_agree(path):
    """The same 500 samples through both paths: predictions equal to rounding (1e-10)."""
    if path != "compiled":
        pytest.skip("runs once, from the compiled parametrisation")

    def run(kernels):
        fields_mod._KERNELS = kernels
        rng = np.random.default_rng(5)
        bank = _bank(forgetting=0.995)
        for _ in range(500):
            z = rng.normal(0, 0.3, 3)
            bank.update(bank.locate(z), rng.standard_normal(2), rng.standard_normal(2), rng.uniform(0, 1))
        probes = rng.normal(0, 0.3, (50, 3))
        return bank, np.array([bank.predict(z, np.ones(2)) for z in probes])

    compiled = fields_mod._KERNELS
    a, pa = run(compiled)
    b, pb = run(False)
    fields_mod._KERNELS = compiled
    assert a.n_fields_ == b.n_fields_
    np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-10 * (1 + np.abs(pb).max()))


def test_the_support_of_a_location_is_its_largest_activation():
    """``Local.support`` is max_k w_k over the active fields (both paths), 0 where none is active."""
    rng = np.random.default_rng(2)
    bank = _bank()
    for _ in range(60):
        bank.update(bank.locate(rng.normal(0, 0.3, 3)), rng.standard_normal(2), rng.standard_normal(2))
    for z in rng.normal(0, 0.4, (40, 3)):
        loc = bank.locate(z, allocate=False)
        w = bank.activations(z)
        assert loc.support == (loc.w.max() if len(loc.w) else 0.0)
        # activations() sums (z - c)^T D (z - c) in another order: equal to rounding
        assert abs(loc.support - (w.max() if w.max() > bank.w_active else 0.0)) <= 1e-14
    assert bank.locate(np.full(3, 50.0), allocate=False).support == 0.0


def test_nbytes_counts_the_learned_arrays_of_the_allocated_fields():
    """nbytes equals the size of the saved state's per-field arrays (an independent count)."""
    rng = np.random.default_rng(6)
    bank = _bank()
    for _ in range(30):
        bank.update(bank.locate(rng.normal(0, 0.5, 3)), rng.standard_normal(2), rng.standard_normal(2))
    state = bank.state()
    per_field = sum(state[f"rf_{k}"].nbytes for k in bank.STATE)
    assert bank.n_fields_ > 3 and bank.nbytes == per_field
