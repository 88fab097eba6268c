"""The rolling contact inside the wheelset model: the reduced free wheelset rolling on
the coned tread of ``systems/hunting.toml`` (linear creep forces, whose ``1/V`` makes
``A(omega) = A0 + omega A1 + A_inverse/omega``), against the full finite-element
wheelset on the same contacts with its spin held (the FMU's spin is an input), and its
native FMU (a speed table in ``log|omega|`` over a one-signed range, a refusal outside
it) against the exact steps and the contact law.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg as sla

from wheelset.vehicle import coupled, embedded_contact, hunting, system, track

from test_suspension_cut import ROOT

DESCRIPTION = ROOT / "systems" / "hunting.toml"
#: Forward travel from 4.8 m/s (omega -10 rad/s) to the model's top speed.
SPEED_RANGE = (-700.0, -10.0)
#: Speeds of the eigenvalue checks [rad/s]: slow (14 m/s), the file's, near the top.
SPEEDS = (-30.0, -277.26, -650.0)


@pytest.fixture(scope="module")
def desc():
    return system.load_description(DESCRIPTION)


@pytest.fixture(scope="module")
def free(desc):
    from wheelset.fmu import reduce_for_fmu
    from wheelset.reduction import ReductionOptions

    return reduce_for_fmu(desc.model, ReductionOptions(supports="free"))


@pytest.fixture(scope="module")
def rolling(desc, free):
    model = embedded_contact.with_rolling_contact(free, desc.contacts, SPEED_RANGE)
    return dataclasses.replace(model, metadata={**model.metadata, "omega_start": desc.omega})


@pytest.fixture(scope="module")
def full(desc):
    """The full finite-element wheelset on the same contacts, no suspension, the axle not
    compressed, the spin held (:func:`system.rolling_inside_reference`)."""
    return system.rolling_inside_reference(desc)


def test_the_law_matrices_are_the_law(desc):
    """``L0 z + L1 z / V`` against the law itself at random motions and three speeds:
    two evaluations' round-off, 1e-13 of the largest load."""
    rng = np.random.default_rng(4)
    for wheel, p in desc.contacts.items():
        L0, L1 = embedded_contact.rolling_law_matrices(p)
        for speed in (4.8, 50.0, 300.0):
            z = rng.standard_normal(len(track.ROLLING_INPUTS)) * 1e-3
            law = track.rolling_contact_force(p, -speed / p.rolling_radius, *z)
            np.testing.assert_allclose(L0 @ z + L1 @ z / speed, law, rtol=0,
                                       atol=1e-13 * np.abs(law).max())


@pytest.mark.parametrize("omega", SPEEDS)
def test_rolling_inside_matches_the_full_wheelset_on_the_cone(rolling, full, desc, omega):
    """Issue check: the eigenvalues below 250 Hz (half the reduction band) of the
    reduced model rolling on its contacts equal those of the full finite-element
    wheelset on the same contacts, spin held, to 1e-6 relative (the band's truncation;
    measured 2e-8 to 7e-8), one for one; the hunting mode of a wheelset without
    suspension grows at every speed (the kinematic oscillation), and it is among them."""
    from wheelset.fe.eigen import match_eigenvalues

    lam = np.linalg.eigvals(full.state_matrix(omega))
    lam = lam[(np.abs(lam) > 1.0) & (np.abs(lam) < 2 * math.pi * 250.0) & (lam.imag >= 0)]
    reduced = rolling.elastic_eigenvalues(omega)
    match = match_eigenvalues(lam, reduced)
    assert np.all(match >= 0)
    errors = np.abs(reduced[match] - lam) / np.abs(lam)
    print(f"\nomega = {omega}: {len(lam)} modes below 250 Hz, worst {errors.max():.1e}")
    assert len(lam) >= 6 and errors.max() < 1e-6
    assert lam.real.max() > 0  # the kinematic oscillation, unrestrained


