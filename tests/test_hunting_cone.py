"""The contact written on the coned tread (``hunting.Contact(on_cone=True)``): the
kinematic roll, its effect on the rolling radii and on the kinematic oscillation, and
the gravitational stiffness, each against the closed form of a rigid coned wheelset on
knife-edge rails (the derivation: the docstring of ``hunting._cone_contact``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import DEFAULT_MODEL_PATH
from rigid_body import exact_gaps, largest_growth, moving_eigenvalues, rigid_wheelset_matrices
from wheelset.fe.assembly import rigid_motions
from wheelset.fe.elements import DOFS_PER_NODE, PSI, THETA, U, V, W
from wheelset.fe.model import load_model
from wheelset.vehicle import hunting

#: A normal contact so stiff that the gap's compliance (W / k_N against the roll's
#: geometry) is below 1e-8 of every closed form compared here; still 1e-6 of the mass
#: terms' condition, so the eigenvalues keep 1e-9.
RIGID_CONTACT = 1e13


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL_PATH)


@pytest.fixture(scope="module")
def coarse(model):
    return hunting.with_mesh(model, 0.25)


def _kinematic_mode(system, speed):
    lam = hunting.modes_at(system, speed).eigenvalues
    keep = np.flatnonzero((lam != 0) & (lam.imag > 0))
    return keep[np.argmin(lam[keep].imag)], lam


def _centre(system, shape):
    """Lateral (``y_t``) displacement, roll and yaw of the wheelset centre in a rigid
    shape: the mean of the wheel nodes' (rigid motions make every node agree)."""
    q = shape if system.basis is None else system.basis @ shape
    nodes = system.geometry.wheel_nodes

    def mean(dof):
        return 0.5 * sum(q[DOFS_PER_NODE * n + dof] for n in nodes)

    return -mean(U), mean(THETA), mean(PSI)


@pytest.mark.parametrize("variant", ["rigid", "flexible"])
@pytest.mark.parametrize("conicity", [0.05, 0.2, 0.4])
def test_kinematic_wavelength_is_klingels_with_the_cones_slope(model, coarse, variant,
                                                               conicity):
    """With the contact on the cone the wheelset rolls by ``theta = t y / (a0 - r0 t)``,
    which moves the contact point across the tread by ``y + r0 theta = y a0 / (a0 - r0
    t)``: the rolling radii differ by ``2 lambda`` times that, and the lateral creepage
    carries the same factor through the roll rate.  The two cancel: the kinematic
    wavelength stays Klingel's ``2 pi sqrt(r0 a0 / lambda)``, with ``lambda`` the tread's
    slope.  At 0.25 m/s the inertia forces are 1e-7 of the creep forces (V^2)."""
    contact = hunting.Contact(conicity=conicity, gravitational_stiffness=False,
                              on_cone=True, normal_stiffness=RIGID_CONTACT)
    system = hunting.build_system(coarse if variant == "flexible" else model, contact,
                                  hunting.NO_SUSPENSION, variant)
    geo = system.geometry
    speed = 0.25
    j, lam = _kinematic_mode(system, speed)
    wavelength = speed / (lam[j].imag / (2 * math.pi))
    klingel = hunting.klingel_wavelength(geo.rolling_radius, geo.semi_distance, conicity)
    assert wavelength == pytest.approx(klingel, rel=2e-6)
    if variant == "rigid":
        # The mode's roll against its lateral motion: the kinematic roll (in phase).
        shape = hunting.modes_at(system, speed).shapes[:, j]
        y, roll, _ = _centre(system, shape)
        t = conicity
        expected = t / (geo.semi_distance - geo.rolling_radius * t)
        assert roll / y == pytest.approx(expected, rel=1e-6)


def test_kinematic_roll_is_not_there_without_the_cone(model):
    """The earlier contact holds the roll at zero: the normal springs see no conicity."""
    contact = hunting.Contact(conicity=0.2, gravitational_stiffness=False, on_cone=False,
                              normal_stiffness=RIGID_CONTACT)
    system = hunting.build_system(model, contact, hunting.NO_SUSPENSION, "rigid")
    j, _ = _kinematic_mode(system, 0.25)
    y, roll, _ = _centre(system, hunting.modes_at(system, 0.25).shapes[:, j])
    assert abs(roll / y) < 1e-6


def test_yaw_gravitational_stiffness_default_and_override(model):
    """The contact points' shift along the rails under a yaw: ``W r0 tan(delta0)^2`` for
    a cone on a knife-edge rail, on the wheelset's rigid yaw; a given value replaces
    it (the whole is checked against the exact geometry below)."""
    base = dict(conicity=0.2, on_cone=True, longitudinal_creep=1.0, lateral_creep=1.0)

    def yaw_stiffness(**extra):
        system = hunting.build_system(model, hunting.Contact(**base, **extra),
                                      hunting.NO_SUSPENSION, "rigid")
        q = np.zeros(system.matrices.n_dof)
        q[PSI::DOFS_PER_NODE] = 1.0
        q[V::DOFS_PER_NODE] = system.matrices.mesh.nodes  # v = x psi: a rigid yaw
        T = rigid_motions(system.matrices.mesh.nodes)
        assert np.allclose(T @ np.linalg.lstsq(T, q, rcond=None)[0], q)
        return q @ (system.K_fixed @ q), system

    with_default, system = yaw_stiffness()
    given, _ = yaw_stiffness(yaw_gravitational_stiffness=-3.0e4)
    r0 = system.geometry.rolling_radius
    # The given value replaces the contact points' shift only: round-off of the sums.
    default = system.contact.axle_load * r0 * 0.2 ** 2
    assert with_default - given == pytest.approx(default + 3.0e4, rel=1e-9)


