"""``opspace sweep``: run another subcommand over a grid of seeds and options; aggregate the results.

Examples::

    opspace sweep learn --seeds 0-4 --robot planar3 --metric khatib,resolved_acceleration \\
        --set forgetting=0.999,0.9999 --jobs 2 --json -- --minutes 1 --no-ablation --jobs 1
    opspace sweep policy-search --seeds 0-9 --vary method=power,erwr --plot curves.png -- --rollouts 200
    opspace sweep --config grid.toml --jobs 2
    RAY_ADDRESS=auto opspace sweep track --vary law=khatib,qp -- --cycles 1

Grid options go between the subcommand and ``--``; everything after ``--`` is passed unchanged
to every job. Each job's JSON lands in ``--out`` (default ``sweeps/<command>-<hash>``) as it
finishes, so the same command after an interruption resumes where it stopped.
See :mod:`opspace.sweep` for the seeding, the backends and the aggregate.
"""

from __future__ import annotations

import argparse
import sys

from ..cli import print_json
from ..sweep.grid import BACKENDS

NAME = "sweep"
HELP = "run learn, track, policy-search, ... over a grid of seeds and options (local processes or Ray)"


def _grid_options(p) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="the grid from a TOML file (command-line axes override it)")
    p.add_argument("--seeds", help="replicates, e.g. 0-4 or 0,3,7 (each job's --seed derives from one)")
    p.add_argument("--sweep-seed", type=int, help="root of the derived seeds (default 0)")
    p.add_argument("--robot", help="robots to sweep, comma-separated")
    p.add_argument("--metric", help="metrics to sweep, comma-separated")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=V1,V2", help="sweep a --set KEY over values (repeatable)"
    )
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="OPTION=V1,V2",
        help="sweep any option of the subcommand, e.g. --vary law=khatib,qp (repeatable)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="process: local worker processes; ray: Ray (RAY_ADDRESS, else a local instance); "
        "auto: ray if RAY_ADDRESS is set (default)",
    )
    p.add_argument("--jobs", type=int, help="jobs at once (default: 1 locally, the cluster's CPUs on Ray)")
    p.add_argument("--out", metavar="DIR", help="result directory (default sweeps/<command>-<hash>)")
    p.add_argument("--fresh", action="store_true", help="rerun jobs whose results are already in --out")
    p.add_argument("--json", action="store_true", help="print the aggregate as JSON (otherwise a table)")
    p.add_argument("--plot", metavar="FILE.png", help="curves across seeds, where the job JSON has curves")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_arguments(p) -> None:
    _grid_options(p)
    p.add_argument(
        "rest",
        nargs=argparse.REMAINDER,
        metavar="COMMAND [GRID OPTIONS] [-- FIXED ARGS]",
        help="the subcommand to sweep, its grid options, then `--` and the arguments every job gets",
    )


def _parse(args) -> argparse.Namespace:
    """The options given before COMMAND (parsed by cli) merged with those after it."""
    rest = list(args.rest)
    command = rest.pop(0) if rest and not rest[0].startswith("-") else None
    fixed: list[str] = []
    if "--" in rest:
        cut = rest.index("--")
        rest, fixed = rest[:cut], rest[cut + 1 :]
    p = argparse.ArgumentParser(prog=f"opspace sweep {command or ''}".strip())
    _grid_options(p)
    ns, unknown = p.parse_known_args(rest, argparse.Namespace(**{k: v for k, v in vars(args).items() if k != "rest"}))
    if unknown:
        from opspace.sweep import SweepError

        raise SweepError(
            f"not a sweep option: {' '.join(unknown)}; the subcommand's own arguments go after `--`, "
            f"e.g. opspace sweep {command or 'learn'} --seeds 0-4 -- {' '.join(unknown)}"
        )
    ns.command, ns.fixed = command, fixed
    return ns


def _axes(items, what: str) -> list:
    from opspace.sweep import SweepError, split_values

    out = []
    for item in items:
        key, sep, vals = item.partition("=")
        if not sep or not key:
            raise SweepError(f"{what}: expected KEY=V1,V2,..., got {item!r}")
        try:
            out.append((key.lstrip("-"), split_values(vals)))
        except SweepError as exc:
            raise SweepError(f"{what} {key}: {exc}") from None
    return out


def grid_from_args(ns):
    """The :class:`~opspace.sweep.Grid` of parsed sweep arguments (TOML file first, if any)."""
    from opspace.sweep import Grid, SweepError, grid_from_toml, parse_seeds, split_values

    options = [(name, split_values(getattr(ns, name))) for name in ("robot", "metric") if getattr(ns, name)]
    options += _axes(ns.vary, "--vary")
    sets = _axes(ns.set, "--set")
    seeds = parse_seeds(ns.seeds) if ns.seeds is not None else None
    if ns.config:
        over = {"command": ns.command, "options": options, "sets": sets, "seeds": seeds, "fixed": ns.fixed}
        if ns.sweep_seed is not None:
            over["sweep_seed"] = ns.sweep_seed
        return grid_from_toml(ns.config, over)
    if not ns.command:
        raise SweepError(
            "expected a subcommand to sweep (e.g. `opspace sweep learn --seeds 0-4`) or --config FILE.toml"
        )
    return Grid(ns.command, tuple(ns.fixed), tuple(options), tuple(sets), seeds, ns.sweep_seed or 0)


def run(args) -> int:
    from opspace import sweep

    ns = _parse(args)
    grid = grid_from_args(ns)
    result = sweep.run_sweep(grid, ns.out, ns.backend, ns.jobs, fresh=ns.fresh, progress=not ns.quiet)
    agg = sweep.aggregate(result)
    if ns.plot:
        names = sweep.plot(result, ns.plot)
        agg["plot"] = ns.plot if names else None
        if not names:
            print("opspace sweep: no curve in the job results; no plot written", file=sys.stderr)
    if ns.json:
        print_json(agg)
    else:
        print(sweep.table_text(agg))
    return 1 if result.n_failed else 0
