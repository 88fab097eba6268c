"""Linear bearing at one node: axial and lateral springs, lateral viscous damping."""

from __future__ import annotations

import numpy as np

from . import U, V, W


def stiffness(stiffness_y: float, stiffness_z: float, axial_stiffness: float) -> np.ndarray:
    """Diagonal 6x6 stiffness on ``u, v, w``.

    Parameters
    ----------
    stiffness_y : float
        Lateral stiffness along the axle y axis [N/m].
    stiffness_z : float
        Lateral stiffness along the axle z axis [N/m].
    axial_stiffness : float
        [N/m], 0 for a radial bearing.
    """
    k = np.zeros((6, 6))
    k[U, U] = axial_stiffness
    k[V, V] = stiffness_y
    k[W, W] = stiffness_z
    return k


def damping(radial_damping: float) -> np.ndarray:
    """Diagonal 6x6 lateral damping on ``v, w`` [N s/m]; stationary (does not spin)."""
    c = np.zeros((6, 6))
    c[V, V] = c[W, W] = radial_damping
    return c
