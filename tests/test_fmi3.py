"""The native FMI 3.0 FMU (``python3 build_fmu.py --fmi 3``): the command, its model
description against the FMI 2.0 FMU's, its binaries' export tables, its sources built as
its build description says, and its C host (tests/native/host3.c: checks, outputs equal
to the FMI 2.0 host's, valgrind).  Its runs in fmpy against the FMI 2.0 FMU and the
scenarios both versions share are in tests/test_native_fmu.py; OMSimulator and ecos in
tests/test_third_party_hosts.py."""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from native_helpers import (c_compiler, derivatives_command, description, exports_exactly,
                            guid_of, linux_library, valgrind_clean)


def _variables(root):
    """``{name: attributes}`` of a model description's variables, FMI 2.0 (a
    ``ScalarVariable`` and its ``Real``) or FMI 3.0 (a ``Float64``) alike."""
    found = {}
    for sv in root.find("ModelVariables"):
        attributes = dict(sv.attrib)
        if sv.find("Real") is not None:
            attributes.update(sv.find("Real").attrib)
        found[sv.get("name")] = attributes
    return found


def test_build_fmu_fmi3_builds_and_validates_its_own_fmu(native_fmi3_build, tmp_path):
    """``python3 build_fmu.py --fmi 3``: FMI 3.0 said, its own model identifier, the build
    checks (table, binary) and the time-domain validation against the full model passed;
    the pythonfmu backend builds FMI 2.0 only, and says so before any work."""
    from terminal import redirected

    fmu, run = native_fmi3_build
    assert fmu.is_file()
    assert "(FMI 3.0, model identifier WheelsetRu1shFmi3," in run.stdout
    assert "compiled Linux binary: steps from random states" in run.stdout
    assert "validation passed: every target met" in run.stdout
    assert (fmu.parent / "ru1sh_fmi3_fmu_validation.md").is_file()
    refused = redirected(["build_fmu.py", "--fmi", "3", "--backend", "pythonfmu"], tmp_path,
                         timeout=120)
    assert refused.returncode == 2
    assert "--fmi 3: only the native backend builds FMI 3.0 FMUs" in refused.stderr
    assert not list(tmp_path.iterdir())


def test_fmi3_fmu_validates_and_has_the_fmi2_fmus_variables(native_fmi3, native_fmu):
    """The FMI 3.0 FMU (fmpy validates it clean) declares the FMI 2.0 FMU's variables
    with the same value references, causalities, units, ranges and starts, the same
    derivative of each state, the same units, log categories and default experiment,
    and the same dependencies of each output and initial unknown; plus ``time``, the
    independent variable FMI 3.0 requires; under its own model identifier, with the
    capabilities of the FMI 2.0 FMU."""
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native_fmi3)) == []
    two, three = description(native_fmu), description(native_fmi3)
    assert three.get("fmiVersion") == "3.0" and three.get("instantiationToken")
    old, new = _variables(two), _variables(three)
    time = new.pop("time")
    assert (time["causality"], time["variability"], time["unit"]) == ("independent",
                                                                    "continuous", "s")
    assert int(time["valueReference"]) == len(old)  # after the model's: fmi3Functions.c
    assert list(new) == list(old)
    name_of = {2: {str(i + 1): n for i, n in enumerate(old)},
               3: {a["valueReference"]: n for n, a in new.items()}}
    for name, attributes in old.items():
        mine = dict(new[name])
        if "derivative" in attributes:  # FMI 2.0: the state's index; 3.0: its reference
            assert name_of[3][mine.pop("derivative")] == name_of[2][attributes["derivative"]]
            attributes = {k: v for k, v in attributes.items() if k != "derivative"}
        assert mine == attributes, name
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        assert three.find(tag) is not None, tag
    units = {u.get("name"): u.find("BaseUnit").attrib for u in three.find("UnitDefinitions")}
    assert units == {**{u.get("name"): u.find("BaseUnit").attrib
                        for u in two.find("UnitDefinitions")}, "s": {"s": "1"}}
    assert three.find("DefaultExperiment").attrib == two.find("DefaultExperiment").attrib

    def structure(version, root, tags):
        return [(u.tag if version == 3 else tags[u.tag],
                 name_of[version][u.get("valueReference" if version == 3 else "index")],
                 sorted(name_of[version][d] for d in u.get("dependencies", "").split()))
                for u in root]

    fmi2 = [(tag, *rest) for tag, part in (("Output", "Outputs"),
                                           ("ContinuousStateDerivative", "Derivatives"),
                                           ("InitialUnknown", "InitialUnknowns"))
            for _, *rest in structure(2, two.find(f"ModelStructure/{part}"),
                                      {"Unknown": tag})]
    assert structure(3, three.find("ModelStructure"), {}) == fmi2
    for tag in ("ModelExchange", "CoSimulation"):
        kind = three.find(tag)
        assert kind.get("modelIdentifier") == "WheelsetRu1shFmi3"  # not the FMI 2.0 one
        for flag in ("canGetAndSetFMUState", "canSerializeFMUState",
                     "providesDirectionalDerivatives"):
            assert kind.get(flag) == "true", (tag, flag)
        assert kind.get("needsExecutionTool") == "false"


