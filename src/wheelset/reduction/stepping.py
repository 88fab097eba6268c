"""Exact zero-order-hold stepping of a speed-affine state-space model.

Over one communication step ``[t, t + h]`` the spin speed ``W`` and the inputs ``u`` are
held at their values at ``t`` (zero-order hold: the host sets them before the step and
they do not change inside it).  The step of ``x' = A(W) x + B u`` is then exact::

    x(t + h) = Ad x(t) + Bd u,    [[Ad, Bd], [0, I]] = expm([[A(W), B], [0, 0]] * h)

one matrix exponential of the augmented matrix, with no integration error: the decay
rates and frequencies of the sampled response are those of ``A(W)`` to round-off.  A
speed run-up is a sequence of such steps, each at the speed held over it.

The exponential is cached while ``W`` and ``h`` are unchanged, both compared with a
relative tolerance: hosts compute step sizes as differences of times, and interpolate a
constant input signal, so both differ at rounding level from step to step.

This module is shipped inside the FMU beside the reduced-model module and imported there
by file path: it imports only numpy, scipy and the standard library.
"""

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla

#: Relative difference of two step sizes below which they count as the same step.
STEP_RELATIVE_TOLERANCE = 1e-9


def zoh(A: np.ndarray, B: np.ndarray, step: float,
        ramps: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` of the exact zero-order-hold step over ``step`` [s].

    ``ramps`` (``m x m``, :meth:`~.ReducedModel.input_ramps`), when given, makes some
    inputs ramps over the step, ``u(t_k + s) = (I + s N) u_k``: an input paired with a
    rate input (a rail position with its rate) moves with that rate instead of being
    held.  The step is still exact: ``expm([[A, B], [0, N]] h)``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix [1/s].
    B : ndarray, shape (n, m)
        Input matrix.
    step : float
        Step size h > 0 [s].

    Examples
    --------
    >>> Ad, Bd = zoh(np.array([[-2.0]]), np.array([[2.0]]), 0.5)
    >>> round(float(Ad[0, 0]), 12), round(float(Bd[0, 0]), 12)   # e^-1, 1 - e^-1
    (0.367879441171, 0.632120558829)
    """
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step: expected a positive finite step size [s], found {step!r}")
    n = A.shape[0]
    e = sla.expm(augmented(A, B, step, ramps))
    return e[:n, :n], e[:n, n:]


def augmented(A: np.ndarray, B: np.ndarray, step: float,
              ramps: np.ndarray | None = None) -> np.ndarray:
    """``[[A, B], [0, N]] h``, the matrix whose exponential is the exact step
    (:func:`zoh`)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * step
    M[:n, n:] = B * step
    if ramps is not None:
        M[n:, n:] = ramps * step
    return M


def same_step(h: float, other: float, rtol: float = STEP_RELATIVE_TOLERANCE) -> bool:
    """True when two step sizes [s] (or speeds) agree to ``rtol`` relative."""
    return abs(h - other) <= rtol * max(abs(h), abs(other))


class Stepper:
    """Steps ``x' = (A0 + W*A1) x + B u`` exactly, caching the discretisation.

    The cache is the only thing it holds: the state ``x`` belongs to the caller, so
    saving and restoring a state never has to touch the stepper.

    Parameters
    ----------
    A0, A1 : ndarray, shape (n, n)
        ``A(W) = A0 + W*A1`` [1/s, -].
    B : ndarray, shape (n, m)
    rtol : float
        Relative tolerance of :func:`same_step`.

    Examples
    --------
    >>> s = Stepper(np.array([[-1.0]]), np.zeros((1, 1)), np.array([[1.0]]))
    >>> x = s.step(np.array([0.0]), np.array([1.0]), speed=0.0, h=1.0)
    >>> round(float(x[0]), 12)                     # 1 - e^-1
    0.632120558829
    """

    def __init__(self, A0: np.ndarray, A1: np.ndarray, B: np.ndarray,
                 rtol: float = STEP_RELATIVE_TOLERANCE, inverse: np.ndarray | None = None):
        self.A0 = np.asarray(A0, dtype=float)
        self.A1 = np.asarray(A1, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.inverse = None if inverse is None else np.asarray(inverse, dtype=float)
        self.rtol = rtol
        self._key = None
        self._matrices = None
        self.discretisations = 0  #: exponentials computed so far (for tests, benchmarks)

    def cached(self, speed: float, h: float) -> bool:
        """True when :meth:`matrices` at ``speed`` [rad/s] and ``h`` [s] is a cache hit."""
        if self._key is None:
            return False
        cached_speed, cached_h = self._key
        return same_step(speed, cached_speed, self.rtol) and same_step(h, cached_h, self.rtol)

    def matrices(self, speed: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` at spin speed ``speed`` [rad/s] over ``h`` [s], cached."""
        if self.cached(speed, h):
            return self._matrices
        self._matrices = zoh(state_matrix(self.A0, self.A1, speed, self.inverse), self.B, h)
        self._key = (speed, h)
        self.discretisations += 1
        return self._matrices

    def step(self, x: np.ndarray, u: np.ndarray, speed: float, h: float) -> np.ndarray:
        """The state after one step of ``h`` [s] from ``x`` with ``u`` and ``speed`` held."""
        Ad, Bd = self.matrices(speed, h)
        return Ad @ x + Bd @ u


# --------------------------------------------------------------------------- speed tables
#
# The step matrix Phi(W) = [Ad | Bd] of a step h is an entire function of the speed W, so
# over [-speed_max, speed_max] a Chebyshev series of low degree reproduces it to
# round-off: Phi(W) ~ sum_k c_k T_k(W / speed_max).  A step at a new speed then costs a
# sum of a few matrices instead of a matrix exponential.  The native FMU's C runtime
# (wheelset/fmu/native/runtime/stepping.c) implements the same fit, check and evaluation.

#: Worst relative error of a speed table against the exact step (each block, Ad and Bd,
#: relative to its largest entry) that a table must meet to be used.
TABLE_TOLERANCE = 1e-12
#: Degree a table starts from, and the highest tried before stepping exactly.
TABLE_DEGREE = 6
TABLE_MAX_DEGREE = 40
#: Step sizes whose tables are kept (a host may alternate a few).
TABLE_SLOTS = 4


def state_matrix(A0: np.ndarray, A1: np.ndarray, speed: float,
                 inverse: np.ndarray | None = None) -> np.ndarray:
    """``A0 + speed*A1``, plus ``inverse/speed`` for a model with a term in ``1/W``
    (the creep forces of a rolling contact inside, :class:`~.ReducedModel`)."""
    if inverse is None:
        return A0 + speed * A1
    return A0 + speed * A1 + inverse / speed


def step_matrix(A0: np.ndarray, A1: np.ndarray, B: np.ndarray, speed: float,
                h: float, ramps: np.ndarray | None = None,
                inverse: np.ndarray | None = None) -> np.ndarray:
    """``Phi = [Ad | Bd]``, shape (n, n + m), of the exact step at ``speed`` [rad/s]
    (``ramps``: :func:`zoh`; ``inverse``: :func:`state_matrix`)."""
    Ad, Bd = zoh(state_matrix(A0, A1, speed, inverse), B, h, ramps)
    return np.hstack([Ad, Bd])


def chebyshev_weights(degree: int, s: float) -> np.ndarray:
    """``T_0(s), ..., T_degree(s)``, by the three-term recurrence (on Python floats: a step
    of the FMU computes them once)."""
    s = float(s)
    weights = [1.0, s]
    for _ in range(2, degree + 1):
        weights.append(2.0 * s * weights[-1] - weights[-2])
    return np.array(weights[:degree + 1])


def table_error(phi: np.ndarray, exact: np.ndarray, n: int) -> float:
    """Relative error of a step matrix: the worse of ``max|dAd| / max|Ad|`` and
    ``max|dBd| / max|Bd|``."""
    worst = 0.0
    for block in (slice(0, n), slice(n, None)):
        scale = np.max(np.abs(exact[:, block]))
        diff = np.max(np.abs(phi[:, block] - exact[:, block]))
        worst = max(worst, diff / scale if scale > 0 else diff)
    return float(worst)


@dataclass(frozen=True, eq=False)
class SpeedTable:
    """Chebyshev coefficients of the step matrix over ``[speed_min, speed_max]``.

    Attributes
    ----------
    h : float
        Step size [s].
    speed_max : float
        Top of the speed range [rad/s]; its half-width when ``speed_min`` is None.
    coefficients : ndarray, shape (degree + 1, n, n + m)
        ``c_k`` of ``Phi(W) ~ sum_k c_k T_k(s(W))``, ``s`` :meth:`variable`.
    speed_min : float or None
        Bottom of the speed range [rad/s]; None for ``-speed_max``.
    logarithmic : bool
        The series is in ``log|W|`` (a range of one sign): for a step matrix with a
        term in ``1/W``, whose pole at 0 a series in ``W`` converges too slowly
        against, while in ``t = log|W|`` both ``W = +-e^t`` and ``1/W`` are entire.
    """

    h: float
    speed_max: float
    coefficients: np.ndarray
    speed_min: float | None = None
    logarithmic: bool = False

    @property
    def degree(self) -> int:
        return self.coefficients.shape[0] - 1

    @property
    def low(self) -> float:
        """Bottom of the speed range [rad/s]."""
        return -self.speed_max if self.speed_min is None else self.speed_min

    def _ends(self) -> tuple[float, float]:
        """The range in the series' own variable: ``W`` or ``log|W|``."""
        if not self.logarithmic:
            return self.low, self.speed_max
        sizes = sorted((abs(self.low), abs(self.speed_max)))
        return math.log(sizes[0]), math.log(sizes[1])

    def variable(self, speed: float) -> float:
        """``s`` in ``[-1, 1]`` of ``speed`` [rad/s] (``W / speed_max`` for a symmetric
        range, exactly)."""
        a, b = self._ends()
        t = math.log(abs(speed)) if self.logarithmic else speed
        return (2.0 * t - (a + b)) / (b - a)

    def speed_at(self, s: float) -> float:
        """The speed [rad/s] of ``s`` in ``[-1, 1]`` (:meth:`variable`'s inverse)."""
        a, b = self._ends()
        t = 0.5 * (a + b) + 0.5 * (b - a) * s
        if not self.logarithmic:
            return t
        return math.copysign(math.exp(t), self.speed_max)

    @classmethod
    def fit(cls, A0, A1, B, h: float, speed_max: float, degree: int,
            ramps: np.ndarray | None = None, speed_min: float | None = None,
            logarithmic: bool = False, inverse: np.ndarray | None = None) -> "SpeedTable":
        """Interpolate the exact step matrices at the ``degree + 1`` Chebyshev points.

        Examples
        --------
        >>> A0, A1, B = np.array([[-1.0]]), np.array([[0.01]]), np.array([[1.0]])
        >>> table = SpeedTable.fit(A0, A1, B, 0.1, 10.0, 8)
        >>> exact = step_matrix(A0, A1, B, 3.0, 0.1)
        >>> bool(table_error(table.matrices(3.0), exact, 1) < 1e-14)
        True
        """
        points = degree + 1
        angles = np.pi * (np.arange(points) + 0.5) / points
        n = B.shape[0]
        coefficients = np.zeros((points, n, n + B.shape[1]))
        shape = cls(h=float(h), speed_max=float(speed_max), coefficients=coefficients,
                    speed_min=None if speed_min is None else float(speed_min),
                    logarithmic=bool(logarithmic))
        for angle in angles:
            phi = step_matrix(A0, A1, B, shape.speed_at(math.cos(angle)), h, ramps, inverse)
            for k in range(points):
                coefficients[k] += ((1.0 if k == 0 else 2.0) * math.cos(k * angle)
                                    / points) * phi
        coefficients.flags.writeable = False
        return shape

    def matrices(self, speed: float) -> np.ndarray:
        """``Phi`` at a ``speed`` [rad/s] inside the range."""
        weights = chebyshev_weights(self.degree, self.variable(speed))
        flat = self.coefficients.reshape(self.degree + 1, -1)  # a view
        return (weights @ flat).reshape(self.coefficients.shape[1:])

    def check_speeds(self) -> np.ndarray:
        """The extrema of ``T_{degree+1}``, ends included: between the fitted points,
        where the interpolation error peaks [rad/s]."""
        checks = self.degree + 2
        return np.array([self.speed_at(math.cos(math.pi * i / (checks - 1)))
                         for i in range(checks)])

    def grid(self, count: int) -> np.ndarray:
        """``count`` speeds evenly over the range [rad/s] (in the series' variable)."""
        if not self.logarithmic:
            return np.linspace(self.low, self.speed_max, count)
        return np.array([self.speed_at(s) for s in np.linspace(-1.0, 1.0, count)])

    def error(self, A0, A1, B, speeds=None, ramps: np.ndarray | None = None,
              inverse: np.ndarray | None = None) -> float:
        """Worst :func:`table_error` over ``speeds`` (default :meth:`check_speeds`)."""
        speeds = self.check_speeds() if speeds is None else speeds
        n = B.shape[0]
        return max(table_error(self.matrices(w),
                               step_matrix(A0, A1, B, w, self.h, ramps, inverse), n)
                   for w in speeds)


def fit_table(A0, A1, B, h: float, speed_max: float, degree: int = TABLE_DEGREE,
              tolerance: float = TABLE_TOLERANCE, max_degree: int = TABLE_MAX_DEGREE,
              ramps: np.ndarray | None = None, speed_min: float | None = None,
              inverse: np.ndarray | None = None) -> tuple[SpeedTable | None, float]:
    """The lowest-degree table from ``degree`` up (in steps of 2) that meets
    ``tolerance`` at its check speeds, and its error; ``(None, last error)`` when none
    up to ``max_degree`` does.  With ``inverse`` (a term in ``1/W``) the range
    ``[speed_min, speed_max]`` is of one sign and the series in ``log|W|``."""
    error = math.inf
    while degree <= max_degree:
        table = SpeedTable.fit(A0, A1, B, h, speed_max, degree, ramps, speed_min,
                               logarithmic=inverse is not None, inverse=inverse)
        error = table.error(A0, A1, B, ramps=ramps, inverse=inverse)
        if error <= tolerance:
            return table, error
        degree += 2
    return None, error


class TableStepper(Stepper):
    """:class:`Stepper` whose step matrices come from speed tables: at a new speed inside
    ``[-speed_max, speed_max]`` a step costs a sum of ``degree + 1`` matrices.

    A table is fitted and checked (:func:`fit_table`) the first time a step size is
    used; the tables of the last :data:`TABLE_SLOTS` step sizes are kept.  Outside the
    speed range, or when no table meets the tolerance (``table_failures`` counts them),
    the step is the exact matrix exponential.  The step matrix is cached while the speed
    stays exactly the same and the step size the same to ``rtol``.

    Parameters
    ----------
    A0, A1, B : ndarray
        As :class:`Stepper`.
    speed_max : float
        Half-width of the tables' speed range [rad/s].
    tables : dict, optional
        Tables already fitted and checked, keyed by step size [s].
    on_fit : callable, optional
        Called after each table fitted here as ``on_fit(h, table, error, seconds)``:
        the step size [s], the table (None when none meets the tolerance), its error
        (or the last degree's) and the time the fit took [s].
    """

    def __init__(self, A0, A1, B, speed_max: float, tables: dict | None = None,
                 rtol: float = STEP_RELATIVE_TOLERANCE, on_fit: Callable | None = None):
        super().__init__(A0, A1, B, rtol)
        self.speed_max = float(speed_max)
        self._tables = dict(tables or {})
        self._phi_key = None
        self._phi = None
        self._on_fit = on_fit
        self.table_failures = 0

    def table(self, h: float) -> SpeedTable | None:
        """The table of step ``h`` [s], fitted on first use (None: step exactly)."""
        for key, table in self._tables.items():
            if same_step(h, key, self.rtol):
                return table
        start = time.perf_counter()
        table, error = fit_table(self.A0, self.A1, self.B, h, self.speed_max)
        if table is None:
            self.table_failures += 1
        if self._on_fit is not None:
            self._on_fit(h, table, error, time.perf_counter() - start)
        if len(self._tables) >= TABLE_SLOTS:
            self._tables.pop(next(iter(self._tables)))
        self._tables[h] = table
        return table

    def matrices(self, speed: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` at ``speed`` [rad/s] over ``h`` [s]."""
        if self._phi_key is not None:
            cached_speed, cached_h = self._phi_key
            if speed == cached_speed and same_step(h, cached_h, self.rtol):
                return self._phi
        table = self.table(h) if abs(speed) <= self.speed_max else None
        if table is not None:
            phi = table.matrices(speed)
        else:
            phi = step_matrix(self.A0, self.A1, self.B, speed, h)
            self.discretisations += 1
        n = self.B.shape[0]
        self._phi = (phi[:, :n], phi[:, n:])
        self._phi_key = (speed, h)
        return self._phi


def save_table(table: SpeedTable, path) -> str:
    """Write ``table`` to an ``.npz`` file (step size, speed range, coefficients)."""
    if table.speed_min is not None or table.logarithmic:
        raise ValueError("save_table: only a table over [-speed_max, speed_max] in W")
    np.savez(path, h=np.array(table.h), speed_max=np.array(table.speed_max),
             coefficients=table.coefficients)
    return path


def load_tables(path) -> dict:
    """``{h: SpeedTable}`` from a file written by :func:`save_table`."""
    with np.load(path, allow_pickle=False) as data:
        table = SpeedTable(h=float(data["h"]), speed_max=float(data["speed_max"]),
                           coefficients=np.array(data["coefficients"], dtype=float))
    return {table.h: table}
