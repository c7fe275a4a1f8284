"""Videos of runs: a joint path drawn off-screen (EGL) by :func:`robots.render.record`, in this
process when it can render, otherwise in a fresh one; the arm with the STL meshes of its URDF
where it has them, else the generated capsules."""

from __future__ import annotations

import os
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from opspace.processes import WorkerPool

_GL_AT_START = os.environ.get("MUJOCO_GL", "").lower()
"""MuJoCo picks its OpenGL backend when it is first imported: only an off-screen backend chosen
before then can render in this process (a failed GLFW attempt may abort it outright)."""


def write_video(robot, log, path) -> None:
    """Write ``log``'s joint path of ``robot`` to ``path`` (.gif; .mp4 with imageio)."""
    from robots.render import with_meshes

    urdf = robot.urdf_path
    meshes = urdf is not None and ".stl" in urdf.read_text(errors="ignore").lower()
    xml = with_meshes(robot, robot.mjcf, urdf) if meshes else robot.mjcf
    render_video(xml, log.q, log.t, path)


def _render(model_xml: str, qpos, t, path, fps, width, height) -> int:
    import mujoco

    from robots.render import record

    return record(path, mujoco.MjModel.from_xml_string(model_xml), qpos, t, fps=fps, width=width, height=height)


def render_video(xml: str, qpos, t, path, fps: int = 30, width: int = 480, height: int = 360) -> None:
    """Write the video of ``qpos`` (K, nq) at times ``t`` [s], (K,), of the MJCF ``xml`` to
    ``path`` (.gif, or .mp4 with imageio): :func:`robots.render.record`, in this process if it
    started with ``MUJOCO_GL=egl`` (or ``osmesa``), otherwise in a fresh process started with it
    (``opspace track --video`` and ``opspace learn --video`` can call this with
    ``robots.render.with_meshes(robot, robot.mjcf, urdf)`` and their log's ``q`` and ``t``)."""

    from robots.errors import SimulationError

    job = (xml, np.asarray(qpos), np.asarray(t), str(path), fps, width, height)
    if _GL_AT_START in ("egl", "osmesa"):
        _render(*job)
        return
    os.environ["MUJOCO_GL"] = "egl"  # read by the spawned process's first import of mujoco
    try:
        with WorkerPool(1) as pool:
            pool.submit(_render, *job).result()
    except BrokenProcessPool as exc:
        raise SimulationError(f"the rendering process died ({exc}); is EGL available (MUJOCO_GL=egl)?") from exc
