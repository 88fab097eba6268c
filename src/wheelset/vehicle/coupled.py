"""Monolithic reference of the closed loop: the wheelset with its contact and suspension
springs and dampers attached, as one linear model.

The same connection graph as the co-simulation (``systems/``), with no delay: the
contact law and the suspension law of :mod:`wheelset.vehicle.track` close a linear system with
the ports of the free wheelset,

    x' = A x + B F,     y = C x     (outputs d, v at the contact points and journals)
    F = K_y y + K_r u               (u: rail positions and rates)

so ``A_loop = A + B K_y C`` and ``B_loop = B K_r``.  :func:`free_wheelset` gives the free
finite-element wheelset in that form (the whole mesh; the rigid spin, which neither law
touches, is taken out as the FMU takes it out: ``omega`` is an input), and
:func:`reduced_wheelset` the reduced model of an FMU, so the closed loop of either is
:func:`close_loop`.

Eigenvalues at any speed: :meth:`ClosedLoop.eigenvalues`.  Exact response to a rail:
:func:`response` (each harmonic of the profile and each piece of a Hann pulse is a
complex exponential of time, whose particular solution is one linear solve; the
homogeneous part is stepped with one matrix exponential of the output interval).

Free and ground wheelset
------------------------
The free wheelset is the assembled model without its bearings (shaft and disks only).
Springs and dampers of a bearing's stiffness and damping from the journal to a fixed
frame, written in the track frame (:func:`bearing_springs`), give back the ground model's
matrices exactly: the ground model is the free one held by its bearings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from . import track
from ..fe.assembly import Matrices, assemble, damping_spec, rigid_motions, system_at
from ..fe.elements import DOFS_PER_NODE, U, V, W
from ..fe.model import Model
from ..fe.ports import TRACK_AXES, contact_kinematics

#: Rail channels of one contact, in :func:`close_loop`'s input order.
RAIL_CHANNELS = ("r_y", "r_z", "r_rate_y", "r_rate_z")
#: Bogie-frame channels of one suspension, after every contact's.
FRAME_CHANNELS = ("f_x", "f_y", "f_z", "f_rate_x", "f_rate_y", "f_rate_z")


def journal_kinematics() -> np.ndarray:
    """``S`` (3 x 6): bearing node DOFs -> track-frame displacement of the journal
    (on the axle centreline): ``(v, -u, w)``."""
    s = np.zeros((3, DOFS_PER_NODE))
    s[0, V], s[1, U], s[2, W] = 1.0, -1.0, 1.0
    return s


def _place(rows: np.ndarray, node: int, n_dof: int) -> np.ndarray:
    full = np.zeros((rows.shape[0], n_dof))
    full[:, DOFS_PER_NODE * node:DOFS_PER_NODE * (node + 1)] = rows
    return full


@dataclass(frozen=True)
class InterfacePoints:
    """Track-frame kinematics of the interface points of a mesh.

    Attributes
    ----------
    wheels, bearings : tuple of str
    contact : dict
        Wheel name -> ``S`` (3 x n_dof), contact-point displacement from the DOFs.
    journal : dict
        Bearing name -> ``S`` (3 x n_dof), journal displacement from the DOFs.
    """

    wheels: tuple
    bearings: tuple
    contact: dict = field(repr=False)
    journal: dict = field(repr=False)


def interface_points(model: Model, matrices: Matrices) -> InterfacePoints:
    """The contact points of every wheel and the journals of every bearing."""
    mesh, n = matrices.mesh, matrices.n_dof
    contact = {d.name: _place(contact_kinematics(d.rolling_radius, d.contact_offset), node, n)
               for d, node in zip(model.disks, mesh.disk_nodes) if d.is_wheel}
    journal = {b.name: _place(journal_kinematics(), node, n)
               for b, node in zip(model.bearings, mesh.bearing_nodes)}
    return InterfacePoints(tuple(contact), tuple(journal), contact, journal)


def bearing_springs(model: Model, matrices: Matrices) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``(K, C)`` of the model's bearings as track-frame springs and dampers from each
    journal to a fixed frame: ``sum S^T diag(k) S`` with ``k = (k_x, k_y, k_z)`` =
    (axle-y radial, axial, axle-z radial) and the radial damping in ``x`` and ``z``."""
    points = interface_points(model, matrices)
    n = matrices.n_dof
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for b in model.bearings:
        s = points.journal[b.name]
        K += s.T @ np.diag([b.stiffness_y, b.axial_stiffness, b.stiffness_z]) @ s
        C += s.T @ np.diag([b.radial_damping, 0.0, b.radial_damping]) @ s
    return sp.csr_matrix(K), sp.csr_matrix(C)


