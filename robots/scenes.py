r"""MuJoCo scenes around an arm: the arm's generated MJCF plus objects it is not modelled with.

Two scenes of the motor-skill applications of Peters, Kober & Nguyen-Tuong (2008, "Policy
Learning -- a unified perspective"), following Kober & Peters (2008, NIPS, "Policy search for
motor primitives in robotics") for ball-in-a-cup and Peters & Schaal (2008, Neural Networks,
"Reinforcement learning of motor skills with policy gradients") for T-ball:

* :func:`ball_in_cup` -- a cup rigidly fixed to the task frame's body on a short handle, a
  string of ``n_links`` capsules on hinge pairs hanging from the cup's bottom, a ball on the
  last link. Hinge pairs (two orthogonal hinges per link, no torsion) are used instead of ball
  joints: the string carries no torsional load, the model has two DoFs per link instead of three
  (about 30 % cheaper per step), there is no quaternion to renormalise, and the link geometry is
  the same. The chain's segment lengths are exact in these generalised coordinates, so the
  string can neither stretch nor shrink; it can slacken (the ball may come closer than L to the
  anchor). MuJoCo 4.1 has no ``composite`` cable, hence the hand-built chain.
* :func:`tball` -- a bat (capsule) fixed to the task frame's body, a free ball resting on a tee
  fixed in the world, and a floor.

Contacts are only where they matter: ball-cup (the string and ball pass through the arm, as the
controller ignores them anyway), or ball-bat, ball-tee and ball-floor. The objects are NOT in
the arm's Pinocchio model: for a controller built on it they are unmodelled loads.

Frames: the world frame is the robot base (z up, gravity -z). The cup frame has its origin at
the centre of the cup's inner bottom and its z axis along the cup's axis (out of the opening).
Units SI (m, kg, s).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from .errors import InvalidValueError

# contact bits: a pair (a, b) collides when contype_a & conaffinity_b or contype_b & conaffinity_a
_BALL_BITS = 'contype="2" conaffinity="1"'  # the ball touches what carries conaffinity 2 / contype 1
_SOLID_BITS = 'contype="1" conaffinity="2"'  # cup, bat, tee, floor: touch the ball, not each other
_NO_CONTACT = 'contype="0" conaffinity="0"'
STIFF_SOLREF = "0.004 1"
"""Contact ``solref`` (time constant [s], damping ratio): stiffer than MuJoCo's 0.02 so a ball
dropped into the cup does not sink through its 4 mm bottom at 1 ms steps."""


def _fmt(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.ravel(values))


def _positive(**values) -> None:
    for name, val in values.items():
        if not (np.isfinite(val) and val > 0):
            raise InvalidValueError(f"{name}: expected a finite value > 0, got {val}")


@dataclass(frozen=True)
class BallInCup:
    r"""Geometry and masses of the ball-in-a-cup scene (defaults after the public WAM models of
    the task: string 0.3-0.4 m, ball radius 0.02 m, cup inner radius 0.04 m).

    Attributes:
        string_length: anchor to ball centre L [m]. n_links: capsules of the string.
        string_mass: total string mass [kg] (the solutions depend on it: fixed by the task).
        string_damping: hinge damping [N m s/rad] (numerical, keeps the light chain stable).
        ball_radius [m], ball_mass [kg].
        cup_radius: inner radius [m]. cup_depth: inner depth [m]. cup_wall: thickness [m].
        cup_mass [kg]. handle: offset of the cup's axis from the task point along the task
            frame's x axis [m] (the cup sits beside the hand, opening away from the hand).
        wall_segments: boxes approximating the cup's cylindrical wall.
    """

    string_length: float = 0.35
    n_links: int = 20
    string_mass: float = 0.0075
    string_damping: float = 1e-4
    ball_radius: float = 0.02
    ball_mass: float = 0.022
    cup_radius: float = 0.04
    cup_depth: float = 0.07
    cup_wall: float = 0.004
    cup_mass: float = 0.05
    handle: float = 0.10
    wall_segments: int = 16

    @property
    def link_length(self) -> float:
        return self.string_length / int(self.n_links)


@dataclass(frozen=True)
class TBall:
    """Geometry of the T-ball scene.

    Attributes:
        bat_length [m], bat_radius [m], bat_mass [kg]: a capsule along the task frame's x axis
            starting at the task point (horizontal when the hand points down).
        ball_radius [m], ball_mass [kg] (a tennis ball: 0.033 m, 0.057 kg; a baseball's 0.145 kg
            kicks the Panda's light wrist beyond its speed limit at the impact).
        tee: ball centre at rest, world frame [m], shape (3,).
        tee_radius [m]: the tee post's radius.
        bat_solref: ``solref`` of the bat-ball contact (time constant [s], damping ratio [1]):
            a damping ratio below 1 makes the impact partly elastic.
    """

    bat_length: float = 0.45
    bat_radius: float = 0.03
    bat_mass: float = 0.4
    ball_radius: float = 0.033
    ball_mass: float = 0.057
    tee: tuple[float, float, float] = (0.68, 0.09, 0.317)
    tee_radius: float = 0.012
    bat_solref: str = "0.02 1"


def _arm_tree(robot) -> tuple[ET.Element, ET.Element, ET.Element]:
    """The arm's MJCF parsed, contacts enabled; returns (root, worldbody, the task site)."""
    root = ET.fromstring(robot.mjcf)
    option = root.find("option")
    for flag in option.findall("flag"):
        option.remove(flag)  # the arm's MJCF disables contacts; its geoms stay contype 0
    # the arm's bodies carry explicit <inertial>; the added objects take theirs from their geoms
    root.find("compiler").set("inertiafromgeom", "auto")
    site = root.find(f".//site[@name='{robot.task_frame}']")
    return root, root.find("worldbody"), site


def _site_parent(root: ET.Element, site: ET.Element) -> ET.Element:
    return next(b for b in root.iter("body") if site in list(b))


def _sub(parent: ET.Element, xml: str) -> ET.Element:
    child = ET.fromstring(xml)
    parent.append(child)
    return child


def ball_in_cup(robot, scene: BallInCup = BallInCup(), untethered_at=None) -> str:
    """MJCF text of ``robot`` with a cup, a string and a ball (see :class:`BallInCup`).

    The cup body ``cup`` hangs in the task frame's body at ``handle`` along the task frame's x
    axis, its axis along the task frame's -z axis; site ``cup_rim`` marks the centre of its
    opening and ``string_anchor`` the string's attachment (outside the cup, below its bottom).
    Bodies ``string_1..n``; the ball (geom and site ``ball``) is on the last link.

    Args:
        untethered_at: instead of the string, a free ball (body ``ball``) at this position
            [m], shape (3,), in the world frame: the scene's checks (free fall, a ball dropped
            into the cup or beside it).
    """
    s = scene
    _positive(string_length=s.string_length, string_mass=s.string_mass, ball_radius=s.ball_radius,
              ball_mass=s.ball_mass, cup_radius=s.cup_radius, cup_depth=s.cup_depth, cup_wall=s.cup_wall,
              cup_mass=s.cup_mass)  # fmt: skip
    if int(s.n_links) < 2:
        raise InvalidValueError(f"n_links: expected >= 2, got {s.n_links}")
    if s.ball_radius >= s.cup_radius:
        raise InvalidValueError(f"ball_radius {s.ball_radius} m must be below cup_radius {s.cup_radius} m")
    root, world, site = _arm_tree(robot)
    hand = _site_parent(root, site)
    # the cup frame: task frame shifted by `handle` along its x, flipped about x (z_cup = -z_task)
    rs = np.zeros(9)
    mujoco.mju_quat2Mat(rs, np.array(site.get("quat").split(), float))
    site_pos, site_R = np.array(site.get("pos").split(), float), rs.reshape(3, 3)
    cup_R = site_R @ np.diag([1.0, -1.0, -1.0])
    cup_pos = site_pos + site_R[:, 0] * s.handle
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, cup_R.ravel())
    cup = _sub(hand, f'<body name="cup" pos="{_fmt(cup_pos)}" quat="{_fmt(quat)}"/>')
    wall_mass = s.cup_mass / 2.0  # half in the bottom, half in the wall
    _sub(cup, f'<geom name="cup_bottom" type="cylinder" pos="0 0 {-s.cup_wall / 2}" '
              f'size="{s.cup_radius + s.cup_wall} {s.cup_wall / 2}" mass="{wall_mass}" {_SOLID_BITS} '
              f'solref="{STIFF_SOLREF}" rgba="0.8 0.3 0.2 1"/>')  # fmt: skip
    n_wall = int(s.wall_segments)
    r_mid = s.cup_radius + s.cup_wall / 2
    half_w = r_mid * math.tan(math.pi / n_wall) + s.cup_wall / 2
    for i in range(n_wall):
        a = 2 * math.pi * i / n_wall
        _sub(cup, f'<geom type="box" pos="{_fmt([r_mid * math.cos(a), r_mid * math.sin(a), s.cup_depth / 2])}" '
                  f'euler="0 0 {a:.10g}" size="{s.cup_wall / 2} {half_w:.10g} {s.cup_depth / 2}" '
                  f'mass="{wall_mass / n_wall:.10g}" {_SOLID_BITS} solref="{STIFF_SOLREF}" '
                  f'rgba="0.8 0.3 0.2 0.6"/>')  # fmt: skip
    _sub(cup, f'<site name="cup_rim" pos="0 0 {s.cup_depth}" size="0.005"/>')
    anchor_z = -s.cup_wall - 0.005
    _sub(cup, f'<site name="string_anchor" pos="0 0 {anchor_z}" size="0.004"/>')
    if untethered_at is not None:
        ball = _sub(world, f'<body name="ball" pos="{_fmt(untethered_at)}"/>')
        _sub(ball, '<freejoint name="ball"/>')
        _sub(ball, f'<geom name="ball" type="sphere" size="{s.ball_radius}" mass="{s.ball_mass}" {_BALL_BITS} '
                   f'solref="{STIFF_SOLREF}" rgba="0.2 0.4 0.9 1"/>')  # fmt: skip
        _sub(ball, '<site name="ball" size="0.003"/>')
        return ET.tostring(root, encoding="unicode")
    # the string hangs from the anchor along -z_cup (straight down when the cup is upright)
    link = s.link_length
    link_mass = s.string_mass / int(s.n_links)
    parent = _sub(cup, f'<body name="string_1" pos="0 0 {anchor_z}"/>')
    for i in range(1, int(s.n_links) + 1):
        body = parent if i == 1 else _sub(parent, f'<body name="string_{i}" pos="0 0 {-link:.10g}"/>')
        for axis in ("1 0 0", "0 1 0"):
            _sub(body, f'<joint type="hinge" axis="{axis}" damping="{s.string_damping}" limited="false"/>')
        _sub(body, f'<geom type="capsule" fromto="0 0 0 0 0 {-link:.10g}" size="0.002" mass="{link_mass:.10g}" '
                   f'{_NO_CONTACT} rgba="0.9 0.9 0.8 1"/>')  # fmt: skip
        parent = body
    _sub(parent, f'<geom name="ball" type="sphere" pos="0 0 {-link:.10g}" size="{s.ball_radius}" '
                 f'mass="{s.ball_mass}" {_BALL_BITS} solref="{STIFF_SOLREF}" rgba="0.2 0.4 0.9 1"/>')  # fmt: skip
    _sub(parent, f'<site name="ball" pos="0 0 {-link:.10g}" size="0.003"/>')
    return ET.tostring(root, encoding="unicode")


