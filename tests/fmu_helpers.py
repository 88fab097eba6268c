"""Helpers of the FMU tests: the FMU built once per session (once for all the session's
workers), and scenarios run in a subprocess (:mod:`fmu_runner`) so that an abort at
interpreter shutdown cannot fail a test whose simulation passed."""

from __future__ import annotations

import json
import os
import pickle
import re
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

RUNNER = Path(__file__).with_name("fmu_runner.py")
#: The closed-loop runner (libcosim, fmpy's SSP simulation, ecos, a component alone).
SYSTEM_RUNNER = Path(__file__).with_name("system_runner.py")
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MODEL = ROOT / "models" / "ru1sh_wheelset.toml"
FORCES = ("F_left_wheel_x", "F_left_wheel_y", "F_left_wheel_z",
          "F_right_wheel_x", "F_right_wheel_y", "F_right_wheel_z")


def run_scenario(job: dict, workdir: Path, timeout: float = 240.0,
                 runner: Path = RUNNER) -> dict:
    """Run ``job`` in a fresh process of ``runner`` (tests/fmu_runner.py, or
    SYSTEM_RUNNER); its result arrays (0-d strings as str)."""
    workdir.mkdir(parents=True, exist_ok=True)
    stem = f"{job['scenario']}_{len(list(workdir.glob('*.json')))}"
    job_file, result_file = workdir / f"{stem}.json", workdir / f"{stem}.npz"
    job_file.write_text(json.dumps(job))
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, str(runner), str(job_file), str(result_file)],
                          capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)
    if done.returncode != 0 or not result_file.exists():
        pytest.fail(f"{runner.name} scenario {job['scenario']} failed (exit "
                    f"{done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    with np.load(result_file) as data:
        return {k: (str(data[k]) if data[k].dtype.kind == "U" and data[k].ndim == 0
                    else data[k]) for k in data.files}


#: Exit statuses of a process killed by SIGABRT (shell and subprocess forms).
_ABORTS = {134, -6}
#: What glibc prints when the pythonfmu wrapper's exit-time destructors find the heap
#: corrupted (README, "What a host needs").
_TEARDOWN_TRACE = re.compile(r"free\\(\\)|corrupted (double-linked list|unsorted chunks|size)"
                             r"|double free or corruption")


def fmpy_command(fmu: Path, csv: Path, *options: str,
                 timeout: float = 600.0) -> subprocess.CompletedProcess:
    """``fmpy simulate FMU --output-file CSV OPTIONS`` as a user runs it, checked.

    The command is the interpreter's own (not PATH's), unbuffered so that what fmpy
    prints survives an abort.  The run passes when it exits 0 with a complete result
    (the last row at the stop time: the default experiment's unless
    ``--stop-time`` is given), or, for a pythonfmu FMU only, when the
    complete result was written and the process then died in the pythonfmu wrapper's
    teardown at interpreter exit, which fmpy's command line cannot avoid (warned, not
    hidden).  Any other exit fails the test."""
    from fmpy import read_model_description

    command = Path(sys.executable).with_name("fmpy")
    assert command.exists(), f"fmpy's command is not installed beside {sys.executable}"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    done = subprocess.run([str(command), "simulate", str(fmu), "--output-file", str(csv),
                           *options], capture_output=True, text=True, timeout=timeout,
                          env=env)
    assert csv.exists(), f"no result file (exit {done.returncode}):\n{done.stderr[-3000:]}"
    last = csv.read_text().splitlines()[-1]
    description = read_model_description(str(fmu))
    stop = float(options[options.index("--stop-time") + 1] if "--stop-time" in options
                 else description.defaultExperiment.stopTime)
    # Times are sums of steps (round-off ~1e-13); a run cut short misses by a step (1e-3
    # relative at 1000 steps), so approx's relative 1e-6 tells them apart.
    assert float(last.split(",")[0]) == pytest.approx(stop), f"cut short at {last!r}"
    teardown = died_in_pythonfmu_teardown(done.returncode, done.stderr, fmu)
    if teardown:
        warnings.warn(f"fmpy simulate aborted at interpreter shutdown (exit "
                      f"{done.returncode}: {teardown}) after writing its complete result")
    else:
        assert done.returncode == 0, done.stderr[-3000:]
    return done


def died_in_pythonfmu_teardown(returncode: int, stderr: str, fmu: Path) -> str | None:
    """glibc's message when a process that ran the pythonfmu FMU ``fmu`` was killed by
    SIGABRT in the wrapper's exit-time destructors (README, "What a host needs"), else
    None (another exit, or an FMU that is not pythonfmu's)."""
    from fmpy import read_model_description

    teardown = _TEARDOWN_TRACE.search(stderr)
    if (returncode in _ABORTS and teardown
            and read_model_description(str(fmu)).generationTool.startswith("PythonFMU")):
        return teardown[0]
    return None


def once_per_session(tmp_path_factory, name: str, produce):
    """``produce(folder)``, computed once for the whole test session: under pytest-xdist
    the first worker to ask computes it into a folder every worker sees and pickles the
    value there, under a file lock; the others wait for it and read it back.  Without
    xdist, a plain session-scoped computation.  ``name``: unique within the session."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        return produce(tmp_path_factory.mktemp(name))
    from filelock import FileLock

    # The session's base folder is the workers' common parent (pytest-N/popen-gwK).
    shared = tmp_path_factory.getbasetemp().parent / "shared"
    shared.mkdir(exist_ok=True)
    stored = shared / f"{name}.pickle"
    with FileLock(str(stored) + ".lock"):
        if stored.is_file():
            return pickle.loads(stored.read_bytes())
        folder = shared / name
        folder.mkdir(exist_ok=True)  # left by a worker whose produce() failed
        value = produce(folder)
        stored.write_bytes(pickle.dumps(value))
        return value


CLOSED_LOOP = ROOT / "systems" / "closed_loop.toml"


def _fresh_clone_builds(folder: Path) -> dict:
    from terminal import on_terminal, redirected

    fmu = redirected(["build_fmu.py", str(DEFAULT_MODEL), "--supports", "free",
                      "--backend", "pythonfmu"], folder)
    assert fmu.returncode == 0, fmu.stdout + fmu.stderr
    package = on_terminal(["system", "build", str(CLOSED_LOOP), "--backend", "pythonfmu",
                           "--components", "pythonfmu", "--quiet"], folder)
    assert package.returncode == 0, package.stdout + package.stderr
    return dict(work=folder, fmu=fmu, package=package)


@pytest.fixture(scope="session")
def fresh_clone_builds(tmp_path_factory) -> dict:
    """Two commands a new user runs in one working folder ``work``: ``python3
    build_fmu.py --supports free --backend pythonfmu`` (stderr to a pipe; its run
    ``fmu``), then ``wheelset system build systems/closed_loop.toml --backend pythonfmu
    --components pythonfmu --quiet`` (stderr on a terminal; its run ``package``; the
    native components have their own tests, tests/test_native_components.py).  Once per session: the free
    FMU and its validation (tests/test_fmu.py), the closed loop's package
    (tests/test_closed_loop.py) and the commands themselves
    (tests/test_system_command.py) are read from it.  Readers must not write into
    ``work``."""
    return once_per_session(tmp_path_factory, "fresh_clone", _fresh_clone_builds)


def _reduced_default(folder: Path):
    from wheelset.fe.model import load_model
    from wheelset.fmu import reduce_for_fmu

    return reduce_for_fmu(load_model(DEFAULT_MODEL))


@pytest.fixture(scope="session")
def reduced_for_fmu(tmp_path_factory):
    """The default model reduced for the FMU (with its stability threshold)."""
    return once_per_session(tmp_path_factory, "reduced_default", _reduced_default)


@pytest.fixture(scope="session")
def built_fmu(tmp_path_factory, reduced_for_fmu) -> Path:
    """The default model's FMU (pythonfmu), built once per session into a temporary
    folder."""
    from wheelset.fmu import build_fmu

    return once_per_session(tmp_path_factory, "pythonfmu_default",
                            lambda folder: build_fmu(reduced_for_fmu, folder / "ru1sh.fmu"))


#: Speeds of the build-time table check for the FMUs a test builds of a variant: each such
#: test compares the variant's outputs with an independent reference at the speeds it
#: runs, so the build's check over 2001 speeds (tested on the session's FMUs and by
#: tests/test_speed_tables.py) would only repeat itself, at 3.5 s of a build's 5.
VARIANT_TABLE_GRID = 201


def build_variant(reduced, target: Path, backend: str = "pythonfmu") -> Path:
    """An FMU of a model variant, built for a test (see :data:`VARIANT_TABLE_GRID`); the
    native one with this machine's binary only (the others cannot run here)."""
    from wheelset.fmu import build_fmu
    from wheelset.fmu.native import NativeOptions, build_native_fmu
    from wheelset.fmu.options import checked_table, default_step

    if backend == "native":
        return build_native_fmu(reduced, target, native=NativeOptions(
            platforms=("linux64",), table_grid=VARIANT_TABLE_GRID))[0]
    table = checked_table(reduced, default_step(reduced), grid=VARIANT_TABLE_GRID)
    return build_fmu(reduced, target, table=table)


def exact_outputs(reduced, speeds, forces, h=1e-4):
    """Outputs after each step, each step one scipy matrix exponential at its speed
    (``speeds[k]``, ``forces[k]`` held over step k): the independent reference."""
    n, m = reduced.n_states, reduced.n_inputs
    x, rows = np.zeros(n), []
    for speed, u in zip(speeds, forces):
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = reduced.A(speed) * h, reduced.B * h
        e = sla.expm(big)
        x = e[:n, :n] @ x + e[:n, n:] @ u
        rows.append(reduced.C @ x + reduced.D @ u)
    return np.array(rows)


def relative(a, b):
    """Largest difference of each output relative to that output's peak in ``b``
    (outputs that stay zero, like a radial bearing's axial force, must stay zero)."""
    peak = np.abs(b).max(axis=0)
    diff = np.abs(a - b).max(axis=0)
    return np.where(peak > 0, diff / np.where(peak > 0, peak, 1.0), diff)


def damaged_copy(fmu: Path, target: Path, member: str, data: bytes | None) -> Path:
    """A copy of ``fmu`` with ``member`` replaced by ``data`` (removed when None)."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            if item.filename != member:
                zout.writestr(item, zin.read(item.filename))
        if data is not None:
            zout.writestr(member, data)
    return target


def constant_input(stop_time: float, **values) -> dict:
    """An fmpy input signal (as a job entry) holding each named input constant."""
    return {"time": [0.0, stop_time], **{k: [v, v] for k, v in values.items()}}


def worst_column_error(run, reference) -> tuple[float, str]:
    """``(difference, column)``: the largest difference of ``run`` from ``reference``
    (histories with ``names`` and ``[name]``, on the same samples) over the reference's
    columns, each relative to its peak; a column all zero must be zero in ``run``."""
    worst, where = 0.0, ""
    for name in reference.names:
        ref = reference[name]
        peak = np.abs(ref).max()
        if peak == 0.0:
            assert np.abs(run[name]).max() == 0.0, name
            continue
        err = np.abs(run[name] - ref).max() / peak
        if err > worst:
            worst, where = err, name
    return worst, where


def first_rows(history, n: int):
    """The first ``n`` samples of a :class:`wheelset.vehicle.system.History`."""
    return type(history)(history.time[:n], history.names, history.values[:n])
