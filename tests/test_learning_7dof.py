"""Operational-space learning on the 7-DoF panda (spec 4.4-4.7, 11; issue 6): the projected
null-space cost, a short run that makes progress toward the analytic law, and the wrong-model
effect (real, and the learner improves on it). Test-sized budgets; the full figures come from
``bench/learning_7dof.py`` (BENCHMARKS.md "Learning at 7 DoF")."""

import numpy as np
import pytest

import robots
from learning import consistency as cc
from learning.experiments7 import TrueModelController, _recovery, _true_torques
from learning.panda import CartesianBabbling, ProjectedOSC, train_osc
from osc.evaluation import track
from osc.laws import pointwise_optimal
from osc.references import default_reference
from robots.errors import InvalidValueError

BABBLE_S, TRACK_S = 12.0, 6.0
"""Test-sized budget (the bench runs 60 s + 9-19 min)."""
PAYLOAD, FRICTION = 1.0, 0.5
"""The wrong plant of issue 6, item 4: +1 kg at the tool point, 0.5 N m s/rad on every joint."""


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


@pytest.fixture(scope="module")
def ref(panda):
    return default_reference(panda)


def test_null_cost_is_zero_on_the_analytic_law_and_the_null_norm_otherwise(panda):
    rng = np.random.default_rng(0)
    learner = ProjectedOSC(panda, metric="khatib")
    snap = panda.kinematics(panda.q_home + 0.1 * rng.standard_normal(7), 0.3 * rng.standard_normal(7))
    u1 = learner.posture(snap)
    ua = pointwise_optimal(snap, rng.standard_normal(3), learner.metric, u1).u
    assert abs(learner.null_cost(snap, ua)) < 1e-9 * float(ua @ snap.Minv @ ua)
    # add a dynamically consistent null-space torque z: the cost is exactly z^T M^-1 z
    Jbar = snap.Minv @ snap.J.T @ np.linalg.inv(snap.J @ snap.Minv @ snap.J.T)
    z = (np.eye(7) - snap.J.T @ Jbar.T) @ rng.standard_normal(7)
    assert learner.null_cost(snap, ua + z) == pytest.approx(float(z @ snap.Minv @ z), rel=1e-8)


def test_invalid_tau_raises(panda):
    with pytest.raises(InvalidValueError):
        ProjectedOSC(panda, tau_sigma2=0.0)


def test_true_model_controller_without_mismatch_is_the_nominal_law(panda, ref):
    learner = ProjectedOSC(panda)
    true = TrueModelController(panda, ref, learner.metric, learner.posture, learner.gains, 0.0)
    nominal = cc.analytic_controller(learner, ref)
    q, v = panda.random_state(seed=1)
    np.testing.assert_allclose(true(0.3, q, v), nominal(0.3, q, v), atol=1e-12)


def _shared(learner, ref, payload=0.0, friction=0.0):
    """The true-model analytic closed loop's states (one cycle from home, on the reference at t = 0)
    and its torques there."""
    true_robot = learner.robot.with_payload(payload) if payload else learner.robot
    ctrl = TrueModelController(true_robot, ref, learner.metric, learner.posture, learner.gains, friction)
    sim = robots.Simulation(learner.robot, payload=payload, friction=friction)
    res = track(learner.robot, ctrl, ref, 1, sim=sim)
    st = cc.states_of(res.log, learner.robot, ref, learner.gains, stride=40)
    return st, _true_torques(true_robot, st, learner, friction)[0], res


def _median_err(learner, shared):
    st, ua, _ = shared
    return float(np.median(cc.relative(cc.learned_torques(learner, st), ua)))


def _train(panda, ref, payload=0.0, friction=0.0, seed=0):
    learner = ProjectedOSC(panda, None, seed, field_space="q", width_q=0.1, sigma=0.5)
    sim = robots.Simulation(panda, payload=payload, friction=friction)
    shared = _shared(learner, ref, payload, friction)
    hist = train_osc(learner, sim, ref, BABBLE_S, 0.0, CartesianBabbling(), 1.0, seed=seed + 1000)
    after_babbling = _median_err(learner, shared)
    hist = train_osc(learner, sim, ref, 0.0, TRACK_S, seed=seed + 1000)
    return learner, hist, shared, after_babbling


