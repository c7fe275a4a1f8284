"""The one learning experiment, for every robot and both learner kinds (``opspace learn``,
notebooks 04 and 05, the bench).

:func:`run` trains learner A on the robot's schedule (its ``robot.toml`` ``[learner.<kind>]``
tables, or the generic defaults for a user's arm), evaluates it against the analytic law with
exploration off, and optionally trains

* learner B -- another seed and another babbling distribution (``babbling.variant()``): the
  two-learner disagreement on shared states (global consistency across data);
* the ablation -- the same learners without reward weighting (plain regression);

on the nominal plant or on a wrong one (unknown payload, viscous friction, a payload change half
way). Every figure comes from :mod:`learning.consistency`. The schedule of one learner:

1. babbling (``babble_s``): the robot's babbler (joint PID or Cartesian impedance; for a
   velocity learner the Jacobian-transpose rate bootstrap) with the learner's exploration;
2. online learning with the learned law driving (``explore=True``): a hand-over reference
   first (an on-policy hold at ``x_d(0)`` and a soft start, when the schedule asks), then the
   reference itself, in chunks of ``probe_s`` after each of which the learning curve is probed
   on fixed test states (the analytic closed loop's).

It returns a :class:`Result`: the JSON-ready report and, beside it, the trained learners, the
closed loops and the region map's per-state arrays.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np

import robots
from learning import consistency as cc
from learning.babbling import CartesianBabbling, Exploring, ExploringRate, JointBabbling, TransposeRate
from learning.config import LEARNED_LAWS, LearnerConfig, kind_config
from learning.derived import region_settings
from learning.laws import FALLBACKS, learned_law, rate_servo
from learning.learner import make_learner
from learning.support import SupportRule
from learning.training import BABBLING, TRACKING, Handover, History, Shifted, train
from osc.controller import Controller
from osc.metrics import METRICS, get_metric
from osc.references import default_reference
from osc.region import Region, fit_named, random_curriculum, random_references
from robots.errors import InvalidValueError, UnknownNameError

from .workers import train_all

CURRICULA = ("region", "figure8")
HELDOUT_TRAJECTORIES = 10
HELDOUT_SEED = 2**31 - 1
"""Seed of the held-out trajectories and the region map: never a learner's (:class:`Seeds`)."""
REGION_MAP_STATES = 1000
BABBLERS = {"joint": JointBabbling, "cartesian": CartesianBabbling}
BABBLING_FIELDS = {f.name for cls in BABBLERS.values() for f in dataclasses.fields(cls)}
SCHEDULE_DEFAULTS = {
    "babbler": "joint",
    "babble_s": 60.0,
    "hold_periods": 0,
    "ramp_periods": 0,
    "sigma_babble": None,
    "clip_torques": False,
    "compare": False,
    "probe_s": 60.0,
    "babble_noise_by_metric": {},
    "train_fallback": "none",
    "maturity": 0.0,
    "maturity_context": False,
    "babble_reference": "default",
}
"""Schedule keys of ``[learner.<kind>.schedule]`` and their defaults (a user's arm gets these).
Over the region the settings derived from the arm (:func:`learning.derived.region_settings`) set
the support rule's keys, and a robot's ``[learner.<kind>.region]`` may set schedule keys too
(besides learner settings), on top of them. ``train_fallback`` and ``maturity``: the online phase's behaviour
in unsupported states, its maturity threshold and whether the samples are counted at the
query's context (:class:`Spec`); ``babble_reference``: what the
babbler tracks, ``"default"`` (the robot's reference) or ``"region"`` (a seeded curriculum of
random references of the training region, another seed than the online phase's)."""
BABBLE_REFERENCES = ("default", "region")


@dataclasses.dataclass(frozen=True)
class Seeds:
    """Every random stream of one learner's run, from its seed ``learner`` (disjoint from each
    other for every ``learner`` below 1000, and from :data:`HELDOUT_SEED`)."""

    learner: int
    """The learner's own exploration (``opspace learn --sensors`` seeds the sensor noise with
    learner A's)."""

    @property
    def babbling(self) -> int:
        """The babbler's exploration."""
        return self.learner + 1000

    @property
    def curriculum(self) -> int:
        """The online phase's random references of the region."""
        return self.learner + 2000

    @property
    def babble_curriculum(self) -> int:
        """The babbler's random references of the region (``babble_reference = "region"``)."""
        return self.learner + 3000

    @property
    def second(self) -> int:
        """Learner B's seed (of learner A's)."""
        return self.learner + 1


MAX_MINUTES = 1440.0
"""Largest training budget [simulated min] a run takes (24 h: its history, one row per 0.1 s of
the default rate, stays under 100 MB)."""
MAX_HELDOUT = 1000
"""Largest number of random held-out trajectories."""


