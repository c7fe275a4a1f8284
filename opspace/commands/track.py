"""``opspace track``: run one control law on a reference in MuJoCo and measure the tracking.

``--law`` is any name of :data:`osc.catalog.ANALYTIC_LAWS` (a metric name is the point-wise
optimal law with that metric; ``khatib_classical``, ``resolved_velocity``, ``qp``) or ``learned``
(a law saved by ``opspace learn --save``). Every law runs through one
:class:`osc.controller.Controller` and is measured by :func:`osc.evaluation.track`; extra JSON
keys come from the law's ``summary()``. Any arm: ``--robot NAME`` or ``--urdf FILE --frame NAME``.
"""

from __future__ import annotations

from learning.laws import FALLBACKS
from osc.catalog import ANALYTIC_LAWS
from osc.metrics import METRICS
from osc.references import TRAJECTORIES
from robots.errors import InvalidValueError
from robots.sensors import SENSORS_HELP

from ..arguments import add_robot_arguments, output_path, positive, robot_from_args
from ..cli import print_json

NAME = "track"
HELP = "run a control law (analytic, QP or learned) on a reference trajectory in MuJoCo; print tracking metrics"

LAWS = (*ANALYTIC_LAWS, "learned")


def add_arguments(p) -> None:
    add_robot_arguments(p)
    p.add_argument("--law", choices=LAWS, default="khatib",
                   help="a metric name (the point-wise optimal law with that N), khatib_classical, resolved_velocity, qp, or learned")  # fmt: skip
    p.add_argument("--trajectory", choices=TRAJECTORIES, help="the robot's default reference of this kind (figure8)")
    p.add_argument("--reference", metavar="FILE",
                   help="track a path from data instead (.csv or .npz with t, x[, xd, xdd]; see osc.paths), "
                        "reached from home by a minimum-jerk move; it must stay in the training region")  # fmt: skip
    p.add_argument("--outside-region", action="store_true",
                   help="with --reference: allow a path outside the robot's training region and caps (analytic laws)")  # fmt: skip
    p.add_argument("--cycles", type=float,
                   help=f"reference periods to run (default 3, at most {MAX_CYCLES:g}; not with --reference, "
                        "a path from data runs once over its whole length)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a summary)")
    p.add_argument("--sensors", metavar="PRESET|FILE", help=SENSORS_HELP)
    p.add_argument("--plot", metavar="FILE.png", help="write desired vs actual path and the error over time")
    p.add_argument("--video", metavar="FILE.gif", help="write a video of the run (.gif; .mp4 with imageio), off-screen (EGL)")
    g = p.add_argument_group("--law qp")
    g.add_argument("--metric", choices=METRICS, help="the metric N of the QP (default khatib)")
    g.add_argument("--torque-limit-scale", type=float, help="torque bounds: S * u_max (default 1)")
    g.add_argument("--qp-solver", help="a qpsolvers solver, rebuilt every step (default: persistent native OSQP)")
    g = p.add_argument_group("--law learned")
    g.add_argument("--model", metavar="FILE.npz", help="a learned law saved by `opspace learn --save FILE.npz`")
    g.add_argument("--fallback", choices=FALLBACKS,
                   help="where the learned law has no support: the nominal analytic law (default), the PD posture, or none")  # fmt: skip


MAX_CYCLES = 1000.0
"""Upper bound of ``--cycles`` (1000 periods of a 4 s figure-eight: 67 min of simulated time, a
1 GiB log on a 7-DoF arm; the log's memory is checked again by :func:`robots.rollout`)."""