@pytest.fixture(scope="module")
def exact(panda, ref):
    return _train(panda, ref)


@pytest.fixture(scope="module")
def wrong(panda, ref):
    return _train(panda, ref, PAYLOAD, FRICTION)


def test_short_run_progresses_toward_the_analytic_law(exact):
    """12 s babbling + 6 s on-line: stable, tracking on the reference, torque error on the
    analytic loop's states below 2 % of ||u*|| and falling during the on-line phase."""
    learner, hist, shared, after_babbling = exact
    assert hist.diverged_at is None
    final = _median_err(learner, shared)
    assert final < 0.02, f"{final=}"
    assert final < after_babbling, f"{final=} {after_babbling=}"
    assert max(hist.err[-40:]) < 5e-3, f"{max(hist.err[-40:])=}"


def test_the_wrong_model_effect_is_real(panda, ref):
    """The nominal Khatib law on the plant with +1 kg and friction tracks > 100x worse than on
    the exact plant (spec 11: 30.4 mm against 0.059 mm)."""
    learner = ProjectedOSC(panda)
    rms = {}
    for label, kw in (("exact", {}), ("wrong", {"payload": PAYLOAD, "friction": FRICTION})):
        sim = robots.Simulation(panda, **kw)
        rms[label] = track(panda, cc.analytic_controller(learner, ref), ref, 2, sim=sim, warmup_cycles=1).metrics[
            "rmse_m"
        ]
    assert rms["wrong"] > 100 * rms["exact"], f"{rms=}"
    assert rms["wrong"] > 0.01, f"{rms=}"


def test_the_learner_improves_on_the_wrong_model(panda, wrong):
    """On the wrong plant the learned law is closer to the TRUE-model analytic law than the
    nominal law is, and it tracks on-line far better than the nominal law does."""
    learner, hist, shared, after_babbling = wrong
    st, ua, true_loop = shared
    assert hist.diverged_at is None
    learned = _median_err(learner, shared)
    un = np.array(
        [
            pointwise_optimal(panda.kinematics(q, v), x, learner.metric, learner.posture(panda.kinematics(q, v))).u
            for q, v, x in zip(st.q, st.v, st.xdd_ref, strict=True)
        ]
    )
    nominal = float(np.median(cc.relative(un, ua)))
    assert learned < 0.5 * nominal, f"{learned=} {nominal=}"
    assert max(hist.err[-40:]) < 0.01, f"{max(hist.err[-40:])=}"


def test_recovery_time_of_a_synthetic_error_trace():
    """_recovery: the first time the rolling one-period RMS is back within 2x its level before."""
    dt, period = 0.01, 4.0
    err = np.full(3000, 1e-3)
    err[1000:1200] = 1e-1  # 2 s of large error after the change at row 1000 (t = 10 s)
    rec = _recovery(err, 0.0, 10.0, period, dt)
    assert rec == pytest.approx(2.0 + period * 0.99, abs=0.5)
    assert _recovery(err, 0.0, None, period, dt) is None


def _args(*argv):
    import argparse

    from opspace.commands import _learn7, learn

    p = argparse.ArgumentParser()
    learn.add_arguments(p)
    if not any(a.dest == "law" for a in p._actions):  # until learn.py adds the 7-DoF flags itself
        _learn7.add_arguments(p)
    return p.parse_args(list(argv))


def test_cli_7dof_flags_select_and_validate():
    from opspace.commands import _learn7

    assert _learn7.wanted(_args("--robot", "panda"))
    assert _learn7.wanted(_args("--robot", "planar3", "--payload", "1"))
    assert not _learn7.wanted(_args("--robot", "planar3"))
    with pytest.raises(InvalidValueError, match="expected --robot panda"):
        _learn7.report(_args("--robot", "planar3", "--law", "resolved_velocity"), {})
    with pytest.raises(InvalidValueError, match="finite value >= 0"):
        _learn7.report(_args("--robot", "panda", "--payload", "-1"), {})
    with pytest.raises(InvalidValueError, match="kinematic law"):
        _learn7.report(_args("--robot", "panda", "--law", "resolved_velocity", "--friction", "0.5"), {})
