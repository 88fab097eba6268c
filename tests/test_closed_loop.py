"""The closed loop as FMUs: component FMUs against their laws, the SSP package run by
libcosim and by fmpy against the discrete-time system the master implies (plumbing),
against the monolithic finite-element loop (convergence with the step), closed-loop
poles identified by ERA, and the largest stable step.

Every FMU run happens in a subprocess (tests/system_runner.py) that ends with
``os._exit``.
"""

from __future__ import annotations

import dataclasses
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import SYSTEM_RUNNER, first_rows, run_scenario, worst_column_error

from wheelset.vehicle import coupled, coupling_study, system, track
from wheelset.vehicle.system import History

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"
#: Steps of the plumbing and convergence runs [s] (stable: the limit is near 1.5e-4 s).
STEPS = (4e-5, 2e-5, 1e-5)
#: Finest step, for the pole identification [s].
FINE_STEP = 2.5e-6
CONVERGENCE_TIME = 0.02


def run_job(job: dict, workdir: Path) -> dict:
    """``job`` in tests/system_runner.py's own process; its result arrays."""
    return run_scenario(job, workdir, timeout=600.0, runner=SYSTEM_RUNNER)


@pytest.fixture(scope="module")
def package(fresh_clone_builds, tmp_path_factory):
    """The default closed loop as ``wheelset system build`` built it (pythonfmu; the
    session's run, tests/fmu_helpers.py): free wheelset FMU, components, SSP; and a
    folder of this module's for the runs' files."""
    build = fresh_clone_builds["work"] / "build"
    desc = system.load_description(DESCRIPTION)
    fmu = build / "closed_loop" / "ru1sh_free.fmu"
    return dict(desc=desc, fmu=fmu, ssp=build / "closed_loop.ssp", dir=build / "closed_loop",
                jobs=tmp_path_factory.mktemp("closed_loop_jobs"),
                reduced=system.reduced_model_of(fmu))


class Runs:
    """Runs of the package by a master, cached per (master, step, pulse, omega)."""

    def __init__(self, package):
        self.package = package
        self.cache = {}

    def __call__(self, master="libcosim", step=2e-5, stop_time=CONVERGENCE_TIME,
                 pulse=False, omega=None) -> tuple:
        key = (master, step, stop_time, pulse, omega)
        if key not in self.cache:
            desc = self.package["desc"]
            job = dict(scenario=master, description=str(DESCRIPTION),
                       ssp=str(self.package["ssp"]), step=step, stop_time=stop_time,
                       pulse=pulse)
            if omega is not None:
                job["omega"] = omega
            result = run_job(job, self.package["jobs"])
            history = History(result["time"], tuple(str(n) for n in result["names"]),
                              result["values"])
            desc = dataclasses.replace(desc, step=step, stop_time=stop_time,
                                       omega=desc.omega if omega is None else omega)
            if pulse:
                desc = dataclasses.replace(coupling_study.pulse_test(desc),
                                           stop_time=stop_time)
            self.cache[key] = (desc, history)
        return self.cache[key]


@pytest.fixture(scope="module")
def runs(package):
    return Runs(package)


def wheelset_of(package, omega):
    return coupled.reduced_wheelset(package["reduced"], omega)


# ------------------------------------------------------------------ component FMUs

def test_ssd_connectors_carry_the_fmus_units(package):
    """Each connector of the package's SSD has its FMU variable's unit, defined in the
    SSD as in the FMUs, and every connection joins equal units (ssp_checks)."""
    from ssp_checks import assert_connectors_carry_the_fmus_units

    assert assert_connectors_carry_the_fmus_units(package["ssp"]) == len(
        system.connections(package["desc"]))


def test_component_fmus_validate_with_unique_identifiers(package):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    identifiers = set()
    for fmu in (package["fmu"], package["dir"] / "wheel_rail_contact.fmu",
                package["dir"] / "primary_suspension.fmu"):
        assert validate_fmu(str(fmu)) == []
        identifiers.add(read_model_description(str(fmu)).coSimulation.modelIdentifier)
    assert identifiers == {"WheelsetRu1shFree", "WheelRailContact", "PrimarySuspension"}


