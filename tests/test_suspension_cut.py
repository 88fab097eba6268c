"""The loop cut at the primary suspension: the wheelset FMU with its contact inside
(``build_fmu.py --supports free --contact linear``) against the monolithic model with
the same contact, and the package cut there run by libcosim and by fmpy against the
discrete-time system the master implies; its stability limit and the limit's scaling
with the suspension's c/k.

FMU runs of the package (native components) happen in tests/system_runner.py's own
process, as every package run; the native wheelset FMU alone runs here.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import SYSTEM_RUNNER, first_rows, run_scenario, worst_column_error

from wheelset.vehicle import coupled, coupling_study, embedded_contact, system, track
from wheelset.vehicle.system import History

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"
#: Communication step of the package's runs [s]: ten times the contact cut's 1e-5 s.
STEP = 1e-4
#: Speeds of the eigenvalue checks [rad/s]: standstill, the loop's, the top (reverse).
SPEEDS = (0.0, -350.0, 700.0)


@pytest.fixture(scope="module")
def desc():
    return dataclasses.replace(system.load_description(DESCRIPTION), cut="suspension")


@pytest.fixture(scope="module")
def free(desc):
    from wheelset.fmu import reduce_for_fmu
    from wheelset.reduction import ReductionOptions

    return reduce_for_fmu(desc.model, ReductionOptions(supports="free"))


@pytest.fixture(scope="module")
def inside(desc, free):
    """The reduced model the FMU with its contact inside steps."""
    return embedded_contact.with_contact(free, embedded_contact.contact_laws(desc.contacts))


@pytest.fixture(scope="module")
def cut_package(desc, tmp_path_factory):
    """The package cut at the suspension, as ``wheelset system build --cut suspension``
    builds it (every FMU native, compiled for Linux only; the wheelset at the runs'
    step)."""
    folder = tmp_path_factory.mktemp("suspension_cut")
    d = dataclasses.replace(desc, step=STEP)
    fmu = system.build_wheelset_fmu(d.model, folder / "ru1sh_free_contact.fmu", "native",
                                    platforms=("linux64",), step=STEP, contacts=d.contacts)
    ssp = system.build_ssp(d, folder / "closed_loop_suspension.ssp", fmu, folder,
                           platforms=("linux64",))  # native components
    return dict(fmu=fmu, ssp=ssp, dir=folder)


def contact_only_loop(desc, omega, pulses=None) -> coupled.ClosedLoop:
    """The full finite-element free wheelset on the description's contacts alone (no
    suspension, no random rail; ``pulses``: wheel -> its rail pulse entries): the
    monolithic model of the FMU with its contact inside."""
    contacts = {w: dataclasses.replace(p, spectrum_vertical=0.0, spectrum_lateral=0.0,
                                       **(pulses or {}).get(w, {}))
                for w, p in desc.contacts.items()}
    return coupled.close_loop(coupled.free_wheelset(desc.model, omega),
                              coupled.Loop(contacts, {}, omega))


# ------------------------------------------------------------------ the model

@pytest.mark.parametrize("omega", SPEEDS)
def test_contact_inside_equals_the_reduced_free_wheelset_closed_on_it(free, inside, desc,
                                                                      omega):
    """Issue check: the model with the contact in its second-order matrices has the
    eigenvalues of the reduced free wheelset closed by the contact law as a feedback
    (A + B K_y C, :func:`wheelset.vehicle.coupled.close_loop`): two algebraic paths to
    one system.  Every eigenvalue to 1e-9 of the largest |lambda| (two eigensolutions of
    110 x 110 matrices whose largest eigenvalues reach 1e7 1/s: round-off 1e-12)."""
    closed = coupled.close_loop(coupled.reduced_wheelset(free, omega),
                                coupled.Loop(dict(desc.contacts), {}, omega))
    a = np.sort_complex(inside.eigenvalues(omega))
    b = np.sort_complex(closed.eigenvalues())
    scale = np.abs(b).max()
    print(f"\nomega = {omega}: largest difference {np.abs(a - b).max() / scale:.1e}")
    assert np.abs(a - b).max() < 1e-9 * scale


@pytest.mark.parametrize("omega", SPEEDS)
def test_contact_inside_matches_the_full_wheelset_on_the_contact(inside, desc, omega):
    """Issue check: the elastic eigenvalues below 250 Hz (half the reduction band) of the
    reduced model with its contact inside equal those of the full finite-element free
    wheelset on the same contacts to 1e-6 relative (truncation error of the band's
    modes; measured about 1e-9), one for one, and the rigid motions the contact leaves
    free (longitudinal and yaw) are the zeros left out."""
    from wheelset.fe.eigen import match_eigenvalues

    full = contact_only_loop(desc, omega).eigenvalues()
    full = full[(np.abs(full) > 1.0) & (np.abs(full) < 2 * math.pi * 250.0) & (full.imag >= 0)]
    reduced = inside.elastic_eigenvalues(omega)
    assert len(reduced) == inside.n_states - 4  # two free rigid motions, two zeros each
    match = match_eigenvalues(full, reduced)
    assert np.all(match >= 0)
    errors = np.abs(reduced[match] - full) / np.abs(full)
    print(f"\nomega = {omega}: {len(full)} modes below 250 Hz, worst {errors.max():.1e}")
    assert len(full) >= 6  # 6 to 8 modes by speed
    assert errors.max() < 1e-6


def test_contact_inside_fmu_pulse_response(cut_package, inside, desc):
    """Issue check: the native FMU alone in fmpy, its rails a Hann pulse under each wheel
    (positions and rates as inputs, distinct per wheel and axis), at the loop's speed.

    - Its contact forces and contact-point motion equal, to 1e-9 of each output's peak,
      the exact steps written out here (``expm`` of ``[[A, B], [0, N]] h``, the rail
      positions ramping with their rates; the FMU steps its speed table, 1e-12 a step,
      3000 steps).
    - They equal the full finite-element wheelset's on the same contacts (the exact
      response to the smooth pulse) to 6e-3 of each output's peak: the reduction's
      truncation is 1e-9 here (test above), the rest is the rail's rate held over each
      1e-5 s step in the contact damper, ``c r'' h``, first order (measured 4.5e-3 at
      1e-5 s, 1.1e-3 at 2.5e-6 s)."""
    import scipy.linalg as sla
    from fmpy import simulate_fmu

    omega, h, T, stop = desc.omega, 1e-5, 4e-3, 0.03
    heights = {"left_wheel": (1e-4, -6e-5), "right_wheel": (-7e-5, 5e-5)}  # (z, y) [m]
    times = np.arange(int(round(stop / h)) + 1) * h
    signal = np.zeros(len(times), dtype=[("time", float), ("omega", float)]
                      + [(n, float) for w in desc.contacts
                         for n in embedded_contact.rail_inputs(w)])
    signal["time"], signal["omega"] = times, omega
    w = 2 * math.pi / T
    on = times < T
    for wheel, (hz, hy) in heights.items():
        for axis, height in (("y", hy), ("z", hz)):
            signal[f"r_{wheel}_{axis}"] = np.where(on, height * np.sin(w * times / 2) ** 2, 0)
            signal[f"r_rate_{wheel}_{axis}"] = np.where(on, height * w / 2 * np.sin(w * times),
                                                         0)
    names = [n for wheel in desc.contacts
             for n in (*embedded_contact.force_outputs(wheel),
                       *(f"{k}_{wheel}_{a}" for k in "dv" for a in "yz"))]
    result = simulate_fmu(str(cut_package["fmu"]), stop_time=stop, step_size=h,
                          output_interval=h, input=signal, output=names)
    assert np.allclose(result["time"], times, rtol=0, atol=1e-12)
    # the exact ramp steps
    n, m = inside.n_states, inside.n_inputs
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = inside.A(omega) * h, inside.B * h
    for wheel in desc.contacts:
        for axis in "yz":
            big[n + inside.input_index(f"r_{wheel}_{axis}"),
                n + inside.input_index(f"r_rate_{wheel}_{axis}")] = h
    E = sla.expm(big)
    x, u = np.zeros(n), np.zeros(m)
    steps = [inside.C @ x]
    for k in range(len(times) - 1):
        u[:] = 0.0
        for name in signal.dtype.names[2:]:
            u[inside.input_index(name)] = signal[name][k]
        x = E[:n, :n] @ x + E[:n, n:] @ u
        steps.append(inside.C @ x + inside.D @ (E[n:, n:] @ u))
    steps = np.array(steps)
    pulses = {w: dict(pulse_vertical=hz, pulse_lateral=hy, pulse_duration=T)
              for w, (hz, hy) in heights.items()}
    closed = contact_only_loop(desc, omega, pulses)
    y = coupled.response(closed, times)
    out = closed.system.output_names
    worst_exact = worst_full = 0.0
    for name in names:
        if name.startswith("F_rail_"):
            wheel, axis = name[len("F_rail_"):].rsplit("_", 1)
            ref = y[:, out.index(f"{wheel}.F_{axis}")]
        else:
            ref = y[:, out.index(name)]
        step_ref = steps[:, inside.output_index(name)]
        exact = np.abs(result[name] - step_ref).max() / np.abs(step_ref).max()
        full = np.abs(result[name] - ref).max() / np.abs(ref).max()
        print(f"{name}: {exact:.1e} of the exact steps, {full:.1e} of the full model")
        worst_exact, worst_full = max(worst_exact, exact), max(worst_full, full)
    assert worst_exact < 1e-9
    assert worst_full < 6e-3


def test_contact_inside_rail_ramps_with_its_rate(cut_package):
    """Over a step the FMU moves a rail position input with its rate input and reports
    the contact force at the ramp's end: after one step of h with r = 0, r' = 0.1 m/s
    and the wheel at rest, the rail input reads h r' and the force is k r' h + c r'
    minus the wheel's own motion (small over 1e-6 s): to 1e-3 of the force."""
    from fmpy import simulate_fmu

    h, rate = 1e-6, 0.1
    result = simulate_fmu(str(cut_package["fmu"]), stop_time=h, step_size=h,
                          output_interval=h, start_values={"r_rate_left_wheel_z": rate},
                          output=["r_left_wheel_z", "F_rail_left_wheel_z"])
    law = embedded_contact.contact_laws(
        system.load_description(DESCRIPTION).contacts)["left_wheel"]
    k, c = law.stiffness[2], law.damping[2]
    assert result["r_left_wheel_z"][-1] == pytest.approx(h * rate, rel=1e-12)
    assert result["F_rail_left_wheel_z"][-1] == pytest.approx(k * rate * h + c * rate,
                                                              rel=1e-3)


