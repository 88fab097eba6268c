"""The wheel-rail contact inside the wheelset FMU: the free wheelset standing on its
linearised contact springs and dampers, with the rails' motion as inputs.

Why: the contact is the stiffest spring of the vehicle loop (1e9 N/m vertically).  Cut
there, an explicit co-simulation master turns it into a negative damper and needs steps
of 1e-5 s (README, "Coupling to a vehicle model").  Inside the FMU the exact
zero-order-hold step integrates it at no extra cost, and the loop is cut at the primary
suspension, a hundred times softer.

The model
---------
Under each wheel a spring and damper per track axis ``a`` in ``(y, z)`` (stiffness
``k_a``, damping ``c_a``, :class:`wheelset.vehicle.track.SpringDamper`; the contact has
no longitudinal spring) act between the contact point (displacement ``d_a = S_a q``,
:mod:`wheelset.fe.ports`) and the rail (position ``r_a``, rate ``r'_a``).  The force on
the wheel is

    F_rail_a = -k_a (d_a - r_a) - c_a (d'_a - r'_a),

the contact law of the closed loop's contact component
(:func:`wheelset.vehicle.track.contact_force`).  By virtual work it loads the mesh with
``S_a^T F_rail_a``, so the equations of motion gain ``sum k_a S_a^T S_a`` in the
stiffness and ``sum c_a S_a^T S_a`` in the stationary damping, and the rail enters as
the load ``S_a^T (k_a r_a + c_a r'_a)``.  Both the full mesh
(:func:`contact_springs`) and a reduced model (:func:`with_contact`, in its Ritz
coordinates, where ``S_a`` is the row of the output ``d_{wheel}_a``) take the same
terms; the reduced model keeps its second-order matrices, so the FMU's damping
parameters still re-derive its state matrix.

Ports added to the free wheelset's (whose inputs all stay: a force ``F_{wheel}_*`` on
a wheel acts besides the contact's, for a user's own creep forces):

- inputs ``r_{wheel}_y``, ``r_{wheel}_z`` [m] (lateral alignment, vertical profile
  under the wheel, track frame) and their rates ``r_rate_{wheel}_y``,
  ``r_rate_{wheel}_z`` [m/s];
- outputs ``F_rail_{wheel}_y``, ``F_rail_{wheel}_z`` [N], the contact force on the
  wheel, a direct function of the rail inputs (feedthrough ``k_a``, ``c_a``).

Over a co-simulation step the rail position is not held but moves with its rate,
``r(t_k + s) = r_k + s r'_k`` (the reduced model's ``input_ramps``; the exact step
integrates the ramp, :func:`wheelset.reduction.stepping.zoh`), and the FMU advances its
rail position input to ``r_k + h r'_k`` after the step, so the contact force it gives at
the step's end is the one on the ramp's end.  A rail held instead would hit the stiff
contact spring with a step ``k r' h`` every step, several times the ramp's error
(docs/coupling.md, "Cut at the suspension").

The rigid motions the contact does not hold (longitudinal translation and yaw: no
longitudinal spring) stay free: the primary suspension holds them.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import scipy.sparse as sp

from . import track
from ..fe.assembly import Matrices
from ..fe.model import Model
from ..reduction.statespace import ReducedModel, speed_affine

#: The contact's axes: lateral and vertical (track frame), the index into a
#: :class:`~wheelset.vehicle.track.SpringDamper`'s per-axis tuples.
AXES = (("y", 1), ("z", 2))


#: Units of a wheel's rail inputs (:func:`rail_inputs`).
RAIL_UNITS = ("m", "m", "m/s", "m/s")


def rail_inputs(wheel: str) -> tuple[str, ...]:
    """The rail inputs of one wheel: positions, then rates."""
    return tuple([f"r_{wheel}_{a}" for a, _ in AXES] + [f"r_rate_{wheel}_{a}" for a, _ in AXES])


def force_outputs(wheel: str) -> tuple[str, ...]:
    """The contact-force outputs of one wheel."""
    return tuple(f"F_rail_{wheel}_{a}" for a, _ in AXES)


def contact_laws(contacts: dict) -> dict:
    """Wheel name -> :class:`~wheelset.vehicle.track.SpringDamper` of the contacts of a
    system description (:class:`~wheelset.vehicle.track.ContactParameters` by wheel)."""
    return {wheel: track.contact_rail(params)[1] for wheel, params in contacts.items()}


def _check_wheels(laws: dict, wheels, what: str) -> None:
    missing = [w for w in laws if w not in wheels]
    if missing or not laws:
        raise ValueError(f"contact: {what} has the wheels {', '.join(wheels)}; the contact "
                         f"names {', '.join(laws) or 'none'}")


def _check_free_wheelset(reduced: ReducedModel, laws: dict) -> None:
    """A contact goes inside a free wheelset without one, with the wheels of ``laws``."""
    if reduced.metadata.get("supports") != "free":
        raise ValueError("contact: the wheelset must be the free variant (supports "
                         "'free'): the contact replaces the ground the bearings stand on")
    if reduced.metadata.get("contact"):
        raise ValueError("contact: the model has its contact inside already")
    wheels = [n[2:-2] for n in reduced.output_names if n.startswith("d_") and n.endswith("_y")]
    _check_wheels(laws, wheels, "the reduced model")


def contact_springs(model: Model, matrices: Matrices, laws: dict
                    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """``(K_c, C_c)`` of the contacts on the full mesh: ``sum S^T diag(k) S`` and
    ``sum S^T diag(c) S`` with ``S`` the contact point's track-frame kinematics."""
    from .coupled import interface_points

    points = interface_points(model, matrices)
    _check_wheels(laws, points.wheels, f"the model {model.source}")
    n = matrices.n_dof
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for wheel, law in laws.items():
        s = points.contact[wheel]
        K += s.T @ np.diag(law.stiffness) @ s
        C += s.T @ np.diag(law.damping) @ s
    return sp.csr_matrix(K), sp.csr_matrix(C)


