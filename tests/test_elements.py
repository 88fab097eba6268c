"""Element and assembled matrices: classic closed-form entries, symmetry, definiteness,
skew-symmetry, rigid-body modes, and the paper's rotating-frame disk matrices."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import STEEL, disk, model_modes, pin, rigid_count, shaft_dict, shaft_model
from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.elements import PHI, PSI, THETA, U, V, W
from wheelset.fe.elements import bearing, shaft
from wheelset.fe.elements import disk as disk_element
from wheelset.fe.model import parse_model

E, G, RHO = STEEL["youngs_modulus"], STEEL["shear_modulus"], STEEL["density"]
LENGTH = 0.3
SECTION = shaft.CrossSection.circular(0.165, 0.026)

#: Element DOFs of the two bending planes, each as (deflection, slope-like rotation) at
#: both nodes.  psi = v' but theta = -w': the w-plane matrices are the v-plane ones
#: with the rotation entries' signs flipped (T = diag(1, -1, 1, -1)).
V_PLANE = [V, PSI, 6 + V, 6 + PSI]
W_PLANE = [W, THETA, 6 + W, 6 + THETA]
T = np.diag([1.0, -1.0, 1.0, -1.0])


def hermite_stiffness(l):
    return np.array([[12, 6 * l, -12, 6 * l], [6 * l, 4 * l * l, -6 * l, 2 * l * l],
                     [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l * l, -6 * l, 4 * l * l]]) / l**3


def hermite_mass(l):
    return np.array([[156, 22 * l, 54, -13 * l], [22 * l, 4 * l * l, 13 * l, -3 * l * l],
                     [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l * l, -22 * l, 4 * l * l]]
                    ) * l / 420


def rotary_inertia(l):
    return np.array([[36, 3 * l, -36, 3 * l], [3 * l, 4 * l * l, -3 * l, -l * l],
                     [-36, -3 * l, 36, -3 * l], [3 * l, -l * l, -3 * l, 4 * l * l]]) / (30 * l)


def linear_stiffness(l):
    return np.array([[1.0, -1.0], [-1.0, 1.0]]) / l


def linear_mass(l):
    return np.array([[2.0, 1.0], [1.0, 2.0]]) * l / 6


def block(matrix, rows, cols=None):
    return matrix[np.ix_(rows, rows if cols is None else cols)]


@pytest.fixture(scope="module")
def element():
    return {"M": shaft.mass(LENGTH, SECTION, RHO),
            "G": shaft.gyroscopic(LENGTH, SECTION, RHO),
            "K": shaft.stiffness(LENGTH, SECTION, E, G)}


def test_section_properties():
    d, di = 0.165, 0.026
    # The same few flops: equal to the bit here (1e-15 is 4.5 eps).
    assert SECTION.area == pytest.approx(np.pi * (d**2 - di**2) / 4, rel=1e-15)
    assert SECTION.second_moment == pytest.approx(np.pi * (d**4 - di**4) / 64, rel=1e-15)
    assert SECTION.polar_moment == 2 * SECTION.second_moment


def test_bending_stiffness_is_the_classic_hermite_matrix(element):
    """12EJ/l^3, 6EJ/l^2, 4EJ/l, 2EJ/l in both planes."""
    K, l, ej = element["K"], LENGTH, E * SECTION.second_moment
    # This test and the mass, rod and gyroscopic ones: Gauss sums of shape functions against
    # closed forms, some 100 eps apart at most (measured 5.5 eps); 1e-12 is 45 times that.
    np.testing.assert_allclose(block(K, V_PLANE), ej * hermite_stiffness(l), rtol=1e-12)
    np.testing.assert_allclose(block(K, W_PLANE), ej * T @ hermite_stiffness(l) @ T,
                               rtol=1e-12)
    assert K[V, V] == pytest.approx(12 * ej / l**3, rel=1e-13)  # measured 3.2 eps


def test_mass_is_the_consistent_mass_with_rotary_inertia(element):
    """rho*A*l/420 (156, 22l, 54, -13l ...) plus rho*J/(30l) (36, 3l, 4l^2, -l^2 ...)."""
    M, l = element["M"], LENGTH
    rho_a, rho_j = RHO * SECTION.area, RHO * SECTION.second_moment
    expected = rho_a * hermite_mass(l) + rho_j * rotary_inertia(l)
    # As for K (measured 3.1 eps).
    np.testing.assert_allclose(block(M, V_PLANE), expected, rtol=1e-12)
    np.testing.assert_allclose(block(M, W_PLANE), T @ expected @ T, rtol=1e-12)
    assert M[V, V] == pytest.approx(156 * rho_a * l / 420 + 36 * rho_j / (30 * l),
                                    rel=1e-13)  # measured 0.8 eps


def test_axial_and_torsion_are_linear_rods(element):
    M, K, l = element["M"], element["K"], LENGTH
    axial, torsion = [U, 6 + U], [PHI, 6 + PHI]
    # As for K (measured 2 eps).
    np.testing.assert_allclose(block(K, axial), E * SECTION.area * linear_stiffness(l),
                               rtol=1e-12)
    np.testing.assert_allclose(block(K, torsion),
                               G * SECTION.polar_moment * linear_stiffness(l), rtol=1e-12)
    np.testing.assert_allclose(block(M, axial), RHO * SECTION.area * linear_mass(l),
                               rtol=1e-12)
    np.testing.assert_allclose(block(M, torsion),
                               RHO * SECTION.polar_moment * linear_mass(l), rtol=1e-12)


@pytest.mark.parametrize("name", ["M", "K"])
def test_no_coupling_between_axial_torsion_and_the_two_planes(element, name):
    groups = [[U, 6 + U], [PHI, 6 + PHI], V_PLANE, W_PLANE]
    matrix = element[name]
    for i, a in enumerate(groups):
        for b in groups[i + 1:]:
            assert not block(matrix, a, b).any()


def test_gyroscopic_matrix_couples_the_planes_with_the_polar_rotary_inertia(element):
    """G = int rho*Jp (N_theta^T N_psi - N_psi^T N_theta): the rotary-inertia pattern
    with rho*Jp in place of rho*J, between the w-plane rows and the v-plane columns."""
    Gm = element["G"]
    expected = -RHO * SECTION.polar_moment * T @ rotary_inertia(LENGTH)
    # As for K (measured 5.5 eps).
    np.testing.assert_allclose(block(Gm, W_PLANE, V_PLANE), expected, rtol=1e-12)
    np.testing.assert_allclose(block(Gm, V_PLANE, W_PLANE), -expected.T, rtol=1e-12)
    assert not block(Gm, V_PLANE).any() and not block(Gm, W_PLANE).any()


def rigid_motions(l):
    """The six rigid-body motions of a 2-node element (columns)."""
    r = np.zeros((12, 6))
    r[[U, 6 + U], 0] = 1.0  # axial translation
    r[[PHI, 6 + PHI], 1] = 1.0  # spin
    r[[V, 6 + V], 2] = 1.0
    r[[W, 6 + W], 3] = 1.0
    r[[PSI, 6 + PSI], 4], r[6 + V, 4] = 1.0, l  # turn about z: v = x, psi = v' = 1
    r[[THETA, 6 + THETA], 5], r[6 + W, 5] = -1.0, l  # turn about y: w = x, theta = -1
    return r


SECTIONS = [pytest.param(shaft.CrossSection.circular(0.165), id="solid"),
            pytest.param(shaft.CrossSection.circular(0.165, 0.026), id="hollow"),
            pytest.param(shaft.CrossSection.circular(0.165, 0.16), id="thin-tube")]


@pytest.mark.parametrize("section", SECTIONS)
@pytest.mark.parametrize("length", [0.01, 0.3, 2.0], ids=["short", "medium", "long"])
def test_element_matrix_properties(section, length):
    M = shaft.mass(length, section, RHO)
    K = shaft.stiffness(length, section, E, G)
    Gm = shaft.gyroscopic(length, section, RHO)
    # Sums of outer products are symmetric to the bit; 1e-15 (4.5 eps) allows reordering.
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-15 * np.abs(K).max())
    np.testing.assert_allclose(Gm, -Gm.T, rtol=0, atol=1e-15 * np.abs(Gm).max())
    assert np.linalg.eigvalsh(M).min() > 0
    # Exactly six rigid-body motions: K r = 0 for each, and no seventh zero eigenvalue.
    r = rigid_motions(length)
    # K r cancels 12 terms of a few eps each (|r| <= 2): measured 0.04 eps of max |K|.
    assert np.abs(K @ r).max() <= 1e-12 * np.abs(K).max()
    # eigvalsh's backward error, a few eps of the largest, is where the zeros come out
    # (1e-16 of it); the least non-zero is 6e-6 of it (the short element's torsion).
    eigenvalues = np.linalg.eigvalsh(K)
    assert np.sum(eigenvalues < 1e-12 * eigenvalues.max()) == 6
    assert eigenvalues.min() > -1e-12 * eigenvalues.max()


def test_disk_matrices_of_the_paper():
    m, I0, I = 364.57, 54.69, 27.88
    np.testing.assert_array_equal(disk_element.mass(m, I0, I), np.diag([m, m, m, I0, I, I]))
    g = disk_element.gyroscopic(I0)
    assert g[THETA, PSI] == I0 and g[PSI, THETA] == -I0
    assert np.count_nonzero(g) == 2


def test_bearing_matrices():
    np.testing.assert_array_equal(bearing.stiffness(3.0, 5.0, 7.0),
                                  np.diag([7.0, 3.0, 5.0, 0, 0, 0]))
    np.testing.assert_array_equal(bearing.damping(2.0), np.diag([0, 2.0, 2.0, 0, 0, 0]))


# ------------------------------------------------------------------ assembled matrices

@pytest.fixture(scope="module", params=["default", "coarse-default", "free-shaft"])
def assembled(request, default_model, coarse_default_model):
    model = {"default": default_model, "coarse-default": coarse_default_model,
             "free-shaft": shaft_model(elements=6)}[request.param]
    return assemble(model)


def test_assembled_mass_is_symmetric_positive_definite(assembled):
    M = assembled.M.toarray()
    np.testing.assert_array_equal(M, M.T)
    sla.cholesky(M)  # raises unless positive definite


def test_assembled_stiffness_is_symmetric_positive_semidefinite(assembled):
    K = assembled.K.toarray()
    np.testing.assert_array_equal(K, K.T)
    eigenvalues = np.linalg.eigvalsh(K)
    # eigvalsh's backward error: n*eps of the largest at most (7e-14 for 324 DOFs).
    assert eigenvalues.min() >= -1e-12 * eigenvalues.max()


def test_assembled_gyroscopic_matrix_is_skew(assembled):
    Gm = assembled.G.toarray()
    np.testing.assert_array_equal(Gm, -Gm.T)
    assert np.abs(Gm).max() > 0


def test_the_rotation_generator(assembled):
    """R is a quarter turn of every node's (v, w) and (theta, psi): R^2 = -1 there, and
    every operator of an axisymmetric model commutes with it."""
    R = assembled.R.toarray()
    lateral = np.zeros(assembled.n_dof, bool)
    for dof in (V, W, THETA, PSI):
        lateral[dof::6] = True
    np.testing.assert_array_equal(R @ R, -np.diag(lateral.astype(float)))
    for name in ("M", "G", "K", "M_shaft", "K_shaft"):
        A = getattr(assembled, name).toarray()
        # R only permutes and flips signs: A R - R A is exact, zero for an axisymmetric A.
        assert np.abs(A @ R - R @ A).max() <= 1e-12 * np.abs(A).max(), name


SUPPORTS = [
    pytest.param([], 6, id="free-free"),
    pytest.param([{"name": "a", "position": 0.0, "radial_stiffness": 0.0,
                   "axial_stiffness": 1e9}], 5, id="axial-only"),
    pytest.param([pin("a", 0.5)], 4, id="one-pin"),
    pytest.param([pin("a", 0.0), pin("b", 1.0)], 2, id="two-pins"),
    pytest.param([pin("a", 0.0, axial_stiffness=1e9), pin("b", 1.0)], 1,
                 id="two-pins-one-axial"),
]


@pytest.mark.parametrize("bearings, expected", SUPPORTS)
def test_rigid_body_modes_where_the_supports_allow_them(bearings, expected):
    """Six rigid motions less those the bearings restrain; the spin about the axle is
    never restrained."""
    assert rigid_count(model_modes(shaft_model(elements=4, bearings=bearings))) == expected


def test_the_default_wheelset_has_one_rigid_mode_its_spin(default_model):
    mode_set = model_modes(default_model, count=3)
    assert mode_set.kinds[0] == "rigid" and rigid_count(mode_set) == 1
    spin = np.abs(mode_set.shapes[:, 0])
    # The spin is the exact rigid motion through an SVD of K times the six motions and an
    # M-normalisation: a few eps in each entry (measured 1e-16); 1e-12 is 4500 eps.
    np.testing.assert_allclose(spin[PHI::6], 1.0, rtol=1e-12)
    assert np.delete(spin, np.s_[PHI::6]).max() < 1e-12


# ------------------------------------------------- rotating-frame disk (paper, eq. 34-35)

def disk_contribution(speed, frame):
    """Damping-free (C, K) of one disk at the middle of a shaft, as the difference between
    the system with and without the disk, at the disk's node."""
    wheel = disk("wheel", 0.5, 364.57, 54.69, 27.88)
    bearings = [pin("a", 0.0), pin("b", 1.0)]
    systems = []
    for disks in ([wheel], []):
        model = parse_model(shaft_dict(elements=2, disks=disks, bearings=bearings))
        systems.append(system_at(assemble(model), speed, damping_spec(model, "none"), frame))
    dofs = slice(6, 12)  # the middle node
    C = (systems[0].C - systems[1].C).toarray()
    K = (systems[0].K - systems[1].K).toarray()
    for A in (C, K):
        rest = A.copy()
        rest[dofs, dofs] = 0.0
        assert not rest.any(), "the disk reaches beyond its node"
    return C[dofs, dofs], K[dofs, dofs]