# ------------------------------------------------------------------ the package

def run_package(cut_package, master: str, jobs: Path) -> History:
    job = dict(scenario=master, description=str(DESCRIPTION), ssp=str(cut_package["ssp"]),
               step=STEP, stop_time=0.05, cut="suspension")
    result = run_scenario(job, jobs, timeout=600.0, runner=SYSTEM_RUNNER)
    return History(result["time"], tuple(str(n) for n in result["names"]), result["values"])


@pytest.mark.parametrize("master, initial", [("libcosim", "rail"), ("fmpy", "zero")],
                         ids=["libcosim", "fmpy"])
def test_suspension_cut_plumbing(cut_package, inside, desc, tmp_path, master, initial):
    """Issue check: the package cut at the suspension, run by each master, equals in
    every recorded output (the wheelset's contact forces and motion, the journals'
    forces, the rails) the discrete-time system the master implies, to 1e-9 of each
    output's peak: each FMU's exact step with the rails ramping, the suspension one step
    late, the master's initial values.  The other initialisation differs well above."""
    history = run_package(cut_package, master, tmp_path)
    d = dataclasses.replace(desc, step=STEP, stop_time=0.05)
    wheelset = coupled.reduced_wheelset(inside, d.omega)
    implied = coupling_study.implied_history(wheelset, d, initial=initial)
    n = min(len(history.time), len(implied.time))
    assert set(implied.names) <= set(history.names)
    history = first_rows(history, n)
    worst, where = worst_column_error(history, first_rows(implied, n))
    print(f"\n{master}: largest difference from the implied system {worst:.2e} ({where})")
    # The speed table's steps are within 1e-12 of the exact ones, 500 of them.
    assert worst < 1e-9, where
    other = coupling_study.implied_history(wheelset, d,
                                           initial="zero" if initial == "rail" else "rail")
    assert worst_column_error(history, first_rows(other, n))[0] > 1e-6


