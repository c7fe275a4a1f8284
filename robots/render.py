"""Off-screen rendering of recorded runs: frames, GIF (Pillow) or MP4 (imageio, if installed).

The arm's generated MJCF draws each link as a thin capsule; :func:`with_meshes` adds the URDF's
collision meshes (STL, which MuJoCo reads; example-robot-data's visual meshes are .dae, which it
cannot) as visual-only geoms (no mass, no contacts) in the bodies of the links they belong to,
and hides the capsules. A recorded ``qpos`` trajectory of the same model is then replayed by
:func:`record` (or :func:`frames`) with ``mujoco.Renderer``.

Off-screen OpenGL: on a machine without a display MuJoCo needs ``MUJOCO_GL=egl`` in the
environment before ``mujoco`` is first imported (``opspace`` sets it); :func:`frames` raises a
:class:`~robots.errors.SimulationError` saying so when no context can be made.

Typical use (a run of ``opspace track``: ``log.q`` [rad], shape (K, n); ``log.t`` [s])::

    from robots import render
    model = render.model_with_meshes(robot, robot.mjcf, urdf)
    render.record("run.gif", model, log.q, log.t)
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from .errors import InvalidValueError, SimulationError
from .files import save_bytes_atomic


def _package_path(filename: str, urdf: Path) -> Path:
    """Resolve ``package://NAME/rest`` against the nearest ancestor of ``urdf`` named NAME."""
    if not filename.startswith("package://"):
        return (urdf.parent / filename).resolve()
    package, _, rest = filename[len("package://") :].partition("/")
    for parent in urdf.parents:
        if parent.name == package:
            return parent / rest
    raise InvalidValueError(f"mesh {filename!r}: no ancestor directory of {urdf} is named {package!r}")


def _origin(elem) -> tuple[np.ndarray, np.ndarray]:
    import pinocchio as pin

    o = elem.find("origin") if elem is not None else None
    xyz = np.array((o.get("xyz", "0 0 0") if o is not None else "0 0 0").split(), float)
    rpy = np.array((o.get("rpy", "0 0 0") if o is not None else "0 0 0").split(), float)
    return xyz, pin.rpy.rpyToMatrix(*rpy)


def with_meshes(robot, mjcf: str, urdf, group: int = 2) -> str:
    """``mjcf`` (the robot's MJCF or a scene built on it) with the URDF's STL collision meshes
    added as visual-only geoms; the arm's capsules are moved to the hidden group 3.

    Args:
        robot: the :class:`~robots.robot.Robot` whose Pinocchio frames place the meshes.
        mjcf: MJCF text whose arm bodies are named ``<joint>_body`` (:func:`robots.mjcf.build_mjcf`).
        urdf: the robot's URDF file; meshes other than ``.stl`` are skipped.
        group: MuJoCo geom group of the meshes (0-2 are drawn by default).
    """
    import pinocchio as pin

    urdf = Path(urdf)
    root = ET.fromstring(mjcf)
    bodies = {b.get("name"): b for b in root.iter("body")}
    arm_bodies = {f"{j}_body" for j in robot.joint_names}
    for name in arm_bodies & bodies.keys():
        for g in bodies[name].findall("geom"):
            if g.get("type") == "capsule" and g.get("name") is None:
                g.set("group", "3")
    asset = root.find("asset")
    if asset is None:
        asset = ET.Element("asset")
        root.insert(1, asset)
    model = robot.model
    world = root.find("worldbody")
    for link in ET.parse(urdf).getroot().iter("link"):
        coll = link.find("collision")
        mesh = coll.find("geometry/mesh") if coll is not None else None
        if mesh is None or not mesh.get("filename", "").lower().endswith(".stl"):
            continue
        if not model.existFrame(link.get("name")):
            continue
        frame = model.frames[model.getFrameId(link.get("name"))]
        xyz, rot = _origin(coll)
        placement = frame.placement * pin.SE3(rot, xyz)
        parent = world if frame.parentJoint == 0 else bodies[f"{model.names[frame.parentJoint]}_body"]
        mesh_name = f"mesh_{link.get('name')}"
        ET.SubElement(asset, "mesh", name=mesh_name, file=str(_package_path(mesh.get("filename"), urdf)))
        quat = pin.Quaternion(placement.rotation)
        ET.SubElement(
            parent, "geom", type="mesh", mesh=mesh_name, mass="0", contype="0", conaffinity="0", group=str(group),
            pos=" ".join(f"{v:.10g}" for v in placement.translation),
            quat=f"{quat.w:.10g} {quat.x:.10g} {quat.y:.10g} {quat.z:.10g}", rgba="0.92 0.92 0.94 1",
        )  # fmt: skip
    return ET.tostring(root, encoding="unicode")


