"""Hunting stability of the wheelset on its primary suspension with linear creep forces,
with the earlier contact without the kinematic roll (``Contact(on_cone=False)``).

Independent paths: Klingel's closed-form kinematic wavelength; the classic two-degree-
of-freedom equations of a suspended wheelset (lateral displacement and yaw), written out
here with the mass and yaw inertia integrated from the model file's sections and wheels;
the rigid limit of a stiffened axle; the reduced model against the full one.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import DEFAULT_MODEL_PATH
from rigid_body import rigid_body
from wheelset.vehicle import hunting
from wheelset.fe.campbell import ScanOptions
from wheelset.cli import main
from wheelset.fe.elements import DOFS_PER_NODE, V
from wheelset.exceptions import ModelError
from wheelset.fe.model import load_model


#: The earlier contact, without the kinematic roll, which this file checks against the
#: classic equations (the contact on the cone: tests/test_hunting_cone.py).
CENTRE = hunting.Contact(on_cone=False)
#: Travel speeds that bracket the default wheelset's critical speed at conicity 0.2
#: (161 m/s), scanned on a coarser grid: the tests' scans cost a quarter as much.
#: Brent's method to 1e-9 of the 100 m/s bracket (6e-10 of the speed): the default
#: 1e-6 (6e-7) is coarser than the differences that the convergence test checks.
BRACKET = hunting.HuntingOptions(speed_min=100.0, speed_max=200.0,
                                 scan=ScanOptions(grid=11, xtol=1e-9))


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL_PATH)


@pytest.fixture(scope="module")
def coarse(model):
    """The default wheelset on a coarse mesh (the hunting speed is mesh-converged to
    1e-8 there, see the README's table)."""
    return hunting.with_mesh(model, 0.2)


def _kinematic_mode(system, speed):
    """The oscillatory mode of lowest frequency (the kinematic oscillation, far below
    every other mode at low speed)."""
    lam = hunting.modes_at(system, speed).eigenvalues
    lam = lam[(lam != 0) & (lam.imag > 0)]
    return lam[np.argmin(lam.imag)]


# --- Klingel ----------------------------------------------------------------------------

@pytest.mark.parametrize("variant", ["rigid", "flexible"])
def test_low_speed_hunting_frequency_approaches_klingel(model, coarse, variant):
    """Without suspension (and without gravitational stiffness) the creep forces dominate
    the inertia forces as V -> 0, so the wheelset rolls without slip: the kinematic
    oscillation of wavelength 2*pi*sqrt(r0*a0/lambda).  The relative frequency error
    falls as V^2 (inertia against creep forces)."""
    conicity = 0.2
    contact = hunting.Contact(on_cone=False, conicity=conicity, gravitational_stiffness=False)
    system = hunting.build_system(coarse if variant == "flexible" else model, contact,
                                  hunting.NO_SUSPENSION, variant)
    geo = system.geometry
    # Half the distance of two contact points, one subtraction: exact here (measured).
    assert geo.rolling_radius == 0.4785 and geo.semi_distance == pytest.approx(0.79, abs=1e-12)
    wavelength = 2 * math.pi * math.sqrt(0.4785 * 0.79 / conicity)
    speeds = np.array([0.25, 0.5, 1.0])
    errors = np.array([abs(_kinematic_mode(system, v).imag / (2 * math.pi) / (v / wavelength)
                           - 1.0) for v in speeds])
    rate = np.polyfit(np.log(speeds), np.log(errors), 1)[0]
    # The inertia against the creep forces, ~V^2: 2.5e-7 at 0.25 m/s for the flexible
    # axle, 3e-9 for the rigid one; rates measured 2.00 and 1.95.
    assert errors[0] < 1e-6, errors
    assert 1.8 < rate < 2.2, (rate, errors)


def test_unsuspended_wheelset_grows_slowly(model):
    """The classic result for the free wheelset: its kinematic oscillation is unstable
    at any speed (growth rate small, of order V^3 at low speed)."""
    system = hunting.build_system(model, hunting.Contact(on_cone=False,
                                                         gravitational_stiffness=False),
                                  hunting.NO_SUSPENSION, "rigid")
    growth = np.array([_kinematic_mode(system, v).real for v in (0.5, 1.0)])
    assert np.all(growth > 0)
    assert 2.7 < math.log2(growth[1] / growth[0]) < 3.3  # measured 3.0000003


# --- The classic two-degree-of-freedom wheelset --------------------------------------

def _rigid_mass_and_yaw_inertia(model):
    """Mass [kg] and yaw inertia about the centre [kg m^2] of the rigid wheelset
    (:func:`rigid_body.rigid_body`)."""
    mass, diametral, _ = rigid_body(model)
    return mass, diametral


def _two_dof_state_matrix(speed, m, I, contact, suspension, r0, a0, b):
    """The suspended wheelset, lateral y and yaw psi (Wickens; Garg and Dukkipati)::

        m y''   + 2 f22 (y'/V - psi) + (2 k_y + W lambda/a0) y + 2 c_y y' = 0
        I psi'' + 2 f11 a0 (a0 psi'/V + lambda y/r0) + 2 k_x b^2 psi + 2 c_x b^2 psi' = 0
    """
    f11, f22, lam = contact.longitudinal_creep, contact.lateral_creep, contact.conicity
    ky = 2 * suspension.lateral_stiffness + contact.axle_load * lam / a0
    kpsi = 2 * suspension.longitudinal_stiffness * b**2
    M = np.diag([m, I])
    C = np.diag([2 * f22 / speed + 2 * suspension.lateral_damping,
                 2 * f11 * a0**2 / speed + 2 * suspension.longitudinal_damping * b**2])
    K = np.array([[ky, -2 * f22], [2 * f11 * a0 * lam / r0, kpsi]])
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ C]])


