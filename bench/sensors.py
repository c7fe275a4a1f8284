r"""Learning from what a robot really measures (``python -m bench.sensors COMMAND``; JSON on
stdout and in ``--out``). Minutes of wall time each, so not part of ``opspace bench``.

Commands:

``labels``  record one planar3 training run (the learning experiment's babbling and online
            phases, :func:`opspace.experiments.learning.train_one`) under a preset and measure
            how wrong its relabelled samples are, for each relabelling of :data:`LABELLINGS`:
            the torque residual ``r = y - M(q_s) a - h(q_s, v_s)`` of every sample (label ``y``,
            acceleration ``a``, state ``(q_s, v_s)`` as the learner would store them, ``M`` and
            ``h`` of the nominal model, which is the plant's here) relative to ``||y||`` and to
            ``||y - h||``, and the bias and lag of the sample's acceleration against the exact
            one the command produced (least-squares slope at lag 0, the lag [steps] of the
            largest correlation, and the slope there).
``learn``   the learning experiment (``opspace learn`` options) in this process with a prototype
            relabelling (:class:`DelayMatched`) in place of the learner's, over seeds.
``track``   the analytic Khatib law's tracking RMS (true state) over a sweep of position noise
            and command delay, on planar3 and the panda (the noise/delay plot).

Relabellings (the sample of the command ``u_k`` issued at the measured state ``(q_k, v_k)``;
``a_m`` the preset's estimated acceleration, delayed ``D_a`` steps by its filter ``B``; ``d``
the actuator's command delay; ``D = round(D_a)``):

* ``naive`` -- today's: ``(q_k, v_k, u_k, a_m[k])``;
* ``aligned`` -- wait for the estimate: ``(q_k, v_k, u_k, a_m[k + D + d])``;
* ``matched`` -- delay-matched filtering of both sides: the command through the same filter
  ``B`` and the actuator delay, paired with the state ``D`` steps back,
  ``(q_{k-D}, v_{k-D}, (B u)[k - d], a_m[k])``. ``B (M a + h) = M B a + B h`` up to the slow
  change of ``M`` and ``h`` over the filter's window, so the filtered command is consistent
  with the filtered acceleration (the errors-in-variables bias of regressing on a filtered
  regressor against an unfiltered label is gone, Soderstrom, "Errors-in-variables methods in
  system identification", Automatica 43(6), 2007: the bias of least squares on a noisy regressor);
* ``matched_v`` -- ``matched`` with the velocity read ``round(D_v)`` steps later, where it
  estimates the velocity at ``k - D`` (``D_v`` the reported velocity's delay);
* ``window`` -- momentum change against impulse over a short window, needing no acceleration
  estimate: the central second difference of the *measured positions* at scale ``W``,
  ``a_W[k] = (q_m[k+W] - 2 q_m[k] + q_m[k-W]) / (W dt)^2``, which is exactly the triangular
  average ``sum_i w_i a[k+i]``, ``w_i = (W - |i|) / W^2``, ``|i| < W``, of the steps'
  accelerations (semi-implicit Euler), paired with the same average of the motor torques,
  ``sum_i w_i u[k + i - d]``, at the state ``(q_m[k], v_m[k])``. The kernel is symmetric, so a
  linear change of ``M`` and ``h`` across it cancels, and its noise gain is
  ``sqrt(6) sigma_q / (W dt)^2`` against the double difference's ``sqrt(6) sigma_q / dt^2``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
import time
from collections import deque

import numpy as np

import robots
from robots.files import save_text_atomic
from robots.sensors import environment, load_preset

LABELLINGS = ("naive", "aligned", "matched", "matched_v", "window")
WINDOW = 20
"""Half-width ``W`` [steps] of the ``window`` relabelling's triangular kernel (20 ms)."""
MAX_LAG = 30
"""Largest lag [steps] searched for the acceleration's delay."""


# -- recording a training run -------------------------------------------------------------------
@contextlib.contextmanager
def _recording(store: list):
    """Within the block every ``robots.Simulation(...)`` built by the experiment records, per
    step, the state it reported and the true one before the step, the command, the motor torque,
    and the estimated and true accelerations after it."""
    make = robots.Simulation

    def factory(*args, **kwargs):
        sim = make(*args, **kwargs)
        step = sim.step

        def recorded(u):
            before = (sim.q, sim.v, sim.q_true, sim.v_true)
            step(u)
            motor = getattr(sim, "applied", sim.last_u)
            store.append(
                (*before, sim.last_u.copy(), np.array(motor, copy=True), sim.qacc.copy(), sim.qacc_true.copy())
            )

        sim.step = recorded
        return sim

    robots.Simulation = factory
    try:
        yield
    finally:
        robots.Simulation = make


