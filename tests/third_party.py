"""Third-party FMI hosts for the tests: where they are, and OMSimulator's runs.

The prebuilt hosts (the FMU Compliance Checker, OMSimulator) are looked for in
``WHEELSET_FMI_TOOLS`` (a folder), else in ``../shared/tools`` beside the project.  A test
whose host is missing skips, naming the host and how to get it; with
``WHEELSET_REQUIRE_HOSTS`` set (``.ci/run`` sets it when it finds the hosts) it fails
instead.  ecos comes from the test extras (``ecospy``) and needs the Debian package
``libtbb12`` (:func:`require_ecos`).

A pythonfmu FMU needs the interpreter's ``libpython`` loaded into a host that does not
link it (``LD_PRELOAD``), and the pythonfmu wrapper may abort the host at exit after its
work is done (README, "What a host needs"): such a run passes when its report and its
result are complete.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import died_in_pythonfmu_teardown

ROOT = Path(__file__).resolve().parents[1]
#: The third-party hosts' folder: ``WHEELSET_FMI_TOOLS``, or beside the project.
TOOLS = Path(os.environ.get("WHEELSET_FMI_TOOLS", ROOT.parent / "shared" / "tools"))
CHECKER = TOOLS / "fmuCheck.linux64"
OMSIMULATOR = TOOLS / "omsimulator" / "bin" / "OMSimulator"
#: What OMSimulator logs for each algebraic loop it finds between FMUs.
ALGEBRAIC_LOOP = "Alg. loop"


def host_missing(message: str, provided: str) -> None:
    """A host is missing: skip naming it, or fail when the hosts are required
    (``WHEELSET_REQUIRE_HOSTS``; ``provided`` says where .ci/run gets it)."""
    if os.environ.get("WHEELSET_REQUIRE_HOSTS"):
        pytest.fail(f"{message} (WHEELSET_REQUIRE_HOSTS is set: {provided})")
    pytest.skip(message)


def require_host(path: Path, name: str, how: str) -> Path:
    """``path`` when it is an executable; else skip (or fail, when the hosts are
    required) with a message naming the host ``name`` and ``how`` to get it."""
    if path.is_file() and os.access(path, os.X_OK):
        return path
    host_missing(f"{name} is not at {path}: {how}", ".ci/run found the hosts")


def require_ecos() -> None:
    """Skip (or fail, when the hosts are required) unless ecos's engine loads: the
    ``ecospy`` package and the Debian package ``libtbb12`` it needs."""
    done = subprocess.run([sys.executable, "-c", "import ecospy"], capture_output=True,
                          text=True, timeout=120)
    if done.returncode == 0:
        return
    host_missing("ecos (ecospy) does not load: python3 -m pip install ecospy (in the test "
                 "extras); its engine needs the Debian package libtbb12\n"
                 + done.stderr[-1000:], ".ci/run installs both")


def require_wine() -> Path:
    """Wine's 64-bit loader (the Debian package ``wine64``, which .ci/run installs);
    else skip (or fail, when the hosts are required), naming it."""
    import shutil

    for candidate in (shutil.which("wine64"), "/usr/lib/wine/wine64", shutil.which("wine")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return Path(candidate)
    host_missing("Wine is not installed: apt-get install wine64 (Debian), to run the win64 "
                 "binary", ".ci/run installs it")


def libpython() -> Path | None:
    """This interpreter's shared ``libpython``, or None (a static build)."""
    library = sysconfig.get_config_var("LDLIBRARY") or ""
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / library
    shared = library.endswith(".so") or ".so." in library
    return path if shared and path.is_file() else None


def host_environment(pythonfmu: bool) -> dict[str, str]:
    """The environment of a host process: with ``libpython`` preloaded for pythonfmu."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if pythonfmu:
        library = libpython()
        if library is None:
            pytest.skip("this interpreter has no shared libpython for a host to load a "
                        "pythonfmu FMU with")
        env["LD_PRELOAD"] = str(library)
    return env


@dataclass(frozen=True)
class OmsRun:
    """OMSimulator's result: ``columns[name]`` one value per communication point (time
    ``time``), ``name`` without the model's and root system's prefix; its log."""

    time: np.ndarray
    columns: dict[str, np.ndarray]
    log: str

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def read_oms_csv(path: Path, prefix: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """An OMSimulator result file: its times and ``{name: values}`` for the columns
    under ``prefix``.  OMSimulator writes each communication point before and after
    passing values on (two rows of one time): the later row is kept."""
    with open(path) as handle:
        names = [n.strip('"') for n in handle.readline().strip().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    last = np.r_[data[1:, 0] != data[:-1, 0], True]
    data = data[last]
    columns = {n[len(prefix):]: data[:, i] for i, n in enumerate(names) if n.startswith(prefix)}
    return data[:, 0], columns


def run_omsimulator(arguments: list[str], folder: Path, result: Path, prefix: str,
                    pythonfmu: Path | None = None, timeout: float = 600.0) -> OmsRun:
    """``OMSimulator ARGUMENTS`` in ``folder`` (its temporary files there too), its result
    file ``result`` read (:func:`read_oms_csv`).  Fails unless it exits cleanly (or dies
    in the pythonfmu wrapper's teardown; ``pythonfmu``, one of the run's pythonfmu FMUs,
    preloads libpython) and logs no error."""
    host = require_host(OMSIMULATOR, "OMSimulator (OpenModelica's FMI/SSP host)",
                        "build it from OpenModelica/OMSimulator and put it there "
                        "(../shared/tools/README.md)")
    folder.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([str(host), f"--tempDir={folder}", *arguments], cwd=folder,
                          capture_output=True, text=True, timeout=timeout,
                          env=host_environment(pythonfmu is not None))
    log = done.stdout + done.stderr
    if done.returncode != 0 and not (pythonfmu is not None and died_in_pythonfmu_teardown(
            done.returncode, done.stderr, pythonfmu)):
        pytest.fail(f"OMSimulator {' '.join(arguments)}: exit {done.returncode}\n{log[-4000:]}")
    errors = [line for line in log.splitlines() if line.startswith("error:")]
    assert not errors, log[-4000:]
    summary = re.search(r"info:\s+(\d+) errors", log)  # printed after an SSP file's run
    assert summary is None or summary[1] == "0", log[-4000:]
    time, columns = read_oms_csv(result, prefix)
    return OmsRun(time, columns, log)
