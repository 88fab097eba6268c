"""The monolithic finite-element references of the systems: a closed loop's history, a
hunting system's linear model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import coupled, hunting
from .description import WHEELSET, SystemDescription, recorded_outputs
from .run import History


def monolithic_history(desc: SystemDescription, times: np.ndarray) -> History:
    """The monolithic finite-element reference at ``times`` with the same column names
    as a run (:func:`~.recorded_outputs`), for either cut (the physics is the same; the
    rails, the excitation, are left out)."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    grid = np.concatenate([[0.0], np.asarray(times, float)])
    y = coupled.response(closed, grid)[1:]
    names = closed.system.output_names
    columns, out_names = [], []
    for element, outputs in recorded_outputs(desc).items():
        for n in outputs:
            if element == WHEELSET and n.startswith("F_rail_"):  # the contact inside
                wheel, axis = n[len("F_rail_"):].rsplit("_", 1)
                key = f"{wheel}.F_{axis}"
            elif element == WHEELSET:
                key = n
            elif n.startswith("r_"):  # the rail, the loop's excitation
                continue
            else:
                wheel_or_bearing = element.split("_", 1)[1]
                key = f"{wheel_or_bearing}.{n}"
            columns.append(y[:, names.index(key)])
            out_names.append(f"{element}.{n}")
    return History(np.asarray(times, float), tuple(out_names), np.column_stack(columns))


