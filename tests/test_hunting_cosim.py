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

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scipy.sparse as sp

from wheelset.vehicle import hunting, system, track
from wheelset.fe.elements import DOFS_PER_NODE, PSI, U, V
from wheelset.fe.ports import contact_kinematics
from wheelset.fmu.identify import EraOptions, era

ROOT = Path(__file__).resolve().parents[1]
RUNNER = Path(__file__).with_name("system_runner.py")
DESCRIPTION = ROOT / "systems" / "hunting.toml"
#: Flexible critical speed at conicity 0.2 (README, "Hunting stability") [m/s].
CRITICAL_SPEED = 160.927
FACTORS = (0.8, 1.2)
STOP_TIME = 0.6
#: Free response used for the identification: from this time [s], one sample in
#: DECIMATION steps.
FREE_FROM, DECIMATION = 0.05, 100
#: Relative, on the real part of the hunting eigenvalue: measured 3.0 and 4.2 % (README),
#: the journal-chord yaw and gravity at the contact point that the package's inputs use.
RATE_TOLERANCE = 5e-2
#: Against the monolithic model with the co-simulation's inputs (journal yaw and
#: lateral, gravity at the contact point): the coupling's own error, measured 0.2 and
#: 0.7 % (README).
COUPLING_TOLERANCE = 1.5e-2
#: Length of the run the figure test draws [s]: the 10 ms pulse and 20 ms after it.
FIGURE_TIME = 0.03


def hunting_eigenvalue(lin: hunting.HuntingSystem, speed: float) -> complex:
    """The least damped mode of the monolithic model whose wheel centres move more
    laterally than longitudinally (the hunting mode; the wheelset's fore-aft mode on
    its longitudinal springs, which rolls on the free spin, is the other)."""
    found = hunting.modes_at(lin, speed, hunting.HuntingOptions(count=12))
    (nl, nr) = lin.geometry.wheel_nodes
    best = None
    for lam, q in zip(found.eigenvalues, found.shapes.T):
        if lam == 0 or lam.imag <= 0:
            continue
        lateral = abs(q[DOFS_PER_NODE * nl + U] + q[DOFS_PER_NODE * nr + U])
        longitudinal = abs(q[DOFS_PER_NODE * nl + V] + q[DOFS_PER_NODE * nr + V])
        if lateral > longitudinal and (best is None or lam.real > best.real):
            best = complex(lam)
    return best


def _rows(n: int, node: int, rows) -> sp.csr_matrix:
    full = np.zeros((np.shape(rows)[0], n))
    full[:, DOFS_PER_NODE * node:DOFS_PER_NODE * (node + 1)] = rows
    return sp.csr_matrix(full)


def _dof(n: int, node: int, dof: int, sign: float = 1.0) -> sp.csr_matrix:
    row = np.zeros((1, DOFS_PER_NODE))
    row[0, dof] = sign
    return _rows(n, node, row)


def with_cosimulation_inputs(lin: hunting.HuntingSystem) -> hunting.HuntingSystem:
    """The monolithic model with the rolling-contact FMU's inputs: the wheelset's yaw
    from the journals' longitudinal displacements, the lateral displacement of the
    journal on the wheel's side for the wheel centre's, the gravitational force at the
    contact point (``hunting.build_system``'s terms taken out, these put in)."""
    n, geo, c = lin.matrices.n_dof, lin.geometry, lin.contact
    r0, lam = geo.rolling_radius, c.conicity
    bearings = sorted(lin.matrices.mesh.bearing_nodes,
                      key=lambda b: lin.matrices.mesh.nodes[b])
    span = lin.matrices.mesh.nodes[bearings[1]] - lin.matrices.mesh.nodes[bearings[0]]
    yaw = (_dof(n, bearings[1], V) - _dof(n, bearings[0], V)) / span
    gravity = c.axle_load * lam / (2.0 * geo.semi_distance)
    K = lin.K_fixed.copy()
    for side, node, offset, journal in zip((1.0, -1.0), geo.wheel_nodes,
                                           geo.contact_offsets, bearings):
        S = _rows(n, node, contact_kinematics(r0, offset))
        y_w, psi_w, y_j = _dof(n, node, U, -1.0), _dof(n, node, PSI), _dof(n, journal, U, -1.0)
        f11 = c.longitudinal_creep * side * lam / r0
        K = K + f11 * (S[0].T @ y_w) + c.lateral_creep * (S[1].T @ psi_w) \
            - gravity * (y_w.T @ y_w)
        K = K - f11 * (S[0].T @ y_j) - c.lateral_creep * (S[1].T @ yaw) \
            + gravity * (S[1].T @ y_j)
    return dataclasses.replace(lin, K_fixed=sp.csr_matrix(K))


