"""``opspace policy-search``: one method of the unified family on one task, learning curve as JSON."""

from __future__ import annotations

import sys

from learning.policy_search import METHODS, TASKS, make_task
from learning.policy_search import run as run_search
from robots.errors import InvalidValueError

from ..arguments import output_path, positive
from ..cli import print_json

NAME = "policy-search"
HELP = "run FD, REINFORCE, GPOMDP, eNAC, eRWR or PoWER on a movement-primitive or LQR task"


def add_arguments(p) -> None:
    p.add_argument("--task", choices=TASKS, default="dmp1d", help="task (default dmp1d, the PoWER sample code's task)")
    p.add_argument("--method", choices=METHODS, default="power", help="update rule (default power)")
    p.add_argument("--rollouts", type=int, default=1000, help="rollout budget (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a summary)")
    p.add_argument("--plot", metavar="FILE.png", help="save the learning curve (return vs rollouts, log x)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run_report(task_name: str, method: str, rollouts: int, seed: int, progress: bool = False) -> dict:
    """The JSON report of one run (``returns``: the mean policy's return after each update)."""
    from tqdm import tqdm

    task = make_task(task_name)
    with tqdm(total=rollouts, desc=f"{task_name}/{method}", file=sys.stderr, disable=not progress) as bar:
        result = run_search(task, method, rollouts, seed=seed, progress=bar.update)
    report = {
        "task": task_name,
        "method": method,
        "seed": seed,
        "rollouts": int(result.rollouts[-1]),
        "initial_return": result.initial_return,
        "final_return": result.final_return,
        "returns": result.returns,
        "curve_rollouts": result.rollouts,
        "theta": result.policy.theta,
        "wall_s": result.wall_s,
    }
    if task_name == "lqr":
        theta_opt, j_opt = task.optimum()
        report.update(optimal_return=j_opt, optimal_theta=theta_opt, return_gap=j_opt - result.final_return)
    return report


def run(args) -> int:
    # checked before the progress bar starts: a user error is one line
    positive(args.rollouts, "--rollouts", integer=True)
    if args.seed < 0:
        raise InvalidValueError(f"--seed: expected an integer >= 0, got {args.seed}")
    output_path(args.plot, "--plot", (".png", ".pdf", ".svg"))
    report = run_report(args.task, args.method, args.rollouts, args.seed, progress=not args.no_progress)
    if args.plot:
        from ..plots import plot_return_curves

        plot_return_curves({args.method: ([report["curve_rollouts"]], [report["returns"]])}, args.plot, title=args.task)
    if args.json:
        print_json(report)
    else:
        print(f"{args.task}/{args.method}: return {report['initial_return']:.4f} -> {report['final_return']:.4f} "
              f"after {report['rollouts']} rollouts ({report['wall_s']:.1f} s)")  # fmt: skip
    return 0