def _field(default, flag: str, *, check: str | None = None, at_most: tuple | None = None, negative: str | None = None,
           negative_help: str | None = None, **argparse_keywords):  # fmt: skip
    """A :class:`Spec` field with its ``opspace learn`` option: ``flag`` and the ``argparse``
    keywords (help, type, choices, action, ...); ``check``, what a given value must be
    (``"positive"``, ``"nonnegative"``, ``"count"``: an integer >= 0) and ``at_most`` its bound
    and the bound's unit, ``(limit, "unit")``;
    ``negative``, the flag of a tri-state pair (``--x`` / ``--no-x``, None when neither is
    given). ``default`` may be a factory (``dict``). The command line is generated from these
    (:func:`opspace.commands.learn.add_arguments`), so an option is written once."""
    option = dict(flag=flag, check=check, at_most=at_most, negative=negative, negative_help=negative_help,
                  argparse=argparse_keywords)  # fmt: skip
    if callable(default):
        return dataclasses.field(default_factory=default, metadata={"option": option})
    return dataclasses.field(default=default, metadata={"option": option})


@dataclasses.dataclass(frozen=True)
class Spec:
    """What to run (see :func:`run`; the command line's ``opspace learn`` options).

    Attributes:
        kind: ``"osc"`` (torque law) or ``"resolved_velocity"``.
        metric: the cost metric (a :class:`~osc.metrics.Metric`) of an ``osc`` learner.
        minutes: simulated experience per learner [min], babbling included (rounded to periods).
        babble_s: babbling [s]; None: the schedule's.
        seed: learner A's seed; B uses :attr:`Seeds.second`.
        cycles: evaluation periods; the first is excluded from the RMS.
        payload, friction: the plant's unknown payload [kg] and viscous friction [N m s/rad].
        payload_change: payload [kg] added half way through the online phase.
        null_amplitude: joint-space pull of a Cartesian babbler [rad] (a wrong bootstrap).
        reward: False trains A without reward weighting.
        second, ablation: train learner B / the no-reward learners (None: the schedule's ``compare``).
        consistency: apply the robot's ``[learner.<kind>.consistency]`` table (a wrong bootstrap
            and the settings it needs) and compare (second learner and ablation).
        overrides: :class:`~learning.config.LearnerConfig` fields on top of the robot's.
        sigma: exploration scale while tracking (None: the configuration's).
        curriculum: what the online phase tracks: ``"region"`` (seeded random circles,
            figure-eights and point-to-point moves inside the robot's training region, one after
            another; the settings derived from the arm apply, under the robot's own
            ``[learner.<kind>.region]`` if it has one) or ``"figure8"``
            (the robot's default reference, the preset).
        heldout: random held-out trajectories of the region evaluated after training (besides
            the named figure8, circle and point fitted into it); 0: none.
        fallback: the learned law's fallback where unsupported in the held-out evaluation
            (:data:`learning.laws.FALLBACKS`).
        train_fallback: the behaviour in unsupported states while learning online: ``"none"``
            (the learned law, a new field allocated by extrapolation), ``"nominal"`` or
            ``"posture"`` (that law, explored and recorded; the nominal one uses the nominal
            model's ``h``, so the behaviour is then not model-free, the learned law still is);
            None: the schedule's (``train_fallback``, default ``"none"``).
        maturity: with a ``train_fallback``, a state counts as supported while learning online
            only once the effective number of samples behind the prediction reaches this
            (:class:`~learning.laws.LearnedTorque` ``n_min``; 0: the activation alone); None: the
            schedule's (``maturity``, default 0).
        maturity_context: count the samples behind the prediction at the query's context (task
            acceleration, joint velocity: :meth:`learning.fields.ReceptiveFields.samples_at`)
            rather than each field's mass; None: the schedule's (``maturity_context``, default False).
        babble_reference: what the babbler tracks, ``"default"`` or ``"region"``
            (:data:`SCHEDULE_DEFAULTS`); None: the schedule's.
    """

    kind: str = _field("osc", "--law", choices=tuple(LEARNED_LAWS),
                       help="osc: the torque law u = mu(q, qd, xdd) with --metric; resolved_velocity: qd = mu(q, xd) through a joint servo")  # fmt: skip
    metric: object = _field(None, "--metric", choices=METRICS, help="the cost metric N of --law osc (default khatib)")
    minutes: float = _field(6.0, "--minutes", type=float, check="positive", at_most=(MAX_MINUTES, "simulated minutes (24 h)"),
                            help="simulated experience per learner [min] (default 6)")  # fmt: skip
    babble_s: float | None = _field(None, "--babble-s", type=float, check="positive",
                                    help="motor babbling at the start [s] (default: the robot's schedule)")  # fmt: skip
    seed: int = _field(0, "--seed", type=int, check="count", help="seed of learner A (B uses seed + 1)")
    cycles: float = _field(5, "--cycles", type=float, check="positive",
                           help="evaluation periods (default 5; the first is warm-up)")  # fmt: skip
    payload: float = _field(0.0, "--payload", type=float, check="nonnegative", help="unknown payload at the task point [kg]")
    friction: float = _field(0.0, "--friction", type=float, check="nonnegative",
                             help="unknown viscous joint friction [N m s/rad]")  # fmt: skip
    payload_change: float | None = _field(None, "--payload-change", type=float, metavar="KG",
                                          help="add this payload half way through learning")  # fmt: skip
    null_amplitude: float | None = _field(None, "--null-amplitude", type=float, metavar="RAD", check="positive",
                                          help="babble with a joint-space null-space pull of this amplitude: a wrong bootstrap (Cartesian babblers)")  # fmt: skip
    reward: bool = _field(True, "--no-reward", action="store_false",
                          help="learner A without reward weighting (plain regression)")  # fmt: skip
    second: bool | None = _field(None, "--second", negative="--no-second",
                                 help="train learner B (the two-learner disagreement)",
                                 negative_help="skip learner B (the two-learner disagreement)")  # fmt: skip
    ablation: bool | None = _field(None, "--ablation", negative="--no-ablation",
                                   help="train the no-reward ablation", negative_help="skip the no-reward ablation")  # fmt: skip
    consistency: bool = _field(False, "--consistency", action="store_true",
                               help="the consistency test: the robot's wrong-bootstrap settings, a second learner and the ablation")  # fmt: skip
    overrides: dict = _field(dict, "--set", action="append", metavar="KEY=VALUE",
                             help="a learning.config.LearnerConfig field, typed, e.g. --set forgetting=0.9999 (repeatable)")  # fmt: skip
    sigma: float | None = _field(None, "--sigma", type=float, check="nonnegative",
                                 help="exploration scale while tracking (default: the learner's)")  # fmt: skip
    curriculum: str = _field("region", "--curriculum", choices=CURRICULA,
                             help="online phase: random references inside the robot's training region (default) or its figure-eight preset")  # fmt: skip
    heldout: int = _field(HELDOUT_TRAJECTORIES, "--heldout", type=int, check="count", at_most=(MAX_HELDOUT, "trajectories"),
                          help=f"random held-out trajectories of the region evaluated (default {HELDOUT_TRAJECTORIES})")  # fmt: skip
    fallback: str = _field("nominal", "--fallback", choices=FALLBACKS,
                           help="what the learned law does where it has no support, in the held-out evaluation (default nominal)")  # fmt: skip
    train_fallback: str | None = _field(None, "--train-fallback", choices=FALLBACKS,
                                        help="while learning online, drive unsupported states with this law instead of an extrapolated field "
                                             "(default: the robot's schedule; none unless it says otherwise)")  # fmt: skip
    maturity: float | None = _field(None, "--maturity", type=float, metavar="N", check="nonnegative",
                                    help="with a train fallback, trust a state only from N effective samples behind its prediction "
                                         "(default: the robot's schedule; 0: the activation alone)")  # fmt: skip
    maturity_context: bool | None = _field(None, "--maturity-context", negative="--no-maturity-context",
                                           help="count the samples behind a prediction at its context (task acceleration, joint velocity)",
                                           negative_help="count each field's samples wherever they were (default: the robot's schedule)")  # fmt: skip
    babble_reference: str | None = _field(None, "--babble-reference", choices=BABBLE_REFERENCES,
                                          help="what the babbler tracks: the robot's reference or random references of its region "
                                               "(default: the robot's schedule)")  # fmt: skip


