"""Each FMU's ``<ModelStructure>`` against its behaviour: the outputs' declared direct
dependencies equal the inputs that finite differences of the outputs show.

The component FMUs (contact, rolling contact, suspension) are static laws: an output
depends on an input when moving that input alone changes the output after one step.
The wheelset FMU's outputs are its states read out (``y = C x``): none lists an input,
and setting every input without a step leaves them as they were.
Every FMU run happens in a subprocess (:mod:`fmu_runner`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmu_helpers import built_fmu, reduced_for_fmu, run_scenario  # noqa: F401
from native_helpers import native_build, native_dir, native_fmu  # noqa: F401

from wheelset.vehicle.components import COMPONENTS, build_component

#: Every input away from zero (so that a product with it shows), the spin at a forward
#: travel of about 100 m/s (the rolling contact needs a positive travel speed).
BASE = 1e-3
SPIN = -200.0
#: Parameters that are zero by default, set so that every structural dependency shows:
#: the rolling contact's spin creep coefficients f23, f33 [N m, N m^2], f33 some hundred
#: times a real one, so that its moment clears the threshold below.
NONZERO = {"rolling_contact": {"spin_creep": 4.0e4, "spin_moment_creep": 3.0e4}}


def structure(path) -> tuple[list[str], dict[str, set[str]], dict[str, set[str] | None]]:
    """From the FMU's XML: its input names; output name -> the names its ``<Outputs>``
    entry's ``dependencies`` list; and each ``<InitialUnknowns>`` entry's name -> the
    names its ``dependencies`` list, ``None`` where the attribute is absent (which FMI
    2.0 reads as "depends on every known", the inputs included)."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = root.find("ModelVariables").findall("ScalarVariable")
    names = {str(i + 1): sv.get("name") for i, sv in enumerate(variables)}
    inputs = [sv.get("name") for sv in variables if sv.get("causality") == "input"]

    def listed(section: str) -> dict[str, set[str] | None]:
        found = {}
        for unknown in root.find("ModelStructure").find(section).findall("Unknown"):
            refs = unknown.get("dependencies")
            found[names[unknown.get("index")]] = (None if refs is None
                                                  else {names[i] for i in refs.split()})
        return found

    declared = {name: refs or set() for name, refs in listed("Outputs").items()}
    return inputs, declared, listed("InitialUnknowns")


@pytest.mark.parametrize("kind", sorted(COMPONENTS))
def test_component_outputs_depend_on_exactly_the_declared_inputs(kind, tmp_path):
    path = build_component(kind, tmp_path / f"{kind}.fmu", step=1e-4)
    inputs, declared, initial = structure(path)
    base = {name: (SPIN if name == "omega" else BASE) for name in inputs}
    r = run_scenario(dict(scenario="feedthrough", fmu=str(path), h=1e-4,
                          inputs={**base, **NONZERO.get(kind, {})}, delta=0.1), tmp_path)
    change = np.abs(r["change"])
    # Linear laws: a dependency moves an output by its coefficient times 1e-4 (in these
    # FMUs at least 1e-7 of that output's size; the rolling contact's torque from the
    # speed is the smallest); round-off of its few terms is 1e-15 of it, so 1e-9 of
    # each output's own size tells the two apart.
    scale = np.maximum(np.abs(r["reference"]), change.max(axis=1))
    found = {str(name): {str(i) for i, moved in zip(r["inputs"], row)
                         if moved > 1e-9 * size}
             for name, row, size in zip(r["outputs"], change, scale)}
    assert found == declared
    assert any(found.values())  # the differences do see dependencies
    assert {name: initial[name] for name in declared} == declared  # at initialization too


@pytest.mark.parametrize("backend", ["native", "pythonfmu"])
def test_wheelset_outputs_depend_on_no_input(backend, request, tmp_path):
    path = request.getfixturevalue("native_fmu" if backend == "native" else "built_fmu")
    inputs, declared, initial = structure(path)
    assert len(declared) >= 20 and not any(deps & set(inputs) for deps in declared.values())
    # At initialization too (an output without the attribute would depend on every
    # input, an algebraic loop for a host that closes the loop through a contact).
    assert {name: initial[name] for name in declared} == declared
    forces = {"omega": 300.0, "F_left_wheel_z": -2e4, "F_right_wheel_y": 5e3}
    r = run_scenario(dict(scenario="held_outputs", fmu=str(path), h=1e-4, steps=20,
                          inputs=forces, moved={"omega": -500.0}), tmp_path)
    assert np.abs(r["before"]).max() > 0
    np.testing.assert_array_equal(r["after"], r["before"])  # bit for bit: nothing computed