def test_slow_rolling_is_klingels_kinematic_oscillation(rolling, desc):
    """Closed form: rolling slowly, the wheelset's lowest oscillation is Klingel's
    kinematic one, ``f = V / (2 pi sqrt(r0 a0 / lambda))``; the inertia the kinematic
    argument leaves out shifts it by a relative ``O(V^2)`` (measured 1.1e-4 at 7.2 m/s,
    4.1e-4 at 14.4 m/s: a ratio of 3.7 for twice the speed).  Held: below 3e-4 and
    1e-3, and a ratio between 3 and 5 (4 for V^2)."""
    p = desc.contacts["left_wheel"]
    errors = []
    for omega in (-15.0, -30.0):
        lam = rolling.elastic_eigenvalues(omega)
        lowest = lam[lam.imag > 0][np.argmin(np.abs(lam[lam.imag > 0]))]
        speed = -omega * p.rolling_radius
        klingel = speed / hunting.klingel_wavelength(p.rolling_radius, p.semi_distance,
                                                      p.conicity)
        errors.append(abs(lowest.imag / (2 * math.pi) - klingel) / klingel)
    print(f"\nrelative to Klingel: {errors[0]:.2e}, {errors[1]:.2e}")
    assert errors[0] < 3e-4 and errors[1] < 1e-3
    assert 3.0 < errors[1] / errors[0] < 5.0


def test_speed_range_and_inverse_terms_are_validated(rolling, free, desc):
    with pytest.raises(ValueError, match="one sign"):
        dataclasses.replace(rolling, metadata={**rolling.metadata,
                                               "speed_range": [-10.0, 10.0]})
    with pytest.raises(ValueError, match="needs its speed range"):
        dataclasses.replace(rolling, metadata={k: v for k, v in rolling.metadata.items()
                                               if k != "speed_range"})
    with pytest.raises(ValueError, match="non-zero speed"):
        rolling.A(0.0)
    for bad in ((-10.0, -700.0), (-800.0, -10.0), (10.0, 700.0)):
        with pytest.raises(ValueError, match="speed range"):
            embedded_contact.with_rolling_contact(free, desc.contacts, bad)
    with pytest.raises(ValueError, match="contact inside already"):
        embedded_contact.with_rolling_contact(rolling, desc.contacts, SPEED_RANGE)


def test_the_file_keeps_the_inverse_terms(rolling, tmp_path):
    from wheelset.reduction import statespace

    back = statespace.load(statespace.save(rolling, tmp_path / "rolling.npz"))
    assert back.speed_range == SPEED_RANGE
    np.testing.assert_array_equal(back.A_inverse, rolling.A_inverse)
    np.testing.assert_array_equal(back.C_inverse, rolling.C_inverse)
    np.testing.assert_array_equal(back.A(-100.0), rolling.A(-100.0))


# ------------------------------------------------------------------ the native FMU

@pytest.fixture(scope="module")
def rolling_fmu(rolling, tmp_path_factory):
    from wheelset.fmu.native.build import NativeOptions, build_native_fmu

    path, check = build_native_fmu(rolling, tmp_path_factory.mktemp("rolling") /
                                   "ru1sh_free_rolling.fmu", "rolling test",
                                   native=NativeOptions(platforms=("linux64",)))
    return path, check


def test_the_speed_table_is_in_log_speed_over_the_range(rolling_fmu):
    """The shipped table covers the one-signed range in log|omega| and meets 1e-12 over
    the build's 2001 speeds (a series in omega would need degrees far above the
    runtime's 40: docs/hunting.md, "The speed table"), and the compiled binary's steps
    meet twice that."""
    _, check = rolling_fmu
    assert check.table.logarithmic and (check.table.low, check.table.speed_max) == SPEED_RANGE
    assert check.worst_error <= check.tolerance and check.binary_error <= 2 * check.tolerance
    print(f"\ndegree {check.table.degree}, worst {check.worst_error:.1e}, binary "
          f"{check.binary_error:.1e}")


def pulse_run(fmu, rolling, omega: float, h: float, stop: float):
    from fmpy import simulate_fmu

    times = np.arange(int(round(stop / h)) + 1) * h
    signal = np.zeros(len(times), dtype=[("time", float), ("omega", float),
                                         ("F_left_wheel_y", float), ("F_right_wheel_z", float)])
    signal["time"], signal["omega"] = times, omega
    hann = np.where(times < 4e-3, np.sin(math.pi * times / 4e-3) ** 2, 0.0)
    signal["F_left_wheel_y"], signal["F_right_wheel_z"] = 1e4 * hann, -2e4 * hann
    result = simulate_fmu(str(fmu), stop_time=stop, step_size=h, output_interval=h,
                          input=signal, output=list(rolling.output_names))
    return times, signal, result