def record(preset: str, seed: int, minutes: float, curriculum: str = "figure8") -> dict:
    """One planar3 learner's training under ``preset`` (noise seed ``seed``): arrays of the
    recorded steps, ``{name: array, shape (K, 3)}`` (``q_m, v_m, q, v, u, motor, a_m, a``)."""
    from opspace.experiments.learning import Spec, plan, train_one

    robot = robots.load("planar3")
    p = plan(robot, Spec(minutes=minutes, seed=seed, curriculum=curriculum, second=False, ablation=False, heldout=0))
    store: list = []
    with environment(preset, seed), _recording(store):
        run = train_one(robot, p, "A", seed, p.babbling, p.config)
    names = ("q_m", "v_m", "q", "v", "u", "motor", "a_m", "a")
    out = {name: np.array([row[i] for row in store]) for i, name in enumerate(names)}
    out["diverged_at"] = run.history.diverged_at
    out["babble_steps"] = int(round(p.babble_s / 1e-3))
    return out


def samples(rec: dict, how: str, preset) -> dict:
    """The samples relabelling ``how`` makes of a recording: state ``(q, v)``, label ``y``,
    acceleration ``a``, each shape (K', n), and ``ref``, shape (K',): the step whose exact
    acceleration the label's torque produced (``u_k`` reaches the motors at ``k + d``; the
    filtered command of ``matched`` is the motor torque at the state's step)."""
    dt = 1e-3
    d = preset.actuator.delay_steps
    D = int(round(preset.sensors.acceleration_delay_steps(dt)))
    Dv = int(round(preset.sensors.velocity_delay_steps(dt)))
    K = len(rec["u"])
    k = np.arange(MAX_LAG + D + Dv + d + WINDOW, K - MAX_LAG - D - Dv - d - WINDOW - 1)
    if how == "naive":
        return dict(q=rec["q_m"][k], v=rec["v_m"][k], y=rec["u"][k], a=rec["a_m"][k], ref=k + d)
    if how == "aligned":
        return dict(q=rec["q_m"][k], v=rec["v_m"][k], y=rec["u"][k], a=rec["a_m"][k + D + d], ref=k + d)
    if how in ("matched", "matched_v"):
        filtered = filter_commands(rec["u"], preset, dt)
        j = k + D  # the acceleration estimate read at step j belongs to the state D steps back
        v = rec["v_m"][k + Dv] if how == "matched_v" else rec["v_m"][k]
        exact = filter_commands(rec["a"], preset, dt)[j]  # the same filter on the exact accelerations
        return dict(q=rec["q_m"][k], v=v, y=filtered[j - d], a=rec["a_m"][j], ref=k, exact=exact)
    if how == "window":
        W = WINDOW
        q = rec["q_m"]  # the reading of the state at each step
        a = (q[k + W] - 2 * q[k] + q[k - W]) / (W * dt) ** 2
        return dict(q=rec["q_m"][k], v=rec["v_m"][k], y=triangle(rec["u"], W)[k - d], a=a, ref=k,
                    exact=triangle(rec["a"], W)[k])  # fmt: skip
    raise ValueError(how)


def triangle(x: np.ndarray, W: int) -> np.ndarray:
    """Centred triangular average ``sum_{|i| < W} (W - |i|) / W^2 x[k + i]`` of ``x``, shape (K, n)
    (edges: the nearest value repeated)."""
    w = (W - np.abs(np.arange(-W + 1, W))) / W**2
    pad = np.vstack([np.repeat(x[:1], W, axis=0), x, np.repeat(x[-1:], W, axis=0)])
    out = np.stack([np.convolve(pad[:, j], w, mode="same") for j in range(x.shape[1])], axis=1)
    return out[W:-W]


def filter_commands(u: np.ndarray, preset, dt: float) -> np.ndarray:
    """The commands ``u`` [N m], shape (K, n), through the preset's acceleration filter (causal,
    from a steady state at the first command; the identity for an unfiltered estimate)."""
    if preset.sensors.acceleration != "butterworth":
        return u.copy()
    from scipy.signal import sosfilt, sosfilt_zi

    sos = preset.sensors.butterworth(dt)
    zi = sosfilt_zi(sos)[:, :, None] * u[0]
    return sosfilt(sos, u, axis=0, zi=zi)[0]


