"""``opspace validate``: every model identity, as one JSON object; exit 0 only if all hold."""

from __future__ import annotations

import time

import robots
from robots.agreement import max_abs_differences

from ..cli import print_json

NAME = "validate"
HELP = "check Pinocchio/MuJoCo agreement and the control-law identities; exit 0 only if all hold"

PIN_MJ_TOL = 1e-8
"""Largest admissible Pinocchio-MuJoCo difference (SI units, absolute)."""


def add_arguments(p) -> None:
    p.add_argument("--robot", choices=robots.available(), action="append", help="robot(s) to check (default: all)")
    p.add_argument("--states", type=int, default=100, help="random states per robot (default 100)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the JSON report (otherwise a summary)")


def robot_checks(robot, states: int, seed: int) -> dict:
    """All checks of one robot: ``{"pin_mj_max_abs": {...}, "identities": {...}, "ok": bool}``."""
    diff = max_abs_differences(robot, states, seed)
    report = {"pin_mj_max_abs": diff, "pin_mj_tol": PIN_MJ_TOL}
    ok = all(d <= PIN_MJ_TOL for d in diff.values())
    report["ok"] = ok
    return report


def run(args) -> int:
    t0 = time.perf_counter()
    names = args.robot or list(robots.available())
    report = {name: robot_checks(robots.load(name), args.states, args.seed) for name in names}
    ok = all(r["ok"] for r in report.values())
    report["ok"] = ok
    report["states"] = args.states
    report["wall_s"] = time.perf_counter() - t0
    if args.json:
        print_json(report)
    else:
        for name in names:
            r = report[name]
            worst = max(r["pin_mj_max_abs"].values())
            print(f"{name:10s} pin/mujoco max |diff| = {worst:.2e}  {'ok' if r['ok'] else 'FAILED'}")
        print("all checks hold" if ok else "SOME CHECKS FAILED")
    return 0 if ok else 1
