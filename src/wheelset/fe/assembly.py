"""Model -> mesh and global sparse matrices.

The fixed-frame (inertial) equation of motion, speed ``W`` [rad/s]::

    M q'' + (W*G + B_rot + B_stat + C_b) q' + (K - W*B_rot*R) q = f

with ``K`` the shaft stiffness plus the bearings, ``B = a*M_s + b*K_s`` the shaft's
proportional damping, acting on the velocity relative to the material (``B_rot = B`` for rotating, material damping, ``B_stat = B`` for
stationary damping), ``C_b`` the bearing damping and ``R`` the rotation generator
``(v, w) -> (-w, v)``, ``(theta, psi) -> (-psi, theta)`` at every node.

In the rotating frame (the paper's coordinates) ``q_fixed = exp(W*t*R) q_rot`` gives::

    M q'' + (2W*M*R + W*G + B_rot + B_stat + C_b) q'
          + (K + W^2*M*R^2 + W^2*G*R + W*(B_stat + C_b)*R) q = 0

which holds only where every operator commutes with ``R``: isotropic bearings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .elements import DOFS_PER_NODE, PHI, PSI, THETA, U, V, W
from .elements import bearing as bearing_element
from .elements import disk as disk_element
from .elements import shaft as shaft_element
from .elements import timoshenko
from ..exceptions import FrameError
from .model import Model

#: Points closer than this are one mesh node [m].
NODE_TOLERANCE = 1e-9

FRAMES = ("inertial", "rotating")
#: ``ground``: the bearings are springs to a fixed axle box (the paper's model);
#: ``free``: the bearing springs are left out, the journals are interface points.
SUPPORTS = ("ground", "free")
DAMPING_CHOICES = ("model", "none", "rotating", "stationary")


@dataclass(frozen=True)
class Mesh:
    """Nodes and elements of the axle, with the nodes that carry disks and bearings."""

    nodes: np.ndarray  #: x of each node [m]
    outer_diameter: np.ndarray  #: per element [m]
    inner_diameter: np.ndarray  #: per element [m]
    disk_nodes: tuple[int, ...]  #: node index of each disk, in model order
    bearing_nodes: tuple[int, ...]  #: node index of each bearing, in model order

    @property
    def lengths(self) -> np.ndarray:
        """Element lengths [m]."""
        return np.diff(self.nodes)

    @property
    def n_dof(self) -> int:
        return DOFS_PER_NODE * len(self.nodes)

    def dof(self, node: int, which: int) -> int:
        """Global index of DOF ``which`` (``elements.U`` ... ``elements.PSI``) of a node."""
        return DOFS_PER_NODE * node + which


def build_mesh(model: Model) -> Mesh:
    """Deterministic mesh: nodes at every section boundary, disk and bearing; each
    interval between such points split into ``ceil(length / max_element_length)`` equal
    elements.
    """
    bounds = np.concatenate([[0.0], np.cumsum([s.length for s in model.sections])])
    points = np.concatenate([bounds, [d.position for d in model.disks],
                             [b.position for b in model.bearings]])
    points = np.sort(points)
    keypoints = [points[0]]
    for x in points[1:]:
        if x - keypoints[-1] > NODE_TOLERANCE:
            keypoints.append(x)
    nodes = [keypoints[0]]
    for a, b in zip(keypoints[:-1], keypoints[1:]):
        n = math.ceil((b - a) / model.max_element_length - 1e-12)
        nodes.extend(a + (b - a) * np.arange(1, n + 1) / n)
    nodes = np.array(nodes)

    mids = 0.5 * (nodes[:-1] + nodes[1:])
    section_of = np.clip(np.searchsorted(bounds, mids) - 1, 0, len(model.sections) - 1)
    outer = np.array([model.sections[i].outer_diameter for i in section_of])
    inner = np.array([model.sections[i].inner_diameter for i in section_of])

    def node_at(x: float) -> int:
        return int(np.argmin(np.abs(nodes - x)))

    return Mesh(nodes=nodes, outer_diameter=outer, inner_diameter=inner,
                disk_nodes=tuple(node_at(d.position) for d in model.disks),
                bearing_nodes=tuple(node_at(b.position) for b in model.bearings))


@dataclass(frozen=True)
class Matrices:
    """Global sparse matrices of a model (CSR, ``n_dof x n_dof``), fixed frame.

    The shaft's own mass and stiffness are kept apart so that damping coefficients can
    be changed without assembling again.
    """

    mesh: Mesh
    M: sp.csr_matrix  #: total mass: shaft + disks [kg, kg m^2]
    G: sp.csr_matrix  #: gyroscopic, per unit speed, skew [kg m^2]
    K: sp.csr_matrix  #: shaft + bearing stiffness [N/m, N m/rad]
    M_shaft: sp.csr_matrix  #: shaft mass alone
    K_shaft: sp.csr_matrix  #: shaft stiffness alone
    C_bearing: sp.csr_matrix  #: bearing damping, stationary [N s/m]
    R: sp.csr_matrix  #: rotation generator (lateral DOFs only)
    isotropic: bool  #: every operator commutes with R (the rotating frame is valid)
    supports: str = "ground"  #: one of :data:`SUPPORTS`

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]


def _scatter(n_dof: int, blocks) -> sp.csr_matrix:
    """Sum dense blocks ``(first_dof, matrix)`` into a sparse matrix."""
    rows, cols, vals = [], [], []
    for first, block in blocks:
        r, c = np.nonzero(block)
        rows.append(r + first)
        cols.append(c + first)
        vals.append(block[r, c])
    if not rows:
        return sp.csr_matrix((n_dof, n_dof))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n_dof, n_dof))


def rotation_generator(n_nodes: int) -> sp.csr_matrix:
    """``R``: ``(v, w) -> (-w, v)`` and ``(theta, psi) -> (-psi, theta)`` at every node."""
    block = np.zeros((DOFS_PER_NODE, DOFS_PER_NODE))
    block[V, W], block[W, V] = -1.0, 1.0
    block[THETA, PSI], block[PSI, THETA] = -1.0, 1.0
    return sp.kron(sp.identity(n_nodes), sp.csr_matrix(block), format="csr")


def shear_coefficient(model: Model, outer_diameter: float, inner_diameter: float) -> float:
    """kappa of a section [-]: the model file's, or Cowper's for the hollow circle."""
    if model.shaft.shear_coefficient is not None:
        return model.shaft.shear_coefficient
    mat = model.material
    return timoshenko.cowper_shear_coefficient(
        outer_diameter, inner_diameter,
        timoshenko.poisson_ratio(mat.youngs_modulus, mat.shear_modulus))


def shaft_matrices(model: Model, length: float, outer_diameter: float,
                   inner_diameter: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, gyroscopic and stiffness matrices of one shaft element of the model's
    theory (``model.shaft.theory``)."""
    mat = model.material
    section = shaft_element.CrossSection.circular(outer_diameter, inner_diameter)
    if model.shaft.theory == "timoshenko":
        kappa = shear_coefficient(model, outer_diameter, inner_diameter)
        phi = timoshenko.shear_parameter(length, section, mat.youngs_modulus,
                                         mat.shear_modulus, kappa)
        return (timoshenko.mass(length, section, mat.density, phi),
                timoshenko.gyroscopic(length, section, mat.density, phi),
                timoshenko.stiffness(length, section, mat.youngs_modulus, mat.shear_modulus,
                                     kappa))
    return (shaft_element.mass(length, section, mat.density),
            shaft_element.gyroscopic(length, section, mat.density),
            shaft_element.stiffness(length, section, mat.youngs_modulus, mat.shear_modulus))