def test_rolling_fmu_pulse_response(rolling_fmu, rolling, full, desc):
    """Issue check: the native FMU alone in fmpy, force pulses on a wheel at the file's
    speed (held over each step: the exact zero-order-hold step on both sides).

    - Every output equals the exact steps written out here (``expm`` of the augmented
      matrix of ``A(omega)`` with its ``1/omega`` term, ``C(omega)``) to 1e-9 of its
      peak (the table's 1e-12 a step over 300 steps of a growing response).
    - The contact loads equal the law (:func:`track.rolling_contact_force`) of the
      FMU's own motion outputs to 1e-12: the signs and units of the loads.
    - The contact points' motion equals the full finite-element wheelset's (spin held)
      to 1e-4 of its peak (the reduction's truncation)."""
    omega, h, stop = desc.omega, 1e-4, 0.03
    times, signal, result = pulse_run(rolling_fmu[0], rolling, omega, h, stop)
    n, m = rolling.n_states, rolling.n_inputs
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = rolling.A(omega) * h, rolling.B * h
    E = sla.expm(big)
    C = rolling.C + rolling.C_inverse / omega
    x, u = np.zeros(n), np.zeros(m)
    steps = [C @ x]
    for k in range(len(times) - 1):
        u[:] = 0.0
        for name in ("F_left_wheel_y", "F_right_wheel_z"):
            u[rolling.input_index(name)] = signal[name][k]
        x = E[:n, :n] @ x + E[:n, n:] @ u
        steps.append(C @ x + rolling.D @ u)
    steps = np.array(steps)
    worst = max(np.abs(result[name] - steps[:, j]).max() / np.abs(steps[:, j]).max()
                for j, name in enumerate(rolling.output_names))
    assert worst < 1e-9
    for wheel, p in desc.contacts.items():
        z = np.column_stack([result[n_] for n_ in track.rolling_law_ports(wheel)])
        law = np.array([track.rolling_contact_force(p, omega, *row) for row in z])
        for j, name in enumerate(track.rolling_outputs(wheel)):
            assert np.abs(result[name] - law[:, j]).max() < 1e-12 * np.abs(law[:, j]).max()
    # the full model, spin held, the same held forces
    built, T = full.system, full.basis
    A = full.state_matrix(omega)
    points = coupled.interface_points(desc.model, built.matrices)
    k = T.shape[1]
    M = T.T @ (built.matrices.M @ T)
    forces = {"F_left_wheel_y": points.contact["left_wheel"][1],
              "F_right_wheel_z": points.contact["right_wheel"][2]}
    Bf = np.column_stack([np.concatenate([np.zeros(k), np.linalg.solve(M, T.T @ s)])
                          for s in forces.values()])
    nf = 2 * k
    big = np.zeros((nf + 2, nf + 2))
    big[:nf, :nf], big[:nf, nf:] = A * h, Bf * h
    E = sla.expm(big)
    x = np.zeros(nf)
    history = [x]
    for k_ in range(len(times) - 1):
        x = E[:nf, :nf] @ x + E[:nf, nf:] @ np.array([signal[f][k_] for f in forces])
        history.append(x)
    history = np.array(history)
    worst = 0.0
    for wheel in desc.contacts:
        for axis, row in (("y", 1), ("z", 2)):
            s = points.contact[wheel][row] @ T
            for kind, part in (("d", slice(0, k)), ("v", slice(k, nf))):
                ref = history[:, part] @ s
                got = result[f"{kind}_{wheel}_{axis}"]
                error = np.abs(got - ref).max() / np.abs(ref).max()
                print(f"{kind}_{wheel}_{axis}: {error:.1e} of the full model")
                worst = max(worst, error)
    assert worst < 1e-4


@pytest.mark.parametrize("omega", [-5.0, -10.0 * (1 - 1e-6), 0.0, 100.0, -800.0],
                         ids=["below-minimum", "just-below", "standstill", "reverse",
                              "above-top"])