@dataclasses.dataclass
class Plan:
    """A :class:`Spec` resolved against a robot: the learner configuration, the babbler and the
    schedule, all validated before any simulation runs (:func:`plan`)."""

    robot_name: str
    urdf: dict | None
    spec: Spec
    config: LearnerConfig
    babbling: object
    schedule: dict
    reference_period: float
    babble_s: float
    track_s: float
    hold_s: float
    ramp_s: float
    second: bool
    ablation: bool
    train_fallback: str = "none"
    maturity: float = 0.0
    maturity_context: bool = False


def plan(robot, spec: Spec, urdf: dict | None = None) -> Plan:
    """Resolve ``spec`` for ``robot`` and validate it (clear errors, before any work starts).

    ``urdf``: how to rebuild the robot in a worker process (``robots.from_urdf`` arguments) when it
    is not a registered one."""
    if spec.kind not in LEARNED_LAWS:
        raise UnknownNameError("learner kind", spec.kind, tuple(LEARNED_LAWS))
    if spec.curriculum not in CURRICULA:
        raise UnknownNameError("curriculum", spec.curriculum, CURRICULA)
    if spec.fallback not in FALLBACKS:
        raise UnknownNameError("fallback", spec.fallback, FALLBACKS)
    if isinstance(spec.heldout, bool) or not isinstance(spec.heldout, int) or spec.heldout < 0:
        raise InvalidValueError(f"heldout: expected an integer >= 0 trajectories, got {spec.heldout!r}")
    tables = robot.defaults.learner.get(spec.kind, {})
    schedule = {**SCHEDULE_DEFAULTS, **({"babbler": "rate", "babble_s": 20.0, "probe_s": 20.0} if spec.kind == "resolved_velocity" else {})}
    schedule.update(tables.get("schedule", {}))
    metric = get_metric(spec.metric or "khatib") if spec.kind == "osc" else None
    region_table = {}
    if spec.curriculum == "region":  # the derived rules, the robot's own region table on top
        region_table = {**region_settings(robot, spec.kind, metric), **tables.get("region", {})}
    schedule.update({k: v for k, v in region_table.items() if k in SCHEDULE_DEFAULTS})
    unknown = set(schedule) - set(SCHEDULE_DEFAULTS)
    if unknown:
        raise UnknownNameError("schedule key", sorted(unknown)[0], tuple(SCHEDULE_DEFAULTS))
    for name in ("minutes", "cycles", "payload", "friction"):
        val = getattr(spec, name)
        low = 0 if name in ("payload", "friction") else 1e-9
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val >= low):
            raise InvalidValueError(f"{name}: expected a finite number {'>= 0' if low == 0 else '> 0'}, got {val!r}")
    if spec.payload_change is not None and not (math.isfinite(spec.payload_change) and spec.payload_change > 0):
        raise InvalidValueError(f"payload_change: expected a finite mass > 0 kg, got {spec.payload_change}")
    if spec.kind == "resolved_velocity":
        if spec.payload or spec.friction or spec.payload_change:
            raise InvalidValueError(
                "--payload, --friction, --payload-change: the resolved-velocity learner learns a kinematic law "
                "(through a computed-torque servo of the nominal model); they apply to --law osc only"
            )
        if spec.metric is not None:
            raise InvalidValueError("--metric: the resolved-velocity learner has a velocity weight, not a metric N")
        if spec.null_amplitude:
            raise InvalidValueError("--null-amplitude: the resolved-velocity bootstrap has no null-space pull")
    consistency = tables.get("consistency", {}) if spec.consistency else {}
    settings = {k: v for k, v in consistency.items() if k not in BABBLING_FIELDS}
    babbling_fields = {**tables.get("babbling", {}), **{k: v for k, v in consistency.items() if k in BABBLING_FIELDS}}
    babbling_fields = {k: (tuple(v) if isinstance(v, list) else v) for k, v in babbling_fields.items()}
    if spec.null_amplitude is not None:
        babbling_fields["null_amplitude"] = spec.null_amplitude
    region_fields = {k: v for k, v in region_table.items() if k not in SCHEDULE_DEFAULTS}
    overrides = {**region_fields, **settings, **spec.overrides}
    if spec.kind == "osc":
        overrides["metric"] = metric.name
    if spec.sigma is not None:
        overrides["sigma"] = spec.sigma
    if not spec.reward:
        overrides["reward"] = False
    config = kind_config(spec.kind, robot, **overrides)
    babbling = None
    if spec.kind == "osc":
        cls = BABBLERS.get(schedule["babbler"])
        if cls is None:
            raise UnknownNameError("babbler", schedule["babbler"], tuple(BABBLERS))
        valid = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(babbling_fields) - valid)
        if bad:
            raise InvalidValueError(
                f"{bad[0]}: the {schedule['babbler']} babbler of {robot.name} has no such setting "
                f"(a null-space pull needs a Cartesian babbler); valid: {sorted(valid)}"
            )
        babbling = cls(**babbling_fields)
    period = robot.defaults.reference.period
    babble_s = schedule["babble_s"] if spec.babble_s is None else spec.babble_s
    if not (math.isfinite(babble_s) and babble_s > 0):
        raise InvalidValueError(f"babble_s: expected a finite duration > 0 s, got {babble_s}")
    babble_s = period * max(1, round(babble_s / period))
    track_s = period * max(1, round((spec.minutes * 60.0 - babble_s) / period))
    hold_s = min(schedule["hold_periods"] * period, max(0.0, track_s - period))
    train_fallback = schedule["train_fallback"] if spec.train_fallback is None else spec.train_fallback
    if train_fallback not in FALLBACKS:
        raise UnknownNameError("train fallback", train_fallback, FALLBACKS)
    maturity = schedule["maturity"] if spec.maturity is None else spec.maturity
    if isinstance(maturity, bool) or not (isinstance(maturity, (int, float)) and math.isfinite(maturity) and maturity >= 0):
        raise InvalidValueError(f"maturity: expected a finite number of samples >= 0, got {maturity!r}")
    maturity_context = schedule["maturity_context"] if spec.maturity_context is None else spec.maturity_context
    if not isinstance(maturity_context, bool):
        raise InvalidValueError(f"maturity_context: expected True or False, got {maturity_context!r}")
    if spec.babble_reference is not None:
        schedule["babble_reference"] = spec.babble_reference
    if schedule["babble_reference"] not in BABBLE_REFERENCES:
        raise UnknownNameError("babble reference", schedule["babble_reference"], BABBLE_REFERENCES)
    compare = spec.consistency or schedule["compare"]
    second = compare if spec.second is None else spec.second
    ablation = compare if spec.ablation is None else spec.ablation
    if ablation and not config.reward:
        raise InvalidValueError("--no-reward with the ablation: learner A is already the no-reward learner")
    return Plan(robot.name, urdf, spec, config, babbling, schedule, period, babble_s, track_s, hold_s,
                schedule["ramp_periods"] * period, second, ablation, train_fallback, float(maturity),
                maturity_context)  # fmt: skip