def assemble(model: Model, mesh: Mesh | None = None, supports: str = "ground") -> Matrices:
    """Assemble the global matrices of a model.

    ``supports="free"`` leaves the bearings' springs and dampers out: the wheelset is a
    free body whose journals (the bearing nodes) are loaded by the vehicle model.
    """
    if supports not in SUPPORTS:
        raise ValueError(f"supports: expected one of {', '.join(SUPPORTS)}, found {supports!r}")
    mesh = build_mesh(model) if mesh is None else mesh
    n = mesh.n_dof
    shaft_m, shaft_g, shaft_k = [], [], []
    for e, length in enumerate(mesh.lengths):
        first = DOFS_PER_NODE * e
        m, g, k = shaft_matrices(model, length, mesh.outer_diameter[e], mesh.inner_diameter[e])
        shaft_m.append((first, m))
        shaft_g.append((first, g))
        shaft_k.append((first, k))
    disk_m, disk_g = [], []
    for disk, node in zip(model.disks, mesh.disk_nodes):
        first = DOFS_PER_NODE * node
        disk_m.append((first, disk_element.mass(disk.mass, disk.polar_inertia,
                                                disk.diametral_inertia)))
        disk_g.append((first, disk_element.gyroscopic(disk.polar_inertia)))
    bearing_k, bearing_c = [], []
    for b, node in zip(model.bearings if supports == "ground" else (), mesh.bearing_nodes):
        first = DOFS_PER_NODE * node
        bearing_k.append((first, bearing_element.stiffness(b.stiffness_y, b.stiffness_z,
                                                           b.axial_stiffness)))
        bearing_c.append((first, bearing_element.damping(b.radial_damping)))

    m_shaft = _scatter(n, shaft_m)
    k_shaft = _scatter(n, shaft_k)
    return Matrices(
        mesh=mesh,
        M=(m_shaft + _scatter(n, disk_m)).tocsr(),
        G=_scatter(n, shaft_g + disk_g),
        K=(k_shaft + _scatter(n, bearing_k)).tocsr(),
        M_shaft=m_shaft, K_shaft=k_shaft,
        C_bearing=_scatter(n, bearing_c),
        R=rotation_generator(len(mesh.nodes)),
        isotropic=model.is_isotropic or supports == "free",
        supports=supports,
    )


