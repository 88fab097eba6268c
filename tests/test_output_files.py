"""Every kind of file the package writes gets the permissions ``open()`` gives a new
file, ``0o666`` less the umask, though each is written to a temporary file and renamed
(``tempfile.mkstemp`` would make it ``0o600``, readable by its owner alone)."""

from __future__ import annotations

import copy
import os
import stat
import tomllib
from pathlib import Path

import numpy as np
import pytest

from wheelset.reduction import statespace
from wheelset.vehicle import system
from wheelset.fileio import atomic_path, write_text

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "ru1sh_wheelset.toml"
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"


def png(folder: Path) -> list[Path]:
    from wheelset.plots.closed_loop import convergence

    return [convergence([4e-5, 2e-5], [2e-3, 1e-3], 1.0, folder / "c.png")]


def csv(folder: Path) -> list[Path]:
    t = np.linspace(0.0, 1e-3, 5)
    return [system.write_csv(system.History(t, ("a.x",), t[:, None]), folder / "h.csv")]


def md(folder: Path) -> list[Path]:
    return [write_text(folder / "report.md", "# report\n")]


def npz(folder: Path) -> list[Path]:
    """As ``wheelset reduce`` and build_fmu.py write the reduced model."""
    from wheelset.fe.model import parse_model
    from wheelset.reduction import ReductionOptions, reduce_model

    data = tomllib.loads(MODEL.read_text())
    data["mesh"]["max_element_length"] = 0.25
    reduced = reduce_model(parse_model(data), ReductionOptions(modes=2)).reduced
    with atomic_path(folder / "reduced.npz") as tmp:
        statespace.save(reduced, tmp)
    return [folder / "reduced.npz"]


def fmu(folder: Path) -> list[Path]:
    from wheelset.vehicle.components import build_component

    return [build_component("suspension", folder / "primary_suspension.fmu", step=1e-5)]


def ssp(folder: Path) -> list[Path]:
    """The package and the component FMUs it is built from."""
    desc = system.load_description(DESCRIPTION)
    wheelset = folder.parent / "w.fmu"  # packaged as it is: any file serves
    wheelset.write_bytes(b"")
    target = system.build_ssp(desc, folder / "closed_loop.ssp", wheelset)
    return [target, *sorted(system.fmu_folder(target).glob("*.fmu"))]


def sweep(folder: Path) -> list[Path]:
    """A one-variant study: its description, result chunk and merged results."""
    from wheelset.studies import RunOptions, parse_study, run_sweep

    data = tomllib.loads(MODEL.read_text())
    data["mesh"]["max_element_length"] = 0.25
    study = parse_study({"parameters": [{"path": "disks.left_wheel.mass", "values": [300.0]}],
                         "quantities": {"speeds": [0.0], "branches": ["forward1"],
                                        "campbell_speeds": 4, "threshold_grid": 6}},
                        base_data=copy.deepcopy(data), name="one")
    run_sweep(study, folder / "one", options=RunOptions(progress=False, chunk_rows=1))
    files = sorted((folder / "one").rglob("*.*"))
    assert {p.suffix for p in files} == {".json", ".parquet"} and len(files) == 3
    return files


WRITERS = [png, csv, md, npz, fmu, ssp, sweep]


@pytest.fixture(params=[0o022, 0o077], ids=["umask-022", "umask-077"])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


@pytest.mark.parametrize("write", WRITERS, ids=[w.__name__ for w in WRITERS])
def test_an_output_file_has_the_permissions_open_gives(tmp_path, umask, write):
    reference = tmp_path / "by_open"
    with open(reference, "w"):
        pass
    expected = stat.S_IMODE(reference.stat().st_mode)
    assert expected == 0o666 & ~umask
    written = write(tmp_path / "out")
    assert written
    for path in written:
        assert oct(stat.S_IMODE(path.stat().st_mode)) == oct(expected), path
    assert not list((tmp_path / "out").rglob(".*"))  # no temporary file left