def _check(args) -> None:
    if args.cycles is not None:
        positive(args.cycles, "--cycles")
        if args.cycles > MAX_CYCLES:
            raise InvalidValueError(f"--cycles: expected at most {MAX_CYCLES:g} periods, got {args.cycles:g}")
    if args.reference:  # a path from data replaces the default reference and its period
        for flag, val in (("--trajectory", args.trajectory), ("--cycles", args.cycles)):
            if val is not None:
                raise InvalidValueError(
                    f"{flag} applies to the default reference; --reference FILE runs the path once over its whole "
                    f"length (got --reference {args.reference} and {flag} {val})"
                )
    if args.law != "qp":
        for flag, val in (("--metric", args.metric), ("--torque-limit-scale", args.torque_limit_scale),
                          ("--qp-solver", args.qp_solver)):  # fmt: skip
            if val is not None:
                raise InvalidValueError(f"{flag} applies to --law qp only (got --law {args.law})")
    elif args.torque_limit_scale is not None:
        positive(args.torque_limit_scale, "--torque-limit-scale")
    if args.outside_region and not args.reference:
        raise InvalidValueError("--outside-region goes with --reference FILE")
    if args.fallback is not None and args.law != "learned":
        raise InvalidValueError(f"--fallback applies to --law learned only (got --law {args.law})")
    if (args.law == "learned") != bool(args.model):
        raise InvalidValueError(
            "--law learned needs --model FILE.npz (written by opspace learn --save)"
            if args.law == "learned"
            else f"--model applies to --law learned only (got --law {args.law})"
        )


def controller_of(args, robot, reference, learner=None):
    """The :class:`osc.controller.Controller` the arguments describe."""
    from osc.catalog import make_law
    from osc.controller import Controller

    if args.law == "learned":
        from learning.consistency import learned_controller

        return learned_controller(learner, reference, fallback=args.fallback or "nominal")
    options = {}
    if args.law == "qp":
        options = {"torque_limit_scale": args.torque_limit_scale or 1.0, "solver": args.qp_solver}
    return Controller(robot, make_law(args.law, robot, args.metric or "khatib", **options), reference)


def run(args) -> int:
    from robots.sensors import environment

    with environment(args.sensors) as preset:  # every simulation of the run reads through it
        return _run(args, preset)


def _run(args, preset) -> int:
    from osc.evaluation import track
    from osc.references import default_reference

    _check(args)
    plot_path = output_path(args.plot, "--plot", (".png", ".pdf", ".svg"))
    video_path = output_path(args.video, "--video", (".gif", ".mp4"))
    robot, _ = robot_from_args(args)
    learner = None
    if args.law == "learned":
        from learning.persistence import load

        learner = load(args.model, robot)
    cycle_s = None
    if args.reference:
        from learning.consistency import from_home
        from osc.paths import horizon, load_reference
        from osc.region import Region

        # a learned law holds in the region it was trained on; any law, in the robot's region
        region = getattr(learner, "region", None) or Region.of(robot)
        if args.outside_region and learner is not None:
            raise InvalidValueError("--outside-region: a learned law is only valid in the region it was trained on")
        path = load_reference(args.reference, m=robot.m, region=None if args.outside_region else region)
        reference = from_home(robot, path, horizon(path))
        cycle_s, trajectory, cycles = reference.duration, str(args.reference), 1.0
    else:
        trajectory = args.trajectory or "figure8"
        reference, cycles = default_reference(robot, trajectory), args.cycles or 3.0
    controller = controller_of(args, robot, reference, learner)
    result = track(robot, controller, reference, cycles, cycle_s=cycle_s, warmup_cycles=0 if cycle_s else None)
    report = {"robot": robot.name, "law": args.law, "trajectory": trajectory, **result.metrics}
    report["sensors"] = preset.summary()  # the simulations' dt is the default 1 ms
    if plot_path is not None:
        from opspace.experiments.plots import plot_tracking

        plot_tracking(result, plot_path, title=f"{robot.name} {args.law} {trajectory}")
        report["plot"] = str(plot_path)
    if video_path is not None:
        from opspace.experiments.video import write_video

        write_video(robot, result.log, video_path)
        report["video"] = str(video_path)
    if args.json:
        print_json(report)
    else:
        m = result.metrics
        drift = m["joint_drift_rad_per_cycle"]
        flag = "" if not m["over_limits"] else f"  OVER LIMITS: {m['limit_violations_by_kind']} steps"
        print(
            f"{robot.name} {args.law} {trajectory}: RMS {m['rmse_m'] * 1e3:.4f} mm, "
            f"max {m['max_err_m'] * 1e3:.4f} mm, max |u| {m['max_abs_torque']:.1f} N m "
            f"({m['max_abs_torque_over_limit']:.2f} of its limit), drift "
            f"{'n/a' if drift is None else f'{drift:.2e}'} rad/cycle, {m['wall_s']:.1f} s wall, "
            f"sensors {preset.name}{flag}"
        )
    return 0
