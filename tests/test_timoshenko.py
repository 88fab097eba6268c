"""The Timoshenko shaft element: its classic closed-form matrices, Cowper's shear
coefficient, the simply supported Timoshenko beam with the observed mesh-convergence
rate, and the Euler-Bernoulli (Rayleigh) limit as the shear coefficient grows."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import (STEEL, model_modes, observed_rate, pair_frequencies, shaft_dict,
                      spectral_radius)
from test_elements import SECTIONS, V_PLANE, W_PLANE, T, block, rigid_motions
from wheelset.fe.assembly import assemble
from wheelset.fe.elements import PSI, V, shaft, timoshenko
from wheelset.fe.model import parse_model

E, G, RHO = STEEL["youngs_modulus"], STEEL["shear_modulus"], STEEL["density"]
NU = E / (2 * G) - 1
KAPPA = 0.8
LENGTH = 0.3
SECTION = shaft.CrossSection.circular(0.165, 0.026)


def timoshenko_data(*args, theory="timoshenko", shear_coefficient=None, **kwargs) -> dict:
    data = shaft_dict(*args, **kwargs)
    data["shaft"] = {"theory": theory}
    if shear_coefficient is not None:
        data["shaft"]["shear_coefficient"] = shear_coefficient
    return data


# ------------------------------------------------------------------ element matrices

def classic_stiffness(l, phi):
    """Przemieniecki's Timoshenko beam stiffness in (v1, psi1, v2, psi2), per E*J."""
    return np.array([[12, 6 * l, -12, 6 * l],
                     [6 * l, (4 + phi) * l * l, -6 * l, (2 - phi) * l * l],
                     [-12, -6 * l, 12, -6 * l],
                     [6 * l, (2 - phi) * l * l, -6 * l, (4 + phi) * l * l]]) / (l**3 * (1 + phi))


def classic_translational_mass(l, phi):
    """Nelson's translational mass, per rho*A."""
    a = 156 + 294 * phi + 140 * phi**2
    b = (22 + 38.5 * phi + 17.5 * phi**2) * l
    c = 54 + 126 * phi + 70 * phi**2
    d = (13 + 31.5 * phi + 17.5 * phi**2) * l
    e = (4 + 7 * phi + 3.5 * phi**2) * l * l
    f = (3 + 7 * phi + 3.5 * phi**2) * l * l
    return np.array([[a, b, c, -d], [b, e, d, -f], [c, d, a, -b], [-d, -f, -b, e]]
                    ) * l / (420 * (1 + phi) ** 2)


def classic_rotary_mass(l, phi):
    """Nelson's rotary-inertia mass, per rho*J."""
    a, b = 6 / 5, (1 / 10 - phi / 2) * l
    e = (2 / 15 + phi / 6 + phi**2 / 3) * l * l
    f = (-1 / 30 - phi / 6 + phi**2 / 6) * l * l
    return np.array([[a, b, -a, b], [b, e, -b, f], [-a, -b, a, -b], [b, f, -b, e]]
                    ) / (l * (1 + phi) ** 2)


@pytest.fixture(scope="module")
def element():
    phi = timoshenko.shear_parameter(LENGTH, SECTION, E, G, KAPPA)
    return {"phi": phi,
            "M": timoshenko.mass(LENGTH, SECTION, RHO, phi),
            "G": timoshenko.gyroscopic(LENGTH, SECTION, RHO, phi),
            "K": timoshenko.stiffness(LENGTH, SECTION, E, G, KAPPA)}


def test_shear_parameter():
    phi = timoshenko.shear_parameter(LENGTH, SECTION, E, G, KAPPA)
    expected = 12 * E * SECTION.second_moment / (KAPPA * G * SECTION.area * LENGTH**2)
    assert phi == pytest.approx(expected, rel=1e-15)  # the same few flops, maybe reordered


def test_bending_stiffness_is_the_classic_timoshenko_matrix(element):
    K, phi, ej = element["K"], element["phi"], E * SECTION.second_moment
    expected = ej * classic_stiffness(LENGTH, phi)
    # This and the next two tests: Gauss sums of shape-function products against closed
    # forms, some 100 eps apart at most (measured 4.5 eps); 1e-12 is 45 times that.
    np.testing.assert_allclose(block(K, V_PLANE), expected, rtol=1e-12)
    np.testing.assert_allclose(block(K, W_PLANE), T @ expected @ T, rtol=1e-12)


