"""Videos of runs: a :class:`robots.Log` drawn off-screen (EGL), the arm with the STL meshes of
its URDF where it has them, else the generated capsules."""

from __future__ import annotations


def write_video(robot, log, path) -> None:
    """Write ``log``'s joint path of ``robot`` to ``path`` (.gif; .mp4 with imageio)."""
    from opspace.skills_runner import render_video
    from robots.render import with_meshes

    urdf = robot.urdf_path
    meshes = urdf is not None and ".stl" in urdf.read_text(errors="ignore").lower()
    xml = with_meshes(robot, robot.mjcf, urdf) if meshes else robot.mjcf
    render_video(xml, log.q, log.t, path)
