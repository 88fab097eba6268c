"""Euler-Bernoulli shaft element (paper, eq. 9-22), 2 nodes, 12 DOFs.

DOF order ``[u1, v1, w1, phi1, theta1, psi1, u2, v2, w2, phi2, theta2, psi2]``.
Bending uses cubic Hermite shape functions, axial and torsion linear ones.  The matrices
are integrated by 4-point Gauss-Legendre quadrature, exact for these polynomials, from
the shape functions themselves: the sign conventions (``theta = -w'``) then follow from
one place instead of being typed into every entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import PHI, PSI, THETA, U, V, W

_GAUSS_POINTS, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)


@dataclass(frozen=True)
class CrossSection:
    """Properties of a hollow circular cross-section."""

    area: float  #: A [m^2]
    second_moment: float  #: J, diametral second moment of area [m^4]

    @property
    def polar_moment(self) -> float:
        """J_p = 2 J [m^4]."""
        return 2.0 * self.second_moment

    @classmethod
    def circular(cls, outer_diameter: float, inner_diameter: float = 0.0) -> "CrossSection":
        """Hollow circular section.

        Parameters
        ----------
        outer_diameter : float
            [m]
        inner_diameter : float
            [m], 0 for a solid section
        """
        d4 = outer_diameter**4 - inner_diameter**4
        return cls(area=np.pi / 4.0 * (outer_diameter**2 - inner_diameter**2),
                   second_moment=np.pi / 64.0 * d4)


def _shape_functions(s: float, length: float) -> dict[str, np.ndarray]:
    """Rows mapping the 12 element DOFs to fields and their x-derivatives at ``s = x/l``.

    Returns a dict with 1x12 rows for ``u, v, w, phi, theta, psi`` and the derivatives
    ``u', phi', v'', w''``.
    """
    l = length
    # Cubic Hermite functions in terms of (value, slope) at both ends, and derivatives.
    h = np.array([1 - 3 * s**2 + 2 * s**3, l * (s - 2 * s**2 + s**3),
                  3 * s**2 - 2 * s**3, l * (-s**2 + s**3)])
    dh = np.array([-6 * s + 6 * s**2, l * (1 - 4 * s + 3 * s**2),
                   6 * s - 6 * s**2, l * (-2 * s + 3 * s**2)]) / l
    ddh = np.array([-6 + 12 * s, l * (-4 + 6 * s), 6 - 12 * s, l * (-2 + 6 * s)]) / l**2
    lin = np.array([1 - s, s])
    dlin = np.array([-1.0, 1.0]) / l

    def row(dofs, values):
        r = np.zeros(12)
        r[list(dofs)] = values
        return r

    v_dofs = (V, PSI, 6 + V, 6 + PSI)  # slope of v is +psi
    w_dofs = (W, THETA, 6 + W, 6 + THETA)  # slope of w is -theta
    w_sign = np.array([1.0, -1.0, 1.0, -1.0])
    return {
        "u": row((U, 6 + U), lin), "du": row((U, 6 + U), dlin),
        "phi": row((PHI, 6 + PHI), lin), "dphi": row((PHI, 6 + PHI), dlin),
        "v": row(v_dofs, h), "psi": row(v_dofs, dh), "ddv": row(v_dofs, ddh),
        "w": row(w_dofs, w_sign * h), "theta": row(w_dofs, -w_sign * dh),
        "ddw": row(w_dofs, w_sign * ddh),
    }


def _integrate(length: float, integrand) -> np.ndarray:
    """Integrate ``integrand(shape_functions) -> 12x12`` over the element length."""
    total = np.zeros((12, 12))
    for xi, weight in zip(_GAUSS_POINTS, _GAUSS_WEIGHTS):
        total += weight * integrand(_shape_functions((xi + 1.0) / 2.0, length))
    return total * length / 2.0


def _outer(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    return np.outer(a, a if b is None else b)


def mass(length: float, section: CrossSection, density: float) -> np.ndarray:
    """Consistent mass matrix with rotary inertia (paper, eq. 16, integrals I1, I2, I4, I5).

    Parameters
    ----------
    length : float
        Element length [m].
    section : CrossSection
        Cross-section of the element.
    density : float
        rho [kg/m^3].

    Returns
    -------
    ndarray, shape (12, 12)
        Symmetric, positive definite [kg, kg m, kg m^2].
    """
    rho_a = density * section.area
    rho_j = density * section.second_moment
    rho_jp = density * section.polar_moment
    return _integrate(length, lambda n: (
        rho_a * (_outer(n["u"]) + _outer(n["v"]) + _outer(n["w"]))
        + rho_j * (_outer(n["theta"]) + _outer(n["psi"]))
        + rho_jp * _outer(n["phi"])))


def gyroscopic(length: float, section: CrossSection, density: float) -> np.ndarray:
    """Skew-symmetric gyroscopic matrix per unit spin speed, fixed frame.

    ``G`` enters the fixed-frame equation as ``W*G*q'``; the element's polar inertia
    ``rho*Jp`` per length couples the bending rotations:
    ``G = int rho*Jp (N_theta^T N_psi - N_psi^T N_theta) dx``.

    Parameters
    ----------
    length : float
        Element length [m].
    section : CrossSection
        Cross-section of the element.
    density : float
        rho [kg/m^3].

    Returns
    -------
    ndarray, shape (12, 12)
        Skew-symmetric [kg m^2].
    """
    rho_jp = density * section.polar_moment
    return _integrate(length, lambda n: rho_jp * (_outer(n["theta"], n["psi"])
                                                 - _outer(n["psi"], n["theta"])))


def stiffness(length: float, section: CrossSection, youngs_modulus: float,
              shear_modulus: float) -> np.ndarray:
    """Static stiffness matrix (paper, eq. 18, integrals I3, I6, I7).

    Parameters
    ----------
    length : float
        Element length [m].
    section : CrossSection
        Cross-section of the element.
    youngs_modulus : float
        E [Pa].
    shear_modulus : float
        G [Pa].

    Returns
    -------
    ndarray, shape (12, 12)
        Symmetric, positive semi-definite with six rigid-body modes [N/m, N, N m].
    """
    ea = youngs_modulus * section.area
    ej = youngs_modulus * section.second_moment
    gjp = shear_modulus * section.polar_moment
    return _integrate(length, lambda n: (
        ea * _outer(n["du"]) + ej * (_outer(n["ddv"]) + _outer(n["ddw"]))
        + gjp * _outer(n["dphi"])))