# -- one learner ------------------------------------------------------------------------------------
@dataclasses.dataclass
class Run:
    """One trained learner: its learning history, curve and final state."""

    label: str
    learner: object
    history: History
    curve: dict
    q: np.ndarray
    v: np.ndarray
    wall_s: float
    after_babbling: dict
    recovery_s: float | None = None
    plant_payload: float = 0.0


def _probe_states(learner, reference, p: Plan):
    """Fixed test states of the learning curve: two cycles of the (true-model) analytic closed
    loop from home, with the analytic commands there (velocity learners: the servo inputs of its
    second cycle)."""
    robot = learner.robot
    if learner.output == "velocity":
        recorder = cc.Recording(cc.WeightedRate(learner.config.rate_weight))
        ctrl = Controller(robot, rate_servo(learner, recorder, cc.RATE_GAIN), reference, None)
        sim = robots.Simulation(robot)
        robots.rollout(sim, ctrl, 2 * reference.period)
        return recorder.inputs[int(round(reference.period / sim.dt)) :: 10]
    loop = cc.analytic_loop(learner, reference, robot.q_home, np.zeros(robot.nv), 2, 1, p.spec.payload, p.spec.friction)
    st = cc.states_of(loop.log, robot, reference, robot.defaults.gains, stride=20)
    true_robot = robot.with_payload(p.spec.payload) if p.spec.payload > 0 else robot
    ua, h = cc.analytic_torques(true_robot, st, learner.metric, learner.posture, p.spec.friction)
    return st, ua, h


