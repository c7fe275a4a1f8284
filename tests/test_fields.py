"""Receptive fields: activations, allocation, blending, local fits, active-only updates, persistence."""

import numpy as np
import pytest

from learning.fields import ReceptiveFields
from robots.errors import InvalidValueError, ModelFileError, ShapeError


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
