r"""The one online learner: locally weighted reward-weighted regression of a control law
(Peters & Schaal, RSS 2006 / ICML 2007 / IJRR 2008; Peters & Nguyen-Tuong, ICRA 2008).

:class:`OnlineRWR` learns a direct inverse model ``y = mu(z, s)`` over
:class:`~learning.fields.ReceptiveFields`: ``z`` the joint state the fields live on, ``s`` the
context the local models are affine in, ``y`` the output. Every control step:

1. **act**: ``y = mu(z, s_ref) + eps`` (:meth:`OnlineRWR.act`; a field is allocated where none
   is active), or an outside behaviour's command is :meth:`~OnlineRWR.record`-ed (babbling);
2. the plant steps;
3. **relabel** (:meth:`OnlineRWR.observe`): the sample is what really happened, so every stored
   pair is an exact sample of the inverse map whatever the behaviour was;
4. **weight**: ``omega = exp(-tau c)`` of an excess cost ``c`` of the sample (the reward);
5. **update** the active fields with weight ``w_k omega`` (:mod:`learning.rwr`).

Public extension points, each a small object (this module and :mod:`learning.weighting`):

==================  ==========================================================================
``inputs``          :class:`JointInputs`: ``z`` = ``(q, qd)`` or ``q`` (then ``qd`` may be a
                    linear input of the context), optionally scaled by the field width
``relabelling``     :class:`TaskAcceleration` (output torque ``u``; context the realised
                    ``xdd = J qacc + Jdot v``) or :class:`MeasuredVelocity` (output the measured
                    joint velocity ``v1`` after the step; context ``xd1 = J(q1) v1``)
``weighting``       :class:`~learning.weighting.ContextBaseline`,
                    :class:`~learning.weighting.ProjectedNullSpace`,
                    :class:`~learning.weighting.VelocityNullSpace` (or ``None``: plain regression)
``exploration``     :class:`~learning.exploration.Gaussian` (shaped by the metric or isotropic)
                    or :class:`~learning.exploration.HeldWhite`
==================  ==========================================================================

:func:`make_learner` assembles them from a :class:`LearnerConfig` -- the one configuration of
every learner, saved with it. What the learner knows of the robot: kinematics (``x``, ``J``,
``Jdot v``: the task definition) and, for metrics that need it, the *nominal* inertia ``M`` in
its cost and exploration shape; never ``h``, ``g`` or other analytic dynamics.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import math
from typing import NamedTuple

import numpy as np

from osc.metrics import get_metric
from osc.posture import ModelFreePosture, default_posture
from osc.velocity import get_weight
from robots.checks import as_vector
from robots.errors import InvalidValueError, ModelFileError, UnknownNameError
from robots.files import load_npz, save_npz_atomic

from .exploration import Gaussian, HeldWhite
from .fields import ReceptiveFields
from .rwr import RunningESS
from .weighting import ContextBaseline, ProjectedNullSpace, VelocityNullSpace

FILE_FORMAT = "opspace.learning.OnlineRWR/2"
OUTPUTS = ("torque", "velocity")
FIELD_SPACES = ("q_qd", "q")
EXPLORATIONS = ("shaped", "isotropic", "held")
WEIGHTINGS = ("baseline", "literal", "projected", "velocity")
class ObservationError(InvalidValueError):
    """An observation that is no physical sample (non-physical acceleration): nothing is stored."""


MAX_QACC = 1e6
"""Largest joint acceleration [rad/s^2] a relabelled sample may carry; beyond it ``observe``
refuses the sample (1e6 rad/s^2 is a full turn in 3.5 ms from rest: no arm does that)."""


# -- configuration ---------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Hyperparameters of every online learner (defaults: the planar operational-space learner).

    Attributes:
        output: ``"torque"`` (operational-space control, ``u = mu(q, qd, xdd)``) or
            ``"velocity"`` (resolved velocity, ``qd = mu(q, xd)``).
        metric: cost metric N of a torque learner (a name of :data:`osc.metrics.METRICS`).
        weight: cost weight W of a velocity learner (``"identity"`` or ``"inertia"``).
        field_space: ``"q_qd"`` (fields over (q, qd)) or ``"q"`` (over q).
        velocity_input: with ``field_space="q"``, append ``qd`` to the context (torque learners).
        scale_inputs: use ``z = q / width_q`` with unit widths (the local features are then
            ``(q - c) / width``, as scaled as the context; the ridge acts evenly on them).
        width_q: field width along each joint angle [rad].
        width_qd: field width along each joint velocity [rad/s] (``"q_qd"`` only).
        w_gen, w_active, w_update: allocation, blend and update thresholds of the activation.
        forgetting: ``lambda`` of the field statistics.
        ridge: ``rho`` toward each field's initial parameters.
        sigma: exploration scale (torque: units of ``L xi`` times sigma are N m; velocity: rad/s).
        exploration: ``"shaped"`` (``L L^T = N^-1``), ``"isotropic"`` or ``"held"`` (white,
            redrawn every ``hold`` steps).
        hold: control steps per exploration draw (``"held"``).
        reward: weight samples by the reward; False is plain regression (the ablation).
        weighting: ``"baseline"`` (context baseline, adaptive tau), ``"literal"`` (``exp(-tau c)``,
            adaptive tau), ``"projected"`` (projected null-space cost, fixed ``tau sigma^2``) or
            ``"velocity"`` (velocity null-space cost, fixed ``tau sigma^2``).
        tau0, tau_min, tau_max, beta: the adaptive temperature (:class:`~learning.rwr.AdaptiveTemperature`).
        tau_sigma2: ``tau sigma^2`` of the fixed temperature.
        exponent_clip: bound of the weight's exponent.
        q_rest: posture [rad], shape (n,); default ``robot.q_home``.
        kp0, kd0: posture gains [N m/rad], [N m s/rad] of a torque learner; None: the robot's
            (:func:`osc.posture.default_posture`, the analytic controllers' posture).
        k0: posture gain [1/s] of ``qd0 = -k0 (q - q_rest)`` (velocity learners).
    """

    output: str = "torque"
    metric: str = "khatib"
    weight: str = "identity"
    field_space: str = "q_qd"
    velocity_input: bool = True
    scale_inputs: bool = False
    width_q: float = 0.1
    width_qd: float = 0.5
    w_gen: float = 0.3
    w_active: float = 1e-3
    w_update: float = 1e-2
    forgetting: float = 0.999
    ridge: float = 1e-2
    sigma: float = 0.3
    exploration: str = "shaped"
    hold: int = 10
    reward: bool = True
    weighting: str = "baseline"
    tau0: float = 0.1
    tau_min: float = 1e-4
    tau_max: float = 1e3
    beta: float = 0.999
    tau_sigma2: float = 0.5
    exponent_clip: float = 5.0
    q_rest: tuple | None = None
    kp0: float | tuple | None = None
    kd0: float | tuple | None = None
    k0: float = 2.0

    def __post_init__(self) -> None:
        for name, valid in (
            ("output", OUTPUTS),
            ("field_space", FIELD_SPACES),
            ("exploration", EXPLORATIONS),
            ("weighting", WEIGHTINGS),
        ):
            if getattr(self, name) not in valid:
                raise UnknownNameError(name.replace("_", " "), getattr(self, name), valid)
        get_metric(self.metric)
        get_weight(self.weight)
        for name in ("width_q", "width_qd", "tau0", "tau_min", "tau_max", "tau_sigma2", "exponent_clip"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise InvalidValueError(f"{name}: expected a finite number > 0, got {val!r}")
        for name in ("sigma", "ridge", "k0"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= 0):
                raise InvalidValueError(f"{name}: expected a finite number >= 0, got {val!r}")
        if self.tau_min > self.tau_max:
            raise InvalidValueError(f"tau_min, tau_max: expected tau_min <= tau_max, got {self.tau_min}, {self.tau_max}")
        if not 0 < self.beta < 1:
            raise InvalidValueError(f"beta: expected 0 < beta < 1, got {self.beta}")
        if not 0 < self.forgetting <= 1:
            raise InvalidValueError(f"forgetting: expected 0 < lambda <= 1, got {self.forgetting}")
        if not (0 < self.w_active <= self.w_update < self.w_gen < 1):
            raise InvalidValueError(
                f"expected 0 < w_active <= w_update < w_gen < 1, got {self.w_active}, {self.w_update}, {self.w_gen}"
            )
        if isinstance(self.hold, bool) or int(self.hold) != self.hold or self.hold < 1:
            raise InvalidValueError(f"hold: expected an integer >= 1 control steps, got {self.hold!r}")
        for name in ("reward", "velocity_input", "scale_inputs"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidValueError(f"{name}: expected True or False, got {getattr(self, name)!r}")
        velocity = self.output == "velocity"
        if velocity != (self.weighting == "velocity"):
            raise InvalidValueError(
                f"weighting {self.weighting!r} does not fit output {self.output!r}: "
                "use weighting='velocity' exactly for output='velocity'"
            )


KINDS = {
    "osc": {},
    "resolved_velocity": {
        "output": "velocity",
        "weighting": "velocity",
        "exploration": "held",
        "field_space": "q",
        "scale_inputs": True,
        "velocity_input": False,
        "width_q": 0.05,
        "forgetting": 0.9999,
        "sigma": 0.05,
    },
}
"""The learner kinds: operational-space control (a torque law, :class:`LearnerConfig`'s defaults)
and resolved velocity (a joint-velocity law over fields in ``q``, relabelled with the measured
velocity, exploration white and held, the velocity null-space weighting). A robot's tuned
settings (``robot.defaults.learner[kind]``) go on top."""


def kind_config(kind: str, robot=None, **overrides) -> LearnerConfig:
    """The :class:`LearnerConfig` of learner ``kind`` (:data:`KINDS`), with ``robot``'s tuned
    settings and then ``overrides`` on top (unknown fields raise UnknownNameError)."""
    if kind not in KINDS:
        raise UnknownNameError("learner kind", kind, KINDS)
    tuned = {} if robot is None else dict(robot.defaults.learner.get(kind, {}))
    tuned = {k: v for k, v in tuned.items() if not isinstance(v, dict)}  # sub-tables: schedules, variants
    fields = {**KINDS[kind], **tuned, **overrides}
    valid = config_fields()
    for key in fields:
        if key not in valid:
            raise UnknownNameError("learner setting", key, tuple(valid))
    return LearnerConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def config_fields() -> dict[str, type]:
    """``{field name: type of its default}`` of :class:`LearnerConfig` (for typed ``--set``)."""
    return {f.name: type(f.default) for f in dataclasses.fields(LearnerConfig)}


# -- inputs and relabelling --------------------------------------------------------------------------
class JointInputs:
    """Field input ``z`` and extra linear inputs of the context, from a snapshot.

    ``field_space="q_qd"``: ``z = (q, qd)`` with widths ``(width_q, width_qd)``;
    ``"q"``: ``z = q`` (or ``q / width_q`` with unit widths when ``scale``), and ``qd``
    appended to the context when ``velocity_input``.
    """

    def __init__(self, n: int, field_space: str, width_q: float, width_qd: float, velocity_input: bool, scale: bool):
        self.field_space, self.scale = field_space, scale
        self.velocity_input = velocity_input and field_space == "q"
        if field_space == "q_qd":
            self.widths = np.r_[np.full(n, width_q), np.full(n, width_qd)]
        else:
            self.widths = np.ones(n) if scale else np.full(n, width_q)
        self.width_q = width_q
        self.n_extra = n if self.velocity_input else 0

    def z(self, snap) -> np.ndarray:
        if self.field_space == "q_qd":
            return np.concatenate([snap.q, snap.v])
        return snap.q / self.width_q if self.scale else snap.q

    def context(self, s, snap) -> np.ndarray:
        """The model's context: ``s`` (task acceleration or velocity), plus ``qd`` if configured."""
        return np.concatenate([s, snap.v]) if self.velocity_input else s


class Pending(NamedTuple):
    """A command awaiting its outcome: snapshot, active fields, output, exploration scale used,
    and whether its sample is reward-weighted."""

    snap: object
    local: object
    y: np.ndarray
    scale: float
    rewarded: bool


class Sample(NamedTuple):
    """One relabelled sample: the snapshot it belongs to, its active fields, the context it
    realised, its output label, and the pending command it came from (None: none)."""

    snap: object
    local: object
    s: np.ndarray
    y: np.ndarray
    pending: Pending | None


class TaskAcceleration:
    """Relabel a torque command with the task acceleration it produced,
    ``xdd = J qacc + Jdot v`` (the simulator's measured ``qacc``), and the torque applied."""

    output = "torque"

    def sample(self, learner, pending: Pending, qacc, next_snap, applied) -> Sample | None:
        if pending is None:
            raise InvalidValueError("observe() needs an act() or record() first")
        snap = pending.snap
        y = pending.y if applied is None else as_vector(applied, learner.n, "applied torque")
        qacc = as_vector(qacc, learner.n, "qacc")  # NaN or inf: NonFiniteError, nothing stored
        # ||qacc||_2 bounds every entry: one dot product clears nearly every sample
        if qacc.dot(qacc) > MAX_QACC * MAX_QACC and (peak := float(np.max(np.abs(qacc)))) > MAX_QACC:
            raise ObservationError(
                f"qacc: expected a measured joint acceleration below {MAX_QACC:g} rad/s^2, got {peak:.3g}: "
                "not a physical sample (a diverged simulation?); nothing was stored"
            )
        xdd = snap.J @ qacc + snap.Jdot_v
        return Sample(snap, pending.local, learner.inputs.context(xdd, snap), y, pending)


class MeasuredVelocity:
    """Relabel with the measured state after the step: the joint velocity ``v1`` at ``q1`` and
    the task velocity it produced, ``xd1 = J(q1) v1`` (an exact kinematic identity; the
    commanded velocity would leave the servo's inconsistency in the labels)."""

    output = "velocity"

    def sample(self, learner, pending, qacc, next_snap, applied) -> Sample:
        if next_snap is None:
            raise InvalidValueError("a velocity learner observes the snapshot after the step (next_snap)")
        local = learner.fields.locate(learner.inputs.z(next_snap))
        return Sample(next_snap, local, next_snap.J @ next_snap.v, np.asarray(next_snap.v), None)


# -- the learner -------------------------------------------------------------------------------------
class OnlineRWR:
    r"""The online learner (module docstring).

    Args:
        robot: :class:`robots.Robot` (kinematics, and the nominal M where the metric needs it).
        fields: the :class:`~learning.fields.ReceptiveFields` bank.
        inputs: :class:`JointInputs`.
        relabelling: :class:`TaskAcceleration` or :class:`MeasuredVelocity`.
        weighting: a weighting of :mod:`learning.weighting`, or None (plain regression).
        exploration: an exploration of :mod:`learning.exploration`.
        config: the :class:`LearnerConfig` it was made from (kept for saving), optional.
        seed: seed or ``numpy.random.Generator`` of the exploration noise.
        metric, posture: a torque learner's cost metric and posture ``u1`` (the analytic
            reference of its consistency checks uses the same); q_rest: its posture [rad].

    Learned state: ``fields``, ``samples``, the weighting's temperature, ``ess``.
    """

    def __init__(
        self,
        robot,
        fields,
        inputs,
        relabelling,
        weighting,
        exploration,
        config=None,
        seed=None,
        metric=None,
        posture=None,
        q_rest=None,
    ) -> None:
        self.robot, self.fields, self.inputs = robot, fields, inputs
        self.metric, self.posture = metric, posture
        """The cost metric and posture ``u1`` of a torque learner (None for a velocity learner)."""
        self.q_rest = robot.q_home if q_rest is None else q_rest
        self.relabelling, self.weighting, self.exploration = relabelling, weighting, exploration
        self.config = config
        self.n, self.m = robot.nv, robot.m
        self.output = relabelling.output
        self.rng = np.random.default_rng(seed)
        self.ess = RunningESS(config.beta if config is not None else 0.999)
        self.samples = 0
        self.last_omega = 1.0
        self.last_support = 0.0
        self.region = None
        """The :class:`osc.region.Region` it was trained on (set by the experiment; saved)."""
        self._pending: Pending | None = None

    # -- the law -----------------------------------------------------------------------------------
    def predict(self, snap, s) -> np.ndarray:
        """The learned law ``mu(z, s)`` at snapshot ``snap`` and context ``s`` (task acceleration
        [m/s^2] or velocity [m/s], shape (m,)): torque [N m] or joint velocity [rad/s], shape
        (n,); zero where no field is active (see :meth:`support`). No allocation, no learning."""
        local = self.fields.locate(self.inputs.z(snap), allocate=False)
        return local.predict(self.inputs.context(as_vector(s, self.m, "context"), snap))

    def predict_supported(self, snap, s) -> tuple[np.ndarray, float]:
        """:meth:`predict` and its support (the largest active field's activation [-], 0 where
        none is active) from one pass over the fields."""
        local = self.fields.locate(self.inputs.z(snap), allocate=False)
        return local.predict(self.inputs.context(s, snap)), local.support

    def support(self, snap) -> float:
        """Largest field activation at ``snap`` (0: no data near it) [-]."""
        w = self.fields.activations(self.inputs.z(snap))
        return float(w.max()) if len(w) else 0.0

    def support_samples(self, snap) -> tuple[float, float]:
        """Largest field activation ``w_max`` [-] at ``snap`` and the effective number of samples
        behind the prediction there, ``n_eff = sum_k w_k m_k`` over the active fields (``m_k``
        :meth:`~learning.fields.ReceptiveFields.effective_samples`; :mod:`learning.support`);
        ``(0, 0)`` where no field is active. No allocation."""
        local = self.fields.locate(self.inputs.z(snap), allocate=False)
        if not len(local.w):
            return 0.0, 0.0
        return local.support, float(local.w @ self.fields.effective_samples(local.idx))

    def predict_samples(self, snap, s, context: bool = False) -> tuple[np.ndarray, float, float]:
        """:meth:`predict` with :meth:`support_samples` (``w_max``, ``n_eff``) from one pass over
        the fields; with ``context``, ``n_eff = sum_k w_k n_k`` counts the samples behind each
        field's prediction at this very context (:meth:`~learning.fields.ReceptiveFields.samples_at`:
        few where the context leaves what the field saw)."""
        local = self.fields.locate(self.inputs.z(snap), allocate=False)
        ctx = self.inputs.context(s, snap)
        u = local.predict(ctx)
        if not len(local.w):
            return u, 0.0, 0.0
        n = self.fields.samples_at(local, ctx) if context else self.fields.effective_samples(local.idx)
        return u, local.support, float(local.w @ n)

    def explore(self, snap, scale: float | None = None) -> np.ndarray:
        """One exploration draw at ``snap`` with scale ``scale`` (default ``config.sigma``)."""
        return self.exploration.sample(self, snap, self.sigma if scale is None else scale)

    @property
    def sigma(self) -> float:
        """The configured exploration scale."""
        return self.config.sigma if self.config is not None else self.exploration.sigma

    def act(self, snap, s, explore: bool = True, scale: float | None = None) -> np.ndarray:
        """``mu(z, s) + eps`` (``eps`` zero unless ``explore``), shape (n,); allocates a field at
        ``z`` if none reaches ``w_gen`` and remembers the command for :meth:`observe`."""
        local = self.fields.locate(self.inputs.z(snap))
        y = local.predict(self.inputs.context(s, snap))
        self.last_support = local.support
        scale = self.sigma if scale is None else scale
        if explore and scale > 0:
            y = y + self.exploration.sample(self, snap, scale)
        self._pending = Pending(snap, local, y, scale, True)
        return y

    def record(self, snap, y, scale: float | None = None, rewarded: bool = True) -> None:
        """Remember an outside behaviour's command ``y`` (babbling) for :meth:`observe`;
        ``scale`` is the exploration scale it used, ``rewarded`` whether to weight its sample."""
        local = self.fields.locate(self.inputs.z(snap))
        self._pending = Pending(snap, local, np.asarray(y, dtype=float), self.sigma if scale is None else scale, rewarded)

    def observe(self, qacc=None, next_snap=None, applied=None) -> float:
        """Learn from the step just taken: relabel (``qacc`` [rad/s^2], shape (n,), the measured
        acceleration; ``next_snap`` the snapshot after the step; ``applied`` the torque actually
        applied [N m] if it differs from the command, e.g. clipped), weight, update the active
        fields. Returns the sample weight ``omega``."""
        sample = self.relabelling.sample(self, self._pending, qacc, next_snap, applied)
        self._pending = None
        rewarded = self.weighting is not None and (sample.pending is None or sample.pending.rewarded)
        omega = self.weighting(self, sample) if rewarded else 1.0
        if rewarded:
            self.ess.update(omega)
        self.fields.update(sample.local, sample.s, sample.y, omega)
        self.samples += 1
        self.last_omega = omega
        return omega

    @property
    def tau(self) -> float:
        """Current reward temperature [1/cost unit] (NaN without a weighting)."""
        return self.weighting.tau if self.weighting is not None else math.nan

    @property
    def ess_fraction(self) -> float:
        """Running effective sample size of the recent weights as a fraction of the window."""
        return self.ess.fraction

    def summary(self) -> dict:
        """Learner state for reports: fields, temperature, ESS fraction, samples seen."""
        return {
            "n_receptive_fields": self.fields.n_fields_,
            "tau": self.tau,
            "ess_fraction": self.ess_fraction,
            "samples": self.samples,
        }

    def __repr__(self) -> str:
        return f"OnlineRWR({self.output}, {self.fields!r}, weighting={self.weighting!r})"

    # -- persistence -------------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the learner to ``path`` (.npz) atomically; :func:`load` restores identical
        predictions and learning state, and refuses another robot."""
        if self.config is None:
            raise InvalidValueError("save: only learners made by make_learner (with a LearnerConfig) can be saved")
        arrays = self.fields.state()
        running = [self.samples, self.ess.E0, self.ess.E1, self.ess.E2]
        arrays.update(
            format=np.array(FILE_FORMAT),
            robot=np.array(self.robot.name),
            fingerprint=np.array(robot_fingerprint(self.robot)),
            shape=np.array([self.n, self.m]),
            config=np.array(repr(dataclasses.asdict(self.config))),
            running=np.array(running, dtype=float),
            weighting=np.array(self.weighting.state() if self.weighting is not None else [], dtype=float),
        )
        if self.region is not None:  # where it was trained (osc.region.Region)
            arrays.update(self.region.state())
        save_npz_atomic(path, arrays)


def robot_fingerprint(robot) -> str:
    """A short hash of what a learned law depends on: joint count, task rows, limits, masses."""
    parts = [robot.nv, robot.task_rows, robot.q_min, robot.q_max, [i.mass for i in robot.model.inertias]]
    return hashlib.sha1(repr([np.round(np.asarray(p, dtype=float), 9).tolist() for p in parts]).encode()).hexdigest()[:16]


def make_learner(robot, config: LearnerConfig | None = None, seed=None, **overrides) -> OnlineRWR:
    """The :class:`OnlineRWR` a :class:`LearnerConfig` describes (``overrides`` on top of it)."""
    cfg = dataclasses.replace(config or LearnerConfig(), **overrides)
    n, m = robot.nv, robot.m
    inputs = JointInputs(n, cfg.field_space, cfg.width_q, cfg.width_qd, cfg.velocity_input, cfg.scale_inputs)
    fields = ReceptiveFields(
        inputs.widths, m + inputs.n_extra, n, cfg.w_gen, cfg.w_active, cfg.w_update, cfg.forgetting, cfg.ridge
    )
    q_rest = robot.q_home if cfg.q_rest is None else as_vector(cfg.q_rest, n, "q_rest")
    if cfg.output == "velocity":
        relabelling = MeasuredVelocity()
        weighting = VelocityNullSpace(get_weight(cfg.weight), cfg.k0, q_rest, cfg.tau_sigma2, cfg.sigma)
    else:
        relabelling = TaskAcceleration()
        metric = get_metric(cfg.metric)
        if cfg.q_rest is None and cfg.kp0 is None and cfg.kd0 is None:
            posture = default_posture(robot, metric)
        else:
            kp, kd = robot.defaults.posture.gains(metric)
            posture = ModelFreePosture(q_rest, kp if cfg.kp0 is None else cfg.kp0, kd if cfg.kd0 is None else cfg.kd0)
        if cfg.weighting == "projected":
            weighting = ProjectedNullSpace(metric, posture, cfg.tau_sigma2, cfg.exponent_clip, cfg.beta)
        else:
            weighting = ContextBaseline(
                metric, posture, cfg.weighting == "baseline", cfg.tau0, cfg.tau_min, cfg.tau_max, cfg.beta,
                cfg.exponent_clip,
            )  # fmt: skip
    if cfg.exploration == "held":
        exploration = HeldWhite(cfg.sigma, cfg.hold)
    else:
        exploration = Gaussian(None if cfg.output == "velocity" else get_metric(cfg.metric), cfg.exploration == "shaped")
    return OnlineRWR(
        robot,
        fields,
        inputs,
        relabelling,
        weighting if cfg.reward else None,
        exploration,
        cfg,
        seed,
        getattr(weighting, "metric", None),
        getattr(weighting, "posture", None),
        q_rest,
    )


def load(path, robot, seed=None) -> OnlineRWR:
    """Read a learner written by :meth:`OnlineRWR.save` for ``robot``. A corrupt file, another
    format, a crafted field or a model of another robot raise :class:`~robots.errors.ModelFileError`."""
    # a projected weighting saves NaN for a running mean it has not started yet
    arrays = load_npz(path, ("format", "robot", "fingerprint", "shape", "config", "running", "weighting"), nonfinite=("weighting",))
    if str(arrays["format"]) != FILE_FORMAT:
        raise ModelFileError(f"{path}: format {str(arrays['format'])!r}, expected {FILE_FORMAT!r}")
    if str(arrays["fingerprint"]) != robot_fingerprint(robot) or arrays["shape"].tolist() != [robot.nv, robot.m]:
        raise ModelFileError(
            f"{path}: a model of robot {str(arrays['robot'])!r} (n, m) = {arrays['shape'].tolist()}, "
            f"fingerprint {str(arrays['fingerprint'])}; this robot is {robot.name!r} ({robot.nv}, {robot.m}), "
            f"fingerprint {robot_fingerprint(robot)}: a learned law holds only for the arm it was trained on"
        )
    try:
        cfg = LearnerConfig(**ast.literal_eval(str(arrays["config"])))
    except (ValueError, SyntaxError, TypeError, InvalidValueError) as exc:
        raise ModelFileError(f"{path}: unreadable learner configuration ({exc})") from exc
    learner = make_learner(robot, cfg, seed)
    fields = ReceptiveFields.from_state(arrays)
    if fields.n_features != learner.fields.n_features or fields.n_z != learner.fields.n_z:
        raise ModelFileError(f"{path}: receptive fields do not match the configuration")
    learner.fields = fields
    running = arrays["running"]
    if running.shape != (4,) or not np.all(np.isfinite(running)) or running[0] < 0:
        raise ModelFileError(f"{path}: running statistics: expected 4 finite values, got {running.tolist()}")
    learner.samples = int(running[0])
    learner.ess.E0, learner.ess.E1, learner.ess.E2 = (float(x) for x in running[1:])
    if learner.weighting is not None:
        learner.weighting.set_state(arrays["weighting"], path)
    if "region_center" in arrays:
        from osc.region import Region

        learner.region = Region.from_state(arrays)
    return learner
