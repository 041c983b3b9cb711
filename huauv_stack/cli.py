"""The `huauv` command. Each subcommand lives in huauv_stack/commands/<name>.py with
`add_parser(subparsers)` and `run(args) -> int`, listed in COMMANDS (imported statically, so the
import-rule test sees every edge; docs/design.md). Heavy imports (mujoco, torch) happen inside
run(), never at parse time.

User errors (bad scenario files, bad arguments, bad input data) raise UserError or
ScenarioError and print one line, with no traceback, and exit 2.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from huauv_stack.commands import (
    bench,
    check_scenario,
    demo,
    eval,
    export,
    fly,
    plot_training,
    sitl,
    train,
)
from huauv_stack.errors import UserError

COMMANDS = (bench, check_scenario, demo, eval, export, fly, plot_training, sitl, train)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every flag's help ends with its default, unless the help already states it or there is
    none to state (None, or a flag that is off unless given)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (action.default in (None, False, argparse.SUPPRESS) or "default" in text.lower()
                or not action.option_strings):
            return text
        return f"{text} (default: %(default)s)"


def version() -> str:
    """huauv VERSION (commit SHA[, modified]) when run from a git checkout."""
    from importlib import metadata

    try:
        v = metadata.version("huauv-stack")
    except metadata.PackageNotFoundError:
        v = "unknown"
    root = Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return f"huauv {v} (commit {sha}{', modified' if dirty else ''})"
    except (OSError, subprocess.SubprocessError):
        return f"huauv {v}"


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=kw.get("help"))

    def __call__(self, parser, namespace, values, option_string=None):
        print(version())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="huauv",
        description="Hybrid aerial-underwater vehicle stack: sim, control, EKF, RL navigation, MAVLink.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction, help="print the version (and git commit) and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in COMMANDS:
        mod.add_parser(sub)
    for p in sub.choices.values():
        if p.formatter_class in (argparse.HelpFormatter, argparse.RawDescriptionHelpFormatter):
            p.formatter_class = HelpFormatter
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
