"""`opspace learn` for every robot and law (one experiment runner): a saved model is what
`opspace track --law learned` runs; every option works on every robot or is refused with one
line before any work starts. Test-sized budgets (seconds); the headline figures are in BENCHMARKS.md."""

import json

import pytest

import robots
from opspace.cli import main

XARM = str(robots.example_robot_data_urdf("xarm_description/urdf/xarm7.urdf"))
QUICK = ["--minutes", "0.2", "--babble-s", "4", "--cycles", "1", "--quiet", "--jobs", "1", "--json", "--curriculum", "figure8",
         "--heldout", "0"]  # fmt: skip


def _learn(capsys, *argv):
    code = main(["learn", *QUICK, *argv])
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out)


@pytest.mark.parametrize(
    "robot_args, law",
    [(["--robot", "planar3"], "osc"), (["--robot", "panda"], "osc"), (["--robot", "panda"], "resolved_velocity"),
     (["--urdf", XARM, "--frame", "link_eef"], "osc")],
)  # fmt: skip
def test_learn_saves_a_model_that_track_runs(capsys, tmp_path, robot_args, law):
    model = tmp_path / "m.npz"
    r = _learn(capsys, *robot_args, "--law", law, "--save", str(model), "--no-second", "--no-ablation")
    assert model.is_file() and r["saved"] == str(model)
    assert r["law"] == law and r["sim_s"] == pytest.approx(12.0) and r["curve"]["t_s"], r
    err_key = "median_rel_velocity_err" if law == "resolved_velocity" else "median_rel_torque_err"
    assert err_key in r and r["rmse_analytic_m"] < 0.2  # a 12-s run ends mid-way: the analytic loop starts off the path
    assert main(["track", *robot_args, "--law", "learned", "--model", str(model), "--cycles", "0.5", "--json"]) == 0
    tracked = json.loads(capsys.readouterr().out)
    assert tracked["law"] == "learned" and tracked["steps"] > 0


def test_region_training_reports_heldout_region_map_and_region(capsys, tmp_path):
    # the default schedule: a random curriculum in the region, then held-out trajectories drawn
    # with a seed training never used (here 1, plus the named figure8, circle and point)
    model = tmp_path / "p3.npz"
    r = _learn(capsys, "--curriculum", "region", "--heldout", "1", "--second", "--ablation", "--jobs", "2", "--save", str(model))
    assert "ablation_no_reward" in r and "two_learner_disagreement" in r
    held = r["heldout"]
    assert set(held["trajectories"]) == {"random0", "figure8", "circle", "point"}
    for key in ("median_rel_torque_err", "p95_rel_torque_err", "rmse_learned_m", "rmse_analytic_m", "joint_dev_rad",
                "diverged", "fallback_fraction"):  # fmt: skip
        assert key in held["aggregate"], key
        assert all(key in row for row in held["trajectories"].values()), key
    assert set(r["region_map"]) >= {"median", "p95", "supported_fraction"} and r["region_map"]["states"] == 1000
    assert r["region"]["size_m"] == [0.8, 0.5]
    # a path from data inside the region, tracked by the saved model (it carries its region)
    import numpy as np

    from osc.paths import save_reference

    t = np.linspace(0.0, 4.0, 201)
    x = np.stack([1.5 + 0.2 * np.sin(np.pi * t / 2), 1.0 + 0.1 * np.sin(np.pi * t)], axis=1)
    path = tmp_path / "path.csv"
    save_reference(path, t, x)
    assert main(["track", "--law", "learned", "--model", str(model), "--reference", str(path), "--json"]) == 0
    tracked = json.loads(capsys.readouterr().out)
    assert tracked["trajectory"] == str(path) and "fallback_fraction" in tracked
    far = tmp_path / "far.csv"
    save_reference(far, t, x + [1.0, 0.0])
    assert main(["track", "--law", "learned", "--model", str(model), "--reference", str(far)]) == 2
    assert "outside the region" in capsys.readouterr().err


def test_a_model_refuses_another_robot(capsys, tmp_path):
    model = tmp_path / "p3.npz"
    _learn(capsys, "--robot", "planar3", "--save", str(model), "--no-second", "--no-ablation")
    assert main(["track", "--robot", "panda", "--law", "learned", "--model", str(model)]) == 2
    assert "trained on" in capsys.readouterr().err


