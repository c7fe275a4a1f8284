"""MuJoCo model generated from a Pinocchio model: one robot description, two engines.

The Pinocchio model (built from the URDF, with locked joints already folded in) is the single
source of truth. Every joint placement, axis, mass, centre of mass and inertia of the MJCF
written here is read from it, so the two engines simulate the same rigid-body system. Meshes
are not carried over (MuJoCo cannot read the ``.dae`` files of example-robot-data); each body
gets a thin capsule from its joint to its first child, purely for viewing, with no mass and no
contacts. No armature, damping, friction, joint limits or contacts unless asked for.

Numbers are written with ``repr(float(x))`` (the shortest string that reads back to the same
double), so the MJCF carries every bit of the Pinocchio model. What MuJoCo's compiler would
refuse is checked here first, with the joint it belongs to and what is valid: every moving
body needs a finite mass > 0 kg and a positive-definite rotational inertia whose principal
moments satisfy the triangle inequality ``A + B >= C``; every joint a non-zero finite axis.
:func:`compile_mjcf` wraps whatever else MuJoCo refuses in an
:class:`~robots.errors.InvalidValueError`.
"""

from __future__ import annotations

import math

import mujoco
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

MIN_VALUE = 1e-15
"""MuJoCo's ``mjMINVAL``: the smallest mass [kg] and principal inertia [kg m^2] it accepts."""

UNLIMITED = 1e10
"""A position limit beyond this magnitude [rad or m] means the joint is unlimited (URDF
continuous joints come from Pinocchio with limits of about 1.8e308)."""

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
    if axis is None:  # the generic JointModel wrapper does not expose the axis; the concrete one does
        axis = np.asarray(jm.extract().axis, dtype=float).ravel()
        norm = float(np.linalg.norm(axis)) if np.all(np.isfinite(axis)) else math.nan
        if not norm > 1e-9:
            raise InvalidValueError(
                f"joint {model.names[jid]!r}: expected a finite non-zero axis, got {axis.tolist()}; "
                "fix the <axis xyz> of the URDF joint"
            )
        axis = axis / norm
    return kind, np.asarray(axis, dtype=float)


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def check_inertia(inertia: pin.Inertia, label: str) -> None:
    """Raise :class:`InvalidValueError` unless MuJoCo accepts ``inertia`` for a moving body:
    finite mass > :data:`MIN_VALUE` [kg], finite symmetric rotational inertia [kg m^2] about
    the centre of mass with principal moments > :data:`MIN_VALUE` and ``A + B >= C``."""
    mass, lever, rot = float(inertia.mass), np.asarray(inertia.lever), np.asarray(inertia.inertia)
    fix = f"{label}: fix the <inertial> of the URDF link"
    if not (math.isfinite(mass) and mass > MIN_VALUE):
        raise InvalidValueError(f"{fix}: expected a finite mass > 0 kg, got {mass}")
    if not (np.all(np.isfinite(lever)) and np.all(np.isfinite(rot))):
        raise InvalidValueError(f"{fix}: expected a finite centre of mass and inertia, got {lever}, {rot.tolist()}")
    moments = np.linalg.eigvalsh(0.5 * (rot + rot.T))
    if moments[0] <= MIN_VALUE:
        raise InvalidValueError(
            f"{fix}: expected a positive-definite inertia (principal moments > 0 kg m^2), got moments {moments}"
        )
    a, b, c = moments
    if a + b < c * (1.0 - 1e-9):
        raise InvalidValueError(
            f"{fix}: principal moments {moments} kg m^2 violate the triangle inequality A + B >= C "
            "(no rigid body has them)"
        )


def compile_mjcf(text: str, name: str = "model") -> mujoco.MjModel:
    """Compile MJCF ``text`` (from :func:`build_mjcf`); MuJoCo's refusal becomes an
    :class:`InvalidValueError` naming the model and quoting MuJoCo."""
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as exc:
        detail = " ".join(str(exc).split())
        raise InvalidValueError(
            f"{name}: MuJoCo cannot compile the model generated from the URDF ({detail}); bodies are named "
            "after their joints as '<joint>_body': check that joint's URDF <inertial>, <axis> and <limit>"
        ) from exc


def _quat(rotation: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(rotation)  # MuJoCo wants (w, x, y, z)
    return np.array([q.w, q.x, q.y, q.z])


def _inertial(inertia: pin.Inertia) -> str:
    i = inertia.inertia
    full = (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])
    return f'<inertial pos="{_fmt(inertia.lever)}" mass="{_fmt(inertia.mass)}" fullinertia="{_fmt(full)}"/>'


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
    frame_id: int | None = None,
) -> str:
    """MJCF text of ``model`` with a site named ``site_frame`` at that Pinocchio frame.

    Args:
        model: Pinocchio model; its gravity becomes MuJoCo's ``<option gravity>``.
        name: model name.
        site_frame: name of the Pinocchio frame that becomes the task site.
        joint_limits: if true, MuJoCo enforces the position limits (constraint forces then
            enter ``qacc``, so leave them off for learning).
        armature: rotor inertia [kg m^2] added to every joint (model-mismatch studies).
        frame_id: the Pinocchio id of that frame, when the name alone is ambiguous.
    """
    # the caller's frame id when given: a name may be carried by several frames (robots.robot.frame_id)
    fid = model.getFrameId(site_frame) if frame_id is None else frame_id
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
        check_inertia(model.inertias[jid], f"body of joint {model.names[jid]!r}")
        lo, hi = model.lowerPositionLimit[model.idx_qs[jid]], model.upperPositionLimit[model.idx_qs[jid]]
        if joint_limits and max(abs(lo), abs(hi)) < UNLIMITED:
            if not lo < hi:
                raise InvalidValueError(f"joint {model.names[jid]!r}: expected lower < upper limit, got {lo}, {hi}")
            lim = f' limited="true" range="{_fmt((lo, hi))}"'
        else:
            lim = ' limited="false"'
        lines.append(
            f'{inner}<joint name="{model.names[jid]}" type="{kind}" axis="{_fmt(axis)}" '
            f'armature="{_fmt(armature)}" damping="0" frictionloss="0"{lim}/>'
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
