"""The native component FMUs (C, no Python at run time): the primary suspension, the
wheel-rail contact and the rolling contact against the Python laws they replace
(wheelset.vehicle.track),
output by output; their model descriptions against the pythonfmu FMUs'; their
refusals; and the closed loop cut at the contact with native components run by
libcosim against the discrete-time system it implies.
"""

from __future__ import annotations

import dataclasses
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import SYSTEM_RUNNER, run_scenario
from native_helpers import native_free_fmu  # noqa: F401

from wheelset.vehicle import coupled, coupling_study, system, track
from wheelset.vehicle.native_components import (NATIVE_KINDS, build_native_component,
                                                native_identifier)
from wheelset.vehicle.system import History

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"
#: A rail with everything the law has: both random profiles, a harmonic, both pulses.
RAIL = dict(spectrum_vertical=4.032e-7, spectrum_lateral=2.119e-7, wavelength_min=1.0,
            wavelength_max=30.0, harmonics=64, seed_vertical=11, seed_lateral=3,
            harmonic_vertical=1e-4, harmonic_lateral=-4e-5, harmonic_wavelength=7.0,
            harmonic_phase=0.3, pulse_vertical=2e-4, pulse_lateral=-1e-4,
            pulse_duration=3e-3, rolling_radius=0.45, vertical_stiffness=2e9,
            vertical_damping=3e5, lateral_stiffness=5e7, lateral_damping=1e4)


@pytest.fixture(scope="module")
def native(tmp_path_factory) -> dict:
    """Both native components, every platform (as a package carries them)."""
    folder = tmp_path_factory.mktemp("native_components")
    return {kind: build_native_component(kind, folder / f"{kind}.fmu", step=1e-4)
            for kind in NATIVE_KINDS}


def run(fmu: Path, parameters: dict, inputs: dict, stop: float, h: float, outputs):
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), stop_time=stop, step_size=h, output_interval=h,
                        start_values={**parameters, **inputs}, output=list(outputs))


def relative(got, expected) -> float:
    return float(np.abs(np.asarray(got) - expected).max() / np.abs(expected).max())


@pytest.mark.parametrize("omega, chord", [(-350.0, 0.0), (120.0, 0.0), (-350.0, 1e-4)])
def test_native_contact_is_the_python_law(native, omega, chord):
    """Issue check: the native contact's rail (positions, rates) and force on the wheel
    equal the Python law's (track.contact_rail, contact_force; the travel summed step by
    step as the pythonfmu slave sums it) to 1e-12 of each output's peak, with both
    random profiles (their phases from numpy's generator, rewritten in C), a harmonic
    and both pulses, in either direction of travel.  Round-off: 66 cosines summed, the
    travel summed over 500 steps (measured 2e-13).  With ``rate_chord``, the rates are
    the chords over 1e-4 s (Rail.chord): the round-off of two positions divided by it."""
    inputs = dict(omega=omega, d_y=1e-5, d_z=-2e-5, v_y=0.01, v_z=-0.02)
    h, stop = 1e-4, 0.05
    names = ["F_y", "F_z", "r_y", "r_z", "r_rate_y", "r_rate_z"]
    result = run(native["contact"], {**RAIL, "rate_chord": chord}, inputs, stop, h, names)
    params = track.ContactParameters(**RAIL, rate_chord=chord)
    rail, law = track.contact_rail(params)
    t = result["time"]
    V = track.travel_speed(omega, params.rolling_radius)
    s, distance = np.zeros(len(t)), 0.0
    for k in range(1, len(t)):
        distance += V * h
        s[k] = distance
    position, rate = rail.position(t, s), rail.chord(t, s, V, chord)
    force = np.array([track.contact_force(law, [0.0, inputs["d_y"], inputs["d_z"]],
                                          [0.0, inputs["v_y"], inputs["v_z"]], position[k],
                                          rate[k]) for k in range(len(t))])
    expected = {"r_y": position[:, 0], "r_z": position[:, 1], "r_rate_y": rate[:, 0],
                "r_rate_z": rate[:, 1], "F_y": force[:, 1], "F_z": force[:, 2]}
    errors = {name: relative(result[name], expected[name]) for name in names}
    print("\n" + ", ".join(f"{n}: {e:.1e}" for n, e in errors.items()))
    assert max(errors.values()) < 1e-12
    # another seed is another rail: the check sees the phases
    other, _ = track.contact_rail(dataclasses.replace(params, seed_vertical=12))
    assert relative(result["r_z"], other.position(t, s)[:, 1]) > 1e-3


