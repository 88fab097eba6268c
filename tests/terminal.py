"""Commands run as a person runs them: stderr a terminal (a pseudo-terminal of 100
columns, as tqdm needs a width), or redirected to a pipe as a script or CI runs them.

stdout is kept apart either way: only stderr goes through the terminal.
"""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import tempfile
import termios
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD_FMU = ROOT / "build_fmu.py"


def command(argv: list[str]) -> list[str]:
    """The process of ``argv``: ``build_fmu.py ...`` is the script, anything else a
    ``wheelset`` command."""
    if argv[0] == "build_fmu.py":
        return [sys.executable, str(BUILD_FMU), *argv[1:]]
    return [sys.executable, "-m", "wheelset.cli", *argv]


@dataclass(frozen=True)
class Run:
    returncode: int | None  #: None: stopped once ``until`` was seen
    stdout: str
    stderr: str  #: as the terminal received it (``\r\n`` line ends), or the pipe's


def on_terminal(argv: list[str], cwd: Path, until: re.Pattern | None = None,
                timeout: float = 600.0) -> Run:
    """Run ``argv`` with stderr on a pseudo-terminal; stop it (this process, by its id)
    as soon as its stderr matches ``until``, if given."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    with tempfile.TemporaryFile("w+") as out:
        proc = subprocess.Popen(command(argv), cwd=cwd, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=slave)
        os.close(slave)
        received, deadline = b"", time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                ready, _, _ = select.select([master], [], [], 0.2)
                if ready:
                    try:
                        chunk = os.read(master, 4096)
                    except OSError:  # the terminal closed: the process ended
                        chunk = b""
                    if not chunk:
                        break
                    received += chunk
                    if until is not None and until.search(received.decode(errors="replace")):
                        proc.kill()
                        proc.wait()
                        out.seek(0)
                        return Run(None, out.read(), received.decode(errors="replace"))
                elif proc.poll() is not None:
                    break
            else:
                proc.kill()
                raise TimeoutError(f"{argv}: no end after {timeout} s")
            proc.wait(timeout=60)
        finally:
            os.close(master)
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        out.seek(0)
        return Run(proc.returncode, out.read(), received.decode(errors="replace"))


def redirected(argv: list[str], cwd: Path, timeout: float = 600.0, **kwargs) -> Run:
    """Run ``argv`` with stdout and stderr to pipes."""
    done = subprocess.run(command(argv), cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, **kwargs)
    return Run(done.returncode, done.stdout, done.stderr)
