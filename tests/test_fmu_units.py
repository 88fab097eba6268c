"""The FMU's parts that run without loading an FMU: exact ZOH stepping, ERA pole
identification, names and the finished model description."""

from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from wheelset import fmu as fmu_build
from wheelset.fmu.identify import EraOptions, era
from wheelset.reduction.stepping import Stepper, same_step, zoh


# --------------------------------------------------------------------------- stepping

def oscillator(alpha=-2.0, beta=30.0, spin=0.5):
    """A damped oscillator whose frequency grows with speed: A(W) = A0 + W*A1."""
    A0 = np.array([[alpha, beta], [-beta, alpha]])
    A1 = np.array([[0.0, spin], [-spin, 0.0]])
    return A0, A1, np.array([[0.0], [1.0]])


def test_zoh_is_exact_for_a_scalar_system():
    Ad, Bd = zoh(np.array([[-3.0]]), np.array([[3.0]]), 0.2)
    # expm of a 2x2 augmented matrix: a few eps (measured 1 eps; 1e-14 is 45).
    assert Ad[0, 0] == pytest.approx(np.exp(-0.6), rel=1e-14)
    assert Bd[0, 0] == pytest.approx(1.0 - np.exp(-0.6), rel=1e-14)


def test_zoh_step_reproduces_the_eigenvalues():
    A0, A1, B = oscillator()
    A = A0 + 40.0 * A1
    Ad, _ = zoh(A, B, 1e-3)
    found = np.sort_complex(np.log(np.linalg.eigvals(Ad)) / 1e-3)
    # Round-off eps/h = 2e-13 1/s in log(eig(Ad))/h, 4e-15 of |lambda| (measured 4e-16);
    # a first-order step would be off by |lambda|*h/2 = 2.5e-2.
    np.testing.assert_allclose(found, np.sort_complex(np.linalg.eigvals(A)), rtol=1e-12)


@pytest.mark.parametrize("h", [0.0, -1e-3, np.nan, np.inf], ids=["zero", "negative",
                                                                 "nan", "inf"])
def test_zoh_refuses_a_bad_step(h):
    with pytest.raises(ValueError, match="step"):
        zoh(np.eye(2), np.ones((2, 1)), h)


def test_stepper_caches_while_speed_and_step_hold():
    stepper = Stepper(*oscillator())
    x, u = np.array([1.0, 0.0]), np.array([0.5])
    for h in (1e-3, 1e-3 * (1 + 1e-13), 1e-3 * (1 - 2e-14)):  # rounding-level differences
        x = stepper.step(x, u, speed=100.0, h=h)
    assert stepper.discretisations == 1
    stepper.step(x, u, speed=101.0, h=1e-3)
    stepper.step(x, u, speed=101.0, h=2e-3)
    assert stepper.discretisations == 3


def test_same_step_is_relative():
    assert same_step(1e-4, 1e-4 + 1e-17)
    assert not same_step(1e-4, 1.001e-4)


def test_run_up_in_steps_converges_to_the_continuous_ramp():
    """A speed ramp stepped with the speed held at each step's midpoint converges to the
    continuous ramp at second order in h (A0 and A1 do not commute here)."""
    from scipy.integrate import solve_ivp

    A0, _, B = oscillator()
    A1 = np.array([[0.0, 0.4], [0.0, 0.1]])
    stepper = Stepper(A0, A1, B)
    ramp = 100.0 / 0.2  # [rad/s^2]
    exact = solve_ivp(lambda t, x: (A0 + ramp * t * A1) @ x, (0.0, 0.2), [1.0, 0.0],
                      rtol=1e-12, atol=1e-14).y[:, -1]
    errors = []
    for n in (100, 200, 400):
        x, h = np.array([1.0, 0.0]), 0.2 / n
        for k in range(n):
            x = stepper.step(x, np.zeros(1), speed=ramp * (k + 0.5) * h, h=h)
        errors.append(np.linalg.norm(x - exact))
    rate = np.polyfit(np.log([100, 200, 400]), np.log(errors), 1)[0]
    # Measured -2.0003; the reference's own error (solve_ivp to rtol 1e-12: 8e-13 from a
    # tighter solution) is far below the smallest of the errors, 3.8e-6.
    assert -2.2 < rate < -1.8


# --------------------------------------------------------------------------- ERA

def test_era_identifies_decaying_and_growing_poles_from_several_outputs():
    dt = 1e-4
    k = np.arange(3000)
    poles = np.array([-10.0 + 2j * np.pi * 52.0, 5.0 + 2j * np.pi * 84.0,
                      -150.0 + 2j * np.pi * 130.0])
    shapes = np.array([[1.0, 0.0, 0.3], [0.2, 1.0, 0.0], [0.0, 0.5, 1.0],
                       [1e3, 2e3, -1e3]])  # an output in other units (N vs m)
    y = np.real(np.exp(np.outer(k * dt, poles)) @ shapes.T * [1e-5, 1e-5, 1e-5, 1.0])
    found = era(y, dt)
    assert found.order == 6
    upper = found.poles[found.poles.imag > 0]
    # Noise-free data: only ERA's round-off, eps/dt times the Hankel matrix's condition,
    # is left (measured 1.6e-14 of the poles, 5.8e-13 of the response's peak).
    np.testing.assert_allclose(np.sort_complex(upper), np.sort_complex(poles), rtol=1e-9)
    np.testing.assert_allclose(found.response(k), y, atol=1e-9 * np.abs(y).max())


def _fit(poles):
    from wheelset.fmu.identify import IdentifiedPoles

    poles = np.array(poles, complex)
    return IdentifiedPoles(poles=poles, amplitudes=np.ones((len(poles), 2)),
                           singular_values=np.ones(len(poles)), order=len(poles), dt=1e-4)