@pytest.mark.parametrize("chord", [0.0, 1e-3])
def test_contact_fmu_is_the_contact_law(package, chord):
    """The contact FMU alone, driven by constant inputs at a speed: its rail is the
    harmonic written out here (travel s = -omega r t, measured from the start), its rate
    the derivative or, with ``rate_chord`` tau, the chord (r(t + tau) - r(t)) / tau, and
    its force on the wheel is k (r - d) + c (r' - v) in y and z."""
    a_z, a_y, L, p, r, omega = 2e-4, -1e-4, 4.0, 0.7, 0.45, -120.0
    params = dict(harmonic_vertical=a_z, harmonic_lateral=a_y, harmonic_wavelength=L,
                  harmonic_phase=p, rolling_radius=r, vertical_stiffness=2e9,
                  vertical_damping=3e5, lateral_stiffness=5e7, lateral_damping=1e4,
                  rate_chord=chord)
    inputs = dict(omega=omega, d_y=1e-5, d_z=-2e-5, v_y=0.01, v_z=-0.02)
    result = run_job(dict(scenario="component",
                          fmu=str(package["dir"] / "wheel_rail_contact.fmu"),
                          parameters=params, inputs=inputs, stop_time=0.05, step=1e-3,
                          outputs=["F_y", "F_z", "r_y", "r_z", "r_rate_y", "r_rate_z"]),
                     package["jobs"])
    t = result["time"]
    V = -omega * r
    k = 2 * math.pi / L
    for axis, a, kk, cc in (("z", a_z, 2e9, 3e5), ("y", a_y, 5e7, 1e4)):
        rail = a * (np.cos(k * V * t + p) - math.cos(p))
        rate = (a * (np.cos(k * V * (t + chord) + p) - np.cos(k * V * t + p)) / chord
                if chord else -a * k * V * np.sin(k * V * t + p))
        # The same formula at the master's times (sums of steps, a few eps off): round-off
        # of 1e-19 m; 1e-12 m is 5e-9 of the amplitude.
        np.testing.assert_allclose(result[f"r_{axis}"], rail, atol=1e-12)
        # the chord divides that round-off by tau = 1e-3 s: 1e-16 m/s, against a rate of
        # 0.04 m/s; 1e-9 m/s leaves room for the travel summed over 50 steps
        np.testing.assert_allclose(result[f"r_rate_{axis}"], rate, atol=1e-9)
        force = kk * (rail - inputs[f"d_{axis}"]) + cc * (rate - inputs[f"v_{axis}"])
        # A few flops on the same doubles: some eps of the force, far below 1e-9.
        np.testing.assert_allclose(result[f"F_{axis}"], force, rtol=1e-9,
                                   atol=1e-9 * np.abs(force).max())


@pytest.mark.parametrize("extrapolation", [0.0, 1.5])
def test_suspension_fmu_is_the_suspension_law(package, extrapolation):
    """Force on the axle from the axle box: -k (d - f) - c (v - f') per axis, with the
    bogie frame's Hann pulse f written out here; with ``extrapolation`` e, after each
    step L_k + e (L_k - L_{k-1}) of that law's values at the last two communication
    points (none before the first step)."""
    T = 4e-3
    params = dict(stiffness_x=1e7, stiffness_y=2e6, stiffness_z=3e6, damping_x=4e3,
                  damping_y=5e3, damping_z=6e3, pulse_x=1e-3, pulse_y=0.0, pulse_z=-2e-3,
                  pulse_duration=T, extrapolation=extrapolation)
    inputs = dict(d_x=1e-3, d_y=-2e-3, d_z=3e-3, v_x=0.1, v_y=-0.2, v_z=0.3)
    result = run_job(dict(scenario="component",
                          fmu=str(package["dir"] / "primary_suspension.fmu"),
                          parameters=params, inputs=inputs, stop_time=0.01, step=5e-4,
                          outputs=["F_x", "F_y", "F_z"]), package["jobs"])
    t = result["time"]
    w = math.pi / T
    for axis in "xyz":
        f = np.where(t <= T, params[f"pulse_{axis}"] * np.sin(w * t) ** 2, 0.0)
        rate = np.where(t <= T, params[f"pulse_{axis}"] * w * np.sin(2 * w * t), 0.0)
        expected = -params[f"stiffness_{axis}"] * (inputs[f"d_{axis}"] - f) \
            - params[f"damping_{axis}"] * (inputs[f"v_{axis}"] - rate)
        expected[1:] += extrapolation * np.diff(expected)
        # As for the contact: a few flops on the same doubles.
        np.testing.assert_allclose(result[f"F_{axis}"], expected, rtol=1e-9,
                                   atol=1e-9 * np.abs(expected).max())


def test_package_holds_its_fmus(package):
    with zipfile.ZipFile(package["ssp"]) as z:
        names = set(z.namelist())
    assert names == {"SystemStructure.ssd", "resources/ru1sh_free.fmu",
                     "resources/wheel_rail_contact.fmu", "resources/primary_suspension.fmu"}


