"""The installed package is the whole package: every subpackage listed in pyproject.toml
(they are listed, not found, because the pythonfmu slaves of ``fmu_src/`` ship as
``wheelset.slaves``), every file of the native runtime is package data, and an
installed wheelset finds its slave templates."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_for_installation():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(ROOT / "src").parts)
             for p in (ROOT / "src" / "wheelset").rglob("__init__.py")}
    assert found | {"wheelset.slaves"} == set(config["packages"])
    assert config["package-dir"]["wheelset.slaves"] == "fmu_src"


def test_every_file_of_the_native_runtime_is_installed():
    """Each C file and header of ``wheelset/fmu/native/runtime`` (its component models
    too) matches a pattern of the package data: a wheel without one cannot build the
    FMUs that need it."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = config["package-data"]["wheelset.fmu.native"]
    native = ROOT / "src" / "wheelset" / "fmu" / "native"
    files = [p.relative_to(native) for p in (native / "runtime").rglob("*")
             if p.suffix in (".c", ".h")]
    assert len(files) > 15
    missing = [str(f) for f in files if not any(f.match(pattern) and
                                                len(f.parts) == len(Path(pattern).parts)
                                                for pattern in patterns)]
    assert not missing, f"not in the package data of pyproject.toml: {missing}"


def test_the_slave_templates_are_found_where_the_package_is():
    from wheelset.fmu import SLAVE_TEMPLATES, slave_template

    found = slave_template()
    assert found in SLAVE_TEMPLATES and found.is_file()
    for name in ("contact_slave.py", "rolling_contact_slave.py", "suspension_slave.py"):
        assert (found.parent / name).is_file()
