"""Mode continuation over speed: each tracked eigenpair followed from one speed to the
next by Newton's method on the full finite-element model.

For the quadratic eigenproblem ``T(lambda) x = (K + lambda*C + lambda^2*M) x = 0`` at a
new speed, each branch starts from its value and shape at the speed before, moved along
the polynomial through its last three values (at the second speed: along the
first-order sensitivity ``dlambda/dW = -(x^H T_W x) / (x^H T_lambda x)``), and is
refined by Newton's method on ``T(lambda) x = 0``, ``c^H x = 1`` (nonlinear inverse
iteration)::

    u = T(lambda)^-1 T'(lambda) x,   lambda <- lambda - 1/(c^H u),   x <- u/(c^H u)

``T`` is banded (the mesh is a chain of nodes) and splits into decoupled blocks (the
lateral DOFs, torsion, axial motion), so each step is one banded LU of the block that
holds the branch, a few tens of microseconds: no eigen-solution of the ``2n`` state
matrix at any speed but the first.  Newton converges quadratically, to the
full model's eigenvalue at round-off: the tracked values are those of a dense solution.

A branch's identity is kept by construction (it is the same eigenpair, moved a little);
the continuation checks it at every step: a step is accepted only when every branch
converged, each kept its shape (modal assurance criterion against the speed before at
least ``min_mac``) and no two branches met on one eigenvalue.  A step that fails a check
is halved (up to ``max_halvings`` times), then reported as
:class:`~wheelset.exceptions.EigenSolverError`: nothing switches solver silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, lapack
from scipy.sparse.csgraph import connected_components

from .assembly import SpeedTerms
from ..exceptions import EigenSolverError


@dataclass(frozen=True)
class ContinuationOptions:
    """Numerical choices of the mode continuation.

    Attributes
    ----------
    tolerance : float
        Newton stops when a step changes ``lambda`` by less than this, relative.  The
        iterate after such a step is accurate to about ``K*tolerance^2`` (quadratic
        convergence; ``K`` about 10 on the default model), down to the round-off floor of
        the stiff bearings, about 1e-11: one step from the predictor is usually enough.
    max_iterations : int
        Newton steps per branch and speed before the speed step counts as failed.
    min_mac : float
        Least modal assurance criterion between a branch's shape at one speed and at
        the next.
    distinct : float
        Two branches closer than this (relative) with the same shape (MAC above
        ``min_mac``) have met on one eigenvalue: the step failed.
    max_halvings : int
        Times a failed speed step is halved before the continuation gives up.
    """

    tolerance: float = 1e-7
    max_iterations: int = 12
    min_mac: float = 0.9
    distinct: float = 1e-9
    max_halvings: int = 6


@dataclass(frozen=True)
class Continued:
    """Branches followed over speed.

    Attributes
    ----------
    eigenvalues : ndarray of complex, shape (n_speeds, n_branches)
    shapes : ndarray of complex, shape (n_dof, n_branches)
        At the last speed, largest entry 1.
    mac : ndarray, shape (n_speeds, n_branches)
        MAC of each branch's shape against the speed before (1 at the first).
    newton_steps : int
        Newton steps taken over the whole continuation.
    halvings : int
        Speed steps halved because a check failed.
    """

    eigenvalues: np.ndarray
    shapes: np.ndarray
    mac: np.ndarray
    newton_steps: int
    halvings: int


class _Block:
    """One decoupled DOF block of the speed polynomial in LAPACK band storage.

    The operators of an axisymmetric shaft couple the lateral DOFs among themselves and
    leave torsion and axial motion apart; every eigenvector lives in one such block, and
    Newton's method for it needs only that block (216 of the default model's 324 DOFs
    for a lateral branch, a tridiagonal 54 for a torsional one).
    """

    def __init__(self, terms: SpeedTerms, dofs: np.ndarray):
        parts = [p.tocsr()[dofs][:, dofs].tocoo()
                 for p in (terms.M, terms.C0, terms.C1, terms.K0, terms.K1, terms.K2)]
        rows = np.concatenate([p.row for p in parts])
        cols = np.concatenate([p.col for p in parts])
        self.dofs = dofs
        self.n = len(dofs)
        self.kl = int(max(0, np.max(rows - cols, initial=0)))
        self.ku = int(max(0, np.max(cols - rows, initial=0)))
        self.M, self.C0, self.C1, self.K0, self.K1, self.K2 = (self._band(p) for p in parts)

    def _band(self, coo) -> np.ndarray:
        """The LAPACK ``gbsv`` layout: ``A[i, j]`` at ``ab[kl + ku + i - j, j]``."""
        ab = np.zeros((2 * self.kl + self.ku + 1, self.n))
        np.add.at(ab, (self.kl + self.ku + coo.row - coo.col, coo.col), coo.data)
        return ab

    def at(self, speed: float) -> "_BlockStep":
        return _BlockStep(self, speed)


def _blocks(terms: SpeedTerms) -> list[_Block]:
    """The decoupled DOF blocks: connected components of the operators' pattern."""
    pattern = sum(abs(p) for p in (terms.M, terms.C0, terms.C1, terms.K0, terms.K1, terms.K2))
    count, labels = connected_components(pattern, directed=False)
    return [_Block(terms, np.flatnonzero(labels == k)) for k in range(count)]


