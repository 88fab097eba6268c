"""The ``wheelset`` command: its parser, made of the command groups' subcommands, and
:func:`main`."""

from __future__ import annotations

import argparse

from .. import __version__
from ..commandline import parse, reported, run_then_exit
from ..threads import blas_threads
from .analysis import add_analysis_commands
from .hunting import add_hunting_command
from .reduce import add_reduce_command
from .sweep import add_sweep_command
from .system import add_system_command


def build_parser() -> argparse.ArgumentParser:
    """The ``wheelset`` parser with every command group's subcommands."""
    parser = argparse.ArgumentParser(
        prog="wheelset", description="Finite-element model of a rotating railway wheelset: "
        "mesh, modes, Campbell diagram, the paper's tables and the modal reduction.")
    parser.add_argument("--version", action="version", version=f"wheelset {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    add_analysis_commands(sub)
    add_reduce_command(sub)
    add_sweep_command(sub)
    add_system_command(sub)
    add_hunting_command(sub)
    return parser


def run_command(args: argparse.Namespace) -> int:
    """Run the command of ``args`` (:func:`wheelset.commandline.reported`): its exit
    status, 2 with one message for a request that cannot be met."""
    def work() -> int:
        with blas_threads():  # small matrices: see wheelset.threads
            return args.handler(args)

    return reported(args.prog, work)


def main(argv: list[str] | None = None) -> int:
    """Run ``wheelset`` with ``argv`` (default: the process's arguments); its exit status."""
    args = parse(build_parser(), argv)
    if args.command == "system":  # runs pythonfmu FMUs: end through os._exit
        run_then_exit(lambda: run_command(args))
    return run_command(args)
