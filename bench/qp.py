"""Per-step time of the QP operational-space law (osc.qp), persistent OSQP versus rebuild.

On each robot, one closed-loop run of the QP controller on the default figure-eight at a 2-s
period (Khatib metric, default posture, torque limits at ``TIGHT`` of nominal; the bounds rarely
bind there) records the states; each timing then replays those states in order (so warm starts
see consecutive steps). A second run on a faster figure-eight (``FAST_PERIOD``), where the
torque bounds bind and the soft fallback runs, gives ``qp_binding_us``.

Keys per robot, all medians [us] except the ratio and counts:

* ``qp_us``: snapshot + QP law, persistent native OSQP (the default path);
* ``qp_lean_us``: the same law built with ``diagnostics=False`` (the torque alone: no residual,
  active sets, ``qdd`` or viability); ``qp_over_analytic``, ``qp_lean_over_analytic`` the ratios
  to ``analytic_us``;
* ``qp_rebuild_us``: snapshot + QP law through ``qpsolvers`` with OSQP rebuilt every call;
* ``ratio_rebuild_over_qp``: ``qp_rebuild_us / qp_us``;
* ``qp_daqp_us``: snapshot + QP law through ``qpsolvers`` with DAQP (if installed);
* ``analytic_us``: snapshot + the analytic law of the same metric (the reference);
* ``qp_controller_us``: a whole controller call ``u = c(t, q, v)`` (adds reference and posture);
* ``active_bound_fraction``, ``fallback_fraction``: share of the replayed steps with an active
  bound / with the soft fallback; ``osqp_iterations_median``;
* ``qp_binding_us`` (persistent path), ``binding_active_fraction``, ``binding_fallback_fraction``:
  the same on the fast figure-eight.
"""

from __future__ import annotations

import statistics

import numpy as np

import robots
from osc.controller import Controller
from osc.laws import pointwise_optimal
from osc.posture import default_posture
from osc.qp import QPLaw, qp_law
from osc.references import FigureEight, default_reference

from . import median_us

TIGHT = 0.5
"""Torque limits of the recorded run and of every timed law, as a share of ``u_max``."""
FAST_PERIOD = {"planar3": 1.0, "panda": 1.2}
"""Figure-eight periods [s] at which half the torque is not enough (tests/test_qp.py)."""


def _cycler(items):
    k = [0]

    def nxt():
        item = items[k[0] % len(items)]
        k[0] += 1
        return item

    return nxt


def _record(robot, period: float, duration: float):
    """Closed-loop states ``(t, q, v, xdd_ref, u1, target)`` of the QP controller, and the controller."""
    base = default_reference(robot, "figure8")
    ref = FigureEight(base.center, base.a, base.b, period, base.e1, base.e2)
    posture = default_posture(robot, "khatib")
    ctrl = Controller(robot, qp_law(robot, "khatib", torque_limit_scale=TIGHT), ref, posture)
    log = robots.rollout(robots.Simulation(robot), ctrl, duration)
    cases = []
    for t, q, v in zip(log.t, log.q, log.v, strict=True):
        snap = robot.kinematics(q, v)
        cases.append((t, q, v, ctrl.xdd_ref(t, snap), posture(snap), ref.at(t)))
    return cases, ctrl


def _fractions(robot, ctrl, cases) -> tuple[float, float, float]:
    """Shares of ``cases`` with an active bound and with a fallback; median OSQP iterations."""
    law = QPLaw(ctrl.law.limits, "khatib")
    cmds = [law(robot.kinematics(q, v), ctrl.task, xdd, u1, tg) for _, q, v, xdd, u1, tg in cases]
    active = float(np.mean([c.active_torque.any() or c.active_joint.any() for c in cmds]))
    return active, float(np.mean([c.fallback for c in cmds])), statistics.median(c.iterations for c in cmds)


def robot_figures(name: str, quick: bool) -> dict:
    robot = robots.load(name)
    cases, ctrl = _record(robot, 2.0, 1.0 if quick else 2.0)
    repeat, rebuild_repeat = (300, 60) if quick else (2000, 300)

    def law_step(law, states=cases):
        nxt = _cycler(states)

        def fn():
            _, q, v, xdd, u1, tg = nxt()
            return law(robot.kinematics(q, v), ctrl.task, xdd, u1, tg)

        return fn

    limits = ctrl.law.limits
    fast = QPLaw(limits, "khatib")
    out = {"qp_us": median_us(law_step(fast), repeat, repeat // 10)}
    out["qp_lean_us"] = median_us(law_step(QPLaw(limits, "khatib", diagnostics=False)), repeat, repeat // 10)
    rebuild = QPLaw(limits, "khatib", solver="osqp")
    out["qp_rebuild_us"] = median_us(law_step(rebuild), rebuild_repeat, rebuild_repeat // 10)
    out["ratio_rebuild_over_qp"] = out["qp_rebuild_us"] / out["qp_us"]
    try:
        daqp = QPLaw(limits, "khatib", solver="daqp")
        out["qp_daqp_us"] = median_us(law_step(daqp), repeat, repeat // 10)
    except robots.UnknownNameError:
        out["qp_daqp_us"] = None

    nxt = _cycler(cases)

    def analytic():
        _, q, v, xdd, u1, _ = nxt()
        return pointwise_optimal(robot.kinematics(q, v), xdd, "khatib", u1)

    out["analytic_us"] = median_us(analytic, repeat, repeat // 10)
    out["qp_over_analytic"] = out["qp_us"] / out["analytic_us"]
    out["qp_lean_over_analytic"] = out["qp_lean_us"] / out["analytic_us"]
    nxt_c = _cycler(cases)
    out["qp_controller_us"] = median_us(lambda: ctrl(*nxt_c()[:3]), repeat, repeat // 10)

    out["active_bound_fraction"], out["fallback_fraction"], out["osqp_iterations_median"] = _fractions(
        robot, ctrl, cases
    )
    out["steps_replayed"] = len(cases)
    fast_cases, _ = _record(robot, FAST_PERIOD[name], 1.0 if quick else 2.0)
    out["qp_binding_us"] = median_us(law_step(QPLaw(limits, "khatib"), fast_cases), repeat, repeat // 10)
    out["binding_active_fraction"], out["binding_fallback_fraction"], _ = _fractions(robot, ctrl, fast_cases)
    return out


def run(quick: bool = False) -> dict:
    return {name: robot_figures(name, quick) for name in ("planar3", "panda")}