def fmi3_functions(native_fmi3_dir):
    """Every FMI 3.0 function name, from the standard's header shipped in the FMU."""
    text = (native_fmi3_dir / "sources" / "fmi3Functions.h").read_text()
    names = set(re.findall(r"#define (fmi3\w+)\s+fmi3FullName\(", text))
    assert len(names) == 75
    return names


@pytest.mark.parametrize("binary", ["x86_64-windows/WheelsetRu1shFmi3.dll",
                                    "x86_64-darwin/WheelsetRu1shFmi3.dylib",
                                    "x86_64-linux/WheelsetRu1shFmi3.so"],
                         ids=["windows", "macos", "linux"])
def test_every_fmi3_binary_exports_every_fmi3_function(native_fmi3_dir, binary):
    exports_exactly(native_fmi3_dir / "binaries" / binary, fmi3_functions(native_fmi3_dir),
                     "fmi3")


def test_fmi3_sources_build_as_their_build_description_says(native_fmi3_dir, c_host3,
                                                            tmp_path):
    """``sources/buildDescription.xml`` lists the shipped C files; compiled as it says
    (C99, -Wall -Wextra -pedantic: no warning) they give a library whose outputs equal
    the shipped binary's, step for step."""
    sources = native_fmi3_dir / "sources"
    build = ET.parse(sources / "buildDescription.xml").getroot()
    files = build.findall("BuildConfiguration/SourceFileSet/SourceFile")
    assert build.find("BuildConfiguration").get("modelIdentifier") == "WheelsetRu1shFmi3"
    assert sorted(f.get("name") for f in files) == sorted(p.name for p in sources.glob("*.c"))
    library = tmp_path / "WheelsetRu1shFmi3.so"
    done = subprocess.run(c_compiler() + ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic",
                                          "-shared", "-fPIC", "-o", str(library),
                                          *(str(sources / f.get("name")) for f in files),
                                          "-lm"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    traces = [subprocess.run([str(c_host3), str(path), guid_of(native_fmi3_dir), "trace"],
                             capture_output=True, text=True, timeout=120, check=True).stdout
              for path in (library, linux_library(native_fmi3_dir))]
    rebuilt, shipped = (np.loadtxt(t.splitlines(), ndmin=2) for t in traces)
    # Another compiler may contract or reorder the sums: round-off of each output's peak.
    peak = np.abs(shipped).max(axis=0)
    assert np.all(np.abs(rebuilt - shipped) <= 1e-12 * peak + 1e-15 * peak.max())
    assert shipped.shape == (200, 14) and peak.max() > 0


def test_fmi3_c_host_checks_and_equals_the_fmi2_c_host(c_host3, native_fmi3_dir, c_host,
                                                       native_dir, reduced_for_fmu):  # noqa: F811
    """The FMI 3.0 host's checks (two instances, states, serialization, refused values,
    steps and tokens, time, reset) pass, and its trace equals the FMI 2.0 host's on the
    FMI 2.0 binary to 1e-12 of each output's peak (measured: equal to the bit)."""
    vr_time = str(2 * reduced_for_fmu.n_states + 1 + reduced_for_fmu.n_inputs
                  + reduced_for_fmu.n_outputs + 2)
    assert vr_time == {sv.get("name"): sv.get("valueReference") for sv in ET.parse(
        native_fmi3_dir / "modelDescription.xml").getroot().find("ModelVariables")}["time"]
    library = linux_library(native_fmi3_dir)
    done = subprocess.run([str(c_host3), str(library), guid_of(native_fmi3_dir), "check",
                           vr_time], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "all checks passed" in done.stdout
    traces = []
    for host, folder in ((c_host, native_dir), (c_host3, native_fmi3_dir)):
        done = subprocess.run([str(host), str(linux_library(folder)), guid_of(folder), "trace"],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-3000:]
        traces.append(np.loadtxt(done.stdout.splitlines(), ndmin=2))
    two, three = traces
    peak = np.abs(two).max(axis=0)
    assert two.shape == three.shape == (200, 14) and peak.max() > 0
    assert np.all(np.abs(three - two) <= 1e-12 * peak + 1e-15 * peak.max())


@pytest.mark.parametrize("mode", ["check", "derivatives"])
def test_fmi3_c_host_runs_clean_under_valgrind(c_host3, native_fmi3_dir, reduced_for_fmu,
                                               mode):  # noqa: F811
    """Both modes of the FMI 3.0 host under valgrind: no error, no leak (the FMI 3.0
    layer allocates with calloc and frees what it allocates, also for refused
    instantiations and deserializations)."""
    r = reduced_for_fmu
    vr_time = str(2 * r.n_states + 1 + r.n_inputs + r.n_outputs + 2)
    command = ([str(c_host3), str(linux_library(native_fmi3_dir)), guid_of(native_fmi3_dir),
                "check", vr_time] if mode == "check"
               else derivatives_command(c_host3, native_fmi3_dir, -450.0, r.n_states))
    valgrind_clean(command)
