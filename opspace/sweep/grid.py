"""A sweep's grid (:mod:`opspace.sweep`): its jobs, their seeds, their argument lists, a grid from TOML."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import itertools
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from robots.errors import ModelFileError, OpspaceError, UnknownNameError

RAY_HINT = 'pip install "opspace[ray]"  (or: pip install ray)'
BACKENDS = ("auto", "process", "ray")
NOT_SWEEPABLE = ("sweep",)
MAX_SEEDS = 10_000
"""Most replicates a sweep takes."""
MAX_JOBS = 100_000
"""Most jobs (the product of the axes) a grid may have: its records are kept in memory."""
MAX_WORKERS = 256
"""Most jobs in flight at once."""
SEED_BITS = 31  # seeds stay valid for any consumer (numpy, MuJoCo, seed + 1 in a signed int)


class SweepError(OpspaceError, ValueError):
    """A grid or a sweep setting is invalid, or a sweep could not run."""


class BackendUnavailableError(OpspaceError, ImportError):
    """The requested backend's package is not installed; the message gives the install command."""


# -- the grid ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Job:
    """One point of the grid.

    Attributes:
        index: the grid index (position in the product of the axes, seeds innermost).
        params: the axis values of this job, ``{"robot": "planar3", "set.forgetting": "0.999",
            "seed": 3}`` (``seed`` is the replicate, present when the grid has a seed axis).
        seed: the seed passed as ``--seed`` (derived from the sweep seed and the replicate), or None.
        argv: the full argument list of ``opspace.cli.main``.
    """

    index: int
    params: dict
    seed: int | None
    argv: tuple[str, ...]

    @property
    def key(self) -> str:
        """A stable name of the job: a hash of its argument list (16 hex digits)."""
        return hashlib.sha256(json.dumps(list(self.argv)).encode()).hexdigest()[:16]

    @property
    def group(self) -> tuple:
        """The job's parameters without the replicate: jobs that differ only by seed share it."""
        return tuple((k, v) for k, v in self.params.items() if k != "seed")


def derive_seed(sweep_seed: int, replicate: int) -> int:
    """The ``--seed`` of replicate ``replicate`` in a sweep seeded ``sweep_seed`` (see the module
    docstring): an int in [0, 2^31)."""
    word = np.random.SeedSequence(int(sweep_seed), spawn_key=(int(replicate),)).generate_state(1, dtype=np.uint32)[0]
    return int(word) >> (32 - SEED_BITS)


def parse_seeds(text) -> tuple[int, ...]:
    """Seeds from ``"0-4"``, ``"0,3,7"``, ``"0-2,5"``, an int, or a list of ints; each >= 0, no repeats."""
    if isinstance(text, bool):
        raise SweepError(f"seeds: expected e.g. '0-4', '0,3,7' or a list of ints >= 0, got {text!r}")
    if isinstance(text, int):
        items: list = [text]
    elif isinstance(text, (list, tuple)):
        items = list(text)
    else:
        items = [p.strip() for p in str(text).split(",")]
    seeds: list[int] = []
    for item in items:
        if isinstance(item, int) and not isinstance(item, bool):
            seeds.append(item)
            continue
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", str(item))
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise SweepError(
                f"seeds: expected e.g. '0-4', '0,3,7' or '0-2,5' (ints >= 0, ranges a-b with a <= b), got {text!r}"
            )
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if len(seeds) + hi - lo + 1 > MAX_SEEDS:
            raise SweepError(
                f"seeds: expected at most {MAX_SEEDS} seeds, got {text!r} ({len(seeds) + hi - lo + 1} or more)"
            )
        seeds.extend(range(lo, hi + 1))
    if not seeds or min(seeds) < 0:
        raise SweepError(f"seeds: expected at least one seed, all >= 0, got {text!r}")
    if len(seeds) > MAX_SEEDS or max(seeds) >= 2**63:
        raise SweepError(f"seeds: expected at most {MAX_SEEDS} seeds, each < 2^63, got {text!r}")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"seeds: expected no repeated seed, got {text!r} -> {seeds}")
    return tuple(seeds)


def split_values(text) -> tuple:
    """Axis values from ``"a,b,c"`` (command line) or a list (TOML); at least one, no repeats."""
    vals = list(text) if isinstance(text, (list, tuple)) else [v.strip() for v in str(text).split(",")]
    if not vals or any(v == "" for v in vals):
        raise SweepError(f"expected comma-separated values, none empty, got {text!r}")
    if len({json.dumps(v) for v in vals}) != len(vals):
        raise SweepError(f"expected no repeated value, got {text!r}")
    return tuple(vals)