@pytest.mark.parametrize("extrapolation", [0.0, 1.5])
def test_native_suspension_is_the_python_law(native, extrapolation):
    """Issue check: the native suspension's forces equal the Python law
    (track.suspension_force with the bogie frame's Hann pulses, track.extrapolated from
    the last two communication points) to 1e-12 of each force's peak, through the
    pulse and after it."""
    T = 4e-3
    params = dict(stiffness_x=1e7, stiffness_y=2e6, stiffness_z=3e6, damping_x=4e3,
                  damping_y=5e3, damping_z=6e3, pulse_x=1e-3, pulse_y=-5e-4, pulse_z=-2e-3,
                  pulse_duration=T, extrapolation=extrapolation)
    inputs = dict(d_x=1e-3, d_y=-2e-3, d_z=3e-3, v_x=0.1, v_y=-0.2, v_z=0.3)
    result = run(native["suspension"], params, inputs, 0.01, 2.5e-4, ["F_x", "F_y", "F_z"])
    p = track.SuspensionParameters(**params)
    law, frame = track.suspension_law(p), track.suspension_frame(p)
    t = result["time"]
    d, v = [inputs[f"d_{a}"] for a in "xyz"], [inputs[f"v_{a}"] for a in "xyz"]
    laws = [track.suspension_force(law, d, v, frame.position(tk), frame.rate(tk)) for tk in t]
    expected = np.array([track.extrapolated(now, laws[max(k - 1, 0)], extrapolation)
                         for k, now in enumerate(laws)])
    for i, axis in enumerate("xyz"):
        err = relative(result[f"F_{axis}"], expected[:, i])
        print(f"F_{axis}: {err:.1e}")
        assert err < 1e-12


