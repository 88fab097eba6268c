"""Complex eigen-analysis of the rotating wheelset and mode classification.

State form (paper, eq. 39-42, with the state ordered ``z = [q, q']``)::

    [[I, 0], [0, M]] z' = [[0, I], [-K, -C]] z

Eigenvalues ``lambda = alpha + i*beta`` [1/s, rad/s]; frequency ``beta/(2*pi)`` [Hz];
damping coefficient ``D = -alpha/|lambda|``.  Modes are counted and ordered by
``|lambda|``, one of each conjugate pair, so that overdamped high modes (real
eigenvalues) do not crowd out the ones users care about.

Two solvers, chosen by :class:`EigenOptions`:

``dense``
    ``scipy.linalg.eig`` of the state matrix ``A = B^-1 [[0, I], [-K, -C]]``: every
    eigenvalue, for small meshes and as the reference.
``arnoldi``
    Shift-invert Arnoldi (ARPACK through ``scipy.sparse.linalg.eigs``) on the sparse
    pencil, one sparse LU of ``A - shift*B`` per speed: the eigenvalues nearest
    ``shift``, i.e. the lowest modes of a large mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import linear_sum_assignment

from .assembly import SecondOrderSystem, dof_groups, rotation_generator
from ..exceptions import EigenSolverError
from ..threads import limited_blas

KINDS = ("forward", "backward", "torsional", "axial", "rigid", "mixed")


def match_eigenvalues(reference: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """One-to-one matching of eigenvalues: for each reference eigenvalue the index of its
    candidate, -1 where there are fewer candidates than references.

    Minimises the summed relative distance ``|c - r| / max(|r|, 1)``
    (``scipy.optimize.linear_sum_assignment``), so no candidate serves two references.

    Examples
    --------
    >>> match_eigenvalues(np.array([1 + 10j, 1.1 + 10j]), np.array([1.05 + 10j, 5 + 50j]))
    array([0, 1])
    """
    reference, candidates = np.asarray(reference), np.asarray(candidates)
    out = np.full(len(reference), -1)
    if len(reference) == 0 or len(candidates) == 0:
        return out
    cost = np.abs(candidates[None, :] - reference[:, None]) / np.maximum(
        np.abs(reference), 1.0)[:, None]
    rows, cols = linear_sum_assignment(cost)
    out[rows] = cols
    return out


def frequency_hz(eigenvalues: np.ndarray) -> np.ndarray:
    """``f = beta/(2*pi)`` [Hz] of eigenvalues ``alpha + i*beta``."""
    return np.asarray(eigenvalues).imag / (2.0 * np.pi)


def damping_ratio(eigenvalues: np.ndarray) -> np.ndarray:
    """Damping coefficient ``D = -alpha/|lambda|`` (paper); 0 for ``lambda = 0``."""
    eigenvalues = np.asarray(eigenvalues)
    mag = np.abs(eigenvalues)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mag > 0, -eigenvalues.real / mag, 0.0)


class EigenvalueMeasures:
    """``frequency_hz`` and ``damping_ratio`` of a result's ``eigenvalues``."""

    eigenvalues: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        return frequency_hz(self.eigenvalues)

    @property
    def damping_ratio(self) -> np.ndarray:
        return damping_ratio(self.eigenvalues)