def model_with_meshes(robot, mjcf: str, urdf) -> mujoco.MjModel:
    """:func:`with_meshes` compiled (same joints and ``qpos`` layout as ``mjcf``)."""
    return mujoco.MjModel.from_xml_string(with_meshes(robot, mjcf, urdf))


def frames(model: mujoco.MjModel, qpos, t=None, fps: float = 30.0, width: int = 480, height: int = 360,
           camera=None) -> list[np.ndarray]:  # fmt: skip
    """RGB frames of the recorded positions ``qpos`` (K, nq) at times ``t`` [s], (K,), resampled
    to ``fps`` [1/s] (every row if ``t`` is None); each frame shape (height, width, 3), uint8.

    Args:
        camera: ``mujoco.MjvCamera`` or a dict of its fields (``lookat`` [m], ``distance`` [m],
            ``azimuth``, ``elevation`` [deg]); default: the model's free camera framing it.
    """
    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise InvalidValueError(f"qpos: expected shape (K, {model.nq}), got {qpos.shape}")
    if t is None:
        rows = np.arange(len(qpos))
    else:
        t = np.asarray(t, dtype=float)
        rows = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)).clip(0, len(qpos) - 1)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # MuJoCo raises FatalError or a GL library error
        raise SimulationError(
            f"no off-screen OpenGL context ({exc}); start Python with MUJOCO_GL=egl in the environment"
        ) from exc
    cam = camera
    if cam is None or isinstance(cam, dict):
        fields = {"lookat": (0.35, 0.0, 0.35), "distance": 1.4, "azimuth": 150.0, "elevation": -15.0}
        fields.update(cam or {})
        cam = mujoco.MjvCamera()
        cam.lookat[:] = fields["lookat"]
        cam.distance, cam.azimuth, cam.elevation = fields["distance"], fields["azimuth"], fields["elevation"]
    out = []
    with renderer:
        for k in rows:
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            out.append(renderer.render().copy())
    return out


def record(path, model: mujoco.MjModel, qpos, t=None, fps: float = 30.0, width: int = 480, height: int = 360,
           camera=None) -> int:  # fmt: skip
    """Render ``qpos`` (K, nq) at times ``t`` [s] (see :func:`frames`) to ``path``: ``.gif``
    (Pillow) or ``.mp4`` (needs ``pip install imageio imageio-ffmpeg``). Written atomically;
    returns the number of frames."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise InvalidValueError(f"video file: expected a .gif or .mp4 name, got {path.name!r}")
    images = frames(model, qpos, t, fps, width, height, camera)
    import io

    buf = io.BytesIO()
    if suffix == ".gif":
        from PIL import Image

        pics = [Image.fromarray(f) for f in images]
        pics[0].save(buf, format="GIF", save_all=True, append_images=pics[1:], duration=int(1000 / fps), loop=0)
    else:
        try:
            import imageio.v3 as iio
        except ImportError as exc:
            raise InvalidValueError("MP4 needs imageio: pip install imageio imageio-ffmpeg (or write a .gif)") from exc
        buf.write(iio.imwrite("<bytes>", np.stack(images), extension=".mp4", fps=fps))
    save_bytes_atomic(path, buf.getvalue())
    return len(images)