def monolithic_system(desc) -> hunting.HuntingSystem:
    """``wheelset.vehicle.hunting``'s system with the description's parameters."""
    contact = desc.contacts["left_wheel"]
    s = desc.suspensions["left_bearing"]
    return hunting.build_system(desc.model, hunting.Contact(
        conicity=contact.conicity, axle_load=contact.axle_load,
        longitudinal_creep=contact.longitudinal_creep, lateral_creep=contact.lateral_creep,
        normal_stiffness=contact.normal_stiffness), hunting.Suspension(
        s.stiffness_x, s.stiffness_y, s.stiffness_z, s.damping_x, s.damping_y, s.damping_z))


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """``(description, SSP package, its folder)``: the package built once (native
    wheelset FMU for this machine)."""
    out = tmp_path_factory.mktemp("hunting_cosim")
    desc = system.load_description(DESCRIPTION)
    fmu = system.build_wheelset_fmu(desc.model, out / "ru1sh_free.fmu", "native",
                                    platforms=("linux64",), step=desc.step)
    return desc, system.build_ssp(desc, out / "hunting.ssp", fmu, out), out


def run_package(package, factors, stop_time: float) -> dict:
    """``{factor: (speed, History)}``: the package run over ``stop_time`` [s] at each
    speed factor, each in its own process, side by side."""
    desc, ssp, out = package
    r0 = desc.contacts["left_wheel"].rolling_radius
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    started = {}
    for factor in factors:
        speed = factor * CRITICAL_SPEED
        job = dict(scenario="libcosim", description=str(DESCRIPTION), ssp=str(ssp),
                   omega=-speed / r0, stop_time=stop_time)
        tag = f"{factor}_{stop_time:g}"
        job_file, result = out / f"job_{tag}.json", out / f"result_{tag}.npz"
        job_file.write_text(json.dumps(job))
        started[factor] = (speed, result, subprocess.Popen(
            [sys.executable, str(RUNNER), str(job_file), str(result)], cwd=ROOT, env=env,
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
    enough for the identification, below and above the critical speed."""
    desc, _, out = package
    return desc, run_package(package, FACTORS, STOP_TIME), out


@pytest.fixture(scope="module")
def short_run(package):
    """``(description, History)``: the package run above the critical speed for
    FIGURE_TIME, the pulse and the first swing after it (what the figure test reads)."""
    desc = package[0]
    ((_, history),) = run_package(package, FACTORS[1:], FIGURE_TIME).values()
    return desc, history


def lateral_signals(desc, history: system.History) -> np.ndarray:
    """Lateral displacement of the axle centreline (mean of the journals) [m] and the
    wheelset's yaw times ``a0`` [m], one row per sample."""
    g = system.rolling_geometry(desc.model)["left_wheel"]
    left, right = g.left_journal, g.right_journal
    y = 0.5 * (history[f"wheelset.d_{left}_y"] + history[f"wheelset.d_{right}_y"])
    yaw = (history[f"wheelset.d_{right}_x"] - history[f"wheelset.d_{left}_x"]) \
        / g.parameters["journal_span"]
    return np.column_stack([y, yaw * g.parameters["semi_distance"]])


@pytest.mark.slow  # the hunting package built and co-simulated at two speeds: 80 s
@pytest.mark.parametrize("factor", FACTORS, ids=["below", "above"])
def test_cosimulated_hunting_rate_is_the_monolithic_eigenvalue(runs, factor):
    desc, histories, _ = runs
    speed, history = histories[factor]
    samples = lateral_signals(desc, history)
    free = np.flatnonzero(history.time >= FREE_FROM)[::DECIMATION]
    dt = DECIMATION * desc.step
    found = era(samples[free], dt, EraOptions(rows=40, columns=400))
    upper = found.poles.imag > 0
    dominant = found.poles[upper][np.argmax(found.relative_amplitude[upper])]

    lin = monolithic_system(desc)
    mono = hunting_eigenvalue(lin, speed)
    same_inputs = hunting_eigenvalue(with_cosimulation_inputs(lin), speed)
    print(f"V = {speed:.3f} m/s: identified {dominant:.4f}, monolithic {mono:.4f}, "
          f"with the co-simulation's inputs {same_inputs:.4f} 1/s")
    assert np.sign(dominant.real) == np.sign(mono.real) == (1 if factor > 1 else -1)
    assert abs(dominant.real - mono.real) <= RATE_TOLERANCE * abs(mono.real)
    assert abs(dominant.real - same_inputs.real) <= COUPLING_TOLERANCE * abs(same_inputs.real)
    assert abs(dominant.imag - mono.imag) <= 1e-2 * mono.imag  # measured 0.4 % (README)
    # the envelope itself: the amplitude over the last tenth against the first tenth
    # after the pulse, as the identified rate predicts to 10 %
    n = len(free) // 10
    early, late = (np.abs(samples[free][s]).max() for s in (slice(0, n), slice(-n, None)))
    expected = np.exp(mono.real * (history.time[free][-n] - history.time[free][0]))
    assert (late > early) == (factor > 1)
    # Each maximum may sit anywhere in its 55 ms window (under one 70 ms period), over
    # which the envelope changes by up to exp(10.8 * 0.055) = 1.8: a factor 2.
    assert 0.5 * expected < late / early < 2.0 * expected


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


def test_rolling_contact_law_is_the_hunting_model():
    """The rolling contact law, written out here from the README's creepages, at a
    state with every term nonzero; the travel speed from omega by V = -omega*r0."""
    p = track.RollingContactParameters(rolling_radius=0.5, semi_distance=0.75, side=-1.0,
                                       journal_span=2.0, conicity=0.3,
                                       longitudinal_creep=2e6, lateral_creep=3e6,
                                       normal_stiffness=1e9, axle_load=1e5)
    v_x, v_y, d_z, y, yaw = 0.02, -0.01, 1e-5, 2e-3, 1e-3
    speed = 50.0
    f = track.rolling_contact_force(p, -speed / 0.5, v_x, v_y, d_z, y, yaw)
    expected = (-2e6 * (v_x / speed + 0.3 * y / 0.5),
                -3e6 * (v_y / speed - yaw) - 1e5 * 0.3 / 1.5 * y, -1e9 * d_z)
    np.testing.assert_allclose(f, expected, rtol=1e-14)  # a few flops: some eps
    with pytest.raises(ValueError, match="forward travel"):
        track.rolling_contact_force(p, 1.0, v_x, v_y, d_z, y, yaw)


def test_hunting_description_connects_the_yaw_and_the_journals():
    desc = system.load_description(DESCRIPTION)
    links = set(system.connections(desc))
    for wheel, journal in (("left_wheel", "left_bearing"), ("right_wheel", "right_bearing")):
        c = system.contact_element(wheel)
        assert ("wheelset", f"d_{journal}_y", c, "y") in links
        assert ("wheelset", "d_left_bearing_x", c, "x_left") in links
        assert ("wheelset", "d_right_bearing_x", c, "x_right") in links
        for axis in "xyz":
            assert (c, f"F_{axis}", "wheelset", f"F_{wheel}_{axis}") in links
    assert desc.contacts["left_wheel"].side == 1.0 and desc.contacts["right_wheel"].side == -1.0
    # Differences of the model file's positions (a few eps); pytest's default rel 1e-6.
    assert desc.contacts["left_wheel"].semi_distance == pytest.approx(0.79)
    assert desc.contacts["left_wheel"].journal_span == pytest.approx(2.128 - 0.088)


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
