"""``opspace track``: run one control law on a reference in MuJoCo and measure the tracking.

Laws come from the registry :data:`LAWS` (name -> :class:`Law`). To add one, write a factory
``factory(robot, reference, args) -> controller`` (a callable ``u = controller(t, q, v)``; see
:mod:`osc.evaluation` for the optional ``last``, ``reset`` and ``summary``) and, if the law has
options, a function that adds them to the parser; then add one entry to :data:`LAWS`, e.g.::

    def _qp(robot, reference, args):
        from osc.qp import QPController  # import inside: keeps `opspace --help` fast
        return QPController(robot, reference, torque_limit_scale=args.torque_limit_scale)

    def _qp_arguments(p):
        p.add_argument("--torque-limit-scale", type=float, default=1.0, help="...")

    LAWS["qp"] = Law(_qp, "QP form with torque limits", _qp_arguments)

Everything else (choices, JSON, plot) follows from the registry. Measurement is
:func:`osc.evaluation.track`; extra JSON keys come from ``controller.summary()``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

import robots
from osc.controllers import ANALYTIC_LAWS, analytic_controller
from osc.evaluation import track
from osc.references import default_reference

from ..cli import print_json

NAME = "track"
HELP = "run a control law on a reference trajectory in MuJoCo; print tracking metrics"

TRAJECTORIES = ("figure8", "circle", "point")


@dataclasses.dataclass(frozen=True)
class Law:
    """One entry of :data:`LAWS`.

    Attributes:
        factory: ``factory(robot, reference, args) -> controller``; ``args`` is the parsed
            ``argparse.Namespace`` (the law's own options included).
        help: one line for ``--help``.
        add_arguments: ``add_arguments(parser)`` adding the law's options, or None.
    """

    factory: Callable
    help: str
    add_arguments: Callable | None = None


def _analytic(law: str) -> Law:
    def factory(robot, reference, args):
        return analytic_controller(robot, law, reference)

    what = {
        "resolved_velocity": "resolved motion rate (W = I) through a computed-torque servo",
        "resolved_acceleration": "point-wise optimal law, N = M^-2",
        "khatib": "point-wise optimal law, N = M^-1 (Khatib's operational-space control)",
        "min_torque": "point-wise optimal law, N = I",
    }[law]
    return Law(factory, what)


LAWS: dict[str, Law] = {name: _analytic(name) for name in ANALYTIC_LAWS}
"""Registry of the laws ``--law`` accepts."""


def _qp(robot, reference, args):
    from osc.posture import default_posture
    from osc.qp import QPOperationalSpaceController  # import inside: keeps `opspace --help` fast

    posture = default_posture(robot, args.metric)
    return QPOperationalSpaceController(
        robot, reference, args.metric, posture, torque_limit_scale=args.torque_limit_scale, solver=args.qp_solver
    )


def _qp_arguments(p):
    g = p.add_argument_group("--law qp")
    g.add_argument("--metric", choices=("khatib", "resolved_acceleration", "min_torque"), default="khatib")
    g.add_argument("--torque-limit-scale", type=float, default=1.0, help="torque bounds: S * u_max (default 1)")
    g.add_argument("--qp-solver", help="a qpsolvers solver, rebuilt every step (default: persistent native OSQP)")


LAWS["qp"] = Law(
    _qp, "QP form of the point-wise optimal law with torque, joint-position and speed limits", _qp_arguments
)


def _learned(robot, reference, args):
    from learning.learner import LearnedOSC  # import inside: keeps `opspace --help` fast
    from robots.errors import InvalidValueError

    if not args.model:
        raise InvalidValueError("--law learned needs --model FILE.npz (written by opspace learn --save)")
    return LearnedOSC.load(args.model, robot, reference=reference)


def _learned_arguments(p):
    p.add_argument_group("--law learned").add_argument(
        "--model", metavar="FILE.npz", help="a learned law saved by `opspace learn --save FILE.npz`"
    )


LAWS["learned"] = Law(_learned, "a learned law (locally weighted RWR) loaded from --model", _learned_arguments)


def add_arguments(p) -> None:
    p.add_argument("--robot", choices=robots.available(), default="planar3")
    laws = "; ".join(f"{k}: {v.help}" for k, v in LAWS.items())
    p.add_argument("--law", choices=tuple(LAWS), default="khatib", help=laws)
    p.add_argument("--trajectory", choices=TRAJECTORIES, default="figure8")
    p.add_argument("--cycles", type=float, default=3, help="periods of 4 s to run (default 3)")
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a summary)")
    p.add_argument("--plot", metavar="FILE.png", help="write desired vs actual path and the error over time")
    for law in LAWS.values():
        if law.add_arguments is not None:
            law.add_arguments(p)


def run(args) -> int:
    robot = robots.load(args.robot)
    reference = default_reference(robot, args.trajectory)
    controller = LAWS[args.law].factory(robot, reference, args)
    result = track(robot, controller, reference, args.cycles)
    report = {"robot": args.robot, "law": args.law, "trajectory": args.trajectory, **result.metrics}
    if args.plot:
        plot(result, args.plot, title=f"{args.robot} {args.law} {args.trajectory}")
        report["plot"] = args.plot
    if args.json:
        print_json(report)
    else:
        m = result.metrics
        drift = m["joint_drift_rad_per_cycle"]
        print(
            f"{args.robot} {args.law} {args.trajectory}: RMS {m['rmse_m'] * 1e3:.4f} mm, "
            f"max {m['max_err_m'] * 1e3:.4f} mm, max |u| {m['max_abs_torque']:.1f} N m, drift "
            f"{'n/a' if drift is None else f'{drift:.2e}'} rad/cycle, {m['wall_s']:.1f} s wall"
        )
    return 0


def plot(result, path, title: str = "") -> None:
    """Desired vs actual task path (the two task coordinates the reference moves most in) and
    the error norm over time [mm], to ``path`` (PNG, matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_d, x, t = result.x_desired, result.log.x, result.log.t
    axes_used = np.sort(np.argsort(np.ptp(x_d, axis=0))[-2:]) if x_d.shape[1] > 2 else np.array([0, 1])
    names = "xyz"
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    i, j = axes_used
    ax1.plot(x_d[:, i], x_d[:, j], "g:", lw=2, label="desired")
    ax1.plot(x[:, i], x[:, j], "b-", lw=0.8, label="actual")
    ax1.set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", aspect="equal", title=title)
    ax1.legend()
    ax2.semilogy(t, np.maximum(np.linalg.norm(result.error, axis=1), 1e-12) * 1e3)
    ax2.set(xlabel="t [s]", ylabel="|x_d - x| [mm]", title="tracking error")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
