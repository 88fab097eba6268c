"""The monolithic closed loop (wheelset.vehicle.coupled), the rail and force laws
(wheelset.vehicle.track) and the co-simulation's implied discrete-time system (wheelset.vehicle.cosim),
without FMUs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal as signal

from wheelset.vehicle import coupled, cosim, track
from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.eigen import match_eigenvalues
from wheelset.vehicle.coupling_study import delay_limit, single_mass_radius, single_mass_stable_step

CONTACT = track.ContactParameters()
SUSPENSION = track.SuspensionParameters()


def loop_of(model, omega=0.0, contact=CONTACT, suspension=SUSPENSION) -> coupled.Loop:
    wheels = [d for d in model.disks if d.is_wheel]
    return coupled.Loop(
        {d.name: dataclasses.replace(contact, rolling_radius=d.rolling_radius) for d in wheels},
        {b.name: suspension for b in model.bearings}, omega)


@pytest.fixture(scope="module")
def coarse(coarse_default_model):
    return coarse_default_model


# ----------------------------------------------------------------- free and ground

@pytest.mark.parametrize("speed", [0.0, 300.0, -700.0], ids=["rest", "300", "-700"])
def test_free_plus_bearing_springs_is_the_ground_model(default_model, speed):
    """Issue item 3: the free full model with springs of the bearing stiffness from the
    journals to a fixed frame is exactly the ground model."""
    ground = assemble(default_model)
    free = coupled.free_matrices(default_model)
    K, C = coupled.bearing_springs(default_model, free)
    assert abs(free.K + K - ground.K).max() == 0.0
    assert abs(free.C_bearing + C - ground.C_bearing).max() == 0.0
    spec = damping_spec(default_model)
    g = system_at(ground, speed, spec)
    f = system_at(dataclasses.replace(free, K=free.K + K, C_bearing=free.C_bearing + C),
                  speed, spec)
    for name in ("M", "C", "K"):
        assert abs(getattr(g, name) - getattr(f, name)).max() == 0.0, name


def test_free_wheelset_has_five_rigid_body_modes(coarse):
    """Free: three translations and two tilts (the spin is taken out) have zero
    eigenvalues; every elastic mode is damped."""
    lam = coupled.free_wheelset(coarse, 0.0).eigenvalues()
    scale = np.abs(lam).max()
    # The Jordan pairs of zeros split to +-sqrt(round-off): 7e-11 of the spectral radius
    # at most (measured); the slowest elastic mode is at 1.0e-6 of it.
    assert np.sum(np.abs(lam) < 1e-7 * scale) == 10  # five double zeros
    assert np.all(lam[np.abs(lam) >= 1e-7 * scale].real < 0)


# ----------------------------------------------------------------- monolithic loop

def second_order_loop(model, loop):
    """The closed loop assembled as M, C, K directly (contact and suspension springs
    added to the matrices), a path independent of close_loop's feedback algebra."""
    free = coupled.free_matrices(model)
    system = system_at(free, loop.omega, damping_spec(model))
    M, C, K = (X.toarray() for X in (system.M, system.C, system.K))
    points = coupled.interface_points(model, free)
    for wheel, params in loop.contacts.items():
        s = points.contact[wheel]
        K += s.T @ np.diag([0.0, params.lateral_stiffness, params.vertical_stiffness]) @ s
        C += s.T @ np.diag([0.0, params.lateral_damping, params.vertical_damping]) @ s
    for bearing, params in loop.suspensions.items():
        s = points.journal[bearing]
        K += s.T @ np.diag([params.stiffness_x, params.stiffness_y, params.stiffness_z]) @ s
        C += s.T @ np.diag([params.damping_x, params.damping_y, params.damping_z]) @ s
    return M, C, K


@pytest.mark.parametrize("omega", [0.0, -700.0], ids=["rest", "speed.max"])
def test_closed_loop_eigenvalues_equal_the_assembled_pencil(coarse, omega):
    loop = loop_of(coarse, omega)
    lam = coupled.close_loop(coupled.free_wheelset(coarse, omega), loop).eigenvalues()
    M, C, K = second_order_loop(coarse, loop)
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    full = np.linalg.eigvals(A)
    # Two dense solutions of differently formed 264-state matrices: up to n*eps*rho apart
    # (rho = 3.9e8 1/s); measured 42 eps*rho for the slowest mode, 127 1/s, where the old
    # 1e-7 relative allowed 150.  Both halves of the plane: round-off turns some double
    # real roots of the cluster near -1/b into pairs of +-1e-10j, on some BLAS builds.
    round_off = len(A) * np.finfo(float).eps * np.abs(full).max()
    # the full pencil keeps the free spin (a double zero) that the loop takes out
    full = full[np.abs(full) > 1.0]  # the loop's slowest mode is near 100 1/s
    low, ref = lam[np.abs(lam) < 2e4], full[np.abs(full) < 2e4]
    assert len(low) == len(ref)
    # matched one to one (sorting can pair the members of a near-double root crosswise)
    np.testing.assert_allclose(low[match_eigenvalues(ref, low)], ref, rtol=0, atol=round_off)


