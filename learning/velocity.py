r"""Learned resolved-velocity control ``qd = f(q, xd_ref)`` (algorithms.md 4.8, check 18).

The PA-10 experiment of the seed's Fig. 1: learn the resolved-velocity law online from
relabelled samples, weighted by a velocity-level cost, and execute it through a joint servo
(:class:`osc.velocity.ResolvedVelocityController`: integrated ``q_d``, computed-torque servo).

**Model.** :class:`~learning.fields.ReceptiveFields` over ``q`` (width ``width`` rad, input
scaled to ``z = q / width`` so the local features are ``[xd; (q - c)/width; 1]`` and the ridge
acts evenly on all of them), each field affine in the task velocity ``xd`` with ``n`` outputs.
Near ``q`` the Jacobian is almost constant, so ``qd = theta_k^T [xd; 1]`` is nearly exact there
(spec 4.8).

**Samples** are relabelled with what happened: after the step, the *measured* joint velocity
``v1`` at ``q1`` and the task velocity it produced, ``xd1 = J(q1) v1`` -- an exact kinematic
identity, so every stored pair ``((q1, xd1), v1)`` is a valid sample of the inverse map
whatever the behaviour policy (the commanded velocity would leave a ~1 % servo inconsistency as
large as the null-space cost, spec 11).

**Weight** (spec 4.4, 4.6 at the velocity level). Cost ``c = (v1 - qd0)^T W (v1 - qd0)`` with the
posture preference ``qd0 = -k0 (q1 - q_rest)``, minus its minimum over all velocities that
produce the same ``xd1`` (a function of the regression inputs only, so by spec 4.6 item 3 it
does not bias the affine fixed point):

.. math::

    c^* = e^T (J W^{-1} J^T)^{-1} e,\quad e = \dot x_1 - J \dot q_0,\qquad
    c - c^* = \|P^W_N (\dot q_1 - \dot q_0)\|_W^2,\qquad
    \omega = \exp(-\tau (c - c^*))

``c - c*`` is exactly the W-norm of the null-space deviation from the W-optimal resolution
``qd = qd0 + W^-1 J^T (J W^-1 J^T)^-1 (xd - J qd0)`` (:func:`osc.velocity.resolved_velocity`).
``W = I`` needs no model at all; ``W = M`` uses the nominal inertia. ``tau`` is fixed from the
exploration scale, ``tau sigma^2 = tau_sigma2`` (spec 11: 0.5).

**Exploration** is white Gaussian ``sigma`` [rad/s] per joint, held for ``hold`` control steps
(a 100 Hz learning rate at a 1 kHz servo, as on the PA-10). Per-step noise is filtered away by
the servo before it shows in ``v1``; temporally correlated (low-pass) noise makes the local fits
follow the noise (spec 11).

**Bootstrap** without the analytic law: :class:`TransposeRate`, a Jacobian-transpose law
``qd = qd0 + g J^T (xd_ref - J qd0)`` with ``g = 1 / lambda_max(J J^T)`` (kinematics only;
it does not invert ``J``). Its null-space component is ``P_N qd0``, the same as Liegeois' law
for ``W = I``, but its task-space map is wrong by ``I - g J J^T``, which the relabelled data
correct.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from osc.evaluation import track
from osc.references import Reference
from osc.velocity import RateCommand, ResolvedVelocityController, get_weight
from robots.checks import as_vector
from robots.errors import InvalidValueError, SimulationError
from robots.simulation import Simulation

from .fields import ReceptiveFields

EXPONENT_CLIP = 30.0
"""Largest ``tau (c - c*)`` in the weight's exponent (c - c* >= 0, so weights are in (e^-30, 1])."""