@dataclass(frozen=True)
class DampingSpec:
    """Shaft damping actually used in an analysis."""

    mass_coefficient: float = 0.0  #: a [1/s]
    stiffness_coefficient: float = 0.0  #: b [s]
    frame: str = "none"  #: "rotating", "stationary" or "none"


def damping_spec(model: Model, choice: str = "model") -> DampingSpec:
    """Resolve a damping choice: ``model`` (the model file's), ``none``, or the model's
    coefficients in the ``rotating`` or ``stationary`` reading.
    """
    if choice not in DAMPING_CHOICES:
        raise ValueError(f"damping: expected one of {', '.join(DAMPING_CHOICES)}, "
                         f"found {choice!r}")
    d = model.damping
    if choice == "none" or (d.mass_coefficient == 0.0 and d.stiffness_coefficient == 0.0):
        return DampingSpec()
    frame = d.frame if choice == "model" else choice
    return DampingSpec(d.mass_coefficient, d.stiffness_coefficient, frame)


@dataclass(frozen=True)
class SecondOrderSystem:
    """``M q'' + C q' + K q = f`` at one speed and in one frame.

    ``rigid_motions`` holds the six rigid motions of the straight axle
    (:func:`rigid_motions`); the eigen-analysis finds among them the ones that the
    stiffness leaves free.  ``None`` for a system that is not an axle.
    """

    M: sp.csr_matrix
    C: sp.csr_matrix
    K: sp.csr_matrix
    speed: float  #: [rad/s]
    frame: str
    rigid_motions: np.ndarray | None = None  #: (n_dof, 6), see :func:`rigid_motions`


def shaft_damping(matrices: Matrices, damping: DampingSpec) -> sp.csr_matrix:
    """``B = a*M_s + b*K_s`` [N s/m]."""
    return (damping.mass_coefficient * matrices.M_shaft
            + damping.stiffness_coefficient * matrices.K_shaft).tocsr()