def _probe(curve, learner, probe, t_s):
    curve["t_s"].append(t_s)
    curve["samples"].append(learner.samples)
    curve["n_receptive_fields"].append(learner.fields.n_fields_)
    if learner.output == "velocity":
        curve["median_rel_velocity_err"].append(float(np.median(cc.rate_errors(learner, probe))))
        return
    st, ua, h = probe
    ul = cc.learned_torques(learner, st)
    curve["median_rel_torque_err"].append(float(np.median(cc.relative(ul, ua))))
    curve["median_rel_torque_err_dynamic"].append(float(np.median(cc.relative(ul - h, ua - h))))


def _babbler(learner, p: Plan, babbling, rng, dt):
    """The babbling behaviour's law."""
    if learner.output == "velocity":
        return rate_servo(learner, ExploringRate(TransposeRate(), learner), cc.RATE_GAIN, dt)
    if isinstance(babbling, JointBabbling):
        law = babbling.law(learner.posture.q_rest, p.babble_s, rng, dt)
    else:
        law = babbling.law(learner.posture.q_rest, learner.m, rng, dt)
    noise = p.schedule["babble_noise_by_metric"].get(learner.metric.name)
    scale = p.schedule["sigma_babble"] if p.schedule["sigma_babble"] is not None else learner.config.sigma
    return Exploring(law, learner, scale, None if noise is None else get_metric(noise))


def _recovery(err, change_row, rows_per_period, factor=2.0) -> float | None:
    """Rows after the payload change until the one-period rolling RMS of the online error is back
    within ``factor`` x its value over the period before the change (None: never)."""
    w = rows_per_period
    if change_row is None or change_row < w or change_row >= len(err):
        return None
    before = float(np.sqrt(np.mean(err[change_row - w : change_row] ** 2)))
    sq = np.concatenate([[0.0], np.cumsum(err**2)])
    for i in range(change_row + w, len(err) + 1):
        if math.sqrt((sq[i] - sq[i - w]) / w) <= factor * before:
            return i - change_row
    return None


