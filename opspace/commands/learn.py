"""``opspace learn``: learn a control law online (locally weighted RWR) and check it for global
consistency against the analytic law -- the main job. One experiment for every robot and both
learner kinds (:mod:`opspace.experiments.learning`):

1. learner A: motor babbling, then online learning with its own law driving (an on-policy hold
   and a soft start first where the robot's schedule asks);
2. evaluation with exploration off: the learned and the analytic closed loop from A's final
   state (task RMS, joint deviation), the error along the learned loop, the learning curve;
3. optionally learner B (another seed, another babbling distribution): disagreement with A on the
   analytic loop's states; and the ablation, the same learners without reward weighting.

The learned law uses the kinematics (x, J, Jdot v) and, for metrics that need it, the nominal
inertia M; no other analytic dynamics. The analytic reference is computed only for the comparison.
"""

from __future__ import annotations

import ast
import dataclasses
import math

from opspace.experiments.learning import Spec
from robots.errors import InvalidValueError, UnknownNameError
from robots.sensors import SENSORS_HELP

from ..arguments import add_robot_arguments, output_path, positive, robot_from_args

NAME = "learn"
HELP = "learn operational-space (or resolved-velocity) control online with locally weighted RWR; compare with the analytic law"


def add_arguments(p) -> None:
    """The robot's options, every :class:`~opspace.experiments.learning.Spec` field's option (from
    its metadata), then the outputs."""
    add_robot_arguments(p)
    for f in dataclasses.fields(Spec):
        opt = f.metadata["option"]
        if opt["negative"] is None:
            default = [] if f.default is dataclasses.MISSING else f.default  # a factory's field: --set items
            p.add_argument(opt["flag"], dest=f.name, default=default, **opt["argparse"])
        else:
            g = p.add_mutually_exclusive_group()
            g.add_argument(opt["flag"], dest=f.name, action="store_true", default=None, **opt["argparse"])
            g.add_argument(opt["negative"], dest=f.name, action="store_false", help=opt["negative_help"])
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a table)")
    p.add_argument("--sensors", metavar="PRESET|FILE", help=SENSORS_HELP + "; its noise seed is --seed")
    p.add_argument("--plot", metavar="FILE.png", help="write learning curves, paths, joints and errors")
    p.add_argument("--save", metavar="FILE.npz", help="save learner A (then: opspace track --law learned --model FILE)")
    p.add_argument("--video", metavar="FILE.gif", help="write a video of learner A's evaluation run (.gif; .mp4 with imageio)")
    p.add_argument("--jobs", type=int, default=2, help="train the learners in this many processes (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def overrides(items) -> dict:
    """The ``--set KEY=VALUE`` items, each typed against its :class:`~learning.config.LearnerConfig`
    field (``True``/``False`` for booleans, numbers for numbers, a name for a string field)."""
    from learning.config import config_fields

    fields = config_fields()
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise InvalidValueError(f"--set: expected KEY=VALUE, got {item!r}")
        if key not in fields:
            raise UnknownNameError("learner setting", key, tuple(fields))
        kind = fields[key]
        try:
            val = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            val = text
        if kind is bool and not isinstance(val, bool):
            raise InvalidValueError(f"--set {key}: expected True or False, got {text!r}")
        if kind is float and (isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val)):
            raise InvalidValueError(f"--set {key}: expected a finite number, got {text!r}")
        if kind is int and (isinstance(val, bool) or not isinstance(val, int)):
            raise InvalidValueError(f"--set {key}: expected an integer, got {text!r}")
        if kind is str and not isinstance(val, str):
            raise InvalidValueError(f"--set {key}: expected a name, got {text!r}")
        if kind is type(None) and not (val is None or isinstance(val, (int, float, tuple, list))):
            raise InvalidValueError(f"--set {key}: expected a number or a list of numbers, got {text!r}")
        out[key] = float(val) if kind is float else (tuple(val) if isinstance(val, list) else val)
    return out


CHECKS = {"positive": {}, "nonnegative": {"allow_zero": True}, "count": {"integer": True, "allow_zero": True}}
"""What a :class:`~opspace.experiments.learning.Spec` field's ``check`` asks of a given value
(keywords of :func:`opspace.arguments.positive`)."""


def spec_of(args):
    """The :class:`~opspace.experiments.learning.Spec` of the parsed arguments, each given value
    checked as its field's option says (``--set`` items typed by :func:`overrides`)."""
    positive(args.jobs, "--jobs", integer=True)
    values = {}
    for f in dataclasses.fields(Spec):
        opt, val = f.metadata["option"], getattr(args, f.name)
        if opt["check"] is not None and val is not None:
            val = positive(val, opt["flag"], **CHECKS[opt["check"]])
            if opt["at_most"] is not None and val > opt["at_most"][0]:
                limit, unit = opt["at_most"]
                raise InvalidValueError(f"{opt['flag']}: expected at most {limit:g} {unit}, got {val:g}")
        values[f.name] = overrides(val) if f.name == "overrides" else val
    return Spec(**values)


def run(args) -> int:
    from robots.sensors import environment

    # training, evaluation and the worker processes all read through the preset
    with environment(args.sensors, None if args.sensors is None else max(args.seed, 0)) as preset:
        return _run(args, preset)


