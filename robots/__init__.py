r"""opspace robots: what the arm IS.

One description per arm (a URDF) gives a Pinocchio model and a MuJoCo model that are the same
rigid-body system; :class:`Simulation` steps the MuJoCo one and reports the acceleration each
command really produced. Modules: :mod:`~robots.robot`, :mod:`~robots.registry` (the arms of
``robots/<name>/robot.toml``), :mod:`~robots.defaults` (their defaults as data, or computed
for any arm), :mod:`~robots.mjcf`, :mod:`~robots.simulation`, :mod:`~robots.scenes` (an arm
with objects the controller does not know), :mod:`~robots.render` (off-screen frames and
videos), :mod:`~robots.files`, :mod:`~robots.checks`, :mod:`~robots.errors`.

Conventions and glossary (shared by ``robots``, ``osc`` and ``learning``):

=============  ===========================================================  ============
symbol         meaning                                                      unit, shape
=============  ===========================================================  ============
q, v (qd)      joint positions, velocities                                  rad, rad/s, (n,)
qdd, qacc      joint accelerations                                          rad/s^2, (n,)
u              joint torques (the motor command)                            N m, (n,)
M              joint-space inertia, ``M qdd + h = u``                       kg m^2, (n, n)
h              ``C(q, v) v + g(q)``; the papers' ``F = -h``                 N m, (n,)
g              gravity torque                                               N m, (n,)
x, xd, xdd     task coordinates and derivatives                             m, m/s, m/s^2, (m,)
J              task Jacobian, LOCAL_WORLD_ALIGNED                           (m, n)
Jdot_v         ``Jdot v``, classical acceleration at ``qdd = 0``            m/s^2, (m,)
=============  ===========================================================  ============

Frames: the world frame is the robot base; task-point quantities are LOCAL_WORLD_ALIGNED
(origin at the task point, world axes), 6-D ones stacked ``[linear; angular]``.
"""

from .errors import (
    InvalidValueError,
    ModelFileError,
    NonFiniteError,
    OpspaceError,
    ShapeError,
    SimulationError,
    UnknownNameError,
)
from .registry import available, example_robot_data_urdf, load
from .robot import Robot, Snapshot, from_urdf
from .simulation import Log, Simulation, rollout

__all__ = [
    "InvalidValueError",
    "Log",
    "ModelFileError",
    "NonFiniteError",
    "OpspaceError",
    "Robot",
    "ShapeError",
    "Simulation",
    "SimulationError",
    "Snapshot",
    "UnknownNameError",
    "available",
    "example_robot_data_urdf",
    "from_urdf",
    "load",
    "rollout",
]
