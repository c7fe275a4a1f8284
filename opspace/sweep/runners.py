"""Running a sweep (:mod:`opspace.sweep`): one job in a worker, the process and Ray back ends, the
records of finished jobs and the code version they ran."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

from robots.errors import UnknownNameError
from robots.files import save_text_atomic

from ..cli import _to_builtin
from .grid import BACKENDS, MAX_WORKERS, RAY_HINT, BackendUnavailableError, Grid, Job, SweepError

# -- running -------------------------------------------------------------------------------------


def run_job(argv: Sequence[str]) -> dict:
    """Run ``opspace.cli.main(argv)`` here, capturing its output; the worker function of every
    backend. Returns ``ok``, ``exit_code``, ``result`` (the stdout JSON), ``error``,
    ``stderr_tail`` and ``wall_s``; never raises for a failing job."""
    from .. import cli

    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    error = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(list(argv))
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 1
        except Exception as exc:  # a bug in the job is the job's failure, not the sweep's
            traceback.print_exc()
            code, error = 1, f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    result = None
    if code == 0:
        try:
            result = _last_json(out.getvalue())
        except ValueError:
            code, error = 1, "exit 0 but no JSON object on stdout"
    tail = err.getvalue()[-4000:]
    if code != 0 and error is None:
        lines = [ln for ln in tail.splitlines() if ln.strip()]
        error = lines[-1] if lines else f"exit code {code}"
    return {
        "ok": code == 0,
        "exit_code": int(code),
        "result": result,
        "error": error,
        "stderr_tail": tail,
        "wall_s": wall,
    }


def _last_json(text: str):
    text = text.strip()
    try:
        return json.loads(text)
    except ValueError:
        pass
    dec = json.JSONDecoder()
    for m in reversed(list(re.finditer(r"^\{", text, re.M))):
        try:
            obj, end = dec.raw_decode(text, m.start())
        except ValueError:
            continue
        if not text[end:].strip():
            return obj
    raise ValueError("no JSON object")


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        grid: the grid.
        out: the result directory.
        records: one per job, in grid order (the job file's contents).
        n_run: jobs run this time; ``n_reused``: jobs whose results were already on disk.
        backend: the backend that ran them.
    """

    grid: Grid
    out: Path
    records: list
    n_run: int
    n_reused: int
    backend: str

    @property
    def n_failed(self) -> int:
        return sum(not r["ok"] for r in self.records)


def resolve_backend(backend: str) -> str:
    """``auto`` -> ``ray`` when ``RAY_ADDRESS`` is set, else ``process``."""
    if backend not in BACKENDS:
        raise UnknownNameError("sweep backend", backend, BACKENDS)
    if backend == "auto":
        return "ray" if os.environ.get("RAY_ADDRESS") else "process"
    return backend


def run_sweep(
    grid: Grid,
    out=None,
    backend: str = "auto",
    jobs: int | None = None,
    fresh: bool = False,
    progress: bool = True,
    on_record: Callable[[dict], None] | None = None,
) -> SweepResult:
    """Run every job of ``grid`` not already finished in ``out``; write each as it finishes.

    Args:
        grid: the grid.
        out: result directory (default :meth:`Grid.default_out`); created if missing.
        backend: ``process`` (local spawned worker processes), ``ray`` (``ray.init()``: the
            cluster at ``RAY_ADDRESS``, else a local instance) or ``auto``.
        jobs: jobs in flight at once (default: 1 for ``process``, the cluster's CPUs for ``ray``).
        fresh: rerun finished jobs too (their files are overwritten).
        progress: a tqdm bar over jobs on stderr.
        on_record: called with each new record after it is written (e.g. to count jobs).
    """
    backend = resolve_backend(backend)
    if jobs is not None and not (isinstance(jobs, int) and 1 <= jobs <= MAX_WORKERS):
        raise SweepError(f"jobs: expected an int 1 <= jobs <= {MAX_WORKERS}, got {jobs!r}")
    all_jobs = grid.jobs()
    out = Path(out) if out is not None else grid.default_out()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"--out {str(out)!r}: cannot create the result directory ({exc.strerror})") from exc
    if not os.access(out, os.W_OK | os.X_OK):
        raise SweepError(f"--out {str(out)!r}: expected a writable directory, got one without write permission")
    save_text_atomic(out / "sweep.json", json.dumps(grid.spec(), indent=2) + "\n")
    code = code_version()
    records: dict[int, dict] = {}
    stale = 0
    if not fresh:
        for job in all_jobs:
            rec = _read_record(out, job)
            if rec is not None and rec.get("code") == code:
                records[job.index] = rec
            stale += rec is not None and rec.get("code") != code
    if stale:
        print(f"sweep: {stale} finished job(s) in {out} ran on other code; running them again", file=sys.stderr)
    todo = [j for j in all_jobs if j.index not in records]
    n_reused = len(records)
    from tqdm import tqdm

    bar = tqdm(
        total=len(all_jobs),
        initial=n_reused,
        unit="job",
        desc=f"sweep {grid.command}",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )

    def finished(job: Job, res: dict) -> None:
        rec = {**_record(job, res), "code": code}
        save_text_atomic(out / f"{job.key}.json", json.dumps(rec, indent=1, sort_keys=True, default=_to_builtin) + "\n")
        records[job.index] = rec
        bar.update(1)
        if not rec["ok"]:
            bar.write(f"job {job.index} {job.params} failed: {rec['error']}", file=sys.stderr)
        if on_record is not None:
            on_record(rec)

    try:
        if todo:
            runner = _run_ray if backend == "ray" else _run_processes
            runner(todo, jobs, finished)
    finally:
        bar.close()
    return SweepResult(grid, out, [records[j.index] for j in all_jobs], len(todo), n_reused, backend)


