r"""opspace osc: what the analytic controller DOES.

The point-wise optimal family (Peters et al. 2008; algorithms.md section 2): for any SPD metric
N, ``u`` minimises ``(u - u1)^T N (u - u1)`` subject to ``J qdd = xdd_ref - Jdot v``. The metric is
the single knob: ``"resolved_acceleration"`` (N = M^-2), ``"khatib"`` (N = M^-1),
``"min_torque"`` (N = I), or your own. Laws are pure functions of a
:class:`robots.Snapshot` and a reference acceleration; controller objects hold the rest.
"""

from .controllers import OperationalSpaceController
from .laws import Command, khatib_classical, pointwise_optimal
from .metrics import Metric, get_metric
from .posture import ModelBasedPosture, ModelFreePosture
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

__all__ = [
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
]
