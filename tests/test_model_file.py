"""The model file: validation collects every problem with its key path; the mesh rule."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

from wheelset.fe.assembly import build_mesh
from wheelset.exceptions import ModelError
from wheelset.fe.model import ShaftTheory, load_model, parse_model

VALID = {
    "name": "test_axle",
    "description": "a short axle with one wheel and two bearings",
    "material": {"youngs_modulus": 2.1e11, "shear_modulus": 8.076e10, "density": 7850.0},
    "damping": {"mass_coefficient": 0.0, "stiffness_coefficient": 2e-4, "frame": "rotating"},
    "mesh": {"max_element_length": 0.1},
    "speed": {"max": 700.0},
    "sections": [{"length": 0.3, "outer_diameter": 0.13, "inner_diameter": 0.026},
                 {"length": 0.7, "outer_diameter": 0.165, "inner_diameter": 0.026}],
    "disks": [{"name": "wheel", "position": 0.5, "mass": 364.57, "polar_inertia": 54.69,
               "diametral_inertia": 27.88, "rolling_radius": 0.4785,
               "contact_offset": -0.078}],
    "bearings": [{"name": "left", "position": 0.1, "radial_stiffness": 6e12,
                  "axial_stiffness": 2e12},
                 {"name": "right", "position": 0.9, "radial_stiffness": 6e12}],
}

_DELETE = object()


def mutated(changes: dict) -> dict:
    """A copy of VALID with ``{"sections[0].length": value}`` changes (or deletions)."""
    data = copy.deepcopy(VALID)
    for path, value in changes.items():
        *parents, key = re.split(r"\.", path)
        table = data
        for part in parents:
            name, _, index = part.partition("[")
            table = table[name] if not index else table[name][int(index[:-1])]
        if value is _DELETE:
            del table[key]
        else:
            table[key] = value
    return data


def problems_of(data: dict) -> tuple[str, ...]:
    with pytest.raises(ModelError) as info:
        parse_model(data, source="axle.toml")
    assert "axle.toml" in str(info.value)
    return info.value.problems


def test_the_valid_model_parses():
    model = parse_model(copy.deepcopy(VALID))
    assert model.length == pytest.approx(1.0, abs=1e-12)  # a sum of two lengths: 1e-16 m
    assert [d.name for d in model.disks] == ["wheel"]
    assert model.disks[0].is_wheel
    assert model.bearings[1].axial_stiffness == 0.0  # optional, defaults to a radial bearing


# (change, the one problem expected, starting with its key path)
INVALID = [
    pytest.param({"material.colour": "grey"}, "material.colour: unknown key",
                 id="unknown-key"),
    pytest.param({"bearings[1].damping": 1.0}, "bearings[1].damping: unknown key",
                 id="unknown-key-in-array"),
    pytest.param({"material.density": _DELETE}, "material.density: missing required key",
                 id="missing-key"),
    pytest.param({"disks[0].mass": _DELETE}, "disks[0].mass: missing required key",
                 id="missing-key-in-array"),
    pytest.param({"sections[1].length": 0.0, "sections[0].length": 1.0},
                 "sections[1].length: expected a positive number, found 0.0",
                 id="zero-length"),
    pytest.param({"material.youngs_modulus": -2.1e11},
                 "material.youngs_modulus: expected a positive number", id="negative-modulus"),
    pytest.param({"material.shear_modulus": 0}, "material.shear_modulus: expected a positive",
                 id="zero-shear-modulus"),
    pytest.param({"disks[0].mass": 0.0}, "disks[0].mass: expected a positive number",
                 id="zero-mass"),
    pytest.param({"bearings[0].radial_stiffness": -1.0},
                 "bearings[0].radial_stiffness: expected a non-negative number, found -1.0",
                 id="negative-radial-stiffness"),
    pytest.param({"bearings[1].axial_stiffness": -2e12},
                 "bearings[1].axial_stiffness: expected a non-negative", id="negative-axial"),
    pytest.param({"sections[0].inner_diameter": 0.13},
                 "sections[0].inner_diameter: expected below outer_diameter = 0.13",
                 id="inner-equals-outer"),
    pytest.param({"sections[0].inner_diameter": 0.2}, "sections[0].inner_diameter: expected",
                 id="inner-above-outer"),
    pytest.param({"disks[0].position": 1.2}, "disks[0].position: expected within the shaft",
                 id="disk-outside"),
    pytest.param({"bearings[0].position": -0.01},
                 "bearings[0].position: expected within the shaft", id="bearing-outside"),
    pytest.param({"bearings[1].name": "left"}, "bearings[1].name: duplicate name 'left'",
                 id="duplicate-bearing-name"),
    pytest.param({"bearings[0].name": "wheel"}, "bearings[0].name: duplicate name 'wheel'",
                 id="bearing-named-like-disk"),
    pytest.param({"damping.frame": "viscous"}, "damping.frame: expected one of 'rotating'",
                 id="bad-damping-frame"),
    pytest.param({"name": "RU1-Sh"}, "name: expected an identifier", id="bad-model-name"),
    pytest.param({"disks[0].name": "left wheel"}, "disks[0].name: expected an identifier",
                 id="bad-disk-name"),
    pytest.param({"material.density": "7850"},
                 "material.density: expected a number, found '7850'", id="string-number"),
    pytest.param({"speed.max": math.nan}, "speed.max: expected a finite number",
                 id="not-a-number"),
    pytest.param({"mesh.max_element_length": True},
                 "mesh.max_element_length: expected a number, found True", id="boolean"),
    pytest.param({"disks[0].rolling_radius": _DELETE},
                 "disks[0].contact_offset: given without rolling_radius",
                 id="contact-without-wheel"),
    pytest.param({"shaft": "timoshenko"}, "shaft: expected a table", id="shaft-not-a-table"),
    pytest.param({"shaft": {"theory": "rayleigh"}},
                 "shaft.theory: expected one of 'euler-bernoulli', 'timoshenko', found "
                 "'rayleigh'", id="unknown-theory"),
    pytest.param({"shaft": {"theory": "timoshenko", "kappa": 0.8}}, "shaft.kappa: unknown key",
                 id="unknown-shaft-key"),
    pytest.param({"shaft": {"theory": "timoshenko", "shear_coefficient": 0.0}},
                 "shaft.shear_coefficient: expected a positive number, found 0.0",
                 id="zero-shear-coefficient"),
    pytest.param({"shaft": {"theory": "timoshenko", "shear_coefficient": "cowper"}},
                 "shaft.shear_coefficient: expected a number, found 'cowper'",
                 id="shear-coefficient-not-a-number"),
    pytest.param({"shaft": {"shear_coefficient": 0.8}},
                 "shaft.shear_coefficient: used only with theory = 'timoshenko', found with "
                 "theory = 'euler-bernoulli'", id="shear-coefficient-without-timoshenko"),
    pytest.param({"shaft": {"theory": "timoshenko"}, "material.shear_modulus": 7e10},
                 "material.shear_modulus: Cowper's shear coefficient", id="poisson-too-large"),
]


@pytest.mark.parametrize("change, expected", INVALID)
def test_each_problem_is_reported_with_its_key_path(change, expected):
    problems = problems_of(mutated(change))
    assert len(problems) == 1, problems
    assert problems[0].startswith(expected)


def test_the_shaft_theory_defaults_to_euler_bernoulli():
    assert parse_model(copy.deepcopy(VALID)).shaft == ShaftTheory("euler-bernoulli", None)
    model = parse_model(mutated({"shaft": {"theory": "timoshenko"}}))
    assert model.shaft == ShaftTheory("timoshenko", None)  # None: Cowper's formula
    model = parse_model(mutated({"shaft": {"theory": "timoshenko", "shear_coefficient": 0.55}}))
    assert model.shaft == ShaftTheory("timoshenko", 0.55)


def test_a_given_shear_coefficient_needs_no_poisson_ratio_in_range():
    """Cowper's formula needs -1 < nu < 0.5; a coefficient of the user's own does not."""
    change = {"shaft": {"theory": "timoshenko", "shear_coefficient": 0.8},
              "material.shear_modulus": 7e10}
    assert parse_model(mutated(change)).shaft.shear_coefficient == 0.8


def test_a_bad_section_length_is_not_followed_by_positions_outside_the_shaft():
    """A negative length shortens the axle; the disk and bearings are not to blame."""
    problems = problems_of(mutated({"sections[1].length": -0.7}))
    assert problems == ("sections[1].length: expected a positive number, found -0.7",)


def test_numbers_in_messages_carry_no_float_noise():
    """0.1 + 0.2 is 0.30000000000000004 in binary; the message says 0.3."""
    change = {"sections[0].length": 0.1, "sections[1].length": 0.2,
              "bearings[0].position": 0.0, "bearings[1].position": 0.3}
    problems = problems_of(mutated(change))
    assert problems == ("disks[0].position: expected within the shaft, 0 .. 0.3 m, "
                        "found 0.5",)


def test_every_problem_is_reported_in_one_error():
    change = {"material.density": -1.0, "sections[1].outer_diameter": _DELETE,
              "bearings[1].position": 3.0, "damping.frame": "both", "name": "Axle"}
    problems = problems_of(mutated(change))
    paths = sorted(p.split(":")[0] for p in problems)
    assert paths == ["bearings[1].position", "damping.frame", "material.density", "name",
                     "sections[1].outer_diameter"]


def test_the_message_lists_each_problem():
    with pytest.raises(ModelError) as info:
        parse_model(mutated({"disks[0].mass": -1.0, "bearings[0].name": "right"}),
                    source="axle.toml")
    message = str(info.value)
    assert message.startswith("axle.toml: 2 problem(s)")
    assert all(p in message for p in info.value.problems)


def test_a_model_error_is_a_value_error():
    assert issubclass(ModelError, ValueError)


def test_a_model_without_bearings_or_disks_is_valid():
    data = mutated({"bearings": _DELETE, "disks": _DELETE, "damping": _DELETE})
    model = parse_model(data)
    assert model.bearings == () and model.disks == ()
    assert model.damping.stiffness_coefficient == 0.0


def test_load_model_names_a_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ModelError, match=re.escape(str(path))):
        load_model(path)


def test_load_model_names_a_file_that_is_not_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "axle"\n[material\n')
    with pytest.raises(ModelError, match=re.escape(str(path)) + ".*not a valid TOML"):
        load_model(path)


def test_load_model_names_the_file_in_validation_errors(tmp_path):
    path = tmp_path / "incomplete.toml"
    path.write_text('name = "axle"\n')
    with pytest.raises(ModelError) as info:
        load_model(path)
    assert str(info.value).startswith(str(path))
    assert "material: missing required key" in info.value.problems


def test_the_default_model_is_the_papers_wheelset(default_model):
    m = default_model
    assert m.name == "ru1sh"
    assert m.length == pytest.approx(2.216, abs=1e-12)  # a sum of the sections': 4e-16 m
    assert [d.position for d in m.disks] == [0.396, 1.820]
    assert all((d.mass, d.polar_inertia, d.diametral_inertia) == (364.57, 54.69, 27.88)
               for d in m.disks)
    assert [(b.position, b.radial_stiffness, b.axial_stiffness) for b in m.bearings] == [
        (0.088, 6e12, 2e12), (2.128, 6e12, 0.0)]
    assert (m.damping.stiffness_coefficient, m.damping.frame) == (0.0002, "rotating")
    outer = [s.outer_diameter for s in m.sections]
    assert outer == outer[::-1], "the axle is symmetric"
    assert {s.inner_diameter for s in m.sections} == {0.026}
    assert len(m.sha256) == 64 and m.source.endswith("ru1sh_wheelset.toml")


def test_the_mesh_rule(default_model):
    """Nodes at every section boundary, disk and bearing; each interval between them
    split into ceil(length / max_element_length) equal elements."""
    m = default_model
    mesh = build_mesh(m)
    bounds = np.concatenate([[0.0], np.cumsum([s.length for s in m.sections])])
    keys = np.unique(np.round(np.concatenate(
        [bounds, [d.position for d in m.disks], [b.position for b in m.bearings]]), 12))
    # Nodes by arithmetic on lengths: 4e-16 m off (measured); the closest keys are 15 mm apart.
    on_key = [np.flatnonzero(np.isclose(mesh.nodes, x, atol=1e-9)) for x in keys]
    assert all(len(i) == 1 for i in on_key)
    first = [int(i[0]) for i in on_key]
    for a, b, i, j in zip(keys[:-1], keys[1:], first[:-1], first[1:]):
        # A quotient's round-off (1e-16) must not add an element to a whole number of them.
        assert j - i == math.ceil((b - a) / m.max_element_length - 1e-12)
        # Differences of node positions near 2 m: 4e-16 m of 4e-2 m (measured 1e-14).
        np.testing.assert_allclose(np.diff(mesh.nodes[i:j + 1]), (b - a) / (j - i), rtol=1e-12)
    # The key points themselves (measured exact).
    assert [mesh.nodes[n] for n in mesh.disk_nodes] == pytest.approx([0.396, 1.820], abs=1e-12)
    assert [mesh.nodes[n] for n in mesh.bearing_nodes] == pytest.approx([0.088, 2.128],
                                                                          abs=1e-12)
    assert mesh.lengths.max() <= m.max_element_length
