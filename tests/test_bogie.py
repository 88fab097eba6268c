"""Hunting of a bogie (:mod:`wheelset.vehicle.bogie`): with rigid wheelsets against the
bogie's equations of motion written out here (two rigid coned wheelsets from
tests/rigid_body.py, the frame's lateral, bounce, roll and yaw, the primary springs
between journals and frame, the secondary springs to the car body); the parameter file
and its errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import DEFAULT_MODEL_PATH
from rigid_body import (journal_offsets, largest_growth, moving_eigenvalues, point_displacement,
                        rigid_wheelset_matrices)
from wheelset.exceptions import ModelError
from wheelset.fe.model import load_model
from wheelset.vehicle import bogie, hunting

BOGIE_FILE = DEFAULT_MODEL_PATH.parents[1] / "systems" / "bogie.toml"


@pytest.fixture(scope="module")
def model():
    return load_model(DEFAULT_MODEL_PATH)


@pytest.fixture(scope="module")
def passenger():
    return bogie.load_bogie(BOGIE_FILE)


def bogie_equations(model, contact, b, speed):
    """``(M, C, K)`` of the bogie with rigid wheelsets, ``(wheelset 1, wheelset 2,
    y_f, z_f, theta_f, psi_f)``: each wheelset's rigid-body equations without
    suspension, the frame's inertia, the primary springs on the journal's motion less
    the frame point's ``(-Y psi_f, y_f + X psi_f, z_f + Y theta_f)``, and the secondary
    springs to the fixed car body."""
    blocks = [rigid_wheelset_matrices(model, contact, hunting.NO_SUSPENSION, speed)
              for _ in range(2)]
    n = 16
    M, C, K = (np.zeros((n, n)) for _ in range(3))
    for k, (Mw, Cw, Kw) in enumerate(blocks):
        s = slice(6 * k, 6 * k + 6)
        M[s, s], C[s, s], K[s, s] = Mw, Cw, Kw
    M[12:, 12:] = np.diag([b.frame_mass, b.frame_mass, b.frame_roll_inertia,
                           b.frame_yaw_inertia])
    p = b.primary
    for k, X in enumerate((0.5 * b.wheelbase, -0.5 * b.wheelbase)):
        for Y in journal_offsets(model):
            rows = np.zeros((3, n))
            rows[:, 6 * k:6 * k + 6] = point_displacement(Y, 0.0)
            rows[:, 12:] -= np.array([[0, 0, 0, -Y], [1, 0, 0, X], [0, 1, Y, 0]])
            K += rows.T @ np.diag(p.stiffness) @ rows
            C += rows.T @ np.diag(p.damping) @ rows
    d = b.secondary_semi_spacing
    K[12:, 12:] += np.diag([b.secondary_lateral_stiffness, 2 * b.secondary_vertical_stiffness,
                            2 * b.secondary_vertical_stiffness * d ** 2,
                            b.secondary_yaw_stiffness])
    C[12:, 12:] += np.diag([b.secondary_lateral_damping, 2 * b.secondary_vertical_damping,
                            2 * b.secondary_vertical_damping * d ** 2,
                            b.secondary_yaw_damping])
    return M, C, K


def contact_on_cone(conicity):
    return hunting.Contact(conicity=conicity, on_cone=True, normal_stiffness=1e14,
                           longitudinal_creep=1.6e7, lateral_creep=1.46e7, spin_creep=4.36e4)


@pytest.mark.parametrize("conicity", [0.05, 0.2, 0.4])
def test_rigid_bogie_equals_its_equations(model, passenger, conicity):
    """Eigenvalues at one speed, and the critical speed."""
    contact = contact_on_cone(conicity)
    system = bogie.build_bogie(model, passenger, contact, "rigid")
    speed = 60.0
    moving = moving_eigenvalues(*bogie_equations(model, contact, passenger, speed))
    found = bogie.modes_at(system, speed, hunting.HuntingOptions(count=32)).eigenvalues
    # The creepage statements' gap difference, W / k_N at 1e14 N/m: a few 1e-7 of
    # |lambda| (the single wheelset's test); the contacts' 1e14 beside the frame's
    # 1e5 springs keep the dense solve's round-off below it.
    # (The 32 lowest reach the hunting modes; the contacts' bounce and roll, near 1e5
    # rad/s, lie beyond them.)
    for lam in moving[np.abs(moving) < 2e3]:
        assert np.min(np.abs(found - lam)) < 5e-7 * abs(lam), (lam, found)

    def growth(v):
        return largest_growth(*bogie_equations(model, contact, passenger, v))

    options = hunting.HuntingOptions(count=16, speed_min=20.0, speed_max=335.0,
                                     scan=hunting.ScanOptions(grid=32, xtol=1e-9))
    critical, _ = bogie.critical_speed(system, options)
    assert critical is not None
    reference = brentq(growth, critical * 0.99, critical * 1.01, xtol=1e-10)
    assert critical == pytest.approx(reference, rel=1e-6)


def test_the_bogie_file_names_its_sources(passenger):
    text = BOGIE_FILE.read_text()
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith(("#", "source", "[")):
            assert "[M]" in line or "[C]" in line, line
    assert "Iwnicki" in passenger.source


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("mass = 2615.0", "mass = -1.0"),
     r"\[frame\] mass: expected a number > 0, found -1.0"),
    (lambda t: t.replace("cz = 4.0e3", "cz = -4.0e3"),
     r"\[primary\] cz: expected a number >= 0, found -4000.0"),
    (lambda t: t.replace("ky = 3.88e6", "kyy = 3.88e6"), r"\[primary\]: unknown keys kyy; "
                                                          r"missing keys ky"),
    (lambda t: t.replace("wheelbase = 2.56", 'wheelbase = "long"'),
     r"\[frame\] wheelbase: expected a number > 0, found 'long'"),
    (lambda t: t.replace("[secondary]", "[secondry]"), r"\[secondary\]: expected a table"),
])
def test_bad_bogie_file(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(edit(BOGIE_FILE.read_text()))
    with pytest.raises(ModelError, match=rf"{path}: .*{message}"):
        bogie.load_bogie(path)


def test_cli_bogie_on_the_cone_with_computed_creep(tmp_path, capsys, passenger):
    """``wheelset hunting --crown-radius 0.3 --bogie FILE``: the coefficients it
    prints are Kalker's from the Hertz ellipse (tests/test_kalker.py), the bogie's
    critical speeds are the library bogie's stability limits, with rigid wheelsets and
    with the reduced flexible ones of the band it names, and the CSV carries them."""
    from wheelset.cli import main
    from wheelset.vehicle.kalker import creep_coefficients

    coarse = tmp_path / "coarse.toml"  # the hunting speed is mesh-converged to 1e-8 there
    coarse.write_text(DEFAULT_MODEL_PATH.read_text().replace("max_element_length = 0.05",
                                                             "max_element_length = 0.2"))
    model = load_model(coarse)
    out = tmp_path / "h"
    assert main(["hunting", str(coarse), "--conicity", "0.2",
                 "--crown-radius", "0.3", "--bogie", str(BOGIE_FILE), "--bogie-band", "300",
                 "--sweep", "3", "--speed-max", "200", "--quiet", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    creep = creep_coefficients(0.5 * hunting.Contact().axle_load, 0.4785, 0.3)
    assert f"f11 = {creep.f11:.4g} N, f22 = {creep.f22:.4g} N, f23 = {creep.f23:.4g} N m" in text
    assert "contact on the cone" in text
    contact = hunting.Contact(conicity=0.2, on_cone=True, longitudinal_creep=creep.f11,
                              lateral_creep=creep.f22, spin_creep=creep.f23,
                              normal_stiffness=creep.hertz.normal_stiffness)
    systems = {"rigid": bogie.build_bogie(model, passenger, contact, "rigid"),
               "flexible": bogie.build_bogie(model, passenger, contact, "reduced",
                                             hunting.reduced_basis(model, 300.0))}
    printed = {}
    for variant, system in systems.items():
        found = re.search(rf"{variant} wheelsets +critical speed +([0-9.]+) m/s", text)
        printed[variant] = speed = float(found.group(1))
        # The printed speed is the library bogie's stability limit: stable 0.01 m/s
        # below it, a mode growing 0.01 m/s above (the print's 5e-4 m/s and the scan's
        # Brent tolerance, 2e-4 m/s, both well inside).
        options = hunting.HuntingOptions(count=16)
        assert bogie.least_damping_at(system, speed - 0.01, options) > 0, variant
        assert bogie.least_damping_at(system, speed + 0.01, options) < 0, variant
    rigid, flexible = printed["rigid"], printed["flexible"]
    rows = (tmp_path / "h.csv").read_text().splitlines()
    bogie_rows = [r for r in rows if ",bogie-" in r]
    assert [r.split(",")[1] for r in bogie_rows] == ["bogie-flexible", "bogie-rigid"]
    assert float(bogie_rows[1].split(",")[2]) == pytest.approx(rigid, abs=2e-3)
    # The flexible wheelsets lower the bogie's critical speed (5 % at 0.2).
    assert flexible < rigid