def free_matrices(model: Model) -> Matrices:
    """The assembled matrices of ``model`` without its bearings: the free wheelset."""
    matrices = assemble(model)
    n = matrices.n_dof
    return replace(matrices, K=matrices.K_shaft.copy(), C_bearing=sp.csr_matrix((n, n)))


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """``x' = A x + B u``, ``y = C x + D u`` with named inputs and outputs.

    Attributes
    ----------
    A, B, C, D : ndarray
    input_names, output_names : tuple of str
    speed : float
        Spin speed it holds for [rad/s].
    ramps : ndarray or None
        ``N`` of the inputs that ramp over a co-simulation step (a wheelset with its
        contact inside: :meth:`wheelset.reduction.statespace.ReducedModel.input_ramps`);
        None when a step holds every input.
    """

    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    input_names: tuple
    output_names: tuple
    speed: float
    ramps: np.ndarray | None = field(default=None, repr=False)

    def input_index(self, name: str) -> int:
        return _index(self.input_names, name, "input")

    def output_index(self, name: str) -> int:
        return _index(self.output_names, name, "output")

    def eigenvalues(self) -> np.ndarray:
        """Every eigenvalue of ``A``, sorted by ``|lambda|`` [1/s, rad/s]."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(np.abs(lam), kind="stable")]


def _index(names, name, kind) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"no {kind} {name!r}; there are {', '.join(names)}") from None


def free_wheelset(model: Model, speed: float, damping: str = "model") -> LinearSystem:
    """The free finite-element wheelset at ``speed`` [rad/s] with the free FMU's ports.

    Inputs ``F_{wheel}_{x,y,z}`` (on the wheel at its contact point) and
    ``F_{bearing}_{x,y,z}`` (on the axle at the journal); outputs ``d_`` and ``v_`` of
    every contact point and journal, track frame.  Coordinates: the whole mesh but the
    rigid spin (M-orthogonal complement of the spin motion), which no force of the loop
    drives and which no output sees.
    """
    matrices = free_matrices(model)
    system = system_at(matrices, speed, damping_spec(model, damping))
    spin = rigid_motions(matrices.mesh.nodes)[:, [1]]
    T = sla.null_space((system.M @ spin).T)
    M, C, K = (T.T @ (X @ T) for X in (system.M, system.C, system.K))
    points = interface_points(model, matrices)
    maps, in_names, out_names = [], [], []
    for name, s in list(points.contact.items()) + list(points.journal.items()):
        maps.append(s @ T)
        in_names += [f"F_{name}_{a}" for a in TRACK_AXES]
    S = np.vstack(maps)
    k = T.shape[1]
    factor = sla.cho_factor(M)
    A = np.block([[np.zeros((k, k)), np.eye(k)],
                  [-sla.cho_solve(factor, K), -sla.cho_solve(factor, C)]])
    B = np.vstack([np.zeros((k, S.shape[0])), sla.cho_solve(factor, S.T)])
    zero = np.zeros_like(S)
    Cout = np.vstack([np.hstack([S, zero]), np.hstack([zero, S])])
    names = list(points.contact) + list(points.journal)
    out_names = ([f"d_{n}_{a}" for n in names for a in TRACK_AXES]
                 + [f"v_{n}_{a}" for n in names for a in TRACK_AXES])
    return LinearSystem(A, B, Cout, np.zeros((Cout.shape[0], B.shape[1])), tuple(in_names),
                        tuple(out_names), float(speed))


def reduced_wheelset(reduced, speed: float) -> LinearSystem:
    """A reduced model (:class:`wheelset.reduction.statespace.ReducedModel`, free variant) at
    ``speed`` [rad/s] as a :class:`LinearSystem` with its own port names."""
    return LinearSystem(np.array(reduced.A(speed)), np.array(reduced.B), np.array(reduced.C),
                        np.array(reduced.D), tuple(reduced.input_names),
                        tuple(reduced.output_names), float(speed), reduced.input_ramps())


@dataclass(frozen=True)
class Loop:
    """What is attached to the wheelset: a contact under every wheel and a suspension
    at every journal (by name), at one spin speed.

    Attributes
    ----------
    contacts : dict
        Wheel name -> :class:`wheelset.vehicle.track.ContactParameters`.
    suspensions : dict
        Bearing name -> :class:`wheelset.vehicle.track.SuspensionParameters`.
    omega : float
        Spin speed [rad/s] (constant).
    cut : str
        Where a co-simulation cuts the loop (:data:`CUTS`): ``"contact"``, the contact
        and suspension components outside the wheelset FMU; ``"suspension"``, the
        contact inside it (:mod:`wheelset.vehicle.embedded_contact`), the rails its
        inputs.  The physics, and so the monolithic loop, is the same.
    """

    contacts: dict
    suspensions: dict
    omega: float = 0.0
    cut: str = "contact"

    def __post_init__(self):
        if self.cut not in CUTS:
            raise ValueError(f"cut: expected one of {', '.join(CUTS)}, found {self.cut!r}")


#: Where a co-simulation may cut the loop (:attr:`Loop.cut`).
CUTS = ("contact", "suspension")


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The closed loop as one linear system.

    Inputs (:func:`excitation_channels`): the rail under every wheel
    ``{wheel}.{r_y, r_z, r_rate_y, r_rate_z}``, then the bogie frame above every journal
    ``{bearing}.{f_x, f_y, f_z, f_rate_x, f_rate_y, f_rate_z}``.  Outputs: the
    wheelset's outputs, then ``{wheel}.F_{y,z}`` (contact force on the wheel) and
    ``{bearing}.F_{x,y,z}`` (force on the axle from the axle box).
    """

    system: LinearSystem
    loop: Loop

    def eigenvalues(self) -> np.ndarray:
        return self.system.eigenvalues()