# ------------------------------------------------------------------ plumbing

@pytest.mark.parametrize("master, initial", [("libcosim", "rail"), ("fmpy", "zero")],
                         ids=["libcosim", "fmpy"])
def test_plumbing(package, runs, master, initial):
    """Issue check: the co-simulation's every recorded output (wheelset outputs, contact
    and journal forces, rails) equals, to 1e-9 relative to its peak, the discrete-time
    system the master implies: each FMU's exact step, each connection one step late,
    and the master's initial values.  The other master's initialization differs well
    above that, so the check sees the order in which values are passed."""
    desc, history = runs(master)
    wheelset = wheelset_of(package, desc.omega)
    implied = coupling_study.implied_history(wheelset, desc, initial=initial)
    n = min(len(history.time), len(implied.time))
    history, implied = first_rows(history, n), first_rows(implied, n)
    assert set(implied.names) <= set(history.names)
    err, where = worst_column_error(history, implied)
    print(f"\n{master}: largest difference from the implied system {err:.2e} ({where})")
    # The wheelset FMU steps its speed table, within 1e-12 of the exact step the implied
    # system takes, 1000 times: 1e-9 at most (measured 2e-12, README).
    assert err < 1e-9, where
    other = coupling_study.implied_history(wheelset, desc,
                                           initial="zero" if initial == "rail" else "rail")
    other = first_rows(other, n)
    # The other initialisation changes the first step's forces: a thousand times 1e-9.
    assert worst_column_error(history, other)[0] > 1e-6


#: Length of the third-party hosts' runs of the package [s]: 1000 steps.
OMS_TIME = 0.01


def test_omsimulator_runs_the_package_with_no_algebraic_loop(package, tmp_path):
    """OMSimulator, a third-party SSP host, imports the package (its fixed-step master
    from the SSD's annotation, every parameter binding) and finds no algebraic loop
    between the FMUs: the wheelset's outputs depend on its states alone, at
    initialization too.  Its every recorded output equals, to 1e-9 relative to its peak,
    the discrete-time system its master implies: values passed in the dependencies'
    order (the forces at each point from the wheelset's outputs at that point), the rail's
    force from t = 0 (libcosim's order differs well above that).  A copy whose wheelset
    FMU declares no initial dependencies shows OMSimulator's loop message."""
    from ssp_checks import without_initial_dependencies
    from third_party import ALGEBRAIC_LOOP, run_omsimulator

    desc = dataclasses.replace(package["desc"], stop_time=OMS_TIME)
    result = tmp_path / "omsimulator.csv"
    contact_fmu = package["dir"] / "wheel_rail_contact.fmu"
    run = run_omsimulator([f"--stopTime={OMS_TIME!r}", f"--resultFile={result}",
                           str(package["ssp"])], tmp_path, result,
                          f"{desc.name}.{desc.name}.", pythonfmu=contact_fmu)
    assert ALGEBRAIC_LOOP not in run.log, run.log[-3000:]
    assert np.all(run["wheelset.omega"] == desc.omega)  # the wheelset's binding
    wheelset = wheelset_of(package, desc.omega)
    implied = coupling_study.implied_history(wheelset, desc, order="sorted")
    n = len(implied.time)
    assert np.allclose(run.time[1:n + 1], implied.time, rtol=1e-9)
    history = History(implied.time, implied.names,
                      np.column_stack([run[name][1:n + 1] for name in implied.names]))
    err, where = worst_column_error(history, implied)
    print(f"\nOMSimulator: largest difference from the implied system {err:.2e} ({where})")
    # As the plumbing test: the wheelset's table steps against exact ones, 1000 of them,
    # and 12 significant digits in the result file (measured 6.7e-12).
    assert err < 1e-9, where
    jacobi = coupling_study.implied_history(wheelset, desc, order="jacobi")
    assert worst_column_error(history, jacobi)[0] > 1e-6
    looped = without_initial_dependencies(package["ssp"], tmp_path / "looped.ssp")
    short = run_omsimulator(["--stopTime=0.001", f"--resultFile={tmp_path / 'looped.csv'}",
                             str(looped)], tmp_path / "looped", tmp_path / "looped.csv",
                            f"{desc.name}.{desc.name}.", pythonfmu=contact_fmu)
    assert ALGEBRAIC_LOOP in short.log