def full_matrices(model: Model, matrices: Matrices, laws: dict) -> Matrices:
    """The free wheelset's assembled ``matrices`` standing on the contacts: the contact
    springs in ``K``, their dampers in the stationary ``C_bearing``."""
    K, C = contact_springs(model, matrices, laws)
    return dataclasses.replace(matrices, K=(matrices.K + K).tocsr(),
                               C_bearing=(matrices.C_bearing + C).tocsr())


def with_contact(reduced: ReducedModel, laws: dict) -> ReducedModel:
    """The reduced free wheelset ``reduced`` standing on the contacts ``laws`` (wheel ->
    :class:`~wheelset.vehicle.track.SpringDamper`): the module's model, with its rail
    inputs and contact-force outputs appended (per wheel, in the order of ``laws``).

    Raises
    ------
    ValueError
        For a model that is not a free wheelset (no journal force inputs), that has a
        contact inside already, or that lacks a wheel of ``laws``.
    """
    _check_free_wheelset(reduced, laws)
    k = reduced.mass.shape[0]
    stiffness = np.array(reduced.stiffness)
    damping = np.array(reduced.bearing_damping)
    B, C, D = np.array(reduced.B), np.array(reduced.C), np.array(reduced.D)
    new_B, new_C, new_D = [], [], []
    in_names, in_units, out_names, out_units = [], [], [], []
    m0, n_rail = len(reduced.input_names), 4 * len(laws)
    for w, (wheel, law) in enumerate(laws.items()):
        rows = {a: C[reduced.output_index(f"d_{wheel}_{a}"), :k] for a, _ in AXES}
        for a, i in AXES:
            s = rows[a]
            stiffness += law.stiffness[i] * np.outer(s, s)
            damping += law.damping[i] * np.outer(s, s)
        # rail positions then rates: the load S^T (k r + c r') through the wheel's force
        # column of B, which is S^T by virtual work
        force_columns = {a: B[:, reduced.input_index(f"F_{wheel}_{a}")] for a, _ in AXES}
        for coefficient in ("stiffness", "damping"):
            for a, i in AXES:
                new_B.append(getattr(law, coefficient)[i] * force_columns[a])
        in_names += rail_inputs(wheel)
        in_units += RAIL_UNITS
        for j, (a, i) in enumerate(AXES):
            row = np.zeros(2 * k)
            row[:k] = -law.stiffness[i] * rows[a]
            row[k:] = -law.damping[i] * rows[a]
            new_C.append(row)
            feed = np.zeros(m0 + n_rail)
            feed[m0 + 4 * w + j] = law.stiffness[i]
            feed[m0 + 4 * w + 2 + j] = law.damping[i]
            new_D.append(feed)
        out_names += force_outputs(wheel)
        out_units += ["N", "N"]
    B = np.hstack([B, np.column_stack(new_B)])
    D = np.vstack([np.hstack([D, np.zeros((D.shape[0], n_rail))]), np.array(new_D)])
    C = np.vstack([C, np.array(new_C)])
    metadata = dict(reduced.metadata)
    metadata["model_name"] = f"{metadata.get('model_name', 'wheelset')}_contact"
    metadata["input_ramps"] = [[m0 + 4 * w + j, m0 + 4 * w + 2 + j]
                               for w in range(len(laws)) for j in range(len(AXES))]
    metadata["contact"] = {w: {"stiffness": list(law.stiffness), "damping": list(law.damping)}
                           for w, law in laws.items()}
    model = dataclasses.replace(
        reduced, B=B, C=C, D=D,
        input_names=reduced.input_names + tuple(in_names),
        input_units=reduced.input_units + tuple(in_units),
        output_names=reduced.output_names + tuple(out_names),
        output_units=reduced.output_units + tuple(out_units),
        stiffness=stiffness, bearing_damping=damping, stability_threshold=math.nan,
        metadata=metadata)
    A0, A1 = speed_affine(*model.second_order())
    return dataclasses.replace(model, A0=A0, A1=A1)


