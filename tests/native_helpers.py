"""Fixtures and helpers of the native-FMU tests: the default model's native FMU (every
platform), built once per session, and its extracted folder; the same as an FMI 3.0 FMU;
the free variant's native FMU for this machine, as the system packages build it; the C
hosts (tests/native/host.c for FMI 2.0, host3.c for FMI 3.0) compiled, and what the
tests of both versions read from an FMU or run on it."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from fmu_helpers import once_per_session

HERE = Path(__file__).parent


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


def description(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def c_compiler() -> list[str]:
    """gcc when the machine has it, else the ziglang package's zig cc."""
    gcc = shutil.which("gcc") or shutil.which("cc")
    return [gcc] if gcc else [sys.executable, "-m", "ziglang", "cc"]


def exports_exactly(binary: Path, functions: set[str], prefix: str) -> None:
    """``binary`` (ELF, PE or Mach-O) exports every one of ``functions`` and nothing but
    names with ``prefix`` and the linkers' own markers: two FMUs in one process share
    nothing."""
    import lief

    parsed = lief.parse(str(binary))
    if isinstance(parsed, lief.PE.Binary):
        exported = {e.name for e in parsed.get_export().entries}
    elif isinstance(parsed, lief.MachO.Binary):
        exported = {s.name[1:] for s in parsed.exported_symbols if s.name.startswith("_")}
    else:
        exported = {s.name for s in parsed.exported_functions}
    missing = functions - exported
    assert not missing, f"{binary.name} does not export {sorted(missing)}"
    linker = {"_init", "_fini", "__dso_handle", "_mh_dylib_header"}
    assert {e for e in exported if not e.startswith(prefix)} <= linker


def guid_of(native_dir):
    """The GUID (FMI 2.0) or the instantiation token (FMI 3.0) of an unzipped FMU."""
    root = ET.parse(native_dir / "modelDescription.xml").getroot()
    return root.get("guid") or root.get("instantiationToken")


def linux_library(native_dir) -> Path:
    """The Linux binary of an unzipped native FMU of either FMI version."""
    root = ET.parse(native_dir / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    folder = "linux64" if root.get("fmiVersion") == "2.0" else "x86_64-linux"
    return native_dir / "binaries" / folder / f"{identifier}.so"


def compile_host(source: Path, sources: Path, out: Path) -> Path:
    """A C host from ``source`` against an FMU's ``sources`` folder (its FMI headers)."""
    done = subprocess.run(c_compiler() + ["-std=c99", "-O2", "-g", "-Wall", "-Wextra", "-I",
                                          str(sources), "-o", str(out), str(source), "-ldl",
                                          "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and "warning" not in done.stderr, done.stderr
    return out


@pytest.fixture(scope="session")
def c_host(native_dir, tmp_path_factory) -> Path:
    """tests/native/host.c compiled (gcc, or the ziglang package's zig cc)."""
    return compile_host(HERE / "native" / "host.c", native_dir / "sources",
                         tmp_path_factory.mktemp("host") / "host")


@pytest.fixture(scope="session")
def c_host3(native_fmi3_dir, tmp_path_factory) -> Path:
    """tests/native/host3.c, the FMI 3.0 host, compiled (gcc, or zig cc)."""
    return compile_host(HERE / "native" / "host3.c", native_fmi3_dir / "sources",
                         tmp_path_factory.mktemp("host3") / "host3")


def derivatives_command(host, folder, speed, n_states):
    """A C host's ``derivatives`` mode, with the states' and derivatives' first value
    references read from the model description."""
    root = ET.parse(folder / "modelDescription.xml").getroot()
    refs = {sv.get("name"): sv.get("valueReference") for sv in root.find("ModelVariables")}
    return [str(host), str(linux_library(folder)), guid_of(folder), "derivatives", repr(speed),
            str(n_states), refs["x[1]"], refs["der(x[1])"]]


def valgrind_clean(command):
    """``command`` under valgrind: exit 0, no memory error, no leak."""
    valgrind = shutil.which("valgrind")
    assert valgrind, "valgrind is not installed (.ci/run installs it: apt-get install valgrind)"
    done = subprocess.run([valgrind, "--error-exitcode=3", "--leak-check=full",
                           "--errors-for-leak-kinds=all", "--show-leak-kinds=all", *command],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in done.stderr
    assert "All heap blocks were freed" in done.stderr
