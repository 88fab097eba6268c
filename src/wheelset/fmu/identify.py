"""Poles of a linear system from its sampled free response (for the FMU validation).

Method: the eigensystem realization algorithm (ERA, Juang and Pappa 1985; Kung's
shift-invariance form), over all outputs together.

A free response sampled every ``dt`` is a sum of damped exponentials,
``y_k = sum_i c_i z_i^k`` with ``z_i = exp(lambda_i dt)`` and ``c_i`` one vector over
the ``p`` outputs.  Each output is scaled by its RMS (outputs come in m, rad and N), the
block Hankel matrices ``H0 = [y_{i+j}]`` and ``H1 = [y_{i+j+1}]`` (``rows`` block rows,
the rest of the record as columns) are formed, and:

1. ``H0 = U S V^T``; the model order ``r`` is the number of singular values above
   ``rank_tolerance * S[0]`` (noise-free data from a system of order ``n`` has exactly
   ``n`` non-zero singular values; the rest are round-off).  ``max_order`` caps it.
2. ``Ad = S_r^-1/2 U_r^T H1 V_r S_r^-1/2`` (shift invariance), its eigenvalues ``z_i``.
3. ``lambda_i = log(z_i)/dt``: decay (or growth) rate and frequency.  Frequencies are
   unique below the Nyquist frequency ``pi/dt``.
4. The amplitudes ``c_i`` by linear least squares on the record, for observability and
   the fitted envelopes.

All outputs share the poles, so a mode seen strongly in one output and weakly in another
is identified once from all of them, and repeated poles (the two planes of a lateral
pair at standstill) are resolved by the different output directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EraOptions:
    """Numerical choices of :func:`era`.

    Attributes
    ----------
    rows : int
        Block rows of the Hankel matrix (the largest order it can identify is
        ``rows * p``).
    columns : int
        Most Hankel columns (samples beyond ``rows + columns`` serve only the amplitude
        fit); bounds the cost of the singular value decomposition.
    rank_tolerance : float
        Singular values above this times the largest define the model order.
    max_order : int
        Cap on the model order.
    """

    rows: int = 40
    columns: int = 600
    rank_tolerance: float = 1e-9
    max_order: int = 120


@dataclass(frozen=True)
class IdentifiedPoles:
    """Result of :func:`era`.

    Attributes
    ----------
    poles : ndarray of complex, shape (r,)
        ``lambda = alpha + i*beta`` [1/s, rad/s], sorted by ``|lambda|``.
    amplitudes : ndarray of complex, shape (r, p)
        ``c_i``: each pole's contribution to each output at the first sample, in the
        outputs' own units.
    singular_values : ndarray, shape (q,)
        Of the Hankel matrix, normalised to the largest (for the order choice).
    order : int
    dt : float
        Sample interval [s].
    """

    poles: np.ndarray
    amplitudes: np.ndarray
    singular_values: np.ndarray
    order: int
    dt: float

    @property
    def relative_amplitude(self) -> np.ndarray:
        """Each pole's largest scaled contribution over the strongest pole's, shape (r,)."""
        return self._scaled / self._scaled.max()

    @property
    def _scaled(self) -> np.ndarray:
        rms = np.sqrt(np.mean(np.abs(self.amplitudes) ** 2, axis=0))
        rms[rms == 0] = 1.0
        return np.max(np.abs(self.amplitudes) / rms, axis=1)

    def response(self, k: np.ndarray) -> np.ndarray:
        """The fitted response at sample indices ``k``, shape (len(k), p)."""
        z = np.exp(self.poles * self.dt)
        return np.real(np.power.outer(z, np.asarray(k)).T @ self.amplitudes)

    def envelope(self, k: np.ndarray) -> np.ndarray:
        """Upper envelope ``sum_i |c_i| |z_i|^k`` of each output, shape (len(k), p)."""
        z = np.abs(np.exp(self.poles * self.dt))
        return np.power.outer(z, np.asarray(k)).T @ np.abs(self.amplitudes)


def era(samples: np.ndarray, dt: float, options: EraOptions = EraOptions()) -> IdentifiedPoles:
    """Poles of a free response sampled every ``dt`` [s] (see the module docstring).

    Parameters
    ----------
    samples : ndarray, shape (N, p)
        ``y_k``, one column per output, starting after the excitation has ended.
    dt : float
        Sample interval [s].
    options : EraOptions

    Examples
    --------
    >>> dt, k = 1e-3, np.arange(400)
    >>> lam = -3.0 + 2j * np.pi * 50.0
    >>> y = np.real(np.exp(lam * dt * k))[:, None] * [1.0, 2.0]
    >>> found = era(y, dt)
    >>> found.order, np.round(found.poles[found.poles.imag > 0], 6)
    (2, array([-3.+314.159265j]))
    """
    y = np.asarray(samples, dtype=float)
    if y.ndim != 2 or not np.all(np.isfinite(y)):
        raise ValueError(f"samples: expected a finite (N, p) array, found shape {y.shape}")
    n, p = y.shape
    rows = options.rows
    cols = min(n - rows, options.columns)
    if cols < rows * p // 4 or cols < 2:
        raise ValueError(f"samples: {n} samples are too few for {rows} Hankel block rows "
                         f"of {p} outputs")
    rms = np.sqrt(np.mean(y**2, axis=0))
    live = rms > 0
    scaled = y[:, live] / rms[live]
    q = scaled.shape[1]
    h0 = np.empty((rows * q, cols - 1))
    h1 = np.empty_like(h0)
    for i in range(rows):
        h0[i * q:(i + 1) * q] = scaled[i:i + cols - 1].T
        h1[i * q:(i + 1) * q] = scaled[i + 1:i + cols].T
    u, s, vt = np.linalg.svd(h0, full_matrices=False)
    order = int(min(np.sum(s > options.rank_tolerance * s[0]), options.max_order))
    root = 1.0 / np.sqrt(s[:order])
    ad = (root[:, None] * u[:, :order].T) @ h1 @ (vt[:order].T * root[None, :])
    z = np.linalg.eigvals(ad)
    poles = np.log(z.astype(complex)) / dt
    poles = poles[np.argsort(np.abs(poles), kind="stable")]
    basis = np.power.outer(np.exp(poles * dt), np.arange(n)).T
    amplitudes, *_ = np.linalg.lstsq(basis, y.astype(complex), rcond=None)
    return IdentifiedPoles(poles=poles, amplitudes=amplitudes, singular_values=s / s[0],
                           order=order, dt=dt)
