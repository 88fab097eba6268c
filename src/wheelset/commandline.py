"""What every command shares: the form of its error messages, ``--quiet`` and the
progress it draws, the check for an optional extra it needs, and the ending of a
process that has run pythonfmu FMUs
(:func:`~wheelset.commandline.run_then_exit`).

A request that cannot be met prints one message in argparse's own form, ``PROG: error:
MESSAGE`` (``wheelset reduce: error: ...``, ``build_fmu.py: error: ...``), and exits
with status 2, as a usage error does.  Progress follows :mod:`wheelset.progress`: drawn
on stderr when it is a terminal, never otherwise, and not at all with ``--quiet``.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
import traceback
from typing import Callable, NoReturn

from .exceptions import EigenSolverError, FmuBuildError
from .progress import Stages, wanted

#: Exit status of a request that cannot be met (argparse's own for a usage error).
EXIT_REQUEST = 2
#: A request that cannot be met: one message, exit status 2 (model and description
#: errors, bad requests and reductions are ValueErrors).
REQUEST_ERRORS = (ValueError, EigenSolverError, FmuBuildError)


def finite_float(text: str) -> float:
    """argparse type: a finite number (argparse names the option in its message)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, found {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number above zero."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive number, found {text!r}")
    return value


def speed_count(text: str) -> int:
    """argparse type: a number of speeds, at least 2."""
    value = positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"expected at least 2 speeds, found {text!r}")
    return value


def error(prog: str, message: str, status: int = EXIT_REQUEST) -> int:
    """Print ``PROG: error: MESSAGE`` on stderr; ``status`` for the caller to return."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return status


def reported(prog: str, work: Callable[[], int]) -> int:
    """Run ``work``: its exit status; a request that cannot be met, or an output that
    cannot be written, prints one message (:func:`error`) and gives 2."""
    try:
        return work()
    except REQUEST_ERRORS as exc:
        return error(prog, str(exc))
    except BrokenPipeError:  # the reader went away (``| head``): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # an output that cannot be written
        where = exc.filename if exc.filename is not None else "output"
        return error(prog, f"cannot write {where}: {exc.strerror or exc}")


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """The ``--quiet`` option of every command."""
    parser.add_argument("--quiet", action="store_true",
                        help="draw no progress (drawn on stderr only when it is a terminal)")


def add_command(subparsers, name: str, handler: Callable[[argparse.Namespace], int],
                **kwargs) -> argparse.ArgumentParser:
    """A command's parser on ``subparsers``: its ``handler``, its ``prog`` (the name its
    messages start with, ``args.prog``), itself (``args.parser``, see :func:`parse`) and
    ``--quiet``; ``kwargs`` go to ``add_parser``."""
    parser = subparsers.add_parser(name, **kwargs)
    add_quiet(parser)
    parser.set_defaults(handler=handler, prog=parser.prog, parser=parser)
    return parser


def parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """``parser.parse_args(argv)``, except that an argument no parser knows is reported
    by the command it was given to (``wheelset system run: error: unrecognized
    arguments: ...``), not by the top-level parser."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        getattr(args, "parser", parser).error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def progress_of(args: argparse.Namespace) -> bool:
    """Whether the command of ``args`` draws progress."""
    return wanted(args.quiet)


def stages_of(args: argparse.Namespace) -> Stages:
    """The stage lines of the command of ``args``."""
    return Stages(args.prog, progress_of(args))


def importable(name: str) -> bool:
    """Whether the top-level package ``name`` can be imported, without importing it."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):  # refused by a finder, or a module without spec
        return False


def missing_extra(prog: str, extra: str, packages) -> int | None:
    """None when every one of ``packages`` is importable; otherwise the error naming the
    missing ones and the install command of ``extra`` (its status, 2)."""
    missing = [name for name in packages if not importable(name)]
    if not missing:
        return None
    return error(prog, f"needs {' and '.join(missing)}, of the {extra} extra: "
                       f"python3 -m pip install 'wheelset[{extra}]'")


def run_then_exit(main: Callable[[], int], failure_code: int = 1) -> NoReturn:
    """Run ``main`` and end the process with its exit code through ``os._exit`` after
    flushing the streams; an exception prints its traceback and exits ``failure_code``.
    ``SystemExit`` (argparse's usage error, ``sys.exit``) is no failure of the code: it
    exits with its own status as the interpreter would, without a traceback.

    For every process that has run a pythonfmu FMU: its wrapper library can abort during
    interpreter shutdown (heap corruption in exit-time destructors, after the work is
    done), and that must not turn a finished run into a failure.
    """
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code
        if code is None:
            code = 0
        elif not isinstance(code, int):  # sys.exit("message"): printed, status 1
            print(code, file=sys.stderr)
            code = 1
    except BaseException:
        traceback.print_exc()
        code = failure_code
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