@dataclasses.dataclass
class RateLearnerConfig:
    """Hyperparameters of :class:`LearnedRate` (the defaults are the measured best, see
    BENCHMARKS.md "Learning at 7 DoF").

    Attributes:
        weight: W of the cost, ``"identity"`` (no model) or ``"inertia"`` (nominal M).
        width: receptive-field width along each joint [rad]; THE knob of the map's accuracy.
        w_gen: allocate a field when no activation reaches this.
        w_active: blend/update threshold of the activation.
        forgetting: ``lambda`` of the field statistics.
        ridge: ``rho`` toward each field's initial parameters.
        sigma: exploration [rad/s] per joint, white, held for ``hold`` steps.
        hold: control steps per exploration sample.
        tau_sigma2: fixed ``tau sigma^2`` of the weight (``tau = tau_sigma2 / sigma^2``).
        reward: weight samples by the reward; False is plain regression (the ablation).
        k0: posture gain of ``qd0 = -k0 (q - q_rest)`` [1/s].
        q_rest: posture [rad], shape (n,); default ``robot.q_home``.
    """

    weight: str = "identity"
    width: float = 0.05
    w_gen: float = 0.3
    w_active: float = 1e-3
    forgetting: float = 0.9999
    ridge: float = 1e-2
    sigma: float = 0.05
    hold: int = 10
    tau_sigma2: float = 0.5
    reward: bool = True
    k0: float = 2.0
    q_rest: tuple | None = None

    def validate(self) -> None:
        get_weight(self.weight)
        for name in ("width", "tau_sigma2", "sigma"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise InvalidValueError(f"{name}: expected a finite value > 0, got {val}")
        for name in ("k0",):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise InvalidValueError(f"{name}: expected a finite value >= 0, got {val}")
        if int(self.hold) != self.hold or self.hold < 1:
            raise InvalidValueError(f"hold: expected an integer >= 1 control steps, got {self.hold}")


class LearnedRate:
    r"""The online learner of ``qd = f(q, xd)`` (see the module docstring).

    Args:
        robot: :class:`robots.Robot` (kinematics only, plus the nominal M for ``W = M``).
        config: :class:`RateLearnerConfig`; keyword overrides are applied on top of it.
        seed: seed or ``numpy.random.Generator`` of the exploration noise.

    Per control step: ``command(q, xd_ref)`` (allocates, explores), the plant steps, then
    ``observe(snap1)`` with the snapshot at the measured state after the step.
    ``predict(q, xd)`` is the pure learned law.
    """

    def __init__(self, robot, config: RateLearnerConfig | None = None, seed=None, **overrides) -> None:
        cfg = dataclasses.replace(config or RateLearnerConfig(), **overrides)
        cfg.validate()
        self.robot, self.config = robot, cfg
        self.n, self.m = robot.nv, robot.m
        self.weight = get_weight(cfg.weight)
        self.q_rest = robot.q_home.copy() if cfg.q_rest is None else as_vector(cfg.q_rest, self.n, "q_rest")
        # z = q / width with unit widths: features (q - c) / width, as scaled as xd and 1
        self.fields = ReceptiveFields(
            np.ones(self.n),
            self.m,
            self.n,
            w_gen=cfg.w_gen,
            w_active=cfg.w_active,
            forgetting=cfg.forgetting,
            ridge=cfg.ridge,
        )
        self.tau = cfg.tau_sigma2 / cfg.sigma**2
        self.rng = np.random.default_rng(seed)
        self._eps = np.zeros(self.n)
        self._calls = 0
        self.samples = 0
        self.last_omega = 1.0

    def _z(self, q) -> np.ndarray:
        return np.asarray(q, dtype=float) / self.config.width

    def qd0(self, q) -> np.ndarray:
        """Posture preference ``-k0 (q - q_rest)`` [rad/s], shape (n,)."""
        return -self.config.k0 * (np.asarray(q, dtype=float) - self.q_rest)

    def predict(self, q, xd) -> np.ndarray:
        """The learned law ``qd = f(q, xd)`` [rad/s], shape (n,); zero where no field is active."""
        return self.fields.predict(self._z(as_vector(q, self.n, "q")), as_vector(xd, self.m, "xd"))

    def support(self, q) -> float:
        """Largest field activation at ``q`` (0: no data near ``q``)."""
        w = self.fields.activations(self._z(as_vector(q, self.n, "q")))
        return float(w.max()) if len(w) else 0.0

    def command(self, q, xd_ref, explore: bool = True) -> np.ndarray:
        """``f(q, xd_ref) + eps`` [rad/s], shape (n,); ``eps`` white, redrawn every ``hold`` calls.
        Allocates a field at ``q`` if none reaches ``w_gen``."""
        local = self.fields.locate(self._z(q))
        return local.predict(np.asarray(xd_ref, dtype=float)) + self.noise(explore)

    def noise(self, explore: bool = True) -> np.ndarray:
        """The held exploration ``eps`` [rad/s] of this call (zero when ``explore`` is False)."""
        if not explore or self.config.sigma == 0:
            return np.zeros(self.n)
        if self._calls % self.config.hold == 0:
            self._eps = self.config.sigma * self.rng.standard_normal(self.n)
        self._calls += 1
        return self._eps

    def null_cost(self, snap) -> float:
        r"""``c - c* = (v - qd0)^T W (v - qd0) - e^T (J W^-1 J^T)^-1 e`` at the snapshot's
        ``(q, v)`` (module docstring); >= 0 up to round-off."""
        d = snap.v - self.qd0(snap.q)
        J = snap.J
        e = J @ d
        WinvJt = self.weight.inv_times(snap, J.T)
        c = float(d @ self.weight.matrix(snap) @ d)
        return c - float(e @ np.linalg.solve(J @ WinvJt, e))

    def observe(self, snap) -> float:
        """Learn from the measured state after a step: ``snap`` = kinematics at ``(q1, v1)``.
        The sample is ``((q1, J(q1) v1), v1)``. Returns its weight ``omega``."""
        local = self.fields.locate(self._z(snap.q))
        omega = 1.0
        if self.config.reward:
            omega = math.exp(-min(self.tau * max(self.null_cost(snap), 0.0), EXPONENT_CLIP))
        self.fields.update(local, snap.J @ snap.v, np.asarray(snap.v), omega)
        self.samples += 1
        self.last_omega = omega
        return omega


class TransposeRate:
    r"""Bootstrap law ``qd = qd0 + g J^T (xd_ref - J qd0)``, ``g = 1 / lambda_max(J J^T)``
    [rad/s] (module docstring): kinematics only, no inverse of ``J``."""

    def __call__(self, J, xd_ref, qd0) -> np.ndarray:
        JJt = J @ J.T
        g = 1.0 / np.linalg.eigvalsh(JJt)[-1]
        return qd0 + g * (J.T @ (xd_ref - J @ qd0))


class LearnedRateController(ResolvedVelocityController):
    r""":class:`osc.velocity.ResolvedVelocityController` with the learned law in step 2:
    ``qd_d = f(q_d, xd_ref) + eps``, or the :class:`TransposeRate` bootstrap while
    ``babbling`` is True. Same ``q_d`` integration and computed-torque servo as the analytic
    controller, so the two are measured on equal terms.

    Args:
        robot, reference, k, servo_kp, servo_kd, dt: as for the analytic controller (its
            ``weight``, ``k0`` and ``q_rest`` come from the learner).
        learner: :class:`LearnedRate`.
        explore: add the learner's exploration to the command.
        record: keep ``(t, q_d, xd_ref)`` of every call in ``self.inputs`` (for evaluation).
    """

    def __init__(
        self,
        robot,
        reference,
        learner: LearnedRate,
        k: float = 20.0,
        explore: bool = False,
        record: bool = False,
        **kwargs,
    ) -> None:
        super().__init__(robot, reference, learner.config.weight, k, learner.config.k0, learner.q_rest, **kwargs)
        self.learner, self.explore, self.babbling, self.record = learner, explore, False, record
        self.inputs: list = []
        self._bootstrap = TransposeRate()

    def rate(self, t: float, kin) -> RateCommand:
        target = self.reference.at(t)
        xd_ref = target.xd + self.k * (target.x - kin.x)
        if self.record:
            self.inputs.append((t, kin.q, xd_ref))
        if self.babbling:
            qd = self._bootstrap(kin.J, xd_ref, self.learner.qd0(kin.q)) + self.learner.noise(self.explore)
        else:
            qd = self.learner.command(kin.q, xd_ref, self.explore)
        return RateCommand(qd, math.nan, math.nan, 0.0, math.nan)

    def summary(self) -> dict:
        return {"n_receptive_fields": self.learner.fields.n_fields_}


@dataclasses.dataclass
class RateHistory:
    """Learning curve, one row per ``every`` steps: time [s], phase (0 bootstrap, 1 learned),
    task error of the integrated ``q_d`` and of the measured arm [m], fields, relative map
    error against the analytic law at the current input (diagnostic only), mean weight."""

    t: list = dataclasses.field(default_factory=list)
    phase: list = dataclasses.field(default_factory=list)
    err: list = dataclasses.field(default_factory=list)
    fields: list = dataclasses.field(default_factory=list)
    rel_err: list = dataclasses.field(default_factory=list)
    omega: list = dataclasses.field(default_factory=list)
    diverged_at: float | None = None

    def arrays(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in ("t", "phase", "err", "fields", "rel_err", "omega")}


DIVERGED_ERR_M = 0.2
"""Task error [m] beyond which a run counts as diverged."""


def analytic_rate_controller(learner: LearnedRate, reference, k: float = 20.0, **kwargs) -> ResolvedVelocityController:
    """The analytic W-weighted law with the learner's ``W``, ``k0`` and ``q_rest`` (diagnostics only)."""
    cfg = learner.config
    return ResolvedVelocityController(learner.robot, reference, cfg.weight, k, cfg.k0, learner.q_rest, **kwargs)


def train_rate(
    learner: LearnedRate,
    sim: Simulation,
    reference: Reference,
    bootstrap_s: float = 20.0,
    learn_s: float = 240.0,
    k: float = 20.0,
    every: int = 1000,
) -> tuple[RateHistory, LearnedRateController]:
    """Bootstrap with :class:`TransposeRate` for ``bootstrap_s`` then learn on-policy for
    ``learn_s`` [s], both with exploration, tracking ``reference`` from ``sim``'s state.

    The analytic law is evaluated every ``every`` steps for the learning curve only; it never
    enters the learner. Stops early on divergence (``RateHistory.diverged_at``).
    Returns the history and the controller (its ``q_d`` continues the run).
    """
    robot = learner.robot
    ctrl = LearnedRateController(robot, reference, learner, k, explore=True, dt=sim.dt)
    ana = analytic_rate_controller(learner, reference, k)
    hist = RateHistory()
    n_b, n_l = int(round(bootstrap_s / sim.dt)), int(round(learn_s / sim.dt))
    om = []
    for i in range(n_b + n_l):
        ctrl.babbling = i < n_b
        t = sim.time
        try:
            u = ctrl(t, sim.q, sim.v)
            sim.step(u)
        except SimulationError:
            hist.diverged_at = t
            break
        snap1 = robot.kinematics(sim.q, sim.v)
        om.append(learner.observe(snap1))
        if i % every == every - 1:
            kin = robot.kinematics(ctrl.q_d)
            target = reference.at(t)
            err = float(np.linalg.norm(target.x - snap1.x))
            xd_ref = target.xd + k * (target.x - kin.x)
            qa = ana.rate(t, kin).qd
            rel = float(np.linalg.norm(learner.predict(kin.q, xd_ref) - qa) / max(np.linalg.norm(qa), 1e-12))
            hist.t.append(sim.time)
            hist.phase.append(int(i >= n_b))
            hist.err.append(err)
            hist.fields.append(learner.fields.n_fields_)
            hist.rel_err.append(rel)
            hist.omega.append(float(np.mean(om)))
            om.clear()
            if not err <= DIVERGED_ERR_M:
                hist.diverged_at = t
                break
    return hist, ctrl


def evaluate_rate(
    learner: LearnedRate, reference, q0, v0, cycles: float = 3, k: float = 20.0, warmup_cycles: float = 1
) -> dict:
    """Learned (exploration off, no learning) and analytic closed loops from ``(q0, v0)`` at
    reference time 0, each through the same servo, measured by :func:`osc.evaluation.track`;
    the relative map error ``||f(q_d, xd_ref) - f*(q_d, xd_ref)|| / ||f*||`` at every input the
    learned loop saw. JSON-ready dict; the TrackResults under ``"_learned"``, ``"_analytic"``,
    the errors under ``"_rel_err"``."""
    robot = learner.robot
    ana = analytic_rate_controller(learner, reference, k)
    out = {}
    for label, ctrl in (
        ("analytic", ana),
        ("learned", LearnedRateController(robot, reference, learner, k, record=True)),
    ):
        sim = Simulation(robot)
        sim.reset(q0, v0)
        t0 = time.perf_counter()
        try:
            res = track(robot, ctrl, reference, cycles, sim=sim, warmup_cycles=warmup_cycles)
        except SimulationError:
            res = None
        out[f"_{label}"] = res
        out[f"rmse_{label}_m"] = None if res is None else res.metrics["rmse_m"]
        out[f"joint_drift_{label}_rad_per_cycle"] = None if res is None else res.metrics["joint_drift_rad_per_cycle"]
        out[f"wall_{label}_s"] = time.perf_counter() - t0
        if label == "learned":
            rel = np.array([_rel(learner, ana, t, q, xd) for t, q, xd in ctrl.inputs])
    steps = int(round(warmup_cycles * reference.period / sim.dt))
    rel_m = rel[steps:] if len(rel) > steps else rel
    out["median_rel_velocity_err"] = float(np.median(rel_m)) if len(rel_m) else None
    out["p95_rel_velocity_err"] = float(np.percentile(rel_m, 95)) if len(rel_m) else None
    la, aa = out["_learned"], out["_analytic"]
    out["joint_dev_rad"] = (
        None if la is None else float(np.max(np.abs(la.log.q[: len(aa.log.q)] - aa.log.q[: len(la.log.q)])))
    )
    out["n_receptive_fields"] = learner.fields.n_fields_
    out["_rel_err"] = rel
    return out


def _rel(learner, ana, t, q, xd_ref) -> float:
    kin = learner.robot.kinematics(q)
    qa = ana.rate(t, kin).qd
    return float(np.linalg.norm(learner.predict(q, xd_ref) - qa) / max(np.linalg.norm(qa), 1e-12))
