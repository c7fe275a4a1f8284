"""Closed-loop tracking in MuJoCo for every analytic law on every registered arm and on a user's arm
from URDF (xArm7, computed defaults), and the ``opspace track`` command."""

import json

import numpy as np
import pytest

import robots
import robots.defaults
from opspace.cli import main
from osc import default_reference
from osc import Controller, make_law
from osc.catalog import ANALYTIC_LAWS
from osc.evaluation import track

ROBOTS = {name: robots.load(name) for name in robots.available()}
TRACKED = ("resolved_velocity", "resolved_acceleration", "khatib", "min_torque")
"""The laws tracked on the figure-eight here (khatib_classical and qp equal khatib without active
bounds: tests/test_laws.py and tests/test_qp.py)."""
CYCLES = 3  # 12 s: two cycles of warm-up, the third is measured (and compared with the second)


@pytest.fixture(scope="module")
def runs():
    """One 3-cycle figure-eight run per (robot, law), shared by the tests below."""
    out = {}
    for name, robot in ROBOTS.items():
        ref = default_reference(robot, "figure8")
        for law in TRACKED:
            out[name, law] = track(robot, Controller(robot, make_law(law, robot), ref), ref, CYCLES)
    return out


@pytest.mark.parametrize("law", TRACKED)
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_figure_eight_rms_below_1mm_after_two_cycles(runs, robot_name, law):
    # RMS < 1 mm on the third cycle. The exact-model floor is Euler lag, ~0.06-0.15 mm
    m = runs[robot_name, law].metrics
    assert m["warmup_cycles"] == 2 and m["steps"] == CYCLES * 4000
    assert m["rmse_m"] < 1e-3, f"{robot_name=} {law=} rmse={m['rmse_m'] * 1e3:.4f} mm"
    assert m["max_err_m"] < 2e-3, f"{robot_name=} {law=} max={m['max_err_m'] * 1e3:.4f} mm"
    torque = m["limit_violations_by_kind"]["torque"]
    assert torque == 0, f"{robot_name=} {law=} torque limits exceeded on {torque} steps"


@pytest.mark.parametrize("law", TRACKED)
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_joint_trajectory_is_periodic(runs, robot_name, law):
    # max |q(t) - q(t - 4 s)| over the third cycle < 1e-3 rad (no null-space drift)
    drift = runs[robot_name, law].metrics["joint_drift_rad_per_cycle"]
    assert drift < 1e-3, f"{robot_name=} {law=} {drift=:.2e} rad/cycle"


def test_min_torque_self_motion_on_the_panda_stays_bounded(runs):
    # N = I makes a self-motion before its orbit becomes periodic (robots/panda/robot.toml):
    # with kp = 100 the largest excursion from home is ~1.2 rad, all in the first cycle.
    # Regression guard at 1.5 rad; the same law with kp = 25 wanders to 3.9 rad for ~7 cycles
    res = runs["panda", "min_torque"]
    excursion = np.abs(res.log.q - ROBOTS["panda"].q_home).max()
    assert excursion < 1.5, f"{excursion=:.3f} rad"


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_diagnostics_are_recorded(runs, robot_name):
    # far from singularities: sigma_min bounded away from 0, no damping anywhere on the path
    for law in TRACKED:
        m = runs[robot_name, law].metrics
        assert m["min_sigma"] > 0.05 and m["max_damping"] == 0.0, f"{robot_name=} {law=} {m['min_sigma']=}"


def test_track_command_json_and_plot(tmp_path, capsys):
    png = tmp_path / "track.png"
    code = main(["track", "--robot", "planar3", "--law", "khatib", "--cycles", "1", "--json", "--plot", str(png)])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("rmse_m", "max_err_m", "max_abs_torque", "joint_drift_rad_per_cycle", "min_sigma", "wall_s", "sim_s"):
        assert key in report, key
    assert report["sim_s"] == pytest.approx(4.0) and report["joint_drift_rad_per_cycle"] is None
    assert png.stat().st_size > 10_000


def test_track_command_rejects_an_unknown_law(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["track", "--law", "pid"])
    assert exc.value.code == 2 and "khatib" in capsys.readouterr().err


XARM = robots.example_robot_data_urdf("xarm_description/urdf/xarm7.urdf")


@pytest.mark.parametrize("law", ["khatib", "qp"])
def test_a_users_arm_tracks_its_default_reference_within_its_limits(law):
    # the xArm7 from URDF with computed defaults: its diagonal-M posture damping used to break the
    # Euler step (SimulationError at step 175); now three cycles track within every limit
    arm = robots.from_urdf(XARM, "link_eef")
    assert arm.defaults.stability["damping"] <= robots.defaults.DAMPING_MARGIN + 1e-12
    ref = default_reference(arm)
    m = track(arm, Controller(arm, make_law(law, arm)), ref, CYCLES).metrics
    assert m["rmse_m"] < 1e-3, f"{law=} rmse={m['rmse_m'] * 1e3:.3f} mm"
    assert m["limit_violations"] == 0 and m["max_abs_torque_over_limit"] < 1.0, f"{law=} {m['limit_violations_by_kind']}"


def test_track_command_on_a_users_arm(capsys):
    code = main(["track", "--urdf", str(XARM), "--frame", "link_eef", "--law", "qp", "--cycles", "1", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["robot"] == "xarm7" and report["limit_violations"] == 0
    assert report["qp_fallback_steps"] == 0 and report["qp_steps"] == 4000


def test_track_command_writes_a_video(tmp_path, capsys):
    # off-screen rendering (EGL) of the run, the Panda drawn with its STL meshes
    gif = tmp_path / "run.gif"
    assert main(["track", "--robot", "panda", "--cycles", "0.1", "--video", str(gif), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["video"] == str(gif)
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames >= 10 and im.size == (480, 360)