@dataclasses.dataclass(frozen=True)
class Grid:
    """A subcommand, the arguments all its jobs share, and the axes that vary.

    Attributes:
        command: the subcommand, as typed (``"learn"``, ``"policy-search"``).
        fixed: arguments every job gets, e.g. ``("--minutes", "1", "--no-ablation")``.
        options: varied options of the subcommand, ``(("robot", ("planar3", "panda")), ...)``;
            values are strings as on the command line, or booleans for flags (present or absent).
        sets: varied ``--set KEY=VALUE`` values, ``(("forgetting", ("0.999", "0.9999")), ...)``.
        seeds: the replicates, or None for no seed axis (the command's own ``--seed`` then holds).
        sweep_seed: the root of every derived seed.
    """

    command: str
    fixed: tuple[str, ...] = ()
    options: tuple[tuple[str, tuple], ...] = ()
    sets: tuple[tuple[str, tuple], ...] = ()
    seeds: tuple[int, ...] | None = None
    sweep_seed: int = 0

    def axes(self) -> list[tuple[str, tuple]]:
        """``(name, values)`` of every axis in product order (``set.KEY`` for --set axes, ``seed`` last)."""
        axes = [(name, vals) for name, vals in self.options] + [(f"set.{k}", vals) for k, vals in self.sets]
        if self.seeds is not None:
            axes.append(("seed", self.seeds))
        return axes

    def jobs(self) -> list[Job]:
        """Every job of the grid, checked against the subcommand's parser (bad values raise SweepError)."""
        parser = _command_parser(self.command)
        self._check(parser)
        axes = self.axes()
        size = math.prod(len(vals) for _, vals in axes)
        if size > MAX_JOBS:
            shape = " x ".join(f"{len(vals)} {name}" for name, vals in axes)
            raise SweepError(f"grid: {shape} is {size} jobs, expected at most {MAX_JOBS}")
        names = [name for name, _ in axes]
        flags = {name for name, _ in self.options if _takes_no_value(parser, name)}
        jobs = []
        for index, combo in enumerate(itertools.product(*(vals for _, vals in axes))):
            params = dict(zip(names, combo, strict=True))
            argv = [self.command, *self.fixed]
            for name, _ in self.options:
                val = params[name]
                if name in flags:
                    argv += [f"--{name}"] if val else []
                else:
                    argv += [f"--{name}", _cli_str(val)]
            for key, _ in self.sets:
                argv += ["--set", f"{key}={_cli_str(params[f'set.{key}'])}"]
            seed = None
            if self.seeds is not None:
                seed = derive_seed(self.sweep_seed, params["seed"])
                argv += ["--seed", str(seed)]
            if "--json" not in self.fixed:
                argv.append("--json")
            job = Job(index, params, seed, tuple(argv))
            _check_argv(parser, job)
            jobs.append(job)
        return jobs

    def _check(self, parser) -> None:
        opts = _long_options(parser)
        where = f"opspace {self.command}"
        if "json" not in opts:
            raise SweepError(f"{where} has no --json option, so its results cannot be collected")
        if self.seeds is not None and "seed" not in opts:
            raise SweepError(f"{where} takes no --seed (it is deterministic); drop the seed axis")
        if self.sets and "set" not in opts:
            raise SweepError(f"{where} takes no --set KEY=VALUE; vary one of its options instead")
        varied = [name for name, _ in self.options] + (["seed"] if self.seeds is not None else [])
        for name, vals in self.options:
            if name not in opts:
                raise UnknownNameError(f"option of {where}", name, sorted(opts))
            if name in ("seed", "set", "json"):
                raise SweepError(
                    f"--{name} cannot be an option axis: use the seed axis (--seeds), --set KEY=V1,V2, or fixed args"
                )
            if _takes_no_value(parser, name) and not all(isinstance(v, bool) for v in vals):
                raise SweepError(f"--{name} is a flag of {where}: expected true/false values, got {list(vals)}")
        if len(set(varied)) != len(varied):
            raise SweepError(f"an option is varied twice: {varied}")
        for name in varied:
            if any(a == f"--{name}" or a.startswith(f"--{name}=") for a in self.fixed):
                raise SweepError(f"--{name} is both varied and in the fixed arguments {list(self.fixed)}; keep one")
        fixed_sets = {a.partition("=")[0] for a in _set_values(self.fixed)}
        for key, _ in self.sets:
            if key in fixed_sets:
                raise SweepError(f"--set {key} is both varied and in the fixed arguments; keep one")

    def spec(self) -> dict:
        """A JSON-able description (the sweep's manifest)."""
        return {
            "command": self.command,
            "fixed": list(self.fixed),
            "options": {k: list(v) for k, v in self.options},
            "sets": {k: list(v) for k, v in self.sets},
            "seeds": None if self.seeds is None else list(self.seeds),
            "sweep_seed": self.sweep_seed,
        }

    def default_out(self) -> Path:
        """``sweeps/<command>-<hash of the command, fixed arguments and sweep seed>``: sweeps
        that share those share their job files (a job's file is named by its own arguments)."""
        ident = json.dumps([self.command, list(self.fixed), self.sweep_seed])
        return Path("sweeps") / f"{self.command}-{hashlib.sha256(ident.encode()).hexdigest()[:10]}"