def train_one(robot, p: Plan, label: str, seed: int, babbling, config: LearnerConfig, progress=None) -> Run:
    """Train one learner on ``p``'s schedule (module docstring) and return its :class:`Run`."""
    t_wall = time.perf_counter()
    spec = p.spec
    reference = default_reference(robot)
    learner = make_learner(robot, config, seed)
    # one support rule for the training fallback, the held-out loops and the region map
    learner.support_rule = SupportRule(n_min=p.maturity, context=p.maturity_context)
    probe = _probe_states(learner, reference, p)
    sim = robots.Simulation(robot, payload=spec.payload, friction=spec.friction)
    rng = np.random.default_rng(Seeds(seed).babbling)
    clip = bool(p.schedule["clip_torques"])
    curve = {"t_s": [], "samples": [], "n_receptive_fields": []}
    curve.update({"median_rel_velocity_err": []} if learner.output == "velocity" else
                 {"median_rel_torque_err": [], "median_rel_torque_err_dynamic": [], "rmse_track_m": [],
                  "train_fallback_fraction": []})  # fmt: skip
    posture = learner.posture if learner.output == "torque" else None
    # 1. babbling
    behaviour = Controller(robot, _babbler(learner, p, babbling, rng, sim.dt), babble_reference(robot, p, seed), posture)
    hist = train(learner, sim, behaviour, p.babble_s, BABBLING, clip, progress=progress)
    _probe(curve, learner, probe, p.babble_s)
    if learner.output == "torque":
        curve["rmse_track_m"].append(None)
        curve["train_fallback_fraction"].append(None)
    after = cc.evaluate(copy.deepcopy(learner), reference, sim.q, sim.v, 2, 1, payload=spec.payload, friction=spec.friction)
    # 2. online learning, the learned law driving, on one continuous schedule played in chunks
    schedule = tracking_schedule(robot, p, seed, robot.kinematics(sim.q, sim.v).x)
    done, change_row, plant_payload = p.babble_s, None, spec.payload
    chunk_s = p.reference_period * max(1, round(p.schedule["probe_s"] / p.reference_period))
    total = p.babble_s + p.track_s
    law = learned_law(learner, explore=True, k=cc.RATE_GAIN, dt=sim.dt, fallback=p.train_fallback)
    while done < total - 1e-9 and hist.diverged_at is None:
        if spec.payload_change and change_row is None and done >= p.babble_s + p.track_s / 2:
            change_row, plant_payload = len(hist.err), spec.payload + spec.payload_change
            q, v = sim.q, sim.v
            sim = robots.Simulation(robot, payload=plant_payload, friction=spec.friction)
            sim.reset(q, v)
        length = min(chunk_s, total - done)
        ref = Shifted(schedule, done - p.babble_s)
        # u1 is evaluated each step only where the posture fallback uses it
        behaviour = Controller(robot, law, ref, posture if p.train_fallback == "posture" else None)
        part = train(learner, sim, behaviour, length, TRACKING, clip, progress=progress)
        if part.diverged_at is not None:  # seconds after the hand-over, not into this chunk
            part.diverged_at += done - p.babble_s
        hist.extend(part)
        done += length
        _probe(curve, learner, probe, done)
        if learner.output == "torque":
            e = np.asarray(part.err)
            curve["rmse_track_m"].append(float(np.sqrt(np.mean(e**2))) if len(e) else None)
            curve["train_fallback_fraction"].append(law.summary()["fallback_fraction"])
    recovery = None
    if change_row is not None:
        err = np.asarray(hist.err)[np.asarray(hist.phase) == TRACKING]
        rows_per_period = int(round(p.reference_period / hist.row_s))
        rows = _recovery(err, change_row - int(np.sum(np.asarray(hist.phase) == BABBLING)), rows_per_period)
        recovery = None if rows is None else rows * hist.row_s
    return Run(label, learner, hist, curve, sim.q, sim.v, time.perf_counter() - t_wall, after, recovery, plant_payload)


def babble_reference(robot, p: Plan, seed: int):
    """What the babbler tracks: the robot's default reference, or (``babble_reference = "region"``
    and a velocity-free torque learner's Cartesian babbler) a seeded curriculum of random
    references of the training region from the home task point, drawn with
    ``Seeds(seed).babble_curriculum`` (never the online phase's stream nor the held-out one)."""
    if p.schedule["babble_reference"] != "region" or p.spec.kind != "osc":
        return default_reference(robot)
    region = Region.of(robot)
    n = max(1, math.ceil(p.babble_s / 2.0))
    start = region_point(region, robot.kinematics(robot.q_home).x)
    return random_curriculum(region, n, seed=Seeds(seed).babble_curriculum, start=start)


