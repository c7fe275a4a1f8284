r"""Online learning of operational-space control with locally weighted RWR (algorithms.md 4.4-4.7, 10).

The learned law is a direct inverse model ``u = mu(q, qd, xdd)`` built from
:class:`~learning.fields.ReceptiveFields` over ``z = (q, qd)`` (or ``q`` alone, then ``qd`` is a
linear input), each field affine in ``[xdd; z - c_k; 1]``. Every control step (spec 4.7):

1. ``u = mu(z, xdd_ref) + sigma L xi``, ``xi ~ N(0, I)``; ``L L^T = N^{-1}`` (shaped, default,
   ``Metric.inv_factor``) or ``L = I`` (isotropic, the papers' form);
2. the simulator applies ``u``; the sample is **relabelled** with the task acceleration it really
   produced, ``xdd = J qacc + Jdot v`` (MuJoCo's measured ``qacc``), so every stored pair
   ``((z, xdd), u)`` is an exact sample of the inverse dynamics whatever the policy;
3. the immediate cost ``c = (u - u1)^T N (u - u1)`` uses the same posture preference ``u1`` as
   the analytic reference (:class:`osc.ModelFreePosture`), and the weight subtracts the
   **context baseline** of spec section 10, ``b = (mu_y - u1)^T N (mu_y - u1)`` with
   ``mu_y = mu(z, xdd)`` the model's own prediction at the realised acceleration:
   ``omega = exp(-tau (c - b))`` (exponent clipped to +-5; the spec's +-30 let single samples
   dominate right after a field allocation). ``b`` depends only on the regression
   inputs, so by spec 4.6 item 3 it does not bias the affine fixed point; what remains of
   ``c - b`` is the null-space term that pulls every field toward the N-optimal resolution.
   The literal form ``exp(-tau c)`` (``baseline=False``) fails on a gravity-loaded arm (spec 10);
4. ``tau = S0 / S1`` with ``S0 <- beta S0 + omega``, ``S1 <- beta S1 + omega |c - b|``, clipped;
5. the active fields are updated with weight ``w_k omega``.

**What the learner knows of the robot.** Kinematics only (``x``, ``J``, ``Jdot v`` from the
snapshot: the task definition) and, where the metric needs it (``khatib``: N = M^-1,
``resolved_acceleration``: N = M^-2), the *nominal* inertia ``M`` for the cost and the noise
shape. It never uses ``h``, ``g`` or any other analytic dynamics: task accuracy comes from the
relabelled data; an error in the nominal ``M`` only changes which redundancy resolution is
chosen. ``min_torque`` (N = I) needs no model at all.

The bootstrap is motor babbling (spec 4.7, 10): a model-free joint PD tracking random sums of
sinusoids around ``q_rest`` plus the same exploration, learning with the same reward.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from osc.metrics import get_metric
from osc.posture import ModelFreePosture, default_posture
from osc.references import DEFAULT_GAINS, Gains, reference_acceleration
from robots.errors import InvalidValueError, ModelFileError, SimulationError, UnknownNameError
from robots.files import load_npz, save_npz_atomic

from .fields import ReceptiveFields

FIELD_SPACES = ("q_qd", "q")
EXPLORATIONS = ("shaped", "isotropic")
FILE_FORMAT = "opspace.learning.LearnedOSC/1"


@dataclasses.dataclass
class LearnerConfig:
    """Hyperparameters of :class:`LearnedOSC` (spec section 10's settings are the defaults).

    Attributes:
        metric: ``"khatib"``, ``"resolved_acceleration"``, ``"min_torque"`` (or a Metric).
        field_space: ``"q_qd"`` (fields over (q, qd)) or ``"q"`` (over q; qd a linear input).
        width_q: field width along each joint angle [rad].
        width_qd: field width along each joint velocity [rad/s] (``"q_qd"`` only).
        w_gen: allocation threshold of the activation.
        w_active: blend threshold of the activation.
        w_update: update threshold of the activation.
        forgetting: ``lambda`` of the sufficient statistics.
        ridge: ``rho`` toward each field's initial parameters.
        sigma: exploration scale [N m^(1/2)-ish: the units of ``L xi`` times sigma are N m].
        exploration: ``"shaped"`` (``L L^T = N^-1``) or ``"isotropic"`` (``L = I``).
        reward: weight samples by the reward; False is plain regression (the ablation).
        baseline: subtract the context baseline (spec 10); False is the literal reward.
        tau0: initial temperature [1 / cost unit].
        tau_min, tau_max: clip of tau.
        beta: forgetting of the tau statistics S0, S1.
        exponent_clip: bound of ``|tau (c - b)|`` in the weight's exponent (one outlier sample
            with weight e^30 would dominate its fields' statistics for ~1/(1 - lambda) steps).
        q_rest: posture [rad], shape (n,); default ``robot.q_home``.
        kp0, kd0: posture gains of ``u1 = -kp0 (q - q_rest) - kd0 qd`` [N m/rad, N m s/rad],
            scalars or per joint. All three None: :func:`osc.posture.default_posture`, the
            posture the analytic controllers use (so learned and analytic share ``u1``).
    """

    metric: str = "khatib"
    field_space: str = "q_qd"
    width_q: float = 0.1
    width_qd: float = 0.5
    w_gen: float = 0.3
    w_active: float = 1e-3
    w_update: float = 1e-2
    forgetting: float = 0.999
    ridge: float = 1e-2
    sigma: float = 0.3
    exploration: str = "shaped"
    reward: bool = True
    baseline: bool = True
    tau0: float = 0.1
    tau_min: float = 1e-4
    tau_max: float = 1e3
    beta: float = 0.999
    exponent_clip: float = 5.0
    q_rest: tuple | None = None
    kp0: float | tuple | None = None
    kd0: float | tuple | None = None

    def validate(self) -> None:
        if self.field_space not in FIELD_SPACES:
            raise UnknownNameError("field space", self.field_space, FIELD_SPACES)
        if self.exploration not in EXPLORATIONS:
            raise UnknownNameError("exploration", self.exploration, EXPLORATIONS)
        get_metric(self.metric)
        for name in ("width_q", "width_qd", "tau0", "tau_min", "tau_max"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val > 0):
                raise InvalidValueError(f"{name}: expected a finite value > 0, got {val}")
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise InvalidValueError(f"sigma: expected a finite value >= 0, got {self.sigma}")
        if not 0 < self.beta < 1:
            raise InvalidValueError(f"beta: expected 0 < beta < 1, got {self.beta}")


class LearnedOSC:
    r"""The online learner and the learned law (see the module docstring).

    Args:
        robot: :class:`robots.Robot` (kinematics and the nominal M only are used).
        config: :class:`LearnerConfig`; keyword overrides are applied on top of it.
        seed: seed or ``numpy.random.Generator`` of the exploration noise.

    Use ``command(snap, xdd_ref)`` then ``observe(qacc)`` once per step to learn;
    ``predict(snap, xdd)`` is the pure learned law (no exploration, no learning). As a
    controller ``u = learner(t, q, v)`` it tracks ``self.reference`` with exploration off.
    """

    def __init__(
        self, robot, config: LearnerConfig | None = None, seed=None, reference=None, gains=DEFAULT_GAINS, **overrides
    ):
        cfg = dataclasses.replace(config or LearnerConfig(), **overrides)
        cfg.validate()
        self.robot, self.config = robot, cfg
        self.metric = get_metric(cfg.metric)
        n, m = robot.nv, robot.m
        self.n, self.m = n, m
        if cfg.q_rest is None and cfg.kp0 is None and cfg.kd0 is None:
            self.posture = default_posture(robot, self.metric.name)
        else:
            q_rest = robot.q_home if cfg.q_rest is None else np.asarray(cfg.q_rest, dtype=float)
            self.posture = ModelFreePosture(
                q_rest, 25.0 if cfg.kp0 is None else cfg.kp0, 10.0 if cfg.kd0 is None else cfg.kd0
            )
        if cfg.field_space == "q_qd":
            widths = np.r_[np.full(n, cfg.width_q), np.full(n, cfg.width_qd)]
            n_ctx = m
        else:
            widths, n_ctx = np.full(n, cfg.width_q), m + n
        self.fields = ReceptiveFields(
            widths, n_ctx, n, cfg.w_gen, cfg.w_active, cfg.w_update, cfg.forgetting, cfg.ridge
        )
        self.reference, self.gains = reference, Gains(*gains)
        self.rng = np.random.default_rng(seed)
        self.tau = cfg.tau0
        self._S0, self._S1 = 1.0, 1.0 / cfg.tau0
        self._E1, self._E2, self._E0 = 1.0, 1.0, 1.0  # forgotten sums of omega, omega^2, 1 (ESS)
        self._pending = None
        self.last_omega = 1.0
        self.samples = 0

    # -- the law ---------------------------------------------------------------------------------
    def _inputs(self, snap):
        if self.config.field_space == "q_qd":
            return np.concatenate([snap.q, snap.v]), None
        return snap.q, snap.v

    def _ctx(self, xdd, extra):
        return xdd if extra is None else np.concatenate([xdd, extra])

    def predict(self, snap, xdd) -> np.ndarray:
        """The learned law ``u = mu(q, qd, xdd)`` [N m], shape (n,), at snapshot ``snap`` and task
        acceleration ``xdd`` [m/s^2], shape (m,). Zero where no field is active."""
        z, extra = self._inputs(snap)
        return self.fields.predict(z, self._ctx(np.asarray(xdd, dtype=float), extra))

    def command(self, snap, xdd_ref, explore: bool = True) -> np.ndarray:
        """The command for this step, ``mu(z, xdd_ref) + sigma L xi`` [N m], shape (n,); allocates
        a field if needed and remembers what :meth:`observe` needs."""
        z, extra = self._inputs(snap)
        local = self.fields.locate(z)
        u = local.predict(self._ctx(xdd_ref, extra))
        return self._explore(snap, u, local, xdd_ref, extra, explore)

    def _explore(self, snap, u, local, xdd_ref, extra, explore):
        if explore and self.config.sigma > 0:
            xi = self.rng.standard_normal(self.n)
            u = u + self.config.sigma * (
                self.metric.inv_factor(snap) @ xi if self.config.exploration == "shaped" else xi
            )
        self._pending = (snap, local, u, xdd_ref, extra)
        return u

    def record(self, snap, u) -> None:
        """Remember an externally chosen command ``u`` (e.g. the babbling PD) for :meth:`observe`."""
        z, extra = self._inputs(snap)
        self._pending = (snap, self.fields.locate(z), np.asarray(u, dtype=float), None, extra)

    def observe(self, qacc) -> float:
        """Learn from the pending command: relabel with ``xdd = J qacc + Jdot v`` (``qacc``
        [rad/s^2], shape (n,), the simulator's measured acceleration) and update the active
        fields. Returns the sample weight ``omega``."""
        if self._pending is None:
            raise InvalidValueError("observe() needs a command() or record() first")
        snap, local, u, _, extra = self._pending
        self._pending = None
        xdd = snap.J @ qacc + snap.Jdot_v
        s = self._ctx(xdd, extra)
        omega = self._weight(snap, u, local.predict(s)) if self.config.reward else 1.0
        self.fields.update(local, s, u, omega)
        self.samples += 1
        self.last_omega = omega
        return omega

    def _weight(self, snap, u, mu_y) -> float:
        cfg = self.config
        u1 = self.posture(snap)
        N = self.metric.matrix(snap)
        e = u - u1
        c = float(e @ N @ e)
        if cfg.baseline:
            eb = mu_y - u1
            c -= float(eb @ N @ eb)
        clip = cfg.exponent_clip
        omega = math.exp(max(-clip, min(clip, -self.tau * c)))
        b = cfg.beta
        self._S0 = b * self._S0 + omega
        self._S1 = b * self._S1 + omega * abs(c)
        self.tau = min(max(self._S0 / self._S1, cfg.tau_min), cfg.tau_max)
        self._E0, self._E1, self._E2 = b * self._E0 + 1.0, b * self._E1 + omega, b * self._E2 + omega * omega
        return omega

    @property
    def ess_fraction(self) -> float:
        """Running effective sample size of the reward weights over the recent window, as a
        fraction of the window (1: uniform weights; near 0: a few samples dominate)."""
        return self._E1 * self._E1 / (self._E2 * self._E0)

    def xdd_ref(self, t: float, snap) -> np.ndarray:
        """Desired task acceleration [m/s^2] of ``self.reference`` at time ``t`` [s]."""
        return reference_acceleration(self.reference.at(t), snap.x, snap.J @ snap.v, self.gains)

    def __call__(self, t: float, q, v) -> np.ndarray:
        """Controller interface ``u = learner(t, q, v)``: the learned law on ``self.reference``,
        exploration and learning off."""
        if self.reference is None:
            raise InvalidValueError("LearnedOSC has no reference to track: pass reference= or set .reference")
        snap = self.robot.kinematics(q, v)
        return self.predict(snap, self.xdd_ref(t, snap))

    def summary(self) -> dict:
        """Learner state for reports: fields, temperature, ESS fraction, samples seen."""
        return {
            "n_receptive_fields": self.fields.n_fields_,
            "tau": self.tau,
            "ess_fraction": self.ess_fraction,
            "samples": self.samples,
        }

    # -- persistence -----------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the learned law to ``path`` (.npz) atomically. :meth:`load` restores
        identical predictions."""
        cfg = {k: v for k, v in dataclasses.asdict(self.config).items()}
        cfg.update(q_rest=self.posture.q_rest.tolist(), kp0=self.posture.kp.tolist(), kd0=self.posture.kd.tolist())
        if not isinstance(cfg["metric"], str):
            raise InvalidValueError("save: only named metrics can be saved")
        arrays = self.fields.state()
        arrays.update(
            format=np.array(FILE_FORMAT),
            robot=np.array(self.robot.name),
            shape=np.array([self.n, self.m]),
            config=np.array(repr(cfg)),
            gains=np.array(list(self.gains), dtype=float),
            tau=np.array(self.tau),
            running=np.array([self._S0, self._S1, self._E0, self._E1, self._E2, self.samples], dtype=float),
        )
        save_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path, robot, reference=None) -> LearnedOSC:
        """Read a learner written by :meth:`save` for ``robot``; a corrupt file, another
        format or a model of another robot raise :class:`~robots.errors.ModelFileError`."""
        import ast

        arrays = load_npz(path, ("format", "robot", "shape", "config", "gains", "tau"))
        if str(arrays["format"]) != FILE_FORMAT:
            raise ModelFileError(f"{path}: format {str(arrays['format'])!r}, expected {FILE_FORMAT!r}")
        if str(arrays["robot"]) != robot.name or arrays["shape"].tolist() != [robot.nv, robot.m]:
            raise ModelFileError(
                f"{path}: a model of robot {str(arrays['robot'])!r} (n, m) = {arrays['shape'].tolist()}, "
                f"expected {robot.name!r} ({robot.nv}, {robot.m})"
            )
        try:
            cfg = LearnerConfig(**ast.literal_eval(str(arrays["config"])))
        except (ValueError, SyntaxError, TypeError) as exc:
            raise ModelFileError(f"{path}: unreadable learner configuration ({exc})") from exc
        learner = cls(robot, cfg, reference=reference, gains=Gains(*arrays["gains"].tolist()))
        fields = ReceptiveFields.from_state(arrays)
        if fields.n_features != learner.fields.n_features or fields.n_z != learner.fields.n_z:
            raise ModelFileError(f"{path}: receptive fields do not match the configuration")
        learner.fields = fields
        learner.tau = float(arrays["tau"])
        if "running" in arrays and arrays["running"].shape == (6,):
            s0, s1, e0, e1, e2, samples = arrays["running"].tolist()
            learner._S0, learner._S1, learner._E0, learner._E1, learner._E2 = s0, s1, e0, e1, e2
            learner.samples = int(samples)
        return learner


# -- training ------------------------------------------------------------------------------------
@dataclasses.dataclass
class Babbling:
    """Motor babbling (spec 10): joint PID ``u = kp e + kd de/dt + ki int e``, ``e = q_b - q``, [N m] tracking
    ``q_b = q_rest + sum_j a_j sin(2 pi f_j t + phi_j)`` per joint (``n_sines`` terms with
    amplitudes uniform in [0, amplitude] rad and frequencies uniform in [f_min, f_max] Hz), plus
    the learner's exploration. A linear window ramps the excursion in and out so the arm
    starts and ends at rest near ``q_rest``; the integral term (model-free, not in the spec's
    prototype) removes the gravity sag of the PD (0.16 m at the tool on planar3), so the
    learned law takes over on the reference instead of 0.16 m away from it."""

    amplitude: float = 0.15
    f_min: float = 0.05
    f_max: float = 0.4
    n_sines: int = 3
    kp: float = 300.0
    kd: float = 35.0
    ki: float = 300.0
    ramp_s: float = 2.0

    def plan(self, q_rest, duration, rng):
        n = len(q_rest)
        a = rng.uniform(0, self.amplitude, (self.n_sines, n)) / math.sqrt(self.n_sines)
        f = rng.uniform(self.f_min, self.f_max, (self.n_sines, n))
        ph = rng.uniform(0, 2 * math.pi, (self.n_sines, n))
        w = 2 * math.pi * f

        def target(t):
            ramp = min(1.0, t / self.ramp_s, max(0.0, (duration - t) / self.ramp_s))
            s = np.sin(w * t + ph)
            return q_rest + ramp * (a * s).sum(0), ramp * (a * w * np.cos(w * t + ph)).sum(0)

        return target


@dataclasses.dataclass
class History:
    """Learning curve, one row per ``every`` steps: time [s], phase (0 babbling, 1 tracking),
    task error [m], fields, tau, ESS fraction."""

    t: list = dataclasses.field(default_factory=list)
    phase: list = dataclasses.field(default_factory=list)
    err: list = dataclasses.field(default_factory=list)
    fields: list = dataclasses.field(default_factory=list)
    tau: list = dataclasses.field(default_factory=list)
    ess: list = dataclasses.field(default_factory=list)
    diverged_at: float | None = None
    """Simulated time [s] after hand-over at which tracking diverged (None: it did not)."""

    def arrays(self) -> dict:
        return {k: np.asarray(getattr(self, k)) for k in ("t", "phase", "err", "fields", "tau", "ess")}

    def add(self, t: float, phase: int, err: float, learner) -> None:
        """Append one row: time [s], phase, task error [m] and the learner's state."""
        self.t.append(t)
        self.phase.append(phase)
        self.err.append(err)
        self.fields.append(learner.fields.n_fields_)
        self.tau.append(learner.tau)
        self.ess.append(learner.ess_fraction)


class SoftStart:
    r"""``reference`` on a clock that starts at rest: ``x_d(s(t))`` with
    ``s'(t) = (1 - cos(pi t / T)) / 2`` for ``t < T`` (``T = ramp_s``), then ``s = t - T / 2``.

    Desired velocity and acceleration start at zero (``xd = x_d' s'``,
    ``xdd = x_d'' s'^2 + x_d' s''``), so the learned law takes over from babbling without the
    step in ``xdd_ref`` (``K_d |xd_d(0)|`` ~ 18 m/s^2 on the planar figure-eight) that would throw
    the arm out of the babbled states. With ``T`` = two periods, the phase after the ramp is
    that of ``reference`` at the same time modulo a period.
    """

    def __init__(self, reference, ramp_s: float) -> None:
        if not (math.isfinite(ramp_s) and ramp_s >= 0):
            raise InvalidValueError(f"ramp_s: expected a finite value >= 0 s, got {ramp_s}")
        self.reference, self.ramp_s = reference, float(ramp_s)
        self.period = getattr(reference, "period", math.inf)

    def at(self, t: float):
        T = self.ramp_s
        if t >= T:
            return self.reference.at(t - T / 2)
        a = math.pi * t / T
        s = t / 2 - T / (2 * math.pi) * math.sin(a)
        sd, sdd = (1 - math.cos(a)) / 2, math.pi / (2 * T) * math.sin(a)
        tg = self.reference.at(s)
        return type(tg)(tg.x, tg.xd * sd, tg.xdd * sd * sd + tg.xd * sdd)


DIVERGED_ERR_M = 0.2
"""Task error [m] beyond which an online run counts as diverged (the figure-eight spans 0.8 m)."""


def train(
    learner: LearnedOSC,
    sim,
    reference,
    babble_s: float = 60.0,
    track_s: float = 300.0,
    babbling: Babbling | None = None,
    seed=None,
    progress=None,
    every: int = 100,
    ramp_s: float = 8.0,
    hold_s: float = 0.0,
) -> History:
    """Babble for ``babble_s`` then learn online while tracking ``reference`` for ``track_s`` [s].

    The reference clock starts at hand-over (``t_ref = sim.time - babble_s``) through
    :class:`SoftStart` with ``ramp_s`` (0: none), so at the end of the run the reference is at
    ``reference.at(track_s - ramp_s / 2)``; with ``ramp_s`` two periods and ``track_s`` whole
    periods that is phase 0, where :func:`learning.consistency.closed_loops` starts. With
    ``hold_s`` > 0 the learned law first holds the reference's start point ``x_d(0)`` at rest
    for ``hold_s`` (on-policy learning in a calm regime: the reward settles the null space
    before the arm moves; the figure-eight then starts ``hold_s`` later). The run stops
    early when tracking diverges (task error > :data:`DIVERGED_ERR_M`, or a simulation error);
    ``History.diverged_at`` then says when. ``progress(dt_sim, learner, err)`` is called every
    ``every`` steps (e.g. a tqdm bar).
    """
    robot, dt = learner.robot, sim.dt
    rng = np.random.default_rng(seed)
    plan = (babbling or Babbling()).plan(learner.posture.q_rest, babble_s, rng)
    bab = babbling or Babbling()
    learner.reference = reference
    schedule = SoftStart(reference, ramp_s) if ramp_s > 0 else reference
    start = reference.at(0.0)
    hold = type(start)(start.x, np.zeros_like(start.xd), np.zeros_like(start.xdd))
    hist = History()
    n_b, n_t = int(round(babble_s / dt)), int(round(track_s / dt))
    err = 0.0
    e_int = np.zeros(robot.nv)
    for k in range(n_b + n_t):
        t = sim.time
        snap = robot.kinematics(sim.q, sim.v)
        if k < n_b:
            qb, qdb = plan(t)
            e_int += (qb - snap.q) * dt
            u = bab.kp * (qb - snap.q) + bab.kd * (qdb - snap.v) + bab.ki * e_int
            u = learner._explore(snap, u, None, None, None, True) if learner.config.sigma > 0 else u
            learner.record(snap, u)
        else:
            t_ref = t - n_b * dt
            target = hold if t_ref < hold_s else schedule.at(t_ref - hold_s)
            err = float(np.linalg.norm(target.x - snap.x))
            if err > DIVERGED_ERR_M or not math.isfinite(err):
                hist.diverged_at = t_ref
                break
            u = learner.command(snap, reference_acceleration(target, snap.x, snap.J @ snap.v, learner.gains))
        try:
            sim.step(u)
        except SimulationError:
            hist.diverged_at = t - n_b * dt if k >= n_b else 0.0
            break
        learner.observe(sim.qacc)
        if k % every == every - 1:
            hist.add(sim.time, int(k >= n_b), err, learner)
            if progress is not None:
                progress(every * dt, learner, err)
    return hist