@pytest.mark.parametrize("conicity, f11, f22", [(0.2, 1.0e7, 1.0e7), (0.3, 1.0e7, 1.0e7),
                                               (0.2, 1.6e7, 1.2e7)],
                         ids=["0.2", "0.3", "0.2-kalker-f22-below-f11"])
def test_rigid_critical_speed_equals_two_dof_equations(model, conicity, f11, f22):
    """The critical speed, and there the hunting frequency and the mode's yaw (psi*a0
    over the lateral displacement)."""
    contact = hunting.Contact(on_cone=False, conicity=conicity, normal_stiffness=1e13,
                              longitudinal_creep=f11, lateral_creep=f22)
    suspension = hunting.Suspension()
    m, I = _rigid_mass_and_yaw_inertia(model)
    r0 = 0.4785
    a0 = 0.5 * ((1.820 + 0.078) - (0.396 - 0.078))
    b = 0.5 * (2.128 - 0.088)

    def growth(v):
        return np.linalg.eigvals(_two_dof_state_matrix(v, m, I, contact, suspension, r0,
                                                       a0, b)).real.max()

    grid = np.linspace(1.0, 335.0, 200)
    values = [growth(v) for v in grid]
    i = next(i for i, g in enumerate(values) if g > 0)
    expected = brentq(growth, grid[i - 1], grid[i], xtol=1e-9)

    system = hunting.build_system(model, contact, suspension, "rigid")
    found, _ = hunting.critical_speed(system)
    # Brent's xtol, 1e-6 of a bracket up to 335 m/s (2e-6 of the speed), and the
    # contacts' compliance (1e13 N/m), which the two-DOF equations leave out: 3e-7
    # (measured, falling as 1/k); the old 1e-3 could not see a 1e-4 error in m or I.
    assert found == pytest.approx(expected, rel=1e-5)
    # and the hunting frequency at that speed
    lam, vectors = np.linalg.eig(_two_dof_state_matrix(expected, m, I, contact, suspension,
                                                       r0, a0, b))
    mode = hunting.least_damped_mode(system, found)
    j = np.argmin(np.abs(lam - mode.eigenvalue))  # the critical pair's member of that sign
    # As for the speed (measured 1.3e-7).
    assert mode.frequency_hz == pytest.approx(abs(lam[j].imag) / (2 * math.pi), rel=1e-5)
    assert mode.yaw == pytest.approx(vectors[1, j] / vectors[0, j] * a0, rel=1e-5)


