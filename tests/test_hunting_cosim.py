"""The hunting system as a co-simulation (``systems/hunting.toml``: the free wheelset
FMU, two rolling-contact FMUs, two primary suspensions; SSP run by libcosim) against
the monolithic hunting model of :mod:`wheelset.vehicle.hunting`, below and above the critical
speed: the lateral response to a bogie-frame pulse decays below and grows above, at the
rate of the monolithic hunting eigenvalue (identified by ERA from the journals' lateral
displacement and the wheelset's yaw).

The runs happen in subprocesses (tests/system_runner.py, pythonfmu components), the two
speeds side by side.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


from fmu_helpers import SYSTEM_RUNNER, run_scenario
from native_helpers import SYSTEM_STEP, native_free_fmu  # noqa: F401

from wheelset.vehicle import hunting, system, track
from wheelset.fe.elements import DOFS_PER_NODE, PHI, PSI, THETA
from wheelset.fe.ports import contact_kinematics
from wheelset.fmu.identify import EraOptions, era

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "hunting.toml"
FACTORS = (0.8, 1.2)
STOP_TIME = 0.6
#: Free response used for the identification: from this time [s], one sample in
#: DECIMATION steps.
FREE_FROM, DECIMATION = 0.05, 100
#: Relative, on the real part of the hunting eigenvalue, against the monolithic model:
#: measured 0.9 and 0.4 % (docs/hunting.md), the compressed axle that the wheelset FMU
#: does not carry (0.24 % on the critical speed) and the spin held at omega.
RATE_TOLERANCE = 2e-2
#: Against the monolithic model without the compressed axle: the coupling's own error,
#: an explicit exchange at a 1e-5 s step, measured 0.04 and 0.6 %.
COUPLING_TOLERANCE = 1.5e-2
#: Relative, on the frequency: measured 0.05 and 0.07 %.
FREQUENCY_TOLERANCE = 5e-3
#: Length of the run the figure test draws [s]: the 10 ms pulse and 20 ms after it.
FIGURE_TIME = 0.03


@pytest.fixture(scope="module")
def package(tmp_path_factory, native_free_fmu):  # noqa: F811
    """``(description, SSP package, its folder)``: the package built once (the session's
    native wheelset FMU for this machine)."""
    import shutil

    out = tmp_path_factory.mktemp("hunting_cosim")
    desc = system.load_description(DESCRIPTION)
    assert desc.step == SYSTEM_STEP  # the FMU's default step is the system's
    fmu = Path(shutil.copy2(native_free_fmu, out / "ru1sh_free.fmu"))
    return desc, system.build_ssp(desc, out / "hunting.ssp", fmu, out,
                                  components="pythonfmu"), out


def run_package(package, speeds: dict, stop_time: float, **job_entries) -> dict:
    """``{key: (speed, History)}``: the package run over ``stop_time`` [s] at each travel
    speed of ``speeds`` (key -> m/s), each in its own process, side by side
    (``job_entries``: more of the runner's overrides, ``step``, ``cut``)."""
    desc, ssp, out = package
    r0 = desc.contacts["left_wheel"].rolling_radius
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    started = {}
    for factor, speed in speeds.items():
        job = dict(scenario="libcosim", description=str(DESCRIPTION), ssp=str(ssp),
                   omega=-speed / r0, stop_time=stop_time, **job_entries)
        tag = f"{factor}_{stop_time:g}"
        job_file, result = out / f"job_{tag}.json", out / f"result_{tag}.npz"
        job_file.write_text(json.dumps(job))
        started[factor] = (speed, result, subprocess.Popen(
            [sys.executable, str(SYSTEM_RUNNER), str(job_file), str(result)], cwd=ROOT, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    histories = {}
    for factor, (speed, result, proc) in started.items():
        stdout, stderr = proc.communicate(timeout=900)
        if proc.returncode != 0 or not result.exists():
            pytest.fail(f"hunting co-simulation at {speed} m/s failed (exit "
                        f"{proc.returncode}):\n{stdout[-3000:]}\n{stderr[-3000:]}")
        with np.load(result) as data:
            histories[factor] = (speed, system.History(
                data["time"], tuple(str(n) for n in data["names"]), data["values"]))
    return histories


@pytest.fixture(scope="module")
def runs(package):
    """``(description, {factor: (speed, History)}, folder)``: the package run long
    enough for the identification, below and above the monolithic model's flexible
    critical speed on the cone."""
    desc, _, out = package
    critical, _ = hunting.critical_speed(system.hunting_reference(desc))
    # The file's speed is 0.8 V_c (its comment, and short_run's 1.2 V_c): to its 5 digits.
    speed = -desc.omega * desc.contacts["left_wheel"].rolling_radius
    assert speed == pytest.approx(0.8 * critical, rel=1e-4), (speed, critical)
    return desc, run_package(package, {f: f * critical for f in FACTORS}, STOP_TIME), out


@pytest.fixture(scope="module")
def short_run(package):
    """``(description, History)``: the package run above the critical speed for
    FIGURE_TIME, the pulse and the first swing after it (what the figure test reads)."""
    desc = package[0]
    # The description's speed is 0.8 times the critical speed (systems/hunting.toml).
    above = -1.5 * desc.omega * desc.contacts["left_wheel"].rolling_radius
    ((_, history),) = run_package(package, {1.2: above}, FIGURE_TIME).values()
    return desc, history


def lateral_signals(desc, history: system.History) -> np.ndarray:
    """Lateral displacement of the axle centreline (mean of the journals) [m] and the
    wheelset's yaw times ``a0`` [m], one row per sample."""
    g = system.rolling_geometry(desc.model)["left_wheel"]
    left, right = g.left_journal, g.right_journal
    y = 0.5 * (history[f"wheelset.d_{left}_y"] + history[f"wheelset.d_{right}_y"])
    yaw = (history[f"wheelset.d_{right}_x"] - history[f"wheelset.d_{left}_x"]) \
        / g.journal_span
    return np.column_stack([y, yaw * g.parameters["semi_distance"]])


def identified_hunting(desc, history: system.History, speed: float, decimation: int):
    """``(samples, free, identified, monolithic, without the compressed axle)``: the
    lateral signals, the free response's sample indices (from FREE_FROM, one in
    ``decimation`` steps), the dominant pole ERA finds there, and the monolithic
    hunting eigenvalues at ``speed`` [m/s]."""
    samples = lateral_signals(desc, history)
    free = np.flatnonzero(history.time >= FREE_FROM)[::decimation]
    found = era(samples[free], decimation * desc.step, EraOptions(rows=40, columns=400))
    upper = found.poles.imag > 0
    dominant = found.poles[upper][np.argmax(found.relative_amplitude[upper])]
    mono = hunting.lateral_eigenvalue(system.hunting_reference(desc), speed)
    same = hunting.lateral_eigenvalue(system.hunting_reference(desc, False), speed)
    print(f"V = {speed:.3f} m/s: identified {dominant:.4f}, monolithic {mono:.4f}, "
          f"without the compressed axle {same:.4f} 1/s")
    return samples, free, dominant, mono, same


@pytest.mark.slow  # the hunting package built and co-simulated at two speeds: 110 s
@pytest.mark.parametrize("factor", FACTORS, ids=["below", "above"])
def test_cosimulated_hunting_rate_is_the_monolithic_eigenvalue(runs, factor):
    desc, histories, _ = runs
    speed, history = histories[factor]
    samples, free, dominant, mono, same_inputs = identified_hunting(desc, history, speed,
                                                                    DECIMATION)
    assert np.sign(dominant.real) == np.sign(mono.real) == (1 if factor > 1 else -1)
    assert abs(dominant.real - mono.real) <= RATE_TOLERANCE * abs(mono.real)
    assert abs(dominant.real - same_inputs.real) <= COUPLING_TOLERANCE * abs(same_inputs.real)
    assert abs(dominant.imag - mono.imag) <= FREQUENCY_TOLERANCE * mono.imag
    # the envelope itself: the amplitude over the last tenth against the first tenth
    # after the pulse, as the identified rate predicts to 10 %
    n = len(free) // 10
    early, late = (np.abs(samples[free][s]).max() for s in (slice(0, n), slice(-n, None)))
    expected = np.exp(mono.real * (history.time[free][-n] - history.time[free][0]))
    assert (late > early) == (factor > 1)
    # Each maximum may sit anywhere in its 55 ms window (under one 68 ms period), over
    # which the envelope changes by up to exp(11.2 * 0.055) = 1.85: a factor 2.
    assert 0.5 * expected < late / early < 2.0 * expected


#: Length of the third-party hosts' runs [s]: the 10 ms pulse and 5 ms after it.
HOSTS_TIME = 0.015


@pytest.fixture(scope="module")
def file_speed_run(package):
    """libcosim's run of the package at the file's own speed for HOSTS_TIME."""
    desc = package[0]
    speed = -desc.omega * desc.contacts["left_wheel"].rolling_radius
    ((_, history),) = run_package(package, {0.8: speed}, HOSTS_TIME).values()
    return history


def test_omsimulator_runs_the_hunting_package_with_no_algebraic_loop(package, file_speed_run,
                                                                     tmp_path):
    """OMSimulator imports the hunting package (the rolling contacts' outputs depend on
    the wheelset's outputs at once, the wheelset's on its states alone) with no
    algebraic loop; its run of the pulse at the file's speed follows libcosim's.  The
    two masters pass values in different orders (OMSimulator's forces at each point come
    from the wheelset's outputs at that point, libcosim's one step later,
    wheelset.vehicle.cosim), a difference of first order in the step: measured 1.1e-3
    of the peak lateral displacement and yaw at 1e-5 s, limit 1e-2 (a dropped binding
    or a wrong connection differs by the order of the motion itself)."""
    from third_party import ALGEBRAIC_LOOP, run_omsimulator

    desc, ssp, out = package
    result = tmp_path / "omsimulator.csv"
    run = run_omsimulator([f"--stopTime={HOSTS_TIME!r}", f"--resultFile={result}",
                           str(ssp)], tmp_path, result, f"{desc.name}.{desc.name}.",
                          pythonfmu=out / "rolling_contact.fmu")
    assert ALGEBRAIC_LOOP not in run.log, run.log[-3000:]
    assert np.all(run["wheelset.omega"] == desc.omega)  # the wheelset's binding
    history = file_speed_run
    n = len(history.time)
    assert np.allclose(run.time[1:n + 1], history.time, rtol=1e-9)
    oms = system.History(history.time, history.names,
                         np.column_stack([run[name][1:n + 1] for name in history.names]))
    theirs, ours = lateral_signals(desc, history), lateral_signals(desc, oms)
    difference = np.abs(ours - theirs).max(axis=0) / np.abs(theirs).max(axis=0)
    print(f"\nOMSimulator against libcosim: {difference}")
    assert np.abs(theirs).max() > 0
    assert np.all(difference < 1e-2)


def test_ecos_runs_the_hunting_package_as_libcosim_does(package, file_speed_run):
    """ecos (ecospy) runs the hunting package with its one named parameter set (the
    system's name on every element's bindings): its master is libcosim's (Jacobi, the
    contact forces at t = 0 passed into the first step), so the wheelset's every recorded
    output equals libcosim's run to 1e-9 of each one's peak: the same FMUs' steps, in
    another engine."""
    from third_party import require_ecos

    require_ecos()
    desc, ssp, out = package
    history = file_speed_run
    names = [n for n in history.names if n.startswith("wheelset.")]
    job = dict(scenario="ecos", ssp=str(ssp), step=desc.step, steps=len(history.time),
               parameter_set=desc.name, names=names + ["wheelset.omega"])
    result = run_scenario(job, out / "ecos", timeout=900.0, runner=SYSTEM_RUNNER)
    time, values = result["time"], result["values"]
    np.testing.assert_allclose(time[1:], history.time, rtol=1e-9)
    assert np.all(values[:, -1] == desc.omega)  # the wheelset's binding
    worst = 0.0
    for j, name in enumerate(names):
        peak = np.abs(history[name]).max()
        if peak > 0:
            worst = max(worst, np.abs(values[1:, j] - history[name]).max() / peak)
    print(f"\necos against libcosim: {worst:.1e}")
    assert worst < 1e-9


def test_ssd_connectors_carry_the_fmus_units(package):
    """The hunting package's SSD: units as in its FMUs (the wheel moments, rotations and
    torque among them), equal at both ends of every connection (ssp_checks)."""
    from ssp_checks import assert_connectors_carry_the_fmus_units

    desc, ssp, _ = package
    assert assert_connectors_carry_the_fmus_units(ssp) == len(system.connections(desc))


def test_component_fmus_validate_with_unique_identifiers(package):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    out = package[2]
    identifiers = set()
    for fmu in ("ru1sh_free.fmu", "rolling_contact.fmu", "primary_suspension.fmu"):
        assert validate_fmu(str(out / fmu)) == []
        identifiers.add(read_model_description(str(out / fmu)).coSimulation.modelIdentifier)
    assert identifiers == {"WheelsetRu1shFree", "RollingContact", "PrimarySuspension"}


@pytest.mark.parametrize("change, message", [
    (dict(contact_model="sliding"), "contact_model: expected one of spring, rolling"),
    (dict(omega=10.0), "omega: the rolling contact needs forward travel"),
    (dict(contact=dict(lateral_stiffness=1e8)), "contact.lateral_stiffness: "
                                                "unknown entry"),
], ids=["unknown model", "backward travel", "spring entry"])
def test_bad_hunting_description(change, message):
    import tomllib

    data = tomllib.loads(DESCRIPTION.read_text())
    data.update(change)
    with pytest.raises(system.SystemDescriptionError, match=message):
        system.parse_description(data, source="hunting.toml", base=DESCRIPTION.parent)


def test_rolling_contact_law_is_the_hunting_models_contact_on_the_cone():
    """The rolling contact's loads at both wheels, mapped onto the wheel nodes (forces
    through the contact point's rows, moments onto theta and psi, the torque onto phi),
    are the generalized forces of the monolithic model's contact on the cone, ``-(K q +
    C_v q'/V)`` (its matrices, assembled from the rows; the compressed axle, inside the
    wheelset, taken out), at a random state with every term nonzero: f33, a contact
    angle other than the cone's and a given yaw gravitational stiffness included."""
    desc = system.load_description(DESCRIPTION)
    model = desc.model
    contact = hunting.Contact(conicity=0.3, axle_load=1.7e5, longitudinal_creep=2e7,
                              lateral_creep=1.5e7, normal_stiffness=1.2e9, on_cone=True,
                              contact_angle=0.25, spin_creep=4e4, spin_moment_creep=3e2,
                              yaw_gravitational_stiffness=7e3)
    lin = hunting.build_system(model, contact, hunting.NO_SUSPENSION)
    load = 0.5 * contact.axle_load  # the compressed axle is the wheelset's, not the contact's
    axle = hunting._axle_under_axial_force(lin.matrices, lin.geometry.wheel_nodes,
                                           -load * math.tan(contact.angle))
    fe_free = lin.K_fixed - axle  # without suspension: the contact terms alone
    n, geo = lin.matrices.n_dof, lin.geometry
    rng = np.random.default_rng(7)
    q, qdot = rng.standard_normal(n) * 1e-3, rng.standard_normal(n) * 1e-2
    speed = 40.0
    expected = -(fe_free @ q + lin.C_creep @ qdot / speed)

    found = np.zeros(n)
    geometry = system.rolling_geometry(model)
    for wheel, node in zip(sorted(geometry, key=lambda w: -geometry[w].parameters["side"]),
                           geo.wheel_nodes):
        p = track.RollingContactParameters(
            **geometry[wheel].parameters, conicity=0.3, contact_angle=0.25,
            longitudinal_creep=2e7, lateral_creep=1.5e7, spin_creep=4e4,
            spin_moment_creep=3e2, normal_stiffness=1.2e9, axle_load=1.7e5,
            yaw_gravitational_stiffness=7e3)
        S = contact_kinematics(p.rolling_radius, p.contact_offset)
        dofs = slice(DOFS_PER_NODE * node, DOFS_PER_NODE * (node + 1))
        d, v = S @ q[dofs], S @ qdot[dofs]
        at = q[dofs], qdot[dofs]
        loads = track.rolling_contact_force(
            p, -speed / p.rolling_radius, v[0], v[1], d[1], d[2], at[0][THETA], at[0][PSI],
            at[1][PSI], at[1][PHI])
        found[dofs] += S.T @ loads[:3]
        found[dofs][THETA] += loads[3]
        found[dofs][PSI] += loads[4]
        found[dofs][PHI] += loads[5]
    # Sums of a few dozen terms of mixed sizes (k_N q against f23 q'/V): 1e-12 of the
    # largest generalized force.
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert np.abs(expected[DOFS_PER_NODE * geo.wheel_nodes[0] + PHI]) > 0
    with pytest.raises(ValueError, match="forward travel"):
        track.rolling_contact_force(p, 1.0, *np.zeros(8))


def test_hunting_description_connects_the_wheels_both_ways():
    desc = system.load_description(DESCRIPTION)
    links = set(system.connections(desc))
    for wheel in ("left_wheel", "right_wheel"):
        c = system.contact_element(wheel)
        for name in ("v_x", "v_y", "d_y", "d_z"):
            kind, axis = name.split("_")
            assert ("wheelset", f"{kind}_{wheel}_{axis}", c, name) in links
        for name in ("theta", "psi", "psi_rate", "phi_rate"):
            assert ("wheelset", f"{name}_{wheel}", c, name) in links
        for axis in "xyz":
            assert (c, f"F_{axis}", "wheelset", f"F_{wheel}_{axis}") in links
        for axis in "xz":
            assert (c, f"M_{axis}", "wheelset", f"M_{wheel}_{axis}") in links
        assert (c, "T", "wheelset", f"T_{wheel}") in links
    left, right = desc.contacts["left_wheel"], desc.contacts["right_wheel"]
    assert left.side == 1.0 and right.side == -1.0
    # Differences of the model file's positions (a few eps); pytest's default rel 1e-6.
    assert left.semi_distance == pytest.approx(0.79)
    assert (left.contact_offset, right.contact_offset) == (-0.078, 0.078)


def test_hunting_description_computes_the_creep_coefficients_and_the_angle():
    """``crown_radius`` gives Kalker's coefficients for Hertz's ellipse under half the
    axle load; the contact angle and the yaw gravitational stiffness follow the
    conicity; given entries override."""
    import tomllib

    from wheelset.vehicle.kalker import creep_coefficients

    desc = system.load_description(DESCRIPTION)
    c = desc.contacts["left_wheel"]
    f = creep_coefficients(0.5 * c.axle_load, c.rolling_radius, 0.3)
    assert (c.longitudinal_creep, c.lateral_creep, c.spin_creep) == (f.f11, f.f22, f.f23)
    assert c.spin_moment_creep == 0.0
    assert c.contact_angle == pytest.approx(math.atan(0.2), rel=1e-15)
    assert c.yaw_gravitational_stiffness == pytest.approx(
        c.axle_load * c.rolling_radius * 0.2 ** 2, rel=1e-14)  # tan(atan x) = x to eps
    data = tomllib.loads(DESCRIPTION.read_text())
    data["contact"].update(conicity=0.1, lateral_creep=9e6)
    changed = system.parse_description(data, source="hunting.toml",
                                       base=DESCRIPTION.parent).contacts["right_wheel"]
    assert changed.lateral_creep == 9e6 and changed.longitudinal_creep == f.f11
    assert changed.contact_angle == pytest.approx(math.atan(0.1), rel=1e-15)
    data["contact"]["crown_radius"] = 1e-4  # a/b far outside Kalker's table
    with pytest.raises(system.SystemDescriptionError, match="hunting.toml: contact: "):
        system.parse_description(data, source="hunting.toml", base=DESCRIPTION.parent)


def test_run_figure_shows_the_lateral_displacement_and_the_yaw(short_run, tmp_path):
    """The figure of ``wheelset system run systems/hunting.toml``: below the forces, the
    wheelset's lateral displacement and yaw, each the data of the run's CSV read back and
    combined here from the journals' columns and the journal positions of the model
    file."""
    import tomllib

    from wheelset.plots.closed_loop import time_histories_figure

    desc, history = short_run
    csv = system.write_csv(history, tmp_path / "hunting_libcosim.csv")
    with open(csv) as handle:
        header = handle.readline().strip().split(",")
    columns = dict(zip(header, np.loadtxt(csv, delimiter=",", skiprows=1).T))
    bearings = tomllib.loads((ROOT / "models" / "ru1sh_wheelset.toml").read_text())["bearings"]
    left, right = (b["name"] for b in sorted(bearings, key=lambda b: b["position"]))
    span = abs(bearings[1]["position"] - bearings[0]["position"])
    lateral = 0.5 * (columns[f"wheelset.d_{left}_y"] + columns[f"wheelset.d_{right}_y"])
    yaw = (columns[f"wheelset.d_{right}_x"] - columns[f"wheelset.d_{left}_x"]) / span

    fig = time_histories_figure(history, None, "hunting",
                                motion=system.wheelset_motion(desc, history))
    panels = {ax.get_title(): ax for ax in fig.axes}
    assert not any("contact-point displacements" in t for t in panels)
    (lateral_ax,) = [ax for t, ax in panels.items() if t.startswith("lateral displacement")]
    (yaw_ax,) = [ax for t, ax in panels.items() if t.startswith("yaw")]
    assert (lateral_ax.get_ylabel(), yaw_ax.get_ylabel()) == ("mm", "mrad")
    for ax, expected in ((lateral_ax, lateral), (yaw_ax, yaw)):
        (line,) = ax.lines
        np.testing.assert_array_equal(line.get_xdata(), columns["time"])
        # the CSV's 17 digits give the run's values back; the same sum, difference and
        # quotient, in another order of the factor 1e3
        np.testing.assert_allclose(line.get_ydata(), 1e3 * expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(1e3 * expected).max())
        assert np.abs(expected).max() > 0  # the pulse's response is in it