def test_static_equilibrium_and_rigid_estimate(coarse):
    """A rail raised by delta under both wheels (static gain of the loop): the free
    wheelset is in equilibrium (contact forces on it and box forces on it sum to zero),
    and it rises by about delta*k_c/(k_c + k_s) (rigid estimate; the axle's bending under
    the suspension force is below 1 %)."""
    loop = loop_of(coarse)
    closed = coupled.close_loop(coupled.free_wheelset(coarse, 0.0), loop).system
    u = np.zeros(len(closed.input_names))
    delta = 1e-3
    for wheel in loop.contacts:
        u[closed.input_names.index(f"{wheel}.r_z")] = delta
    y = closed.D @ u - closed.C @ np.linalg.solve(closed.A, closed.B @ u)
    out = dict(zip(closed.output_names, y))
    contact = sum(out[f"{w}.F_z"] for w in loop.contacts)
    box = sum(out[f"{b}.F_z"] for b in loop.suspensions)
    assert contact > 0 and box < 0  # the rail pushes the wheels up, the boxes hold down
    # each contact force is k_c (delta - d) with delta - d ~ 1e-3 delta: round-off of
    # d is amplified a thousandfold
    assert abs(contact + box) <= 1e-6 * abs(contact)
    kc, ks = CONTACT.vertical_stiffness, SUSPENSION.stiffness_z
    rigid = delta * kc / (kc + ks)
    for b in loop.suspensions:
        assert out[f"d_{b}_z"] == pytest.approx(rigid, rel=1e-2)  # the bending: 2.9e-3
        assert out[f"{b}.F_z"] == pytest.approx(-ks * out[f"d_{b}_z"], rel=1e-12)  # 1 flop


def test_exact_response_matches_an_independent_integration(coarse):
    """The exact response (particular solutions + exact homogeneous steps) against
    scipy.signal.lsim (linear interpolation of the input between samples, second order
    in the sample interval) on a rail with harmonics and pulses and a bogie frame with
    pulses (written out here)."""
    contact = dataclasses.replace(CONTACT, spectrum_vertical=4.032e-7,
                                  spectrum_lateral=2.119e-7, harmonics=8,
                                  wavelength_min=1.0, wavelength_max=20.0,
                                  harmonic_vertical=2e-5, harmonic_wavelength=3.0,
                                  pulse_vertical=1e-5, pulse_lateral=-4e-6,
                                  pulse_duration=2e-3)
    suspension = dataclasses.replace(SUSPENSION, pulse_x=2e-4, pulse_z=-1e-4,
                                     pulse_duration=1e-3)
    loop = loop_of(coarse, -300.0, contact, suspension)
    closed = coupled.close_loop(coupled.free_wheelset(coarse, loop.omega), loop)
    dt = 2e-6
    t = np.arange(0, 4001) * dt
    y = coupled.response(closed, t)
    _, u = coupled.states(closed, t)
    s = closed.system
    # the same rail, sampled independently from wheelset.vehicle.track
    rail = np.zeros_like(u)
    for j, params in enumerate(loop.contacts.values()):
        r, _ = track.contact_rail(params)
        V = track.travel_speed(loop.omega, params.rolling_radius)
        rail[:, 4 * j:4 * j + 2] = r.position(t, V * t)
        rail[:, 4 * j + 2:4 * j + 4] = r.rate(t, V * t, V)
    first = 4 * len(loop.contacts)
    for j, params in enumerate(loop.suspensions.values()):
        w = math.pi / params.pulse_duration
        inside = t <= params.pulse_duration
        for i, height in enumerate((params.pulse_x, params.pulse_y, params.pulse_z)):
            rail[:, first + 6 * j + i] = np.where(inside, height * np.sin(w * t) ** 2, 0)
            rail[:, first + 6 * j + 3 + i] = np.where(inside, height * w * np.sin(2 * w * t), 0)
    # The same formulas evaluated apart: measured 1.1 eps of the peak.
    np.testing.assert_allclose(u, rail, atol=1e-12 * np.abs(rail).max())
    _, y_lsim, _ = signal.lsim((s.A, s.B, s.C, s.D), rail, t, interp=True)
    peak = np.abs(y).max(axis=0)
    rows = peak > 0
    err = np.abs(y_lsim - y)[:, rows].max(axis=0) / peak[rows]
    # lsim's interpolation error, second order in dt: measured 1.2e-5 (2.9e-6 at dt/2).
    assert err.max() < 1e-4