@dataclass(frozen=True)
class EigenOptions:
    """Numerical choices of the eigen-solution.

    Attributes
    ----------
    method : {"auto", "dense", "arnoldi"}
        ``auto`` takes ``dense`` up to ``dense_limit`` states, ``arnoldi`` above.
    dense_limit : int
        Largest state dimension solved densely by ``auto``.
    shift : float
        Shift-invert point of the Arnoldi solver [1/s].  Must not be an eigenvalue; it is
        off the imaginary axis, so rigid-body modes (``lambda = 0``) do not make the
        shifted pencil singular.
    extra : int
        Eigenvalues requested beyond the ``2*count`` a conjugate-pair count needs, so
        that the lowest ``count`` by ``|lambda|`` are all found.
    tolerance : float
        ARPACK relative accuracy (0: machine precision).
    ncv_factor : int
        Arnoldi basis size as a multiple of the eigenvalues requested.  Stiffness-
        proportional damping piles the overdamped high modes up near ``-1/b``; a larger
        basis separates that cluster in fewer restarts.
    max_restarts : int
        ARPACK iteration limit; past it :class:`~.EigenSolverError` is raised, never a
        silent switch to another solver.
    rigid_residual : float
        A rigid motion ``r`` of the axle (:func:`wheelset.fe.assembly.rigid_motions`) is
        free, a rigid-body mode, when the stiffness leaves it unstrained:
        ``||K r||`` at most ``rigid_residual * || |K| |r| ||`` (1-norms; ``|K| |r|`` is
        the magnitude of the stiffness terms acting on ``r``, the scale of round-off in
        ``K r``).  Shaft elements strain no rigid motion, so a free one has a residual
        of round-off (below 1e-15); a spring ``k`` on the spin of the default axle gives
        ``k / 3.7e10`` (``k`` [N m/rad]): the default resolves a spin stiffness of
        4e-4 N m/rad, a rigid-spin eigenvalue of 2e-3 rad/s.
    rigid_content : float
        Least share of an eigenvector's kinetic-energy norm in the free rigid motions for
        it to be taken as one of the zero eigenvalues that the free motions give.  The
        count of those zero eigenvalues is known from the structure (see
        :func:`zero_eigenvalues`), so this only tells them from elastic modes; it is not
        a threshold on ``|lambda|``.
    """

    method: str = "auto"
    dense_limit: int = 1600
    shift: float = -10.0
    extra: int = 6
    tolerance: float = 0.0
    ncv_factor: int = 3
    max_restarts: int = 300
    rigid_residual: float = 1e-14
    rigid_content: float = 0.99

    def __post_init__(self):
        if self.method not in ("auto", "dense", "arnoldi"):
            raise ValueError(f"EigenOptions.method: expected 'auto', 'dense' or 'arnoldi', "
                             f"found {self.method!r}")


@dataclass(frozen=True)
class ModeSet(EigenvalueMeasures):
    """Modes of a system at one speed, ordered by ``|lambda|``.

    Attributes
    ----------
    eigenvalues : ndarray of complex, shape (n,)
        ``alpha + i*beta``, ``beta >= 0`` [1/s, rad/s].
    shapes : ndarray of complex, shape (n_dof, n)
        Displacement part of each eigenvector, largest entry scaled to 1.
    kinds : tuple of str
        One of ``KINDS`` per mode.
    whirl : ndarray, shape (n,)
        Lateral whirl of each mode, +1 pure forward (with the spin), -1 pure backward.
    speed : float
        Spin speed [rad/s].
    frame : str
    """

    eigenvalues: np.ndarray
    shapes: np.ndarray
    kinds: tuple[str, ...]
    whirl: np.ndarray
    speed: float
    frame: str
    damping: str = "none"

    def __len__(self) -> int:
        return len(self.eigenvalues)


def state_pencil(system: SecondOrderSystem) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    """``(A, B)`` with ``B z' = A z``, ``z = [q, q']``."""
    n = system.M.shape[0]
    eye = sp.identity(n, format="csr")
    A = sp.bmat([[None, eye], [-system.K, -system.C]], format="csc")
    B = sp.bmat([[eye, None], [None, system.M]], format="csc")
    return A, B


def state_matrix(system: SecondOrderSystem) -> np.ndarray:
    """Dense first-order state matrix ``[[0, I], [-M^-1 K, -M^-1 C]]``."""
    n = system.M.shape[0]
    factor = sla.cho_factor(system.M.toarray())
    top = np.hstack([np.zeros((n, n)), np.eye(n)])
    bottom = -sla.cho_solve(factor, np.hstack([system.K.toarray(), system.C.toarray()]))
    return np.vstack([top, bottom])


def _solve_dense(system: SecondOrderSystem) -> tuple[np.ndarray, np.ndarray]:
    return sla.eig(state_matrix(system))


