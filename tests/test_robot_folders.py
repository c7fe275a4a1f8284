"""A robot is a folder of data: discovered wherever it is listed, shipped by the package's data
globs whatever its name, and learnable with no code change and no Python file in it."""

import json
import shutil
import tomllib
from pathlib import Path

import pytest

import robots
from opspace.cli import main
from robots.registry import SEARCH_PATH_VARIABLE

ROOT = Path(__file__).resolve().parents[1]
PLANAR3 = ROOT / "robots" / "planar3"


def _twin_arm(parent: Path, name: str) -> Path:
    """A copy of planar3's folder under another name."""
    return Path(shutil.copytree(PLANAR3, parent / name, ignore=shutil.ignore_patterns("__pycache__")))


def test_a_folder_on_the_search_path_is_a_robot_that_learns(tmp_path, monkeypatch, capsys):
    _twin_arm(tmp_path, "twin")
    monkeypatch.setenv(SEARCH_PATH_VARIABLE, str(tmp_path))
    assert "twin" in robots.available() and "planar3" in robots.available()
    twin, planar3 = robots.load("twin"), robots.load("planar3")
    assert twin.name == "twin" and twin.defaults.source == str(tmp_path / "twin" / "robot.toml")
    snap_t, snap_p = twin.kinematics(twin.q_home, 0.0 * twin.q_home), planar3.kinematics(twin.q_home, 0.0 * twin.q_home)
    assert abs(snap_t.M - snap_p.M).max() == 0.0 and abs(snap_t.g - snap_p.g).max() == 0.0  # the same arm
    reports = {}
    for name in ("twin", "planar3"):
        argv = ["learn", "--robot", name, "--minutes", "0.1", "--babble-s", "2", "--quiet", "--jobs", "1", "--json",
                "--curriculum", "figure8", "--heldout", "0", "--no-second", "--no-ablation"]  # fmt: skip
        assert main(argv) == 0
        reports[name] = json.loads(capsys.readouterr().out)
    # the folder is the robot: the same files under another name learn the same, to the last bit
    assert reports["twin"]["robot"] == "twin" and reports["twin"]["curve"]["t_s"]
    assert reports["twin"]["curve"] == reports["planar3"]["curve"]
    assert reports["twin"]["median_rel_torque_err"] == reports["planar3"]["median_rel_torque_err"]


def test_two_robots_of_one_name_and_a_missing_directory_are_clear_errors(tmp_path, monkeypatch):
    _twin_arm(tmp_path, "planar3")
    monkeypatch.setenv(SEARCH_PATH_VARIABLE, str(tmp_path))
    with pytest.raises(robots.ModelFileError, match="two robots named 'planar3'"):
        robots.available()
    monkeypatch.setenv(SEARCH_PATH_VARIABLE, str(tmp_path / "nowhere"))
    with pytest.raises(robots.InvalidValueError, match="not a directory"):
        robots.load("panda")


def test_the_package_data_globs_ship_every_file_of_every_robot_folder():
    # a non-editable install copies only what these patterns match; no robot folder holds code
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["robots"]
    base = ROOT / "robots"
    shipped = {p for pattern in patterns for p in base.glob(pattern) if p.is_file()}
    for toml in base.glob("*/robot.toml"):
        files = {p for p in toml.parent.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
        assert not {p for p in files if p.suffix == ".py"}, f"{toml.parent} holds Python files"
        assert files <= shipped, f"not shipped: {sorted(map(str, files - shipped))}"
