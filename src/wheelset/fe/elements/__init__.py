"""Element matrices: pure functions of geometry and material.

Every node carries six DOFs in the paper's order ``[u, v, w, phi, theta, psi]``: axial,
two lateral deflections, torsion and the two bending rotations, with ``psi = v'`` and
``theta = -w'``.  ``(theta, psi)`` is the rotation vector's (y, z) part, so a rotation
about the axle turns ``(theta, psi)`` exactly as it turns ``(v, w)``.
"""

DOFS_PER_NODE = 6
U, V, W, PHI, THETA, PSI = range(DOFS_PER_NODE)
DOF_NAMES = ("u", "v", "w", "phi", "theta", "psi")