def system_at(matrices: Matrices, speed: float, damping: DampingSpec,
              frame: str = "inertial") -> SecondOrderSystem:
    """The second-order system at spin speed ``speed`` [rad/s] in ``frame``.

    Raises
    ------
    FrameError
        For the rotating frame with anisotropic bearings (time-variant there).
    """
    if frame not in FRAMES:
        raise ValueError(f"frame: expected one of {', '.join(FRAMES)}, found {frame!r}")
    B = shaft_damping(matrices, damping)
    zero = sp.csr_matrix(B.shape)
    b_rot = B if damping.frame == "rotating" else zero
    stationary = matrices.C_bearing + (B if damping.frame == "stationary" else zero)
    M, G, K, R = matrices.M, matrices.G, matrices.K, matrices.R
    if frame == "inertial":
        C = speed * G + stationary + b_rot
        Kt = K - speed * (b_rot @ R)
    else:
        if not matrices.isotropic:
            raise FrameError("the rotating frame needs isotropic bearings: with anisotropic "
                             "supports the rotating-frame equations are time-variant; use "
                             "frame 'inertial'")
        MR = M @ R
        C = 2.0 * speed * MR + speed * G + stationary + b_rot
        Kt = K + speed**2 * (MR @ R + G @ R) + speed * (stationary @ R)
    return SecondOrderSystem(M=M.tocsr(), C=sp.csr_matrix(C), K=sp.csr_matrix(Kt),
                             speed=speed, frame=frame,
                             rigid_motions=rigid_motions(matrices.mesh.nodes))


def rigid_motions(nodes: np.ndarray) -> np.ndarray:
    """The six rigid motions of a straight axle with nodes at ``x = nodes`` [m].

    Columns: axial translation, spin, translations along axle y and z, rotation about
    z (``v = x``, ``psi = 1``) and about y (``w = -x``, ``theta = 1``).  The shaft
    elements do not strain under any of them; which of them the bearings restrain
    decides the rigid-body modes.
    """
    n = DOFS_PER_NODE * len(nodes)
    motions = np.zeros((n, 6))
    at = DOFS_PER_NODE * np.arange(len(nodes))
    motions[at + U, 0] = 1.0
    motions[at + PHI, 1] = 1.0
    motions[at + V, 2] = 1.0
    motions[at + W, 3] = 1.0
    motions[at + V, 4], motions[at + PSI, 4] = nodes, 1.0
    motions[at + W, 5], motions[at + THETA, 5] = -nodes, 1.0
    return motions


@dataclass(frozen=True)
class SpeedTerms:
    """The second-order system as a polynomial in speed::

        M q'' + (C0 + W*C1) q' + (K0 + W*K1 + W^2*K2) q = f

    the same operators :func:`system_at` builds at one speed, for code that evaluates
    many speeds (a sweep by continuation) without assembling again.
    """

    M: sp.csr_matrix
    C0: sp.csr_matrix
    C1: sp.csr_matrix
    K0: sp.csr_matrix
    K1: sp.csr_matrix
    K2: sp.csr_matrix
    frame: str


def speed_terms(matrices: Matrices, damping: DampingSpec,
                frame: str = "inertial") -> SpeedTerms:
    """The speed polynomial of :func:`system_at` (same frames, same errors)."""
    if frame not in FRAMES:
        raise ValueError(f"frame: expected one of {', '.join(FRAMES)}, found {frame!r}")
    B = shaft_damping(matrices, damping)
    zero = sp.csr_matrix(B.shape)
    b_rot = B if damping.frame == "rotating" else zero
    stationary = matrices.C_bearing + (B if damping.frame == "stationary" else zero)
    M, G, K, R = matrices.M, matrices.G, matrices.K, matrices.R
    if frame == "inertial":
        C1, K1, K2 = G, -(b_rot @ R), zero
    else:
        if not matrices.isotropic:
            raise FrameError("the rotating frame needs isotropic bearings: with anisotropic "
                             "supports the rotating-frame equations are time-variant; use "
                             "frame 'inertial'")
        MR = M @ R
        C1, K1, K2 = 2.0 * MR + G, stationary @ R, MR @ R + G @ R
    return SpeedTerms(M=M.tocsr(), C0=sp.csr_matrix(stationary + b_rot), C1=sp.csr_matrix(C1),
                      K0=sp.csr_matrix(K), K1=sp.csr_matrix(K1), K2=sp.csr_matrix(K2),
                      frame=frame)


def dof_groups(n_nodes: int) -> dict[str, np.ndarray]:
    """Global DOF indices by kind: ``lateral`` (v, w, theta, psi), ``torsion``, ``axial``."""
    base = DOFS_PER_NODE * np.arange(n_nodes)[:, None]
    return {
        "lateral": (base + np.array([V, W, THETA, PSI])).ravel(),
        "torsion": (base + PHI).ravel(),
        "axial": (base + U).ravel(),
    }
