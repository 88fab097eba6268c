"""Hertz's normal contact of a wheel on a rail: the contact ellipse, the approach and the
linearised normal stiffness, from the two surfaces' curvatures and the wheel load.

Geometry
--------
In the contact point the gap between the undeformed surfaces is, to second order,
``h(x, y) = A x^2 + B y^2`` with ``x`` along the rail (rolling direction) and ``y``
across it.  For a coned (or worn, but locally flat across) wheel tread of rolling radius
``r0`` on a straight rail whose head has the crown radius ``R`` across::

    A = 1 / (2 r0),        B = 1 / (2 R)

(each body's two principal curvature directions lie along ``x`` and ``y``, so the sums
need no angle).  Both bodies are steel: ``1/E* = 2 (1 - nu^2) / E``.

The ellipse
-----------
Under the normal load ``P`` the contact patch is an ellipse of semi-axes ``a`` (along
the direction of the smaller curvature) and ``b <= a``, eccentricity ``e^2 = 1 -
b^2/a^2``, carrying the pressure ``p0 sqrt(1 - x^2/a^2 - y^2/b^2)`` with ``p0 = 3 P /
(2 pi a b)``.  Matching the surface displacement of that pressure on an elastic
half-space to the gap (Johnson, *Contact Mechanics*, 1985, section 4.2) gives, with the
complete elliptic integrals ``K(e)`` and ``E(e)`` of the parameter ``m = e^2``::

    A_small / A_large = (K - E) / (E / (1 - e^2) - K)       (fixes e)
    a^3 = 3 P (K - E) / (2 pi E* e^2 A_small)
    delta = 3 P K / (2 pi E* a)                              (the approach)

and ``P`` grows as ``delta^(3/2)``, so the linearised normal stiffness about the static
load is ``k = dP/d delta = 3 P / (2 delta)``.  For ``A = B`` the ellipse is the circle
``a^3 = 3 P R_e / (4 E*)`` with ``R_e = 1 / (2 A)``.

``(K - E) / e^2`` is evaluated as Carlson's ``R_D(0, 1 - e^2, 1) / 3`` (scipy's
``elliprd``; ``K`` is scipy's ``ellipk``), which keeps its digits as the ellipse becomes a
circle, where ``K - E`` loses them to cancellation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.optimize import brentq
from scipy.special import ellipk, elliprd

#: Steel of wheel and rail.
STEEL_YOUNGS_MODULUS = 2.1e11  #: [Pa]
STEEL_POISSON_RATIO = 0.3


@dataclass(frozen=True)
class HertzContact:
    """The Hertz contact of one wheel on its rail.

    ``a`` lies along the rolling direction ``x`` when the wheel's rolling curvature is the
    smaller one (``r0 > R``), across otherwise: ``a_x`` and ``b_y`` name the semi-axes by
    direction.
    """

    a_x: float  #: semi-axis along the rail [m]
    b_y: float  #: semi-axis across the rail [m]
    approach: float  #: the two bodies' mutual approach delta [m]
    normal_stiffness: float  #: dP/d delta at the load [N/m]
    max_pressure: float  #: p0 [Pa]
    eccentricity: float  #: e of the ellipse, 0 for a circle

    @property
    def ratio(self) -> float:
        """``a/b`` with ``a`` along the rail and ``b`` across it (Kalker's ``a/b``)."""
        return self.a_x / self.b_y


def effective_modulus(youngs_modulus: float = STEEL_YOUNGS_MODULUS,
                      poisson_ratio: float = STEEL_POISSON_RATIO) -> float:
    """``E*`` of two bodies of the same material [Pa]: ``E / (2 (1 - nu^2))``."""
    return youngs_modulus / (2.0 * (1.0 - poisson_ratio ** 2))


def _d(m: float) -> float:
    """``(K(m) - E(m)) / m`` without the cancellation of the difference near ``m = 0``:
    ``R_D(0, 1 - m, 1) / 3``, Carlson's symmetric integral (scipy's ``elliprd``)."""
    return float(elliprd(0.0, 1.0 - m, 1.0)) / 3.0


def eccentricity(curvature_ratio: float) -> float:
    """``e`` of the contact ellipse for ``A_small / A_large`` in ``(0, 1]``."""
    q = float(curvature_ratio)
    if not 0.0 < q <= 1.0:
        raise ValueError(f"curvature ratio: expected in (0, 1], found {q!r}")
    if q == 1.0:
        return 0.0

    def mismatch(m: float) -> float:  # m = e^2
        # (K - E) / (E / (1 - m) - K) with both differences written through D = (K - E)/m
        # (E / (1 - m) - K = m (K - D) / (1 - m)): no cancellation anywhere in (0, 1).
        d = _d(m)
        return (1.0 - m) * d / (float(ellipk(m)) - d) - q

    # The ratio falls from 1 at m = 0 to 0 at m = 1 (like 1 - 3 m / 4 near 0).
    return math.sqrt(brentq(mismatch, 0.0, 1.0 - 1e-16, xtol=1e-300, rtol=1e-15))


def hertz_contact(load: float, rolling_radius: float, crown_radius: float,
                  youngs_modulus: float = STEEL_YOUNGS_MODULUS,
                  poisson_ratio: float = STEEL_POISSON_RATIO) -> HertzContact:
    """Hertz's ellipse, approach and normal stiffness of a wheel of ``rolling_radius``
    [m] pressed by ``load`` [N] onto a rail head of ``crown_radius`` [m]."""
    for name, value in (("load", load), ("rolling_radius", rolling_radius),
                        ("crown_radius", crown_radius), ("youngs_modulus", youngs_modulus)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: expected a positive number, found {value!r}")
    if not 0.0 <= poisson_ratio < 0.5:
        raise ValueError(f"poisson_ratio: expected in [0, 0.5), found {poisson_ratio!r}")
    along, across = 0.5 / rolling_radius, 0.5 / crown_radius
    small, large = min(along, across), max(along, across)
    e_star = effective_modulus(youngs_modulus, poisson_ratio)
    e = eccentricity(small / large)
    m = e * e
    major = (3.0 * load * _d(m) / (2.0 * math.pi * e_star * small)) ** (1.0 / 3.0)
    minor = major * math.sqrt(1.0 - m)
    approach = 3.0 * load * ellipk(m) / (2.0 * math.pi * e_star * major)
    a_x, b_y = (major, minor) if along <= across else (minor, major)
    return HertzContact(a_x=float(a_x), b_y=float(b_y), approach=float(approach),
                        normal_stiffness=float(1.5 * load / approach),
                        max_pressure=float(3.0 * load / (2.0 * math.pi * major * minor)),
                        eccentricity=float(e))
