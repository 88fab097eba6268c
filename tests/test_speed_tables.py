"""Speed tables: Chebyshev interpolation of the exact step matrix over the speed range
(:mod:`wheelset.reduction.stepping`), against matrix exponentials computed directly."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from wheelset.fmu import FmuBuildError, checked_table
from wheelset.reduction.stepping import (SpeedTable, Stepper, TableStepper, chebyshev_weights,
                               fit_table, table_error)


def oscillator():
    """A damped oscillator whose frequency and damping change with speed."""
    A0 = np.array([[0.0, 1.0], [-900.0, -4.0]])
    A1 = np.array([[0.0, 0.0], [0.5, -0.02]])
    return A0, A1, np.array([[0.0], [1.0]])


def exact(A0, A1, B, speed, h):
    """``[Ad | Bd]`` from one scipy matrix exponential of the augmented matrix."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = (A0 + speed * A1) * h, B * h
    return sla.expm(big)[:n]


def test_chebyshev_weights_are_cosines():
    theta = 0.7
    # The three-term recurrence to degree 6: some degree^2 eps at worst (measured 0.6 eps).
    np.testing.assert_allclose(chebyshev_weights(6, np.cos(theta)),
                               np.cos(np.arange(7) * theta), rtol=1e-13)


def test_table_error_converges_spectrally_with_degree():
    A0, A1, B = oscillator()
    speeds = np.linspace(-100.0, 100.0, 41)
    errors = [SpeedTable.fit(A0, A1, B, 0.01, 100.0, d).error(A0, A1, B, speeds)
              for d in (2, 4, 6)]
    # Measured 9.3e-7, 4.4e-12, 2.6e-15: the truncation falls 2e5-fold per two degrees, so
    # degree 6 is at the round-off of expm, a few eps of the unit-sized step matrix.
    assert errors[0] > 1e3 * errors[2] and errors[1] > 10 * errors[2]
    assert errors[2] < 1e-13


def test_table_is_exact_at_its_points_and_meets_the_tolerance_between():
    A0, A1, B = oscillator()
    table, error = fit_table(A0, A1, B, 0.01, 100.0)
    # TABLE_TOLERANCE, at the check speeds and between them (measured 2.5e-15).
    assert error <= 1e-12
    for speed in np.random.default_rng(1).uniform(-100.0, 100.0, 25):
        assert table_error(table.matrices(speed), exact(A0, A1, B, speed, 0.01), 2) < 1e-12


def test_fit_table_gives_up_when_no_degree_meets_the_tolerance():
    A0, A1, B = oscillator()
    table, error = fit_table(A0, A1, B, 0.01, 100.0, tolerance=0.0, max_degree=10)
    assert table is None and error > 0.0


def test_table_stepper_steps_like_the_exact_stepper_and_exactly_outside_the_range():
    A0, A1, B = oscillator()
    tabled, plain = TableStepper(A0, A1, B, speed_max=100.0), Stepper(A0, A1, B)
    x_t = x_p = np.array([1e-3, 0.0])
    for k in range(200):
        speed = -100.0 + k  # a run-up across the range: every step a new speed
        x_t = tabled.step(x_t, np.array([0.5]), speed, 0.01)
        x_p = plain.step(x_p, np.array([0.5]), speed, 0.01)
    # 200 steps of a table 2.5e-15 from the exact step (measured; its tolerance is 1e-12)
    # on a decaying oscillator: measured 5e-15; atol for a component near zero (|x| ~ 1e-4).
    np.testing.assert_allclose(x_t, x_p, rtol=1e-11, atol=1e-14)
    assert tabled.discretisations == 0
    for count, speed in enumerate((150.0, -150.0), start=1):  # 1.5 speed_max, either sign
        Ad, Bd = tabled.matrices(speed, 0.01)  # beyond the table: the exact exponential
        assert tabled.discretisations == count
        # The same expm of the same matrix (scipy's here and there): round-off only.
        np.testing.assert_allclose(np.hstack([Ad, Bd]), exact(A0, A1, B, speed, 0.01),
                                   rtol=0, atol=1e-14)


def test_default_model_table_at_the_default_step(reduced_for_fmu):  # noqa: F811
    check = checked_table(reduced_for_fmu, 1e-4)
    # TABLE_TOLERANCE, here and at speeds off the check grid.
    assert check.worst_error <= 1e-12 and check.speeds >= 1000
    assert check.table.degree <= 8
    r = reduced_for_fmu
    for speed in (-700.0, -123.4, 0.0, 453.73, 699.9):
        phi = exact(r.A0, r.A1, r.B, speed, 1e-4)
        assert table_error(check.table.matrices(speed), phi, r.n_states) < 1e-12


def test_a_table_missing_its_tolerance_fails_the_build(reduced_for_fmu,  # noqa: F811
                                                      monkeypatch):
    """A tolerance no table meets fails the build, naming the step (the exact step's own
    accuracy, which would raise the tolerance to what can be checked, set aside)."""
    import wheelset.fmu.options as options

    monkeypatch.setattr(options, "reference_accuracy", lambda reduced, h: 0.0)
    with pytest.raises(FmuBuildError, match="speed table at h = 0.0001 s"):
        checked_table(reduced_for_fmu, 1e-4, grid=11, tolerance=1e-18)


def test_a_tolerance_below_what_the_exact_step_is_known_to_is_raised(reduced_for_fmu):  # noqa: F811
    """The wheelset's exact step is known to round-off (scipy's exponential and the cube
    of its exponential of a third agree to some 1e-13 at 1e-4 s), so its table is held
    to 1e-12; a tolerance of 1e-18 is raised to four times that agreement, and the
    table meets it."""
    from wheelset.fmu.options import REFERENCE_MARGIN, reference_accuracy
    from wheelset.reduction.stepping import TABLE_TOLERANCE

    accuracy = reference_accuracy(reduced_for_fmu, 1e-4)
    assert 1e-16 < accuracy < TABLE_TOLERANCE / REFERENCE_MARGIN
    assert checked_table(reduced_for_fmu, 1e-4, grid=11).tolerance == TABLE_TOLERANCE
    check = checked_table(reduced_for_fmu, 1e-4, grid=11, tolerance=1e-18)
    assert check.tolerance == pytest.approx(REFERENCE_MARGIN * accuracy)
    assert check.worst_error <= check.tolerance
