r"""opspace osc: what the analytic controller DOES.

The point-wise optimal family (Peters et al. 2008; algorithms.md section 2): for any SPD metric
N, ``u`` minimises ``(u - u1)^T N (u - u1)`` subject to ``J qdd = xdd_ref - Jdot v``. The metric is
the single knob: ``"resolved_acceleration"`` (N = M^-2), ``"khatib"`` (N = M^-1),
``"min_torque"`` (N = I), or your own. Laws are pure functions of a
:class:`robots.Snapshot` and a reference acceleration; controller objects hold the rest.

Modules: :mod:`~osc.tasks` (planar, 3-D position, 6-D pose; error, J, Jdot v),
:mod:`~osc.references` (figure-eight, circle, minimum jerk, constant; the task PD),
:mod:`~osc.metrics`, :mod:`~osc.laws` (the point-wise optimal law, Khatib's classical form),
:mod:`~osc.velocity` (resolved-velocity laws and their torque servo), :mod:`~osc.posture`,
:mod:`~osc.controllers`, :mod:`~osc.evaluation` (closed-loop measurement in MuJoCo) and
:mod:`~osc.identities` (the spec's checks, run by ``opspace validate``).
"""

from .controllers import ANALYTIC_LAWS, OperationalSpaceController, analytic_controller
from .laws import Command, khatib_classical, pointwise_optimal
from .metrics import Metric, get_metric
from .posture import ModelBasedPosture, ModelFreePosture, default_posture
from .qp import QPCommand, QPLaw, QPLimits, QPOperationalSpaceController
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
from .velocity import RateCommand, ResolvedVelocityController, damped_least_squares, resolved_velocity

__all__ = [
    "ANALYTIC_LAWS",
    "Circle",
    "Command",
    "Constant",
    "FigureEight",
    "Gains",
    "Metric",
    "MinimumJerk",
    "ModelBasedPosture",
    "ModelFreePosture",
    "OperationalSpaceController",
    "QPCommand",
    "QPLaw",
    "QPLimits",
    "QPOperationalSpaceController",
    "Target",
    "default_reference",
    "get_metric",
    "khatib_classical",
    "pointwise_optimal",
    "reference_acceleration",
    "analytic_controller",
    "default_posture",
    "PlanarPosition",
    "Pose",
    "PoseTarget",
    "Position",
    "Task",
    "default_task",
    "get_task",
    "ResolvedVelocityController",
    "RateCommand",
    "damped_least_squares",
    "resolved_velocity",
]
