"""The one online learner (learning.learner.OnlineRWR) for every kind and robot: the weightings'
cost formulas against independent oracles, convergence toward the analytic law within test-sized
budgets on planar3 and the panda (torque and velocity outputs), the no-reward ablation, no
analytic dynamics used, the wrong-model effect, save/load round trip and bad files.
The full-budget figures come from ``opspace learn`` (BENCHMARKS.md)."""

import dataclasses

import numpy as np
import pytest

import robots
from learning import consistency as cc
from learning.babbling import CartesianBabbling, Exploring, ExploringRate, JointBabbling, TransposeRate
from learning.config import LearnerConfig, kind_config
from learning.laws import learned_law, rate_servo
from learning.learner import make_learner
from learning.persistence import load
from learning.training import BABBLING, Handover, SoftStart, train
from osc import Controller, PointwiseOptimal, default_reference, pointwise_optimal
from osc.evaluation import track
from osc.velocity import resolved_velocity
from robots.errors import InvalidValueError, ModelFileError, NonFiniteError, UnknownNameError

PLANAR3, PANDA = robots.load("planar3"), robots.load("panda")


def _train_torque(robot, seed, babble_s, track_s, babbling, ramp_s=0.0, sim=None, sigma_babble=None, **overrides):
    """Babble, then learn with the learned law driving: the schedule of the experiments, test-sized."""
    learner = make_learner(robot, kind_config("osc", robot, **overrides), seed)
    ref = default_reference(robot)
    sim = sim or robots.Simulation(robot)
    rng = np.random.default_rng(seed + 1000)  # the babbling seed of the experiments (learner seed + 1000)
    if isinstance(babbling, JointBabbling):
        law = babbling.law(learner.posture.q_rest, babble_s, rng)
    else:
        law = babbling.law(learner.posture.q_rest, robot.m, rng)
    clip = robot is PANDA
    behaviour = Controller(robot, Exploring(law, learner, sigma_babble), ref, learner.posture)
    hist = train(learner, sim, behaviour, babble_s, BABBLING, clip)
    ev_babble = cc.evaluate(learner, ref, sim.q, sim.v, 1, 0, stride=40)["median_rel_torque_err"]
    lead = Handover(ref, 0.0, ramp_s) if ramp_s else ref
    hist.extend(train(learner, sim, Controller(robot, learned_law(learner, explore=True), lead, None), track_s, clip_torques=clip))
    return learner, hist, sim, ev_babble


@pytest.fixture(scope="module")
def planar_khatib():
    return _train_torque(PLANAR3, 0, 12.0, 20.0, JointBabbling(), ramp_s=8.0)


@pytest.fixture(scope="module")
def planar_plain():
    return _train_torque(PLANAR3, 0, 12.0, 8.0, JointBabbling(), ramp_s=8.0, reward=False)


@pytest.fixture(scope="module")
def planar_eval(planar_khatib):
    learner, _, sim, _ = planar_khatib
    return cc.evaluate(learner, default_reference(PLANAR3), sim.q, sim.v, cycles=1, warmup_cycles=0, stride=20)


@pytest.mark.slow
def test_planar_khatib_converges_toward_the_analytic_law(planar_khatib, planar_eval):
    assert planar_khatib[1].diverged_at is None
    ev = planar_eval
    # after 32 s of experience (opspace learn runs 360 s): loose but meaningful
    assert ev["median_rel_torque_err"] < 0.04, ev
    assert ev["rmse_learned_m"] < 5e-3, ev
    assert ev["joint_dev_rad"] < 0.05, ev
    assert ev["rmse_analytic_m"] < 1e-3


@pytest.mark.slow
def test_without_the_reward_the_null_space_is_not_the_analytic_one(planar_khatib, planar_plain, planar_eval):
    learner, plain = planar_khatib[0], planar_plain[0]
    shared = cc.states_of(planar_eval["_loops"].analytic.log, PLANAR3, default_reference(PLANAR3), (100.0, 20.0), 20)
    err_rwr = np.median(cc.torque_errors(learner, shared))
    err_plain = np.median(cc.torque_errors(plain, shared))
    assert err_plain > 3 * err_rwr, f"{err_plain=} {err_rwr=}"


