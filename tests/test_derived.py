"""The learner settings derived from an arm's model (learning.derived) against closed forms and
the exploration part they size."""

import numpy as np
import pytest

import robots
from learning.derived import BASELINE_NOISE_LIMIT, EXPLORATION_ACCEL, baseline_noise, exploration_scale, region_settings
from learning.exploration import Gaussian
from osc.metrics import get_metric

ROBOTS = {name: robots.load(name) for name in robots.available()}


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_exploration_scale_matches_its_closed_form_for_each_metric(robot_name):
    # ||M^-1 L||_F^2 = tr(M^-1 N^-1 M^-1): Khatib (N^-1 = M) tr(M^-1); resolved acceleration
    # (N^-1 = M^2) n, so sigma = a; minimum torque (N = I) ||M^-1||_F^2; 1e-12 relative
    robot = ROBOTS[robot_name]
    Minv, n, a = robot.kinematics(robot.q_home).Minv, robot.nv, EXPLORATION_ACCEL
    closed = {
        "khatib": a * np.sqrt(n / np.trace(Minv)),
        "resolved_acceleration": a,
        "min_torque": a * np.sqrt(n) / np.linalg.norm(Minv),
    }
    for name, sigma in closed.items():
        assert exploration_scale(robot, get_metric(name)) == pytest.approx(sigma, rel=1e-12), name


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_the_derived_exploration_accelerates_the_joints_by_the_stated_rms(robot_name):
    # the learner's own exploration part, 20000 draws at the home: the RMS per joint of M^-1 eps
    # is EXPLORATION_ACCEL within 3 % (the sampling error of 20000 n squares is about 0.5 %)
    robot = ROBOTS[robot_name]
    snap, metric = robot.kinematics(robot.q_home), get_metric("khatib")
    sigma = exploration_scale(robot, metric)
    explore = Gaussian(robot.nv, np.random.default_rng(0), metric)
    acc = np.array([snap.Minv @ explore(snap, sigma) for _ in range(20000)])
    assert np.sqrt(np.mean(acc**2)) == pytest.approx(EXPLORATION_ACCEL, rel=0.03)


def test_region_settings_are_valid_learner_settings_for_both_laws():
    from learning.config import kind_config

    robot = ROBOTS["planar3"]
    for kind, metric in (("osc", get_metric("khatib")), ("resolved_velocity", None)):
        settings = region_settings(robot, kind, metric)
        schedule = {k: settings.pop(k) for k in ("train_fallback", "maturity", "maturity_context") if k in settings}
        assert schedule["train_fallback"] == "nominal" and schedule["maturity"] > 0
        config = kind_config(kind, robot, **settings)
        assert all(getattr(config, k) == v for k, v in settings.items())


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_baseline_noise_ratio_against_pinocchio_and_the_weighting_it_picks(robot_name):
    # rho = 2 sqrt(g^T M^-1 g) / (sigma sqrt(n - m)) with g and M from Pinocchio's own gravity and
    # CRBA (not the snapshot's); 1e-10 relative. Both registered arms are well below the limit
    # (planar3 78, the panda 254 at their derived sigma) and get the baseline weighting; the
    # xArm7 (1133) gets the projected one (tests/test_defaults.py)
    import pinocchio as pin

    robot = ROBOTS[robot_name]
    data = robot.model.createData()
    g = pin.computeGeneralizedGravity(robot.model, data, robot.q_home)
    M = pin.crba(robot.model, data, robot.q_home)
    M = np.triu(M) + np.triu(M, 1).T
    metric, sigma = get_metric("khatib"), 0.2
    rho = 2.0 * np.sqrt(g @ np.linalg.solve(M, g)) / (sigma * np.sqrt(robot.nv - robot.m))
    assert baseline_noise(robot, metric, sigma) == pytest.approx(rho, rel=1e-10)
    settings = region_settings(robot, "osc", metric)
    assert baseline_noise(robot, metric, settings["sigma"]) < 0.6 * BASELINE_NOISE_LIMIT
    assert settings["weighting"] == "baseline"