def excitation_channels(loop: Loop) -> list[str]:
    """Names of the loop's excitation channels: rails, then bogie frames."""
    return ([f"{w}.{c}" for w in loop.contacts for c in RAIL_CHANNELS]
            + [f"{b}.{c}" for b in loop.suspensions for c in FRAME_CHANNELS])


def close_loop(wheelset: LinearSystem, loop: Loop) -> ClosedLoop:
    """Close ``wheelset`` (free, no feedthrough) with the contact and suspension laws of
    ``loop``."""
    if np.any(wheelset.D != 0.0):
        raise ValueError("close_loop: the wheelset must have no direct feedthrough")
    m, p = len(wheelset.input_names), len(wheelset.output_names)
    out = wheelset.output_index
    rail_names = excitation_channels(loop)
    first_frame = 4 * len(loop.contacts)
    force_names = ([f"{w}.F_{a}" for w in loop.contacts for a in "yz"]
                   + [f"{b}.F_{a}" for b in loop.suspensions for a in TRACK_AXES])
    Ky = np.zeros((len(force_names), p))  # forces from the wheelset's outputs
    Kr = np.zeros((len(force_names), len(rail_names)))  # forces from the rail
    to_input = np.zeros((m, len(force_names)))
    row = 0
    for j, (wheel, params) in enumerate(loop.contacts.items()):
        _, law = track.contact_rail(params)
        for i, axis in enumerate("yz"):
            k, c = law.stiffness[i + 1], law.damping[i + 1]
            Ky[row, out(f"d_{wheel}_{axis}")] = -k
            Ky[row, out(f"v_{wheel}_{axis}")] = -c
            Kr[row, 4 * j + i] = k
            Kr[row, 4 * j + 2 + i] = c
            to_input[wheelset.input_index(f"F_{wheel}_{axis}"), row] = 1.0
            row += 1
    for j, (bearing, params) in enumerate(loop.suspensions.items()):
        law = track.suspension_law(params)
        for i, axis in enumerate(TRACK_AXES):
            Ky[row, out(f"d_{bearing}_{axis}")] = -law.stiffness[i]
            Ky[row, out(f"v_{bearing}_{axis}")] = -law.damping[i]
            Kr[row, first_frame + 6 * j + i] = law.stiffness[i]
            Kr[row, first_frame + 6 * j + 3 + i] = law.damping[i]
            to_input[wheelset.input_index(f"F_{bearing}_{axis}"), row] = 1.0
            row += 1
    B = wheelset.B @ to_input
    A = wheelset.A + B @ Ky @ wheelset.C
    C = np.vstack([wheelset.C, Ky @ wheelset.C])
    D = np.vstack([np.zeros((p, len(rail_names))), Kr])
    system = LinearSystem(A, B @ Kr, C, D, tuple(rail_names),
                          tuple(wheelset.output_names) + tuple(force_names), loop.omega)
    return ClosedLoop(system, loop)