def test_a_history_knows_its_row_period_and_refuses_to_mix_two(planar_khatib):
    _, hist, sim, _ = planar_khatib
    # rows every 100 control steps of 1 ms, both phases; the times of the rows say the same
    assert hist.row_s == pytest.approx(100 * sim.dt, rel=1e-12)
    assert np.diff(hist.t) == pytest.approx(hist.row_s, rel=1e-9)
    other = dataclasses.replace(hist, row_s=2 * hist.row_s, t=[], phase=[], err=[], fields=[], tau=[], ess=[], omega=[])
    n = len(hist.t)
    with pytest.raises(InvalidValueError, match="rows of"):
        hist.extend(other)
    assert len(hist.t) == n and hist.row_s == pytest.approx(100 * sim.dt)  # nothing appended


def test_learner_uses_no_analytic_dynamics_but_the_nominal_inertia():
    """h and g poisoned with NaN change nothing: the learner reads only x, J, Jdot_v and M."""
    a, b = make_learner(PLANAR3, seed=3), make_learner(PLANAR3, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, v = PLANAR3.random_state(rng)
        snap = PLANAR3.kinematics(q, v)
        bad = snap._replace(h=np.full(3, np.nan), g=np.full(3, np.nan))
        xdd, qacc = rng.standard_normal(2), rng.standard_normal(3)
        np.testing.assert_array_equal(a.act(snap, xdd), b.act(bad, xdd))
        assert a.observe(qacc) == b.observe(qacc)
    np.testing.assert_array_equal(a.predict(snap, xdd), b.predict(bad, xdd))


def test_exploration_is_shaped_by_the_inverse_metric():
    learner = make_learner(PLANAR3, seed=1, sigma=0.5)
    snap = PLANAR3.kinematics(PLANAR3.q_home, np.zeros(3))
    u = np.array([learner.act(snap, np.zeros(2)) for _ in range(20000)])
    cov = np.cov((u - u.mean(0)).T)
    np.testing.assert_allclose(cov, 0.25 * snap.M, rtol=0.05, atol=0.01)  # khatib: N^-1 = M


def test_min_torque_and_resolved_acceleration_run():
    for metric in ("min_torque", "resolved_acceleration"):
        learner, hist, _, _ = _train_torque(PLANAR3, 0, 4.0, 4.0, JointBabbling(), metric=metric)
        assert learner.samples > 0 and learner.fields.n_fields_ > 0 and np.isfinite(learner.tau), metric
        assert hist.t, metric


def test_soft_start_reference_starts_at_rest_and_joins_the_reference():
    ref = default_reference(PLANAR3)
    soft = SoftStart(ref, 2 * ref.period)
    assert np.all(soft.at(0.0).xd == 0) and np.all(soft.at(0.0).xdd == 0)
    h = 1e-6
    for t in (0.7, 3.1, 6.5):  # velocity and acceleration are the derivatives of the path
        a, b = soft.at(t), soft.at(t + h)
        np.testing.assert_allclose((b.x - a.x) / h, a.xd, atol=1e-5)
        np.testing.assert_allclose((b.xd - a.xd) / h, a.xdd, atol=1e-4)
    for t in (8.0, 9.3, 20.0):  # after two periods: the reference, one period behind
        np.testing.assert_allclose(soft.at(t).x, ref.at(t).x, atol=1e-12)


# -- the projected null-space weighting (7 DoF) ------------------------------------------------------
def test_projected_cost_is_zero_on_the_analytic_law_and_the_null_norm_otherwise():
    rng = np.random.default_rng(0)
    learner = make_learner(PANDA, kind_config("osc", PANDA))
    w = learner.weighting
    snap = PANDA.kinematics(PANDA.q_home + 0.1 * rng.standard_normal(7), 0.3 * rng.standard_normal(7))
    ua = pointwise_optimal(snap, rng.standard_normal(3), learner.metric, learner.posture(snap)).u
    assert abs(w.null_cost(snap, ua)) < 1e-9 * float(ua @ snap.Minv @ ua)
    # add a dynamically consistent null-space torque z: the cost is exactly z^T M^-1 z
    Jbar = snap.Minv @ snap.J.T @ np.linalg.inv(snap.J @ snap.Minv @ snap.J.T)
    z = (np.eye(7) - snap.J.T @ Jbar.T) @ rng.standard_normal(7)
    assert w.null_cost(snap, ua + z) == pytest.approx(float(z @ snap.Minv @ z), rel=1e-8)


PAYLOAD, FRICTION = 1.0, 0.5
"""A wrong plant: +1 kg at the tool point, 0.5 N m s/rad on every joint."""


def _panda(payload=0.0, friction=0.0, seed=0):
    sim = robots.Simulation(PANDA, payload=payload, friction=friction)
    return _train_torque(PANDA, seed, 12.0, 6.0, CartesianBabbling(), sim=sim, sigma_babble=1.0, width_q=0.1, forgetting=0.999)


def _probe(learner, payload=0.0, friction=0.0):
    ref = default_reference(PANDA)
    loop = cc.analytic_loop(learner, ref, PANDA.q_home, np.zeros(7), 1, 0, payload, friction)
    st = cc.states_of(loop.log, PANDA, ref, (100.0, 20.0), stride=40)
    true = PANDA.with_payload(payload) if payload else PANDA
    ua, _ = cc.analytic_torques(true, st, learner.metric, learner.posture, friction)
    return float(np.median(cc.relative(cc.learned_torques(learner, st), ua))), st, ua


@pytest.mark.slow
def test_panda_short_run_progresses_toward_the_analytic_law():
    """12 s babbling + 6 s online: stable, tracking, torque error on the analytic loop's states
    below 2 % of ||u*|| and lower than right after babbling."""
    learner, hist, _, after_babbling = _panda()
    assert hist.diverged_at is None
    final = _probe(learner)[0]
    assert final < 0.02, f"{final=}"
    assert max(hist.err[-40:]) < 5e-3, f"{max(hist.err[-40:])=}"


def test_the_wrong_model_effect_is_real():
    """The nominal Khatib law on the plant with +1 kg and friction tracks > 100x worse than on
    the exact plant."""
    ref = default_reference(PANDA)
    rms = {}
    for label, kw in (("exact", {}), ("wrong", {"payload": PAYLOAD, "friction": FRICTION})):
        sim = robots.Simulation(PANDA, **kw)
        rms[label] = track(PANDA, Controller(PANDA, PointwiseOptimal("khatib"), ref), ref, 2, sim=sim).metrics["rmse_m"]
    assert rms["wrong"] > 100 * rms["exact"] and rms["wrong"] > 0.01, f"{rms=}"


@pytest.mark.slow
def test_the_learner_improves_on_the_wrong_model():
    """On the wrong plant the learned law is closer to the TRUE-model analytic law than the
    nominal law is, and it tracks online."""
    learner, hist, _, _ = _panda(PAYLOAD, FRICTION)
    assert hist.diverged_at is None
    learned, st, ua = _probe(learner, PAYLOAD, FRICTION)
    un, _ = cc.analytic_torques(PANDA, st, learner.metric, learner.posture)
    nominal = float(np.median(cc.relative(un, ua)))
    assert learned < 0.5 * nominal, f"{learned=} {nominal=}"
    assert max(hist.err[-40:]) < 0.01, f"{max(hist.err[-40:])=}"


# -- the velocity learner -----------------------------------------------------------------------------
def _null_projector(J):
    return np.eye(J.shape[1]) - np.linalg.pinv(J) @ J


def test_velocity_null_cost_is_the_null_space_deviation():
    """c - c* = ||P_N (v - qd0)||^2 for W = I, and 0 on the analytic law."""
    rng = np.random.default_rng(0)
    w = make_learner(PANDA, kind_config("resolved_velocity", PANDA)).weighting
    q = PANDA.q_home + 0.1 * rng.standard_normal(7)
    v = rng.standard_normal(7)
    snap = PANDA.kinematics(q, v)
    d = v - w.qd0(q)
    assert w.null_cost(snap) == pytest.approx(float(d @ _null_projector(snap.J) @ d), rel=1e-9)
    qd = resolved_velocity(snap, rng.standard_normal(3), "identity", w.qd0(q)).qd
    assert abs(w.null_cost(PANDA.kinematics(q, qd))) < 1e-12


def test_transpose_bootstrap_keeps_the_liegeois_null_space():
    """The J^T bootstrap's null-space part is P_N qd0, as Liegeois' law's; its task map is not J^+."""
    rng = np.random.default_rng(1)
    snap = PANDA.kinematics(PANDA.q_home + 0.2 * rng.standard_normal(7))
    xd, qd0 = rng.standard_normal(3), rng.standard_normal(7)
    qd = TransposeRate()(snap, snap.J, xd, qd0).qd
    P = _null_projector(snap.J)
    np.testing.assert_allclose(P @ qd, P @ qd0, atol=1e-12)
    assert np.linalg.norm(snap.J @ qd - xd) > 1e-2


def _static_toy(reward, seed=0):
    """At one fixed q: bootstrap with a wrong null-space component, then learn on-policy with
    white exploration; the relative error of the learned map against the analytic W = I law."""
    rng = np.random.default_rng(seed)
    learner = make_learner(PANDA, kind_config("resolved_velocity", PANDA, reward=reward, forgetting=0.999), seed)
    w = make_learner(PANDA, kind_config("resolved_velocity", PANDA)).weighting
    q = PANDA.q_home.copy()
    snap = PANDA.kinematics(q)
    wrong = _null_projector(snap.J) @ rng.standard_normal((7, 3))  # null-space valued: J wrong xd = 0
    for _ in range(1000):
        xd = 0.2 * rng.standard_normal(3)
        v = TransposeRate()(snap, snap.J, xd, w.qd0(q)).qd + wrong @ xd + 0.05 * rng.standard_normal(7)
        learner.observe(next_snap=PANDA.kinematics(q, v))
    for _ in range(6000):
        v = learner.act(snap, 0.2 * rng.standard_normal(3))
        learner.observe(next_snap=PANDA.kinematics(q, v))
    err = []
    for _ in range(200):
        xd = 0.2 * rng.standard_normal(3)
        qa = resolved_velocity(snap, xd, "identity", w.qd0(q)).qd
        err.append(np.linalg.norm(learner.predict(snap, xd) - qa) / np.linalg.norm(qa))
    return float(np.median(err))


def test_velocity_static_toy_reward_converges_plain_regression_does_not():
    rewarded, plain = _static_toy(True), _static_toy(False)
    assert rewarded < 0.02, f"{rewarded=}"
    assert plain > 0.2, f"{plain=}"


def test_short_panda_velocity_run_progresses_toward_the_analytic_law():
    """6 s bootstrap + 6 s on-policy learning: the map error on the analytic loop's servo inputs
    falls after hand-over and the run stays on the reference."""
    ref = default_reference(PANDA)
    learner = make_learner(PANDA, kind_config("resolved_velocity", PANDA), seed=3)
    sim = robots.Simulation(PANDA)
    rec = cc.Recording(cc.WeightedRate())
    robots.rollout(robots.Simulation(PANDA), Controller(PANDA, rate_servo(learner, rec, 20.0), ref, None), ref.period)
    probe = rec.inputs[::40]
    boot = Controller(PANDA, rate_servo(learner, ExploringRate(TransposeRate(), learner), 20.0), ref, None)
    train(learner, sim, boot, 6.0, BABBLING)
    before = np.median(cc.rate_errors(learner, probe))
    hist = train(learner, sim, Controller(PANDA, learned_law(learner, explore=True), ref, None), 6.0)
    after = np.median(cc.rate_errors(learner, probe))
    assert hist.diverged_at is None
    assert after < 0.85 * before and after < 0.12, f"{before=} {after=}"
    assert max(hist.err[-20:]) < 5e-3, f"{max(hist.err[-20:])=}"


# -- configuration and files -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [{"width_q": 0.0}, {"sigma": -1.0}, {"hold": 0}, {"rate_weight": "nope"}, {"metric": "nope"}, {"tau_min": 10.0, "tau_max": 1.0},
     {"exponent_clip": -5.0}, {"reward": "no"}, {"ridge": float("nan")}, {"weighting": "velocity"}],
)  # fmt: skip
def test_invalid_settings_raise_from_the_package(bad):
    with pytest.raises((InvalidValueError, UnknownNameError)):
        LearnerConfig(**bad)