def test_run_figure_shows_the_contact_forces(cut_package, tmp_path):
    """The figure of ``wheelset system run --cut suspension``: its first panel is the
    contact forces the wheelset FMU gives (``F_rail_{wheel}_{y,z}``), the run's data."""
    from wheelset.plots.closed_loop import time_histories_figure

    history = run_package(cut_package, "libcosim", tmp_path)
    fig = time_histories_figure(history, None, "cut at the suspension")
    first = fig.axes[0]
    assert first.get_title() == "contact forces on the wheels"
    names = [n for n in history.names if n.startswith("wheelset.F_rail_")]
    assert len(names) == 4 and len(first.lines) == 4
    for line, name in zip(first.lines, names):
        np.testing.assert_array_equal(line.get_ydata(), 1e-3 * history[name])  # kN


def test_omsimulator_runs_the_suspension_cut(cut_package, inside, desc, tmp_path):
    """OMSimulator, a third-party SSP host whose master passes values in the
    dependencies' order, runs the package cut at the suspension with its bindings (the
    rails' chords over the step, the suspensions' extrapolation over 1.5 steps): every
    recorded output equals, to 1e-9 of its peak, the discrete-time system of that order,
    in which each suspension extrapolates from the law at the communication point
    before with the inputs it held over the last step (``wheelset.vehicle.cosim``); the
    Jacobi order differs well above.  OMSimulator ends with a short step (its time, a
    sum of steps, falls short of the stop time), so its last suspension forces
    extrapolate from the point just before: ``L(y_n) + 1.5 (L(y_n) - L(y_{n-1}))``,
    checked as such."""
    from third_party import run_omsimulator

    d = dataclasses.replace(desc, step=STEP, stop_time=0.01)
    result = tmp_path / "omsimulator.csv"
    run = run_omsimulator([f"--stopTime={d.stop_time!r}", f"--resultFile={result}",
                           str(cut_package["ssp"])], tmp_path, result,
                          f"{d.name}.{d.name}.")
    wheelset = coupled.reduced_wheelset(inside, d.omega)
    implied = coupling_study.implied_history(wheelset, d, order="sorted")
    n = len(implied.time)
    assert np.allclose(run.time[1:n + 1], implied.time, rtol=1e-9)
    got = np.column_stack([run[name][1:n + 1] for name in implied.names])
    for bearing, params in d.loop.suspensions.items():
        law = track.suspension_law(params)
        d_, v_ = ([implied[f"wheelset.{q}_{bearing}_{a}"][-2:] for a in "xyz"] for q in "dv")
        before, now = (track.suspension_force(law, [x[i] for x in d_], [x[i] for x in v_])
                       for i in (0, 1))
        last = track.extrapolated(now, before, params.extrapolation)
        for i, axis in enumerate("xyz"):
            name = f"{system.suspension_element(bearing)}.F_{axis}"
            assert abs(got[-1, implied.names.index(name)] - last[i]) < 1e-9 * np.abs(
                implied[name]).max(), name
    history = History(implied.time[:-1], implied.names, got[:-1])
    worst, where = worst_column_error(history, first_rows(implied, n - 1))
    print(f"\nOMSimulator: largest difference from the implied system {worst:.2e} ({where})")
    # the table's steps against exact ones, 100 of them, and 12 significant digits in
    # the result file
    assert worst < 1e-9, where
    jacobi = coupling_study.implied_history(wheelset, d, order="jacobi")
    assert worst_column_error(history, first_rows(jacobi, n - 1))[0] > 1e-6


