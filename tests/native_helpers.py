"""Fixtures of the native-FMU tests: the default model's native FMU (every platform),
built once per session, and its extracted folder; the free variant's native FMU for
this machine, as the system packages build it."""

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


@pytest.fixture(scope="session")
def native_dir(native_fmu, tmp_path_factory) -> Path:
    """The native FMU unzipped."""
    folder = tmp_path_factory.mktemp("native_unzipped")
    with zipfile.ZipFile(native_fmu) as z:
        z.extractall(folder)
    return folder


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
