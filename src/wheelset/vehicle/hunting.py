"""Hunting stability: the free wheelset on its primary suspension, rolling on the track
with linear creep forces, one linear model per travel speed.

The system
----------
The free finite-element wheelset (:func:`wheelset.fe.assembly.assemble` with
``supports="free"``: shaft, wheels, gyroscopic terms, the model file's material damping)
spins at ``omega = -V/r0`` (README, "Ports": forward travel along ``x_t`` turns the axle
about ``-x``).  Coordinates are perturbations seen from a reference frame that moves
along the track at the travel speed ``V``: the bogie frame, held fixed in that frame
(no lateral or yaw motion of its own).  Added to the wheelset:

* **Primary suspension** at every journal (bearing node), track frame: springs
  ``k_x, k_y, k_z`` and dampers ``c_x, c_y, c_z`` between the axle centreline and the
  bogie frame (:class:`Suspension`).

The contact is written on the coned tread (:class:`Contact`, ``on_cone=True``, the
default; "On the cone" below).  The earlier contact, ``on_cone=False``, kept for
comparison, is this:

* **Normal contact**: a linearised Hertz spring ``k_N`` in ``z_t`` at each contact point;
  it carries the vertical and roll motion.  The kinematic roll of a coned wheelset is
  not modelled (it enters the lateral dynamics only through the gravitational stiffness).
* **Creep forces**, Kalker's linear theory, longitudinal and lateral (spin creepage
  left out, see below), at each contact point, from the track-frame velocity of the
  wheel's material at the contact point (rows ``S`` of :func:`~.contact_kinematics`:
  translation, the wheel's yaw rate times the contact offset, the
  roll rate times the radius, and the wheel's torsion rate ``r0*phi'``, so the elastic
  torsion between the wheels is part of the longitudinal creepage)::

      xi_x = S_x q' / V - s * lambda * y_w / r0       F_x = -f11 * xi_x
      xi_y = S_y q' / V - psi_w                        F_y = -f22 * xi_y

  ``s = +1`` for the left wheel (the one at the smaller axle ``x``, on the ``+y_t``
  side), ``-1`` for the right one; ``y_w`` the lateral (``y_t``) displacement of the
  wheel centre, which moves the contact point across the coned tread and changes the
  rolling radius by ``s*lambda*y_w``; ``psi_w`` the wheel's own yaw angle (the axle's
  rotation about ``z_t`` at the wheel, bending included).  The forces act on the wheel
  at its contact point (``S^T F``, virtual work).
* **Gravitational stiffness** (lateral): the coned wheelset rolls by ``lambda*y/a0``
  under a lateral shift, which tilts the two normal forces the same way; their lateral
  resultant is ``-W*lambda/a0 * y`` (``W`` the axle load), applied as a lateral spring
  ``W*lambda/(2*a0)`` at each wheel centre.  The yaw gravitational stiffness of a coned
  profile (order ``W*lambda*a0``, 1e-3 of the suspension's yaw stiffness for the
  defaults) is left out.

Spin creepage (Kalker's ``f23``, ``f33``) is left out: its coupling is of the order of
the contact patch size over the rolling radius, and the classic two-degree-of-freedom
theory the model is checked against has none.  Linear theory only: small displacements,
no flange contact, creepages small enough for the forces to stay below saturation.

On the cone
-----------
``Contact(on_cone=True)`` (the default) writes each contact at the contact point of a coned tread of
slope ``t = tan(delta0)`` on a knife-edge rail, so that the kinematic roll comes out of
the model instead of being held at zero:

* the normal gap is ``(S_z - s t S_y) q``: the rail meets the tread where the contact
  point's material has moved across it (``S_y q``, the wheel's tilt included);
* the rolling radius is ``r0 + s lambda S_y q``;
* the spin creepage ``xi_sp = R_n q' / V`` (``R_n`` the wheel's rotation rate about the
  contact normal; a tilt turns the spin axis and the cone's normal together) enters
  with Kalker's ``f23`` and ``f33``;
* the normal loads ``W/2`` turn with the wheel's tilt, their arms follow the wheel
  centre, and under a yaw the contact points move along the rails by ``s r0 t psi_w``
  (the yaw gravitational stiffness ``W r0 t^2``, or a given one).

A rigid wheelset displaced by ``y`` then rolls by ``t y / (a0 - r0 t)``; its contact
points cross the treads by ``y a0 / (a0 - r0 t)``, and the kinematic wavelength stays
Klingel's with ``lambda`` the tread's slope.  The gravitational terms are the Hessian
of the normal loads' constraint, ``-(W/2) sum(grad^2 g)``, with the compressed axle
between the wheels (the loads' lateral parts press them together): the rigid
wheelset's lateral gravitational stiffness is ``2 W t / (a0 - r0 t)`` to first order
(the tilted normals and the load transfer between the wheels, each half), its yaw
gravitational stiffness ``W t (r0 t - a0)``, negative; both equal the exact potential of
a cone on knife-edge rails (tests/test_hunting_cone.py).  The rolling-contact
component FMU carries the same law (:func:`wheelset.vehicle.track.rolling_contact_force`),
all but the compressed axle, which is inside the wheelset.

The rigid wheelset
------------------
The same machinery with the wheelset made rigid: the six rigid motions of the axle
(:func:`wheelset.fe.assembly.rigid_motions`) as a Ritz basis.  Projected, they give the
exact mass and inertia of the finite-element wheelset (shaft and wheels), its
gyroscopic coupling, and the same suspension and contact terms.

Results
-------
:func:`analyse` scans the travel speed for the lowest speed at which a mode grows
(:func:`wheelset.fe.campbell.scan_stability` on the least damping coefficient), and gives
the hunting frequency and mode shape there and the eigenvalues over speed (root locus).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..fe.assembly import Matrices, SecondOrderSystem, assemble, damping_spec, rigid_motions, \
    system_at
from ..fe.campbell import ScanOptions, least_damping, scan_stability
from ..fe.eigen import EigenOptions, ModeSet, modes, state_matrix, without_rigid_zeros
from ..fe.elements import DOFS_PER_NODE, PHI, PSI, THETA, U, V, W
from ..exceptions import ModelError
from ..fe.model import Model
from ..fe.ports import contact_kinematics
from ..progress import bar

VARIANTS = ("flexible", "rigid", "reduced")


@dataclass(frozen=True)
class Suspension:
    """Primary suspension at each journal, track frame, between the axle centreline and
    the bogie frame.

    Defaults: a soft primary suspension (longitudinal 5 MN/m, lateral 2 MN/m, vertical
    1.22 MN/m per journal, vertical damper 4 kN s/m), chosen so that a wheelset on a
    bogie frame held fixed hunts inside the model's speed range at conicity 0.2.  The
    primary suspension of the Manchester benchmark vehicle (S. Iwnicki, "The
    Manchester benchmarks for rail vehicle simulation", Vehicle System Dynamics 30
    (1998)), 31.4 MN/m longitudinal and 3.88 MN/m lateral, is six times stiffer in yaw:
    with it the wheelset alone on a fixed frame does not hunt below 1500 m/s (a real
    vehicle's hunting is then a mode of the bogie frame, outside this model).

    Attributes
    ----------
    longitudinal_stiffness, lateral_stiffness, vertical_stiffness : float
        ``k_x, k_y, k_z`` per journal [N/m].
    longitudinal_damping, lateral_damping, vertical_damping : float
        ``c_x, c_y, c_z`` per journal [N s/m].
    """

    longitudinal_stiffness: float = 5.0e6
    lateral_stiffness: float = 2.0e6
    vertical_stiffness: float = 1.22e6
    longitudinal_damping: float = 0.0
    lateral_damping: float = 0.0
    vertical_damping: float = 4.0e3

    @property
    def stiffness(self) -> tuple[float, float, float]:
        return (self.longitudinal_stiffness, self.lateral_stiffness, self.vertical_stiffness)

    @property
    def damping(self) -> tuple[float, float, float]:
        return (self.longitudinal_damping, self.lateral_damping, self.vertical_damping)


#: No primary suspension (the kinematic, Klingel, case).
NO_SUSPENSION = Suspension(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Contact:
    """Wheel-rail contact, the same at both wheels.

    Attributes
    ----------
    conicity : float
        Equivalent conicity ``lambda`` [-].
    axle_load : float
        ``W``, the vertical load on the axle [N] (default: 23.5 t, the axle load of
        1520 mm gauge freight wagons, times 9.81 m/s^2).  It sets the gravitational
        stiffness.
    longitudinal_creep : float
        Kalker's ``f11 = G*a*b*C11`` per wheel [N].
    lateral_creep : float
        Kalker's ``f22 = G*a*b*C22`` per wheel [N].
    normal_stiffness : float
        Linearised Hertz stiffness of each contact ``k_N = 3*N/(2*delta)`` [N/m]
        (``delta`` the normal approach under the wheel load ``N``).
    gravitational_stiffness : bool
        Include the gravitational terms: the lateral stiffness ``W*lambda/a0`` or, on the
        cone, the normal loads' rotation with the wheel and their moment arms.
    on_cone : bool
        Write the contact on the coned tread (the module's "On the cone", the default):
        the normal gap, the rolling radius and the normal loads at the contact point,
        the spin creepage; so the kinematic roll and its gyroscopic coupling come out of
        the model.  False: the earlier contact, without the kinematic roll.
    contact_angle : float or None
        ``delta0`` [rad], the tread's slope at the contact (on the cone only); None: the
        cone's, ``arctan(lambda)``.
    spin_creep : float
        Kalker's ``f23 = G*(a*b)^1.5*C23`` per wheel [N m] (on the cone only).
    spin_moment_creep : float
        Kalker's ``f33 = G*(a*b)^2*C33`` per wheel [N m^2] (on the cone only).
    yaw_gravitational_stiffness : float or None
        The part of the wheelset's yaw gravitational stiffness [N m/rad] from the
        contact points' shift along the rails (on the cone only); None:
        ``W*r0*tan(delta0)^2``, that of a cone on a knife-edge rail.  The inward motion
        of the contact circles under a yaw (the compressed axle) adds ``-W*t*a0``
        always: in all ``W*t*(r0*t - a0)``, the textbooks' negative ``-W*lambda*a0`` to
        first order.

    The default creep coefficients are of the order found for a new wheel on a new rail
    under a wheel load of about 100 kN (contact ellipse semi-axes of 6 to 7 mm, Kalker's
    ``C11``, ``C22`` near 3.5 to 4 for ``nu = 0.25``): give your own with
    :func:`kalker_creep_coefficients`.
    """

    conicity: float = 0.2
    axle_load: float = 23.5e3 * 9.81
    longitudinal_creep: float = 1.0e7
    lateral_creep: float = 1.0e7
    normal_stiffness: float = 1.5e9
    gravitational_stiffness: bool = True
    on_cone: bool = True
    contact_angle: float | None = None
    spin_creep: float = 0.0
    spin_moment_creep: float = 0.0
    yaw_gravitational_stiffness: float | None = None

    @property
    def angle(self) -> float:
        """``delta0`` [rad]: :attr:`contact_angle`, or the cone's ``arctan(lambda)``."""
        return math.atan(self.conicity) if self.contact_angle is None else self.contact_angle

    def yaw_gravity(self, rolling_radius: float) -> float:
        """The wheelset's yaw gravitational stiffness [N m/rad] on the cone:
        :attr:`yaw_gravitational_stiffness`, or ``W r0 tan(delta0)^2`` (see
        :func:`build_system`)."""
        if self.yaw_gravitational_stiffness is not None:
            return self.yaw_gravitational_stiffness
        return self.axle_load * rolling_radius * math.tan(self.angle) ** 2


def kalker_creep_coefficients(shear_modulus: float, semi_axis_a: float, semi_axis_b: float,
                              c11: float, c22: float) -> tuple[float, float]:
    """Kalker's linear creep coefficients ``(f11, f22) = G*a*b*(C11, C22)`` [N].

    Parameters
    ----------
    shear_modulus : float
        Combined shear modulus ``G`` of wheel and rail [Pa].
    semi_axis_a, semi_axis_b : float
        Semi-axes of the Hertz contact ellipse, rolling and lateral direction [m].
    c11, c22 : float
        Kalker's non-dimensional coefficients for the ellipse's ratio ``a/b`` and the
        Poisson ratio (Kalker's table, reproduced in Garg and Dukkipati, "Dynamics of
        Railway Vehicle Systems", and in Iwnicki, "Handbook of Railway Vehicle
        Dynamics") [-].

    Examples
    --------
    With illustrative coefficients (read yours from the table):

    >>> f11, f22 = kalker_creep_coefficients(8.0e10, 6e-3, 5e-3, 4.0, 3.5)
    >>> round(f11 / 1e6, 2), round(f22 / 1e6, 2)
    (9.6, 8.4)
    """
    ab = shear_modulus * semi_axis_a * semi_axis_b
    return ab * c11, ab * c22


@dataclass(frozen=True)
class HuntingOptions:
    """Numerical choices of the hunting analysis.

    Attributes
    ----------
    speed_min : float
        Lowest travel speed analysed [m/s] (the creep forces are singular at ``V = 0``).
    speed_max : float or None
        Highest travel speed [m/s]; None: the model file's ``speed.max`` times ``r0``.
    count : int
        Modes computed at each speed, by ``|lambda|`` (the free spin's zero included).
    arnoldi_extra : int
        Eigenvalues the Arnoldi solver of the full model computes beyond ``2*count``
        (:class:`wheelset.fe.eigen.EigenOptions` ``extra``): the creep forces give
        overdamped modes of large ``|lambda|`` at low speed.
    sweep : int
        Speeds of the root locus, ``speed_min .. speed_max``.
    eigen : EigenOptions or None
        Solver; None: Arnoldi for the full model, dense for the Ritz models.
    scan : ScanOptions
        The stability scan (grid, bisection, Brent's tolerance).
    """

    speed_min: float = 1.0
    speed_max: float | None = None
    count: int = 8
    arnoldi_extra: int = 8
    sweep: int = 41
    eigen: EigenOptions | None = None
    scan: ScanOptions = ScanOptions()


@dataclass(frozen=True)
class WheelGeometry:
    """Where the wheelset meets the track, from the model file.

    Attributes
    ----------
    rolling_radius : float
        ``r0`` [m], the wheels' (equal) rolling radius.
    semi_distance : float
        ``a0`` [m], half the lateral distance between the two contact points.
    wheel_nodes : tuple of int
        Mesh node of the left wheel (smaller axle ``x``, ``+y_t``), then the right one.
    contact_offsets : tuple of float
        ``contact_offset`` of each, same order [m].
    """

    rolling_radius: float
    semi_distance: float
    wheel_nodes: tuple[int, int]
    contact_offsets: tuple[float, float]


def wheel_geometry(model: Model, matrices: Matrices) -> WheelGeometry:
    """The rolling radius and contact semi-distance of a model with two equal wheels.

    Raises
    ------
    ModelError
        Not exactly two wheels, or wheels of different rolling radii.
    """
    wheels = [(d, n) for d, n in zip(model.disks, matrices.mesh.disk_nodes) if d.is_wheel]
    if len(wheels) != 2:
        raise ModelError(f"{model.source}: disks: the hunting analysis needs exactly two "
                         f"wheels (disks with rolling_radius), found {len(wheels)}")
    radii = [d.rolling_radius for d, _ in wheels]
    if abs(radii[0] - radii[1]) > 1e-12 * max(radii):
        raise ModelError(f"{model.source}: disks: the wheels' rolling_radius must be equal "
                         f"for the nominal rolling radius, found {radii[0]!r} and "
                         f"{radii[1]!r} ({wheels[0][0].name}, {wheels[1][0].name})")
    wheels.sort(key=lambda w: w[0].position + w[0].contact_offset)
    (left, nl), (right, nr) = wheels
    distance = (right.position + right.contact_offset) - (left.position + left.contact_offset)
    return WheelGeometry(rolling_radius=float(radii[0]), semi_distance=0.5 * distance,
                         wheel_nodes=(nl, nr),
                         contact_offsets=(left.contact_offset, right.contact_offset))


def klingel_wavelength(rolling_radius: float, semi_distance: float, conicity: float) -> float:
    """Klingel's wavelength of the kinematic oscillation ``2*pi*sqrt(r0*a0/lambda)`` [m].

    >>> round(klingel_wavelength(0.4785, 0.79, 0.2), 4)
    8.6381
    """
    return 2.0 * math.pi * math.sqrt(rolling_radius * semi_distance / conicity)


def _row(n: int, node: int, rows: np.ndarray) -> sp.csr_matrix:
    """Rows on one node's DOFs, placed in an ``n``-DOF vector space."""
    full = np.zeros((rows.shape[0], n))
    full[:, DOFS_PER_NODE * node:DOFS_PER_NODE * (node + 1)] = rows
    return sp.csr_matrix(full)


def _dof_row(n: int, node: int, dof: int, sign: float = 1.0) -> sp.csr_matrix:
    rows = np.zeros((1, DOFS_PER_NODE))
    rows[0, dof] = sign
    return _row(n, node, rows)


@dataclass(frozen=True)
class HuntingSystem:
    """The wheelset, its suspension and contacts, ready for one linear model per speed.

    ``basis`` is None for the full model, else the Ritz basis ``q = T eta``.
    Build with :func:`build_system`.
    """

    model: Model
    matrices: Matrices
    geometry: WheelGeometry
    contact: Contact
    suspension: Suspension
    variant: str
    K_fixed: sp.csr_matrix  #: suspension, normal contact, gravity, creep (V-independent)
    C_fixed: sp.csr_matrix  #: suspension dampers
    C_creep: sp.csr_matrix  #: creep damping times V [N s/m * m/s]
    basis: np.ndarray | None = field(default=None, repr=False)
    #: Columns of ``basis`` that are rigid motions of the axle (Ritz variants).
    rigid_columns: tuple[int, ...] = ()
    #: Largest relative size of the shaft's projected stiffness on ``rigid_columns``
    #: taken as round-off (it is taken out, see :func:`linear_model`).
    rigid_round_off: float = 1e-12

    @property
    def n_dof(self) -> int:
        return self.matrices.n_dof if self.basis is None else self.basis.shape[1]

    def spin(self, speed: float) -> float:
        """``omega = -V/r0`` [rad/s] at travel speed ``speed`` [m/s]."""
        return -speed / self.geometry.rolling_radius


def build_system(model: Model, contact: Contact = Contact(),
                 suspension: Suspension = Suspension(), variant: str = "flexible",
                 basis: np.ndarray | None = None) -> HuntingSystem:
    """Assemble the wheelset, suspension and contact operators.

    Parameters
    ----------
    model : Model
    contact : Contact
    suspension : Suspension
    variant : {"flexible", "rigid", "reduced"}
        ``flexible``: the full finite-element model; ``rigid``: the six rigid motions as
        a Ritz basis; ``reduced``: the Ritz basis ``basis`` (see :func:`reduced_basis`).
    basis : ndarray, shape (n_dof, k), optional
        Required for ``reduced``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, found {variant!r}")
    problems = []
    if not contact.conicity > 0:
        problems.append(f"conicity: expected a positive equivalent conicity, found "
                        f"{contact.conicity!r}")
    for name in ("axle_load", "longitudinal_creep", "lateral_creep", "normal_stiffness"):
        value = getattr(contact, name)
        if not (math.isfinite(value) and value > 0):
            problems.append(f"{name}: expected a positive finite value, found {value!r}")
    for name in ("spin_creep", "spin_moment_creep"):
        value = getattr(contact, name)
        if not (math.isfinite(value) and value >= 0):
            problems.append(f"{name}: expected a finite value >= 0, found {value!r}")
    if not (math.isfinite(contact.angle) and 0 <= contact.angle < 0.5 * math.pi):
        problems.append(f"contact_angle: expected in [0, pi/2) rad, found "
                        f"{contact.contact_angle!r}")
    for name in ("longitudinal_stiffness", "lateral_stiffness", "vertical_stiffness",
                 "longitudinal_damping", "lateral_damping", "vertical_damping"):
        value = getattr(suspension, name)
        if not (math.isfinite(value) and value >= 0):
            problems.append(f"suspension {name}: expected a finite value >= 0, "
                            f"found {value!r}")
    if problems:
        raise ValueError("hunting parameters: " + "; ".join(problems))
    if (variant == "reduced") != (basis is not None):
        raise ValueError("basis: expected a Ritz basis for variant 'reduced' and none for "
                         f"the others (variant {variant!r})")

    matrices = assemble(model, supports="free")
    geo = wheel_geometry(model, matrices)
    n = matrices.n_dof
    K = sp.csr_matrix((n, n))
    C = sp.csr_matrix((n, n))
    for b_node in matrices.mesh.bearing_nodes:
        J = _row(n, b_node, contact_kinematics(0.0, 0.0))  # journal, track x, y, z
        K = K + J.T @ sp.diags(suspension.stiffness) @ J
        C = C + J.T @ sp.diags(suspension.damping) @ J
    K_contact, Cv = (_cone_contact if contact.on_cone else _centre_contact)(matrices, geo,
                                                                            contact)
    K = K + K_contact
    rigid_columns: tuple[int, ...] = ()
    if variant == "rigid":
        basis = rigid_motions(matrices.mesh.nodes)
        rigid_columns = tuple(range(basis.shape[1]))
    elif variant == "reduced":
        rigid_columns = tuple(int(j) for j in np.flatnonzero(_is_rigid(basis, matrices)))
    return HuntingSystem(model=model, matrices=matrices, geometry=geo, contact=contact,
                         suspension=suspension, variant=variant, K_fixed=K.tocsr(),
                         C_fixed=C.tocsr(), C_creep=Cv.tocsr(), basis=basis,
                         rigid_columns=rigid_columns)


def _centre_contact(matrices: Matrices, geo: WheelGeometry, contact: Contact
                    ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The stiffness and the creep damping (times ``V``) of both contacts as the module's
    docstring states them: the rolling radius from the wheel centre's lateral motion,
    the normal spring vertical, gravity as a lateral spring at each wheel centre."""
    n = matrices.n_dof
    r0, a0, lam = geo.rolling_radius, geo.semi_distance, contact.conicity
    gravity = contact.axle_load * lam / (2.0 * a0) if contact.gravitational_stiffness else 0.0
    K = sp.csr_matrix((n, n))
    Cv = sp.csr_matrix((n, n))
    for side, node, offset in zip((1.0, -1.0), geo.wheel_nodes, geo.contact_offsets):
        S = _row(n, node, contact_kinematics(r0, offset))
        Sx, Sy, Sz = S[0], S[1], S[2]
        y_w = _dof_row(n, node, U, -1.0)  # wheel-centre lateral y_t = -u
        psi_w = _dof_row(n, node, PSI)  # the wheel's yaw about z_t
        Cv = Cv + contact.longitudinal_creep * (Sx.T @ Sx) + contact.lateral_creep * (Sy.T @ Sy)
        K = (K - (contact.longitudinal_creep * side * lam / r0) * (Sx.T @ y_w)
             - contact.lateral_creep * (Sy.T @ psi_w)
             + contact.normal_stiffness * (Sz.T @ Sz) + gravity * (y_w.T @ y_w))
    return K.tocsr(), Cv.tocsr()


def _cone_contact(matrices: Matrices, geo: WheelGeometry, contact: Contact
                  ) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """The stiffness and the creep damping (times ``V``) of both contacts written on the
    coned tread (the module's "On the cone"), per wheel ``s``:

    * gap ``g = (S_z - s t S_y) q`` with ``t = tan(delta0)``: the rail meets the tread
      where the contact point's material has moved across it (``S_y q``, the wheel's
      tilt included), ``s t S_y q`` lower; the spring ``k_N`` on ``g``;
    * rolling radius ``r0 + s lambda S_y q`` in the longitudinal creepage;
    * spin creepage ``(R_n q')/V``, ``R_n`` the wheel's rotation rate about the contact
      normal ``(0, -s sin delta0, cos delta0)`` (a tilt turns the spin axis and the
      cone's normal together: the spin's part about the normal stays ``-s sin(delta0)
      V/r0``, a constant left out of the perturbation);
      ``F_y = -f22 xi_y - f23 xi_sp``, ``M_n = f23 xi_y - f33 xi_sp``;
    * gravity (the normal load ``W/2`` per wheel at the contact): the normal turns with
      the wheel's tilt ``theta_w``, the load's arm about the wheel centre changes with
      the centre's lateral and vertical motion, and the contact point moves along the
      rail by ``s r0 t psi_w`` under a yaw ``psi_w`` (the yaw gravitational stiffness).
    """
    n = matrices.n_dof
    r0, lam = geo.rolling_radius, contact.conicity
    delta = contact.angle
    t, cd, sd = math.tan(delta), math.cos(delta), math.sin(delta)
    load = 0.5 * contact.axle_load if contact.gravitational_stiffness else 0.0
    f11, f22 = contact.longitudinal_creep, contact.lateral_creep
    f23, f33 = contact.spin_creep, contact.spin_moment_creep
    yaw_gravity = 0.5 * contact.yaw_gravity(r0) if contact.gravitational_stiffness else 0.0
    K = sp.csr_matrix((n, n))
    Cv = sp.csr_matrix((n, n))
    for side, node, offset in zip((1.0, -1.0), geo.wheel_nodes, geo.contact_offsets):
        S = _row(n, node, contact_kinematics(r0, offset))
        Sx, Sy, Sz = S[0], S[1], S[2]
        psi_w, theta_w = _dof_row(n, node, PSI), _dof_row(n, node, THETA)
        y_w, z_w = _dof_row(n, node, U, -1.0), _dof_row(n, node, W)
        gap = Sz - side * t * Sy
        normal_rate = cd * psi_w + side * sd * _dof_row(n, node, PHI)
        Cv = (Cv + f11 * (Sx.T @ Sx) + f22 * (Sy.T @ Sy) + f23 * (Sy.T @ normal_rate)
              - f23 * (normal_rate.T @ Sy) + f33 * (normal_rate.T @ normal_rate))
        K = (K + contact.normal_stiffness * (gap.T @ gap)
             - (f11 * side * lam / r0) * (Sx.T @ Sy) - f22 * (Sy.T @ psi_w)
             + f23 * (normal_rate.T @ psi_w)
             # the normal load turning with the tilt, at the contact point ...
             + load * (Sy.T @ theta_w) + (side * t * load) * (Sz.T @ theta_w)
             # ... its arm about the moving wheel centre ...
             + load * (theta_w.T @ y_w) + (side * t * load) * (theta_w.T @ z_w)
             # ... and under a yaw, the contact point's shift along the rail and the
             # contact circle's inward motion (its outward offset is -s*offset).
             + (yaw_gravity + side * offset * t * load) * (psi_w.T @ psi_w))
    # The normal loads' lateral parts press the wheels together: the axle between them
    # is compressed by W/2 tan(delta0), whose geometric stiffness carries the inward
    # motion of the wheels under a roll or a yaw of the wheelset (-W t b each, 2b the
    # distance of the wheels: the negative yaw gravitational stiffness of the textbooks).
    K = K + _axle_under_axial_force(matrices, geo.wheel_nodes, -load * t)
    return K.tocsr(), Cv.tocsr()


def _axle_under_axial_force(matrices: Matrices, wheel_nodes: tuple[int, int],
                            tension: float) -> sp.csr_matrix:
    """The geometric stiffness of the axle's elements between the two wheels under the
    axial force ``tension`` [N] (negative: compression): ``tension/2 * integral of
    (v'^2 + w'^2) dx`` with the elements' cubic shape functions (``v' = psi``,
    ``w' = -theta``)."""
    n, nodes = matrices.n_dof, matrices.mesh.nodes
    K = sp.lil_matrix((n, n))
    first, last = sorted(wheel_nodes)
    for e in range(first, last):
        L = nodes[e + 1] - nodes[e]
        k = tension / (30.0 * L) * np.array([[36, 3 * L, -36, 3 * L],
                                              [3 * L, 4 * L * L, -3 * L, -L * L],
                                              [-36, -3 * L, 36, -3 * L],
                                              [3 * L, -L * L, -3 * L, 4 * L * L]])
        for translation, rotation, sign in ((V, PSI, 1.0), (W, THETA, -1.0)):
            dofs = [DOFS_PER_NODE * e + translation, DOFS_PER_NODE * e + rotation,
                    DOFS_PER_NODE * (e + 1) + translation,
                    DOFS_PER_NODE * (e + 1) + rotation]
            signs = np.array([1.0, sign, 1.0, sign])
            K[np.ix_(dofs, dofs)] += k * np.outer(signs, signs)
    return K.tocsr()


def _is_rigid(basis: np.ndarray, matrices: Matrices, tolerance: float = 1e-10) -> np.ndarray:
    """Which columns of a Ritz basis are rigid motions of the axle (lie in their span to
    ``tolerance``, relative)."""
    X = rigid_motions(matrices.mesh.nodes)
    coef, *_ = np.linalg.lstsq(X, basis, rcond=None)
    residual = np.linalg.norm(basis - X @ coef, axis=0)
    return residual <= tolerance * np.linalg.norm(basis, axis=0)


def reduced_basis(model: Model, fmax: float, corrections: bool = True) -> np.ndarray:
    """The Ritz basis of the free reduced model (:func:`~.reduce_model`
    with ``supports="free"``, band ``fmax`` [Hz]) with the rigid spin added back: the
    reduced model relieves the spin (the FMU's ``omega`` input), and the spin rate
    enters the longitudinal creepage.  ``corrections=False`` leaves out the static-
    correction and augmentation vectors (normal modes alone, to compare)."""
    from ..reduction import ReductionOptions, reduce_model

    options = ReductionOptions(supports="free", fmax=fmax, static_correction=corrections,
                               augmentation=corrections)
    reduction = reduce_model(model, options)
    return np.hstack([reduction.basis.vectors, reduction.basis.rigid])


def linear_model(system: HuntingSystem, speed: float) -> SecondOrderSystem:
    """``M q'' + C q' + K q = 0`` at travel speed ``speed`` [m/s] (spin ``-V/r0``).

    In the Ritz variants ``q = T eta`` and the matrices are ``T^T (.) T``.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: expected a positive travel speed [m/s], found {speed!r}")
    fe = system_at(system.matrices, system.spin(speed), damping_spec(system.model))
    M = fe.M
    C = fe.C + system.C_fixed + system.C_creep / speed
    K = fe.K + system.K_fixed
    if system.basis is None:
        return SecondOrderSystem(M=M, C=sp.csr_matrix(C), K=sp.csr_matrix(K), speed=fe.speed,
                                 frame="inertial", rigid_motions=fe.rigid_motions)
    T = system.basis

    def p(A) -> sp.csr_matrix:
        return sp.csr_matrix(T.T @ (A @ T))

    Mr = T.T @ (M @ T)
    Mr = 0.5 * (Mr + Mr.T)
    Kr = T.T @ (K @ T)
    # The shaft does not strain under a rigid motion: K_s r = 0 and, R r being rigid too,
    # K_s R r = 0.  Projected, the columns of the rigid basis vectors hold round-off of
    # the shaft's stiffness terms instead (1e-15 of them), which would hide the free
    # rigid motions (the spin; without suspension also the longitudinal translation)
    # from the solver.  So the shaft part K_s (I - W*b*R) is taken out of those columns.
    cols = list(system.rigid_columns)
    if cols:
        d = damping_spec(system.model)
        Tr = T[:, cols]
        if d.frame == "rotating":
            Tr = Tr - fe.speed * d.stiffness_coefficient * (system.matrices.R @ Tr)
        shaft = T.T @ (system.matrices.K_shaft @ Tr)
        scale = (np.abs(T).T @ (abs(system.matrices.K_shaft) @ np.abs(Tr))).max()
        if np.abs(shaft).max() > system.rigid_round_off * scale:
            raise ValueError(f"basis columns {cols}: expected rigid motions, the shaft "
                             f"strains them ({np.abs(shaft).max():.3g} against terms of "
                             f"{scale:.3g})")
        Kr[:, cols] -= shaft
    rigid = np.linalg.solve(Mr, T.T @ (M @ fe.rigid_motions))  # rigid motions in eta
    return SecondOrderSystem(M=sp.csr_matrix(Mr), C=p(C), K=sp.csr_matrix(Kr), speed=fe.speed,
                             frame="inertial", rigid_motions=rigid)


def _eigen_options(system: HuntingSystem, options: HuntingOptions) -> EigenOptions:
    if options.eigen is not None:
        return options.eigen
    if system.basis is None:
        return EigenOptions(method="arnoldi", extra=options.arnoldi_extra)
    return EigenOptions(method="dense")


def modes_at(system: HuntingSystem, speed: float,
             options: HuntingOptions = HuntingOptions()) -> ModeSet:
    """The lowest ``options.count`` modes at travel speed ``speed`` [m/s], the exact
    zeros of the free rigid motions first (:func:`wheelset.fe.eigen.modes`).

    The Ritz variants are solved densely here, with the same exact zeros
    (:func:`wheelset.fe.eigen.zero_eigenvalues`); their coordinates are not nodal DOFs, so
    their modes are not classified (kind ``mixed``).
    """
    lin = linear_model(system, speed)
    count = min(options.count, 2 * lin.M.shape[0])
    label = damping_spec(system.model).frame
    if system.basis is None:
        return modes(lin, count, _eigen_options(system, options), label)
    return _ritz_modes(lin, count, _eigen_options(system, options), label)


def _ritz_modes(lin: SecondOrderSystem, count: int, options: EigenOptions,
                label: str) -> ModeSet:
    n = lin.M.shape[0]
    lam, vec = sla.eig(state_matrix(lin))
    rigid, lam, vec = without_rigid_zeros(lin, lam, vec, options)
    scale = np.maximum(np.abs(lam), 1.0)
    idx = np.flatnonzero(lam.imag >= -1e-9 * scale)
    idx = idx[np.argsort(np.abs(lam[idx]), kind="stable")][:max(count - rigid.shape[1], 0)]
    values = np.concatenate([np.zeros(rigid.shape[1], complex), lam[idx]])
    shapes = np.hstack([rigid.astype(complex), vec[:n, idx]])
    big = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(shapes.shape[1])]
    return ModeSet(eigenvalues=values, shapes=shapes / np.where(big == 0, 1.0, big),
                   kinds=("rigid",) * rigid.shape[1] + ("mixed",) * len(idx),
                   whirl=np.zeros(len(values)), speed=lin.speed, frame=lin.frame,
                   damping=label)


def _moving(found: ModeSet) -> np.ndarray:
    """Eigenvalues other than the exact zeros of the free rigid motions (the spin, and
    without suspension the longitudinal translation), which :func:`wheelset.fe.eigen.modes`
    reports as exactly 0."""
    return found.eigenvalues[found.eigenvalues != 0]


@dataclass(frozen=True)
class HuntingMode:
    """The least damped mode at one speed.

    Attributes
    ----------
    speed : float
        Travel speed [m/s].
    eigenvalue : complex
        ``alpha + i*beta`` [1/s, rad/s].
    frequency_hz : float
    lateral, yaw, torsion : complex
        The mode shape, normalised to a unit lateral (``y_t``) displacement of the
        wheelset centre (the mean of the two wheel centres) [m]: the yaw angle (mean of
        the wheels') times ``a0`` [m], and the torsion between the wheels,
        ``r0*(phi_left - phi_right)/2`` [m] (0 for the rigid wheelset).  Complex:
        amplitude and phase against the lateral motion.
    shape : ndarray of complex
        The whole shape on the finite-element DOFs, same normalisation.
    """

    speed: float
    eigenvalue: complex
    frequency_hz: float
    lateral: complex
    yaw: complex
    torsion: complex
    shape: np.ndarray = field(repr=False)


def least_damped_mode(system: HuntingSystem, speed: float,
                      options: HuntingOptions = HuntingOptions()) -> HuntingMode:
    """The mode of least damping coefficient at ``speed`` [m/s], with its shape."""
    found = modes_at(system, speed, options)
    moving = np.flatnonzero(found.eigenvalues != 0)
    lam = found.eigenvalues[moving]
    j = moving[int(np.argmin(-lam.real / np.abs(lam)))]
    q = found.shapes[:, j]
    if system.basis is not None:
        q = system.basis @ q
    geo = system.geometry
    (nl, nr) = geo.wheel_nodes

    def at(node: int, dof: int) -> complex:
        return complex(q[DOFS_PER_NODE * node + dof])

    lateral = -0.5 * (at(nl, U) + at(nr, U))
    yaw = 0.5 * (at(nl, PSI) + at(nr, PSI)) * geo.semi_distance
    torsion = 0.5 * (at(nl, PHI) - at(nr, PHI)) * geo.rolling_radius
    scale = lateral if abs(lateral) > 0 else 1.0
    value = complex(found.eigenvalues[j])
    return HuntingMode(speed=float(speed), eigenvalue=value,
                       frequency_hz=abs(value.imag) / (2 * math.pi),
                       lateral=lateral / scale, yaw=yaw / scale, torsion=torsion / scale,
                       shape=q / scale)


def lateral_eigenvalue(system: HuntingSystem, speed: float, count: int = 12) -> complex:
    """The eigenvalue of the least damped mode at ``speed`` [m/s] whose wheel centres
    move more laterally than longitudinally (of the ``count`` lowest): the hunting mode,
    where the least damped one may be the fore-aft mode on the longitudinal springs,
    which rolls on the free spin (a model that holds the spin, such as the FMU, has
    none)."""
    found = modes_at(system, speed, HuntingOptions(count=count))
    (nl, nr) = system.geometry.wheel_nodes
    best = None
    for lam, q in zip(found.eigenvalues, found.shapes.T):
        if lam == 0 or lam.imag <= 0:
            continue
        if system.basis is not None:
            q = system.basis @ q
        lateral = abs(q[DOFS_PER_NODE * nl + U] + q[DOFS_PER_NODE * nr + U])
        longitudinal = abs(q[DOFS_PER_NODE * nl + V] + q[DOFS_PER_NODE * nr + V])
        if lateral > longitudinal and (best is None or lam.real > best.real):
            best = complex(lam)
    if best is None:
        raise ValueError(f"at {speed} m/s: no oscillatory lateral mode among the {count} "
                         "lowest")
    return best


@dataclass(frozen=True)
class HuntingResult:
    """Hunting analysis of one wheelset variant at one conicity.

    Attributes
    ----------
    variant : str
        ``flexible``, ``rigid`` or ``reduced``.
    conicity : float
    speeds : ndarray, shape (n,)
        Travel speeds of the root locus [m/s].
    eigenvalues : ndarray of complex, shape (n, count)
        The lowest modes at each speed (upper half plane, the free spin's zero left out,
        nan-padded), not tracked [1/s, rad/s].
    least_damping : ndarray, shape (n,)
        Least damping coefficient ``D = -alpha/|lambda|`` at each speed [-].
    critical_speed : float or None
        Lowest travel speed with a growing mode [m/s]; None: stable up to ``speed_max``.
    critical_spin : float or None
        The spin speed there, ``-V/r0`` [rad/s].
    hunting : HuntingMode or None
        The least damped mode at the critical speed.
    scan_resolution : float
        Finest speed step the stability scan reached near the limit [m/s].
    speed_max : float
        [m/s]
    """

    variant: str
    conicity: float
    speeds: np.ndarray
    eigenvalues: np.ndarray
    least_damping: np.ndarray
    critical_speed: float | None
    critical_spin: float | None
    hunting: HuntingMode | None
    scan_resolution: float
    speed_max: float


def speed_limit(system: HuntingSystem, options: HuntingOptions = HuntingOptions()) -> float:
    """The highest travel speed analysed [m/s]."""
    if options.speed_max is not None:
        return float(options.speed_max)
    return system.model.speed_max * system.geometry.rolling_radius


def critical_speed(system: HuntingSystem, options: HuntingOptions = HuntingOptions(),
                   progress: bool = False) -> tuple[float | None, float]:
    """The lowest travel speed in ``speed_min..speed_max`` with a growing mode [m/s]
    (None if none) and the scan's resolution [m/s]; ``progress`` draws a bar over the
    scan's grid (:mod:`wheelset.progress`)."""
    return scan_speeds(lambda v: modes_at(system, v, options), system, options, progress)


def scan_speeds(modes_at_speed, system: HuntingSystem, options: HuntingOptions,
                progress: bool = False) -> tuple[float | None, float]:
    """The stability scan of :func:`critical_speed` over ``speed_min..speed_max``
    (``system``'s, :func:`speed_limit`) for any ``modes_at_speed``: travel speed [m/s]
    -> :class:`~wheelset.fe.eigen.ModeSet` (the single wheelset's, a bogie's)."""
    v0 = options.speed_min
    top = speed_limit(system, options)
    if not (v0 > 0 and top > v0):
        raise ValueError(f"speeds: expected 0 < speed_min < speed_max, found "
                         f"{v0!r} and {top!r} m/s")
    scan = scan_stability(lambda s: _moving(modes_at_speed(v0 + s)), top - v0,
                          options.scan, progress)
    return (None if scan.threshold is None else v0 + scan.threshold), scan.resolution


def analyse(system: HuntingSystem, options: HuntingOptions = HuntingOptions(),
            progress: bool = False) -> HuntingResult:
    """Critical speed, the hunting mode there, and the root locus over speed;
    ``progress`` draws a bar over the stability scan and one over the root locus."""
    vc, resolution = critical_speed(system, options, progress)
    top = speed_limit(system, options)
    speeds = np.linspace(options.speed_min, top, options.sweep)
    values = np.full((len(speeds), options.count), np.nan + 0j)
    damping = np.zeros(len(speeds))
    for i, v in enumerate(bar(speeds, desc=f"root locus ({system.variant})",
                              unit="speed", enabled=progress)):
        lam = _moving(modes_at(system, v, options))
        values[i, :len(lam)] = lam
        damping[i] = least_damping(lam)
    hunting = None if vc is None else least_damped_mode(system, vc, options)
    return HuntingResult(variant=system.variant, conicity=system.contact.conicity,
                         speeds=speeds, eigenvalues=values, least_damping=damping,
                         critical_speed=vc,
                         critical_spin=None if vc is None else system.spin(vc),
                         hunting=hunting, scan_resolution=resolution, speed_max=top)


def with_mesh(model: Model, max_element_length: float) -> Model:
    """The same model meshed with another ``max_element_length`` [m]."""
    return replace(model, max_element_length=max_element_length)