# ----------------------------------------------------------------- the rail

def test_random_profile_variance_is_the_spectrum_integral():
    """sum a_i^2 / 2 (the profile's variance) equals the integral of the one-sided ORE
    B 176 spectrum over the band, in closed form."""
    A, lmin, lmax = 4.032e-7, 1.0, 30.0
    profile = track.random_profile(A, (lmin, lmax), 2048, seed=5)
    variance = 0.5 * np.sum(np.square(profile.amplitudes))
    wc, wr = track.OMEGA_C, track.OMEGA_R

    def primitive(w):
        return A * wc**2 / (wc**2 - wr**2) * (math.atan(w / wr) / wr - math.atan(w / wc) / wc)

    exact = primitive(2 * math.pi / lmin) - primitive(2 * math.pi / lmax)
    assert variance == pytest.approx(exact, rel=1e-4)  # midpoint rule: 2.5e-5
    coarse_profile = track.random_profile(A, (lmin, lmax), 64, seed=5)
    s = np.linspace(0.0, 20000.0, 200001)  # many periods of the longest wavelength
    sampled = np.var(coarse_profile.at(s))
    # The harmonics' cross terms average out over L = 20 km to about 1/(dk*L) = 5e-4 (dk =
    # 0.095 rad/m, the closest pair): measured 3e-5 (2.5e-4 at most over six seeds).
    assert sampled == pytest.approx(0.5 * np.sum(np.square(coarse_profile.amplitudes)),
                                    rel=2e-3)


def test_random_profile_is_seeded():
    a = track.random_profile(4e-7, (1.0, 30.0), 16, seed=3)
    assert a == track.random_profile(4e-7, (1.0, 30.0), 16, seed=3)
    assert a != track.random_profile(4e-7, (1.0, 30.0), 16, seed=4)


def test_rail_starts_at_zero_and_its_rate_is_the_derivative():
    params = dataclasses.replace(CONTACT, spectrum_vertical=4e-7, spectrum_lateral=2e-7,
                                 harmonic_lateral=1e-4, pulse_vertical=1e-5)
    rail, _ = track.contact_rail(params)
    V = 50.0
    t = np.linspace(0.0, 0.01, 20001)
    r = rail.position(t, V * t)
    assert np.abs(r[0]).max() < 1e-15  # differences of equal terms: an ulp of 1e-4 m
    rate = rail.rate(t, V * t, V)
    numeric = np.gradient(r, t, axis=0)
    inside = slice(2, -2)
    # central differences: second order, and first order at the kinks of the pulse ends
    assert np.abs(numeric[inside] - rate[inside]).max() <= 1e-3 * np.abs(rate).max()


@pytest.mark.parametrize("d, v, rail, rail_rate, expected", [
    ([0, 0, 0], [0, 0, 0], [0, 1e-6], [0, 0], [0, 0, 1e3]),       # rail up: wheel pushed up
    ([0, 0, 1e-6], [0, 0, 0], [0, 0], [0, 0], [0, 0, -1e3]),      # wheel down into the rail
    ([0, 2e-6, 0], [0, 0, 0], [0, 0], [0, 0], [0, -2e2, 0]),      # lateral spring
    ([0, 0, 0], [0, 0, 0.01], [0, 0], [0, 0], [0, 0, -1e3]),      # vertical damper
    ([0, 0, 0], [0, 0, 0], [0, 0], [0.01, 0], [0, 4e2, 0]),       # lateral rail rate
    ([1.0, 0, 0], [1.0, 0, 0], [0, 0], [0, 0], [0, 0, 0]),        # no longitudinal force
], ids=["rail-up", "wheel-down", "lateral", "damper", "rail-rate", "longitudinal"])
def test_contact_force_signs(d, v, rail, rail_rate, expected):
    law = track.SpringDamper((0.0, 1e8, 1e9), (0.0, 4e4, 1e5))
    # A few flops on forces of 1e3 N: round-off 1e-13 N.
    np.testing.assert_allclose(track.contact_force(law, d, v, rail, rail_rate), expected,
                               atol=1e-9)