def tball(robot, scene: TBall = TBall()) -> str:
    """MJCF text of ``robot`` with a bat on its hand, a ball on a tee and a floor.

    The bat body ``bat`` is in the task frame's body, from the task point along the task frame's
    x axis; the ball body ``ball`` (free joint ``ball``) rests on the tee post's top.
    """
    s = scene
    _positive(bat_length=s.bat_length, bat_radius=s.bat_radius, bat_mass=s.bat_mass,
              ball_radius=s.ball_radius, ball_mass=s.ball_mass, tee_radius=s.tee_radius)  # fmt: skip
    tee = np.asarray(s.tee, dtype=float)
    if tee.shape != (3,) or tee[2] <= s.ball_radius:
        raise InvalidValueError(f"tee: expected (x, y, z) with z > ball_radius, got {s.tee}")
    root, world, site = _arm_tree(robot)
    hand = _site_parent(root, site)
    bat = _sub(hand, f'<body name="bat" pos="{site.get("pos")}" quat="{site.get("quat")}"/>')
    _sub(bat, f'<geom name="bat" type="capsule" fromto="0 0 0 {s.bat_length} 0 0" size="{s.bat_radius}" '
              f'mass="{s.bat_mass}" {_SOLID_BITS} solref="{s.bat_solref}" rgba="0.6 0.4 0.2 1"/>')  # fmt: skip
    _sub(bat, f'<site name="bat_tip" pos="{s.bat_length} 0 0" size="0.005"/>')
    _sub(world, f'<geom name="floor" type="plane" size="5 5 0.1" {_SOLID_BITS} rgba="0.5 0.55 0.5 1"/>')
    post_top = tee[2] - s.ball_radius
    _sub(world, f'<geom name="tee" type="cylinder" pos="{_fmt([tee[0], tee[1], post_top / 2])}" '
                f'size="{s.tee_radius} {post_top / 2}" {_SOLID_BITS} rgba="0.3 0.3 0.3 1"/>')  # fmt: skip
    ball = _sub(world, f'<body name="ball" pos="{_fmt(tee)}"/>')
    _sub(ball, '<freejoint name="ball"/>')
    _sub(ball, f'<geom name="ball" type="sphere" size="{s.ball_radius}" mass="{s.ball_mass}" {_BALL_BITS}/>')
    return ET.tostring(root, encoding="unicode")
