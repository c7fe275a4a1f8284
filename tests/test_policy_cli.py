"""``opspace policy-search``: the JSON report and the plot."""

import json

import numpy as np

from opspace.cli import main


def test_policy_search_json_report(capsys, tmp_path):
    plot = tmp_path / "curve.png"
    argv = ["policy-search", "--task", "dmp1d", "--method", "power", "--rollouts", "60", "--seed", "1", "--json"]
    assert main(argv + ["--plot", str(plot), "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("initial_return", "final_return", "rollouts", "returns", "wall_s", "curve_rollouts", "theta"):
        assert key in report, key
    assert report["rollouts"] == 60 and len(report["returns"]) == len(report["curve_rollouts"]) == 61
    assert abs(report["initial_return"] - 0.7649) < 1e-3, "the PoWER sample code's initial return (spec 5.1)"
    assert report["final_return"] == report["returns"][-1]
    assert plot.stat().st_size > 1000


def test_policy_search_lqr_reports_the_optimum(capsys):
    argv = ["policy-search", "--task", "lqr", "--method", "enac", "--rollouts", "100", "--json", "--no-progress"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["optimal_return"] >= report["final_return"]
    np.testing.assert_allclose(report["return_gap"], report["optimal_return"] - report["final_return"])


def test_policy_search_progress_bar_goes_to_stderr(capsys):
    assert main(["policy-search", "--task", "lqr", "--method", "fd", "--rollouts", "40"]) == 0
    out, err = capsys.readouterr()
    assert "lqr/fd: return" in out and "lqr/fd" in err
