"""MuJoCo model generated from a Pinocchio model: one robot description, two engines.

The Pinocchio model (built from the URDF, with locked joints already folded in) is the single
source of truth. Every joint placement, axis, mass, centre of mass and inertia of the MJCF
written here is read from it, so the two engines simulate the same rigid-body system. Meshes
are not carried over (MuJoCo cannot read the ``.dae`` files of example-robot-data); each body
gets a thin capsule from its joint to its first child, purely for viewing, with no mass and no
contacts. No armature, damping, friction, joint limits or contacts unless asked for.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import InvalidValueError

# Pinocchio joint model short names -> (MuJoCo joint type, fixed axis or None for "read .axis")
_JOINT_TYPES = {
    "JointModelRX": ("hinge", (1.0, 0.0, 0.0)),
    "JointModelRY": ("hinge", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("hinge", (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": ("hinge", None),
    "JointModelPX": ("slide", (1.0, 0.0, 0.0)),
    "JointModelPY": ("slide", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("slide", (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": ("slide", None),
}

PAYLOAD_RADIUS = 0.02
"""Radius [m] of the solid sphere that models a payload (its inertia is 2/5 m r^2)."""


def joint_axis(model: pin.Model, jid: int) -> tuple[str, np.ndarray]:
    """MuJoCo joint type and unit axis (in the joint frame) of Pinocchio joint ``jid``."""
    jm = model.joints[jid]
    short = jm.shortname()
    if short not in _JOINT_TYPES:
        raise InvalidValueError(
            f"joint {model.names[jid]!r} has type {short}; supported: {', '.join(sorted(_JOINT_TYPES))}"
        )
    kind, axis = _JOINT_TYPES[short]
    if axis is None:
        axis = np.asarray(jm.axis, dtype=float).ravel()
    return kind, np.asarray(axis, dtype=float)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _quat(rotation: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(rotation)  # MuJoCo wants (w, x, y, z)
    return np.array([q.w, q.x, q.y, q.z])


def _inertial(inertia: pin.Inertia) -> str:
    i = inertia.inertia
    full = (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])
    return f'<inertial pos="{_fmt(inertia.lever)}" mass="{inertia.mass!r}" fullinertia="{_fmt(full)}"/>'


def payload_inertia(mass: float, placement: pin.SE3) -> pin.Inertia:
    """Inertia of a payload sphere of ``mass`` [kg] centred at ``placement`` (joint frame)."""
    i = 0.4 * mass * PAYLOAD_RADIUS**2
    return pin.Inertia(mass, placement.translation.copy(), np.eye(3) * i)


def build_mjcf(
    model: pin.Model,
    name: str,
    site_frame: str,
    joint_limits: bool = False,
    armature: float = 0.0,
) -> str:
    """MJCF text of ``model`` with a site named ``site_frame`` at that Pinocchio frame.

    Args:
        model: Pinocchio model; its gravity becomes MuJoCo's ``<option gravity>``.
        name: model name.
        site_frame: name of the Pinocchio frame that becomes the task site.
        joint_limits: if true, MuJoCo enforces the position limits (constraint forces then
            enter ``qacc``, so leave them off for learning).
        armature: rotor inertia [kg m^2] added to every joint (model-mismatch studies).
    """
    fid = model.getFrameId(site_frame)
    frame = model.frames[fid]
    children: dict[int, list[int]] = {}
    for jid in range(1, model.njoints):
        children.setdefault(model.parents[jid], []).append(jid)

    def body(jid: int, indent: str) -> list[str]:
        placement = model.jointPlacements[jid]
        kind, axis = joint_axis(model, jid)
        lines = [
            f'{indent}<body name="{model.names[jid]}_body" pos="{_fmt(placement.translation)}" '
            f'quat="{_fmt(_quat(placement.rotation))}">'
        ]
        inner = indent + "  "
        if joint_limits:
            lo, hi = model.lowerPositionLimit[model.idx_qs[jid]], model.upperPositionLimit[model.idx_qs[jid]]
            lim = f' limited="true" range="{lo!r} {hi!r}"'
        else:
            lim = ' limited="false"'
        lines.append(
            f'{inner}<joint name="{model.names[jid]}" type="{kind}" axis="{_fmt(axis)}" '
            f'armature="{armature!r}" damping="0" frictionloss="0"{lim}/>'
        )
        lines.append(inner + _inertial(model.inertias[jid]))
        kids = children.get(jid, [])
        tip = (
            model.jointPlacements[kids[0]].translation
            if kids
            else (frame.placement.translation if frame.parentJoint == jid else np.zeros(3))
        )
        if np.linalg.norm(tip) > 1e-6:
            lines.append(
                f'{inner}<geom type="capsule" fromto="0 0 0 {_fmt(tip)}" size="0.02" '
                f'mass="0" contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>'
            )
        if frame.parentJoint == jid:
            lines.append(
                f'{inner}<site name="{site_frame}" pos="{_fmt(frame.placement.translation)}" '
                f'quat="{_fmt(_quat(frame.placement.rotation))}" size="0.01"/>'
            )
        for k in kids:
            lines.extend(body(k, inner))
        lines.append(f"{indent}</body>")
        return lines

    body_lines = []
    for root in children.get(0, []):
        body_lines.extend(body(root, "    "))
    text = "\n".join(
        [
            f'<mujoco model="{name}">',
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
            f'  <option timestep="0.001" integrator="Euler" gravity="{_fmt(model.gravity.linear)}">',
            '    <flag contact="disable"/>',
            "  </option>",
            "  <worldbody>",
            *body_lines,
            "  </worldbody>",
            "</mujoco>",
        ]
    )
    return text
