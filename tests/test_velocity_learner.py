"""The learned resolved-velocity law qd = f(q, xd) (spec 4.8, check 18): the cost formula, a
static toy against the analytic W-weighted law (reward on converges, plain regression keeps a
wrong null space), and a short panda run that makes progress toward the analytic law."""

import numpy as np
import pytest

import robots
from learning.velocity import LearnedRate, TransposeRate, analytic_rate_controller, train_rate
from osc.references import default_reference
from osc.velocity import resolved_velocity
from robots.errors import InvalidValueError


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def _null_projector(J):
    return np.eye(J.shape[1]) - np.linalg.pinv(J) @ J


def test_null_cost_is_the_null_space_deviation(panda):
    """c - c* = ||P_N (v - qd0)||^2 for W = I (module docstring), and 0 on the analytic law."""
    rng = np.random.default_rng(0)
    learner = LearnedRate(panda)
    q = panda.q_home + 0.1 * rng.standard_normal(7)
    v = rng.standard_normal(7)
    snap = panda.kinematics(q, v)
    d = v - learner.qd0(q)
    P = _null_projector(snap.J)
    assert learner.null_cost(snap) == pytest.approx(float(d @ P @ d), rel=1e-9)
    qd = resolved_velocity(snap, rng.standard_normal(3), "identity", learner.qd0(q)).qd
    assert abs(learner.null_cost(panda.kinematics(q, qd))) < 1e-12


def test_transpose_bootstrap_keeps_the_liegeois_null_space(panda):
    """The J^T bootstrap's null-space part is P_N qd0, as Liegeois' law's; its task map is not J^+."""
    rng = np.random.default_rng(1)
    snap = panda.kinematics(panda.q_home + 0.2 * rng.standard_normal(7))
    xd, qd0 = rng.standard_normal(3), rng.standard_normal(7)
    qd = TransposeRate()(snap.J, xd, qd0)
    P = _null_projector(snap.J)
    np.testing.assert_allclose(P @ qd, P @ qd0, atol=1e-12)
    assert np.linalg.norm(snap.J @ qd - xd) > 1e-2


@pytest.mark.parametrize("bad", [{"width": 0.0}, {"sigma": -1.0}, {"hold": 0}, {"weight": "nope"}])
def test_invalid_settings_raise(panda, bad):
    with pytest.raises(Exception) as info:
        LearnedRate(panda, **bad)
    assert isinstance(info.value, (InvalidValueError, LookupError))


def _static_toy(panda, reward, seed=0):
    """At one fixed q: bootstrap with a wrong null-space component (a null-space-valued linear
    function of xd), then learn on-policy with white exploration; returns the relative error
    of the learned map against the analytic W = I law on random contexts."""
    rng = np.random.default_rng(seed)
    learner = LearnedRate(panda, seed=seed, reward=reward, forgetting=0.999)
    q = panda.q_home.copy()
    J = panda.kinematics(q).J
    P = _null_projector(J)
    wrong = P @ rng.standard_normal((7, 3))  # null-space valued: J wrong xd = 0
    boot = TransposeRate()
    for _ in range(1000):
        xd = 0.2 * rng.standard_normal(3)
        v = boot(J, xd, learner.qd0(q)) + wrong @ xd + 0.05 * rng.standard_normal(7)
        learner.observe(panda.kinematics(q, v))
    for _ in range(6000):
        xd = 0.2 * rng.standard_normal(3)
        v = learner.command(q, xd)
        learner.observe(panda.kinematics(q, v))
    snap = panda.kinematics(q)
    err = []
    for _ in range(200):
        xd = 0.2 * rng.standard_normal(3)
        qa = resolved_velocity(snap, xd, "identity", learner.qd0(q)).qd
        err.append(np.linalg.norm(learner.predict(q, xd) - qa) / np.linalg.norm(qa))
    return float(np.median(err))


def test_static_toy_reward_converges_plain_regression_does_not(panda):
    """Check 18 on a static toy: the rewarded learner reaches the analytic law (< 2 %); the
    same learner without reward keeps the bootstrap's wrong null space (> 20 %)."""
    rewarded = _static_toy(panda, reward=True)
    plain = _static_toy(panda, reward=False)
    assert rewarded < 0.02, f"{rewarded=}"
    assert plain > 0.2, f"{plain=}"


def test_short_panda_run_progresses_toward_the_analytic_law(panda):
    """6 s bootstrap + 6 s on-policy learning on the figure-eight: the map error against the
    analytic law (diagnostic only) keeps falling after hand-over, the run stays on the reference
    (the 5-minute figures are in BENCHMARKS.md)."""
    ref = default_reference(panda)
    learner = LearnedRate(panda, seed=3)
    sim = robots.Simulation(panda)
    hist, ctrl = train_rate(learner, sim, ref, 6.0, 6.0, every=500)
    assert hist.diverged_at is None
    rel, phase, err = np.array(hist.rel_err), np.array(hist.phase), np.array(hist.err)
    assert rel[phase == 1][-4:].mean() < 0.85 * rel[phase == 0][-4:].mean(), f"{rel=}"
    assert rel[phase == 1][-4:].mean() < 0.12, f"{rel=}"
    assert err[-4:].max() < 5e-3, f"{err=}"
    # the analytic comparator uses the learner's W, k0 and q_rest
    ana = analytic_rate_controller(learner, ref)
    assert ana.k0 == learner.config.k0 and np.array_equal(ana.q_rest, learner.q_rest)