@pytest.mark.parametrize(("change", "message"), [
    (dict(spin_creep=-1.0), "spin_creep"), (dict(contact_angle=2.0), "contact_angle"),
    (dict(spin_moment_creep=float("nan")), "spin_moment_creep")])
def test_bad_cone_parameters(model, change, message):
    with pytest.raises(ValueError, match=message):
        hunting.build_system(model, hunting.Contact(on_cone=True, **change))


def test_vertical_rigid_motion_is_the_normal_springs(model):
    """A rigid bounce compresses both gaps alike (the cone's slope enters through the
    lateral motion only): ``2 k_N`` on the wheelset's bounce."""
    contact = hunting.Contact(on_cone=True, gravitational_stiffness=False)
    system = hunting.build_system(model, contact, hunting.NO_SUSPENSION, "rigid")
    q = np.zeros(system.matrices.n_dof)
    q[W::DOFS_PER_NODE] = 1.0
    assert q @ (system.K_fixed @ q) == pytest.approx(2 * contact.normal_stiffness, rel=1e-12)


# --- gravity: the exact geometry of a rigid cone on knife-edge rails ---------------------

@pytest.mark.parametrize("conicity", [0.05, 0.2, 0.4])
def test_lateral_gravitational_stiffness_is_the_exact_potentials(model, conicity):
    """On the constrained path (both gaps closed) the wheelset's weight rises as
    ``W z(y)``: its second derivative, from the exact nonlinear geometry solved here, is
    the lateral gravitational stiffness.  The model's: the projected stiffness on the
    linear path ``(y, theta = t y / (a0 - r0 t))`` with gravity on minus off (the tilted
    normals, the loads' arms, the load transfer through the stiff normal springs and the
    compressed axle): ``2 W t / (a0 - r0 t)`` to first order, the terms of order ``t^2``
    9 % more at 0.2."""
    from scipy.optimize import fsolve

    args = dict(conicity=conicity, on_cone=True, longitudinal_creep=1.0, lateral_creep=1.0)
    on = hunting.build_system(model, hunting.Contact(**args), hunting.NO_SUSPENSION, "rigid")
    off = hunting.build_system(model, hunting.Contact(**args, gravitational_stiffness=False),
                               hunting.NO_SUSPENSION, "rigid")
    geo, t = on.geometry, conicity
    r0, a0, weight = geo.rolling_radius, geo.semi_distance, on.contact.axle_load
    x = on.matrices.mesh.nodes
    middle = 0.5 * (x[geo.wheel_nodes[0]] + x[geo.wheel_nodes[1]])
    kappa = t / (a0 - r0 * t)
    q = np.zeros(on.matrices.n_dof)
    q[U::DOFS_PER_NODE] = -1.0  # y = 1
    q[THETA::DOFS_PER_NODE] = kappa
    q[W::DOFS_PER_NODE] = -(x - middle) * kappa  # the roll about the wheelset's centre
    model_stiffness = q @ ((on.K_fixed - off.K_fixed) @ q)

    def height(y):
        z, roll = fsolve(lambda v: exact_gaps(y, v[0], v[1], 0.0, t, r0, a0), [r0, kappa * y],
                         xtol=1e-13)
        return z

    h = 2e-3
    exact = weight * (height(h) - 2 * height(0.0) + height(-h)) / h ** 2
    # The difference quotient: truncation (h^2 z''''/12) 1e-6 of z''; the solver's
    # 1e-13 on z, four times over h^2, 1e-7: 1e-5 holds both.
    assert model_stiffness == pytest.approx(exact, rel=1e-5)