def _solve_arnoldi(system: SecondOrderSystem, k: int, options: EigenOptions):
    """Shift-invert Arnoldi on the pencil, with ``(A - s*B)^-1 B`` applied through one
    sparse LU of the dynamic stiffness ``K + s*C + s^2*M`` (``n x n``, scaled like ``K``)
    rather than of the ``2n x 2n`` pencil, whose blocks differ by twelve orders of
    magnitude here and would cost accuracy.
    """
    n = system.M.shape[0]
    s = options.shift
    k = min(k, 2 * n - 2)
    lu = spla.splu((system.K + s * system.C + s * s * system.M).tocsc())
    damp = (system.C + s * system.M).tocsr()
    M = system.M

    def apply(x: np.ndarray) -> np.ndarray:
        # (A - s*B) [a; b] = B x  with  B x = [x1; M x2]:  b = x1 + s*a  and
        # (K + s*C + s^2*M) a = -(M x2 + (C + s*M) x1).
        x1, x2 = x[:n], x[n:]
        a = -lu.solve(M @ x2 + damp @ x1)
        return np.concatenate([a, x1 + s * a])

    op = spla.LinearOperator((2 * n, 2 * n), matvec=apply, dtype=float)
    try:
        # A fixed start vector makes every run give the same result.
        start = np.random.default_rng(0).standard_normal(2 * n)
        nu, vectors = spla.eigs(op, k=k, which="LM", tol=options.tolerance, v0=start,
                                ncv=min(2 * n, max(options.ncv_factor * k + 1, 40)),
                                maxiter=options.max_restarts)
    except spla.ArpackNoConvergence as exc:
        raise EigenSolverError(
            f"Arnoldi did not converge to {k} eigenvalues near shift {s} in "
            f"{options.max_restarts} restarts at speed {system.speed} rad/s; the request "
            "probably reaches the cluster of overdamped modes near -1/b: ask for fewer "
            "modes, raise EigenOptions.max_restarts, or use method='dense'") from exc
    lam = s + 1.0 / nu
    return lam, vectors, float(np.max(np.abs(lam - s)))


@limited_blas
def modes(system: SecondOrderSystem, count: int = 8, options: EigenOptions = EigenOptions(),
          damping: str = "none") -> ModeSet:
    """The lowest ``count`` modes of a system by ``|lambda|``, rigid-body modes included.

    Parameters
    ----------
    system : SecondOrderSystem
        From :func:`wheelset.fe.assembly.system_at`.
    count : int
        Number of modes (one of each conjugate pair).
    options : EigenOptions
        Solver choice and its numerical parameters.
    damping : str
        Label of the damping used, carried into the result.

    Notes
    -----
    ``method="auto"`` solves densely up to ``options.dense_limit`` states and whenever
    the request reaches nearly every eigenvalue (``2*count + extra`` at least the state
    dimension less two), where ARPACK cannot run.  ``method="arnoldi"`` never switches:
    such a request raises :class:`~.EigenSolverError`.

    Rigid-body modes are exact: the free rigid motions (:func:`zero_eigenvalues`) are
    reported with ``lambda = 0`` and their own shapes, and the solver's eigenvalues that
    belong to them (a Jordan pair each, split by round-off) are left out.  Every other
    eigenvalue is reported as computed, however small: a slowly growing real mode is
    not mistaken for a rigid one.
    """
    n_dof = system.M.shape[0]
    if count < 1:
        raise ValueError(f"count: expected a positive number of modes, found {count}")
    if count > 2 * n_dof:
        raise ValueError(f"count: the model has {2 * n_dof} eigenvalues, {count} requested")
    near_complete = 2 * count + options.extra >= 2 * n_dof - 2
    method = options.method
    if method == "auto":
        method = "dense" if 2 * n_dof <= options.dense_limit or near_complete else "arnoldi"
    if method == "arnoldi" and near_complete:
        raise EigenSolverError(
            f"Arnoldi cannot compute {2 * count + options.extra} of the {2 * n_dof} "
            "eigenvalues (it needs at least two fewer than the state dimension); ask for "
            "fewer modes, or use method='dense' or 'auto'")
    if method == "dense":
        lam, vec = _solve_dense(system)
        return _select(system, lam, vec, count, options, damping)
    lam, vec, reach = _solve_arnoldi(system, 2 * count + options.extra, options)
    found = _select(system, lam, vec, count, options, damping)
    # Every eigenvalue Arnoldi did not return lies at least `reach` from the shift, so
    # at |lambda| >= reach - |shift|: the selection is the true lowest set only below.
    if len(found) < count or np.abs(found.eigenvalues[-1]) >= reach - abs(options.shift):
        raise EigenSolverError(
            f"Arnoldi found {len(found)} modes, not provably the lowest {count} by "
            f"|lambda| (reach {reach - abs(options.shift):.6g} rad/s); raise "
            "EigenOptions.extra or use method='dense'")
    return found


