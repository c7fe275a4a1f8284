"""The online learner on planar3: convergence toward the analytic law within a test-sized
budget, the no-reward ablation, no analytic dynamics used, save/load round trip."""

import numpy as np
import pytest

import robots
from learning import consistency as cc
from learning.learner import LearnedOSC, SoftStart, train
from osc.references import default_reference
from robots.errors import ModelFileError

BABBLE_S, TRACK_S = 12.0, 20.0
"""Test-sized budget (spec 5.2 uses 60 s + 300 s; ``opspace learn`` runs that)."""


@pytest.fixture(scope="module")
def planar3():
    return robots.load("planar3")


def _trained(robot, seed=0, track_s=TRACK_S, **kw):
    ref = default_reference(robot)
    learner = LearnedOSC(robot, seed=seed, reference=ref, **kw)
    sim = robots.Simulation(robot)
    hist = train(learner, sim, ref, BABBLE_S, track_s, seed=seed + 100)
    return learner, hist, sim.q, sim.v


@pytest.fixture(scope="module")
def khatib(planar3):
    return _trained(planar3, metric="khatib")


@pytest.fixture(scope="module")
def khatib_plain(planar3):
    return _trained(planar3, metric="khatib", reward=False, track_s=8.0)


@pytest.fixture(scope="module")
def khatib_eval(khatib):
    learner, _, q, v = khatib
    return cc.evaluate(learner, learner.reference, q, v, cycles=1, warmup_cycles=0, stride=20)


@pytest.mark.slow
def test_learned_khatib_converges_toward_the_analytic_law(khatib, khatib_eval):
    assert khatib[1].diverged_at is None
    ev = khatib_eval
    # after 32 s of experience (the full budget of spec 5.2 is 360 s): loose but meaningful
    assert ev["median_rel_torque_err"] < 0.04, ev
    assert ev["rmse_learned_m"] < 5e-3, ev
    assert ev["joint_dev_rad"] < 0.05, ev
    assert ev["rmse_analytic_m"] < 1e-3


@pytest.mark.slow
def test_without_the_reward_the_null_space_is_not_the_analytic_one(planar3, khatib, khatib_plain, khatib_eval):
    learner, plain = khatib[0], khatib_plain[0]
    loops = khatib_eval["_loops"]
    shared = cc.states_of(loops.analytic.log, planar3, learner.reference, learner.gains, stride=20)
    err_rwr = np.median(cc.torque_errors(learner, shared))
    err_plain = np.median(cc.torque_errors(plain, shared))
    assert err_plain > 3 * err_rwr, f"{err_plain=} {err_rwr=}"


def test_learner_uses_no_analytic_dynamics_but_the_nominal_inertia(planar3):
    """h and g poisoned with NaN change nothing: the learner reads only x, J, Jdot_v and M."""
    ref = default_reference(planar3)
    a = LearnedOSC(planar3, seed=3, reference=ref)
    b = LearnedOSC(planar3, seed=3, reference=ref)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, v = planar3.random_state(rng)
        snap = planar3.kinematics(q, v)
        bad = snap._replace(h=np.full(3, np.nan), g=np.full(3, np.nan))
        xdd = rng.standard_normal(2)
        qacc = rng.standard_normal(3)
        ua, ub = a.command(snap, xdd), b.command(bad, xdd)
        np.testing.assert_array_equal(ua, ub)
        assert a.observe(qacc) == b.observe(qacc)
    np.testing.assert_array_equal(a.predict(snap, xdd), b.predict(bad, xdd))


def test_exploration_is_shaped_by_the_inverse_metric(planar3):
    learner = LearnedOSC(planar3, seed=1, sigma=0.5)
    snap = planar3.kinematics(planar3.q_home, np.zeros(3))
    u = np.array([learner.command(snap, np.zeros(2)) for _ in range(20000)])  # mean: 0 (no fields yet... or blend)
    cov = np.cov((u - u.mean(0)).T)
    np.testing.assert_allclose(cov, 0.25 * snap.M, rtol=0.05, atol=0.01)  # khatib: N^-1 = M


def test_min_torque_and_resolved_acceleration_run(planar3):
    for metric in ("min_torque", "resolved_acceleration"):
        ref = default_reference(planar3)
        learner = LearnedOSC(planar3, metric=metric, seed=0, reference=ref)
        hist = train(learner, robots.Simulation(planar3), ref, 4.0, 4.0, seed=1)
        assert learner.samples > 0 and learner.fields.n_fields_ > 0
        assert np.isfinite(learner.tau), metric
        assert hist.t, metric


def test_save_load_round_trip_and_bad_files(planar3, khatib, tmp_path):
    learner = khatib[0]
    path = tmp_path / "model.npz"
    learner.save(path)
    back = LearnedOSC.load(path, planar3, reference=learner.reference)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, v = planar3.random_state(rng, speed=0.1)
        snap = planar3.kinematics(q, v)
        xdd = rng.standard_normal(2)
        np.testing.assert_array_equal(back.predict(snap, xdd), learner.predict(snap, xdd))
    assert back.config.metric == learner.config.metric
    assert back.summary() == learner.summary()
    np.testing.assert_array_equal(back(0.3, q, v), learner(0.3, q, v))
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ModelFileError):
        LearnedOSC.load(corrupt, planar3)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.zeros(3))
    with pytest.raises(ModelFileError, match="missing"):
        LearnedOSC.load(foreign, planar3)
    arrays = dict(np.load(path))
    arrays["robot"] = np.array("panda")
    other = tmp_path / "other.npz"
    np.savez(other, **arrays)
    with pytest.raises(ModelFileError, match="planar3"):
        LearnedOSC.load(other, planar3)


def test_soft_start_reference_starts_at_rest_and_joins_the_reference(planar3):
    ref = default_reference(planar3)
    soft = SoftStart(ref, 2 * ref.period)
    assert np.all(soft.at(0.0).xd == 0) and np.all(soft.at(0.0).xdd == 0)
    h = 1e-6
    for t in (0.7, 3.1, 6.5):  # velocity and acceleration are the derivatives of the path
        a, b = soft.at(t), soft.at(t + h)
        np.testing.assert_allclose((b.x - a.x) / h, a.xd, atol=1e-5)
        np.testing.assert_allclose((b.xd - a.xd) / h, a.xdd, atol=1e-4)
    for t in (8.0, 9.3, 20.0):  # after two periods: the reference, one period behind
        np.testing.assert_allclose(soft.at(t).x, ref.at(t).x, atol=1e-12)
        np.testing.assert_allclose(soft.at(t).xd, ref.at(t).xd, atol=1e-12)