def label_stats(rec: dict, how: str, preset, stride: int = 5, phase: str = "babbling") -> dict:
    """How wrong the samples of relabelling ``how`` are (module docstring), every ``stride``-th,
    over the babbling phase (the same behaviour whatever the learner learned) or ``"all"``."""
    robot = robots.load("planar3")
    s = samples(rec, how, preset)
    if phase == "babbling":
        keep = s["ref"] < rec["babble_steps"] - MAX_LAG
        s = {key: val[keep] for key, val in s.items()}
    idx = np.arange(0, len(s["ref"]), stride)
    r_rel, r_dyn = [], []
    for i in idx:
        kin = robot.kinematics(s["q"][i], s["v"][i])
        r = s["y"][i] - kin.M @ s["a"][i] - kin.h
        r_rel.append(np.linalg.norm(r) / max(np.linalg.norm(s["y"][i]), 1e-12))
        r_dyn.append(np.linalg.norm(r) / max(np.linalg.norm(s["y"][i] - kin.h), 1e-12))
    a, truth, ref = s["a"], rec["a"], s["ref"]

    def slope(lag):  # least squares a = beta a_exact[ref - lag], pooled over joints; and the correlation
        x = truth[ref - lag]
        return float(np.sum(a * x) / np.sum(x * x)), float(np.corrcoef(a.ravel(), x.ravel())[0, 1])

    lags = range(-MAX_LAG // 3, MAX_LAG + 1)
    corr = [slope(L)[1] for L in lags]
    best = list(lags)[int(np.argmax(corr))]
    # the sample's acceleration against its exact counterpart (the exact acceleration of the
    # label's step, through the same filter or window): the regressor's noise-to-signal ratio, and
    # the reliability var(exact) / var(sample), the factor by which least squares on the sample
    # attenuates the fitted inertia (errors in variables, Soderstrom 2007)
    exact = s.get("exact", truth[ref])
    err = a - exact
    nsr = float(np.sum(err * err) / np.sum(exact * exact))
    reliability = float(np.sum(exact * exact) / np.sum(a * a))
    return {
        "relabelling": how,
        "phase": phase,
        "samples": int(len(idx)),
        "median_rel_residual": float(np.median(r_rel)),
        "p95_rel_residual": float(np.percentile(r_rel, 95)),
        "median_rel_residual_dynamic": float(np.median(r_dyn)),
        "slope_lag0": slope(0)[0],
        "corr_lag0": slope(0)[1],
        "lag_steps": best,
        "slope_at_lag": slope(best)[0],
        "corr_at_lag": max(corr),
        "noise_to_signal": nsr,
        "reliability": reliability,
    }


def cmd_labels(args) -> dict:
    out = {"preset": args.preset, "minutes": args.minutes, "seeds": args.seeds, "runs": []}
    preset = load_preset(args.preset)
    for seed in args.seeds:
        t0 = time.perf_counter()
        rec = record(args.preset, seed, args.minutes, args.curriculum)
        stats = {how: label_stats(rec, how, preset) for how in args.labellings}
        out["runs"].append(
            {"seed": seed, "diverged_at": rec["diverged_at"], "wall_s": time.perf_counter() - t0, "stats": stats}
        )
        print(json.dumps(out["runs"][-1]), file=sys.stderr)
    out["summary"] = _summary([r["stats"] for r in out["runs"]])
    return out


def _summary(per_seed: list[dict]) -> dict:
    """Mean and worst (largest residual, slope farthest from 1, largest |lag|) over seeds."""
    out = {}
    for how in per_seed[0]:
        rows = [s[how] for s in per_seed]
        entry = {}
        for key in ("median_rel_residual", "median_rel_residual_dynamic", "p95_rel_residual", "noise_to_signal"):
            vals = [r[key] for r in rows]
            entry[key] = {"mean": float(np.mean(vals)), "worst": float(np.max(vals))}
        for key in ("slope_lag0", "slope_at_lag", "reliability"):
            vals = [r[key] for r in rows]
            entry[key] = {
                "mean": float(np.mean(vals)),
                "worst": float(vals[int(np.argmax(np.abs(np.subtract(vals, 1))))]),
            }
        lags = [r["lag_steps"] for r in rows]
        entry["lag_steps"] = {"mean": float(np.mean(lags)), "worst": int(lags[int(np.argmax(np.abs(lags)))])}
        out[how] = entry
    return out


# -- the delay-matched relabelling (a learner part registered here) --------------------------------
class DelayMatched:
    """Relabelling ``matched`` (module docstring) as a learner part, for a torque learner: the
    sample of the command issued ``D`` steps ago, its label the command filtered by the preset's
    acceleration filter and delayed by the actuator's delay, its context the task acceleration
    ``J a_m + Jdot v`` at that command's snapshot. The first ``D`` observations return the oldest
    pending's sample, filtered. It needs the preset's filter, so it lives here, registered as
    relabelling ``delay_matched`` for the preset of the run (:func:`_relabelling`)."""

    def __init__(self, preset, n: int, dt: float = 1e-3) -> None:
        from learning.relabelling import TaskAcceleration

        self.plain = TaskAcceleration(n)
        self.D = int(round(preset.sensors.acceleration_delay_steps(dt)))
        self.d = preset.actuator.delay_steps
        self._pending: deque = deque(maxlen=self.D + 1)
        self._commands: deque = deque(maxlen=self.d + 1)
        self._sos = preset.sensors.butterworth(dt) if preset.sensors.acceleration == "butterworth" else None
        self._z = None

    def _filter(self, u: np.ndarray) -> np.ndarray:
        if self._sos is None:
            return u
        from scipy.signal import sosfilt, sosfilt_zi

        if self._z is None:
            self._z = sosfilt_zi(self._sos)[:, :, None] * u
        y, self._z = sosfilt(self._sos, u[None, :], axis=0, zi=self._z)
        return y[0]

    def __call__(self, pending, qacc, next_snap, applied):
        if pending is None:
            raise robots.InvalidValueError("observe() needs an act() or record() first")
        y = pending.y if applied is None else np.asarray(applied, dtype=float)
        self._pending.append(pending)
        self._commands.append(self._filter(y))
        # the command issued D steps ago, labelled with the motor torque of its step filtered as
        # the acceleration estimate is, and the estimate read now
        return self.plain(self._pending[0], qacc, next_snap, self._commands[0])


def _relabelling(kind: str, preset) -> dict:
    """The ``--set`` overrides that give a torque learner relabelling ``kind``: ``naive`` (the
    learner's own), ``matched`` (:class:`DelayMatched`, registered for ``preset``) or ``window``
    (:class:`learning.relabelling.Window`, ``W`` = :data:`WINDOW`, the preset's command delay)."""
    if kind == "naive":
        return {}
    if kind == "matched":
        from learning import parts

        parts.register("relabelling", "delay_matched", ("torque",))(lambda b: DelayMatched(preset, b.n))
        return {"relabelling": "delay_matched"}
    return {"relabelling": "window", "window": WINDOW, "command_delay": preset.actuator.delay_steps}


def cmd_learn(args) -> dict:
    """``opspace learn`` (planar3 by default) with ``--relabelling`` over seeds, in this process."""
    from opspace.commands.learn import add_arguments, spec_of
    from opspace.experiments.learning import run as run_experiment

    out = {"preset": args.preset, "relabelling": args.relabelling, "argv": args.rest, "runs": []}
    for seed in args.seeds:
        p = argparse.ArgumentParser()
        add_arguments(p)
        a = p.parse_args([*args.rest, "--seed", str(seed)])
        robot = robots.load(a.robot or "planar3")
        with environment(args.preset, seed) as preset:
            spec = spec_of(a)
            spec = dataclasses.replace(spec, overrides={**spec.overrides, **_relabelling(args.relabelling, preset)})
            report = run_experiment(robot, spec, n_jobs=1, progress=False).report
        clean = {k: v for k, v in report.items() if k not in ("curve", "config")}
        clean["sensors"] = preset.name
        clean["seed"] = seed
        out["runs"].append(clean)
        print(json.dumps(_headline(clean)), file=sys.stderr)
    out["headline"] = [_headline(r) for r in out["runs"]]
    return out


def _headline(r: dict) -> dict:
    held = r.get("heldout", {}).get("aggregate", {})
    return {
        "seed": r.get("seed"),
        "median_rel_torque_err": r.get("median_rel_torque_err"),
        "rmse_learned_m": r.get("rmse_learned_m"),
        "rmse_analytic_m": r.get("rmse_analytic_m"),
        "rmse_analytic_nominal_m": r.get("rmse_analytic_nominal_m"),
        "diverged_during_training_s": r.get("diverged_during_training_s"),
        "heldout_median_rel_torque_err": held.get("median_rel_torque_err"),
        "heldout_rmse_learned_m": held.get("rmse_learned_m"),
        "heldout_rmse_analytic_m": held.get("rmse_analytic_m"),
        "heldout_diverged": held.get("diverged"),
    }


# -- the analytic law over noise and delay ------------------------------------------------------
def cmd_track(args) -> dict:
    """Khatib law RMS (true state) on each robot's figure-eight over a grid of position noise
    [rad] (the fci preset's other sensors) and command delay [steps]."""
    from osc.catalog import make_law
    from osc.controller import Controller
    from osc.evaluation import track
    from osc.references import default_reference
    from robots.sensors import Actuator, Preset

    base = load_preset("fci")
    rows = []
    for name in args.robots:
        robot = robots.load(name)
        ref = default_reference(robot)
        for noise in args.noise:
            for delay in args.delays:
                sensors = dataclasses.replace(base.sensors, position_noise=noise)
                preset = Preset(f"fci noise {noise:g} delay {delay}", sensors=sensors,
                                actuator=Actuator(delay_steps=delay, saturate=True), rate_hz=1000.0)  # fmt: skip
                ctrl = Controller(robot, make_law("khatib", robot, "khatib"), ref)
                try:
                    m = track(robot, ctrl, ref, 3, sim=robots.Simulation(robot, sensors=preset)).metrics
                    rmse = m["rmse_m"]
                except robots.SimulationError:
                    rmse = math.inf
                rows.append({"robot": name, "position_noise_rad": noise, "delay_steps": delay, "rmse_m": rmse})
                print(json.dumps(rows[-1]), file=sys.stderr)
    ideal = {}
    for name in args.robots:
        robot = robots.load(name)
        ref = default_reference(robot)
        ideal[name] = track(robot, Controller(robot, make_law("khatib", robot, "khatib"), ref), ref, 3).metrics[
            "rmse_m"
        ]
    out = {"rows": rows, "ideal_rmse_m": ideal}
    if args.plot:
        _plot_track(out, args.plot)
        out["plot"] = args.plot
    return out


def _plot_track(out: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted({r["robot"] for r in out["rows"]})
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        rows = [r for r in out["rows"] if r["robot"] == name]
        for noise in sorted({r["position_noise_rad"] for r in rows}):
            sel = sorted((r for r in rows if r["position_noise_rad"] == noise), key=lambda r: r["delay_steps"])
            ax.semilogy(
                [r["delay_steps"] for r in sel], [r["rmse_m"] * 1e3 for r in sel], "o-", label=f"noise {noise:g} rad"
            )
        ax.axhline(out["ideal_rmse_m"][name] * 1e3, color="k", ls="--", lw=0.8, label="ideal")
        ax.set(
            title=f"{name}: Khatib law, figure-eight", xlabel="command delay [steps of 1 ms]", ylabel="task RMS [mm]"
        )
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.sensors", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    a = sub.add_parser("labels")
    a.add_argument("--preset", default="fci")
    a.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    a.add_argument("--minutes", type=float, default=1.5)
    a.add_argument("--curriculum", default="figure8")
    a.add_argument("--labellings", nargs="+", default=list(LABELLINGS), choices=LABELLINGS)
    b = sub.add_parser("learn")
    b.add_argument("--preset", default="fci")
    b.add_argument("--relabelling", choices=("naive", "matched", "window"), default="window")
    b.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    b.add_argument("rest", nargs=argparse.REMAINDER, help="opspace learn options after --")
    c = sub.add_parser("track")
    c.add_argument("--robots", nargs="+", default=["planar3", "panda"])
    c.add_argument("--noise", type=float, nargs="+", default=[0.0, 1e-5, 1e-4, 1e-3])
    c.add_argument("--delays", type=int, nargs="+", default=[0, 1, 2, 4, 8])
    c.add_argument("--plot")
    for q in (a, b, c):
        q.add_argument("--out", help="also write the JSON here")
    args = p.parse_args(argv)
    if getattr(args, "rest", None) and args.rest[0] == "--":
        args.rest = args.rest[1:]
    out = {"labels": cmd_labels, "learn": cmd_learn, "track": cmd_track}[args.command](args)
    text = json.dumps(out, indent=2, sort_keys=True, default=float)
    print(text)
    if args.out:
        save_text_atomic(args.out, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