def free_rigid_motions(system: SecondOrderSystem, options: EigenOptions = EigenOptions()
                       ) -> np.ndarray:
    """The rigid motions that the stiffness leaves free, M-orthonormal, ``(n_dof, r)``.

    The null space of ``K`` within the six rigid motions of the axle, to the relative
    residual ``options.rigid_residual``; ``r = 0`` when no rigid motions are known.
    """
    n_dof = system.M.shape[0]
    if system.rigid_motions is None:
        return np.zeros((n_dof, 0))
    X = system.rigid_motions
    # Each motion scaled by the magnitude of the stiffness terms that act on it, the
    # scale of the round-off in K @ r: a free motion's residual is then ~1e-16.
    magnitude = np.asarray(abs(system.K) @ np.abs(X)).sum(axis=0)
    X = X / np.where(magnitude > 0, magnitude, 1.0)
    _, sigma, vt = np.linalg.svd(np.asarray(system.K @ X), full_matrices=False)
    free = sigma <= options.rigid_residual
    N = X @ vt[free].T
    if N.shape[1] == 0:
        return N
    L = np.linalg.cholesky(N.T @ (system.M @ N))
    return sla.solve_triangular(L, N.T, lower=True).T


def zero_eigenvalues(system: SecondOrderSystem, options: EigenOptions = EigenOptions()
                     ) -> tuple[np.ndarray, int]:
    """The free rigid motions and the algebraic multiplicity of ``lambda = 0``.

    Each free rigid motion ``r`` (``K r = 0``) gives the eigenvector ``[r, 0]`` of
    ``lambda = 0``.  It also has a generalised eigenvector, a Jordan pair, where ``C r``
    does no work on the free motions: ``N^T C N`` singular.  So the multiplicity is
    ``r + nullity(N^T C N)``: two for the undamped spin, one for a spin damped by
    mass-proportional damping, two for the tilts of a free spinning axle (their
    gyroscopic coupling makes nutation of the rest).
    """
    N = free_rigid_motions(system, options)
    r = N.shape[1]
    if r == 0:
        return N, 0
    coupling = N.T @ (system.C @ N)
    scale = spla.norm(system.C, 1) * np.abs(N).sum(axis=0).max() ** 2 if system.C.nnz else 0.0
    sigma = np.linalg.svd(coupling, compute_uv=False)
    return N, r + int(np.sum(sigma <= options.rigid_residual * scale))


