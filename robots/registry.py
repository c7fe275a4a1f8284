"""The registered robots: each folder ``robots/<name>/`` with a ``robot.toml`` is one, and so is
each such folder inside a directory listed in the environment variable ``OPSPACE_ROBOTS``
(``os.pathsep``-separated), for arms kept outside the installed package.

A ``robot.toml`` has a ``[model]`` table (``urdf`` relative to the folder, or
``example_robot_data`` naming a URDF of that wheel; ``task_frame``, ``task_rows``,
``lock_joints``, ``gravity``, ``limits_source``), a ``[defaults]`` table (see
:mod:`robots.defaults`) and a ``[learner]`` table of tuned learner settings. Adding an arm is
adding a folder of data (no Python file); nothing in the code names it.
"""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path

from .defaults import from_table, read_table
from .errors import InvalidValueError, ModelFileError, UnknownNameError
from .robot import Robot, from_urdf

_HERE = Path(__file__).resolve().parent
SEARCH_PATH_VARIABLE = "OPSPACE_ROBOTS"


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


def search_path() -> tuple[Path, ...]:
    """Directories whose ``<name>/robot.toml`` folders are robots: the package's own, then those
    of ``OPSPACE_ROBOTS`` in order (each must exist)."""
    extra = [Path(p) for p in os.environ.get(SEARCH_PATH_VARIABLE, "").split(os.pathsep) if p]
    for d in extra:
        if not d.is_dir():
            raise InvalidValueError(f"{SEARCH_PATH_VARIABLE}: {str(d)!r} is not a directory (expected folders of robots)")
    return (_HERE, *extra)


def _folders() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for d in search_path():
        for toml in sorted(d.glob("*/robot.toml")):
            name = toml.parent.name
            if name in found:
                raise ModelFileError(f"two robots named {name!r}: {found[name]} and {toml} (rename one folder)")
            found[name] = toml
    return found


def available() -> tuple[str, ...]:
    """Names accepted by :func:`load`: the folders of :func:`search_path` that hold a ``robot.toml``."""
    return tuple(_folders())


def load(name: str) -> Robot:
    """Load a registered robot by name; each call builds a new one."""
    folders = _folders()
    if not isinstance(name, str) or name not in folders:
        raise UnknownNameError("robot", name, tuple(folders))
    path = folders[name]
    table = read_table(path)
    spec = table.get("model", {})
    try:
        urdf = path.parent / spec["urdf"] if "urdf" in spec else example_robot_data_urdf(spec["example_robot_data"])
        task_frame = spec["task_frame"]
    except KeyError as exc:
        raise ModelFileError(f"{path}: [model] needs {exc.args[0]!r} (and 'urdf' or 'example_robot_data')") from exc
    defaults_table = table.get("defaults", {})
    robot = from_urdf(
        urdf,
        task_frame,
        lock_joints=tuple(spec.get("lock_joints", ())),
        name=name,
        q_home=defaults_table.get("home"),
        task_rows=tuple(spec.get("task_rows", (0, 1, 2))),
        gravity=tuple(spec.get("gravity", (0.0, 0.0, -9.81))),
        limits_source=spec.get("limits_source"),
    )
    source = f"robots/{name}/robot.toml" if path.parent.parent == _HERE else str(path)
    robot.defaults = from_table({**defaults_table, "learner": table.get("learner", {})}, robot, source)
    return robot