class _BlockStep:
    """Newton's method in one block at one speed."""

    def __init__(self, block: _Block, speed: float):
        b = block
        self.kl, self.ku, self.n = b.kl, b.ku, b.n
        self.C = b.C0 + speed * b.C1
        self.K = b.K0 + speed * b.K1 + speed**2 * b.K2
        self.M = b.M
        self.dC, self.dK = b.C1, b.K1 + (2.0 * speed) * b.K2  # d/dW of C and K

    def _times(self, band: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``A x`` of a (complex) band matrix in the gbsv layout."""
        return blas.zgbmv(self.n, self.n, self.kl, self.ku, 1.0, band[self.kl:], x)

    def sensitivity(self, lam: complex, x: np.ndarray) -> complex:
        """``dlambda/dW`` to first order, with ``x`` standing in for the left vector
        (exact for an undamped gyroscopic system, whose ``T(i*omega)`` is Hermitian)."""
        tw = self._times(lam * self.dC + self.dK, x)
        tl = self._times(self.C + (2.0 * lam) * self.M, x)
        return -np.vdot(x, tw) / np.vdot(x, tl)

    def solve(self, lam: complex, x: np.ndarray, options: ContinuationOptions):
        """Newton from ``(lam, x)``: ``(lambda, x, steps)`` or None when it does not
        converge in ``options.max_iterations``."""
        c = x / np.vdot(x, x)  # c^H x = 1
        for step in range(1, options.max_iterations + 1):
            derivative = self.C + (2.0 * lam) * self.M
            rhs = self._times(derivative, x)
            ab = self.K + lam * self.C + (lam * lam) * self.M
            _, _, u, info = lapack.zgbsv(self.kl, self.ku, ab, rhs, overwrite_ab=1,
                                         overwrite_b=1)
            if info != 0:  # lam is an eigenvalue to working precision: x is its vector
                return lam, x, step
            cu = np.vdot(c, u)
            delta = -1.0 / cu
            lam, x = lam + delta, u / cu
            if abs(delta) <= options.tolerance * max(abs(lam), 1.0):
                return lam, x, step
        return None


def _normalised(x: np.ndarray) -> np.ndarray:
    return x / x[np.argmax(np.abs(x))]


def _mac(a: np.ndarray, b: np.ndarray) -> float:
    return float(abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real))


def continue_branches(terms: SpeedTerms, speeds: np.ndarray, eigenvalues: np.ndarray,
                      shapes: np.ndarray, options: ContinuationOptions = ContinuationOptions(),
                      progress=None) -> Continued:
    """Follow eigenpairs known at ``speeds[0]`` over the rest of ``speeds``.

    Parameters
    ----------
    terms : SpeedTerms
        From :func:`wheelset.fe.assembly.speed_terms`.
    speeds : ndarray, shape (n_speeds,)
        Strictly increasing [rad/s].
    eigenvalues : ndarray of complex, shape (n_branches,)
        At ``speeds[0]`` [1/s, rad/s]; a rigid-body branch is exactly 0 and stays so.
    shapes : ndarray of complex, shape (n_dof, n_branches)
        Their displacement vectors.
    options : ContinuationOptions
    progress : callable or None
        Called once a speed (a progress bar's ``update``).

    Raises
    ------
    EigenSolverError
        When a speed step fails its checks even after ``options.max_halvings``
        halvings.
    """
    blocks = _blocks(terms)
    n_branches = len(eigenvalues)
    values = np.zeros((len(speeds), n_branches), complex)
    macs = np.ones((len(speeds), n_branches))
    lam = np.asarray(eigenvalues, complex).copy()
    x = np.asarray(shapes, complex).copy()
    rigid = lam == 0
    # Each branch lives in the block that holds its largest entry; the rest is zero.
    owner = np.full(x.shape[0], -1)
    for k, block in enumerate(blocks):
        owner[block.dofs] = k
    home = [int(owner[np.argmax(np.abs(x[:, j]))]) for j in range(n_branches)]
    for j in np.flatnonzero(~rigid):
        x[np.setdiff1d(np.arange(x.shape[0]), blocks[home[j]].dofs), j] = 0.0
    values[0] = lam
    newton_steps = halvings = 0
    speed = float(speeds[0])
    past = [(speed, lam)]  # the last accepted points, for the predictor
    for i, target in enumerate(speeds[1:], start=1):
        while speed < target:
            step = target - speed
            for _ in range(options.max_halvings + 1):
                result = _advance(blocks, home, past, min(speed + step, target), x, rigid,
                                  options)
                if result is not None:
                    break
                step /= 2.0
                halvings += 1
            else:
                raise EigenSolverError(
                    f"mode continuation lost a branch between {speed:.6g} and "
                    f"{target:.6g} rad/s even with the step halved {options.max_halvings} "
                    "times: branches meet or Newton does not converge; sweep with "
                    "SweepOptions(method='solve') there")
            new_speed, lam_new, x_new, steps = result
            newton_steps += steps
            mac = np.array([_mac(x[:, j], x_new[:, j]) for j in range(n_branches)])
            macs[i] = np.minimum(macs[i], mac)  # the worst of a halved step's parts
            speed, lam, x = new_speed, lam_new, x_new
            past = (past + [(speed, lam)])[-_PREDICTOR_POINTS:]
        values[i] = lam
        if progress is not None:
            progress()
    return Continued(eigenvalues=values,
                     shapes=np.column_stack([_normalised(x[:, j]) for j in range(n_branches)]),
                     mac=macs, newton_steps=newton_steps, halvings=halvings)


#: Accepted points the predictor extrapolates through (a quadratic from three).
_PREDICTOR_POINTS = 3


def _predicted(past, blocks, home, new_speed, x, rigid) -> np.ndarray:
    """Each branch's eigenvalue at ``new_speed`` extrapolated from the accepted points:
    the Lagrange polynomial through up to three of them (error of the order of the
    speed step cubed), or from one point along the first-order sensitivity."""
    speed, lam = past[-1]
    if len(past) == 1:
        guess = lam.copy()
        for j in np.flatnonzero(~rigid):
            block = blocks[home[j]]
            guess[j] += (new_speed - speed) * block.at(speed).sensitivity(lam[j],
                                                                         x[block.dofs, j])
        return guess
    nodes = np.array([p[0] for p in past])
    guess = np.zeros_like(lam)
    for k, (node, values) in enumerate(past):
        others = np.delete(nodes, k)
        guess = guess + values * np.prod((new_speed - others) / (node - others))
    return guess


def _advance(blocks, home, past, new_speed, x, rigid, options):
    """Every branch from the last accepted speed to ``new_speed``, or None when a check
    fails."""
    lam = past[-1][1]
    used = sorted({home[j] for j in np.flatnonzero(~rigid)})
    new = {k: blocks[k].at(new_speed) for k in used}
    guesses = _predicted(past, blocks, home, new_speed, x, rigid)
    lam_new, x_new, steps = lam.copy(), x.copy(), 0
    elastic = np.flatnonzero(~rigid)
    for j in elastic:
        dofs = blocks[home[j]].dofs
        xj = x[dofs, j]
        found = new[home[j]].solve(guesses[j], xj, options)
        if found is None:
            return None
        lam_new[j], yj, s = found
        steps += s
        if _mac(xj, yj) < options.min_mac:
            return None
        x_new[dofs, j] = _normalised(yj)
    for a_pos, a in enumerate(elastic):
        for b in elastic[a_pos + 1:]:
            close = abs(lam_new[a] - lam_new[b]) <= options.distinct * abs(lam_new[a])
            if close and _mac(x_new[:, a], x_new[:, b]) > options.min_mac:
                return None
    return new_speed, lam_new, x_new, steps
