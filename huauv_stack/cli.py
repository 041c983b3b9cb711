"""The `huauv` command. Each subcommand lives in huauv_stack/commands/<name>.py with
`add_parser(subparsers)` and `run(args) -> int`, listed in COMMANDS (imported statically, so the
import-rule test sees every edge; docs/design.md). Heavy imports (mujoco, torch) happen inside
run(), never at parse time.

User errors (bad scenario files, bad arguments, bad input data) raise UserError or
ScenarioError and print one line, with no traceback, and exit 2.
"""

from __future__ import annotations

import argparse
import sys

from huauv_stack.commands import bench, check_scenario, demo, eval, export, fly, sitl, train
from huauv_stack.errors import UserError

COMMANDS = (bench, check_scenario, demo, eval, export, fly, sitl, train)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="huauv",
        description="Hybrid aerial-underwater vehicle stack: sim, control, EKF, RL navigation, MAVLink.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in COMMANDS:
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from sim.scenario import ScenarioError  # pure: no mujoco import

    try:
        return int(args.func(args) or 0)
    except (UserError, ScenarioError) as err:
        print(f"huauv {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"huauv {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