def test_ecos_runs_the_package_with_every_binding(package):
    """ecos (ecospy), a third-party co-simulation engine, runs the package with its one
    named parameter set (every element's bindings carry the system's name, so
    ``--parameterSet closed_loop`` applies them all): the wheelset's every recorded
    output and the rails equal, to 1e-9 of each one's peak, the discrete-time system of
    a Jacobi master with the rail's force from t = 0, libcosim's (measured 5.9e-12).
    ecos reads a component's outputs after it has passed the new values on, so the
    forces it reports are the laws at the inputs of the next step: the wheelset's motion
    shows the forces it received."""
    from third_party import require_ecos

    require_ecos()
    desc = dataclasses.replace(package["desc"], stop_time=OMS_TIME)
    wheelset = wheelset_of(package, desc.omega)
    implied = coupling_study.implied_history(wheelset, desc)
    names = [n for n in implied.names if n.startswith("wheelset.") or
             n.endswith((".r_y", ".r_z"))]
    result = run_job(dict(scenario="ecos", ssp=str(package["ssp"]), step=desc.step,
                          steps=len(implied.time), parameter_set=desc.name,
                          names=names + ["wheelset.omega"]), package["jobs"])
    np.testing.assert_allclose(result["time"][1:], implied.time, rtol=1e-9)
    assert np.all(result["values"][:, -1] == desc.omega)  # the wheelset's binding
    run = History(implied.time, tuple(names), result["values"][1:, :-1])
    reference = History(implied.time, tuple(names),
                        np.column_stack([implied[n] for n in names]))
    err, where = worst_column_error(run, reference)
    print(f"\necos: largest difference from the implied system {err:.2e} ({where})")
    assert err < 1e-9, where  # as the plumbing test


# ------------------------------------------------------------------ against the FE loop

#: Columns compared with the monolithic loop: wheel displacements, contact and journal
#: forces.
def compared(history) -> list[str]:
    return [n for n in history.names
            if (n.startswith("wheelset.d_") and "_wheel_" in n) or ".F_" in n]


@pytest.fixture(scope="module")
def convergence(package, runs):
    errors = []
    for h in STEPS:
        desc, history = runs("libcosim", h)
        reference = system.monolithic_history(desc, history.time)
        errors.append(coupling_study.difference(history, reference, compared(history)))
    return errors, coupling_study.observed_order(STEPS, errors)


def test_convergence_to_the_monolithic_loop(convergence):
    """Issue check: the difference between the co-simulation and the monolithic
    finite-element loop shrinks with the step at first order (explicit coupling)."""
    errors, order = convergence
    print("\nstep [s], max relative difference: "
          + ", ".join(f"{h:g}: {e:.3e}" for h, e in zip(STEPS, errors))
          + f"; observed order {order:.3f}")
    assert all(a > b for a, b in zip(errors, errors[1:]))
    # First order; the second-order remainder at these steps: measured 1.07 (README).
    assert 0.85 < order < 1.15


@pytest.mark.slow  # two 2.5 us co-simulations of 0.2 s and their ERA: two minutes
@pytest.mark.parametrize("omega, excited", [(0.0, 6), (-700.0, 6)],
                         ids=["rest", "speed.max"])
def test_closed_loop_poles_by_era(package, runs, omega, excited):
    """Issue check: ERA on the co-simulation's free response at the finest step finds
    every excited monolithic mode below 200 Hz: frequency within 1e-3 relative, decay
    rate within 5e-2.  Rail pulses (vertical, lateral) and a longitudinal pulse of the
    bogie frames excite every mode below 200 Hz but torsion, which no force of the loop
    reaches (no longitudinal contact force, no torque)."""
    options = coupling_study.StudyOptions()
    stop = options.pulse_duration + options.settle + options.record
    desc, history = runs("libcosim", FINE_STEP, stop_time=stop, pulse=True, omega=omega)
    check = coupling_study.identify_poles(desc, history, options)
    lines = [f"{m.fe.imag / 2 / math.pi:8.3f} Hz  alpha {m.fe.real:9.3f}  "
             f"f err {m.frequency_error:.1e}  alpha err {m.decay_error:.1e}  "
             f"{'checked' if m.checked else 'not excited'}" for m in check.matches]
    print(f"\nomega = {omega}:\n" + "\n".join(lines))
    assert len(check.checked) >= excited
    assert check.passed, "\n".join(lines)


# ------------------------------------------------------------------ stable step

@pytest.fixture(scope="module")
def stability(package):
    desc = package["desc"]
    return coupling_study.stability_study(wheelset_of(package, desc.omega), desc.loop)


