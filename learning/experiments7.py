r"""The 7-DoF learning experiments of issue 6, each one function returning a JSON-ready report
(``opspace learn --robot panda``, ``bench/learning_7dof.py``, notebook 05).

* :func:`velocity_experiment` -- learned resolved-velocity control (the PA-10 analogue, spec 4.8);
* :func:`osc_experiment` -- learned operational-space control with :class:`~learning.panda.ProjectedOSC`,
  optionally on a wrong plant (payload, viscous friction), from a wrong-null-space bootstrap, without
  reward (the ablation), with a mid-run payload change;
* :func:`consistency_experiment` -- the global-consistency test: reward on versus off from a
  bootstrap with a wrong null-space resolution, two learners from different bootstraps.

Learning curves ("samples to target") are probed every ``probe_s`` simulated seconds on fixed
test states (the analytic closed loop's), so probing costs no simulation. The analytic laws
are diagnostics only; none enters a learner.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

import robots
from osc.controllers import OperationalSpaceController
from osc.evaluation import track
from osc.references import default_reference
from robots.errors import SimulationError
from robots.simulation import Simulation

from . import consistency as cc
from .panda import CartesianBabbling, ProjectedOSC, train_osc
from .velocity import LearnedRate, RateLearnerConfig, evaluate_rate, train_rate

PANDA_OSC = {"field_space": "q", "width_q": 0.05, "forgetting": 0.9999, "sigma": 0.5}
"""LearnedOSC settings of the Panda runs: fields over q alone (qd a linear input), width
0.05 rad, forgetting 0.9999, exploration 0.5 shaped by chol(M) while tracking. Measured in
10-minute Khatib runs (BENCHMARKS.md): width 0.1 rad / lambda 0.999 plateaued at 2.2x the
analytic RMS and 4.8 % torque error against ||u* - h||; 0.05 / 0.999 at 1.45x and 2.0 %;
0.05 / 0.9999 reached 1.0x and 0.38 %."""
SIGMA_BABBLE = 1.0
"""Exploration scale while babbling (spec 11)."""


def _periods(seconds: float, period: float) -> float:
    return period * max(1, round(seconds / period))


# -- resolved velocity -----------------------------------------------------------------------------
def velocity_experiment(
    minutes: float = 5.0, bootstrap_s: float = 20.0, seed: int = 0, cycles: float = 3, probe_s: float = 20.0, **config
) -> dict:
    """Learn ``qd = f(q, xd)`` on the panda for ``minutes`` simulated minutes (bootstrap
    included), then evaluate with exploration off (:func:`learning.velocity.evaluate_rate`).

    ``config``: :class:`~learning.velocity.RateLearnerConfig` fields. Report keys:
    ``median_rel_velocity_err``, ``p95_rel_velocity_err``, ``rmse_learned_m``,
    ``rmse_analytic_m``, ``joint_dev_rad``, ``joint_drift_*``, ``n_receptive_fields``,
    ``curve`` (``t_s``, ``samples``, ``median_rel_velocity_err`` on the analytic loop's inputs),
    ``diverged_during_training_s``, ``wall_s``.
    """
    t_wall = time.perf_counter()
    robot = robots.load("panda")
    ref = default_reference(robot)
    learner = LearnedRate(robot, RateLearnerConfig(**config), seed=seed)
    # fixed test inputs for the learning curve: the analytic closed loop's (q_d, xd_ref)
    probe = _analytic_rate_inputs(learner, ref)
    sim = Simulation(robot)
    total = _periods(minutes * 60.0, ref.period)
    curve = {"t_s": [], "samples": [], "median_rel_velocity_err": []}
    hist, done = None, 0.0
    while done < total - 1e-9:
        chunk = min(probe_s, total - done)
        boot = max(0.0, min(chunk, bootstrap_s - done))
        hist, _ = train_rate(learner, sim, ref, boot, chunk - boot)
        done += chunk
        curve["t_s"].append(done)
        curve["samples"].append(learner.samples)
        curve["median_rel_velocity_err"].append(float(np.median(_rate_errors(learner, probe))))
        if hist.diverged_at is not None:
            break
    ev = evaluate_rate(learner, ref, sim.q, sim.v, cycles)
    out = {
        "robot": "panda",
        "law": "resolved_velocity",
        "weight": learner.config.weight,
        "sim_s": done,
        "bootstrap_s": bootstrap_s,
        "eval_cycles": cycles,
        **{k: v for k, v in ev.items() if not k.startswith("_")},
        "diverged_during_training_s": None if hist is None else hist.diverged_at,
        "curve": curve,
        "config": dict(vars(learner.config)),
    }
    out["wall_s"] = time.perf_counter() - t_wall
    out["_eval"], out["_learner"] = ev, learner
    return out


def _analytic_rate_inputs(learner, ref, cycles: float = 1, stride: int = 10):
    from .velocity import analytic_rate_controller

    ctrl = analytic_rate_controller(learner, ref)
    q_d, ts = [], []
    sim = Simulation(learner.robot)
    steps = int(round((cycles + 1) * ref.period / sim.dt))
    for k in range(steps):
        t = sim.time
        sim.step(ctrl(t, sim.q, sim.v))
        if k % stride == 0 and t >= ref.period:
            q_d.append(ctrl.q_d.copy())
            ts.append(t)
    return ts, q_d, ctrl


def _rate_errors(learner, probe) -> np.ndarray:
    ts, qs, ctrl = probe
    out = np.empty(len(ts))
    for i, (t, q) in enumerate(zip(ts, qs, strict=True)):
        kin = learner.robot.kinematics(q)
        cmd = ctrl.rate(t, kin).qd
        target = ctrl.reference.at(t)
        xd_ref = target.xd + ctrl.k * (target.x - kin.x)
        out[i] = np.linalg.norm(learner.predict(q, xd_ref) - cmd) / max(np.linalg.norm(cmd), 1e-12)
    return out


# -- operational space -----------------------------------------------------------------------------
class TrueModelController(OperationalSpaceController):
    """The analytic law with the TRUE plant model: ``robot.with_payload(kg)`` and viscous
    friction ``C v`` added to ``h`` (diagnostics of the wrong-model experiment)."""

    def __init__(self, robot, reference, metric, posture, gains, friction=0.0):
        super().__init__(robot, reference, metric, posture, gains)
        self.friction = np.broadcast_to(np.asarray(friction, dtype=float), (robot.nv,)).copy()

    def __call__(self, t, q, v):
        snap = self.robot.kinematics(q, v)
        return self.command(t, snap._replace(h=snap.h + self.friction * snap.v)).u


def _plant(robot, payload, friction):
    return Simulation(robot, payload=payload, friction=friction)


def evaluate_osc(learner, reference, q0, v0, cycles=3, payload=0.0, friction=0.0, stride=10) -> dict:
    """Closed loops from ``(q0, v0)`` on the (possibly wrong) plant: the learned law, the
    nominal analytic law and -- on a wrong plant -- the analytic law of the true dynamics; torque
    errors along the learned loop against the true-model analytic law, relative to ``||u*||``
    and to ``||u* - h||`` (``h`` of the true model). JSON-ready dict, loops under ``"_loops"``."""
    robot = learner.robot
    true_robot = robot.with_payload(payload) if payload > 0 else robot
    ctrls = {
        "learned": cc._Learned(learner, reference),
        "analytic_nominal": cc.analytic_controller(learner, reference),
    }
    perturbed = payload > 0 or np.any(np.asarray(friction) > 0)
    if perturbed:
        ctrls["analytic_true"] = TrueModelController(
            true_robot, reference, learner.metric, learner.posture, learner.gains, friction
        )
    loops = {}
    for name, ctrl in ctrls.items():
        sim = _plant(robot, payload, friction)
        sim.reset(q0, v0)
        try:
            loops[name] = track(robot, ctrl, reference, cycles, sim=sim, warmup_cycles=1)
        except SimulationError:
            loops[name] = None
    ref_name = "analytic_true" if perturbed else "analytic_nominal"
    out = {
        "rmse_learned_m": None if loops["learned"] is None else loops["learned"].metrics["rmse_m"],
        "rmse_analytic_m": loops[ref_name].metrics["rmse_m"],
        "joint_drift_rad_per_cycle": None
        if loops["learned"] is None
        else loops["learned"].metrics["joint_drift_rad_per_cycle"],
    }
    if perturbed:
        out["rmse_analytic_nominal_m"] = loops["analytic_nominal"].metrics["rmse_m"]
    err = err_dyn = np.array([])
    if loops["learned"] is not None:
        out["joint_dev_rad"] = cc.joint_deviation(loops["learned"].log, loops[ref_name].log)
        st = cc.states_of(loops["learned"].log, robot, reference, learner.gains, stride)
        ua, h = _true_torques(true_robot, st, learner, friction)
        ul = cc.learned_torques(learner, st)
        err = cc.relative(ul, ua)
        err_dyn = cc.relative(ul - h, ua - h)
    else:
        out["joint_dev_rad"] = None
    s, sd = cc.stats(err), cc.stats(err_dyn)
    out.update(
        median_rel_torque_err=s["median"],
        p95_rel_torque_err=s["p95"],
        median_rel_torque_err_dynamic=sd["median"],
        p95_rel_torque_err_dynamic=sd["p95"],
    )
    out["_loops"], out["_torque_err"] = loops, err
    return out


def _true_torques(true_robot, st, learner, friction):
    from osc.laws import pointwise_optimal

    fr = np.broadcast_to(np.asarray(friction, dtype=float), (true_robot.nv,))
    ua, h = np.empty_like(st.q), np.empty_like(st.q)
    for i in range(len(st.t)):
        snap = true_robot.kinematics(st.q[i], st.v[i])
        snap = snap._replace(h=snap.h + fr * snap.v)
        ua[i] = pointwise_optimal(snap, st.xdd_ref[i], learner.metric, learner.posture(snap)).u
        h[i] = snap.h
    return ua, h


def osc_experiment(
    metric: str = "khatib",
    minutes: float = 10.0,
    babble_s: float = 60.0,
    seed: int = 0,
    cycles: float = 3,
    payload: float = 0.0,
    friction: float = 0.0,
    null_amplitude: float = 0.0,
    null_gain: float | tuple = 20.0,
    reward: bool = True,
    payload_change: float | None = None,
    probe_s: float = 60.0,
    tau_sigma2: float = 0.5,
    babble_reward: bool | None = None,
    babble_noise: str | None = None,
    **overrides,
) -> dict:
    """Learn operational-space control on the panda (module docstring) and evaluate it.

    Args:
        metric: ``"khatib"`` or ``"resolved_acceleration"`` (``"min_torque"`` runs but is not tuned).
        minutes: simulated experience [min], babbling included (rounded to reference periods).
        babble_s: Cartesian-impedance babbling at the start [s].
        payload, friction: the plant's unknown payload [kg] at the tool point and viscous friction
            [N m s/rad]; the learner and the nominal analytic law keep the nominal model.
        null_amplitude, null_gain: joint-space motion of the babbler [rad] and its gain [N m/rad]
            (a wrong null-space bootstrap, :class:`~learning.panda.CartesianBabbling`).
        reward: False is the ablation (plain regression).
        payload_change: add this payload [kg] half way through the online phase (the plant then
            has ``payload + payload_change``); reports ``recovery_s``.
        probe_s: learning-curve probe interval [s].
        babble_reward: reward weighting while babbling (default: ``reward``); False fits the
            babbled inverse model by plain regression and leaves the repair of its resolution to
            the on-line phase.
        babble_noise: metric shaping the babbling noise (default the learner's, except
            ``"khatib"`` for ``metric="resolved_acceleration"``: its ``L = M`` left the wrist
            unidentified and the babbled law diverged 1.3-2.7 s after hand-over; see
            :func:`~learning.panda.train_osc`).
        overrides: :class:`~learning.learner.LearnerConfig` fields on top of :data:`PANDA_OSC`.

    Report keys (JSON-ready): those of :func:`evaluate_osc`, ``rmse_after_babbling_m`` (the
    learned law right after babbling, exploration off, same plant), ``curve`` (``t_s``,
    ``samples``, ``median_rel_torque_err`` and ``median_rel_torque_err_dynamic`` (against
    ``||u* - h||``) on the true-model analytic loop's states (those of the initial plant: after a
    payload change they measure the distance to the old law), ``rmse_track_m``: the
    on-line tracking RMS with exploration over the last probe interval), ``recovery_s``,
    ``n_receptive_fields``, ``diverged_during_training_s``, ``wall_s``; the learner under
    ``"_learner"``.
    """
    t_wall = time.perf_counter()
    robot = robots.load("panda")
    ref = default_reference(robot)
    cfg = {**PANDA_OSC, **overrides, "metric": metric, "reward": reward}
    learner = ProjectedOSC(robot, None, seed, tau_sigma2=tau_sigma2, **cfg)
    babble_s = _periods(babble_s, ref.period)
    total = _periods(minutes * 60.0, ref.period)
    sim = _plant(robot, payload, friction)
    bab = CartesianBabbling(null_amplitude=null_amplitude, null_gain=null_gain)
    shared = _shared_states(learner, ref, payload, friction)
    curve = {
        "t_s": [],
        "samples": [],
        "median_rel_torque_err": [],
        "median_rel_torque_err_dynamic": [],
        "rmse_track_m": [],
    }
    out = {"robot": "panda", "metric": metric, "reward": reward, "payload_kg": payload, "friction": friction}
    learner.config.reward = reward if babble_reward is None else babble_reward
    if babble_noise is None and metric == "resolved_acceleration":
        babble_noise = "khatib"
    hist = train_osc(learner, sim, ref, babble_s, 0.0, bab, SIGMA_BABBLE, seed=seed + 1000, babble_noise=babble_noise)
    learner.config.reward = reward
    _probe(curve, learner, shared, sim, hist)
    after = evaluate_osc(copy.deepcopy(learner), ref, sim.q, sim.v, 2, payload, friction)
    out["rmse_after_babbling_m"] = after["rmse_learned_m"]
    out["median_rel_torque_err_after_babbling"] = after["median_rel_torque_err"]
    done, change_at, errs = babble_s, None, []
    plant_payload = payload
    while done < total - 1e-9 and hist.diverged_at is None:
        if payload_change and change_at is None and done >= babble_s + (total - babble_s) / 2:
            change_at, plant_payload = done, payload + payload_change
            q, v = sim.q, sim.v
            sim = _plant(robot, plant_payload, friction)
            sim.reset(q, v)
        chunk = min(_periods(probe_s, ref.period), total - done)
        hist = train_osc(learner, sim, ref, 0.0, chunk, bab, seed=seed + 1000, every=10)
        errs.append(np.asarray(hist.err))
        done += chunk
        _probe(curve, learner, shared, sim, hist, t=done)
    ev = evaluate_osc(learner, ref, sim.q, sim.v, cycles, plant_payload, friction)
    out.update({k: v for k, v in ev.items() if not k.startswith("_")})
    out.update(
        sim_s=done,
        babble_s=babble_s,
        eval_cycles=cycles,
        n_receptive_fields=learner.fields.n_fields_,
        diverged_during_training_s=hist.diverged_at,
        tau=learner.tau,
        curve=curve,
    )
    if payload_change:
        out.update(payload_change_kg=payload_change, payload_change_at_s=change_at)
        out["recovery_s"] = _recovery(np.concatenate(errs) if errs else np.array([]), babble_s, change_at, ref.period)
    out["wall_s"] = time.perf_counter() - t_wall
    out["_eval"], out["_learner"] = ev, learner
    return out


def _shared_states(learner, ref, payload=0.0, friction=0.0, cycles: float = 2):
    """Test states of the learning curve: the true-model analytic closed loop on the plant
    (every 20th step of its second cycle), with the true-model torques ``u*`` and ``h`` there."""
    robot = learner.robot
    true_robot = robot.with_payload(payload) if payload > 0 else robot
    ctrl = TrueModelController(true_robot, ref, learner.metric, learner.posture, learner.gains, friction)
    res = track(robot, ctrl, ref, cycles, sim=_plant(robot, payload, friction), warmup_cycles=1)
    st = cc.states_of(res.log, robot, ref, learner.gains, stride=20)
    return (st, *_true_torques(true_robot, st, learner, friction))


def _probe(curve, learner, shared, sim, hist, t=None):
    st, ua, h = shared
    ul = cc.learned_torques(learner, st)
    curve["t_s"].append(sim.time if t is None else t)
    curve["samples"].append(learner.samples)
    curve["median_rel_torque_err"].append(float(np.median(cc.relative(ul, ua))))
    curve["median_rel_torque_err_dynamic"].append(float(np.median(cc.relative(ul - h, ua - h))))
    e = np.asarray(hist.err)
    curve["rmse_track_m"].append(float(np.sqrt(np.mean(e**2))) if len(e) and hist.phase and hist.phase[-1] else None)


def _recovery(err, start_s, change_s, period, dt_row=0.01, factor=2.0) -> float | None:
    """Time [s] after the payload change until the one-period rolling RMS of the on-line error
    is back within ``factor`` x its value over the period before the change (None: never)."""
    if change_s is None or len(err) == 0:
        return None
    w = int(round(period / dt_row))
    i0 = int(round((change_s - start_s) / dt_row))
    if i0 < w or i0 >= len(err):
        return None
    before = float(np.sqrt(np.mean(err[i0 - w : i0] ** 2)))
    sq = np.concatenate([[0.0], np.cumsum(err**2)])
    for i in range(i0 + w, len(err) + 1):
        if math.sqrt((sq[i] - sq[i - w]) / w) <= factor * before:
            return (i - i0) * dt_row
    return None


HEAVY_JOINTS_PULL = (20.0, 20.0, 20.0, 20.0, 0.0, 0.0, 0.0)
"""Null-space pull of the wrong bootstrap [N m/rad]: shoulder and elbow only. A pull on the light
wrist joints (or a constant offset) took the babbled region away from the analytic loop's states
and every learner diverged 1.5-40 s after hand-over."""
CONSISTENCY_OSC = {"width_q": 0.1, "forgetting": 0.999}
"""Settings of the consistency test: with 0.05 rad / 0.9999 the rewarded learner diverged 4 s
after hand-over from the wrong bootstrap (the repair moves the posture by up to 0.15 rad into
fields allocated by extrapolation); 0.1 rad / 0.999 covers it."""


def consistency_experiment(
    minutes: float = 5.0, null_amplitude: float = 0.2, seed: int = 0, cycles: float = 3, **overrides
) -> dict:
    """Item 2 of issue 6: bootstrap from a babbler with a joint-space null-space pull
    (:data:`HEAVY_JOINTS_PULL`: a wrong resolution, on average a stiffer posture whose analytic
    closed loop deviates 0.15 rad from the true one), then learn on-line with and without
    reward weighting; a second rewarded learner from another bootstrap (seed + 1, amplitude
    x 1.5, pull x 2) is compared with the first on shared states. ``overrides`` go on top of
    :data:`CONSISTENCY_OSC`. Returns ``{"reward": report, "no_reward": report, "reward_b":
    report, "two_learner_disagreement*": ...}`` (reports of :func:`osc_experiment`; the
    disagreement is ``||u_a - u_b|| / ||u*||`` and, ``*_dynamic``, over ``||u* - h||``)."""
    kw = dict(minutes=minutes, cycles=cycles, **{**CONSISTENCY_OSC, **overrides})
    pull = np.asarray(HEAVY_JOINTS_PULL)
    runs = {
        "reward": osc_experiment(null_amplitude=null_amplitude, null_gain=tuple(pull), seed=seed, **kw),
        "no_reward": osc_experiment(
            null_amplitude=null_amplitude, null_gain=tuple(pull), seed=seed, reward=False, **kw
        ),
        "reward_b": osc_experiment(null_amplitude=1.5 * null_amplitude, null_gain=tuple(2 * pull), seed=seed + 1, **kw),
    }
    a, b = runs["reward"]["_learner"], runs["reward_b"]["_learner"]
    st, ua, h = _shared_states(a, default_reference(a.robot))
    diff = np.linalg.norm(cc.learned_torques(a, st) - cc.learned_torques(b, st), axis=1)
    d = cc.stats(diff / np.linalg.norm(ua, axis=1))
    dd = cc.stats(diff / np.linalg.norm(ua - h, axis=1))
    out = {k: {kk: vv for kk, vv in r.items() if not kk.startswith("_")} for k, r in runs.items()}
    out.update(two_learner_disagreement=d["p95"], two_learner_disagreement_median=d["median"])
    out.update(two_learner_disagreement_max=d["max"], two_learner_disagreement_dynamic_median=dd["median"])
    out["two_learner_disagreement_dynamic_p95"] = dd["p95"]
    out["_runs"] = runs
    return out


def plot(r: dict, path) -> None:
    """Desired, learned and analytic task paths in the y-z plane (the seed's Fig. 1b style) and
    the learning curve of a report of :func:`velocity_experiment` or :func:`osc_experiment`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ev = r["_eval"]
    if "_learned" in ev:
        learned, analytic = ev["_learned"], ev["_analytic"]
        key = "median_rel_velocity_err"
    else:
        loops = ev["_loops"]
        learned, analytic = loops["learned"], loops.get("analytic_true", loops["analytic_nominal"])
        key = "median_rel_torque_err_dynamic"
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    xd = analytic.x_desired
    ax[0].plot(xd[:, 1], xd[:, 2], "g:", lw=3, label="desired")
    if learned is not None:
        ax[0].plot(learned.log.x[:, 1], learned.log.x[:, 2], "r--", lw=1, label="learned")
    ax[0].plot(analytic.log.x[:, 1], analytic.log.x[:, 2], "b-", lw=0.7, label="analytic")
    ax[0].set(xlabel="y [m]", ylabel="z [m]", aspect="equal", title="task paths, exploration off")
    ax[0].legend(fontsize=8)
    c = r["curve"]
    y = np.array([np.nan if v is None else v for v in c[key]], dtype=float)
    ax[1].semilogy(np.array(c["samples"]) / 1e3, y * 100, "o-")
    ax[1].set(xlabel="samples [thousands]", ylabel=f"{key} [%]", title="learning curve")
    fig.suptitle(f"panda {r.get('law', r.get('metric'))}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
