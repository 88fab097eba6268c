"""Hertz's contact ellipse of a wheel on a rail (:mod:`wheelset.vehicle.hertz`) against
the closed form of a circular contact and against a second, independent computation:
the half-space displacement integrals of the Hertz pressure, integrated numerically and
solved for the two semi-axes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import fsolve

from wheelset.vehicle.hertz import effective_modulus, eccentricity, hertz_contact

#: A wheel load of a 23.5 t axle [N], the default wheelset's rolling radius [m] and a
#: rail head's crown radius (a new UIC 60 rail) [m].
LOAD, ROLLING_RADIUS, CROWN_RADIUS = 115267.5, 0.4785, 0.3
E, NU = 2.1e11, 0.3
#: brentq on the eccentricity to 4e-16 relative and a handful of flops after it: the
#: semi-axes to a few 1e-15; quad's default tolerance (1.5e-8 relative) and fsolve's
#: xtol bound the independent path.
CLOSED_FORM, INDEPENDENT = 1e-13, 1e-7


def displacement_integrals(a: float, b: float, load: float, e_star: float):
    """``(A, B, delta)`` that the Hertz pressure on an ``a`` by ``b`` ellipse makes: the
    surface displacement ``u = delta - A x^2 - B y^2`` under it, each a potential
    integral (Johnson, Contact Mechanics, eq. 3.36 with its p0 = 3 P / (2 pi a b))."""
    c = 3.0 * load / (4.0 * math.pi * e_star)

    def integral(pa: float, pb: float) -> float:
        # w = t^2 removes the w^-1/2 singularity at 0
        value, _ = quad(lambda t: 2.0 / ((a * a + t * t) ** pa * (b * b + t * t) ** pb),
                        0.0, np.inf, epsabs=0.0, epsrel=1e-12, limit=200)
        return value

    return c * integral(1.5, 0.5), c * integral(0.5, 1.5), c * integral(0.5, 0.5)


def test_equal_radii_give_the_circle_of_the_closed_form():
    radius = 0.4
    c = hertz_contact(LOAD, radius, radius, E, NU)
    e_star = effective_modulus(E, NU)
    a = (3.0 * LOAD * radius / (4.0 * e_star)) ** (1.0 / 3.0)
    assert c.eccentricity == 0.0
    assert c.a_x == pytest.approx(a, rel=CLOSED_FORM)
    assert c.b_y == pytest.approx(a, rel=CLOSED_FORM)
    assert c.approach == pytest.approx(a * a / radius, rel=CLOSED_FORM)  # delta = a^2/R
    assert c.max_pressure == pytest.approx(3.0 * LOAD / (2.0 * math.pi * a * a),
                                           rel=CLOSED_FORM)


@pytest.mark.parametrize("rolling_radius, crown_radius", [
    (ROLLING_RADIUS, CROWN_RADIUS), (ROLLING_RADIUS, 0.08), (0.3, 0.46), (0.46, 0.4599)],
    ids=["wheel on a new rail", "worn rail head", "axes swapped", "nearly circular"])
def test_ellipse_solves_the_displacement_integrals(rolling_radius, crown_radius):
    c = hertz_contact(LOAD, rolling_radius, crown_radius, E, NU)
    e_star = effective_modulus(E, NU)
    A, B = 0.5 / rolling_radius, 0.5 / crown_radius

    def residual(axes):
        a, b = np.exp(axes)
        got_a, got_b, _ = displacement_integrals(a, b, LOAD, e_star)
        return [got_a / A - 1.0, got_b / B - 1.0]

    start = np.log([c.a_x * 1.1, c.b_y * 0.9])
    a, b = np.exp(fsolve(residual, start, xtol=1e-13))
    assert c.a_x == pytest.approx(a, rel=INDEPENDENT)
    assert c.b_y == pytest.approx(b, rel=INDEPENDENT)
    assert c.approach == pytest.approx(displacement_integrals(a, b, LOAD, e_star)[2],
                                       rel=INDEPENDENT)


def test_the_longer_axis_lies_along_the_smaller_curvature():
    wheel_on_rail = hertz_contact(LOAD, ROLLING_RADIUS, CROWN_RADIUS, E, NU)
    swapped = hertz_contact(LOAD, CROWN_RADIUS, ROLLING_RADIUS, E, NU)
    assert wheel_on_rail.a_x > wheel_on_rail.b_y  # r0 > R: longer along the rail
    assert (swapped.a_x, swapped.b_y) == (wheel_on_rail.b_y, wheel_on_rail.a_x)
    assert wheel_on_rail.ratio == pytest.approx(1.0 / swapped.ratio, rel=1e-15)


def test_load_scaling_and_the_normal_stiffness():
    """``a`` grows as ``P^(1/3)`` and ``delta`` as ``P^(2/3)``; the stiffness is the
    slope of ``P(delta)``, here by central differences at +-1e-4 of the load (the
    truncation error, delta''' h^2/6, is below 1e-8 relative)."""
    base = hertz_contact(LOAD, ROLLING_RADIUS, CROWN_RADIUS, E, NU)
    double = hertz_contact(8.0 * LOAD, ROLLING_RADIUS, CROWN_RADIUS, E, NU)
    assert double.a_x == pytest.approx(2.0 * base.a_x, rel=CLOSED_FORM)
    assert double.b_y == pytest.approx(2.0 * base.b_y, rel=CLOSED_FORM)
    assert double.approach == pytest.approx(4.0 * base.approach, rel=CLOSED_FORM)
    h = 1e-4 * LOAD
    up, down = (hertz_contact(LOAD + s, ROLLING_RADIUS, CROWN_RADIUS, E, NU).approach
                for s in (h, -h))
    assert base.normal_stiffness == pytest.approx(2.0 * h / (up - down), rel=1e-7)


def test_the_default_wheel_on_a_new_rail():
    """Sizes of the order every textbook quotes for a 23.5 t axle: a patch of about
    1.3 by 1 cm, a peak pressure near 1.2 GPa, a stiffness of the order of 1e9 N/m."""
    c = hertz_contact(LOAD, ROLLING_RADIUS, CROWN_RADIUS, E, NU)
    assert 4e-3 < c.b_y < c.a_x < 1e-2
    assert 0.8e9 < c.max_pressure < 1.6e9
    assert 0.8e9 < c.normal_stiffness < 3e9


@pytest.mark.parametrize("kwargs, message", [
    (dict(load=-1.0), "load: expected a positive number"),
    (dict(rolling_radius=0.0), "rolling_radius: expected a positive number"),
    (dict(crown_radius=float("nan")), "crown_radius: expected a positive number"),
    (dict(poisson_ratio=0.5), r"poisson_ratio: expected in \[0, 0.5\)"),
])
def test_bad_input_names_the_entry(kwargs, message):
    args = dict(load=LOAD, rolling_radius=ROLLING_RADIUS, crown_radius=CROWN_RADIUS,
                youngs_modulus=E, poisson_ratio=NU) | kwargs
    with pytest.raises(ValueError, match=message):
        hertz_contact(**args)


def test_eccentricity_bounds():
    assert eccentricity(1.0) == 0.0
    assert 0.0 < eccentricity(0.5) < eccentricity(0.1) < 1.0
    with pytest.raises(ValueError, match="curvature ratio"):
        eccentricity(1.5)


def test_eccentricity_of_a_nearly_circular_contact_is_the_series():
    """Where ``K - E`` alone would have lost its digits (it keeps 8 at m = e^2 = 1e-8):
    the curvature ratio's series, ``q = 1 - 3 m / 4 + O(m^2)``, gives ``m = 4 (1 - q) / 3``
    to ``O(m)`` relative; 1e-6 leaves room for brentq's 1e-15."""
    for one_minus_q in (7.4e-9, 7.6e-9, 3e-10):
        m = eccentricity(1.0 - one_minus_q) ** 2
        assert m == pytest.approx(4.0 * one_minus_q / 3.0, rel=1e-6), one_minus_q
