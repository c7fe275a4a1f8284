r"""Sweeps: one ``opspace`` experiment over a grid of seeds and options, on local worker
processes or a Ray cluster, with results that do not depend on where a job ran.

A :class:`Grid` names a subcommand (``learn``, ``track``, ``policy-search``, ...), the arguments
every job shares, and the axes that vary: seeds, any option of the subcommand (``--robot``,
``--metric``, ``--law``, ...) and any ``--set KEY=VALUE`` value. Its jobs are the Cartesian
product of the axes, seeds innermost; a job's grid index is its position in that product.

Each job runs ``opspace.cli.main([command, ...args, "--json"])`` in a worker and its stdout JSON
is the job's result; a non-zero exit is a recorded failure, not a crash of the sweep. Running the
subcommand through its command line (rather than a Python API) keeps a sweep working while the
experiments' code changes underneath it.

Seeds. For replicate ``s`` of the seed axis the job gets ``--seed`` equal to the first word of
``numpy.random.SeedSequence(sweep_seed, spawn_key=(s,))`` (NumPy's entropy-mixing seeder, after
M. E. O'Neill's seed_seq design, 2015), shifted to 31 bits. It depends on the sweep seed and the
replicate only -- never on the worker, the backend or the order jobs finish in -- so every
backend and worker count gives the same per-job results. All jobs of one replicate share its
seed (common random numbers: metrics compared on one seed differ by the metric, not by the
noise), and derived seeds are far apart, so a command that uses ``seed + 1`` for a second
learner never reuses another replicate's seed.

Results. Each finished job is written atomically to ``<out>/<key>.json`` (``key``: a hash of the
job's full argument list) with the hash of the code it ran (:func:`code_version`), so an
interrupted sweep resumes without redoing finished jobs, a grid that grows reuses the jobs it
shares with an earlier one, and a job finished by other code is run again. :func:`aggregate` groups the jobs
by everything but the seed and gives, for every numeric figure of the result JSON, the mean, the
sample standard deviation, the Student-t 95 % interval of the mean, the worst and the per-seed
values. A 95 % t-interval from five seeds is wide (``t_{0.975, 4} = 2.78``): report it.
"""


from .grid import (
    BACKENDS,
    MAX_JOBS,
    MAX_SEEDS,
    MAX_WORKERS,
    NOT_SWEEPABLE,
    RAY_HINT,
    SEED_BITS,
    TOML_KEYS,
    BackendUnavailableError,
    Grid,
    Job,
    SweepError,
    commands,
    derive_seed,
    grid_from_toml,
    parse_seeds,
    split_values,
)
from .plots import X_NAMES, curves, plot
from .runners import CODE_PACKAGES, CODE_SUFFIXES, SweepResult, code_version, resolve_backend, run_job, run_sweep
from .summary import HIGHER_IS_BETTER, aggregate, figures, higher_is_better, summarise, table_text

__all__ = [
    "BACKENDS",
    "BackendUnavailableError",
    "CODE_PACKAGES",
    "CODE_SUFFIXES",
    "Grid",
    "HIGHER_IS_BETTER",
    "Job",
    "MAX_JOBS",
    "MAX_SEEDS",
    "MAX_WORKERS",
    "NOT_SWEEPABLE",
    "RAY_HINT",
    "SEED_BITS",
    "SweepError",
    "SweepResult",
    "TOML_KEYS",
    "X_NAMES",
    "aggregate",
    "code_version",
    "commands",
    "curves",
    "derive_seed",
    "figures",
    "grid_from_toml",
    "higher_is_better",
    "parse_seeds",
    "plot",
    "resolve_backend",
    "run_job",
    "run_sweep",
    "split_values",
    "summarise",
    "table_text",
]
