"""The named robots: each is :func:`robots.robot.from_urdf` applied to one URDF."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from .errors import InvalidValueError, UnknownNameError
from .robot import Robot, from_urdf

_HERE = Path(__file__).resolve().parent

PLANAR3_HOME = (1.481, -0.690, -1.577)
"""Elbow-up configuration [rad] whose end effector is at the figure-eight centre (1.5, 1.0) m
(algorithms.md section 10 gives it as q_rest)."""

PANDA_HOME = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
"""The Franka "ready" pose [rad] (algorithms.md section 11's q_rest)."""

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def example_robot_data_urdf(relative: str) -> Path:
    """Path of a URDF shipped by the ``example-robot-data`` wheel, e.g.
    ``"panda_description/urdf/panda.urdf"``. No network access is needed or attempted.
    """
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError as exc:
        raise InvalidValueError("example-robot-data is not installed: pip install example-robot-data") from exc
    suffix = "robots/" + relative.strip("/")
    for f in files:
        if str(f).endswith(suffix):
            return Path(f.locate())
    raise InvalidValueError(f"example-robot-data has no file ending in {suffix!r}")


def _planar3() -> Robot:
    return from_urdf(
        _HERE / "planar3" / "planar3.urdf",
        "ee",
        name="planar3",
        q_home=PLANAR3_HOME,
        task_rows=(0, 1),
        gravity=(0.0, -9.81, 0.0),
        limits_source="robots/planar3/README.md (chosen for this toolbox; not a real arm)",
    )


def _panda() -> Robot:
    return from_urdf(
        example_robot_data_urdf("panda_description/urdf/panda.urdf"),
        "panda_hand_tcp",
        lock_joints=PANDA_FINGERS,
        name="panda",
        q_home=PANDA_HOME,
        task_rows=(0, 1, 2),
        limits_source="<limit> tags of example-robot-data's panda.urdf (Franka datasheet values)",
    )


_REGISTRY = {"planar3": _planar3, "panda": _panda}


def available() -> tuple[str, ...]:
    """Names accepted by :func:`load`."""
    return tuple(_REGISTRY)


def load(name: str) -> Robot:
    """Load a named robot (``"planar3"`` or ``"panda"``); each call builds a new one."""
    if name not in _REGISTRY:
        raise UnknownNameError("robot", name, available())
    return _REGISTRY[name]()