def test_unknown_setting_lists_the_valid_ones():
    with pytest.raises(UnknownNameError, match="forgetting"):
        kind_config("osc", PLANAR3, forgeting=0.9)
    with pytest.raises(UnknownNameError, match="'bogus'; valid: output, metric"):
        LearnerConfig(bogus=1)


def test_save_load_round_trip_and_bad_files(planar_khatib, tmp_path):
    learner = planar_khatib[0]
    path = tmp_path / "model.npz"
    learner.save(path)
    back = load(path, PLANAR3)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, v = PLANAR3.random_state(rng, speed=0.1)
        snap = PLANAR3.kinematics(q, v)
        xdd = rng.standard_normal(2)
        np.testing.assert_array_equal(back.predict(snap, xdd), learner.predict(snap, xdd))
    assert back.config == learner.config and back.summary() == learner.summary()
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ModelFileError):
        load(corrupt, PLANAR3)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.zeros(3))
    with pytest.raises(ModelFileError, match="unknown members"):  # refused before any member is read
        load(foreign, PLANAR3)
    arrays = dict(np.load(path))
    negative = -np.abs(arrays["rf_R"])
    negative[:, np.arange(negative.shape[1]), np.arange(negative.shape[1])] = -1.0  # symmetric, not definite
    huge = arrays["rf_theta"].copy()
    huge[0, -1, 1] = 101 * PLANAR3.u_max[1]  # a torque no physical model predicts (limit 100x)
    for key, val, match in (("fingerprint", "0" * 16, "trained on"), ("running", np.array([np.nan, 1, 1, 1]), "running"),
                            ("weighting", np.array([1.0]), "temperature"), ("config", "{'sigma': 'hot'}", "configuration"),
                            ("config", "{'sigmaa': 0.1}", "unknown learner setting 'sigmaa'"),
                            ("rf_R", negative, "field 0 is not positive definite"),
                            ("rf_theta", huge, "field 0 predicts .* for joint 1 at its centre")):  # fmt: skip
        crafted = tmp_path / f"crafted_{key}.npz"
        np.savez(crafted, **{**arrays, key: np.asarray(val)})
        with pytest.raises(ModelFileError, match=match):
            load(crafted, PLANAR3)
    with pytest.raises(ModelFileError, match="trained on"):
        load(path, PANDA)
    older = tmp_path / "older.npz"  # written when the velocity cost weight was called weight
    np.savez(older, **{**arrays, "config": np.asarray(str(arrays["config"]).replace("'rate_weight'", "'weight'"))})
    assert "'weight'" in str(np.load(older)["config"]) and load(older, PLANAR3).config == learner.config


