r"""opspace osc: what the analytic controller DOES.

The point-wise optimal family (Udwadia 2003; Peters, Mistry, Udwadia, Nakanishi & Schaal 2008):
for any SPD metric N, ``u`` minimises ``(u - u1)^T N (u - u1)`` subject to
``J qdd = xdd_ref - Jdot v``. The metric is the single knob (:data:`~osc.metrics.METRICS`:
``"resolved_acceleration"`` N = M^-2, ``"khatib"`` N = M^-1, ``"min_torque"`` N = I, or your own).

Every law -- point-wise optimal, Khatib's classical form, resolved velocity with its servo, the
QP form, the learned laws of :mod:`learning` -- follows one protocol,
``law(snapshot, task, xdd_ref, u1, target) -> command`` (:mod:`osc.laws`), and one
:class:`~osc.controller.Controller` runs any of them with a robot, task, reference and posture.

Modules: :mod:`~osc.tasks` (planar, 3-D position, 6-D pose; error, J, Jdot v),
:mod:`~osc.references` (figure-eight, circle, minimum jerk, constant; the task PD),
:mod:`~osc.metrics`, :mod:`~osc.laws` (the protocol, the point-wise optimal law, Khatib's
classical form), :mod:`~osc.velocity` (resolved-velocity laws and their servo), :mod:`~osc.qp`
(limits), :mod:`~osc.posture`, :mod:`~osc.controller`, :mod:`~osc.catalog` (the named laws),
:mod:`~osc.evaluation` (closed-loop measurement in MuJoCo) and :mod:`~osc.identities` (the
checks of the analytic identities, run by ``opspace validate``).
"""

from .catalog import ANALYTIC_LAWS, make_law
from .controller import Controller
from .evaluation import TrackResult, track
from .laws import Command, KhatibClassical, PointwiseOptimal, khatib_classical, null_space_cost, pointwise_optimal
from .metrics import METRICS, Metric, get_metric
from .posture import ModelBasedPosture, ModelFreePosture, default_posture
from .qp import QPCommand, QPLaw, QPLimits, qp_law
from .references import (
    Circle,
    Constant,
    FigureEight,
    Gains,
    MinimumJerk,
    Target,
    default_reference,
    reference_acceleration,
)
from .tasks import PlanarPosition, Pose, PoseTarget, Position, Task, default_task, get_task
from .velocity import RateCommand, RateServo, ServoCommand, WeightedRate, damped_least_squares, resolved_velocity

__all__ = [
    "ANALYTIC_LAWS",
    "METRICS",
    "Circle",
    "Command",
    "Constant",
    "Controller",
    "FigureEight",
    "Gains",
    "KhatibClassical",
    "Metric",
    "MinimumJerk",
    "ModelBasedPosture",
    "ModelFreePosture",
    "PlanarPosition",
    "PointwiseOptimal",
    "Pose",
    "PoseTarget",
    "Position",
    "QPCommand",
    "QPLaw",
    "QPLimits",
    "RateCommand",
    "RateServo",
    "ServoCommand",
    "Target",
    "Task",
    "TrackResult",
    "WeightedRate",
    "damped_least_squares",
    "default_posture",
    "default_reference",
    "default_task",
    "get_metric",
    "get_task",
    "khatib_classical",
    "make_law",
    "null_space_cost",
    "pointwise_optimal",
    "qp_law",
    "reference_acceleration",
    "resolved_velocity",
    "track",
]