def tracking_schedule(robot, p: Plan, seed: int, x_start):
    """The reference of the online phase: the robot's default reference (``curriculum="figure8"``)
    or a seeded curriculum of random references inside its training region starting at
    ``x_start`` [m] (``"region"``), behind the hand-over (a hold and a soft start) where the
    robot's schedule asks for one."""
    if p.spec.curriculum == "figure8":
        lead = default_reference(robot)
    else:
        region = Region.of(robot)
        # enough items to fill the phase (each lasts >= 1 s plus its joining move)
        n = max(1, math.ceil(p.track_s / 2.0))
        lead = random_curriculum(region, n, seed=Seeds(seed).curriculum, start=region_point(region, x_start))
    return Handover(lead, p.hold_s, p.ramp_s) if (p.hold_s or p.ramp_s) else lead


def region_point(region: Region, x) -> np.ndarray:
    """``x`` [m] moved into ``region``'s box (the curriculum starts from inside it)."""
    return np.clip(np.asarray(x, dtype=float), region.lo, region.hi)


def heldout_references(robot, count: int) -> dict:
    """The held-out set: ``count`` random trajectories of the robot's training region drawn with
    :data:`HELDOUT_SEED` (never a training seed), plus the named figure8, circle and point fitted
    into the region in the plane of the robot's default reference."""
    region = Region.of(robot)
    spec = robot.defaults.reference
    plane = {} if spec.e1 is None else {"e1": spec.e1, "e2": spec.e2}
    refs = {f"random{i}": r for i, r in enumerate(random_references(region, count, seed=HELDOUT_SEED))} if count else {}
    for kind in ("figure8", "circle", "point"):
        refs[kind] = fit_named(region, kind, spec.period, **plane)
    return refs


# -- the experiment ---------------------------------------------------------------------------------
def jobs(p: Plan) -> list[dict]:
    """The learners ``p`` trains: A, and B / the no-reward ones when asked."""
    cfg = p.config
    out = [dict(label="A", seed=p.spec.seed, babbling=p.babbling, config=cfg)]
    variant = None if p.babbling is None else p.babbling.variant()
    if p.second:
        out.append(dict(label="B", seed=Seeds(p.spec.seed).second, babbling=variant, config=cfg))
    if p.ablation:
        plain = dataclasses.replace(cfg, reward=False)
        out.append(dict(label="plain A", seed=p.spec.seed, babbling=p.babbling, config=plain))
        if p.second:
            out.append(dict(label="plain B", seed=Seeds(p.spec.seed).second, babbling=variant, config=plain))
    return out


def robot_of(p: Plan):
    """The robot of a plan, rebuilt (in a worker process) from its name or URDF arguments."""
    if p.urdf is not None:
        return robots.from_urdf(**p.urdf)
    return robots.load(p.robot_name)


@dataclasses.dataclass
class Result:
    """What :func:`run` gives: the ``report`` of ``opspace learn`` (JSON-ready: numbers, lists,
    names) and the live objects behind it, which the report never holds."""

    report: dict
    runs: dict[str, Run]
    """The trained learners by label (``"A"``, ``"B"``, ``"plain A"``, ...)."""
    evaluation: dict
    """Learner A's evaluation (:func:`learning.consistency.evaluate`), with its closed loops
    (``"_loops"``) and per-state errors."""
    region_map: dict | None = None
    """The region map (:func:`learning.consistency.region_map`) with its per-state arrays; None
    without a held-out evaluation."""

    def to_json(self) -> str:
        """The report as JSON text (what ``opspace learn --json`` prints)."""
        from opspace.cli import json_text

        return json_text(self.report)