def test_suspension_cut_converges_to_the_monolithic_loop(inside, desc):
    """Issue target: cut at the suspension, the implied co-simulation (every rail giving
    its chord over the step, the suspensions extrapolating over 1.5 steps) converges to
    the monolithic loop, and at 2e-4 s, twenty times the contact cut's 1e-5 s, its
    contact forces are within 3 % of the monolithic loop's over 0.05 s (measured 2.2 %;
    over 0.02 s, 2.8 %).  The order stays near one (observed 1.10): the contact force
    the FMU gives at a communication point has the rail's chord over the step before in
    its damper term, not the rail's rate there (docs/coupling.md)."""
    found = coupling_study.step_convergence(coupled.reduced_wheelset(inside, desc.omega),
                                            desc, (4e-4, 2e-4, 1e-4), 0.05)
    print("\n" + "\n".join(f"{h:g} s: {e}" for h, e in zip(found.steps, found.errors)))
    assert 0.9 < found.order < 1.6
    assert found.errors[1]["contact forces"] < 0.03


def test_extrapolation_over_one_and_a_half_steps_puts_the_force_back_in_time(inside, desc):
    """The master passes the journal's motion one step late and the wheelset holds the
    force over the next step, so the force it holds is of the motion 1.5 steps before
    the step's middle: extrapolating over 1.5 steps makes the wheel displacements
    closest to the monolithic loop's (at 2e-4 s, 0.05 s: 0.10 % against 0.84 % with
    none; 0.29 % at 1 step, 0.31 % at 2), and more than triples the stable step (2.36e-3
    s against the delay limit's 6.65e-4 s)."""
    wheelset = coupled.reduced_wheelset(inside, desc.omega)
    errors = {}
    for steps in (0.0, 1.0, 1.5, 2.0):
        d = dataclasses.replace(desc, extrapolation=steps)
        found = coupling_study.step_convergence(wheelset, d, (2e-4,), 0.05)
        errors[steps] = found.errors[0]["wheel displacements"]
    print(f"\nwheel displacements at 2e-4 s by extrapolation: {errors}")
    assert min(errors, key=errors.get) == 1.5
    assert errors[1.5] < errors[0.0] / 4
    plain = coupling_study.stability_study(
        wheelset, dataclasses.replace(desc, extrapolation=0.0).loop)
    extrapolated = coupling_study.stability_study(wheelset, desc.loop)
    assert extrapolated.bisection.step > 3 * plain.bisection.step