def test_native_rolling_contact_is_the_python_law(native, tmp_path):
    """Issue check: the native rolling contact's six loads equal the Python law
    (track.rolling_contact_force) to 1e-12 of each load's largest value, over random
    motions of the wheel at three forward speeds, with every creep coefficient, the
    gravitational terms and the right wheel's side.  A dozen flops on the same doubles:
    round-off 1e-15."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    params = dict(conicity=0.15, contact_angle=0.3, longitudinal_creep=9e6,
                  lateral_creep=8e6, spin_creep=2e3, spin_moment_creep=40.0,
                  normal_stiffness=1.2e9, axle_load=2e5, yaw_gravitational_stiffness=5e3,
                  side=-1.0, contact_offset=0.07, rolling_radius=0.46, semi_distance=0.75)
    from fmu_runner import _fmi2_callbacks

    md = read_model_description(str(native["rolling_contact"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(native["rolling_contact"]), unzipdir=tmp_path)
    rng = np.random.default_rng(4)
    p = track.RollingContactParameters(**params)
    got, expected, messages = [], [], []
    for omega in (-50.0, -350.0, -700.0):
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=f"rolling at {omega}")
        slave.instantiate(callbacks=_fmi2_callbacks(messages, slave))
        slave.setReal([vr[k] for k in params], list(params.values()))
        slave.setReal([vr["omega"]], [omega])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        for _ in range(20):
            u = rng.standard_normal(len(track.ROLLING_INPUTS)) * [0.1, 0.1, 1e-3, 1e-4,
                                                                  1e-3, 1e-3, 0.1, 1.0]
            slave.setReal([vr[n] for n in track.ROLLING_INPUTS], list(u))
            slave.doStep(0.0, 1e-4)
            got.append(slave.getReal([vr[n] for n in track.ROLLING_OUTPUTS]))
            expected.append(track.rolling_contact_force(p, omega, *u))
        slave.terminate()
        slave.freeInstance()
    got, expected = np.array(got), np.array(expected)
    errors = np.abs(got - expected).max(axis=0) / np.abs(expected).max(axis=0)
    print("\n" + ", ".join(f"{n}: {e:.1e}" for n, e in zip(track.ROLLING_OUTPUTS, errors)))
    assert errors.max() < 1e-12


@pytest.mark.parametrize("kind", sorted(NATIVE_KINDS))
def test_native_description_is_the_pythonfmu_one(native, kind, tmp_path):
    """The native FMU declares the pythonfmu FMU's variables (names, value references,
    causalities, variabilities, units, starts) and dependencies, with its own model
    identifier and no execution tool; fmpy's validation is clean."""
    from fmpy.validation import validate_fmu

    from wheelset.vehicle.components import COMPONENTS, build_component

    reference = build_component(kind, tmp_path / "pythonfmu.fmu", step=1e-4)

    def parts(fmu):
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
        variables = [(sv.attrib | next(iter(sv)).attrib) for sv in root.iter("ScalarVariable")]
        for v in variables:
            v.pop("description", None)
        structure = ET.tostring(root.find("ModelStructure"))
        return root.find("CoSimulation").attrib, variables, structure

    cs, variables, structure = parts(native[kind])
    cs_ref, variables_ref, structure_ref = parts(reference)
    assert variables == variables_ref
    assert structure == structure_ref
    assert cs["modelIdentifier"] == native_identifier(COMPONENTS[kind].model_identifier)
    assert cs["needsExecutionTool"] == "false" and cs_ref["needsExecutionTool"] == "true"
    assert validate_fmu(str(native[kind])) == []
    with zipfile.ZipFile(native[kind]) as z:
        binaries = {n for n in z.namelist() if n.startswith("binaries/")}
    assert {n.split("/")[1] for n in binaries} == {"linux64", "win64", "darwin64"}