CODE_PACKAGES = ("robots", "osc", "learning", "opspace", "bench")
CODE_SUFFIXES = (".py", ".toml", ".urdf", ".xml")


def code_version() -> str:
    """A hash of the sources a job runs (:data:`CODE_PACKAGES`: their .py, .toml, .urdf and
    .xml files). A finished job is reused only by a sweep on the same code: after an edit,
    the results of the old code are not mixed with the new ones."""
    import importlib.util

    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        if spec is None or not spec.submodule_search_locations:
            continue
        root = Path(list(spec.submodule_search_locations)[0])
        for path in sorted(p for p in root.rglob("*") if p.suffix in CODE_SUFFIXES and "__pycache__" not in p.parts):
            h.update(f"{pkg}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _record(job: Job, res: dict) -> dict:
    return {
        "index": job.index,
        "key": job.key,
        "params": job.params,
        "job_seed": job.seed,
        "argv": list(job.argv),
        **res,
    }


def _read_record(out: Path, job: Job) -> dict | None:
    path = out / f"{job.key}.json"
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (ValueError, UnicodeDecodeError):
        print(f"sweep: {path} is unreadable; rerunning job {job.index}", file=sys.stderr)
        return None
    if rec.get("argv") != list(job.argv):
        return None
    rec["index"], rec["params"] = job.index, job.params  # the same job may sit elsewhere in a grown grid
    return rec


def _run_processes(todo: list[Job], jobs: int | None, finished) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    from ..processes import WorkerPool

    with WorkerPool(min(jobs or 1, len(todo))) as pool:  # left by Ctrl-C or an error: its workers are stopped
        pending = {pool.submit(run_job, job.argv): job for job in todo}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                job = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenProcessPool as exc:
                    raise SweepError(
                        f"a worker process died while running job {job.index} {job.params} ({exc}); "
                        "finished jobs are saved: rerun the same sweep to resume"
                    ) from exc
                finished(job, res)


def _import_ray():
    try:
        import ray
    except ImportError as exc:
        raise BackendUnavailableError(f"the ray backend needs Ray: {RAY_HINT}") from exc
    return ray


def _run_ray(todo: list[Job], jobs: int | None, finished) -> None:
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS") or None
        local = {} if address else {"num_cpus": jobs or 1, "include_dashboard": False}
        ray.init(address=address, log_to_driver=False, logging_level="warning", **local)
    try:
        _ray_loop(ray, todo, jobs, finished)
    finally:
        if started:
            ray.shutdown()


def _ray_loop(ray, todo: list[Job], jobs: int | None, finished) -> None:
    window = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
    remote = ray.remote(num_cpus=1, max_retries=0)(run_job)
    queue = list(todo)
    inflight: dict = {}
    # a bounded window: a job's result is written as soon as it is back, not after the last submit
    while queue or inflight:
        while queue and len(inflight) < window:
            job = queue.pop(0)
            inflight[remote.remote(job.argv)] = job
        done, _ = ray.wait(list(inflight), num_returns=1)
        job = inflight.pop(done[0])
        try:
            res = ray.get(done[0])
        except ray.exceptions.RayError as exc:  # the worker died: the job failed, the sweep goes on
            res = {
                "ok": False,
                "exit_code": -1,
                "result": None,
                "error": f"ray: {type(exc).__name__}: {exc}"[:2000],
                "stderr_tail": "",
                "wall_s": float("nan"),
            }
        finished(job, res)
