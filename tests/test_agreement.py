"""Pinocchio and MuJoCo are the same robot, to <= 1e-8 absolute on 100 states."""

import pytest

import robots
from robots.agreement import QUANTITIES, max_abs_differences

TOL = 1e-8  # the agreement asked of two engines; machine precision (~1e-13) is what we get


@pytest.mark.parametrize("name", robots.available())
def test_pinocchio_and_mujoco_agree(name):
    diff = max_abs_differences(robots.load(name), n_states=100, seed=1)
    assert set(diff) == set(QUANTITIES)
    for key, val in diff.items():
        assert val <= TOL, f"{name=} {key=} {val=:.3e}"