def without_rigid_zeros(system: SecondOrderSystem, lam: np.ndarray, vec: np.ndarray,
                        options: EigenOptions = EigenOptions()
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rigid_shapes, lam, vec)``: the free rigid motions (M-orthonormal) and the
    solver's eigenvalues and eigenvectors less the ones that belong to them.

    Those are the ``n_zero`` (:func:`zero_eigenvalues`) of smallest ``|lambda|`` among
    the eigenvectors whose displacement part lies in the free motions (share of the
    kinetic-energy norm at least ``options.rigid_content``).

    Raises
    ------
    EigenSolverError
        When the solver returned fewer of them than the structure gives.
    """
    n_dof = system.M.shape[0]
    rigid_shapes, n_zero = zero_eigenvalues(system, options)
    if not n_zero:
        return rigid_shapes, lam, vec
    q = vec[:n_dof]
    mq = system.M @ q
    content = (np.abs(rigid_shapes.T @ mq) ** 2).sum(axis=0) / np.real(
        np.einsum("ij,ij->j", q.conj(), mq))
    candidates = np.flatnonzero(content >= options.rigid_content)
    zeros = candidates[np.argsort(np.abs(lam[candidates]))][:n_zero]
    if len(zeros) < n_zero:
        raise EigenSolverError(
            f"the free rigid motions give {n_zero} zero eigenvalues, the solver returned "
            f"{len(zeros)} in them at speed {system.speed} rad/s; raise EigenOptions.extra "
            "or use method='dense'")
    return rigid_shapes, np.delete(lam, zeros), np.delete(vec, zeros, axis=1)


def _select(system, lam, vec, count, options, damping) -> ModeSet:
    """The free rigid motions (exact zeros), then one of each conjugate pair of the rest,
    lowest ``|lambda|``."""
    n_dof = system.M.shape[0]
    rigid_shapes, lam, vec = without_rigid_zeros(system, lam, vec, options)
    n_rigid = rigid_shapes.shape[1]
    scale = np.maximum(np.abs(lam), 1.0)
    upper = lam.imag > 1e-9 * scale
    real = np.abs(lam.imag) <= 1e-9 * scale
    idx = np.flatnonzero(upper | real)
    idx = idx[np.argsort(np.abs(lam[idx]), kind="stable")]
    # A degenerate pair cut in two by ``count`` is circularised whole, then cut: else the
    # kept half is an arbitrary mix of the pair, classified "mixed".
    take = min(max(count - n_rigid, 0), len(idx))
    if take:
        last = lam[idx[take - 1]]
        while (take < len(idx)
               and abs(lam[idx[take]] - last) <= _CLUSTER_TOL * max(abs(last), 1.0)):
            take += 1
    idx = idx[:take]

    elastic = _circularise(lam[idx], vec[:n_dof, idx], system)
    values = np.concatenate([np.zeros(n_rigid, complex), lam[idx]])[:count]
    shapes = np.hstack([rigid_shapes.astype(complex), elastic])[:, :count]
    shapes = shapes / _largest(shapes)
    kinds, whirl = classify(values, shapes, system)
    return ModeSet(eigenvalues=values, shapes=shapes, kinds=kinds, whirl=whirl,
                   speed=system.speed, frame=system.frame, damping=damping)


def _largest(shapes: np.ndarray) -> np.ndarray:
    """The entry of largest modulus of each column (phase and scale reference)."""
    i = np.argmax(np.abs(shapes), axis=0)
    ref = shapes[i, np.arange(shapes.shape[1])]
    return np.where(ref == 0, 1.0, ref)


#: Relative distance within which eigenvalues are one degenerate cluster.
_CLUSTER_TOL = 1e-7


def _circularise(values, shapes, system, rel_tol: float = _CLUSTER_TOL) -> np.ndarray:
    """Within a cluster of equal eigenvalues (a lateral pair at zero speed), rotate the
    basis to the circular (forward/backward) modes, the eigenvectors of ``R``.

    Lateral pairs are degenerate only without gyroscopic coupling; the eigen-solver
    returns an arbitrary basis of such a pair, and the circular one makes the
    classification and the mode tracking across speed deterministic.
    """
    R = _rotation(system)
    shapes = shapes.copy()
    used = np.zeros(len(values), bool)
    for i in range(len(values)):
        if used[i]:
            continue
        group = np.flatnonzero(np.abs(values - values[i]) <= rel_tol * max(abs(values[i]), 1.0))
        used[group] = True
        if len(group) < 2 or values[i] == 0:
            continue
        Q, _ = np.linalg.qr(shapes[:, group])
        w, v = np.linalg.eig(Q.conj().T @ (R @ Q))
        shapes[:, group] = Q @ v[:, np.argsort(-w.imag)]
    return shapes


def _rotation(system: SecondOrderSystem) -> sp.csr_matrix:
    return rotation_generator(system.M.shape[0] // 6)


def classify(values: np.ndarray, shapes: np.ndarray, system: SecondOrderSystem,
             dominance: float = 0.9) -> tuple[tuple[str, ...], np.ndarray]:
    """Kind of each mode and its lateral whirl.

    A mode is ``torsional``, ``axial`` or lateral when that part holds at least
    ``dominance`` of its kinetic-energy norm ``x^H M x``; a lateral mode whirls
    ``forward`` when its orbit turns with the spin (``R x = +i x`` for positive speed),
    ``backward`` against it; anything else is ``mixed``.  ``lambda = 0`` is ``rigid``.

    Returns
    -------
    kinds : tuple of str
    whirl : ndarray
        ``Re(x^H (-iR) x) / x^H x`` over the lateral DOFs: +1 forward, -1 backward
        (in the sense of positive rotation about the axle).
    """
    groups = dof_groups(system.M.shape[0] // 6)
    M = system.M
    R = _rotation(system)
    sign = 1.0 if system.speed >= 0 else -1.0
    kinds, whirl = [], np.zeros(len(values))
    for j, (lam, x) in enumerate(zip(values, shapes.T)):
        mx = M @ x
        total = np.real(np.vdot(x, mx))
        parts = {k: np.real(np.vdot(x[g], mx[g])) / total for k, g in groups.items()}
        lat = groups["lateral"]
        xl = x[lat]
        norm = np.real(np.vdot(xl, xl))
        whirl[j] = np.real(np.vdot(xl, -1j * (R @ x)[lat])) / norm if norm > 0 else 0.0
        if lam == 0:
            kinds.append("rigid")
        elif parts["torsion"] >= dominance:
            kinds.append("torsional")
        elif parts["axial"] >= dominance:
            kinds.append("axial")
        elif parts["lateral"] >= dominance and abs(whirl[j]) >= 0.5 and lam.imag > 0:
            kinds.append("forward" if sign * whirl[j] > 0 else "backward")
        else:
            kinds.append("mixed")
    return tuple(kinds), whirl
