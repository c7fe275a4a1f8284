"""Every subcommand turns a user error into one line on stderr and exit status 2, before any work
starts -- never a traceback (a table of bad arguments)."""

import pytest

from opspace.cli import main

BAD = [
    ("validate", ["--seed", "-1"], "--seed"),
    ("validate", ["--states", "0"], "--states"),
    ("validate", ["--robot", "nope"], "invalid choice"),
    ("learn", ["--seed", "-1"], "--seed"),
    ("learn", ["--minutes", "nan"], "--minutes"),
    ("learn", ["--minutes", "inf"], "--minutes"),
    ("learn", ["--minutes", "0"], "--minutes"),
    ("learn", ["--set", "width_q=abc"], "finite number"),
    ("learn", ["--set", "ridge=nan"], "finite number"),
    ("learn", ["--set", "kp0=[1,2]"], "shape"),
    ("learn", ["--set", "reward=no"], "True or False"),
    ("learn", ["--cycles", "0"], "--cycles"),
    ("learn", ["--save", "missing/dir/m.npz"], "does not exist"),
    ("learn", ["--plot", "missing/dir/p.png"], "does not exist"),
    ("learn", ["--plot", "plot.gif"], ".png"),
    ("learn", ["--heldout", "-1"], "--heldout"),
    ("learn", ["--urdf", "none.urdf"], "--frame"),
    ("track", ["--cycles", "1e-5"], "fewer than two steps"),
    ("track", ["--cycles", "-1"], "--cycles"),
    ("track", ["--model", "m.npz"], "--law learned only"),
    ("track", ["--law", "learned"], "--model"),
    ("track", ["--law", "learned", "--model", "missing.npz"], "no such file"),
    ("track", ["--torque-limit-scale", "-5"], "--law qp only"),
    ("track", ["--law", "qp", "--torque-limit-scale", "-5"], "--torque-limit-scale"),
    ("track", ["--plot", "p.txt"], ".png"),
    ("track", ["--reference", "missing.csv"], "no such file"),
    ("track", ["--outside-region"], "--reference"),
    ("track", ["--law", "pid"], "invalid choice"),
    ("policy-search", ["--seed", "-1"], "seed"),
    ("policy-search", ["--rollouts", "0"], "rollouts"),
    ("policy-search", ["--method", "nope"], "invalid choice"),
    ("skill", ["--rollouts", "0"], "--rollouts"),
    ("skill", ["--seed", "-1"], "--seed"),
    ("skill", ["--task", "nope"], "invalid choice"),
    ("skill", ["--video", "v.txt"], ".gif"),
    ("sweep", ["nope"], "unknown command"),
    ("sweep", ["learn", "--seeds", "x"], "seeds"),
    ("bench", ["--suite", "nope"], "invalid choice"),
]


@pytest.mark.parametrize("command, argv, match", BAD, ids=[f"{c} {' '.join(a)}" for c, a, _ in BAD])
def test_user_errors_exit_2_with_one_line(capsys, command, argv, match):
    try:
        code = main([command, *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, f"{command} {argv}: exit {code}, stderr {err!r}"
    assert match in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