def test_native_components_refuse_what_the_law_refuses(native, tmp_path):
    """An output cannot be set, nor a fixed parameter after initialization; a negative
    stiffness or an empty band fails the initialization, naming the entry."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmu_runner import _fmi2_callbacks

    def instance(kind):
        md = read_model_description(str(native[kind]))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(native[kind]),
                                                               unzipdir=tmp_path / kind),
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=kind)
        messages = []
        slave.instantiate(loggingOn=True, callbacks=_fmi2_callbacks(messages, slave))
        return slave, {v.name: v.valueReference for v in md.modelVariables}, messages

    def refuses_to_start(kind, values, message):
        slave, vr, messages = instance(kind)
        slave.setReal([vr[name] for name in values], list(values.values()))
        slave.enterInitializationMode()
        with pytest.raises(Exception):
            slave.exitInitializationMode()
        assert message in messages[-1]
        slave.freeInstance()

    slave, vr, messages = instance("suspension")
    with pytest.raises(Exception):
        slave.setReal([vr["F_x"]], [1.0])
    assert "F_x is an output and cannot be set" in messages[-1]
    slave.freeInstance()
    refuses_to_start("suspension", {"stiffness_y": -1.0}, "stiffness and damping")
    refuses_to_start("suspension", {"extrapolation": -1.0},
                     "extrapolation: expected a finite non-negative number")
    refuses_to_start("contact", {"spectrum_vertical": 1e-7, "wavelength_min": 60.0},
                     "wavelengths")  # above the default 50 m
    slave, vr, messages = instance("contact")
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    with pytest.raises(Exception):
        slave.setReal([vr["vertical_stiffness"]], [2e9])
    assert "fixed" in messages[-1]
    slave.setReal([vr["d_z"]], [1e-6])  # an input: always
    slave.doStep(0.0, 1e-4)
    assert slave.getReal([vr["F_z"]])[0] == pytest.approx(-1e9 * 1e-6)
    slave.terminate()
    slave.freeInstance()


def test_contact_cut_with_native_components_is_its_implied_system(tmp_path,
                                                                  native_free_fmu):  # noqa: F811
    """Issue check: the closed loop cut at the contact, every FMU native (the session's
    native free wheelset at the loop's step), run by libcosim: every recorded output
    equals the discrete-time system libcosim implies to 1e-9 of its peak."""
    import shutil

    desc = dataclasses.replace(system.load_description(DESCRIPTION), stop_time=0.01)
    fmu = Path(shutil.copy2(native_free_fmu, tmp_path / "ru1sh_free.fmu"))
    ssp = system.build_ssp(desc, tmp_path / "closed_loop.ssp", fmu, tmp_path,
                           platforms=("linux64",))
    with zipfile.ZipFile(ssp) as z:
        assert {"resources/wheel_rail_contact_native.fmu",
                "resources/primary_suspension_native.fmu"} <= set(z.namelist())
    result = run_scenario(dict(scenario="libcosim", description=str(DESCRIPTION),
                               ssp=str(ssp), step=desc.step, stop_time=desc.stop_time),
                          tmp_path, timeout=600.0, runner=SYSTEM_RUNNER)
    history = History(result["time"], tuple(str(n) for n in result["names"]),
                      result["values"])
    from wheelset.fmu import reduce_for_fmu
    from wheelset.reduction import ReductionOptions

    wheelset = coupled.reduced_wheelset(
        reduce_for_fmu(desc.model, ReductionOptions(supports="free")), desc.omega)
    implied = coupling_study.implied_history(wheelset, desc)
    n = min(len(history.time), len(implied.time))
    worst = max(relative(history[name][:n], implied[name][:n]) for name in implied.names)
    print(f"\nlargest difference from the implied system {worst:.2e}")
    assert worst < 1e-9


def test_hunting_package_with_native_components_is_the_pythonfmu_one(tmp_path,
                                                                     native_free_fmu):  # noqa: F811
    """The hunting system (rolling contacts) as ``wheelset system build`` builds it now,
    every FMU native, run by libcosim: every recorded output equals the run of the same
    package with the pythonfmu components (the laws they both implement) to 1e-10 of
    its peak (the same arithmetic in another order; measured 0)."""
    import shutil

    hunting = ROOT / "systems" / "hunting.toml"
    desc = dataclasses.replace(system.load_description(hunting), stop_time=0.01)
    fmu = Path(shutil.copy2(native_free_fmu, tmp_path / "ru1sh_free.fmu"))
    histories = {}
    for components in ("native", "pythonfmu"):
        folder = tmp_path / components
        ssp = system.build_ssp(desc, folder / "hunting.ssp", fmu, folder,
                               components=components, platforms=("linux64",))
        result = run_scenario(dict(scenario="libcosim", description=str(hunting), ssp=str(ssp),
                                   step=desc.step, stop_time=desc.stop_time),
                              folder, timeout=600.0, runner=SYSTEM_RUNNER)
        histories[components] = History(result["time"], tuple(str(n) for n in result["names"]),
                                        result["values"])
    with zipfile.ZipFile(tmp_path / "native" / "hunting.ssp") as z:
        assert "resources/rolling_contact_native.fmu" in z.namelist()
    native, reference = histories["native"], histories["pythonfmu"]
    assert native.names == reference.names
    worst = max(relative(native[n], reference[n]) for n in reference.names
                if np.abs(reference[n]).max() > 0)
    print(f"\nlargest difference native vs pythonfmu components {worst:.1e}")
    assert worst < 1e-10
