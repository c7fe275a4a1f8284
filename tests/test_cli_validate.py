"""`opspace validate --json`: one JSON object, exit 0 only if every check holds."""

import json

import pytest

from opspace.cli import main


def test_validate_json_reports_agreement(capsys):
    code = main(["validate", "--json", "--states", "20"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["ok"] is True
    for name in ("planar3", "panda"):
        diffs = report[name]["pin_mj_max_abs"]
        assert set(diffs) >= {"M", "h", "x", "J", "Jdot_v"}
        assert all(v <= 1e-8 for v in diffs.values()), diffs


def test_unknown_robot_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:  # argparse: exit 2 with the valid choices
        main(["validate", "--robot", "nope"])
    assert exc.value.code == 2
    assert "planar3" in capsys.readouterr().err


def test_validate_a_users_arm_from_urdf(capsys):
    import robots

    urdf = robots.example_robot_data_urdf("xarm_description/urdf/xarm7.urdf")
    code = main(["validate", "--urdf", str(urdf), "--frame", "link_eef", "--states", "10", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["ok"] is True and "xarm7" in report
    assert report["xarm7"]["defaults"]["source"] == "computed from the model"


@pytest.mark.parametrize("argv, match", [
    (["--states", "0"], "--states"), (["--states", "-5"], "--states"), (["--seed", "-1"], "--seed"),
    (["--frame", "link_eef"], "go with --urdf"), (["--urdf", "missing.urdf", "--frame", "x"], "does not exist"),
])  # fmt: skip
def test_bad_arguments_exit_2_with_one_line(capsys, argv, match):
    assert main(["validate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1, err
