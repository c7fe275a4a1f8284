"""Benchmarks (not tests): per-step timings and learning curves, printed as JSON.

Each module listed in :data:`SUITES` defines ``run(quick: bool) -> dict`` returning
``{robot_or_topic: {key: value}}``; :func:`run_all` deep-merges them. ``opspace bench --json``
and ``python -m bench`` (which also writes ``bench/results.json``) call it. Timings are medians
over repeated runs, with a reference measured in the same run so ratios hold on a noisy machine.
"""

from __future__ import annotations

import importlib
import statistics
import time

SUITES: tuple[str, ...] = ("laws", "qp", "policy_search", "learning", "fields")


def median_us(fn, repeat: int = 2000, warmup: int = 200) -> float:
    """Median wall time of ``fn()`` [us] over ``repeat`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    samples = []
    clock = time.perf_counter
    for _ in range(repeat):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return statistics.median(samples) * 1e6


def reference_us(robot, snap, u, repeat: int) -> dict:
    """The references every learning suite reports: ``Simulation.step`` at ``snap``'s state
    (reset after each step to stay there) and ``Robot.kinematics``, medians [us]."""
    import robots

    probe = robots.Simulation(robot)
    probe.reset(snap.q, snap.v)

    def sim_step():
        probe.step(u)
        probe.reset(snap.q, snap.v)

    return {
        "sim_step_us": median_us(sim_step, repeat),
        "kinematics_us": median_us(lambda: robot.kinematics(snap.q, snap.v), repeat),
    }


def _merge(into: dict, new: dict) -> None:
    for key, val in new.items():
        if isinstance(val, dict) and isinstance(into.get(key), dict):
            _merge(into[key], val)
        else:
            into[key] = val


def run_all(suites=None, quick: bool = False) -> dict:
    """Run the named suites (default: all) and merge their results."""
    out: dict = {}
    for name in suites or SUITES:
        _merge(out, importlib.import_module(f"bench.{name}").run(quick=quick))
    return out