def test_second_learner_and_ablation_on_the_panda(capsys):
    # the comparison options work on every robot (here off by default, asked for)
    r = _learn(capsys, "--robot", "panda", "--second", "--ablation", "--jobs", "2")
    assert "two_learner_disagreement" in r and "ablation_no_reward" in r
    assert set(r["train_wall_s"]) == {"A", "B", "plain A", "plain B"}


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--minutes", "-1"], "--minutes"), (["--minutes", "nan"], "--minutes"), (["--babble-s", "0"], "--babble-s"),
        (["--jobs", "0"], "--jobs"), (["--seed", "-1"], "--seed"), (["--cycles", "0"], "--cycles"),
        (["--set", "width_q=abc"], "expected a finite number"), (["--set", "reward=no"], "True or False"),
        (["--set", "ridge=nan"], "finite number"), (["--set", "bogus=1"], "learner setting"),
        (["--set", "tau_min=10", "--set", "tau_max=1"], "tau_min <= tau_max"), (["--set", "exponent_clip=-5"], "exponent_clip"),
        (["--robot", "panda", "--payload-change", "-5"], "payload_change"), (["--payload", "-1"], "--payload"),
        (["--law", "resolved_velocity", "--robot", "panda", "--friction", "0.5"], "kinematic law"),
        (["--law", "resolved_velocity", "--metric", "khatib"], "--metric"),
        (["--robot", "planar3", "--null-amplitude", "0.2"], "null_amplitude"),
        (["--save", "no/such/folder/m.npz"], "does not exist"), (["--plot", "out.txt"], ".png"),
        (["--robot", "planar3", "--urdf", XARM, "--frame", "link_eef"], "not both"),
        (["--maturity", "-1"], "--maturity"), (["--maturity", "nan"], "--maturity"),
    ],
)  # fmt: skip
def test_bad_arguments_exit_2_with_one_line_before_any_work(capsys, argv, match):
    assert main(["learn", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1, err


def test_region_settings_are_derived_a_robot_table_overrides_them_and_the_spec_overrides_both():
    # over the region every arm gets learning.derived's rules (settings and support schedule keys),
    # never on the preset; a robot's own [learner.osc.region] goes on top, the spec above it
    import copy
    import dataclasses

    from learning.derived import region_settings
    from opspace.experiments.learning import SCHEDULE_DEFAULTS, Spec, plan
    from osc.metrics import get_metric
    from robots.errors import InvalidValueError, UnknownNameError

    panda = robots.load("panda")
    for robot in (panda, robots.load("planar3")):
        derived = region_settings(robot, "osc", get_metric("khatib"))
        region = plan(robot, Spec(curriculum="region"))
        assert (region.train_fallback, region.maturity, region.maturity_context) == (
            derived["train_fallback"], derived["maturity"], derived["maturity_context"])  # fmt: skip
        for key in ("prior", "field_space", "width_q", "forgetting", "weighting", "sigma"):
            assert getattr(region.config, key) == derived[key], (robot.name, key)
        assert "region" not in robot.defaults.learner["osc"], f"{robot.name} carries a tuned region table"
    preset = plan(panda, Spec(curriculum="figure8"))
    assert (preset.train_fallback, preset.maturity, preset.maturity_context) == ("none", 0.0, False)
    assert preset.schedule["babble_reference"] == SCHEDULE_DEFAULTS["babble_reference"]
    assert preset.config.width_q == panda.defaults.learner["osc"]["width_q"]
    learner = copy.deepcopy(dict(panda.defaults.learner))
    learner["osc"]["region"] = {"width_q": 0.2, "maturity": 50.0}
    panda.defaults = dataclasses.replace(panda.defaults, learner=learner)
    mine = plan(panda, Spec())
    assert (mine.config.width_q, mine.maturity, mine.train_fallback) == (0.2, 50.0, "nominal")
    mine = plan(panda, Spec(train_fallback="posture", maturity=5.0, maturity_context=False, babble_reference="region"))
    assert (mine.train_fallback, mine.maturity, mine.maturity_context) == ("posture", 5.0, False)
    assert mine.schedule["babble_reference"] == "region"
    with pytest.raises(InvalidValueError, match="maturity"):
        plan(panda, Spec(maturity=-1.0))
    with pytest.raises(UnknownNameError, match="babble reference"):
        plan(panda, Spec(babble_reference="everywhere"))
    with pytest.raises(UnknownNameError, match="train fallback"):
        plan(panda, Spec(train_fallback="analytic"))


def test_a_divergence_while_learning_online_is_timed_from_the_hand_over(monkeypatch):
    """The online phase runs in chunks; a divergence 0.25 s into the second chunk is reported
    one chunk plus 0.25 s after the hand-over, and the phase stops there (no simulation: the
    training loop is replaced by one that returns at once)."""
    import opspace.experiments.learning as ex
    from learning.training import TRACKING, History

    robot = robots.load("planar3")
    p = ex.plan(robot, ex.Spec(minutes=4.0, curriculum="figure8", heldout=0, second=False, ablation=False))
    chunks = []

    def instant(learner, sim, behaviour, duration_s, phase=TRACKING, *args, **kwargs):
        hist = History()
        if phase == TRACKING:
            chunks.append(duration_s)
            if len(chunks) == 2:
                hist.diverged_at = 0.25
        return hist

    monkeypatch.setattr(ex, "train", instant)
    run = ex.train_one(robot, p, "A", 0, p.babbling, p.config)
    assert p.track_s > 2 * chunks[0] and len(chunks) == 2
    assert run.history.diverged_at == pytest.approx(chunks[0] + 0.25, abs=1e-12)


def test_a_progress_bar_fed_past_its_total_by_rounding_stays_quiet_and_full():
    """3601 steps of 0.1 s on a 360-s bar (float sums overshoot): no TqdmWarning (an error here)."""
    import warnings
    from types import SimpleNamespace

    from opspace.experiments.workers import bar

    learner = SimpleNamespace(fields=SimpleNamespace(n_fields_=1), tau=0.1)
    update = bar(360.0, "A")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(3601):
            update(0.1, learner, 1e-3)
    update.close()