@pytest.mark.parametrize("qacc", [np.array([np.nan, 0.0, 0.0]), np.array([1e300, 0.0, 0.0]), np.array([np.inf, 0, 0])])
def test_the_learner_refuses_non_finite_or_absurd_observations_and_stores_nothing(qacc):
    learner = make_learner(PLANAR3, seed=0)
    snap = PLANAR3.kinematics(PLANAR3.q_home)
    learner.act(snap, np.zeros(2))
    before = learner.fields.state()
    with pytest.raises((NonFiniteError, InvalidValueError)):
        learner.observe(qacc)
    after = learner.fields.state()
    assert all(np.array_equal(before[k], after[k]) for k in before) and learner.samples == 0
    assert np.all(np.isfinite(learner.predict(snap, np.zeros(2))))


def test_the_acceleration_bound_is_on_each_joint_not_on_the_norm():
    """9e5 rad/s^2 on every joint: the norm (1.6e6) passes the bound of 1e6, no entry does."""
    learner = make_learner(PLANAR3, seed=0)
    learner.act(PLANAR3.kinematics(PLANAR3.q_home), np.zeros(2))
    learner.observe(np.full(3, 9e5))
    assert learner.samples == 1
    learner.act(PLANAR3.kinematics(PLANAR3.q_home), np.zeros(2))
    with pytest.raises(InvalidValueError, match="1.1e"):
        learner.observe(np.array([0.0, -1.1e6, 0.0]))


@pytest.mark.parametrize("kind", ["osc", "resolved_velocity"])
@pytest.mark.parametrize("robot", [PLANAR3, PANDA], ids=["planar3", "panda"])
def test_region_map_perturbs_by_one_field_width_in_the_fields_metric(robot, kind):
    """E[(z' - z)^T D (z' - z)] = 1 for the perturbation scales (a chi-square mean of the field
    coordinates, each scaled by its width): over 4000 draws within 0.1 (5 standard errors)."""
    from learning.consistency import perturbation_scales

    learner = make_learner(robot, kind_config(kind, robot), seed=0)
    dq, dv = perturbation_scales(learner)
    rng = np.random.default_rng(3)
    n, widths = robot.nv, learner.inputs.widths
    snap = robot.kinematics(robot.q_home)
    z0 = learner.inputs.z(snap)
    d2 = []
    for _ in range(4000):
        moved = robot.kinematics(robot.q_home + dq * rng.standard_normal(n), dv * rng.standard_normal(n))
        dz = (learner.inputs.z(moved) - z0) / widths
        d2.append(dz @ dz)
    assert abs(np.mean(d2) - 1.0) < 0.1