#: What each contact model inside the FMU is, for the refusal of another.
_INSIDE = {"spring": "the contact inside the FMU is the linear spring and damper",
           "rolling": "--contact rolling needs the rolling contact"}


def contact_description(path, model: Model, contact_model: str):
    """The system description ``path`` of the contact model ``contact_model``
    (``"spring"`` or ``"rolling"``) for the wheels of ``model`` (the rolling contact's
    geometry is its model file's: the same file).

    Raises
    ------
    SystemDescriptionError
        For an invalid system file, one of the other contact model, or one whose wheels
        (or, rolling, whose model file) are not ``model``'s.
    """
    from .system.description import SystemDescriptionError, load_description

    desc = load_description(path)
    if desc.contact_model != contact_model:
        raise SystemDescriptionError(
            f"{path}: contact_model {desc.contact_model!r}: {_INSIDE[contact_model]} "
            f"(contact_model {contact_model!r})")
    wheels = [d.name for d in model.disks if d.is_wheel]
    if sorted(desc.contacts) != sorted(wheels):
        raise SystemDescriptionError(
            f"{path}: [contact]: its wheels {', '.join(desc.contacts)} are not those of "
            f"{model.source} ({', '.join(wheels)})")
    if contact_model == "rolling" and (os.path.realpath(desc.model.source)
                                       != os.path.realpath(model.source)):
        raise SystemDescriptionError(
            f"{path}: its wheelset {desc.model.source} is not {model.source}: the rolling "
            "contact's geometry comes from the system's model file")
    return desc


def laws_from_system(path, model: Model) -> dict:
    """The contact laws of the system file ``path`` (its ``[contact]`` tables), for the
    wheels of ``model`` (:func:`contact_description`)."""
    return contact_laws(contact_description(path, model, "spring").contacts)


def summary(laws: dict) -> str:
    """One line: every wheel's springs and dampers."""
    return "; ".join(f"{w}: k_y {law.stiffness[1]:.3g} N/m, c_y {law.damping[1]:.3g} N s/m, "
                     f"k_z {law.stiffness[2]:.3g} N/m, c_z {law.damping[2]:.3g} N s/m"
                     for w, law in laws.items())