def report(robot, p: Plan, runs: dict[str, Run]) -> Result:
    """Evaluate the trained learners: the report of ``opspace learn`` and what is behind it."""
    spec = p.spec
    reference = default_reference(robot)
    a = runs["A"]
    home = (robot.q_home.copy(), np.zeros(robot.nv))
    warm = 1 if spec.cycles > 1 else 0

    def evaluate(run: Run) -> dict:
        """A learner on the robot's reference, from where A's training left the arm (the preset
        ends on the reference) or, after the region curriculum, from home through a minimum-jerk
        move onto it; the plant is the one A ended on."""
        if spec.curriculum == "figure8":
            q0, v0 = (a.q, a.v) if a.history.diverged_at is None else home
            return cc.evaluate(run.learner, reference, q0, v0, spec.cycles, warm, payload=a.plant_payload,
                               friction=spec.friction)  # fmt: skip
        path = cc.from_home(robot, reference, spec.cycles * reference.period)
        return cc.evaluate(run.learner, path, *home, 1, 0, payload=a.plant_payload, friction=spec.friction,
                           cycle_s=path.duration)  # fmt: skip

    ev = evaluate(a)
    r = {
        "robot": robot.name,
        "law": spec.kind,
        "metric": None if a.learner.metric is None else a.learner.metric.name,
        "reward": a.learner.config.reward,
        "payload_kg": spec.payload,
        "friction": spec.friction,
        "sim_s": p.babble_s + p.track_s,
        "babble_s": p.babble_s,
        "hold_s": p.hold_s,
        "train_fallback": p.train_fallback,
        "maturity": p.maturity,
        "maturity_context": p.maturity_context,
        "babble_reference": p.schedule["babble_reference"],
        "eval_cycles": spec.cycles,
        "tau": a.learner.tau,
        "ess_fraction": a.learner.ess_fraction,
        "diverged_during_training_s": a.history.diverged_at,
        **{k: v for k, v in ev.items() if not k.startswith("_")},
        "rmse_after_babbling_m": a.after_babbling["rmse_learned_m"],
        "curve": a.curve,
        "config": dataclasses.asdict(a.learner.config),
        "train_wall_s": {label: run.wall_s for label, run in runs.items()},
    }
    if spec.payload_change:
        r.update(payload_change_kg=spec.payload_change, recovery_s=a.recovery_s)
    region = Region.of(robot)
    r["region"] = region_summary(region)
    if spec.heldout or spec.curriculum == "region":
        held = cc.heldout(a.learner, heldout_references(robot, spec.heldout), spec.fallback,
                          payload=a.plant_payload, friction=spec.friction)  # fmt: skip
        rmap = cc.region_map(a.learner, held.pop("_logs"), region, REGION_MAP_STATES, seed=HELDOUT_SEED)
        r["heldout"] = held
        r["region_map"] = {k: v for k, v in rmap.items() if not k.startswith("_")}
    else:
        rmap = None
    loops = ev["_loops"]
    shared = None
    if a.learner.output == "torque" and loops.analytic is not None:
        shared = cc.states_of(loops.analytic.log, robot, reference, robot.defaults.gains, stride=10)
    if "B" in runs and shared is not None:
        b = runs["B"]
        d = cc.stats(cc.disagreement(a.learner, b.learner, shared))
        r.update(
            two_learner_disagreement=d["p95"],
            two_learner_disagreement_median=d["median"],
            two_learner_disagreement_max=d["max"],
            learner_b_median_rel_torque_err=cc.stats(cc.torque_errors(b.learner, shared))["median"],
            learner_b_diverged_during_training_s=b.history.diverged_at,
            learner_a_median_rel_torque_err_shared=cc.stats(cc.torque_errors(a.learner, shared))["median"],
        )
        if _absent(r["learner_a_median_rel_torque_err_shared"], r["learner_b_median_rel_torque_err"]):
            r["two_learner_disagreement_note"] = NOT_MEANINGFUL
    if "plain A" in runs:
        pa = runs["plain A"]
        ab = {k: v for k, v in evaluate(pa).items() if not k.startswith("_")}
        ab["diverged_during_training_s"] = pa.history.diverged_at
        if shared is not None:
            ab["torque_err_on_shared_states_median"] = cc.stats(cc.torque_errors(pa.learner, shared))["median"]
            if "plain B" in runs:
                pb = runs["plain B"]
                d = cc.stats(cc.disagreement(pa.learner, pb.learner, shared))
                ab.update(two_learner_disagreement=d["p95"], two_learner_disagreement_median=d["median"],
                          two_learner_disagreement_max=d["max"], diverged_during_training_s_b=pb.history.diverged_at)  # fmt: skip
                eb = cc.stats(cc.torque_errors(pb.learner, shared))["median"]
                if _absent(ab["torque_err_on_shared_states_median"], eb):
                    ab["two_learner_disagreement_note"] = NOT_MEANINGFUL
        r["ablation_no_reward"] = ab
    return Result(r, runs, ev, rmap)


def region_summary(region: Region) -> dict:
    """JSON-ready description of a training region."""
    return {"center_m": region.center.tolist(), "size_m": region.size.tolist(), "speed_max_m_s": region.speed_max,
            "accel_max_m_s2": region.accel_max}  # fmt: skip


NOT_MEANINGFUL = "a learner has no model on the shared states (torque error ~100 %): not meaningful"


def _absent(*median_errors) -> bool:
    """True when some learner predicts ~0 on the shared states (no field there, typically after it
    diverged into other states): two such laws "agree" trivially."""
    return any(e is None or e > 0.9 for e in median_errors)


def run(robot, spec: Spec, n_jobs: int = 1, progress: bool = False, urdf: dict | None = None) -> Result:
    """Plan, train every learner (in ``n_jobs`` processes when > 1) and report (module docstring)."""
    p = plan(robot, spec, urdf)
    t0 = time.perf_counter()
    runs = train_all(robot, p, jobs(p), train_one, robot_of, n_jobs, progress)
    if spec.curriculum == "region":
        for run_ in runs.values():
            run_.learner.region = Region.of(robot)
    result = report(robot, p, runs)
    result.report["wall_s"] = time.perf_counter() - t0
    return result