# --------------------------------------------------------------------------- response

def excitation_terms(loop: Loop, t0: float, t1: float) -> list[tuple[complex, np.ndarray]]:
    """The excitation channels (:func:`excitation_channels`) on ``[t0, t1)`` as
    ``sum_j Re(c_j e^{s_j t})``: a list of ``(s_j, c_j)`` with ``c_j`` complex over the
    channels.

    Each interval must lie inside one piece of the pulses (before or after its
    ``pulse_duration``).
    """
    n = len(excitation_channels(loop))
    terms: dict[complex, np.ndarray] = {}

    def add(s, channel, c):
        terms.setdefault(complex(s), np.zeros(n, complex))[channel] += c

    def add_pulse(pulse, position, rate):
        if pulse.height == 0.0 or t0 >= pulse.duration:
            return
        if t1 > pulse.duration * (1 + 1e-12):
            raise ValueError(f"excitation_terms: [{t0}, {t1}) straddles the end of a "
                             f"pulse at {pulse.duration} s")
        w = 2.0 * math.pi / pulse.duration  # h sin^2(w t/2) = h/2 - h/2 cos(w t)
        add(0.0, position, pulse.height / 2)
        add(1j * w, position, -pulse.height / 2)
        add(1j * w, rate, -1j * w * pulse.height / 2)

    for j, params in enumerate(loop.contacts.values()):
        rail, _ = track.contact_rail(params)
        speed = track.travel_speed(loop.omega, params.rolling_radius)
        for i, profile in enumerate((rail.lateral, rail.vertical)):
            for a, k, p in zip(profile.amplitudes, profile.wavenumbers, profile.phases):
                s = 1j * k * speed
                add(s, 4 * j + i, a * np.exp(1j * p))
                add(s, 4 * j + 2 + i, s * a * np.exp(1j * p))
        for i, pulse in enumerate((rail.lateral_pulse, rail.vertical_pulse)):
            add_pulse(pulse, 4 * j + i, 4 * j + 2 + i)
    first = 4 * len(loop.contacts)
    for j, params in enumerate(loop.suspensions.values()):
        for i, pulse in enumerate(track.suspension_frame(params).pulses):
            add_pulse(pulse, first + 6 * j + i, first + 6 * j + 3 + i)
    return [(s, c) for s, c in terms.items() if np.any(c != 0)]


def pulse_ends(loop: Loop) -> list[float]:
    """End times of the loop's test pulses [s], sorted."""
    ends = {p.pulse_duration for p in loop.contacts.values()
            if p.pulse_vertical != 0.0 or p.pulse_lateral != 0.0}
    ends |= {p.pulse_duration for p in loop.suspensions.values()
             if p.pulse_x != 0.0 or p.pulse_y != 0.0 or p.pulse_z != 0.0}
    return sorted(ends)


