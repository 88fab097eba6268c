"""Closed-form results: beams, torsion, axial rod, gyroscopic disk; observed mesh rates.

The shaft element carries rotary inertia (a Rayleigh beam).  The simply supported
beam is compared with the exact Rayleigh-beam frequencies; the free-free beam, which has
no closed-form Rayleigh solution, with the Euler-Bernoulli frequencies corrected for
rotary inertia by the Rayleigh quotient of the Euler-Bernoulli mode shape (exact to first
order in (r*beta)^2; the remainder is ~1e-9 for the slender beam used).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import (STEEL, disk, model_modes, observed_rate, of_kind, pair_frequencies,
                      pin, rigid_count, shaft_model, spectral_radius)

E, G, RHO = STEEL["youngs_modulus"], STEEL["shear_modulus"], STEEL["density"]
MESHES = (4, 8, 16, 32)


def section(diameter):
    area, second_moment = np.pi * diameter**2 / 4, np.pi * diameter**4 / 64
    return area, second_moment


def rayleigh_beam(beta, diameter, shape_ratio=None):
    """omega of a beam of wavenumber beta [1/m]; ``shape_ratio`` = int(phi'^2)/int(phi^2)
    of the mode shape (beta^2 for a sine)."""
    area, second_moment = section(diameter)
    ratio = beta**2 if shape_ratio is None else shape_ratio
    return np.sqrt(E * second_moment * beta**4
                   / (RHO * area * (1.0 + second_moment / area * ratio)))


# ------------------------------------------------------------------ simply supported

SS_LENGTH, SS_DIAMETER = 1.0, 0.02  # r/L = 0.005: rotary inertia 1e-4 .. 1e-3 of omega


@pytest.fixture(scope="module")
def simply_supported():
    """Relative frequency errors of modes 1..3 against the exact Rayleigh beam, per mesh."""
    n = np.arange(1, 4)
    exact = rayleigh_beam(n * np.pi / SS_LENGTH, SS_DIAMETER)
    errors = []
    for elements in MESHES:
        model = shaft_model(SS_LENGTH, SS_DIAMETER, elements,
                            bearings=[pin("left", 0.0), pin("right", SS_LENGTH)])
        mode_set = model_modes(model, count=10)
        assert rigid_count(mode_set) == 2  # axial translation and spin are free
        errors.append(pair_frequencies(mode_set, spectral_radius(model))[:3] / exact - 1.0)
    return np.array(errors)


def test_simply_supported_beam_converges_to_the_rayleigh_beam(simply_supported):
    # The cubic element's leading error (k*h)^4/1440 is 5.2e-6 for mode 3 on 32 elements.
    assert np.abs(simply_supported[-1]).max() < 1e-5
    assert np.all(simply_supported > 0), "a conforming element is too stiff, never soft"


@pytest.mark.parametrize("mode", [0, 1, 2], ids=["mode1", "mode2", "mode3"])
def test_simply_supported_beam_frequency_error_is_fourth_order(simply_supported, mode):
    # The fit over 4..32 elements carries the h^6 term (mode 3: k*h = 2.4 on four
    # elements): measured 3.93 to 3.99, far from the neighbouring orders 2 and 6.
    assert observed_rate(MESHES, simply_supported[:, mode]) == pytest.approx(4.0, abs=0.15)


def test_the_element_is_a_rayleigh_beam_not_an_euler_bernoulli_one():
    """The finest mesh is far closer to the Rayleigh frequency than to beta_n*L = n*pi
    of Euler-Bernoulli, whose (r*beta)^2/2 rotary-inertia gap it resolves."""
    model = shaft_model(SS_LENGTH, SS_DIAMETER, MESHES[-1],
                        bearings=[pin("left", 0.0), pin("right", SS_LENGTH)])
    got = pair_frequencies(model_modes(model, count=8), spectral_radius(model))[:3]
    beta = np.arange(1, 4) * np.pi / SS_LENGTH
    area, second_moment = section(SS_DIAMETER)
    euler_bernoulli = np.sqrt(E * second_moment / (RHO * area)) * beta**2
    gap = euler_bernoulli / rayleigh_beam(beta, SS_DIAMETER) - 1.0
    # The first term of sqrt(1 + (r*beta)^2) - 1; the next, relative (r*beta)^2/4, is
    # 5.5e-4 for mode 3.
    np.testing.assert_allclose(gap, (beta * SS_DIAMETER / 4) ** 2 / 2, rtol=1e-3)
    # The mesh's own error (below 5.2e-6) is under 0.5 % of the gap (1.2e-4 .. 1.1e-3).
    assert np.all(np.abs(got / euler_bernoulli - 1.0) > 0.9 * gap)


# ------------------------------------------------------------------------ free-free

FF_LENGTH, FF_DIAMETER = 1.0, 0.005
FF_MESHES = (8, 16, 32)  # four elements are not yet asymptotic for the third mode


def free_free_beta(n: int) -> float:
    """Root of cos(x)*cosh(x) = 1 near (n + 1/2)*pi: 4.7300, 7.8532, 10.9956 ..."""
    return brentq(lambda x: np.cos(x) * np.cosh(x) - 1.0, (n + 0.5) * np.pi - 0.5,
                  (n + 0.5) * np.pi + 0.5) / FF_LENGTH


def free_free_omega(n: int) -> float:
    beta = free_free_beta(n)
    x, w = np.polynomial.legendre.leggauss(60)
    x, w = (x + 1) * FF_LENGTH / 2, w * FF_LENGTH / 2
    bl = beta * FF_LENGTH
    s = (np.cosh(bl) - np.cos(bl)) / (np.sinh(bl) - np.sin(bl))
    phi = np.cosh(beta * x) + np.cos(beta * x) - s * (np.sinh(beta * x) + np.sin(beta * x))
    slope = beta * (np.sinh(beta * x) - np.sin(beta * x)
                    - s * (np.cosh(beta * x) + np.cos(beta * x)))
    return rayleigh_beam(beta, FF_DIAMETER, np.sum(w * slope**2) / np.sum(w * phi**2))


def test_free_free_roots():
    # The reference roots are given to 7 decimals.
    np.testing.assert_allclose([free_free_beta(n) * FF_LENGTH for n in (1, 2, 3)],
                               [4.7300408, 7.8532046, 10.9956078], atol=1e-7)


@pytest.fixture(scope="module")
def free_free():
    exact = np.array([free_free_omega(n) for n in (1, 2, 3)])
    errors = []
    for elements in FF_MESHES:
        model = shaft_model(FF_LENGTH, FF_DIAMETER, elements)
        mode_set = model_modes(model, count=14)
        assert rigid_count(mode_set) == 6
        assert mode_set.kinds[:6] == ("rigid",) * 6
        errors.append(pair_frequencies(mode_set, spectral_radius(model))[:3] / exact - 1.0)
    return np.array(errors)


def test_free_free_beam_has_the_closed_form_frequencies(free_free):
    # (k*h)^4/1440 again: 9.7e-6 for mode 3 on 32 elements (the Rayleigh quotient's
    # remainder, 1e-9, is far below).
    assert np.abs(free_free[-1]).max() < 2e-5
    assert np.all(free_free > 0)


@pytest.mark.parametrize("mode", [0, 1, 2], ids=["mode1", "mode2", "mode3"])
def test_free_free_beam_frequency_error_is_fourth_order(free_free, mode):
    # The h^6 term again, from the 8-element mesh: measured 3.89 to 3.97.
    assert observed_rate(FF_MESHES, free_free[:, mode]) == pytest.approx(4.0, abs=0.15)


# ------------------------------------------------------------------------- torsion

def test_torsion_of_two_disks_on_a_massless_shaft():
    """omega^2 = k_t*(1/I1 + 1/I2), k_t = G*Jp/L; the shaft's density is 1e-7 of steel's."""
    length, diameter, I1, I2 = 1.0, 0.05, 2.0, 3.0
    wheels = [disk("a", 0.0, 50.0, I1, 1.0), disk("b", length, 50.0, I2, 1.0)]
    model = shaft_model(length, diameter, 4, density=RHO * 1e-7, disks=wheels)
    mode_set = model_modes(model, count=20)
    k_t = G * 2 * section(diameter)[1] / length
    torsion = of_kind(mode_set, "torsional")
    # The shaft's polar inertia (2.4e-10 of the lighter disk's) lowers omega by less than
    # that.  Round-off: eps*rho, rho = 1.8e8 1/s from the nearly massless shaft's nodes, is
    # 2e-10 of omega (the old 1e-9 was 5 of it: BLAS kernels differ by 0.4); 100 of it.
    round_off = 100 * np.finfo(float).eps * spectral_radius(model)
    omega = np.sqrt(k_t * (1 / I1 + 1 / I2))
    assert torsion[0].imag == pytest.approx(omega, rel=2.4e-10 + round_off / omega)
    assert torsion[0].real == 0.0 or abs(torsion[0].real) < round_off  # undamped
    assert rigid_count(mode_set) == 6


# ------------------------------------------------------------------------- axial rod

def test_axial_rod_on_an_end_spring_converges_at_second_order():
    """Rod, spring k at x = 0, free at x = L: kappa*L*tan(kappa*L) = k*L/(E*A),
    omega = kappa*c.  Linear axial elements: frequency error O(h^2)."""
    length, diameter = 1.0, 0.05
    area = section(diameter)[0]
    spring_ratio = 1.0  # k*L/(E*A): the spring is as stiff as the rod
    spring = {"name": "spring", "position": 0.0, "radial_stiffness": 0.0,
              "axial_stiffness": spring_ratio * E * area / length}
    roots = [brentq(lambda x: x * np.tan(x) - spring_ratio, (n - 1) * np.pi + 1e-9,
                    (n - 0.5) * np.pi - 1e-9) for n in (1, 2)]
    exact = np.array(roots) / length * np.sqrt(E / RHO)
    errors = []
    for elements in MESHES:
        mode_set = model_modes(shaft_model(length, diameter, elements, bearings=[spring]),
                               count=30)
        assert rigid_count(mode_set) == 5  # the spring restrains only u
        errors.append(of_kind(mode_set, "axial")[:2].imag / exact - 1.0)
    errors = np.array(errors)
    # The linear element's leading error (kappa*h)^2/24 is 4.8e-4 for mode 2 on 32
    # elements; the rates, with the h^4 term, measured 2.001 and 2.007.
    assert np.abs(errors[-1]).max() < 1e-3
    for mode in (0, 1):
        assert observed_rate(MESHES, errors[:, mode]) == pytest.approx(2.0, abs=0.05)


def test_mass_on_an_axial_spring():
    """A disk on a massless rod held by an axial bearing: springs in series."""
    length, diameter, mass, k_bearing = 1.0, 0.05, 100.0, 1e8
    spring = {"name": "spring", "position": 0.0, "radial_stiffness": 0.0,
              "axial_stiffness": k_bearing}
    model = shaft_model(length, diameter, 2, density=RHO * 1e-7,
                        disks=[disk("mass", length, mass, 1.0, 1.0)], bearings=[spring])
    k_rod = E * section(diameter)[0] / length
    axial = of_kind(model_modes(model, count=12), "axial")
    expected = np.sqrt(1.0 / (1.0 / k_bearing + 1.0 / k_rod) / mass)
    # The rod's mass (1.5e-8 of the disk's) lowers omega by at most half that (measured
    # 6.3e-9); round-off, 100 eps*rho/omega, is 2.3e-9.
    assert axial[0].imag == pytest.approx(expected, rel=2e-8)


# -------------------------------------------------------------- gyroscopic rigid disk

GYRO = {"length": 1.0, "diameter": 0.05, "mass": 20.0, "polar": 0.4, "diametral": 0.2,
        "bearing": 1e8}


@pytest.fixture(scope="module")
def disk_on_shaft():
    """A thin disk at the middle of a massless, symmetric shaft on two equal springs:
    translation and tilt decouple."""
    g = GYRO
    return shaft_model(g["length"], g["diameter"], 2, density=RHO * 1e-7,
                       disks=[disk("disk", g["length"] / 2, g["mass"], g["polar"],
                                   g["diametral"])],
                       bearings=[pin("a", 0.0, radial_stiffness=g["bearing"]),
                                 pin("b", g["length"], radial_stiffness=g["bearing"])])


@pytest.mark.parametrize("speed", [0.0, 500.0, 2000.0, 6000.0],
                         ids=["W=0", "W=500", "W=2000", "W=6000"])
def test_gyroscopic_split_of_a_rigid_disk(disk_on_shaft, speed):
    """Tilt: I*w^2 -+ I0*W*w - k_tilt = 0 (forward +, backward -); translation:
    w^2 = k_trans/m at every speed.  Stiffnesses of the simply supported shaft in series
    with the end springs: k_trans = 1/(L^3/(48EJ) + 1/(2k)), k_tilt = 1/(L/(12EJ) +
    2/(L^2 k))."""
    g = GYRO
    L, ej, k = g["length"], E * section(g["diameter"])[1], g["bearing"]
    k_trans = 1.0 / (L**3 / (48 * ej) + 1.0 / (2 * k))
    k_tilt = 1.0 / (L / (12 * ej) + 2.0 / (L**2 * k))
    I0, I = g["polar"], g["diametral"]
    root = np.sqrt((I0 * speed) ** 2 + 4 * I * k_tilt)
    translation = np.sqrt(k_trans / g["mass"])
    expected = {"forward": sorted([translation, (I0 * speed + root) / (2 * I)]),
                "backward": sorted([translation, (-I0 * speed + root) / (2 * I)])}
    mode_set = model_modes(disk_on_shaft, speed=speed, count=6)
    assert rigid_count(mode_set) == 2
    # The shaft's mass, 7.7e-8 of the disk's, lowers a frequency by at most half that
    # (measured 3.8e-8); round-off, eps*rho/omega, is 3e-11.
    for kind, omegas in expected.items():
        np.testing.assert_allclose(np.sort(of_kind(mode_set, kind).imag), omegas, rtol=1e-7)
