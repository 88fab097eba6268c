"""The default wheelset with Timoshenko elements against ROSS, the open-source
rotordynamics reference (its Timoshenko shaft element: shear effects, rotary inertia,
Cowper's shear coefficient), on the same mesh: the assembled matrices and the
eigenvalues at rest and at ``speed.max``.

ROSS is a test extra (``pip install ".[test]"``); where it is not installed this module
is skipped.  ROSS orders a node's DOFs ``[x, y, z, alpha, beta, theta]`` with ``z``
along the axle: our ``[u, v, w, phi, theta, psi]`` is its ``[z, x, y, theta, beta,
alpha]`` (``v`` bends with ``psi`` as ROSS's ``x`` with ``beta``).
"""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest

from conftest import DENSE, spectral_radius
from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.eigen import modes
from wheelset.fe.model import parse_model

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # ROSS's import warns about optional property libraries
    rs = pytest.importorskip("ross")

#: ROSS's index of each of our DOFs u, v, w, phi, theta, psi within a node.
ROSS_DOF = (2, 0, 1, 5, 3, 4)
#: Modes compared (lowest by |lambda|, rigid spin excluded): up to about 3 kHz.
COMPARED = 24


@pytest.fixture(scope="module")
def timoshenko_model(default_data):
    data = copy.deepcopy(default_data)
    data["shaft"] = {"theory": "timoshenko"}
    return parse_model(data)


def ross_rotor(model, mesh, stationary_damping=(0.0, 0.0)):
    """The model as a ROSS rotor: one ROSS shaft element per mesh element, the disks
    and bearings at their nodes; ``stationary_damping`` = (a, b) of each shaft element."""
    mat = model.material
    steel = rs.Material(name="axle_steel", rho=mat.density, E=mat.youngs_modulus,
                        G_s=mat.shear_modulus)
    a, b = stationary_damping
    shaft = [rs.ShaftElement(L=length, idl=inner, odl=outer, material=steel, n=i,
                             shear_effects=True, rotary_inertia=True, gyroscopic=True,
                             shear_method_calc="cowper", alpha=a, beta=b)
             for i, (length, outer, inner) in enumerate(zip(mesh.lengths, mesh.outer_diameter,
                                                            mesh.inner_diameter))]
    disks = [rs.DiskElement(n=node, m=d.mass, Id=d.diametral_inertia, Ip=d.polar_inertia)
             for d, node in zip(model.disks, mesh.disk_nodes)]
    bearings = [rs.BearingElement(n=node, kxx=b.stiffness_y, kyy=b.stiffness_z,
                                  kzz=b.axial_stiffness, cxx=b.radial_damping)
                for b, node in zip(model.bearings, mesh.bearing_nodes)]
    return rs.Rotor(shaft, disks, bearings)


def ours_in_ross_order(n_nodes: int) -> np.ndarray:
    """Index into ROSS's global DOFs of each of our global DOFs."""
    return (6 * np.arange(n_nodes)[:, None] + np.array(ROSS_DOF)).ravel()


@pytest.fixture(scope="module")
def both(timoshenko_model):
    matrices = assemble(timoshenko_model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rotor = ross_rotor(timoshenko_model, matrices.mesh)
    return matrices, rotor


@pytest.mark.parametrize("name", ["M", "K", "G"])
def test_assembled_matrices_equal_rosss(both, name):
    matrices, rotor = both
    ross = {"M": rotor.M(0), "K": rotor.K(0), "G": rotor.G()}[name]
    order = ours_in_ross_order(len(matrices.mesh.nodes))
    ours = getattr(matrices, name).toarray()
    assert ross.shape == ours.shape
    # The same closed forms assembled apart: measured 0.7 eps of the largest entry.
    np.testing.assert_allclose(ours, ross[np.ix_(order, order)], rtol=0,
                               atol=1e-12 * np.abs(ours).max())


def elastic(values: np.ndarray) -> np.ndarray:
    """Upper-half-plane eigenvalues, rigid spin (lambda = 0) left out."""
    return values[(np.abs(values) > 1.0) & (values.imag >= 0)]


@pytest.mark.parametrize("at", ["rest", "speed.max"])
def test_eigenvalues_equal_rosss_at_rest_and_at_top_speed(both, timoshenko_model, at):
    matrices, rotor = both
    speed = 0.0 if at == "rest" else timoshenko_model.speed_max
    ours = modes(system_at(matrices, speed, damping_spec(timoshenko_model, "none")),
                 COMPARED + 1, DENSE).eigenvalues
    ours = elastic(ours)[:COMPARED]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = elastic(rotor.run_modal(speed, sparse=False).evalues)
    nearest = theirs[np.argmin(np.abs(theirs[None, :] - ours[:, None]), axis=1)]
    # Two dense solutions of the same matrices, each off by a few eps*rho (rho = 1.6e6
    # 1/s): measured 12 apart on five BLAS kernels.  The old 1e-8 relative (5700 eps*rho
    # for the lowest mode, 5e5 for the real parts) could not see a 1e-9 change of E.
    round_off = 100 * np.finfo(float).eps * spectral_radius(timoshenko_model)
    np.testing.assert_allclose(ours.imag, nearest.imag, rtol=0, atol=round_off)
    assert np.abs(ours.real - nearest.real).max() < round_off
    # Each pair whole: as many of ours as of ROSS's in the band compared (ROSS's top
    # value is ours to round-off, 4e-14 relative; the next one is 9.6 % higher).
    band = np.abs(ours).max() * (1 + 1e-9)
    assert np.count_nonzero(np.abs(theirs) <= band) == len(ours)


def test_stationary_damping_equals_rosss_proportional_shaft_damping(timoshenko_model):
    """ROSS damps each shaft element with ``a*M_e + b*K_e`` on the absolute velocity:
    our stationary reading of ``B_s = a*M_s + b*K_s``."""
    model = timoshenko_model
    matrices = assemble(model)
    b = model.damping.stiffness_coefficient
    assert b > 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rotor = ross_rotor(model, matrices.mesh, stationary_damping=(0.0, b))
        theirs = elastic(rotor.run_modal(model.speed_max, sparse=False).evalues)
    ours = modes(system_at(matrices, model.speed_max, damping_spec(model, "stationary")),
                 COMPARED + 1, DENSE).eigenvalues
    ours = elastic(ours)[:COMPARED]
    nearest = theirs[np.argmin(np.abs(theirs[None, :] - ours[:, None]), axis=1)]
    # 1e-8 relative is 110 eps*rho for the lowest mode (rho = 8e7 1/s with the damping):
    # two dense solutions, measured 4 eps*rho apart.
    np.testing.assert_allclose(ours, nearest, rtol=1e-8)