# ------------------------------------------------------------------ the rolling contact
#
# The rolling contact on a coned tread (the hunting model's, docs/hunting.md): its loads
# on the wheel are linear in the wheel's motion, with the creepages' 1/V,
#
#     f = L0 z + (1/V) L1 z,    V = -omega r0,
#
# z the wheel's motion the law reads (:data:`wheelset.vehicle.track.ROLLING_INPUTS`,
# outputs of the free wheelset: z = C_z x, no feedthrough) and f its loads
# (:data:`~wheelset.vehicle.track.ROLLING_OUTPUTS`, on the wheel's inputs F, M, T:
# x' gains B_f f).  L0 reads displacements only (the rolling radius, the yaw's
# creepage, the normal spring, gravity), L1 velocities only (the creepages' rates), so
#
#     A(omega) = A0 + omega A1 + B_f L0 C_z - (1/omega) B_f L1 C_z / r0,
#
# the first in the second-order stiffness (``K - S_f^T L0 S_d``: the damping parameters
# still re-derive A0, A1) and the second the model's ``A_inverse``; the loads are
# outputs ``C(omega) x`` with ``C = L0 C_z`` and ``C_inverse = -L1 C_z / r0``.

def rolling_law_matrices(params) -> tuple[np.ndarray, np.ndarray]:
    """``(L0, L1)`` of ``f = L0 z + L1 z / V`` for one wheel's
    :class:`~wheelset.vehicle.track.RollingContactParameters`, from the law
    :func:`~wheelset.vehicle.track.rolling_contact_force` itself at the travel speeds
    1 and 2 m/s (exact but for the round-off of two evaluations: the law is linear in
    ``1/V``)."""
    r0 = params.rolling_radius
    n_in = len(track.ROLLING_INPUTS)
    at = {}
    for speed in (1.0, 2.0):
        at[speed] = np.column_stack([track.rolling_contact_force(params, -speed / r0, *e)
                                     for e in np.eye(n_in)])
    L1 = 2.0 * (at[1.0] - at[2.0])
    L0 = 2.0 * at[2.0] - at[1.0]
    return L0, L1


def with_rolling_contact(reduced: ReducedModel, contacts: dict,
                         speed_range: tuple[float, float]) -> ReducedModel:
    """The reduced free wheelset ``reduced`` rolling on the contacts ``contacts`` (wheel
    -> :class:`~wheelset.vehicle.track.RollingContactParameters`) over the spin speeds
    ``speed_range`` (``(lowest, highest)`` [rad/s], both negative: forward travel),
    with the wheels' loads from the contact appended as outputs
    (:func:`~wheelset.vehicle.track.rolling_outputs`).  Every input of the free wheelset stays: the journal
    forces (the primary suspension's cut), and forces on a wheel besides the contact's.

    Raises
    ------
    ValueError
        For a model that is not a free wheelset, has a contact inside already, lacks a
        wheel of ``contacts``, or for a speed range that is not of forward travel inside
        the model's ``[-speed_max, 0)``.
    """
    _check_free_wheelset(reduced, contacts)
    low, high = (float(v) for v in speed_range)
    if not (-reduced.speed_max <= low < high < 0.0):
        raise ValueError(f"speed range: expected -speed_max = {-reduced.speed_max:g} <= "
                         f"lowest < highest < 0 rad/s (forward travel, V = -omega r0 > 0), "
                         f"found [{low!r}, {high!r}]")
    k = reduced.mass.shape[0]
    B, C = np.array(reduced.B), np.array(reduced.C)
    stiffness = np.array(reduced.stiffness)
    A_inverse = np.zeros_like(reduced.A0)
    new_C, new_C_inverse, names = [], [], []
    for wheel, params in contacts.items():
        L0, L1 = rolling_law_matrices(params)
        rows = [reduced.output_index(n) for n in track.rolling_law_ports(wheel)]
        columns = [reduced.input_index(track.wheel_port(n, wheel))
                   for n in track.ROLLING_OUTPUTS]
        Cz, Bf = C[rows], B[:, columns]
        if np.any(reduced.D[rows]) or np.any(Bf[:k]):
            raise ValueError(f"contact: the wheel {wheel}'s motion outputs have feedthrough "
                             "or its load inputs act on the displacements: not a free "
                             "wheelset's ports")
        # L0 reads displacements only, L1 rates only (asserted: the law's structure)
        reads_rates = np.any(Cz[:, k:], axis=1)
        assert not np.any(L0[:, reads_rates]) and not np.any(L1[:, ~reads_rates])
        r0 = params.rolling_radius
        stiffness -= reduced.mass @ (Bf[k:] @ L0 @ Cz[:, :k])
        A_inverse -= (Bf @ L1 @ Cz) / r0
        new_C.append(L0 @ Cz)
        new_C_inverse.append(-(L1 @ Cz) / r0)
        names += track.rolling_outputs(wheel)
    n_new = len(names)
    metadata = dict(reduced.metadata)
    metadata["model_name"] = f"{metadata.get('model_name', 'wheelset')}_rolling"
    metadata["speed_range"] = [low, high]
    metadata["contact"] = {w: dict(dataclasses.asdict(p), model="rolling")
                           for w, p in contacts.items()}
    C_inverse = np.vstack([np.zeros_like(C)] + new_C_inverse)
    model = dataclasses.replace(
        reduced, C=np.vstack([C] + new_C),
        D=np.vstack([reduced.D, np.zeros((n_new, reduced.n_inputs))]),
        output_names=reduced.output_names + tuple(names),
        output_units=reduced.output_units + track.ROLLING_LOAD_UNITS * len(contacts),
        stiffness=stiffness, stability_threshold=math.nan, metadata=metadata,
        A_inverse=A_inverse, C_inverse=C_inverse)
    A0, A1 = speed_affine(*model.second_order())
    return dataclasses.replace(model, A0=A0, A1=A1)


