"""Closed-loop tracking in MuJoCo (spec check 10) for every analytic law on both arms, and the
``opspace track`` command."""

import json

import numpy as np
import pytest

import robots
from opspace.cli import main
from osc import default_reference
from osc.controllers import ANALYTIC_LAWS, analytic_controller
from osc.evaluation import track

ROBOTS = {name: robots.load(name) for name in robots.available()}
CYCLES = 3  # 12 s: two cycles of warm-up, the third is measured (and compared with the second)


@pytest.fixture(scope="module")
def runs():
    """One 3-cycle figure-eight run per (robot, law), shared by the tests below."""
    out = {}
    for name, robot in ROBOTS.items():
        ref = default_reference(robot, "figure8")
        for law in ANALYTIC_LAWS:
            out[name, law] = track(robot, analytic_controller(robot, law, ref), ref, CYCLES)
    return out


@pytest.mark.parametrize("law", ANALYTIC_LAWS)
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_figure_eight_rms_below_1mm_after_two_cycles(runs, robot_name, law):
    # spec check 10: RMS < 1 mm on the third cycle. The exact-model floor is Euler lag, ~0.06-0.15 mm
    m = runs[robot_name, law].metrics
    assert m["warmup_cycles"] == 2 and m["steps"] == CYCLES * 4000
    assert m["rmse_m"] < 1e-3, f"{robot_name=} {law=} rmse={m['rmse_m'] * 1e3:.4f} mm"
    assert m["max_err_m"] < 2e-3, f"{robot_name=} {law=} max={m['max_err_m'] * 1e3:.4f} mm"
    assert m["limit_violations"] == 0, f"{robot_name=} {law=} torque limits exceeded"


@pytest.mark.parametrize("law", ANALYTIC_LAWS)
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_joint_trajectory_is_periodic(runs, robot_name, law):
    # spec check 10: max |q(t) - q(t - 4 s)| over the third cycle < 1e-3 rad (no null-space drift)
    drift = runs[robot_name, law].metrics["joint_drift_rad_per_cycle"]
    assert drift < 1e-3, f"{robot_name=} {law=} {drift=:.2e} rad/cycle"


def test_min_torque_self_motion_on_the_panda_stays_bounded(runs):
    # N = I makes a self-motion before its orbit becomes periodic (osc.posture.default_posture):
    # with kp = 100 the largest excursion from home is ~1.2 rad, all in the first cycle.
    # Regression guard at 1.5 rad; the same law with kp = 25 wanders to 3.9 rad for ~7 cycles
    res = runs["panda", "min_torque"]
    excursion = np.abs(res.log.q - ROBOTS["panda"].q_home).max()
    assert excursion < 1.5, f"{excursion=:.3f} rad"


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_diagnostics_are_recorded(runs, robot_name):
    # far from singularities: sigma_min bounded away from 0, no damping anywhere on the path
    for law in ANALYTIC_LAWS:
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
