"""Support of a locally weighted prediction: the forgotten sample mass against its closed form,
activation and effective samples at a distance, thresholds, batch and single queries agree."""

import numpy as np
import pytest

from learning.fields import ReceptiveFields
from learning.support import field_mass, support, support_many
from robots.errors import InvalidValueError, ShapeError

WIDTHS = np.array([0.2, 0.2, 1.0])  # D = diag(25, 25, 1)


def _bank(**kw):
    return ReceptiveFields(widths=WIDTHS, n_ctx=2, n_out=1, **kw)


def _train(bank, z, n, weight, rng):
    """``n`` updates at input ``z`` with sample weight ``weight``."""
    for _ in range(n):
        local = bank.locate(z, allocate=False)
        s = rng.standard_normal(2)
        bank.update(local, s, np.array([s.sum()]), weight)


def test_empty_bank_has_no_support():
    bank = _bank()
    sup = support(bank, np.zeros(3))
    assert sup == (0.0, 0.0, 0, -1, False)
    assert support_many(bank, np.zeros((4, 3))).supported_fraction == 0.0


@pytest.mark.parametrize("offset", [0.0, 0.1])  # samples at the centre, and half a width away
def test_field_mass_is_the_forgotten_sum_of_weights(offset):
    lam, omega, n = 0.99, 0.7, 250
    bank = _bank(forgetting=lam)
    c = np.zeros(3)
    bank.locate(c)  # allocates the field at c
    z = np.array([offset, 0.0, 0.0])
    w = np.exp(-0.5 * 25 * offset**2)
    _train(bank, z, n, omega, np.random.default_rng(0))
    lam_k = 1 - (1 - lam) * w  # activation-scaled forgetting
    want = omega * w * (1 - lam_k**n) / (1 - lam_k)  # geometric sum of w * omega, forgotten at lam_k
    assert field_mass(bank)[0] == pytest.approx(want, rel=1e-12), f"{offset=}"


def test_support_at_a_distance_is_activation_times_mass():
    lam, n = 0.999, 400
    bank = _bank(forgetting=lam)
    bank.locate(np.zeros(3))
    _train(bank, np.zeros(3), n, 1.0, np.random.default_rng(1))
    m0 = (1 - lam**n) / (1 - lam)  # 329.8 samples
    mass = field_mass(bank)
    for d in (0.0, 0.1, 0.2, 0.35):
        z = np.array([0.0, d, 0.0])
        w = np.exp(-0.5 * 25 * d**2)
        sup = support(bank, z, mass=mass)
        assert sup.w_max == pytest.approx(w, rel=1e-14) and sup.field == 0
        assert sup.n_eff == pytest.approx(w * m0, rel=1e-12), f"{d=}"
        assert sup.supported == (w >= bank.w_gen and w * m0 >= bank.n_features), f"{d=}"
    # 0.35 m at width 0.2: w = 0.216 < w_gen = 0.3, so unsupported however many samples
    assert not support(bank, np.array([0.0, 0.35, 0.0])).supported
    assert support(bank, np.array([0.0, 0.35, 0.0]), w_min=0.2).supported


def test_few_samples_are_not_enough():
    bank = _bank()
    bank.locate(np.zeros(3))
    _train(bank, np.zeros(3), 3, 1.0, np.random.default_rng(2))  # mass 1 + 0.999 + 0.999^2 < n_features = 6
    sup = support(bank, np.zeros(3))
    assert sup.w_max == 1.0 and sup.n_eff == pytest.approx(1 + 0.999 + 0.999**2, rel=1e-12) and not sup.supported
    assert support(bank, np.zeros(3), n_min=2.0).supported


def test_n_eff_sums_over_the_active_fields_and_batches_agree():
    bank = _bank(forgetting=0.995)
    rng = np.random.default_rng(3)
    centres = [np.zeros(3), np.array([0.4, 0.0, 0.0]), np.array([0.0, 0.0, 2.0])]
    for c in centres:
        assert bank.locate(c).allocated
        _train(bank, c, 50 + 100 * len(bank.centres_), 1.0, rng)
    mass = field_mass(bank)
    Z = rng.normal(0.0, [0.3, 0.3, 1.5], (60, 3))
    many = support_many(bank, Z, mass=mass)
    for z, *row in zip(Z, *many, strict=True):
        one = support(bank, z)
        assert tuple(row) == tuple(one)
        w = bank.activations(z)
        act = w > bank.w_active
        assert one.n_eff == pytest.approx(w[act] @ mass[act], rel=1e-14)
        assert one.n_active == act.sum() and one.w_max == w.max()
    assert 0.0 < many.supported_fraction < 1.0
    assert many.supported_fraction == pytest.approx(np.mean(many.supported))


def test_bad_arguments():
    bank = _bank()
    bank.locate(np.zeros(3))
    with pytest.raises(ShapeError, match="z"):
        support(bank, np.zeros(2))
    with pytest.raises(ShapeError, match="Z"):
        support_many(bank, np.zeros(3))
    with pytest.raises(InvalidValueError, match="w_min"):
        support(bank, np.zeros(3), w_min=0.0)
    with pytest.raises(InvalidValueError, match="n_min"):
        support(bank, np.zeros(3), n_min=-1.0)
    with pytest.raises(ShapeError, match="mass"):
        support(bank, np.zeros(3), mass=np.zeros(2))