def test_largest_stable_step(package, stability):
    """Issue check: the stability boundary of the default loop by bisection.  The mode
    that goes unstable is the wheel on its vertical contact spring (about 237 Hz); the
    boundary lies above the explicit-coupling limit 2c/(3k) of that contact (the axle's
    material damping helps) and follows the contact's c/k: doubling the vertical damper
    nearly doubles it, doubling the vertical spring nearly halves it."""
    found = stability.bisection
    print(f"\nlargest stable step {found.step:.4g} s (unstable at {found.unstable_step:.4g} s)"
          f", critical mode {stability.critical_frequency:.1f} Hz; delay limits: "
          + ", ".join(f"{k}: {v:.3g} s" for k, v in stability.predictions.items()))
    # Measured (README): 237 Hz; the step 1.35 times the contact's 2c/(3k); doubling c_z
    # 1.73 times the step, doubling k_z 0.54 times it.
    assert found.radius_at_step < 1.0 <= found.radius_at_unstable
    assert STEPS[0] < found.step  # every run of these tests is stable
    assert stability.limiting[1] == "z"
    assert 220.0 < stability.critical_frequency < 250.0
    limit = stability.predictions[stability.limiting]
    assert limit < found.step < 1.6 * limit
    desc = package["desc"]
    wheelset = wheelset_of(package, desc.omega)
    for change, low, high in ((dict(vertical_damping=2e5), 1.5, 2.0),
                              (dict(vertical_stiffness=2e9), 0.45, 0.65)):
        contacts = {w: dataclasses.replace(p, **change) for w, p in desc.contacts.items()}
        other = coupling_study.stability_study(
            wheelset, dataclasses.replace(desc.loop, contacts=contacts))
        ratio = other.bisection.step / found.step
        print(f"{change}: {other.bisection.step:.4g} s ({ratio:.2f}x)")
        assert low < ratio < high, change


def test_stable_step_hardly_depends_on_the_wheel_mass(package, stability, default_data):
    """Halving or doubling the wheels' mass moves the boundary by less than 10 %: the
    delay limit does not depend on the mass."""
    import copy

    from wheelset.fmu import reduce_for_fmu
    from wheelset.fe.model import parse_model
    from wheelset.reduction import ReductionOptions

    desc = package["desc"]
    for scale in (0.5, 2.0):
        data = copy.deepcopy(default_data)
        for disk in data["disks"]:
            disk["mass"] *= scale
        reduced = reduce_for_fmu(parse_model(data), ReductionOptions(supports="free"))
        other = coupling_study.stability_study(coupled.reduced_wheelset(reduced, desc.omega),
                                               desc.loop)
        ratio = other.bisection.step / stability.bisection.step
        print(f"\nwheel mass x{scale}: {other.bisection.step:.4g} s ({ratio:.3f}x)")
        assert 0.9 < ratio < 1.1  # measured about 5 % (README)


def test_undamped_contact_springs_on_the_ground_model(default_model):
    """The ground FMU's model on vertical 1e9 N/m contact springs without dampers: held
    by the axle's material damping alone, stable at 5e-5 s, growing at 1e-4 s and
    clearly at 5e-4 s (the README's figures)."""
    from wheelset.vehicle import cosim
    from wheelset.fmu import reduce_for_fmu

    reduced = reduce_for_fmu(default_model)
    contact = track.ContactParameters(vertical_damping=0.0, lateral_stiffness=0.0,
                                      lateral_damping=0.0)
    loop = coupled.Loop({"left_wheel": contact, "right_wheel": contact}, {}, 0.0)
    wheelset = coupled.reduced_wheelset(reduced, 0.0)
    fb = cosim.feedback(wheelset, loop)
    radii = [cosim.spectral_radius(wheelset, fb, h) for h in (5e-5, 1e-4, 5e-4)]
    print(f"\nspectral radii at 5e-5, 1e-4, 5e-4 s: {radii}")
    # Measured 1.0002 and 1.055 (README; its figure to the digit it prints).
    assert radii[0] < 1.0 < radii[1] < 1.001
    assert radii[2] == pytest.approx(1.055, abs=0.002)


def test_reduced_loop_poles_are_the_finite_element_loop_poles(package):
    """The FMU's reduced model closed with the same springs has the finite-element
    loop's poles below 200 Hz to 1e-6 (truncation is not what the ERA check sees)."""
    from wheelset.fe.eigen import match_eigenvalues

    desc = package["desc"]
    for omega in (0.0, -700.0):
        d = dataclasses.replace(desc, omega=omega)
        fe = coupling_study.monolithic_poles(d, 200.0)
        reduced = coupled.close_loop(wheelset_of(package, omega), d.loop).eigenvalues()
        match = match_eigenvalues(fe, reduced)
        assert np.all(match >= 0)
        np.testing.assert_allclose(reduced[match], fe, rtol=1e-6)  # the reduction's truncation
