"""Track-frame ports of a wheelset: contact points of the wheels and bearing forces.

Frames
------
Axle frame (:mod:`wheelset.fe.elements`): ``x`` along the axle from its left end, node DOFs
``[u, v, w, phi, theta, psi]``.  Track frame (docs/physics.md): ``x_t`` longitudinal
(direction of travel), ``y_t`` lateral, ``z_t`` vertical up, right-handed.  The axle
lies across the track with its left end on the left, so ``y_t`` points from the right
wheel to the left one, against the axle ``x``::

    axle x = -y_t,   axle y = x_t,   axle z = z_t        (track d = (d_y, -d_x, d_z))

Contact point kinematics
------------------------
The contact point of a wheel lies ``contact_offset = a`` along the axle from the wheel
centre and ``rolling_radius = r`` below it, ``rho = (a, 0, -r)`` in the axle frame.  It
moves with the rigid wheel, ``d = t + rotation x rho`` with the rotation vector
``(phi, theta, psi)``::

    d_axle = (u - r*theta,  v + a*psi + r*phi,  w - a*theta)
    d_track = (v + a*psi + r*phi,  -u + r*theta,  w - a*theta)

so a row ``S`` (3 x 6) maps the wheel node's DOFs to the track-frame displacement.  A
contact force ``F`` (track frame) loads the node with ``S^T F`` (virtual work), which
makes force and displacement at one point reciprocal: a longitudinal force twists the
axle (torque ``r*F_x``), a lateral one pushes it axially and bends it (moment ``r*F_y``).

Bearing forces
--------------
The force that the axle exerts on the axle box through bearing ``j``: its spring and
damper force, ``k*q + c*q'`` on the bearing node's ``(u, v, w)``, in the track frame.  The
box is the fixed reference of the bearing spring.  A radial bearing has no axial
spring, so its ``F_{bearing}_y`` is identically zero; in the default model the left
bearing is radial-axial and holds the axle axially, the right one is radial.

Free journals
-------------
With ``supports="free"`` the bearing springs are not part of the model: each bearing
position is an interface point of the vehicle model's primary suspension.  The input
``F_{bearing}`` is the force on the axle from the axle box, applied on the axle
centreline at the bearing (the rows of :func:`contact_kinematics` with ``r = a = 0``,
by virtual work), and ``d_{bearing}``, ``v_{bearing}`` the journal's displacement and
velocity, track frame.  Displacements then include the wheelset's rigid-body motion
(translations and tilts); only the spin is outside, as the ``omega`` input.

A free wheelset also gives, per wheel, its rotation about the track axes ``x_t`` (the
tilt, axle ``theta``) and ``z_t`` (the yaw, axle ``psi``): outputs ``theta_{wheel}``,
``psi_{wheel}`` [rad] and their rates ``theta_rate_{wheel}``, ``psi_rate_{wheel}``
[rad/s], and takes the moments on the wheel about the same axes, inputs
``M_{wheel}_x``, ``M_{wheel}_z`` [N.m] (they load the wheel node's ``theta`` and
``psi``).  A contact on a coned tread needs them: its normal load turns with the tilt
and its creep and gravity moments act on the wheel (docs/hunting.md, "The contact on
the cone").

Torques
-------
``T_{disk}`` is a torque about the axle ``x`` axis on a disk (a wheel, a brake disc, a
gear): positive in the sense of positive ``omega``.  It loads the disk node's ``phi``.

Velocities
----------
``v_{wheel}_{x,y,z}`` and ``phi_rate_{wheel}`` are the same maps applied to ``q'``: the
velocity of the contact point as it moves with the elastic axle, and the torsion rate.

Torsion outputs
---------------
``phi_{wheel}`` is the wheel node's ``phi`` of the elastic displacement.  With inertia
relief (see :mod:`wheelset.reduction`) the elastic displacement is M-orthogonal to the
rigid spin, so ``phi`` is measured from the polar-inertia-weighted mean rotation angle of
the whole wheelset (shaft and disks), not from a point of the axle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .assembly import Mesh
from .elements import DOFS_PER_NODE, PHI, PSI, THETA, U, V, W
from .elements import bearing as bearing_element
from ..exceptions import ReductionError
from .model import Model

#: Track axis -> (axle DOF, sign) for translations: track x = axle y, y = -axle x, z = axle z.
TRACK_AXES = ("x", "y", "z")
_TRACK_FROM_AXLE = ((V, 1.0), (U, -1.0), (W, 1.0))


@dataclass(frozen=True)
class Ports:
    """Linear maps between the FE DOFs and the named ports.

    Attributes
    ----------
    input_map : ndarray, shape (n_dof, m)
        Nodal load of a unit force on each input port.
    displacement_map : ndarray, shape (p, n_dof)
        Part of each output proportional to the displacement ``q``.
    velocity_map : ndarray, shape (p, n_dof)
        Part of each output proportional to the velocity ``q'`` (bearing dampers).
    input_names, input_units, output_names, output_units : tuple of str
    """

    input_map: np.ndarray
    displacement_map: np.ndarray
    velocity_map: np.ndarray
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]


def contact_kinematics(rolling_radius: float, contact_offset: float) -> np.ndarray:
    """``S`` (3 x 6): wheel node DOFs -> track-frame displacement of its contact point.

    Parameters
    ----------
    rolling_radius : float
        r, contact point below the wheel centre [m].
    contact_offset : float
        a, contact point along the axle x from the wheel centre [m].

    Examples
    --------
    >>> S = contact_kinematics(0.5, 0.1)
    >>> S @ [0, 0, 0, 1e-3, 0, 0]          # twist phi: the contact point moves along x_t
    array([0.0005, 0.    , 0.    ])
    """
    r, a = rolling_radius, contact_offset
    s = np.zeros((3, DOFS_PER_NODE))
    s[0, V], s[0, PSI], s[0, PHI] = 1.0, a, r  # x_t = axle y
    s[1, U], s[1, THETA] = -1.0, r  # y_t = -axle x
    s[2, W], s[2, THETA] = 1.0, -a  # z_t = axle z
    return s


def bearing_force_map(stiffness: np.ndarray) -> np.ndarray:
    """3 x 6 rows of the track-frame force ``(F_x, F_y, F_z)`` from a 6 x 6 diagonal
    bearing matrix (stiffness or damping) on ``(u, v, w)``."""
    rows = np.zeros((3, DOFS_PER_NODE))
    for i, (dof, sign) in enumerate(_TRACK_FROM_AXLE):
        rows[i] = sign * stiffness[dof]
    return rows


def _unit_row(dof: int) -> np.ndarray:
    """The row (1 x 6) that picks one DOF of a node."""
    row = np.zeros((1, DOFS_PER_NODE))
    row[0, dof] = 1.0
    return row


def build_ports(model: Model, mesh: Mesh, supports: str = "ground") -> Ports:
    """The ports of a model.

    Inputs: ``F_{wheel}_{x,y,z}`` [N], contact forces; ``T_{disk}`` [N.m], torque about
    the axle ``x`` axis at every disk.  Outputs, per wheel: ``d_{wheel}_{x,y,z}`` [m],
    ``phi_{wheel}`` [rad], their rates ``v_{wheel}_{x,y,z}`` [m/s] and
    ``phi_rate_{wheel}`` [rad/s].  Per bearing, with ``supports="ground"``: the output
    ``F_{bearing}_{x,y,z}`` [N]; with ``supports="free"``: the input
    ``F_{bearing}_{x,y,z}`` [N] (force on the axle from the axle box) and the outputs
    ``d_{bearing}_{x,y,z}`` [m], ``v_{bearing}_{x,y,z}`` [m/s] of the journal; and per
    wheel the inputs ``M_{wheel}_{x,z}`` [N.m] (moments about ``x_t``, ``z_t``) and the
    outputs ``theta_{wheel}``, ``psi_{wheel}`` [rad], ``theta_rate_{wheel}``,
    ``psi_rate_{wheel}`` [rad/s] (the wheel's rotation about those axes).

    Raises
    ------
    ReductionError
        When the model has no wheel (no disk with a ``rolling_radius``): no contact port.
    """
    wheels = [(d, node) for d, node in zip(model.disks, mesh.disk_nodes) if d.is_wheel]
    if not wheels:
        raise ReductionError(f"{model.source}: the model has no wheel (a disk with "
                             "rolling_radius), so the reduced model would have no force "
                             "input port")
    n = mesh.n_dof
    inputs, in_names, in_units = [], [], []
    outputs_q, outputs_v, out_names, out_units = [], [], [], []

    def place(rows: np.ndarray, node: int) -> np.ndarray:
        full = np.zeros((rows.shape[0], n))
        full[:, DOFS_PER_NODE * node:DOFS_PER_NODE * (node + 1)] = rows
        return full

    twist = _unit_row(PHI)
    for disk, node in wheels:
        s = place(contact_kinematics(disk.rolling_radius, disk.contact_offset), node)
        inputs.append(s.T)
        in_names += [f"F_{disk.name}_{axis}" for axis in TRACK_AXES]
        in_units += ["N"] * 3
        motion = np.vstack([s, place(twist, node)])
        outputs_q += [motion, np.zeros_like(motion)]
        outputs_v += [np.zeros_like(motion), motion]
        out_names += ([f"d_{disk.name}_{axis}" for axis in TRACK_AXES] + [f"phi_{disk.name}"]
                      + [f"v_{disk.name}_{axis}" for axis in TRACK_AXES]
                      + [f"phi_rate_{disk.name}"])
        out_units += ["m", "m", "m", "rad", "m/s", "m/s", "m/s", "rad/s"]
    for disk, node in zip(model.disks, mesh.disk_nodes):
        inputs.append(place(twist, node).T)
        in_names.append(f"T_{disk.name}")
        in_units.append("N.m")
    if supports == "free":
        for disk, node in wheels:
            for axis, dof in (("x", THETA), ("z", PSI)):
                inputs.append(place(_unit_row(dof), node).T)
                in_names.append(f"M_{disk.name}_{axis}")
                in_units.append("N.m")
        for disk, node in wheels:
            tilt = place(np.vstack([_unit_row(THETA), _unit_row(PSI)]), node)
            outputs_q += [tilt, np.zeros_like(tilt)]
            outputs_v += [np.zeros_like(tilt), tilt]
            out_names += [f"theta_{disk.name}", f"psi_{disk.name}",
                          f"theta_rate_{disk.name}", f"psi_rate_{disk.name}"]
            out_units += ["rad", "rad", "rad/s", "rad/s"]
        journal = contact_kinematics(0.0, 0.0)  # the axle centreline at the bearing
        for b, node in zip(model.bearings, mesh.bearing_nodes):
            rows = place(journal, node)
            inputs.append(rows.T)
            in_names += [f"F_{b.name}_{axis}" for axis in TRACK_AXES]
            in_units += ["N"] * 3
            outputs_q += [rows, np.zeros_like(rows)]
            outputs_v += [np.zeros_like(rows), rows]
            out_names += ([f"d_{b.name}_{axis}" for axis in TRACK_AXES]
                          + [f"v_{b.name}_{axis}" for axis in TRACK_AXES])
            out_units += ["m"] * 3 + ["m/s"] * 3
    else:
        for b, node in zip(model.bearings, mesh.bearing_nodes):
            k = bearing_element.stiffness(b.stiffness_y, b.stiffness_z, b.axial_stiffness)
            c = bearing_element.damping(b.radial_damping)
            outputs_q.append(place(bearing_force_map(k), node))
            outputs_v.append(place(bearing_force_map(c), node))
            out_names += [f"F_{b.name}_{axis}" for axis in TRACK_AXES]
            out_units += ["N"] * 3
    return Ports(input_map=np.hstack(inputs), displacement_map=np.vstack(outputs_q),
                 velocity_map=np.vstack(outputs_v), input_names=tuple(in_names),
                 input_units=tuple(in_units), output_names=tuple(out_names),
                 output_units=tuple(out_units))
