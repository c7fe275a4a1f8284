"""``opspace learn``: learn operational-space control online (locally weighted RWR) and check
it for global consistency against the analytic law -- the main job.

What runs (algorithms.md sections 4 and 10, diagnostics of :mod:`learning.consistency`):

1. learner A: 60 s of motor babbling, 20 s of on-policy holding at the figure-eight's start
   point, then online learning while tracking the figure-eight (soft start over two periods);
2. evaluation with exploration off: the learned and the analytic closed loop from A's final
   state (task RMS, joint deviation) and the torque error along the learned loop;
3. learner B (another seed, another babbling distribution): disagreement with A on the
   analytic loop's states;
4. the ablation: two learners without reward weighting (plain regression), same schedule,
   stopped when they diverge; the same figures.

The learned law uses the kinematics (x, J, Jdot v) and, for khatib and resolved_acceleration,
the nominal inertia M; no other analytic dynamics. The analytic reference (exact model, same
metric, same posture u1) is computed only for the comparison.
"""

from __future__ import annotations

import math
import time

import robots
from robots.errors import InvalidValueError, UnknownNameError

from ..cli import print_json

NAME = "learn"
HELP = "learn operational-space control online with locally weighted RWR; compare with the analytic law"

METRICS = ("khatib", "resolved_acceleration", "min_torque")


def add_arguments(p) -> None:
    p.add_argument("--robot", choices=robots.available(), default="planar3")
    p.add_argument("--metric", choices=METRICS, default="khatib", help="the cost metric N (default khatib)")
    p.add_argument("--minutes", type=float, default=6.0, help="simulated experience per learner [min] (default 6)")
    p.add_argument("--babble-s", type=float, default=60.0, help="motor babbling at the start [s] (default 60)")
    p.add_argument("--seed", type=int, default=0, help="seed of learner A (B uses seed + 1)")
    p.add_argument("--cycles", type=float, default=5, help="evaluation periods of 4 s (default 5; first is warm-up)")
    p.add_argument("--sigma", type=float, help="exploration scale (default: the learner's, 0.3)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a learning.learner.LearnerConfig field, e.g. --set w_gen=0.5 (repeatable)",
    )
    p.add_argument("--no-ablation", action="store_true", help="skip the no-reward ablation")
    p.add_argument("--no-second", action="store_true", help="skip learner B (no disagreement figure)")
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a table)")
    p.add_argument("--plot", metavar="FILE.png", help="write learning curves, paths and torques")
    p.add_argument(
        "--save", metavar="FILE.npz", help="save learner A (reload: opspace track --law learned --model FILE)"
    )
    p.add_argument("--jobs", type=int, default=2, help="train the learners in this many processes (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from . import _learn7

    _learn7.add_arguments(p)  # the 7-DoF experiments of issue 6


def run(args) -> int:
    from learning.experiment import Experiment

    from . import _learn7

    if _learn7.wanted(args):  # --robot panda, --law resolved_velocity, --payload/--friction, --consistency
        return _learn7.run(args, _overrides(args.set), print_json)

    t_wall = time.perf_counter()
    overrides = _overrides(args.set)
    if args.sigma is not None:
        overrides["sigma"] = args.sigma
    exp = Experiment(
        args.robot, args.metric, args.minutes * 60.0, args.babble_s, args.seed, args.cycles, overrides=overrides
    )
    report = exp.run(
        second=not args.no_second, ablation=not args.no_ablation, progress=not args.quiet, n_jobs=args.jobs
    )
    report["wall_s"] = time.perf_counter() - t_wall
    if args.save:
        exp.learner.save(args.save)
        report["saved"] = args.save
    if args.plot:
        exp.plot(args.plot)
        report["plot"] = args.plot
    if args.json:
        print_json({k: v for k, v in report.items() if not k.startswith("_")})
    else:
        print(table(report))
    return 0


def _overrides(items) -> dict:
    import ast
    import dataclasses

    from learning.learner import LearnerConfig

    valid = [f.name for f in dataclasses.fields(LearnerConfig)]
    out = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep:
            raise InvalidValueError(f"--set: expected KEY=VALUE, got {item!r}")
        if key not in valid:
            raise UnknownNameError("learner setting", key, valid)
        try:
            out[key] = ast.literal_eval(val)
        except (ValueError, SyntaxError):
            out[key] = val  # a bare word: a name such as isotropic
    return out


def _fmt(val, scale=1.0, unit="", digits=2) -> str:
    if val is None or (isinstance(val, float) and math.isnan(val)):
        return "-"
    return f"{val * scale:.{digits}f}{unit}"


def table(r: dict) -> str:
    """The comparison table learned-versus-analytic (and the ablation) as text."""
    ab = r.get("ablation_no_reward") or {}
    rows = [
        ("median rel. torque error", "median_rel_torque_err", 100, " %", "< 2 %"),
        ("p95 rel. torque error", "p95_rel_torque_err", 100, " %", "< 10 %"),
        ("task RMS, learned", "rmse_learned_m", 1e3, " mm", "<= 3 mm"),
        ("task RMS, analytic", "rmse_analytic_m", 1e3, " mm", ""),
        ("max joint deviation", "joint_dev_rad", 1, " rad", "< 0.02 rad"),
        ("two learners, p95", "two_learner_disagreement", 100, " %", "< 3 %"),
        ("time to divergence", "time_to_divergence_s", 1, " s", ""),
        ("receptive fields", "n_receptive_fields", 1, "", ""),
    ]
    head = f"{r['robot']} {r['metric']}: {r['sim_s']:.0f} s simulated per learner, {r['wall_s']:.0f} s wall"
    lines = [head, f"{'':28s}{'learned (RWR)':>16s}{'no reward':>16s}{'target':>14s}"]
    for label, key, scale, unit, target in rows:
        digits = 0 if key == "n_receptive_fields" else (3 if unit == " rad" else 2)
        val = r.get(key)
        if key == "time_to_divergence_s" and val is None:
            val_s = "never"
        else:
            val_s = _fmt(val, scale, unit, digits)
        abv = ab.get(key)
        ab_s = "never" if key == "time_to_divergence_s" and ab and abv is None else _fmt(abv, scale, unit, digits)
        lines.append(f"{label:28s}{val_s:>16s}{ab_s:>16s}{target:>14s}")
    for who, src in (("", r), ("no-reward ", ab)):
        if src.get("two_learner_disagreement_note"):
            lines.append(f"({who}two-learner figure: {src['two_learner_disagreement_note']})")
    if r.get("diverged_during_training_s") is not None:
        lines.append(f"(learner A diverged {r['diverged_during_training_s']:.1f} s after hand-over in training)")
    if ab.get("diverged_during_training_s") is not None:
        lines.append(
            f"(no-reward learners diverged {ab['diverged_during_training_s']:.1f} s after hand-over in training)"
        )
    return "\n".join(lines)