def hunting_reference(desc: SystemDescription, compressed_axle: bool = True,
                      suspended: bool = True) -> hunting.HuntingSystem:
    """The monolithic hunting model (:mod:`wheelset.vehicle.hunting`, the full
    finite-element wheelset) of a rolling-contact description: the contact on the cone
    with the description's parameters as it computed them (both wheels share them) and
    its primary suspension (both journals share it).

    ``compressed_axle=False`` leaves out the geometric stiffness of the axle between the
    wheels, which the normal loads' lateral parts compress: the model as the
    co-simulation has it (the wheelset FMU is linear about the unloaded axle; the
    rolling contacts carry every other term).  ``suspended=False`` leaves out the
    primary suspension (the wheelset alone on its contacts).

    Raises
    ------
    ValueError
        For a description of another contact model, or whose wheels or journals have
        different parameters.
    """
    if desc.contact_model != "rolling":
        raise ValueError(f"{desc.source}: contact_model {desc.contact_model!r}: the hunting "
                         "reference needs the rolling contact")
    geometry = ("rolling_radius", "semi_distance", "contact_offset", "side")
    contacts = [{k: v for k, v in dataclasses.asdict(c).items() if k not in geometry}
                for c in desc.contacts.values()]
    suspensions = [dataclasses.asdict(s) for s in desc.suspensions.values()]
    for kind, values in (("contact", contacts), ("suspension", suspensions)):
        if any(v != values[0] for v in values):
            raise ValueError(f"{desc.source}: {kind}: the hunting reference needs the same "
                             "parameters at both wheels and both journals")
    c, s = contacts[0], suspensions[0]
    system = hunting.build_system(desc.model, hunting.Contact(
        conicity=c["conicity"], axle_load=c["axle_load"],
        longitudinal_creep=c["longitudinal_creep"], lateral_creep=c["lateral_creep"],
        normal_stiffness=c["normal_stiffness"], on_cone=True,
        contact_angle=c["contact_angle"], spin_creep=c["spin_creep"],
        spin_moment_creep=c["spin_moment_creep"],
        yaw_gravitational_stiffness=c["yaw_gravitational_stiffness"]), hunting.Suspension(
        s["stiffness_x"], s["stiffness_y"], s["stiffness_z"], s["damping_x"], s["damping_y"],
        s["damping_z"]) if suspended else hunting.Suspension(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    if compressed_axle:
        return system
    load = 0.5 * system.contact.axle_load
    axle = hunting._axle_under_axial_force(system.matrices, system.geometry.wheel_nodes,
                                           -load * math.tan(system.contact.angle))
    return dataclasses.replace(system, K_fixed=(system.K_fixed - axle).tocsr())


@dataclasses.dataclass(frozen=True)
class RollingInsideReference:
    """The full finite-element wheelset rolling on a description's contacts with no
    suspension, its spin held: the monolithic model of a wheelset FMU with its rolling
    contact inside (:func:`wheelset.vehicle.embedded_contact.with_rolling_contact`).
    Build with :func:`rolling_inside_reference`."""

    system: hunting.HuntingSystem  #: no suspension, the axle not compressed
    basis: np.ndarray  #: ``T``, the motions M-orthogonal to the rigid spin (n_dof, n_dof - 1)

    def second_order(self, omega: float):
        """``M q'' + C q' + K q = 0`` in the coordinates of :attr:`basis` at the spin
        speed ``omega`` [rad/s] (forward travel, ``omega < 0``), as a
        :class:`~wheelset.fe.assembly.SecondOrderSystem` with the five rigid motions
        other than the spin."""
        return self._systems(omega)[1]

    def _systems(self, omega: float):
        """``(on the mesh, in the basis)``: the system at ``omega`` both ways."""
        import scipy.sparse as sp

        from ...fe.assembly import SecondOrderSystem, rigid_motions

        T = self.basis
        lin = hunting.linear_model(self.system, -omega * self.system.geometry.rolling_radius)
        M, C, K = (T.T @ (X @ T) for X in (lin.M, lin.C, lin.K))
        M = 0.5 * (M + M.T)
        rigid = rigid_motions(self.system.matrices.mesh.nodes)[:, [0, 2, 3, 4, 5]]
        in_basis = np.linalg.solve(M, T.T @ (self.system.matrices.M @ rigid))
        return lin, SecondOrderSystem(M=sp.csr_matrix(M), C=sp.csr_matrix(C),
                                      K=sp.csr_matrix(K), speed=float(omega),
                                      frame="inertial", rigid_motions=in_basis)

    def modes_below(self, omega: float, band: float) -> tuple[np.ndarray, tuple]:
        """The eigenvalues below ``band/2`` [Hz] at ``omega`` [rad/s], one of each
        conjugate pair, sorted by ``|lambda|``, and their kinds
        (:func:`wheelset.fe.eigen.classify` of the shapes on the mesh); the free
        longitudinal translation's zero (``|lambda| <= 1`` 1/s) left out.  For
        :func:`wheelset.fmu.validation.validate`'s ``full_system``."""
        from ...fe.eigen import classify, state_matrix

        nodal, projected = self._systems(omega)
        lam, V = np.linalg.eig(state_matrix(projected))
        keep = (lam.imag >= 0) & (np.abs(lam) > 1.0) & (np.abs(lam) < np.pi * band)
        order = np.flatnonzero(keep)[np.argsort(np.abs(lam[keep]), kind="stable")]
        k = self.basis.shape[1]
        shapes = self.basis @ V[:k, order]
        kinds, _ = classify(lam[order], shapes, nodal)
        return lam[order], tuple(kinds)

    def state_matrix(self, omega: float) -> np.ndarray:
        """``[[0, I], [-M^-1 K, -M^-1 C]]`` of :meth:`second_order` [1/s]."""
        from ...fe.eigen import state_matrix

        return state_matrix(self.second_order(omega))


def rolling_inside_reference(desc: SystemDescription) -> RollingInsideReference:
    """The monolithic model of the wheelset rolling on the contacts of the
    rolling-contact description ``desc`` with the contact inside: its hunting reference
    (:func:`hunting_reference`) with no suspension (the FMU's journals are force
    inputs), the axle not compressed (the FMU is linear about the unloaded axle) and the
    spin held (the FMU's spin is its input ``omega``; its reduced basis spans no spin)."""
    import scipy.linalg as sla

    from ...fe.assembly import rigid_motions

    built = hunting_reference(desc, compressed_axle=False, suspended=False)
    spin = rigid_motions(built.matrices.mesh.nodes)[:, [1]]
    return RollingInsideReference(system=built,
                                  basis=sla.null_space((built.matrices.M @ spin).T))
