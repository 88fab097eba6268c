"""The hunting system cut at the primary suspension (``systems/hunting.toml`` with
``cut = "suspension"``): the wheelset FMU rolling on its contacts inside
(:func:`wheelset.vehicle.embedded_contact.rolling_fmu_model`) and the two suspension
FMUs, nothing else; run by libcosim at ten times the contact cut's step, below and above
the critical speed, its hunting eigenvalue identified by ERA against the monolithic
model's.

The runs happen in subprocesses (tests/system_runner.py), the two speeds side by side
(test_hunting_cosim's runner).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_hunting_cosim import DESCRIPTION, FACTORS, identified_hunting, run_package

from wheelset.vehicle import hunting, system, track

#: Communication step [s]: ten times the contact cut's 1e-5 s.
STEP = 1e-4
STOP_TIME = 0.6
#: Relative, on the hunting eigenvalue's rate against the monolithic model without the
#: compressed axle (what the wheelset FMU carries): the coupling's error, second order
#: in the step (measured 5.1e-4 and 7.1e-4 at 1e-4 s; 5.2e-2 and 6.3e-2 at 1e-3 s).
COUPLING_TOLERANCE = 5e-3
#: Against the monolithic model with it: that difference (0.24 % on the critical speed,
#: some 1 % on the rate) besides: as the contact cut's.
RATE_TOLERANCE = 2e-2
#: Relative, on the frequency (measured 5e-6 and 5e-5).
FREQUENCY_TOLERANCE = 1e-3


@pytest.fixture(scope="module")
def desc():
    return dataclasses.replace(system.load_description(DESCRIPTION), cut="suspension",
                               step=STEP)


@pytest.fixture(scope="module")
def package(desc, tmp_path_factory):
    """The package as ``wheelset system build --cut suspension --step 1e-4`` builds it
    (every FMU native, for Linux only)."""
    out = tmp_path_factory.mktemp("hunting_suspension")
    fmu = system.build_wheelset_fmu(desc.model, out / "ru1sh_free_rolling.fmu", "native",
                                    platforms=("linux64",), step=STEP,
                                    contacts=desc.contacts, omega=desc.omega)
    ssp = system.build_ssp(desc, out / "hunting_suspension.ssp", fmu, out,
                           platforms=("linux64",))
    return ssp, out


def test_the_package_holds_the_wheelset_and_its_suspensions_alone(desc, package):
    """No element under a wheel (the contact is inside, the track perfect); each
    suspension couples a journal both ways; the wheelset's contact loads and the wheel
    motion they follow are recorded, and the SSD's connectors carry its FMUs' units."""
    import zipfile

    from ssp_checks import assert_connectors_carry_the_fmus_units

    ssp, _ = package
    assert system.elements(desc) == ["wheelset", "suspension_left_bearing",
                                     "suspension_right_bearing"]
    links = system.connections(desc)
    assert {(a, c) for a, _, c, _ in links} == {
        ("wheelset", "suspension_left_bearing"), ("suspension_left_bearing", "wheelset"),
        ("wheelset", "suspension_right_bearing"), ("suspension_right_bearing", "wheelset")}
    assert len(links) == 2 * 3 * 3
    recorded = system.recorded_outputs(desc)["wheelset"]
    for wheel in desc.contacts:
        assert set(track.rolling_outputs(wheel)) <= set(recorded)
        assert set(track.rolling_law_ports(wheel)) <= set(recorded)
    with zipfile.ZipFile(ssp) as z:
        fmus = sorted(n for n in z.namelist() if n.endswith(".fmu"))
    assert fmus == ["resources/primary_suspension_native.fmu",
                    "resources/ru1sh_free_rolling.fmu"]
    assert assert_connectors_carry_the_fmus_units(ssp) > 0


@pytest.fixture(scope="module")
def runs(desc, package):
    """``{factor: (speed, History)}``: libcosim's runs at 0.8 and 1.2 times the flexible
    critical speed, side by side in subprocesses."""
    ssp, out = package
    critical, _ = hunting.critical_speed(system.hunting_reference(desc))
    return run_package((desc, ssp, out), {f: f * critical for f in FACTORS}, STOP_TIME,
                       step=STEP, cut="suspension")


@pytest.mark.parametrize("factor", FACTORS, ids=["below", "above"])
def test_hunting_cut_at_the_suspension_is_the_monolithic_eigenvalue(desc, runs, factor):
    """Issue check: the lateral response to the bogie frame's pulse decays below and
    grows above the critical speed at the rate and frequency of the monolithic hunting
    eigenvalue, at a 1e-4 s step (the contact cut needs 1e-5 s), ERA on the journals'
    lateral displacement and yaw as for the contact cut."""
    speed, history = runs[factor]
    # a sample each millisecond, as the contact cut's
    _, _, dominant, mono, same = identified_hunting(desc, history, speed,
                                                    int(round(1e-3 / STEP)))
    assert np.sign(dominant.real) == np.sign(mono.real) == (1 if factor > 1 else -1)
    assert abs(dominant.real - same.real) <= COUPLING_TOLERANCE * abs(same.real)
    assert abs(dominant.real - mono.real) <= RATE_TOLERANCE * abs(mono.real)
    assert abs(dominant.imag - same.imag) <= FREQUENCY_TOLERANCE * same.imag


def test_the_contact_loads_are_the_law_of_the_wheel_motion(desc, runs):
    """The wheelset's recorded contact loads in the run above the critical speed equal
    the rolling-contact law of its own motion outputs (the rolling-contact component's
    law) to 1e-12 of each load's peak: the package's loads are the physics'."""
    speed, history = runs[FACTORS[-1]]
    omega = -speed / desc.contacts["left_wheel"].rolling_radius
    for wheel, p in desc.contacts.items():
        z = np.column_stack([history[f"wheelset.{n}"]
                             for n in track.rolling_law_ports(wheel)])
        law = np.array([track.rolling_contact_force(p, omega, *row) for row in z])
        for j, name in enumerate(track.rolling_outputs(wheel)):
            got = history[f"wheelset.{name}"]
            assert np.abs(got - law[:, j]).max() <= 1e-12 * np.abs(law[:, j]).max(), name