@pytest.mark.parametrize("f11, f22", [(1.0e7, 1.0e7), (1.6e7, 1.2e7)],
                         ids=["equal", "kalker-f22-below-f11"])
def test_rigid_lateral_yaw_eigenvalues_equal_two_dof_at_one_speed(model, f11, f22):
    """Unequal creep coefficients tell f11 from f22."""
    contact = hunting.Contact(on_cone=False, conicity=0.2, normal_stiffness=1e13,
                              longitudinal_creep=f11,
                              lateral_creep=f22)
    suspension = hunting.Suspension()
    m, I = _rigid_mass_and_yaw_inertia(model)
    a0, b = 0.79, 1.02
    speed = 120.0
    expected = np.linalg.eigvals(_two_dof_state_matrix(speed, m, I, contact, suspension,
                                                       0.4785, a0, b))
    system = hunting.build_system(model, contact, suspension, "rigid")
    found = hunting.modes_at(system, speed, hunting.HuntingOptions(count=12)).eigenvalues
    # The contacts' compliance (1e13 N/m) moves them by 3.4e-7 and 1.0e-7 (measured:
    # ten times less at 1e14 N/m); round-off is below 1e-12.
    for lam in expected[expected.imag >= 0]:
        assert np.min(np.abs(found - lam)) < 1e-6 * abs(lam), (lam, found)


def test_rigid_bounce_is_the_contact_and_suspension_springs_in_parallel(model):
    """The rigid wheelset's bounce (vertical translation) has no creep or gyroscopic
    coupling: one DOF, m z'' + 2 c_z z' + 2 (k_N + k_z) z = 0, with the mass integrated
    from the model file."""
    contact, suspension = CENTRE, hunting.Suspension()
    m, _ = _rigid_mass_and_yaw_inertia(model)
    k = 2 * (contact.normal_stiffness + suspension.vertical_stiffness)
    c = 2 * suspension.vertical_damping
    expected = complex(-c / (2 * m), math.sqrt(k / m - (c / (2 * m)) ** 2))
    system = hunting.build_system(model, contact, suspension, "rigid")
    found = hunting.modes_at(system, 120.0, hunting.HuntingOptions(count=12)).eigenvalues
    # A dense 12-state solve of well-scaled matrices, and the sections' integrals summed
    # as the finite elements sum them: round-off, some 1e-13 of |lambda|.
    assert np.min(np.abs(found - expected)) < 1e-10 * abs(expected), (expected, found)


# --- Flexible against rigid --------------------------------------------------------

@pytest.fixture(scope="module")
def critical_speeds(model, coarse):
    contact = hunting.Contact(on_cone=False, conicity=0.2)

    def scan(m, variant="flexible", basis=None):
        return hunting.critical_speed(hunting.build_system(m, contact, variant=variant,
                                                           basis=basis), BRACKET)[0]

    out = {"rigid": scan(model, "rigid"), "flexible": scan(coarse),
           "fine": scan(hunting.with_mesh(model, 0.1))}
    for fmax in (70.0, 500.0):
        out[fmax] = scan(coarse, "reduced", hunting.reduced_basis(coarse, fmax))
        out[fmax, "modes"] = scan(coarse, "reduced", hunting.reduced_basis(coarse, fmax, False))
    return out