def test_rolling_fmu_refuses_a_speed_outside_its_range(rolling_fmu, tmp_path, omega):
    """Issue check: below the minimum travel speed (and at standstill, in reverse, above
    the top) ``fmi2SetReal`` of omega returns fmi2Error, the state stays, and the log
    names the value and the range; the start value is the file's speed, inside."""
    import xml.etree.ElementTree as ET
    import zipfile

    from fmu_helpers import run_scenario

    fmu = rolling_fmu[0]
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    real = next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == "omega"
                ).find("Real")
    assert (float(real.get("min")), float(real.get("max"))) == SPEED_RANGE
    assert float(real.get("start")) == -277.26
    r = run_scenario(dict(scenario="set_status", fmu=str(fmu), h=1e-4, bad={"omega": omega},
                          inputs={"omega": -100.0, "F_left_wheel_z": -1e4}), tmp_path)
    assert r["status"].startswith("refused")
    np.testing.assert_array_equal(r["after"], r["before"])
    assert np.abs(r["before"]).max() > 0
    text = (f"omega = {omega:.10g} rad/s is outside the speed range [-700, -10] rad/s of "
            "the wheelset rolling on its contacts")
    assert any(m.startswith("3|") and text in m for m in r["log"]), r["log"]


def test_rolling_fmu_directional_derivatives_carry_the_inverse_terms(rolling_fmu, rolling,
                                                                     tmp_path):
    """Model Exchange: ``fmi2GetDirectionalDerivative`` is ``[A(omega) | B | A1 x -
    A_inverse x / omega^2]`` for the derivatives and ``[C(omega) | D | -C_inverse x /
    omega^2]`` for the outputs, from the model in numpy (1e-13 of each row's largest:
    the sums' round-off), and the FMU's own central differences agree to 1e-7 (in omega
    a step of 1e-3 rad/s at 300 rad/s: a truncation of (1e-3/300)^2)."""
    from fmu_helpers import run_scenario

    r, speed = rolling, -300.0
    n, m = r.n_states, r.n_inputs
    x = 1e-6 * np.arange(1, n + 1) / n * np.where(np.arange(n) % 2, -1.0, 1.0)
    values = {"omega": speed, "F_left_wheel_y": 1e3, "T_right_wheel": -50.0,
              **{f"x[{i + 1}]": float(v) for i, v in enumerate(x)}}
    seed = np.linspace(-1.0, 1.0, n + m + 1).tolist()
    got = run_scenario(dict(scenario="jacobian", fmu=str(rolling_fmu[0]), values=values,
                            seed=seed, relative_step=1e-3,
                            absolute_step=dict(state=1e-9, input=1.0, omega=1e-3)), tmp_path)
    columns = np.r_[np.arange(n), n + 1 + np.arange(m), n]  # states, forces, omega
    exact = got["exact"][:, columns]
    by_speed = np.concatenate([r.A1 @ x - r.A_inverse @ x / speed ** 2,
                               -r.C_inverse @ x / speed ** 2])
    expected = np.block([[r.A(speed), r.B], [r.C_at(speed), r.D]])
    expected = np.hstack([expected, by_speed[:, None]])
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(np.abs(exact - expected) <= 1e-13 * scale + 1e-300)
    differences = got["differences"][:, columns]
    assert np.all(np.abs(differences - expected) <= 1e-7 * scale)


