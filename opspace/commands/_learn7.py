"""The 7-DoF part of ``opspace learn`` (issue 6): ``--robot panda``, ``--law resolved_velocity``,
``--payload KG --friction C``, ``--payload-change KG``, ``--null-amplitude RAD``, ``--no-reward``,
``--consistency``.

:func:`add_arguments` adds the flags to the ``learn`` parser; :func:`wanted` says whether a
parsed command line asks for a 7-DoF experiment; :func:`run` runs it
(:mod:`learning.experiments7`) and prints the report. JSON keys: as for planar3 where they
apply (``rmse_learned_m``, ``rmse_analytic_m``, ``median_rel_torque_err``, ``joint_dev_rad``,
``n_receptive_fields``, ...) plus ``median_rel_torque_err_dynamic`` (against ``||u* - h||``),
``rmse_analytic_nominal_m`` on a perturbed plant, ``rmse_after_babbling_m``, ``recovery_s``
with ``--payload-change``; for ``--law resolved_velocity`` ``median_rel_velocity_err``.
"""

from __future__ import annotations

import math
import time

from robots.errors import InvalidValueError

LAWS = ("osc", "resolved_velocity")


def add_arguments(p) -> None:
    p.add_argument(
        "--law",
        choices=LAWS,
        default="osc",
        help="osc: torque law with --metric; resolved_velocity: qd = f(q, xd) through a joint servo (panda)",
    )
    p.add_argument("--payload", type=float, default=0.0, help="unknown payload at the tool point [kg] (panda)")
    p.add_argument("--friction", type=float, default=0.0, help="unknown viscous joint friction [N m s/rad] (panda)")
    p.add_argument(
        "--payload-change", type=float, metavar="KG", help="add this payload half way through learning (panda)"
    )
    p.add_argument(
        "--null-amplitude",
        type=float,
        default=0.0,
        metavar="RAD",
        help="babble with a joint-space null-space pull offset by RAD: a wrong bootstrap (panda)",
    )
    p.add_argument("--no-reward", action="store_true", help="plain regression (the ablation) (panda)")
    p.add_argument(
        "--consistency",
        action="store_true",
        help="the global-consistency test from a wrong bootstrap: reward on, off, and a second learner (panda)",
    )


def wanted(args) -> bool:
    """True when the command line asks for a 7-DoF experiment."""
    return (
        args.robot == "panda"
        or args.law == "resolved_velocity"
        or args.consistency
        or bool(args.payload or args.friction)
    )


def report(args, overrides: dict) -> dict:
    """Run the experiment the arguments describe; JSON-ready report (keys in the module docstring)."""
    from learning.experiments7 import HEAVY_JOINTS_PULL, consistency_experiment, osc_experiment, velocity_experiment

    if args.robot != "panda":
        raise InvalidValueError(
            f"--law resolved_velocity, --payload and --friction: expected --robot panda, got --robot {args.robot}"
        )
    for name in ("payload", "friction", "null_amplitude"):
        val = getattr(args, name)
        if not (math.isfinite(val) and val >= 0):
            raise InvalidValueError(f"--{name.replace('_', '-')}: expected a finite value >= 0, got {val}")
    if args.law == "resolved_velocity":
        if args.payload or args.friction or args.payload_change:
            raise InvalidValueError("--law resolved_velocity: a kinematic law; --payload/--friction do not apply")
        if args.sigma is not None:
            overrides["sigma"] = args.sigma
        return velocity_experiment(minutes=args.minutes, seed=args.seed, cycles=args.cycles, **overrides)
    if args.sigma is not None:
        overrides["sigma"] = args.sigma
    if args.consistency:
        return consistency_experiment(
            args.minutes, args.null_amplitude or 0.2, args.seed, args.cycles, metric=args.metric, **overrides
        )
    return osc_experiment(
        metric=args.metric,
        minutes=args.minutes,
        babble_s=args.babble_s,
        seed=args.seed,
        cycles=args.cycles,
        payload=args.payload,
        friction=args.friction,
        null_amplitude=args.null_amplitude,
        null_gain=HEAVY_JOINTS_PULL,
        reward=not args.no_reward,
        payload_change=args.payload_change,
        **overrides,
    )


def run(args, overrides: dict, print_json) -> int:
    """``opspace learn`` for a 7-DoF experiment: report as JSON or a short table.

    ``overrides``: the parsed ``--set`` items (:class:`~learning.learner.LearnerConfig`
    fields; not accepted with ``--law resolved_velocity``)."""
    if overrides and args.law == "resolved_velocity":
        raise InvalidValueError(
            f"--set: expected no LearnerConfig overrides with --law resolved_velocity, got {sorted(overrides)}"
        )
    t0 = time.perf_counter()
    r = report(args, overrides)
    r["wall_s"] = time.perf_counter() - t0
    if getattr(args, "plot", None):
        from learning.experiments7 import plot

        plot(r, args.plot)
        r["plot"] = args.plot
    clean = {k: v for k, v in r.items() if not k.startswith("_")}
    if args.json or args.consistency:
        print_json(clean)
    else:
        print(table(clean))
    return 0


def table(r: dict) -> str:
    """The headline figures with their issue-6 targets, as text."""
    rows = [
        ("median rel. velocity error", "median_rel_velocity_err", 100, "%", "<= 10 % (5 %)"),
        ("median rel. torque error", "median_rel_torque_err", 100, "%", ""),
        ("  against ||u* - h||", "median_rel_torque_err_dynamic", 100, "%", "< 2 %"),
        ("task RMS, learned", "rmse_learned_m", 1e3, "mm", ""),
        ("task RMS, analytic", "rmse_analytic_m", 1e3, "mm", ""),
        ("task RMS, nominal analytic", "rmse_analytic_nominal_m", 1e3, "mm", ""),
        ("task RMS after babbling", "rmse_after_babbling_m", 1e3, "mm", ""),
        ("joint deviation", "joint_dev_rad", 1, "rad", "< 0.05 rad"),
        ("joint drift per cycle", "joint_drift_rad_per_cycle", 1, "rad", "< 0.01 rad"),
        ("recovery after payload change", "recovery_s", 1, "s", ""),
        ("receptive fields", "n_receptive_fields", 1, "", ""),
    ]
    law = r.get("law", r.get("metric"))
    lines = [f"panda {law}: {r['sim_s']:.0f} s simulated, {r['wall_s']:.0f} s wall"]
    for label, key, scale, unit, target in rows:
        if r.get(key) is None:
            continue
        lines.append(f"{label:32s}{r[key] * scale:12.4g} {unit:4s}{target:>16s}")
    return "\n".join(lines)
