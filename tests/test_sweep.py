"""opspace sweep: grids, seeds, backends, resumption and the aggregate (opspace/sweep.py)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from opspace import cli, sweep
from opspace.sweep import Grid, SweepError
from robots.errors import OpspaceError, UnknownNameError

# a tiny grid: 2 methods x 2 seeds of the 1-D movement-primitive task, ~0.05 s per job
FIXED = ("--task", "dmp1d", "--rollouts", "40", "--no-progress")
GRID = Grid("policy-search", FIXED, (("method", ("power", "erwr")),), seeds=(0, 1))


def _results(res: sweep.SweepResult) -> list:
    """Per-job results without wall-time keys, in grid order."""

    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if "wall" not in k}
        return obj

    return [(r["argv"], r["ok"], strip(r["result"])) for r in res.records]


# -- grids and seeds -------------------------------------------------------------------------------


def test_parse_seeds():
    assert sweep.parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert sweep.parse_seeds("0-2,7") == (0, 1, 2, 7)
    assert sweep.parse_seeds([3, 1]) == (3, 1)
    assert sweep.parse_seeds(5) == (5,)
    for bad in ("4-2", "a", "", "1,1", "-1", "0-2,2", True):
        with pytest.raises(SweepError, match="seeds"):
            sweep.parse_seeds(bad)


def test_derived_seeds_depend_on_sweep_seed_and_replicate_only():
    # the oracle: NumPy's SeedSequence word, written out independently of derive_seed
    word = int(np.random.SeedSequence(7, spawn_key=(3,)).generate_state(1, dtype=np.uint32)[0])
    assert sweep.derive_seed(7, 3) == word >> 1
    seeds = [sweep.derive_seed(0, s) for s in range(50)]
    assert len(set(seeds)) == 50 and all(0 <= s < 2**31 for s in seeds)
    # no derived seed is another's seed + 1 (a command using seed + 1 for a second learner)
    assert not set(seeds) & {s + 1 for s in seeds}
    jobs = GRID.jobs()
    assert [j.index for j in jobs] == [0, 1, 2, 3]
    assert [j.params for j in jobs] == [{"method": m, "seed": s} for m in ("power", "erwr") for s in (0, 1)], (
        "seeds innermost"
    )
    # common random numbers: every method of one replicate gets the same seed
    assert jobs[0].seed == jobs[2].seed == sweep.derive_seed(0, 0) != jobs[1].seed
    assert jobs[0].argv == ("policy-search", *FIXED, "--method", "power", "--seed", str(jobs[0].seed), "--json")


@pytest.mark.parametrize(
    "grid, match",
    [
        (Grid("nope"), "unknown command to sweep 'nope'; valid: .*learn"),
        (Grid("sweep"), "unknown command to sweep 'sweep'"),
        (Grid("track", seeds=(0, 1)), "takes no --seed"),
        (Grid("policy-search", options=(("colour", ("red",)),)), "unknown option of opspace policy-search 'colour'"),
        (Grid("policy-search", options=(("method", ("power", "nope")),)), "job 1 .*invalid choice: 'nope'"),
        (Grid("policy-search", options=(("rollouts", ("ten",)),)), "invalid int value: 'ten'"),
        (Grid("policy-search", sets=(("forgetting", ("1",)),)), "takes no --set"),
        (Grid("policy-search", ("--method", "power"), (("method", ("erwr",)),)), "both varied and in the fixed"),
        (Grid("policy-search", ("--seed", "3"), seeds=(0,)), "both varied and in the fixed"),
        (Grid("policy-search", options=(("no-progress", ("yes",)),)), "is a flag .* true/false"),
        (Grid("policy-search", options=(("seed", ("1", "2")),)), "cannot be an option axis"),
    ],
)
def test_bad_grids_raise_clear_errors(grid, match):
    with pytest.raises(OpspaceError, match=match):
        grid.jobs()


def test_bad_command_lines_raise_clear_errors(capsys):
    for argv, match in [
        (["sweep"], "expected a subcommand to sweep"),
        (["sweep", "policy-search", "--vary", "method"], "vary: expected KEY=V1,V2"),
        (["sweep", "policy-search", "--vary", "method=power,,erwr"], "none empty"),
        (["sweep", "policy-search", "--seeds", "3-1"], "seeds: expected"),
        (["sweep", "track", "--robot", "planar3,nope"], "invalid choice: 'nope'"),
        (["sweep", "learn", "--seeds", "0-1", "--minutes", "1"], "arguments go after `--`"),
        (["sweep", "--backend", "ray", "--config", "/nonexistent/grid.toml"], "no such sweep file"),
    ]:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "opspace sweep: error:" in err and match in err, (argv, err)


def test_flag_axis_and_set_axis():
    g = Grid("learn", ("--minutes", "1"), (("no-ablation", (True, False)),), (("forgetting", ("0.999", 0.9999)),))
    argvs = [j.argv for j in g.jobs()]
    assert argvs[0] == ("learn", "--minutes", "1", "--no-ablation", "--set", "forgetting=0.999", "--json")
    assert argvs[3] == ("learn", "--minutes", "1", "--set", "forgetting=0.9999", "--json")


def test_toml_grid_equals_command_line_grid(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(
        'command = "policy-search"\nseeds = "0-1"\nargs = ["--task", "dmp1d", "--rollouts", "40", "--no-progress"]\n'
        '[grid]\nmethod = ["power", "erwr"]\n'
    )
    assert [j.argv for j in sweep.grid_from_toml(path).jobs()] == [j.argv for j in GRID.jobs()]
    over = sweep.grid_from_toml(path, {"seeds": (4,), "options": [("method", ("enac",))]})
    assert [j.params for j in over.jobs()] == [{"method": "enac", "seed": 4}]
    path.write_text('command = "policy-search"\ncolour = 1\n')
    with pytest.raises(UnknownNameError, match="key of sweep file .* 'colour'; valid: command, args"):
        sweep.grid_from_toml(path)
    path.write_text("command = \n")
    with pytest.raises(OpspaceError, match="not a valid TOML file"):
        sweep.grid_from_toml(path)


# -- backends --------------------------------------------------------------------------------------


def test_same_results_whatever_the_backend_and_worker_count(tmp_path):
    one = sweep.run_sweep(GRID, tmp_path / "p1", "process", jobs=1, progress=False)
    two = sweep.run_sweep(GRID, tmp_path / "p2", "process", jobs=2, progress=False)
    assert one.n_failed == 0 and one.n_run == 4, [r["error"] for r in one.records]
    # exact equality, not a tolerance: the same seeds must give the same bits
    assert _results(one) == _results(two)
    pytest.importorskip("ray", reason="ray not installed (pip install 'opspace[ray]')")
    ray = sweep.run_sweep(GRID, tmp_path / "ray", "ray", jobs=2, progress=False)
    assert ray.backend == "ray" and _results(ray) == _results(one)
    # the files on disk are the same records
    for rec in one.records:
        on_disk = json.loads((tmp_path / "ray" / f"{rec['key']}.json").read_text())
        assert on_disk["result"]["final_return"] == rec["result"]["final_return"]


def test_auto_backend_follows_ray_address(monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert sweep.resolve_backend("auto") == "process"
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6379")
    assert sweep.resolve_backend("auto") == "ray"
    with pytest.raises(UnknownNameError, match="valid: auto, process, ray"):
        sweep.resolve_backend("dask")


def test_missing_ray_gives_the_install_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(sweep.BackendUnavailableError, match=r"pip install \"opspace\[ray\]\""):
        sweep.run_sweep(GRID, tmp_path, "ray", progress=False)


def test_a_failing_job_is_recorded_not_fatal(tmp_path, capsys):
    grid = Grid("policy-search", FIXED[:2] + FIXED[4:], (("rollouts", ("0", "40")),))
    res = sweep.run_sweep(grid, tmp_path, "process", jobs=1, progress=False)
    bad, good = res.records
    assert res.n_failed == 1 and not bad["ok"] and bad["exit_code"] == 2 and good["ok"]
    assert "--rollouts" in bad["error"] and "got 0" in bad["error"], bad["error"]  # the command's own message
    agg = sweep.aggregate(res)
    assert agg["groups"][0]["failed"][0]["error"] == bad["error"] and agg["groups"][1]["n_ok"] == 1
    assert "FAILED" in sweep.table_text(agg)
    # through the command line the sweep exits 1 after printing the aggregate
    code = cli.main(
        [
            "sweep",
            "--out",
            str(tmp_path),
            "--quiet",
            "--json",
            "policy-search",
            "--vary",
            "rollouts=0,40",
            "--",
            *FIXED[:2],
            *FIXED[4:],
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["n_failed"] == 1 and out["n_reused"] == 2


# -- resumption ------------------------------------------------------------------------------------


def test_killed_sweep_resumes_without_redoing_finished_jobs(tmp_path):
    out = tmp_path / "out"
    # 8 jobs of ~0.3 s each in one worker: kill -9 the sweep and its worker after 2 are on disk
    argv = [
        "sweep",
        "policy-search",
        "--seeds",
        "0-7",
        "--jobs",
        "1",
        "--out",
        str(out),
        "--quiet",
        "--json",
        "--",
        "--task",
        "dmp1d",
        "--rollouts",
        "300",
        "--no-progress",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-m", "opspace", *argv],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    try:
        while len(_job_files(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p.name: p.stat().st_mtime_ns for p in _job_files(out)}
    assert 2 <= len(done) < 8, f"the kill should land mid-sweep, {len(done)} of 8 jobs done"
    for p in _job_files(out):
        json.loads(p.read_text())  # every file on disk is whole (atomic writes)
    ran = []
    grid = Grid("policy-search", tuple(argv[argv.index("--") + 1 :]), seeds=tuple(range(8)))
    res = sweep.run_sweep(grid, out, "process", jobs=1, progress=False, on_record=ran.append)
    assert res.n_reused == len(done) and res.n_run == 8 - len(done) == len(ran)
    assert {r["key"] + ".json" for r in ran}.isdisjoint(done), "a finished job was run again"
    assert {p.name: p.stat().st_mtime_ns for p in _job_files(out) if p.name in done} == done
    assert res.n_failed == 0 and len(_job_files(out)) == 8
    # a grown grid reuses the jobs it shares
    grown = sweep.run_sweep(Grid(grid.command, grid.fixed, seeds=tuple(range(9))), out, "process", progress=False)
    assert grown.n_reused == 8 and grown.n_run == 1
    # a job finished by other code is run again
    rec = json.loads((out / f"{res.records[0]['key']}.json").read_text())
    (out / f"{rec['key']}.json").write_text(json.dumps({**rec, "code": "other"}))
    again = sweep.run_sweep(grid, out, "process", progress=False)
    assert again.n_reused == 7 and again.n_run == 1 and again.records[0]["code"] == sweep.code_version()


def _job_files(out: Path) -> list:
    return [p for p in out.glob("*.json") if p.name != "sweep.json"] if out.exists() else []


# -- aggregate -------------------------------------------------------------------------------------


def test_summarise_matches_the_t_interval():
    s = sweep.summarise([1.0, 2.0, None, 3.0, 4.0, 5.0], "rmse_m")
    t975_4 = 2.7764451051977987  # Student t quantile, 0.975, 4 degrees of freedom (tables)
    half = t975_4 * math.sqrt(2.5) / math.sqrt(5)
    assert s["n"] == 5 and s["mean"] == 3.0 and s["std"] == pytest.approx(math.sqrt(2.5), rel=1e-15)
    assert s["ci95"] == pytest.approx([3 - half, 3 + half], rel=1e-12)
    assert s["worst"] == 5.0 and s["values"][2] is None, "an error figure is worst when largest"
    assert sweep.summarise([1.0, 2.0, 3.0], "final_return")["worst"] == 1.0, "a return is worst when smallest"
    assert sweep.summarise([7.0, None, 3.5], "diverged_during_training_s")["worst"] == 3.5, "earliest divergence"
    assert sweep.summarise([0.97, 0.95], "region_map.supported_fraction")["worst"] == 0.95, "least support"
    assert sweep.summarise([0.01, 0.03], "unsupported_fraction")["worst"] == 0.03, "most unsupported"
    same = sweep.summarise([0.3, 0.3, 0.3], "x")
    assert same["std"] == 0.0 and same["ci95"] == [0.3, 0.3]
    one = sweep.summarise([2.0], "x")
    assert one["std"] is None and one["ci95"] is None and one["mean"] == 2.0
    assert sweep.summarise([None, float("nan")], "x")["mean"] is None


def test_figures_and_curves():
    r = {
        "seed": 3,
        "rmse_m": 0.1,
        "ok": True,
        "robot": "panda",
        "_x": 1,
        "ab": {"rmse_m": 0.2, "t": None},
        "curve": {"t_s": [1, 2, 3], "err": [0.3, 0.2, 0.1]},
        "returns": [1, 2],
        "curve_rollouts": [0, 5],
    }
    assert sweep.figures(r) == {"rmse_m": 0.1, "ab.rmse_m": 0.2, "ab.t": None}
    r2 = {**r, "curve": {"t_s": [1, 2, 3], "err": [0.5, 0.4, None]}, "returns": [2, 1]}
    c = sweep.curves([r, r2])
    assert set(c) == {"curve.err", "returns"}
    assert c["curve.err"][0] == "t_s" and c["returns"][0] == "curve_rollouts"
    assert np.isnan(c["curve.err"][2][1][2])


def test_command_line_json_and_plot(tmp_path, capsys):
    png = tmp_path / "curves.png"
    head = ["sweep", "policy-search", "--seeds", "0-1", "--vary", "method=power,erwr", "--out", str(tmp_path / "o")]
    code = cli.main([*head, "--quiet", "--json", "--plot", str(png), "--", *FIXED])
    agg = json.loads(capsys.readouterr().out)
    assert code == 0 and agg["n_jobs"] == 4 and agg["plot"] == str(png) and png.stat().st_size > 1000
    for grp in agg["groups"]:
        fr = grp["figures"]["final_return"]
        assert grp["seeds"] == [0, 1] and len(fr["values"]) == 2
        assert fr["mean"] == pytest.approx(np.mean(fr["values"]), rel=1e-12)
        assert fr["ci95"][0] <= fr["mean"] <= fr["ci95"][1]
    # text output of the same (reused) sweep
    assert cli.main([*head, "--quiet", "--", *FIXED]) == 0
    text = capsys.readouterr().out
    assert "4 jobs (0 run, 4 reused" in text and "method=erwr: 2 ok, seeds [0, 1]" in text and "final_return" in text