def test_flexibility_lowers_the_critical_speed(critical_speeds):
    """The axle's torsion and bending lower the hunting speed by about 0.15 %, far
    more than the mesh and reduction errors below."""
    difference = critical_speeds["flexible"] - critical_speeds["rigid"]
    # Measured -1.50e-3; the mesh and reduction errors are below 1e-7 (next test).
    assert -3e-3 < difference / critical_speeds["rigid"] < -1e-3


def test_critical_speed_converges_with_mesh_and_band(critical_speeds):
    full = critical_speeds["flexible"]
    # Measured: the mesh 1.1e-8, the bands 1.2e-9 (500 Hz) and 1.3e-9 (70 Hz), each scan
    # to 6e-10 (BRACKET); the modes alone 3.3e-3 and 3.3e-2.
    assert abs(critical_speeds["fine"] - full) < 1e-7 * full
    # normal modes alone converge slowly with the band; the static-correction and
    # augmentation vectors carry the quasi-static flexibility at any band
    assert abs(critical_speeds[500.0] - full) < 1e-8 * full
    assert abs(critical_speeds[70.0] - full) < 1e-8 * full
    modes_only = [abs(critical_speeds[f, "modes"] - full) for f in (70.0, 500.0)]
    assert modes_only[1] < modes_only[0] / 2, modes_only


def test_stiff_axle_gives_the_rigid_critical_speed(model, coarse):
    """The rigid wheelset is the limit of the flexible one as the axle stiffens (without
    material damping, whose stiffness-proportional part would grow with the axle's
    stiffness): the difference falls about as 1/E."""
    contact = hunting.Contact(on_cone=False, conicity=0.2)
    rigid, _ = hunting.critical_speed(hunting.build_system(model, contact, variant="rigid"))
    gaps = []
    for factor in (1.0, 10.0, 100.0):
        stiff = replace(coarse, damping=replace(coarse.damping, stiffness_coefficient=0.0),
                        material=replace(coarse.material, youngs_modulus=2.1e11 * factor,
                                         shear_modulus=8.076e10 * factor))
        found, _ = hunting.critical_speed(hunting.build_system(stiff, contact), BRACKET)
        gaps.append(abs(found - rigid) / rigid)
    # Measured 1.7e-3, 2.4e-4, 2.4e-5 (Brent's resolution: 2e-6 for rigid, 6e-10 here).
    assert gaps[1] < gaps[0] / 5 and gaps[2] < gaps[1] / 5 and gaps[2] < 3e-5, gaps


def test_hunting_mode_couples_torsion(coarse, model):
    """In the flexible wheelset the longitudinal creep forces twist the axle: the
    hunting mode carries torsion between the wheels, the rigid one none."""
    contact = hunting.Contact(on_cone=False, conicity=0.2)
    flexible = hunting.build_system(coarse, contact)
    rigid = hunting.build_system(model, contact, variant="rigid")
    v = 165.0  # above both critical speeds: the least damped mode is the hunting one
    f, r = hunting.least_damped_mode(flexible, v), hunting.least_damped_mode(rigid, v)
    assert f.lateral == 1 and r.lateral == 1
    # Measured: torsion 0.053 flexible, exactly 0 rigid (no torsion DOF); the flexible
    # yaw 7 % below the rigid one.
    assert 0.01 < abs(f.torsion) < 0.2
    assert abs(r.torsion) < 1e-12
    assert abs(f.yaw) == pytest.approx(abs(r.yaw), rel=0.2)
    # The yaw read from the shape independently: x_t of each wheel centre is the axle's
    # v there, and yawing by psi moves a point at axle x by x*psi along x_t.
    for mode, system in ((r, rigid), (f, flexible)):
        (left, right), nodes = system.geometry.wheel_nodes, system.matrices.mesh.nodes
        v = mode.shape[[DOFS_PER_NODE * left + V, DOFS_PER_NODE * right + V]]
        chord = (v[1] - v[0]) / (nodes[right] - nodes[left]) * 0.79  # psi * a0
        # Rigid: exact to round-off; flexible: the axle's bending between the wheels
        # tilts them against their chord (measured 2.2 %).
        tolerance = 1e-9 if mode is r else 0.05
        assert mode.yaw == pytest.approx(chord, rel=tolerance)


