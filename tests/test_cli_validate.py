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