def test_the_pythonfmu_backend_refuses_the_rolling_model(rolling, tmp_path):
    """Its slave steps ``A0 + omega A1``: it would drop the creep forces' ``1/omega``."""
    from wheelset.fmu import FmuBuildError
    from wheelset.fmu.pythonfmu_backend import build_fmu

    with pytest.raises(FmuBuildError, match="terms in 1/omega"):
        build_fmu(rolling, tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


# ------------------------------------------------------------------ build_fmu.py

def test_build_fmu_builds_and_validates_the_rolling_fmu(tmp_path):
    """``build_fmu.py --supports free --contact rolling``: the FMU of the wheelset
    rolling on the contacts of ``systems/hunting.toml`` from 5 m/s, its table in
    log|omega|, validated in the time domain against the full finite-element wheelset
    rolling on the same contacts with its spin held (every excited mode below half the
    band at three speeds, overdamped creep modes included: measured within 3e-6 of
    frequency and decay rate); the FMU, its model file and its report written."""
    from terminal import redirected

    target = tmp_path / "ru1sh_free_rolling.fmu"
    done = redirected(["build_fmu.py", "--supports", "free", "--contact", "rolling",
                       "-o", str(target)], ROOT, timeout=900)
    out = done.stdout
    assert done.returncode == 0, out + done.stderr
    assert "validation passed: every target met" in out
    assert "in log|omega| over -700 <= omega <= -10.4493 rad/s" in out
    assert "model identifier WheelsetRu1shFreeRolling" in out
    assert "forward travel from 5 m/s" in out
    assert target.exists() and (tmp_path / "ru1sh_free_rolling_fmu_model.npz").exists()
    rows = [line for line in out.splitlines() if line.startswith("| -")]
    assert len(rows) >= 15 and all(row.rstrip().endswith("| pass |") for row in rows)
    assert any("| 0.0000 |" in row for row in rows)  # an overdamped creep mode checked


@pytest.mark.parametrize("argv, message", [
    (["--supports", "free", "--contact", "rolling", "--system", "systems/closed_loop.toml"],
     "needs the rolling contact"),
    (["--supports", "free", "--contact", "rolling", "--min-speed", "0"],
     "--min-speed: expected a positive travel speed"),
    (["--supports", "free", "--contact", "rolling", "--min-speed", "400"],
     "min speed 400.0 m/s: expected above 0 and below the top speed"),
    (["--supports", "free", "--contact", "rolling", "--backend", "pythonfmu"],
     "only the native backend")])
def test_build_fmu_rolling_refusals(argv, message, tmp_path):
    """What ``--contact rolling`` cannot build is refused with exit status 2 and no
    FMU: a system file of the spring contact, a minimum speed that is not positive or
    not below the top speed, the pythonfmu backend."""
    from terminal import redirected

    done = redirected(["build_fmu.py", *argv, "-o", str(tmp_path / "x.fmu")], ROOT)
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr, done.stderr
    assert not (tmp_path / "x.fmu").exists()


def test_a_table_at_another_step_is_held_to_the_exact_steps_accuracy(rolling_fmu, rolling,
                                                                     tmp_path):
    """At 1e-3 s no table meets 1e-12: the exact step itself is known only to about that
    with the 1.5e9 N/m contact inside (:func:`wheelset.fmu.options.reference_accuracy`).
    The runtime holds the table it fits to REFERENCE_MARGIN times that accuracy, as the
    build does, and logs the tolerance; its steps over a run at a new speed each step
    (a run-up: the table summed into the state) equal the exact steps to 1e-9 of each
    output's peak (200 steps of a growing response)."""
    from fmu_helpers import run_scenario

    from wheelset.fmu.options import REFERENCE_MARGIN, reference_accuracy

    h, steps = 1e-3, 200
    accuracy = reference_accuracy(rolling, h)
    assert REFERENCE_MARGIN * accuracy > 1e-12  # the case: the raised tolerance
    t = np.arange(steps + 1) * h
    speeds = np.linspace(-250.0, -300.0, steps + 1)
    signal = {"time": t.tolist(), "omega": speeds.tolist(),
              "F_left_wheel_y": (1e3 * np.sin(2 * np.pi * 7.0 * t)).tolist()}
    r = run_scenario(dict(scenario="simulate", fmu=str(rolling_fmu[0]), stop_time=steps * h,
                          output_interval=h, input=signal), tmp_path)
    fitted = [m for m in r.get("log", []) if f"speed table for h = {h!r}" in m]
    assert fitted and "tolerance" in fitted[0], r.get("log", [])[-10:]
    x = np.zeros(rolling.n_states)
    expected = [rolling.C_at(speeds[0]) @ x]
    u = np.zeros(rolling.n_inputs)
    for k in range(steps):
        u[rolling.input_index("F_left_wheel_y")] = signal["F_left_wheel_y"][k]
        Ad, Bd = rolling.discretize(speeds[k], h)
        x = Ad @ x + Bd @ u
        # fmpy reads the outputs after the step, the speed still the step's
        expected.append(rolling.C_at(speeds[k]) @ x + rolling.D @ u)
    expected = np.array(expected)
    got = np.column_stack([r[n] for n in rolling.output_names])
    scale = np.abs(expected).max(axis=0)
    used = scale > 0
    assert np.all(np.abs(got - expected)[:, used] <= 1e-9 * scale[used])
