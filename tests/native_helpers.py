"""Fixtures of the native-FMU tests: the default model's native FMU (every platform),
built once per session, and its extracted folder; the same as an FMI 3.0 FMU; the free
variant's native FMU for this machine, as the system packages build it."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from fmu_helpers import once_per_session


@pytest.fixture(scope="session")
def native_build(tmp_path_factory, reduced_for_fmu):
    """``(path, TableCheck)`` of the default model's native FMU (every platform), built
    once for the session's workers."""
    from wheelset.fmu.native import build_native_fmu

    return once_per_session(tmp_path_factory, "native_default",
                            lambda folder: build_native_fmu(reduced_for_fmu,
                                                            folder / "ru1sh.fmu"))


@pytest.fixture(scope="session")
def native_fmu(native_build) -> Path:
    return native_build[0]


def _unzipped(fmu: Path, tmp_path_factory, name: str) -> Path:
    folder = tmp_path_factory.mktemp(name)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    return folder


@pytest.fixture(scope="session")
def native_dir(native_fmu, tmp_path_factory) -> Path:
    """The native FMU unzipped."""
    return _unzipped(native_fmu, tmp_path_factory, "native_unzipped")


def _fmi3_build(folder: Path):
    from fmu_helpers import DEFAULT_MODEL
    from terminal import redirected

    fmu = folder / "ru1sh_fmi3.fmu"
    run = redirected(["build_fmu.py", str(DEFAULT_MODEL), "--fmi", "3", "-o", str(fmu)],
                     folder)
    assert run.returncode == 0, run.stdout + run.stderr
    return fmu, run


@pytest.fixture(scope="session")
def native_fmi3_build(tmp_path_factory):
    """``(path, run)`` of ``python3 build_fmu.py --fmi 3`` for the default model (every
    platform, validated in the time domain as the command does), run once for the
    session's workers."""
    return once_per_session(tmp_path_factory, "native_fmi3", _fmi3_build)


@pytest.fixture(scope="session")
def native_fmi3(native_fmi3_build) -> Path:
    return native_fmi3_build[0]


@pytest.fixture(scope="session")
def native_fmi3_dir(native_fmi3, tmp_path_factory) -> Path:
    """The native FMI 3.0 FMU unzipped."""
    return _unzipped(native_fmi3, tmp_path_factory, "native_fmi3_unzipped")


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def versioned_fmu(request) -> Path:
    """The default model's native FMU of FMI 2.0 and, as a second case, of FMI 3.0: for
    the tests whose scenarios hold for both versions."""
    return request.getfixturevalue("native_fmu" if request.param == 2 else "native_fmi3")


#: The communication step of the systems' runs (systems/*.toml) [s]: the free native
#: FMU's default step, at which its speed table is built.
SYSTEM_STEP = 1e-5


@pytest.fixture(scope="session")
def native_free_fmu(tmp_path_factory) -> Path:
    """The default model's free-variant native FMU for this machine (``wheelset system
    build``'s: default step SYSTEM_STEP), built once for the session's workers."""
    from wheelset.fe.model import load_model
    from wheelset.vehicle import system

    root = Path(__file__).resolve().parents[1]

    def build(folder: Path) -> Path:
        return system.build_wheelset_fmu(load_model(root / "models" / "ru1sh_wheelset.toml"),
                                         folder / "ru1sh_free.fmu", "native",
                                         platforms=("linux64",), step=SYSTEM_STEP)

    return once_per_session(tmp_path_factory, "native_free", build)