@pytest.mark.parametrize("speed", [70.0, 700.0], ids=["W=70", "W=700"])
def test_rotating_frame_reproduces_the_papers_disk_gyroscopic_matrix(speed):
    """G_D = [[0, -2m], [2m, 0]] on (v, w) and [[0, I0-2I], [2I-I0, 0]] on (theta, psi)."""
    m, I0, I = 364.57, 54.69, 27.88
    C, _ = disk_contribution(speed, "rotating")
    G_D = np.zeros((6, 6))
    G_D[V, W], G_D[W, V] = -2 * m, 2 * m
    G_D[THETA, PSI], G_D[PSI, THETA] = I0 - 2 * I, 2 * I - I0
    # The difference of two assembled systems cancels the shaft's share: measured 17 eps;
    # atol (1.4e-12 of the largest entry, 2m*W) lets the zeros carry that round-off too.
    np.testing.assert_allclose(C, speed * G_D, rtol=1e-12, atol=1e-9 * speed)


@pytest.mark.parametrize("speed", [70.0, 700.0], ids=["W=70", "W=700"])
def test_rotating_frame_gives_the_corrected_spin_stiffness(speed):
    """K - W^2*K_Dw with K_Dw = diag(0, m, m, 0, I - I0, I - I0): the paper's I on the
    tilts misses I0 (docs/physics.md, corrections, item 4).  I0 > I here, so the tilts stiffen."""
    m, I0, I = 364.57, 54.69, 27.88
    _, K = disk_contribution(speed, "rotating")
    K_Dw = np.diag([0.0, m, m, 0.0, I - I0, I - I0])
    # As for C: atol is 2.7e-12 of the largest entry, m*W^2 (measured exact).
    np.testing.assert_allclose(K, -speed**2 * K_Dw, rtol=1e-12, atol=1e-9 * speed**2)
    assert K[THETA, THETA] > 0 and K[V, V] < 0


def test_fixed_frame_disk_has_only_the_polar_gyroscopic_coupling():
    speed, I0 = 700.0, 54.69
    C, K = disk_contribution(speed, "inertial")
    # The difference of two assembled systems: measured 0.9 eps; the zeros are exact.
    np.testing.assert_allclose(C, speed * disk_element.gyroscopic(I0), rtol=1e-12)
    assert not K.any()