def test_rigid_yaw_gravitational_stiffness_is_the_exact_potentials(model):
    """The wheelset yawed about its centre on the rails: the gaps open as the wheels move
    inward (``t b psi^2 / 2`` each) and close as each contact point moves along its rail
    (``r0 t^2 psi^2 / 2``); the constraint's potential ``-W/2 * sum(g)``, from the exact
    geometry here, against the model's yaw stiffness (gravity on minus off): negative,
    ``W t (r0 t - b)``, 2b the distance of the wheels' nodes (the compressed axle)."""
    t = 0.2
    args = dict(conicity=t, on_cone=True, longitudinal_creep=1.0, lateral_creep=1.0)
    on = hunting.build_system(model, hunting.Contact(**args), hunting.NO_SUSPENSION, "rigid")
    off = hunting.build_system(model, hunting.Contact(**args, gravitational_stiffness=False),
                               hunting.NO_SUSPENSION, "rigid")
    geo = on.geometry
    r0, a0, weight = geo.rolling_radius, geo.semi_distance, on.contact.axle_load
    x = on.matrices.mesh.nodes
    middle = 0.5 * (x[geo.wheel_nodes[0]] + x[geo.wheel_nodes[1]])
    q = np.zeros(on.matrices.n_dof)
    q[PSI::DOFS_PER_NODE] = 1.0
    q[V::DOFS_PER_NODE] = x - middle  # v = x psi about the wheelset's centre
    model_stiffness = q @ ((on.K_fixed - off.K_fixed) @ q)
    def potential(psi):
        return -0.5 * weight * sum(exact_gaps(0.0, r0, 0.0, psi, t, r0, a0))

    h = 1e-3
    exact = (potential(h) - 2 * potential(0.0) + potential(-h)) / h ** 2
    assert model_stiffness == pytest.approx(exact, rel=1e-5)
    assert model_stiffness < 0


# --- the rigid wheelset's equations, written out ---------------------------------------

@pytest.mark.parametrize("conicity", [0.1, 0.2, 0.4])
def test_rigid_wheelset_on_the_cone_equals_its_equations(model, conicity):
    """Eigenvalues at one speed and the critical speed of the model's rigid wheelset on
    the cone against the rigid-body equations above (roll, gyroscopics, spin creepage
    with given f23, f33, gravity from the exact geometry)."""
    from scipy.optimize import brentq

    contact = hunting.Contact(conicity=conicity, on_cone=True, normal_stiffness=1e14,
                              longitudinal_creep=1.6e7, lateral_creep=1.45e7,
                              spin_creep=4.4e4, spin_moment_creep=20.0)
    suspension = hunting.Suspension()
    system = hunting.build_system(model, contact, suspension, "rigid")
    speed = 120.0
    moving = moving_eigenvalues(*rigid_wheelset_matrices(model, contact, suspension, speed))
    found = hunting.modes_at(system, speed, hunting.HuntingOptions(count=12)).eigenvalues
    # The two statements of the longitudinal creepage (the material point's radius on
    # the cone here, the axle's height over the rail point above) differ by the gap,
    # W / k_N: 1.3e-7 of |lambda| at 1e14 N/m, ten times more at 1e13 (measured); the
    # Hessian's differences add 1e-10.
    for lam in moving:
        assert np.min(np.abs(found - lam)) < 5e-7 * abs(lam), (lam, found)

    def growth(v):
        return largest_growth(*rigid_wheelset_matrices(model, contact, suspension, v))

    options = hunting.HuntingOptions(speed_min=20.0, speed_max=400.0,
                                     scan=hunting.ScanOptions(grid=39, xtol=1e-9))
    critical, _ = hunting.critical_speed(system, options)
    assert critical is not None
    reference = brentq(growth, critical * 0.99, critical * 1.01, xtol=1e-10)
    # Both Brent's to 1e-9 m/s; the eigenvalues' 1e-7 above moves a crossing whose
    # growth rate changes by 1e-2 1/s per m/s by 1e-7 of it.
    assert critical == pytest.approx(reference, rel=1e-6)


def test_cli_json_names_every_parameter_used(tmp_path, capsys):
    """``wheelset hunting --json``: the creep coefficients and normal stiffness it used
    (Hertz and Kalker's here, tests/test_kalker.py), the geometry, the suspension, and
    the critical speeds, which are those of the run's CSV."""
    import json

    from wheelset.cli import main
    from wheelset.vehicle.kalker import creep_coefficients

    coarse = tmp_path / "coarse.toml"
    coarse.write_text(DEFAULT_MODEL_PATH.read_text().replace("max_element_length = 0.05",
                                                             "max_element_length = 0.2"))
    argv = ["hunting", str(coarse), "--conicity", "0.2", "--crown-radius",
            "0.3", "--sweep", "3", "--speed-max", "200", "--quiet", "-o", str(tmp_path / "h")]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    used = report["parameters"]
    creep = creep_coefficients(0.5 * used["axle_load_N"], 0.4785, 0.3)
    assert used["f11_N"] == creep.f11 and used["f22_N"] == creep.f22
    assert used["f23_N_m"] == creep.f23
    assert used["normal_stiffness_N_m"] == creep.hertz.normal_stiffness
    assert used["on_cone"] is True and used["rolling_radius_m"] == 0.4785
    assert used["primary_per_journal"]["ky_N_m"] == hunting.Suspension().lateral_stiffness
    (row,) = report["results"]
    assert row["contact_angle_rad"] == pytest.approx(math.atan(0.2), rel=1e-15)
    # The same run's CSV (whose rows tests/test_hunting.py checks against the library
    # and the text output) carries the same speeds, to its 10 digits.
    csv = {line.split(",")[1]: line.split(",") for line in
           (tmp_path / "h.csv").read_text().splitlines()[1:]}
    for entry in row["wheelset"]:
        assert float(csv[entry["variant"]][2]) == pytest.approx(entry["critical_speed_m_s"],
                                                                rel=1e-9)