def _gains(A: np.ndarray, B: np.ndarray, terms) -> tuple[np.ndarray, np.ndarray]:
    """``(s, G)``: the exponents and the particular solutions' amplitudes
    ``G_j = (s_j I - A)^-1 B c_j`` (one solve a term), shape ``(terms, n)``."""
    eye = np.eye(A.shape[0])
    if not terms:
        return np.zeros(0, complex), np.zeros((0, A.shape[0]), complex)
    return (np.array([s for s, _ in terms]),
            np.array([np.linalg.solve(s * eye - A, B @ c) for s, c in terms]))


def _particular(exponents: np.ndarray, gains: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``Re sum_j G_j e^{s_j t}`` at the times ``t``, shape ``(len(t), columns of G)``."""
    if len(exponents) == 0:
        return np.zeros((len(t), gains.shape[1]))
    return np.real(np.exp(np.outer(t, exponents)) @ gains)


def _input(terms, t: np.ndarray, n_inputs: int) -> np.ndarray:
    if not terms:
        return np.zeros((len(t), n_inputs))
    return np.real(np.exp(np.outer(t, [s for s, _ in terms])) @ np.array([c for _, c in terms]))


def response(closed: ClosedLoop, times: np.ndarray) -> np.ndarray:
    """Exact response of the closed loop, at rest at ``t = 0``, to its rails and frames:
    its outputs at ``times`` (uniform, from 0) [s], shape ``(len(times), p)``."""
    y, u = _solve(closed, times, closed.system.C)
    return y + u @ closed.system.D.T


def states(closed: ClosedLoop, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact state and excitation of the closed loop at ``times`` (uniform, from 0) [s]:
    ``(x, u)`` of shapes ``(len(times), n)`` and ``(len(times), r)``."""
    return _solve(closed, times, np.eye(closed.system.A.shape[0]))


def _solve(closed: ClosedLoop, times: np.ndarray, C: np.ndarray):
    """``(C x, u)`` at ``times``: per piece of the pulses,
    ``x(t) = x_p(t) + e^{A (t - t0)} (x(t0) - x_p(t0))``, the homogeneous part stepped
    with ``expm(A dt)`` over the uniform interval ``dt``; a pulse's end must fall on a
    sample time."""
    sys_ = closed.system
    times = np.asarray(times, dtype=float)
    if len(times) < 2 or times[0] != 0.0:
        raise ValueError("states: expected uniform times from 0")
    dt = times[1] - times[0]
    if not np.allclose(np.diff(times), dt, rtol=1e-9, atol=0):
        raise ValueError("states: expected uniform times")
    breaks = [0.0] + [e for e in pulse_ends(closed.loop) if e < times[-1]] + [math.inf]
    E = sla.expm(sys_.A * dt)
    n = sys_.A.shape[0]
    x_start = np.zeros(n)
    y_out = np.zeros((len(times), C.shape[0]))
    u_out = np.zeros((len(times), len(sys_.input_names)))
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        k0 = int(round(t0 / dt))
        if abs(k0 * dt - t0) > 1e-9 * max(dt, t0):
            raise ValueError(f"states: a pulse ends at {t0} s, between two samples")
        idx = np.flatnonzero((times >= t0 - 1e-9 * dt) & (times < t1 - 1e-9 * dt))
        if idx.size == 0:
            continue
        terms = excitation_terms(closed.loop, t0, min(t1, times[-1]))
        grid = times[idx]
        exponents, gains = _gains(sys_.A, sys_.B, terms)
        y_out[idx] = _particular(exponents, gains @ C.T, grid)
        u_out[idx] = _input(terms, grid, len(sys_.input_names))
        z = x_start - _particular(exponents, gains, grid[:1])[0]
        for i in idx:
            y_out[i] += C @ z
            z = E @ z
        # the state is continuous: the next piece starts from this piece's solution
        x_start = z + _particular(exponents, gains, grid[-1:] + dt)[0]
    return y_out, u_out