def test_suspension_force_holds_the_axle_back():
    law = track.suspension_law(SUSPENSION)
    f = track.suspension_force(law, [1e-3, -1e-3, 2e-3], [0.0, 0.0, 0.1])
    # A few flops: some eps (the default rtol, 1e-7, is loose but cannot hide a sign).
    np.testing.assert_allclose(f, [-1e4, 5e3, -2.4e3 - 1e3], rtol=1e-14)
    # a frame moved with the journal carries it: no force
    f = track.suspension_force(law, [1e-3, -1e-3, 2e-3], [0.1, 0.0, 0.1],
                               [1e-3, -1e-3, 2e-3], [0.1, 0.0, 0.1])
    np.testing.assert_allclose(f, [0.0, 0.0, 0.0], atol=1e-12)  # differences of equal terms


def test_travel_speed_convention():
    """omega = -V/r: forward travel spins the wheelset negatively about axle x."""
    assert track.travel_speed(-100.0, 0.5) == 50.0


@pytest.mark.parametrize("kwargs, message", [
    (dict(amplitudes=(1.0,), wavenumbers=(), phases=()), "as many wavenumbers"),
    (dict(amplitudes=(math.nan,), wavenumbers=(1.0,), phases=(0.0,)), "finite"),
], ids=["lengths", "nan"])
def test_bad_profile(kwargs, message):
    with pytest.raises(ValueError, match=message):
        track.Profile(**kwargs)


@pytest.mark.parametrize("call, message", [
    (lambda: track.random_profile(4e-7, (30.0, 1.0), 8, 1), "shortest < longest"),
    (lambda: track.harmonic(1e-3, 0.0), "positive length"),
    (lambda: track.Pulse(1e-3, -1.0), "positive time"),
    (lambda: track.SpringDamper((1.0, -1.0, 0.0), (0, 0, 0)), "non-negative"),
], ids=["band", "wavelength", "pulse", "negative-spring"])
def test_bad_rail_and_laws(call, message):
    with pytest.raises(ValueError, match=message):
        call()


# ----------------------------------------------------------------- implied system

def test_implied_system_converges_to_the_loop_at_first_order(coarse):
    """The discrete-time system of explicit coupling against the exact closed loop of
    the same (finite-element) wheelset: the difference shrinks with the step at first
    order."""
    contact = dataclasses.replace(CONTACT, harmonic_vertical=1e-4, harmonic_lateral=5e-5,
                                  harmonic_wavelength=2.0)
    loop = loop_of(coarse, -300.0, contact)
    wheelset = coupled.free_wheelset(coarse, loop.omega)
    closed = coupled.close_loop(wheelset, loop)
    steps, errors = [4e-6, 2e-6, 1e-6], []
    T = 0.01
    for h in steps:
        n = int(round(T / h))
        t = np.arange(n + 1) * h
        y = coupled.response(closed, t)[1:]
        traj = cosim.simulate(wheelset, loop, h, n)
        k = wheelset.output_index("d_left_wheel_z")
        errors.append(np.abs(traj.outputs[:, k] - y[:, k]).max() / np.abs(y[:, k]).max())
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    # Measured 1.004: the second-order remainder is 0.4 % of the error at these steps.
    assert 0.9 < order < 1.1, (errors, order)


def test_single_mass_stability_limit():
    """One mass on a contact spring and damper, coupled with the loop's delay: undamped it
    is unstable at every step; damped, the limit is the first-order 2c/(3k), whatever
    the mass (omega*h small)."""
    k = 1e9
    for h in np.geomspace(1e-7, 1e-3, 9):
        assert single_mass_radius(k, 0.0, 400.0, h) > 1.0
    with pytest.raises(ValueError, match="unstable at every step"):
        single_mass_stable_step(k, 0.0, 400.0)
    for c in (2e4, 1e5):
        for m in (200.0, 400.0, 2000.0):
            h = single_mass_stable_step(k, c, m)
            # The first order's error grows as (omega*h)^2: 1.5 % at omega*h = 0.15 (c =
            # 1e5, m = 200; measured), 7e-5 at 0.009; the bisection's rtol is 1e-4.
            assert h == pytest.approx(delay_limit(k, c), rel=0.03), (c, m)
            assert single_mass_radius(k, c, m, 0.95 * h) < 1.0 < \
                single_mass_radius(k, c, m, 1.05 * h)
