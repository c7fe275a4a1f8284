"""Interruptions with real signals: Ctrl-C ends a command with one line and exit 130 at any
moment; kill -9 of a sweep leaves no worker running; a temporary file a killed writer left is
removed by the next save. Oracles: the exit status, stderr, /proc (which processes run), the
folder listing."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from robots import files
from robots.files import remove_stale_temporaries, save_npz_atomic

_STARTED: list = []
"""The commands a test started (killed at its end if still running: a failed test leaves no load)."""


@pytest.fixture(autouse=True)
def _no_command_left_running():
    yield
    while _STARTED:
        proc = _STARTED.pop()
        if proc.poll() is None:
            proc.kill()  # its workers die with it (the parent-death signal)
            proc.wait()


def _default_sigint() -> None:
    # the command as a terminal starts it: a shell's background job (`pytest &`) inherits SIGINT
    # ignored, and Python then never raises KeyboardInterrupt, whatever the command does
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _opspace(*argv, **kwargs):
    proc = subprocess.Popen(
        [sys.executable, "-m", "opspace", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        preexec_fn=_default_sigint, **kwargs,
    )  # fmt: skip
    _STARTED.append(proc)
    return proc


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline") as fh:
            return fh.read()
    except OSError:  # gone meanwhile
        return ""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _started(proc) -> None:
    """Wait until ``proc`` runs the command's own code: the interpreter's start-up (``site``) is
    past once ``opspace.cli`` imports ``json``, whose C extension then appears in the memory map."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            with open(f"/proc/{proc.pid}/maps") as fh:
                if "_json" in fh.read():
                    return
        except OSError:
            pass
        time.sleep(0.005)
    raise AssertionError("the command did not start")


def test_ctrl_c_at_any_moment_exits_130_with_one_line():
    """SIGINT at once as the command starts (its imports), at moments inside the robot package's
    imports (where Python code an extension runs from C left CPython's unhandled-interrupt flag
    set, and MuJoCo's initialisation turns the interrupt into an ImportError) and during the
    work (validate on 10^5 states)."""
    for delay in (0.0, 0.15, 0.3, 0.5, 0.8, 6.0):
        proc = _opspace("validate", "--robot", "panda", "--states", "100000")
        _started(proc)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        lines = err.strip().splitlines()
        assert proc.returncode == 130, f"{delay=}: exit {proc.returncode}, stderr {err!r}"
        assert lines == ["opspace validate: interrupted"] or lines == ["opspace: interrupted"], f"{delay=}: {err!r}"


def _with_workers(argv, settle: float = 1.0):
    """``opspace *argv`` in a new process group, ``settle`` seconds after two worker processes
    exist: (process, worker pids)."""
    proc = _opspace(*argv, start_new_session=True)
    workers: list[int] = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
        time.sleep(0.02)
        workers = [p for p in _children(proc.pid) if "spawn_main" in _cmdline(p)]
    assert len(workers) == 2, f"opspace {argv[0]} started {len(workers)} workers"
    time.sleep(settle)
    return proc, workers


def _sweep_with_workers(tmp_path, settle: float = 1.0):
    """A sweep of 4 long jobs on 2 workers (:func:`_with_workers`)."""
    argv = ["sweep", "policy-search", "--seeds", "0-3", "--jobs", "2", "--out", str(tmp_path / "out"), "--quiet",
            "--", "--task", "dmp1d", "--rollouts", "100000", "--no-progress"]  # fmt: skip
    return _with_workers(argv, settle)


def _gone(workers) -> bool:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    return not any(_alive(p) for p in workers)


def test_kill_9_of_a_sweep_leaves_no_worker(tmp_path):
    proc, workers = _sweep_with_workers(tmp_path)
    proc.kill()  # the parent only, as `kill -9 PID` does
    proc.wait()
    assert _gone(workers), "a worker outlived the killed sweep"


def test_ctrl_c_of_a_sweep_is_one_line_and_ends_its_workers(tmp_path):
    """Ctrl-C while the workers' interpreters start (0 s) and once they run their jobs (1 s)."""
    for settle in (0.0, 1.0):
        proc, workers = _sweep_with_workers(tmp_path / str(settle), settle)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole process group
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130 and err == "opspace sweep: interrupted\n", (settle, proc.returncode, err)
        assert _gone(workers), f"a worker outlived the interrupted sweep ({settle=})"


def test_ctrl_c_of_learn_training_in_workers_is_one_line_ends_them_and_saves_nothing(tmp_path):
    """``opspace learn`` training learner A and B in two worker processes: Ctrl-C to the process
    group exits 130 with one line, the workers are gone and no model file is written."""
    model = tmp_path / "model.npz"
    argv = ["learn", "--robot", "planar3", "--minutes", "30", "--second", "--no-ablation", "--jobs", "2", "--quiet",
            "--save", str(model)]  # fmt: skip
    proc, workers = _with_workers(argv)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err == "opspace learn: interrupted\n", (proc.returncode, err)
    assert _gone(workers), "a training worker outlived the interrupted learn"
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "learn left a file behind"


def test_a_temporary_file_of_a_killed_writer_is_removed_by_the_next_save(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "_TMPFILE_OK", [False])  # the named path, where O_TMPFILE is refused
    target = tmp_path / "model.npz"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f"model.npz.{int(dead.stdout)}.abcd1234.tmp"
    mine = tmp_path / f"model.npz.{os.getpid()}.abcd1234.tmp"  # a live writer's: kept
    other = tmp_path / "other.npz.1.abcd1234.tmp"  # another destination's: kept
    for p in (stale, mine, other):
        p.write_bytes(b"half a file")
    save_npz_atomic(target, {"x": np.zeros(3)})
    assert not stale.exists() and mine.exists() and other.exists()
    assert remove_stale_temporaries(target) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([target.name, mine.name, other.name])