FE = np.array([-2.0 + 400j, -2.1 + 404j, -30.0 + 1000j])


def test_pole_matching_is_one_to_one_and_a_missing_excited_mode_fails():
    """Two FE modes close together and one identified pole between them: nearest-
    neighbour matching would give both the same pole and pass both; one to one, one of
    them has no pole and, being excited, fails."""
    from wheelset.fmu.validation import ValidationOptions, match_poles

    fit = _fit([-2.05 + 402j, -2.05 - 402j, -30.0 + 1000j, -30.0 - 1000j])
    matches = match_poles(FE, ("forward", "backward", "forward"), fit,
                          np.array([0.5, 0.5, 0.5]), ValidationOptions())
    identified = [m.identified for m in matches]
    assert sum(np.isnan(z.real) for z in identified) == 1  # the pole served once
    assert [m.passed for m in matches][2] is True
    assert sum(not m.passed for m in matches[:2]) == 2  # one far, one missing


def test_a_mode_not_excited_is_not_held_to_the_targets():
    from wheelset.fmu.validation import ValidationOptions, match_poles

    fit = _fit([-2.0 + 400j, -30.0 + 1000j])
    matches = match_poles(FE, ("forward", "backward", "forward"), fit,
                          np.array([0.5, 1e-9, 0.5]), ValidationOptions())
    assert [m.checked for m in matches] == [True, False, True]
    assert all(m.passed for m in matches)


def test_equal_fe_eigenvalues_share_one_identified_pole():
    """A lateral pair at rest is one eigenvalue with a two-dimensional eigenspace: the
    identification sees one pole, and both modes are compared with it."""
    from wheelset.fmu.validation import ValidationOptions, match_poles

    pair = np.array([-10.0 + 330j, -10.0 + 330j * (1 + 1e-10)])
    matches = match_poles(pair, ("forward", "backward"), _fit([-10.0 + 330j]),
                          np.array([0.5, 0.5]), ValidationOptions())
    assert all(m.passed and m.identified == -10.0 + 330j for m in matches)


def test_era_refuses_a_record_too_short():
    with pytest.raises(ValueError, match="too few"):
        era(np.ones((30, 2)), 1e-3, EraOptions(rows=40))


# --------------------------------------------------------------------------- build

@pytest.mark.parametrize("name, expected", [
    ("ru1sh", ("wheelset_ru1sh", "WheelsetRu1sh")),
    ("RU1-Sh new", ("wheelset_ru1_sh_new", "WheelsetRu1ShNew")),
], ids=["plain", "punctuated"])
def test_identifiers_are_derived_from_the_model_name(name, expected):
    assert fmu_build.identifiers(name) == expected


def test_identifiers_need_a_letter():
    with pytest.raises(ValueError, match="model name"):
        fmu_build.identifiers("--")


def test_outputs_depend_on_inputs_only_through_feedthrough(reduced_for_fmu):
    deps = fmu_build.output_dependencies(reduced_for_fmu)
    assert set(deps) == set(reduced_for_fmu.output_names)
    for i, name in enumerate(reduced_for_fmu.output_names):
        expected = [reduced_for_fmu.input_names[j]
                    for j in np.flatnonzero(reduced_for_fmu.D[i])]
        assert deps[name] == expected


def _description(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_model_description_validates_cleanly(built_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(built_fmu)) == []


def test_every_variable_has_unit_and_description(built_fmu, reduced_for_fmu):
    root = _description(built_fmu)
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    variables = root.find("ModelVariables")
    names = []
    for sv in variables:
        names.append(sv.get("name"))
        assert sv.get("description"), sv.get("name")
        assert sv.find("Real").get("unit") in units, sv.get("name")
    assert names == (["omega", *reduced_for_fmu.input_names, *reduced_for_fmu.output_names,
                      "damping_mass_coefficient", "damping_stiffness_coefficient"])
    by_name = {sv.get("name"): sv for sv in variables}
    assert by_name["omega"].find("Real").get("unit") == "rad/s"
    assert by_name["damping_mass_coefficient"].find("Real").get("unit") == "1/s"
    assert by_name["damping_stiffness_coefficient"].find("Real").get("unit") == "s"
    for name in reduced_for_fmu.input_names:
        assert float(by_name[name].find("Real").get("start")) == 0.0


def test_model_structure_and_default_experiment(built_fmu, reduced_for_fmu):
    root = _description(built_fmu)
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    assert len(outputs) == len(reduced_for_fmu.output_names)
    # Strictly proper (every output from the state; the bearing dampers act on q'):
    # no output depends directly on an input.
    assert not np.any(reduced_for_fmu.D)
    assert all(u.get("dependencies") == "" for u in outputs)
    assert len(structure.find("InitialUnknowns")) == len(reduced_for_fmu.output_names)
    experiment = root.find("DefaultExperiment")
    assert float(experiment.get("stepSize")) <= 1.0 / (10 * reduced_for_fmu.metadata["fmax_hz"])
    cosim = root.find("CoSimulation")
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUstate",
                 "canSerializeFMUstate"):
        assert cosim.get(flag) == "true"
    assert cosim.get("modelIdentifier") == "WheelsetRu1sh"


def test_failed_build_leaves_no_fmu(tmp_path, reduced_for_fmu, monkeypatch):
    from pythonfmu import FmuBuilder

    def broken(*args, **kwargs):
        raise RuntimeError("packaging failed")

    monkeypatch.setattr(FmuBuilder, "build_FMU", broken)
    target = tmp_path / "ru1sh.fmu"
    with pytest.raises(fmu_build.FmuBuildError, match="packaging failed"):
        fmu_build.build_fmu(reduced_for_fmu, target)
    assert list(tmp_path.iterdir()) == []
