"""The Ritz basis of the reduction: rigid-body modes, normal modes, static correction with
inertia relief, augmentation vectors.

Method
------
1. Rigid-body modes: the null space of ``K`` among the six rigid motions of a free
   beam (the torsional spin, and axial or lateral motions that no bearing holds),
   mass-normalised.  They are built exactly, not taken from the eigen-solver, so the
   loads and responses below are orthogonal to them to round-off.
2. Normal modes of the non-rotating undamped problem ``K x = omega^2 M x``: every elastic
   mode below ``fmax`` (or the lowest ``modes``); a lateral pair (a double eigenvalue
   on isotropic bearings) is never split.
3. Static correction with inertia relief: for every force input ``f_j`` the elastic load
   ``P f_j = (I - M Phi_r Phi_r^T) f_j`` (the rigid-body part balanced by d'Alembert
   forces), its elastic static response ``x_j`` (``K x_j = P f_j``, ``Phi_r^T M x_j = 0``),
   M-orthogonalised against the kept modes.  Vectors with no residual are dropped.
4. Augmentation: the inertia-relieved static responses to the forces that the
   gyroscopic, circulatory and damping operators produce from the kept vectors.
5. Rayleigh-Ritz on the span: ``T`` is M-orthonormal and ``T^T K T`` diagonal.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..fe.assembly import Matrices, rigid_motions
from ..fe.elements import DOFS_PER_NODE, PHI, PSI, THETA, U, V, W
from ..exceptions import ReductionError
from ..fe.ports import Ports


@dataclass(frozen=True)
class ReductionOptions:
    """What to keep in the Ritz basis.

    Attributes
    ----------
    fmax : float or None
        Keep every elastic mode below this frequency [Hz].  Ignored when ``modes`` is
        given.
    modes : int or None
        Keep the lowest ``modes`` elastic modes instead.
    static_correction : bool
        Add the inertia-relieved static-correction vectors of every force input.
    augmentation : bool
        Add modal-truncation augmentation vectors: the inertia-relieved static responses
        to the forces that the gyroscopic, damping and circulatory operators produce from
        the kept modes and static vectors.  The undamped non-rotating modes do not
        diagonalise these operators, and the wheels' polar inertia and the difference
        between the shaft's damping (``b*K_s``) and the bearings' stiffness couple the
        kept modes to the omitted ones; these vectors bring that coupling back.
    rigid_frequency : float
        A rigid motion of the free axle whose Rayleigh frequency on ``(K, M)`` is below
        this is a rigid-body mode [Hz].
    pair_tolerance : float
        Relative frequency difference below which two modes are one lateral pair.
    rank_tolerance : float
        A static-correction direction whose squared M-norm outside the kept modes is
        about this, relative to its input's response, adds nothing and is dropped; the
        cut is made at the widest gap of the spectrum within a factor ``rank_window``.
    rank_window : float
        See ``rank_tolerance``.
    augmentation_tolerance : float
        ``rank_tolerance`` of the augmentation vectors.  On the default model the count
        is the same (20) for any value from 1e-10 to 1e-8.
    supports : {"ground", "free"}
        ``ground``: the bearings are springs to a fixed axle box and the reduced model
        computes elastic deformation (every rigid-body mode relieved).  ``free``: the
        bearing springs are left out, the journals are force inputs, and the wheelset's
        rigid-body translations and tilts are coordinates of the reduced model; only
        the spin is relieved (it is the ``omega`` input).
    """

    fmax: float | None = 500.0
    modes: int | None = None
    static_correction: bool = True
    augmentation: bool = True
    rigid_frequency: float = 0.1
    pair_tolerance: float = 1e-6
    rank_tolerance: float = 1e-10
    rank_window: float = 10.0
    augmentation_tolerance: float = 1e-9
    supports: str = "ground"


@dataclass(frozen=True)
class RitzBasis:
    """A Ritz basis ``q = T eta``.

    Attributes
    ----------
    vectors : ndarray, shape (n_dof, k)
        ``T``, M-orthonormal, ``T^T K T`` diagonal, M-orthogonal to ``rigid``.
    frequencies_hz : ndarray, shape (k,)
        Ritz frequencies ``sqrt(T^T K T)/(2*pi)``: the kept modes, then the static-
        correction pseudo-modes [Hz].
    n_modes : int
        Kept normal modes (the first ``n_modes`` columns approximate them).
    n_static : int
        Static-correction vectors of the force inputs.
    n_augmented : int
        Augmentation vectors (static responses to the coupling forces of the other
        vectors; see :class:`ReductionOptions`).
    rigid : ndarray, shape (n_dof, r)
        Mass-normalised rigid-body modes that the reduced model leaves out (inertia
        relief): every one with ground supports, the spin alone with free ones.
    carried : ndarray, shape (n_dof, c)
        Mass-normalised rigid-body modes that the reduced model carries (free supports:
        the translations and tilts); the first ``c`` columns of ``vectors`` span them.
    fmax : float
        Band of the reduction [Hz]: the ``fmax`` asked for, or with ``modes`` the first
        omitted mode's frequency.
    """

    vectors: np.ndarray
    frequencies_hz: np.ndarray
    n_modes: int
    n_static: int
    n_augmented: int
    rigid: np.ndarray
    fmax: float
    carried: np.ndarray | None = None

    @property
    def n_carried(self) -> int:
        """Rigid-body modes carried as coordinates."""
        return 0 if self.carried is None else self.carried.shape[1]

    @property
    def all_rigid(self) -> np.ndarray:
        """Every rigid-body mode, removed and carried: the inertia relief of the statics."""
        return self.rigid if self.carried is None else np.hstack([self.rigid, self.carried])


def rigid_body_modes(matrices: Matrices, rigid_frequency: float = 0.1) -> np.ndarray:
    """Mass-normalised rigid-body modes: the part of the free axle's six rigid motions
    that ``K`` does not restrain (Rayleigh frequency below ``rigid_frequency`` [Hz]).

    Returns an ``(n_dof, r)`` array, ``r`` = 0 on a fully supported axle.
    """
    motions = rigid_motions(matrices.mesh.nodes)
    M, K = matrices.M, matrices.K
    lam, vec = sla.eigh(motions.T @ (K @ motions), motions.T @ (M @ motions))
    rigid = motions @ vec[:, lam < (2.0 * np.pi * rigid_frequency) ** 2]
    return _m_orthonormal(rigid, M)


def _m_orthonormal(X: np.ndarray, M) -> np.ndarray:
    if X.shape[1] == 0:
        return X
    L = np.linalg.cholesky(X.T @ (M @ X))
    return sla.solve_triangular(L, X.T, lower=True).T


def normal_modes(matrices: Matrices) -> tuple[np.ndarray, np.ndarray]:
    """Every mode of the non-rotating undamped problem ``(K, M)``: frequencies [Hz]
    (ascending) and mass-normalised shapes (dense; meshes up to a few thousand DOFs).

    ``K`` and ``M`` do not couple the axial, torsional and two bending-plane DOFs
    (:data:`PLANES`), so each group is solved alone: every mode is then pure, a lateral
    pair is one mode of each plane rather than an arbitrary rotation of the two that
    round-off picks, and the basis built from them is the same from run to run.
    Signs: the largest entry of each shape is positive.
    """
    K, M = matrices.K.toarray(), matrices.M.toarray()
    n = matrices.n_dof
    freq, shapes = [], []
    for mask in _plane_masks(n):
        idx = np.flatnonzero(mask)
        lam, vec = sla.eigh(K[np.ix_(idx, idx)], M[np.ix_(idx, idx)])
        full = np.zeros((n, len(idx)))
        full[idx] = vec
        freq.append(np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi))
        shapes.append(full)
    freq, shapes = np.concatenate(freq), np.hstack(shapes)
    order = np.argsort(freq, kind="stable")
    shapes = shapes[:, order]
    big = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(n)]
    return freq[order], shapes * np.sign(big)


#: DOF groups that ``K`` and ``M`` do not couple: axial, torsion, (v, psi), (w, theta).
PLANES = ((U,), (PHI,), (V, PSI), (W, THETA))


def _plane_masks(n_dof: int) -> list[np.ndarray]:
    masks = []
    for dofs in PLANES:
        mask = np.zeros(n_dof, bool)
        for dof in dofs:
            mask[dof::DOFS_PER_NODE] = True
        masks.append(mask)
    return masks


class ElasticStatics:
    """Elastic static response with inertia relief: ``x = K_e^+ P f`` with
    ``P = I - M Phi_r Phi_r^T``, ``Phi_r^T M x = 0``.

    The rigid-body modes are held by the shift ``s*(M Phi_r)(M Phi_r)^T``, which leaves
    any M-orthogonal solution unchanged and makes the stiffness definite when
    ``Phi_r`` holds every rigid-body mode.  (The full model's frequency responses with
    free supports relieve and hold the spin alone: they use the shift and the relief,
    and never factor the stiffness, which the free translations leave singular.)
    """

    def __init__(self, matrices: Matrices, rigid: np.ndarray):
        self.M = matrices.M
        self.rigid = rigid
        self.m_rigid = np.asarray(matrices.M @ rigid)
        self._K = matrices.K.toarray()
        self.shift = self._shift(self._K)

    @functools.cached_property
    def factor(self):
        """Cholesky factor of ``K + shift``."""
        return sla.cho_factor(self._K + self.shift)

    def _shift(self, K: np.ndarray) -> np.ndarray:
        if self.rigid.shape[1] == 0:
            return np.zeros_like(K)
        outer = self.m_rigid @ self.m_rigid.T
        return outer * (np.abs(np.diag(K)).max() / np.abs(np.diag(outer)).max())

    def relieve(self, loads: np.ndarray) -> np.ndarray:
        """``P f``: the load less its rigid-body part."""
        return loads - self.m_rigid @ (self.rigid.T @ loads)

    def solve(self, loads: np.ndarray) -> np.ndarray:
        return sla.cho_solve(self.factor, self.relieve(loads))


def _kept_mode_count(freq: np.ndarray, n_rigid: int, options: ReductionOptions,
                     n_dof: int) -> tuple[int, float]:
    """Number of elastic modes to keep and the band [Hz]."""
    elastic = freq[n_rigid:]
    if options.modes is not None:
        count = options.modes
        if not 1 <= count <= len(elastic):
            raise ReductionError(f"modes: the model has {len(elastic)} elastic modes "
                                 f"({n_dof} DOFs, {n_rigid} rigid-body), {count} requested")
        if count < len(elastic) and _same_pair(elastic[count - 1], elastic[count],
                                               options.pair_tolerance):
            raise ReductionError(
                f"modes = {count} splits the lateral pair at {elastic[count]:.6g} Hz; "
                f"keep {count - 1} or {count + 1}")
        band = elastic[count] if count < len(elastic) else math.inf
        return count, float(band)
    if options.fmax is None or not options.fmax > 0:
        raise ReductionError(f"fmax: expected a positive frequency [Hz], found {options.fmax!r}")
    count = int(np.searchsorted(elastic, options.fmax))
    if count == 0:
        raise ReductionError(f"fmax = {options.fmax:g} Hz is below the first elastic mode "
                             f"({elastic[0]:.6g} Hz): no mode would be kept")
    while count < len(elastic) and _same_pair(elastic[count - 1], elastic[count],
                                              options.pair_tolerance):
        count += 1  # only reached by a pair straddling fmax within the tolerance
    return count, float(options.fmax)


def _same_pair(f1: float, f2: float, tolerance: float) -> bool:
    return abs(f2 - f1) <= tolerance * max(f1, f2)


def ritz_basis(matrices: Matrices, ports: Ports,
               options: ReductionOptions = ReductionOptions()) -> RitzBasis:
    """The Ritz basis of a reduction (module docstring, steps 1-4).

    Raises
    ------
    ReductionError
        ``fmax`` below the first elastic mode, ``modes`` out of range or splitting a
        lateral pair.
    """
    M, K = matrices.M, matrices.K
    every_rigid = rigid_body_modes(matrices, options.rigid_frequency)
    rigid, carried = _split_spin(every_rigid, matrices, options.supports)
    freq, shapes = normal_modes(matrices)
    n_rigid = every_rigid.shape[1]
    count, band = _kept_mode_count(freq, n_rigid, options, matrices.n_dof)
    kept = shapes[:, n_rigid:n_rigid + count]
    kept = kept - every_rigid @ (every_rigid.T @ (M @ kept))
    statics = ElasticStatics(matrices, every_rigid)
    n_static = n_augmented = 0
    if options.static_correction:
        static = _residual(_split_planes(statics.solve(ports.input_map)),
                           np.hstack([carried, kept]), M, options.rank_tolerance,
                           options.rank_window)
        n_static = static.shape[1]
        kept = np.hstack([kept, static])
    if options.augmentation:
        sources = np.hstack([carried, kept])
        loads = np.hstack([op @ sources for op in _coupling_operators(matrices)])
        extra = _residual(_split_planes(statics.solve(loads)), np.hstack([carried, kept]),
                          M, options.augmentation_tolerance, options.rank_window)
        n_augmented = extra.shape[1]
        kept = np.hstack([kept, extra])
    lam, vec = sla.eigh(kept.T @ (K @ kept), kept.T @ (M @ kept))
    vectors = np.hstack([carried, kept @ vec])
    freqs = np.concatenate([np.zeros(carried.shape[1]), np.sqrt(np.clip(lam, 0, None))])
    return RitzBasis(vectors=vectors, frequencies_hz=freqs / (2 * np.pi), n_modes=count,
                     n_static=n_static, n_augmented=n_augmented, rigid=rigid, fmax=band,
                     carried=carried if options.supports == "free" else None)


def _split_spin(every_rigid: np.ndarray, matrices: Matrices,
                supports: str) -> tuple[np.ndarray, np.ndarray]:
    """``(removed, carried)`` rigid-body modes: with ground supports every one is
    removed; with free ones only the spin (the ``omega`` input), the others carried.

    Both sets are M-orthonormal and M-orthogonal to each other, and each carried mode
    lies in one DOF group of :data:`PLANES` (a translation and a tilt of one bending
    plane, or the axial translation): a carried set that mixed the planes would couple
    them in the reduced model by round-off, which the rigid-body mobility at low
    frequency magnifies.
    """
    n = matrices.n_dof
    if supports == "ground" or every_rigid.shape[1] == 0:
        return every_rigid, np.zeros((n, 0))
    M = matrices.M
    spin = rigid_motions(matrices.mesh.nodes)[:, 1]
    in_span = every_rigid @ (every_rigid.T @ (M @ spin))
    if np.linalg.norm(in_span - spin) > 1e-9 * np.linalg.norm(spin):
        removed = np.zeros((n, 0))  # the spin is held: carry every rigid-body mode
    else:
        removed = _m_orthonormal(spin[:, None], M)
    rest = every_rigid - removed @ (removed.T @ (M @ every_rigid))
    carried = []
    for mask in _plane_masks(n):
        part = np.where(mask[:, None], rest, 0.0)
        gram = part.T @ (M @ part)
        lam, vec = np.linalg.eigh(0.5 * (gram + gram.T))
        keep = lam > 0.5 * max(lam.max(), 0.0)  # every_rigid is M-orthonormal: 1 or 0
        if lam.max() > 1e-6:
            carried.append(part @ (vec[:, keep] / np.sqrt(lam[keep])))
    return removed, np.hstack(carried) if carried else np.zeros((n, 0))


def _coupling_operators(matrices: Matrices) -> list:
    """The operators that couple the undamped non-rotating modes: gyroscopic ``G``, the
    shaft's ``K_s`` and ``M_s`` (proportional damping, either frame), their products with
    ``R`` (circulatory term) and the bearing damping; those that are zero are left out."""
    R = matrices.R
    ops = [matrices.G, matrices.K_shaft, matrices.M_shaft, matrices.K_shaft @ R,
           matrices.M_shaft @ R, matrices.C_bearing]
    return [op for op in ops if op.nnz and abs(op).max() > 0]


def _split_planes(X: np.ndarray) -> np.ndarray:
    """Each column split into its axial ``u``, torsional ``phi`` and two bending-plane
    ``(v, psi)``, ``(w, theta)`` parts.

    ``K`` and ``M`` couple none of these groups (only ``G`` and ``R`` couple the two
    planes), so the full model at rest keeps them apart; a static-correction vector
    mixing them (a lateral contact force pushes axially and bends) would couple them in
    the reduced model.  All-zero parts are dropped later as dependent.
    """
    return np.hstack([np.where(mask[:, None], X, 0.0) for mask in _plane_masks(X.shape[0])])


def _residual(X: np.ndarray, basis: np.ndarray, M, tolerance: float,
              window: float) -> np.ndarray:
    """The part of ``X`` M-orthogonal to ``basis`` (M-orthonormal), twice for round-off,
    as an orthonormal set with the dependent directions dropped."""
    norm = np.sqrt(np.einsum("ij,ij->j", X, M @ X))
    X = X / np.where(norm > 0, norm, 1.0)
    for _ in range(2):
        X = X - basis @ (basis.T @ (M @ X))
    gram = X.T @ (M @ X)
    lam, vec = np.linalg.eigh(0.5 * (gram + gram.T))
    lam, vec = lam[::-1], vec[:, ::-1]
    keep = _rank(lam, tolerance, window)
    return X @ (vec[:, :keep] / np.sqrt(lam[:keep]))


def _rank(lam: np.ndarray, tolerance: float, window: float) -> int:
    """Number of directions kept from descending Gram eigenvalues ``lam``.

    The spectrum of augmentation vectors decays without a gap, so a plain threshold
    could fall next to an eigenvalue and round-off (a different BLAS thread count) could
    move the cut from run to run.  The cut is made instead at the widest ratio between
    neighbouring eigenvalues among those within a factor ``window`` of ``tolerance``
    (and their neighbours just outside), which round-off cannot move.
    """
    lam = np.maximum(lam, 1e-300)
    inside = np.flatnonzero((lam >= tolerance / window) & (lam <= tolerance * window))
    if inside.size == 0:
        return int(np.count_nonzero(lam > tolerance))
    first, last = max(inside[0] - 1, 0), min(inside[-1], len(lam) - 2)
    ratios = lam[first:last + 1] / lam[first + 1:last + 2]
    if ratios.size == 0:
        return int(np.count_nonzero(lam > tolerance))
    return int(first + np.argmax(ratios) + 1)
