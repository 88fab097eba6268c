"""Progress of long work, on stderr: a bar or stage lines while someone watches.

One convention for every command: progress is drawn on stderr when stderr is a
terminal, and not at all when it is not (a log file, a pipe, a test) or when the
command is asked to be quiet (``--quiet``).  The results themselves go to stdout either
way.

The library draws nothing unless asked: its long functions take ``progress`` (a bool)
and draw through :func:`bar`; the command line decides with :func:`wanted` and writes
its own stages with :class:`Stages`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Iterable, TextIO

from tqdm import tqdm


def wanted(quiet: bool = False, stream: TextIO | None = None) -> bool:
    """Whether to draw progress: ``stream`` (default stderr) is a terminal and the
    command is not quiet."""
    stream = sys.stderr if stream is None else stream
    try:
        return not quiet and stream.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def bar(iterable: Iterable | None = None, *, desc: str, enabled: bool,
        total: int | None = None, unit: str = "it", **options) -> tqdm:
    """A progress bar on stderr, drawn only when ``enabled`` and erased when done (the
    results follow on stdout); ``options`` go to :class:`tqdm.tqdm`."""
    return tqdm(iterable, total=total, desc=desc, unit=unit, disable=not enabled,
                leave=False, file=sys.stderr, **options)


@dataclass(frozen=True)
class Stages:
    """Stage lines ``PROG: what is being done ...`` on stderr, one as each long step
    starts, when ``enabled``.

    Examples
    --------
    >>> stage = Stages("wheelset system build", enabled=False)
    >>> stage("building the wheelset FMU")  # nothing: not enabled
    """

    prog: str
    enabled: bool

    def __call__(self, what: str) -> None:
        if self.enabled:
            print(f"{self.prog}: {what} ...", file=sys.stderr, flush=True)