def test_mass_is_nelsons_translational_plus_rotary_mass(element):
    M, phi = element["M"], element["phi"]
    expected = (RHO * SECTION.area * classic_translational_mass(LENGTH, phi)
                + RHO * SECTION.second_moment * classic_rotary_mass(LENGTH, phi))
    # rtol as for K; no entry is zero (the least is 2e-3 of the largest): atol never acts.
    np.testing.assert_allclose(block(M, V_PLANE), expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(block(M, W_PLANE), T @ expected @ T, rtol=1e-12, atol=1e-15)


def test_gyroscopic_matrix_is_the_polar_rotary_mass_between_the_planes(element):
    expected = -RHO * SECTION.polar_moment * T @ classic_rotary_mass(LENGTH, element["phi"])
    # rtol as for K; no entry is zero (the least is 5e-3 of the largest): atol never acts.
    np.testing.assert_allclose(block(element["G"], W_PLANE, V_PLANE), expected, rtol=1e-12,
                               atol=1e-15)
    np.testing.assert_allclose(block(element["G"], V_PLANE, W_PLANE), -expected.T,
                               rtol=1e-12, atol=1e-15)


def test_axial_and_torsion_parts_are_the_euler_bernoulli_elements(element):
    eb_m, eb_k = shaft.mass(LENGTH, SECTION, RHO), shaft.stiffness(LENGTH, SECTION, E, G)
    rods = [0, 3, 6, 9]  # u and phi at both nodes
    # The same rod integrands: equal up to the order of summation (measured equal).
    np.testing.assert_allclose(block(element["M"], rods), block(eb_m, rods), rtol=1e-14)
    np.testing.assert_allclose(block(element["K"], rods), block(eb_k, rods), rtol=1e-14)


def test_without_shear_flexibility_the_element_is_the_euler_bernoulli_one():
    """Phi = 0: mass and gyroscopic matrices are exactly those of the Rayleigh beam."""
    # Two quadratures of the same polynomials: a few eps apart (measured 3.3 eps).
    np.testing.assert_allclose(timoshenko.mass(LENGTH, SECTION, RHO, 0.0),
                               shaft.mass(LENGTH, SECTION, RHO), rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(timoshenko.gyroscopic(LENGTH, SECTION, RHO, 0.0),
                               shaft.gyroscopic(LENGTH, SECTION, RHO), rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("section", SECTIONS)
@pytest.mark.parametrize("length", [0.01, 0.3, 2.0], ids=["short", "medium", "long"])
def test_element_matrix_properties(section, length):
    phi = timoshenko.shear_parameter(length, section, E, G, KAPPA)
    M = timoshenko.mass(length, section, RHO, phi)
    K = timoshenko.stiffness(length, section, E, G, KAPPA)
    Gm = timoshenko.gyroscopic(length, section, RHO, phi)
    # Sums of outer products are symmetric to the bit; 1e-15 (4.5 eps) allows reordering.
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-15 * np.abs(K).max())
    np.testing.assert_allclose(Gm, -Gm.T, rtol=0, atol=1e-15 * np.abs(Gm).max())
    assert np.linalg.eigvalsh(M).min() > 0
    r = rigid_motions(length)  # a rigid turn has no shear strain: psi = v'
    # K r cancels 12 terms of a few eps each (|r| <= 2): measured 0.04 eps of max |K|.
    assert np.abs(K @ r).max() <= 1e-11 * np.abs(K).max()
    # The zeros come out at 1e-16 of the largest, the least non-zero at 1.3e-3.
    eigenvalues = np.linalg.eigvalsh(K)
    assert np.sum(eigenvalues < 1e-11 * eigenvalues.max()) == 6
    assert eigenvalues.min() > -1e-11 * eigenvalues.max()


@pytest.mark.parametrize("inner, expected", [
    pytest.param(0.0, 6 * (1 + NU) / (7 + 6 * NU), id="solid"),
    pytest.param(1.0 - 1e-9, 2 * (1 + NU) / (4 + 3 * NU), id="thin-tube-limit"),
])
def test_cowper_shear_coefficient_limits(inner, expected):
    # A few flops; the formula is stationary in m^2 at m = 1, so m = 1 - 1e-9 is the
    # thin tube's limit to 1e-17.
    assert timoshenko.cowper_shear_coefficient(1.0, inner, NU) == pytest.approx(expected,
                                                                                 rel=1e-14)


@pytest.mark.parametrize("ratio, expected", [
    # Cowper (1966) with nu = 0.3 by hand: m^2 = 0.25, (1 + m^2)^2 = 1.5625;
    # 6 * 1.3 * 1.5625 / (8.8 * 1.5625 + 23.6 * 0.25) = 12.1875 / 19.65.
    pytest.param(0.5, 12.1875 / 19.65, id="m=0.5"),
    # m^2 = 0.0625, (1 + m^2)^2 = 1.12890625: 8.80546875 / (9.934375 + 1.475).
    pytest.param(0.25, 8.80546875 / 11.409375, id="m=0.25"),
])
def test_cowper_shear_coefficient_between_the_limits(ratio, expected):
    """Away from m = 0 and m = 1, where m and m^2 agree, the formula's m^2 shows."""
    # A few flops on both sides: round-off of 1e-15, compared to 1e-14.
    assert timoshenko.cowper_shear_coefficient(0.2, 0.2 * ratio, 0.3) == pytest.approx(
        expected, rel=1e-14)


def test_poisson_ratio_of_the_papers_steel():
    assert timoshenko.poisson_ratio(E, G) == pytest.approx(0.3001486, abs=1e-7)  # 7 decimals


# --------------------------------------------------- simply supported Timoshenko beam

SS_LENGTH, SS_DIAMETER = 1.0, 0.2  # L/D = 5: shear lowers mode 1 by 3 %, mode 3 by 17 %
MESHES = (4, 8, 16, 32)


def timoshenko_beam(n: int, shear_coefficient: float) -> float:
    """omega_n of a simply supported Timoshenko beam (shear and rotary inertia):
    v = a sin(kx), psi = b cos(kx), k = n*pi/L, the lower root in omega^2 of
    (kGA k^2 - rho A w^2)(EJ k^2 + kGA - rho J w^2) - (kGA k)^2 = 0."""
    k = n * np.pi / SS_LENGTH
    area, second_moment = np.pi * SS_DIAMETER**2 / 4, np.pi * SS_DIAMETER**4 / 64
    kga, ej = shear_coefficient * G * area, E * second_moment
    # a x^2 + b x + c = 0 in x = omega^2
    a = RHO * area * RHO * second_moment
    b = -(RHO * area * (ej * k**2 + kga) + kga * k**2 * RHO * second_moment)
    c = kga * k**2 * ej * k**2
    return np.sqrt((-b - np.sqrt(b * b - 4 * a * c)) / (2 * a))


def rayleigh_beam(n: int) -> float:
    """The same beam without shear flexibility."""
    k = n * np.pi / SS_LENGTH
    area, second_moment = np.pi * SS_DIAMETER**2 / 4, np.pi * SS_DIAMETER**4 / 64
    return np.sqrt(E * second_moment * k**4 / (RHO * area + RHO * second_moment * k**2))


def pinned_v_plane_frequencies(model, count: int = 3) -> np.ndarray:
    """omega [rad/s] of the v-plane bending of a shaft with v = 0 at both ends, the
    constraint imposed exactly by removing the two DOFs (at W = 0 the planes decouple)."""
    matrices = assemble(model)
    n_nodes = len(matrices.mesh.nodes)
    dofs = np.sort(np.concatenate([6 * np.arange(n_nodes) + V, 6 * np.arange(n_nodes) + PSI]))
    free = dofs[(dofs != V) & (dofs != 6 * (n_nodes - 1) + V)]
    K = matrices.K.toarray()[np.ix_(free, free)]
    M = matrices.M.toarray()[np.ix_(free, free)]
    return np.sqrt(sla.eigh(K, M, eigvals_only=True, subset_by_index=[0, count - 1]))


@pytest.fixture(scope="module")
def simply_supported():
    """Relative frequency errors of modes 1..3 against the exact Timoshenko beam, per
    mesh (Cowper's coefficient of the solid section)."""
    kappa = timoshenko.cowper_shear_coefficient(SS_DIAMETER, 0.0, NU)
    exact = np.array([timoshenko_beam(n, kappa) for n in (1, 2, 3)])
    errors = []
    for elements in MESHES:
        model = parse_model(timoshenko_data(SS_LENGTH, SS_DIAMETER, elements))
        errors.append(pinned_v_plane_frequencies(model) / exact - 1.0)
    return np.array(errors)


def test_the_closed_form_is_well_below_the_rayleigh_beam():
    """Guards the test itself: shear matters on this beam."""
    kappa = timoshenko.cowper_shear_coefficient(SS_DIAMETER, 0.0, NU)
    drop = [1 - timoshenko_beam(n, kappa) / rayleigh_beam(n) for n in (1, 2, 3)]
    assert drop[0] > 0.03 and drop[2] > 0.17


def test_simply_supported_timoshenko_beam_converges_to_the_closed_form(simply_supported):
    # The element's second-order error: 1.24e-3 for mode 3 on 32 elements.
    assert np.abs(simply_supported[-1]).max() < 1.5e-3
    assert np.all(simply_supported > 0), "a conforming element is too stiff, never soft"


@pytest.mark.parametrize("mode", [0, 1, 2], ids=["mode1", "mode2", "mode3"])
def test_simply_supported_timoshenko_beam_error_is_second_order(simply_supported, mode):
    """The element's shear strain ``v' - psi`` is constant along it, and the mode's is a
    cosine: its best piecewise-constant fit is O(h) off, the frequency O(h^2).  (The
    Euler-Bernoulli element's fourth order returns as shear flexibility vanishes.)"""
    # Higher-order terms on the coarse meshes: measured 2.02 to 2.05.
    assert observed_rate(MESHES, simply_supported[:, mode]) == pytest.approx(2.0, abs=0.1)


def test_the_supports_of_the_model_give_the_same_beam():
    """Through the ordinary path (bearings as stiff pins, the complex eigen-solution),
    the frequencies agree with the exactly constrained ones to the pins' compliance."""
    pins = [{"name": "a", "position": 0.0, "radial_stiffness": 1e16},
            {"name": "b", "position": SS_LENGTH, "radial_stiffness": 1e16}]
    model = parse_model(timoshenko_data(SS_LENGTH, SS_DIAMETER, 16, bearings=pins))
    exact = pinned_v_plane_frequencies(dataclasses.replace(model, bearings=()))
    got = pair_frequencies(model_modes(model, count=10), spectral_radius(model))[:3]
    # The 1e16 N/m pins' compliance lowers modes 1..3 by 2.9e-8, 9.0e-8 and 1.5e-7;
    # round-off, eps*rho/omega, is 4e-12.
    np.testing.assert_allclose(got, exact, rtol=1e-6)


# ------------------------------------------------------------- Euler-Bernoulli limit

def test_frequencies_approach_euler_bernoulli_as_the_shear_coefficient_grows():
    """Shear flexibility is 1/kappa: the gap to the Euler-Bernoulli (Rayleigh) element
    on the same mesh closes like 1/kappa."""
    eb = pinned_v_plane_frequencies(parse_model(
        timoshenko_data(SS_LENGTH, SS_DIAMETER, 16, theory="euler-bernoulli")))
    kappas = np.array([1e2, 1e3, 1e4, 1e5])
    gaps = np.array([1 - pinned_v_plane_frequencies(parse_model(
        timoshenko_data(SS_LENGTH, SS_DIAMETER, 16, shear_coefficient=k))) / eb
        for k in kappas])
    assert np.all(gaps > 0)
    # Mode 3's 17 % shear drop at Cowper's 0.85, times 0.85/kappa: 1.4e-6 at kappa = 1e5
    # (measured 1.8e-6 on this mesh).
    assert gaps[-1].max() < 1e-5
    for mode in range(3):
        slope = np.polyfit(np.log(kappas), np.log(gaps[:, mode]), 1)[0]
        # The next term, in 1/kappa^2, bends the fit by 1e-3 (measured -1.0010 at most).
        assert slope == pytest.approx(-1.0, abs=0.02)


def test_the_default_wheelset_with_timoshenko_elements(default_data):
    """Shear lowers every bending pair of the default wheelset, the higher the more;
    torsion and axial modes are unchanged."""
    data = copy.deepcopy(default_data)
    data["shaft"] = {"theory": "timoshenko"}
    eb = model_modes(parse_model(default_data), count=10)
    ts = model_modes(parse_model(data), count=10)
    assert ts.kinds[:9] == eb.kinds[:9]
    lateral = [i for i, k in enumerate(eb.kinds[:9]) if k in ("forward", "backward")]
    drop = 1 - ts.frequency_hz[lateral] / eb.frequency_hz[lateral]
    assert np.all(drop > 0) and np.all(np.diff(drop[::2]) > 0)
    # Same torsion and axial matrices, so the frequencies differ by the dense solver's
    # round-off alone: about eps*rho(A) absolute (rho the state matrix's spectral radius,
    # 1.7e6 rad/s), 1e-13 of the 344 Hz axial mode; 100 times that allows for the size.
    rho = spectral_radius(parse_model(default_data))
    for kind in ("torsional", "axial"):
        i = eb.kinds.index(kind)
        round_off = np.finfo(float).eps * rho / (2 * np.pi * eb.frequency_hz[i])
        assert ts.frequency_hz[i] == pytest.approx(eb.frequency_hz[i], rel=100 * round_off)


def test_the_reduction_of_a_timoshenko_wheelset_meets_its_targets(default_data):
    """Downstream of the element nothing depends on the theory: the reduced model of a
    Timoshenko wheelset (coarse mesh, for speed) meets every truncation-error target."""
    from wheelset.reduction import reduce_model, truncation_error

    data = copy.deepcopy(default_data)
    data["shaft"] = {"theory": "timoshenko"}
    data["mesh"]["max_element_length"] = 0.15
    report = truncation_error(reduce_model(parse_model(data)), progress=False)
    assert report.missed == ()