# --- Bad input ---------------------------------------------------------------------

def _two_wheels_one_radius(model):
    d0, d1 = model.disks
    return replace(model, disks=(d0, replace(d1, rolling_radius=0.45)))


@pytest.mark.parametrize("change, exception, message", [
    (lambda m: (m, hunting.Contact(on_cone=False, conicity=0.0), hunting.Suspension()),
     ValueError,
     "conicity: expected a positive"),
    (lambda m: (m, hunting.Contact(on_cone=False, axle_load=-1.0), hunting.Suspension()),
     ValueError,
     "axle_load: expected a positive finite value, found -1.0"),
    (lambda m: (m, CENTRE, hunting.Suspension(lateral_stiffness=math.nan)),
     ValueError, "suspension lateral_stiffness: expected a finite value >= 0"),
    (lambda m: (replace(m, disks=m.disks[:1]), CENTRE, hunting.Suspension()),
     ModelError, "exactly two wheels (disks with rolling_radius), found 1"),
    (lambda m: (_two_wheels_one_radius(m), CENTRE, hunting.Suspension()),
     ModelError, "rolling_radius must be equal"),
], ids=["conicity", "axle-load", "suspension", "one-wheel", "radii"])
def test_bad_input(coarse, change, exception, message):
    model, contact, suspension = change(coarse)
    with pytest.raises(exception, match=message.replace("(", r"\(").replace(")", r"\)")):
        hunting.build_system(model, contact, suspension)


def test_bad_speed_range(coarse):
    system = hunting.build_system(coarse, CENTRE, variant="rigid")
    with pytest.raises(ValueError, match="0 < speed_min < speed_max"):
        hunting.critical_speed(system, hunting.HuntingOptions(speed_min=10.0, speed_max=5.0))
    with pytest.raises(ValueError, match="positive travel speed"):
        hunting.linear_model(system, 0.0)


# --- Command line ------------------------------------------------------------------

def test_cli_prints_both_critical_speeds(tmp_path, capsys, coarse):
    source = DEFAULT_MODEL_PATH.read_text().replace("max_element_length = 0.05",
                                                    "max_element_length = 0.2")
    path = tmp_path / "coarse.toml"
    path.write_text(source)
    out = tmp_path / "h"
    assert main(["hunting", str(path), "--conicity", "0.2", "--contact", "centre",
                 "--sweep", "4",
                 "--speed-max", "200", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    rigid, _ = hunting.critical_speed(hunting.build_system(coarse, CENTRE, variant="rigid"),
                                      BRACKET)
    flexible, _ = hunting.critical_speed(hunting.build_system(coarse, CENTRE), BRACKET)
    # Printed to 3 decimals (5e-4 m/s), the command's own scan to Brent's xtol (1e-6 of a
    # bracket up to 199 m/s: 2e-4 m/s).
    for variant, expected in (("rigid", rigid), ("flexible", flexible)):
        printed = re.search(rf"{variant} +critical speed +([0-9.]+) m/s", text)
        assert float(printed.group(1)) == pytest.approx(expected, abs=2e-3), text
    assert (tmp_path / "h.png").stat().st_size > 10_000
    rows = (tmp_path / "h.csv").read_text().splitlines()
    assert rows[1].startswith("0.2,flexible,") and rows[2].startswith("0.2,rigid,")
    # omega = -V/r0, to 10 digits; the command's scan to 2e-4 m/s (above): 1.2e-6.
    assert float(rows[2].split(",")[3]) == pytest.approx(-rigid / 0.4785, rel=3e-6)