# ------------------------------------------------------------------ stable step

def test_suspension_cut_stable_step_is_the_suspension_delay_limit(inside, desc):
    """Issue check: the loop cut at the suspension, its forces passed as they are
    (``extrapolation = 0``), is stable up to the delay limit 2c/(3k) of its stiffest
    suspension direction (longitudinal, 1e7 N/m with 1e4 N s/m: 0.67 ms, 7.5 times the
    contact cut's), within 2 %, and the limit follows that direction's c/k: doubling its
    damper doubles it, doubling its spring halves it."""
    wheelset = coupled.reduced_wheelset(inside, desc.omega)
    plain = dataclasses.replace(desc, extrapolation=0.0)
    study = coupling_study.stability_study(wheelset, plain.loop)
    point, axis = study.limiting
    limit = study.delay_limits[study.limiting]
    print(f"\nlargest stable step {study.bisection.step:.4g} s, delay limit of the {axis} "
          f"suspension {limit:.4g} s, critical mode {study.critical_frequency:.1f} Hz")
    assert axis == "x"
    assert limit == pytest.approx(2 * 1e4 / (3 * 1e7))
    assert abs(study.bisection.step / limit - 1) < 0.02
    for change, expected in ((dict(damping_x=2e4), 2.0), (dict(stiffness_x=2e7), 0.5)):
        suspensions = {b: dataclasses.replace(p, **change)
                       for b, p in plain.suspensions.items()}
        other = coupling_study.stability_study(
            wheelset, dataclasses.replace(plain, suspensions=suspensions).loop)
        ratio = other.bisection.step / study.bisection.step
        print(f"{change}: {other.bisection.step:.4g} s ({ratio:.2f}x)")
        assert abs(ratio / expected - 1) < 0.1, change


