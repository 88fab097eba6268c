"""``build_fmu.py`` and ``wheelset system`` as a new user runs them on a fresh clone,
in one working folder: the products of each in their own place, the libcosim master's
optional extra, and progress on (and off) a terminal.

The builds use the pythonfmu backend (the place of an FMU does not depend on its
backend, and the pythonfmu build needs no compiler): about half a minute, once per
session (``fresh_clone_builds``, tests/fmu_helpers.py).
"""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from wheelset.vehicle import system

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"
#: ``wheelset`` without libcosimpy, as after ``pip install .``: a finder first on
#: ``sys.meta_path`` refuses it, before anything is imported.
WITHOUT_LIBCOSIMPY = """
import sys

class NotInstalled:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "libcosimpy":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, NotInstalled())
from wheelset.cli import main
main(sys.argv[1:])
"""


def without_libcosimpy(argv, cwd, timeout=300.0) -> subprocess.CompletedProcess:
    """``wheelset ARGV`` in a process where libcosimpy cannot be imported."""
    return subprocess.run([sys.executable, "-c", WITHOUT_LIBCOSIMPY, *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def built(fresh_clone_builds):
    """``python3 build_fmu.py --supports free`` (stderr redirected), then ``wheelset
    system build`` (with --quiet, on a terminal), in one working folder (the session's
    shared run of the two, tests/fmu_helpers.py)."""
    b = fresh_clone_builds
    return b["work"], b["fmu"], b["package"]


def default_step(fmu: Path | zipfile.ZipFile) -> float:
    """The ``DefaultExperiment`` step of an FMU (a file, or a member opened in a
    package)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return float(root.find("DefaultExperiment").get("stepSize"))


def test_the_system_build_leaves_the_free_fmu_of_build_fmu_alone(built):
    """Both are named ``ru1sh_free.fmu``: build_fmu.py's in build/ (its own default
    step), the system's in its package folder build/closed_loop/ (the loop's step), and
    the package carries the latter."""
    work, _, _ = built
    desc = system.load_description(DESCRIPTION)
    free, own = work / "build" / "ru1sh_free.fmu", work / "build" / "closed_loop" / \
        "ru1sh_free.fmu"
    assert default_step(free) == 1e-4  # build_fmu.py's, README "The FMU"
    assert default_step(own) == desc.step == 1e-5
    with zipfile.ZipFile(work / "build" / "closed_loop.ssp") as ssp:
        assert ssp.read("resources/ru1sh_free.fmu") == own.read_bytes()
        for component in ("wheel_rail_contact.fmu", "primary_suspension.fmu"):
            assert ssp.read(f"resources/{component}") == \
                (work / "build" / "closed_loop" / component).read_bytes()
    assert sorted(p.name for p in (work / "build").glob("*.fmu")) == ["ru1sh_free.fmu"]
    assert (work / "build" / "ru1sh_free_fmu_validation.md").is_file()


def test_nothing_off_a_terminal_and_quiet_on_one(built):
    """build_fmu.py into a pipe and ``system build`` with --quiet on a terminal draw no
    progress: stderr stays empty."""
    _, fmu, package = built
    assert fmu.stderr == ""
    assert package.stderr == ""
    assert package.stdout.strip() == str(Path("build") / "closed_loop.ssp")


def test_the_fmpy_master_needs_no_libcosimpy(built):
    """A short run of the package built above by fmpy, libcosimpy not installed."""
    work, _, _ = built
    done = without_libcosimpy(["system", "run", str(DESCRIPTION), "--master", "fmpy",
                               "--stop-time", "1e-4", "--no-reference"], work)
    assert done.returncode == 0, done.stderr
    assert "libcosimpy" not in done.stderr
    rows = (work / "build" / "closed_loop_fmpy.csv").read_text().splitlines()
    assert len(rows) == 1 + 10  # the header and one row a step of 1e-5 s


def test_the_libcosim_master_without_libcosimpy_says_how_to_install_it(tmp_path):
    """Before any work: one message naming the package and the extra, exit status 2,
    nothing built."""
    done = without_libcosimpy(["system", "run", str(DESCRIPTION)], tmp_path, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr == ("wheelset system run: error: needs libcosimpy, of the cosim "
                           "extra: python3 -m pip install 'wheelset[cosim]'\n")
    assert list(tmp_path.iterdir()) == []