def _run(args, preset) -> int:
    from opspace.experiments import learning

    spec = spec_of(args)
    save = output_path(args.save, "--save", (".npz",))
    plot_path = output_path(args.plot, "--plot", (".png", ".pdf", ".svg"))
    video_path = output_path(args.video, "--video", (".gif", ".mp4"))
    robot, urdf = robot_from_args(args)
    learning.plan(robot, spec, urdf)  # every option checked against this robot before any work
    result = learning.run(robot, spec, n_jobs=args.jobs, progress=not args.quiet, urdf=urdf)
    report = result.report
    report["sensors"] = preset.summary()
    if save is not None:
        result.runs["A"].learner.save(save)
        report["saved"] = str(save)
    if plot_path is not None:
        from opspace.experiments.plots import plot_learning

        plot_learning(result, plot_path)
        report["plot"] = str(plot_path)
    if video_path is not None:
        from opspace.experiments.video import write_video

        loops = result.evaluation["_loops"]
        write_video(robot, (loops.learned or loops.analytic).log, video_path)
        report["video"] = str(video_path)
    if args.json:
        print(result.to_json())
    else:
        print(table(report))
    return 0


def _fmt(val, scale=1.0, unit="", digits=2) -> str:
    if val is None or (isinstance(val, float) and math.isnan(val)):
        return "-"
    return f"{val * scale:.{digits}f}{unit}"


ROWS = (
    ("median rel. torque error", "median_rel_torque_err", 100, " %"),
    ("p95 rel. torque error", "p95_rel_torque_err", 100, " %"),
    ("  median against ||u* - h||", "median_rel_torque_err_dynamic", 100, " %"),
    ("median rel. velocity error", "median_rel_velocity_err", 100, " %"),
    ("p95 rel. velocity error", "p95_rel_velocity_err", 100, " %"),
    ("task RMS, learned", "rmse_learned_m", 1e3, " mm"),
    ("task RMS, analytic", "rmse_analytic_m", 1e3, " mm"),
    ("task RMS, nominal analytic", "rmse_analytic_nominal_m", 1e3, " mm"),
    ("task RMS after babbling", "rmse_after_babbling_m", 1e3, " mm"),
    ("max joint deviation", "joint_dev_rad", 1, " rad"),
    ("joint drift per cycle", "joint_drift_rad_per_cycle", 1, " rad"),
    ("two learners, p95", "two_learner_disagreement", 100, " %"),
    ("time to divergence", "time_to_divergence_s", 1, " s"),
    ("recovery after payload change", "recovery_s", 1, " s"),
    ("receptive fields", "n_receptive_fields", 1, ""),
)


def table(r: dict) -> str:
    """The comparison learned-versus-analytic (and the ablation, if run) as text."""
    ab = r.get("ablation_no_reward")
    law = r["metric"] if r["law"] == "osc" else r["law"]
    sensors = f", sensors {r['sensors']['name']}" if "sensors" in r else ""
    lines = [f"{r['robot']} {law}: {r['sim_s']:.0f} s simulated per learner, {r['wall_s']:.0f} s wall{sensors}",
             f"{'':32s}{'learned (RWR)':>16s}" + (f"{'no reward':>16s}" if ab else "")]  # fmt: skip
    for label, key, scale, unit in ROWS:
        if key not in r and (not ab or key not in ab):
            continue
        digits = 0 if key == "n_receptive_fields" else (4 if unit == " rad" else 3)
        cells = [r.get(key)] + ([ab.get(key)] if ab else [])
        text = ["never" if key == "time_to_divergence_s" and v is None else _fmt(v, scale, unit, digits) for v in cells]
        lines.append(f"{label:32s}" + "".join(f"{t:>16s}" for t in text))
    for who, src in (("", r), ("no-reward ", ab or {})):
        if src.get("two_learner_disagreement_note"):
            lines.append(f"({who}two-learner figure: {src['two_learner_disagreement_note']})")
    if r.get("diverged_during_training_s") is not None:
        lines.append(f"(learner A diverged {r['diverged_during_training_s']:.1f} s into a tracking phase)")
    if ab and ab.get("diverged_during_training_s") is not None:
        lines.append(f"(no-reward learner diverged {ab['diverged_during_training_s']:.1f} s into a tracking phase)")
    if "heldout" in r:
        lines += ["", heldout_table(r)]
    return "\n".join(lines)


def heldout_table(r: dict) -> str:
    """The held-out trajectories (one row each, then the aggregate) and the region map, as text."""
    held, rmap = r["heldout"], r.get("region_map", {})
    key = "median_rel_velocity_err" if r["law"] == "resolved_velocity" else "median_rel_torque_err"
    p95 = key.replace("median", "p95")
    head = f"{'held-out trajectory':22s}{'median':>9s}{'p95':>9s}{'RMS learned':>13s}{'RMS analytic':>14s}{'joint dev':>11s}{'fallback':>10s}"
    lines = [head]
    rows = {**held["trajectories"], "aggregate": held["aggregate"]}
    for name, row in rows.items():
        div = " diverged" if row.get("diverged") is True or (name == "aggregate" and row.get("diverged")) else ""
        lines.append(
            f"{name:22s}{_fmt(row.get(key), 100, ' %', 2):>9s}{_fmt(row.get(p95), 100, ' %', 1):>9s}"
            f"{_fmt(row.get('rmse_learned_m'), 1e3, ' mm', 3):>13s}{_fmt(row.get('rmse_analytic_m'), 1e3, ' mm', 3):>14s}"
            f"{_fmt(row.get('joint_dev_rad'), 1, ' rad', 3):>11s}{_fmt(row.get('fallback_fraction'), 100, ' %', 1):>10s}{div}"
        )
    if rmap:
        lines.append(
            f"region map ({rmap['states']} states): median {_fmt(rmap['median'], 100, ' %')}, p95 "
            f"{_fmt(rmap['p95'], 100, ' %')}, supported {_fmt(rmap['supported_fraction'], 100, ' %', 0)} "
            f"(median where supported {_fmt(rmap['median_supported'], 100, ' %')})"
        )
    return "\n".join(lines)