def test_contact_inside_table_is_held_to_what_its_exact_step_is_known_to(inside):
    """With the 1e9 N/m contact inside, the exact step's two roundings (scipy's
    exponential and the cube of its exponential of a third) differ by more than 1e-13
    and more so at larger steps (scaling and squaring, one more squaring per doubling):
    at 2e-4 s the table is held to four times that, above 1e-12, and meets it."""
    from wheelset.fmu.options import REFERENCE_MARGIN, checked_table, reference_accuracy
    from wheelset.reduction.stepping import TABLE_TOLERANCE

    accuracy = {h: reference_accuracy(inside, h) for h in (1e-4, 2e-4, 4e-4)}
    print(f"\nthe exact step's own accuracy: {accuracy}")
    assert accuracy[1e-4] > 1e-13 and accuracy[4e-4] > 2 * accuracy[1e-4]
    check = checked_table(inside, 2e-4, grid=101)
    assert check.tolerance == pytest.approx(REFERENCE_MARGIN * accuracy[2e-4])
    assert check.tolerance > TABLE_TOLERANCE
    assert check.worst_error <= check.tolerance


def test_cut_is_validated():
    """A cut other than the two, or a negative extrapolation, is refused naming the
    entry; the rolling contact cuts at the suspension too (its contact inside the
    wheelset FMU: tests/test_hunting_suspension_cut.py)."""
    data = dict(name="x", model=str(ROOT / "models" / "ru1sh_wheelset.toml"), omega=-100.0,
                step=1e-5, stop_time=0.1, cut="wheel")
    with pytest.raises(system.SystemDescriptionError, match="cut: expected one of "
                                                           "contact, suspension"):
        system.parse_description(data)
    import tomllib

    hunting_data = tomllib.loads((ROOT / "systems" / "hunting.toml").read_text())
    hunting_data.update(cut="suspension", model=str(ROOT / "models" / "ru1sh_wheelset.toml"))
    assert system.rolling_inside(system.parse_description(hunting_data))
    data.update(cut="suspension", contact_model="spring", extrapolation=-1.0)
    with pytest.raises(system.SystemDescriptionError, match="extrapolation: expected a "
                                                           "non-negative number"):
        system.parse_description(data)


def test_the_cut_sets_the_coupling_parameters(desc):
    """Cut at the suspension, the package's rails give their chord over the step and its
    suspensions extrapolate over 1.5 steps unless the description says otherwise; cut
    at the contact, neither (the contact components are the contact law as it is)."""
    bindings = system.parameter_bindings(dataclasses.replace(desc, step=2e-4))
    assert {bindings[system.rail_element(w)]["rate_chord"] for w in desc.contacts} == {2e-4}
    assert {bindings[system.suspension_element(b)]["extrapolation"]
            for b in desc.suspensions} == {1.5}
    own = system.parameter_bindings(dataclasses.replace(desc, extrapolation=0.5))
    assert {own[system.suspension_element(b)]["extrapolation"]
            for b in desc.suspensions} == {0.5}
    contact = system.parameter_bindings(dataclasses.replace(desc, cut="contact"))
    assert {contact[system.contact_element(w)]["rate_chord"] for w in desc.contacts} == {0.0}
    assert {contact[system.suspension_element(b)]["extrapolation"]
            for b in desc.suspensions} == {0.0}


@pytest.mark.parametrize("argv, message", [
    (["--contact", "linear"], "needs --supports free"),
    (["--supports", "free", "--contact", "linear", "--backend", "pythonfmu"],
     "only the native backend"),
    (["--supports", "free", "--contact", "linear", "--system", "systems/hunting.toml"],
     "contact_model 'rolling'")])
def test_build_fmu_contact_refusals(argv, message, tmp_path):
    """``build_fmu.py --contact linear`` refuses, before any work and with exit status
    2, what it cannot build: the ground variant, the pythonfmu backend, a system file
    of the rolling contact."""
    from terminal import redirected

    done = redirected(["build_fmu.py", str(ROOT / "models" / "ru1sh_wheelset.toml"), *argv,
                       "-o", str(tmp_path / "x.fmu")], ROOT)
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr
    assert not (tmp_path / "x.fmu").exists()
