"""Rigid disk (wheel) at one node (paper, eq. 33-35, with the tilt entries of its spin
matrix corrected as docs/physics.md explains).

DOF order of the node ``[u, v, w, phi, theta, psi]``.  In the fixed frame the disk adds
its mass and a gyroscopic coupling of the tilts; the paper's rotating-frame ``G_D`` and
corrected ``K_Dw`` follow from these by the frame substitution (see
:mod:`wheelset.fe.assembly`), which the tests check.
"""

from __future__ import annotations

import numpy as np

from . import PSI, THETA


def mass(mass: float, polar_inertia: float, diametral_inertia: float) -> np.ndarray:
    """``M_D = diag(m, m, m, I0, I, I)``.

    Parameters
    ----------
    mass : float
        m [kg]
    polar_inertia : float
        I0 [kg m^2]
    diametral_inertia : float
        I [kg m^2]
    """
    return np.diag([mass, mass, mass, polar_inertia, diametral_inertia, diametral_inertia])


def gyroscopic(polar_inertia: float) -> np.ndarray:
    """Fixed-frame gyroscopic matrix per unit spin speed: ``I0`` couples theta and psi.

    The spin axis of the tilted disk is ``(1, psi, -theta)``; the rate of change of
    its angular momentum ``I0*W*(0, psi', -theta')`` gives ``G[theta, psi] = I0``,
    ``G[psi, theta] = -I0``.

    Parameters
    ----------
    polar_inertia : float
        I0 [kg m^2]
    """
    g = np.zeros((6, 6))
    g[THETA, PSI] = polar_inertia
    g[PSI, THETA] = -polar_inertia
    return g
