"""Micro-benchmark of :class:`learning.fields.ReceptiveFields` at the Panda's size, against the
analytic Khatib law measured in the same run.

A bank like a 7-DoF torque learner's (``z = (q, qd)``, 14-D, widths 0.3 rad and 1 rad/s; context
3; output 7; 18 features) holds ``K`` = 50 or 500 fields, ten of them active around the query
(activation 0.1-1, all above ``w_update``), the rest far away; 300 random updates first give
every active field statistics. Keys under ``"fields"``, medians [us] over interleaved rounds:

* ``step_K50_us``, ``step_K500_us`` -- what a learner does with its fields per control step:
  ``locate`` (allocation check), ``Local.predict`` and ``update`` of the ten fields;
* ``predict_K50_us``, ``predict_K500_us`` -- ``predict(z, s)`` alone;
* the same with ``numpy_`` in front for the NumPy path (the compiled kernels switched off);
* ``khatib_us`` -- :func:`osc.laws.pointwise_optimal` (N = M^-1) on a Panda snapshot, and
  ``step_K500_over_khatib``; ``compiled`` -- whether the numba kernels ran.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import learning.fields as fields_mod
import robots
from learning.fields import ReceptiveFields
from osc.laws import pointwise_optimal

N_ACTIVE = 10


def bank_at(K: int, seed: int = 0):
    """``(step, predict)`` closures over a bank of ``K`` fields, ten active near the queries."""
    rng = np.random.default_rng(seed)
    widths = np.r_[np.full(7, 0.3), np.full(7, 1.0)]
    bank = ReceptiveFields(widths, 3, 7, forgetting=0.999, ridge=1e-2)
    z0 = rng.normal(0, 0.5, 14)
    r = np.sqrt(2 * np.log(10.0))  # activation 0.1 at z0: nine fields around it, one at it
    for i in range(N_ACTIVE - 1):
        bank.locate(z0 + r * widths * np.eye(14)[i])
    bank.locate(z0)
    for _ in range(K - N_ACTIVE):
        bank.locate(z0 + widths * (20 + 3 * rng.standard_normal(14)) * rng.choice([-1, 1], 14))
    for _ in range(300):
        z = z0 + 0.05 * widths * rng.standard_normal(14)
        bank.update(bank.locate(z), rng.standard_normal(3), rng.standard_normal(7), 0.5)
    if bank.n_fields_ != K:
        raise RuntimeError(f"bench.fields: expected {K} fields, got {bank.n_fields_}")
    zs = z0 + 0.02 * widths * rng.standard_normal((64, 14))
    ss, ys = rng.standard_normal((64, 3)), rng.standard_normal((64, 7))
    k = [0]

    def step():
        i = k[0] = (k[0] + 1) & 63
        loc = bank.locate(zs[i])
        loc.predict(ss[i])
        bank.update(loc, ss[i], ys[i], 0.5)

    def predict():
        i = k[0] = (k[0] + 1) & 63
        bank.predict(zs[i], ss[i])

    return step, predict


def _samples(fn, n: int) -> list:
    clock, out = time.perf_counter, []
    for _ in range(n):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return out


def run(quick: bool = False) -> dict:
    robot = robots.load("panda")
    rng = np.random.default_rng(1)
    snap = robot.kinematics(robot.q_home + 0.1 * rng.standard_normal(7), 0.1 * rng.standard_normal(7))
    xdd = rng.standard_normal(robot.m)
    kernels = fields_mod._kernels()
    fns = {"khatib_us": lambda: pointwise_optimal(snap, xdd, "khatib")}
    for prefix, path in (("", kernels), ("numpy_", False)):
        if prefix == "" and not kernels:
            continue
        fields_mod._KERNELS = path
        for K in (50, 500):
            step, predict = bank_at(K)

            def on(fn, path=path):  # each bank runs on its own path, whatever ran before
                def call():
                    fields_mod._KERNELS = path
                    fn()

                return call

            fns[f"{prefix}step_K{K}_us"], fns[f"{prefix}predict_K{K}_us"] = on(step), on(predict)
    rounds, per = (3, 200) if quick else (15, 300)
    samples = {k: [] for k in fns}
    try:
        for fn in fns.values():
            _samples(fn, 100)
        for _ in range(rounds):
            for name, fn in fns.items():
                samples[name] += _samples(fn, per)
    finally:
        fields_mod._KERNELS = kernels
    out = {k: statistics.median(v) * 1e6 for k, v in samples.items()}
    out["compiled"] = bool(kernels)
    key = "step_K500_us" if kernels else "numpy_step_K500_us"
    out["step_K500_over_khatib"] = out[key] / out["khatib_us"]
    return {"fields": out}


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1))