#: Default lowest travel speed of a wheelset FMU with its rolling contact inside [m/s].
MIN_TRAVEL_SPEED = 5.0


def rolling_fmu_model(reduced: ReducedModel, contacts: dict, min_speed: float,
                      omega: float | None = None) -> ReducedModel:
    """The reduced free wheelset rolling on ``contacts`` (wheel ->
    :class:`~wheelset.vehicle.track.RollingContactParameters`, :func:`with_rolling_contact`)
    from the travel speed ``min_speed`` [m/s] to the model's top speed, starting at
    ``omega`` [rad/s] (default: the range's middle).

    Raises
    ------
    ValueError
        For a minimum speed at or above the top speed, or an ``omega`` outside the range.
    """
    r0 = max(p.rolling_radius for p in contacts.values())
    high = -float(min_speed) / r0
    if not -reduced.speed_max < high < 0.0:
        raise ValueError(f"min speed {min_speed!r} m/s: expected above 0 and below the "
                         f"top speed {reduced.speed_max * r0:g} m/s (speed_max "
                         f"{reduced.speed_max:g} rad/s, r0 = {r0:g} m)")
    model = with_rolling_contact(reduced, contacts, (-reduced.speed_max, high))
    if omega is None:
        return model
    if not -reduced.speed_max <= omega <= high:
        raise ValueError(f"omega = {omega:g} rad/s lies outside the FMU's speed range "
                         f"[{-reduced.speed_max:g}, {high:g}] rad/s (forward travel from "
                         f"{min_speed:g} m/s)")
    return dataclasses.replace(model, metadata={**model.metadata,
                                                "omega_start": float(omega)})


def rolling_summary(contacts: dict) -> str:
    """One line: the rolling contacts' main parameters (both wheels at once when they
    agree)."""
    def described(p) -> str:
        return (f"conicity {p.conicity:g}, f11 {p.longitudinal_creep:.3g} N, f22 "
                f"{p.lateral_creep:.3g} N, k_N {p.normal_stiffness:.3g} N/m")

    values = {(p.conicity, p.longitudinal_creep, p.lateral_creep, p.normal_stiffness)
              for p in contacts.values()}
    if len(values) == 1:
        return f"both wheels: {described(next(iter(contacts.values())))}"
    return "; ".join(f"{wheel}: {described(p)}" for wheel, p in contacts.items())
