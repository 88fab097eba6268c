"""The FMU's outputs computed from the full finite-element model by a second, independent
path: the README's port definitions written out again, and an exact integration of the
full model.

Nothing here uses the reduction, the stepping module, the port maps of
:mod:`wheelset.fe.ports` or the state-space module: only the assembled matrices
(:func:`wheelset.fe.assembly.assemble`, :func:`wheelset.fe.assembly.system_at`), the mesh
nodes and the model's own numbers.

Port definitions (README, "Ports"):

- Track frame ``x`` along the travel, ``y`` towards the left wheel, ``z`` up; axle
  ``x = -y_t``, ``y = x_t``, ``z = z_t``.  Node DOFs ``[u, v, w, phi, theta, psi]``:
  the translation ``(u, v, w)`` and the small rotation vector ``(phi, theta, psi)``
  about the axle's ``x, y, z``.
- A wheel's contact point lies ``rolling_radius = r`` below the wheel centre and
  ``contact_offset = a`` along the axle: ``rho = (a, 0, -r)`` in the axle frame.  It
  moves with the rigid wheel, ``d = t + rotation x rho``, mapped to the track frame.
- A track-frame contact force ``F`` loads the wheel node with the generalised force
  whose virtual work on any ``dq`` is ``F . d(dq)`` (so the input map is the transposed
  kinematics).
- ``F_{bearing}``: the force of the axle on the axle box, ``k q + c q'`` of the bearing's
  springs and dampers on the bearing node's translation, in the track frame.
- Displacement and torsion outputs are elastic: the rigid spin ``s`` (every node's
  ``phi = 1``) is removed with the mass-weighted projection
  ``q_el = q - s (s^T M q) / (s^T M s)``, so ``phi_{wheel}`` is measured from the
  polar-inertia-weighted mean spin of the whole wheelset.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from wheelset.fe.assembly import assemble, damping_spec, system_at

DOFS_PER_NODE = 6  # README: [u, v, w, phi, theta, psi]
TRANSLATION = slice(0, 3)
ROTATION = slice(3, 6)
SPIN = 3  # phi

#: Axle -> track: track x = axle y, track y = -axle x, track z = axle z.
AXLE_TO_TRACK = np.array([[0.0, 1.0, 0.0],
                          [-1.0, 0.0, 0.0],
                          [0.0, 0.0, 1.0]])
AXES = ("x", "y", "z")


def _node(nodes: np.ndarray, position: float) -> int:
    i = int(np.argmin(np.abs(nodes - position)))
    # Nodes by arithmetic on lengths, 1e-15 m off; the elements are centimetres long.
    assert abs(nodes[i] - position) < 1e-9, f"no mesh node at x = {position} m"
    return i


def contact_rows(n_dof: int, node: int, rolling_radius: float,
                 contact_offset: float) -> np.ndarray:
    """3 x n_dof: DOFs -> track-frame displacement of a contact point,
    ``d = t + b x rho`` with ``t = (u, v, w)``, the rotation vector
    ``b = (phi, theta, psi)`` and ``rho = (a, 0, -r)``; ``(b x rho)_i = b . (rho x e_i)``."""
    rho = np.array([contact_offset, 0.0, -rolling_radius])
    rows = np.zeros((3, n_dof))
    first = DOFS_PER_NODE * node
    for i, e in enumerate(np.eye(3)):
        rows[i, first + TRANSLATION.start:first + TRANSLATION.stop] = e
        rows[i, first + ROTATION.start:first + ROTATION.stop] = np.cross(rho, e)
    return AXLE_TO_TRACK @ rows


def bearing_rows(n_dof: int, node: int, bearing) -> tuple[np.ndarray, np.ndarray]:
    """``(P_q, P_v)``, 3 x n_dof each: the track-frame force of the axle on the axle box
    is ``P_q q + P_v q'``, from the model's bearing numbers (axle frame: axial ``u``,
    lateral ``v`` = track x, ``w`` = track z)."""
    def or_radial(k: float) -> float:  # the model file's default
        return bearing.radial_stiffness if math.isnan(k) else k

    k_x = or_radial(bearing.longitudinal_stiffness)
    k_z = or_radial(bearing.vertical_stiffness)
    k_axle = np.diag([bearing.axial_stiffness, k_x, k_z])
    c_axle = np.diag([0.0, bearing.radial_damping, bearing.radial_damping])
    first = DOFS_PER_NODE * node
    p_q, p_v = np.zeros((3, n_dof)), np.zeros((3, n_dof))
    p_q[:, first:first + 3] = AXLE_TO_TRACK @ k_axle
    p_v[:, first:first + 3] = AXLE_TO_TRACK @ c_axle
    return p_q, p_v


class FullModel:
    """The full FE model at one speed with the README's ports.

    Attributes
    ----------
    M, C, K : ndarray
        Dense second-order matrices at the speed (fixed frame).
    inputs : ndarray, shape (n_dof, m)
        Nodal loads of unit inputs, in the order ``F_{wheel}_{x,y,z}`` per wheel, then
        ``T_{disk}`` per disk.
    out_q, out_v : ndarray, shape (p, n_dof)
        Output = ``out_q q_el + out_v q_el'``.
    input_names, output_names : tuple of str
    spin : ndarray
        The rigid spin (every node's phi = 1).
    """

    def __init__(self, model, speed: float):
        matrices = assemble(model)
        system = system_at(matrices, speed, damping_spec(model))
        self.M, self.C, self.K = (a.toarray() for a in (system.M, system.C, system.K))
        n = self.M.shape[0]
        nodes = matrices.mesh.nodes
        inputs, out_q, out_v, in_names, out_names = [], [], [], [], []
        for disk in model.disks:
            if disk.rolling_radius is None:
                continue
            node = _node(nodes, disk.position)
            s = contact_rows(n, node, disk.rolling_radius, disk.contact_offset)
            twist = np.zeros((1, n))
            twist[0, DOFS_PER_NODE * node + SPIN] = 1.0
            inputs.append(s.T)
            # Displacements and torsion, then the same rates (q' through the same rows).
            out_q += [s, twist, np.zeros((4, n))]
            out_v += [np.zeros((4, n)), s, twist]
            in_names += [f"F_{disk.name}_{a}" for a in AXES]
            out_names += ([f"d_{disk.name}_{a}" for a in AXES] + [f"phi_{disk.name}"]
                          + [f"v_{disk.name}_{a}" for a in AXES]
                          + [f"phi_rate_{disk.name}"])
        for disk in model.disks:  # a torque about the axle x axis loads the disk's phi
            torque = np.zeros((n, 1))
            torque[DOFS_PER_NODE * _node(nodes, disk.position) + SPIN, 0] = 1.0
            inputs.append(torque)
            in_names.append(f"T_{disk.name}")
        for bearing in model.bearings:
            p_q, p_v = bearing_rows(n, _node(nodes, bearing.position), bearing)
            out_q.append(p_q)
            out_v.append(p_v)
            out_names += [f"F_{bearing.name}_{a}" for a in AXES]
        self.inputs = np.hstack(inputs)
        self.out_q, self.out_v = np.vstack(out_q), np.vstack(out_v)
        self.input_names, self.output_names = tuple(in_names), tuple(out_names)
        self.spin = np.zeros(n)
        self.spin[SPIN::DOFS_PER_NODE] = 1.0

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def elastic(self, q: np.ndarray) -> np.ndarray:
        """``q`` without its rigid spin (mass-weighted projection); ``q`` (n_dof,) or
        (n_dof, k)."""
        ms = self.M @ self.spin
        return q - np.multiply.outer(self.spin, ms @ q / (ms @ self.spin))

    def outputs(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The port outputs of displacement ``q`` and velocity ``v`` (columns: states)."""
        return self.out_q @ self.elastic(q) + self.out_v @ self.elastic(v)

    def zoh(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold step of the first-order form ``z = [q, q']`` over ``h``
        [s]: one exponential of ``[[A, B], [0, 0]] h``."""
        n, m = self.n_dof, self.inputs.shape[1]
        m_inv = np.linalg.inv(self.M)
        big = np.zeros((2 * n + m, 2 * n + m))
        big[:n, n:2 * n] = np.eye(n) * h
        big[n:2 * n, :n] = -m_inv @ self.K * h
        big[n:2 * n, n:2 * n] = -m_inv @ self.C * h
        big[n:2 * n, 2 * n:] = m_inv @ self.inputs * h
        e = sla.expm(big)
        return e[:2 * n, :2 * n], e[:2 * n, 2 * n:]

    def response(self, forces: np.ndarray, h: float) -> np.ndarray:
        """Outputs after each step from rest, ``forces[k]`` held over step ``k``;
        shape ``(steps, p)``."""
        ad, bd = self.zoh(h)
        n = self.n_dof
        z = np.zeros(2 * n)
        states = []
        for u in forces:
            z = ad @ z + bd @ u
            states.append(z)
        states = np.array(states).T
        return self.outputs(states[:n], states[n:]).T

    def static(self) -> np.ndarray:
        """Static outputs of unit inputs with the rigid spin's load balanced by its
        inertia (``P f``, ``P = I - M s s^T / (s^T M s)``); shape ``(p, m)``."""
        ms = self.M @ self.spin
        relieved = self.inputs - np.outer(ms, self.spin @ self.inputs) / (ms @ self.spin)
        # The spin is K's only null vector: hold it with a term that no elastic
        # solution feels (s^T M q_el = 0).
        held = self.K + np.outer(ms, ms) / (ms @ self.spin) * np.abs(self.K).max()
        q = self.elastic(np.linalg.solve(held, relieved))
        return self.out_q @ q