def _cli_str(val) -> str:
    if isinstance(val, bool):
        return str(val)
    if isinstance(val, float):
        return repr(val)
    return str(val)


def _set_values(argv: Sequence[str]) -> list[str]:
    out = []
    for i, a in enumerate(argv):
        if a == "--set" and i + 1 < len(argv):
            out.append(argv[i + 1])
        elif a.startswith("--set="):
            out.append(a[len("--set=") :])
    return out


def commands() -> dict:
    """``{name: parser}`` of every subcommand a sweep can run."""
    from .. import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {name: p for name, p in sub.choices.items() if name not in NOT_SWEEPABLE}


def _command_parser(command: str):
    parsers = commands()
    if command not in parsers:
        raise UnknownNameError("command to sweep", command, sorted(parsers))
    return parsers[command]


def _long_options(parser) -> dict:
    return {s[2:]: a for a in parser._actions for s in a.option_strings if s.startswith("--")}


def _takes_no_value(parser, name: str) -> bool:
    return _long_options(parser)[name].nargs == 0


def _check_argv(parser, job: Job) -> None:
    """Parse the job's arguments with the subcommand's own parser: a bad value fails here, with
    argparse's message, before any job runs."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            parser.parse_args(list(job.argv[1:]))
    except SystemExit as exc:
        msg = err.getvalue().strip().splitlines()
        raise SweepError(
            f"job {job.index} {job.params}: `opspace {' '.join(job.argv)}` is rejected: {msg[-1] if msg else exc}"
        ) from None


# -- TOML ----------------------------------------------------------------------------------------

TOML_KEYS = ("command", "args", "seeds", "sweep_seed", "grid")


def grid_from_toml(path, overrides: dict | None = None) -> Grid:
    """A grid from a TOML file::

        command = "learn"
        seeds = "0-4"             # or [0, 1, 2, 3, 4]
        sweep_seed = 0
        args = ["--minutes", "1", "--no-ablation"]
        [grid]
        robot = ["planar3"]
        metric = ["khatib", "resolved_acceleration"]
        [grid.set]
        forgetting = [0.999, 0.9999]

    ``overrides`` (from the command line) replace the file's entries of the same name:
    ``command``, ``seeds``, ``sweep_seed`` and ``options``/``sets`` per axis; ``fixed`` is appended.
    """
    try:
        import tomllib
    except ImportError as exc:  # Python 3.10
        raise BackendUnavailableError("reading a sweep TOML file needs Python >= 3.11 (tomllib)") from exc
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise SweepError(f"{path}: no such sweep file") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: not a valid TOML file ({exc})") from exc
    unknown = sorted(set(data) - set(TOML_KEYS))
    if unknown:
        raise UnknownNameError(f"key of sweep file {path}", unknown[0], TOML_KEYS)
    grid = dict(data.get("grid", {}))
    sets = grid.pop("set", {})
    if not isinstance(sets, dict):
        raise SweepError(f"{path}: [grid.set] must be a table KEY = [values], got {sets!r}")
    args = data.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
        raise SweepError(f"{path}: args must be a list of strings, got {args!r}")
    o = overrides or {}
    options = {**{k: split_values(v) for k, v in grid.items()}, **dict(o.get("options", ()))}
    sets = {**{k: split_values(v) for k, v in sets.items()}, **dict(o.get("sets", ()))}
    command = o.get("command") or data.get("command")
    if not command:
        raise SweepError(f'{path}: no command (command = "learn", or name it on the command line)')
    seeds = o.get("seeds") or (parse_seeds(data["seeds"]) if "seeds" in data else None)
    sweep_seed = o.get("sweep_seed", data.get("sweep_seed", 0))
    return Grid(
        command, tuple(args) + tuple(o.get("fixed", ())), tuple(options.items()), tuple(sets.items()), seeds, sweep_seed
    )


