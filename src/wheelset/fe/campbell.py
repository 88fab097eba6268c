"""Speed sweeps: Campbell diagram, critical speeds and the stability threshold.

By default each branch is followed from one speed to the next by mode continuation
(:mod:`wheelset.fe.continuation`), so it keeps its identity where frequencies cross.  With
``SweepOptions(method="solve")`` every speed is solved and the modes are matched by the
modal assurance criterion (MAC) of their complex shapes, with a one-to-one assignment
(``scipy.optimize.linear_sum_assignment``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment

from .assembly import DampingSpec, Matrices, speed_terms, system_at
from .continuation import ContinuationOptions, continue_branches
from .eigen import EigenOptions, EigenvalueMeasures, classify, modes
from ..progress import bar
from ..threads import limited_blas


@dataclass(frozen=True)
class SweepOptions:
    """Numerical choices of a speed sweep.

    Attributes
    ----------
    count : int
        Branches tracked: the lowest modes by ``|lambda|`` at the first speed, and the
        other half of a degenerate lateral pair that ``count`` would cut (a pair is
        degenerate at rest on isotropic bearings; the default 8 of the default wheelset
        tracks 9).
    margin : int
        Modes computed beyond ``count`` at every speed (``method="solve"``), so that a
        tracked branch can be found again when others overtake it.
    eigen : EigenOptions
        Solver of the first speed, and of every speed with ``method="solve"``.
    method : {"continuation", "solve"}
        ``continuation``: the first speed solved, every branch then followed by Newton's
        method on the full model (:mod:`wheelset.fe.continuation`); ``solve``: an
        eigen-solution at every speed, branches matched by MAC.
    continuation : ContinuationOptions
    """

    count: int = 8
    margin: int = 2
    eigen: EigenOptions = EigenOptions(method="arnoldi")
    method: str = "continuation"
    continuation: ContinuationOptions = ContinuationOptions()

    def __post_init__(self):
        if self.method not in ("continuation", "solve"):
            raise ValueError(f"SweepOptions.method: expected 'continuation' or 'solve', "
                             f"found {self.method!r}")


@dataclass(frozen=True)
class Campbell(EigenvalueMeasures):
    """Tracked modes over speed.

    Attributes
    ----------
    speeds : ndarray, shape (n_speeds,)
        [rad/s]
    eigenvalues : ndarray of complex, shape (n_speeds, n_branches)
        ``alpha + i*beta`` of each branch at each speed [1/s, rad/s].
    kinds : tuple of str
        Kind of each branch (at the highest speed, where whirl directions are clear).
    mac : ndarray, shape (n_speeds, n_branches)
        MAC between a branch's shape at a speed and at the speed before (1 at the first).
    frame, damping : str
    """

    speeds: np.ndarray
    eigenvalues: np.ndarray
    kinds: tuple[str, ...]
    mac: np.ndarray
    frame: str
    damping: str


@dataclass(frozen=True)
class CriticalSpeed:
    """A crossing of a whirl branch with the ``harmonic`` x speed line."""

    speed: float  #: [rad/s]
    frequency_hz: float  #: [Hz]
    branch: int
    kind: str  #: "forward" or "backward"


def mac_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``MAC[i, j] = |a_i^H b_j|^2 / (|a_i|^2 |b_j|^2)`` of the columns of two shape sets."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / den


@limited_blas
def sweep(matrices: Matrices, speeds, damping: DampingSpec, frame: str = "inertial",
          options: SweepOptions = SweepOptions(), progress: bool = False) -> Campbell:
    """Modes at every speed: the first speed solved, each branch followed from speed to
    speed by mode continuation (``options.method``, default), or solved at every speed
    and tracked by MAC.

    Parameters
    ----------
    matrices : Matrices
        From :func:`wheelset.fe.assembly.assemble`.
    speeds : array_like
        Increasing spin speeds [rad/s].
    damping : DampingSpec
        From :func:`wheelset.fe.assembly.damping_spec`.
    frame : {"inertial", "rotating"}
    options : SweepOptions
    progress : bool
        Show a progress bar.
    """
    speeds = np.asarray(speeds, dtype=float)
    if speeds.ndim != 1 or len(speeds) < 2 or np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds: expected at least two strictly increasing speeds")
    first = modes(system_at(matrices, speeds[0], damping, frame), options.count + 1,
                  options.eigen, damping.frame)
    n = whole_pairs(first.eigenvalues, options.count)
    if options.method == "continuation":
        return _continued(matrices, speeds, damping, frame, options, progress, first, n)
    values = np.zeros((len(speeds), n), complex)
    macs = np.ones((len(speeds), n))
    previous: np.ndarray | None = None
    for i, speed in enumerate(bar(speeds, desc="Campbell", unit="speed",
                                  enabled=progress)):
        found = modes(system_at(matrices, speed, damping, frame),
                      max(options.count + options.margin, n + 1),
                      options.eigen, damping.frame)
        if previous is None:
            order = np.arange(n)
        else:
            mac = mac_matrix(previous, found.shapes)
            rows, cols = linear_sum_assignment(-mac)
            order = cols[np.argsort(rows)]
            macs[i] = mac[np.arange(n), order]
        values[i] = found.eigenvalues[order]
        previous = found.shapes[:, order]
    kinds = tuple(found.kinds[j] for j in order)  # at the highest speed
    return Campbell(speeds=speeds, eigenvalues=values, kinds=kinds, mac=macs, frame=frame,
                    damping=damping.frame)


def whole_pairs(eigenvalues: np.ndarray, count: int, rtol: float = 1e-7) -> int:
    """``count``, or ``count + 1`` where the ``count``-th eigenvalue is the first of a
    degenerate pair (a lateral pair at rest on isotropic bearings)."""
    lam = np.asarray(eigenvalues)
    if count < len(lam) and abs(lam[count] - lam[count - 1]) <= rtol * max(abs(lam[count]), 1):
        return count + 1
    return count


def _continued(matrices, speeds, damping, frame, options, progress, first, n) -> Campbell:
    """The sweep by mode continuation from the first speed's modes."""
    with bar(total=len(speeds) - 1, desc="Campbell", unit="speed",
             enabled=progress) as shown:
        followed = continue_branches(speed_terms(matrices, damping, frame), speeds,
                                     first.eigenvalues[:n], first.shapes[:, :n],
                                     options.continuation, progress=shown.update)
    last = followed.eigenvalues[-1]
    kinds, _ = classify(last, followed.shapes, system_at(matrices, speeds[-1], damping, frame))
    return Campbell(speeds=speeds, eigenvalues=followed.eigenvalues, kinds=kinds,
                    mac=followed.mac, frame=frame, damping=damping.frame)


def critical_speeds(campbell: Campbell, harmonic: float = 1.0) -> tuple[CriticalSpeed, ...]:
    """Where whirl branches cross the line ``f = harmonic * W / (2*pi)``.

    Linear interpolation between sweep points (error of the order of the curvature
    times the square of the speed step).  Only meaningful in the inertial frame.
    """
    out = []
    line = harmonic * campbell.speeds / (2.0 * np.pi)
    for j, kind in enumerate(campbell.kinds):
        if kind not in ("forward", "backward"):
            continue
        g = campbell.frequency_hz[:, j] - line
        for i in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0):
            t = g[i] / (g[i] - g[i + 1])
            w = campbell.speeds[i] + t * (campbell.speeds[i + 1] - campbell.speeds[i])
            out.append(CriticalSpeed(speed=float(w), frequency_hz=float(harmonic * w / (2 * np.pi)),
                                     branch=j, kind=kind))
    return tuple(sorted(out, key=lambda c: c.speed))


def elastic_eigenvalues(matrices: Matrices, speed: float, damping: DampingSpec,
                        count: int = 8, options: EigenOptions = EigenOptions()) -> np.ndarray:
    """Eigenvalues of the lowest ``count`` modes at a speed, less the free rigid motions.

    Only the exact zeros of the free rigid motions (see
    :func:`wheelset.fe.eigen.zero_eigenvalues`) are left out; every other eigenvalue
    counts, a slowly growing real one too.
    """
    found = modes(system_at(matrices, speed, damping), count, options)
    return found.eigenvalues[np.array(found.kinds) != "rigid"]


def max_growth_rate(matrices: Matrices, speed: float, damping: DampingSpec,
                    count: int = 8, options: EigenOptions = EigenOptions()) -> float:
    """Largest real part ``alpha`` [1/s] of :func:`elastic_eigenvalues`."""
    return float(np.max(elastic_eigenvalues(matrices, speed, damping, count, options).real))


@dataclass(frozen=True)
class ScanOptions:
    """Numerical choices of the stability scan (:func:`scan_stability`).

    Attributes
    ----------
    grid : int
        Speeds of the coarse grid over ``0..speed_max``.
    xtol : float
        Relative accuracy of the threshold (Brent's method).
    growth_tolerance : float
        A mode grows when its damping coefficient ``D = -alpha/|lambda|`` is below
        ``-growth_tolerance``.  A real eigenvalue ``alpha > 0`` has ``D = -1`` and grows
        however slowly; an undamped mode computed with ``alpha`` of round-off (1e-12
        1/s at 300 rad/s, ``D`` ~ 1e-15) does not.
    near_zero_damping : float
        A sample is near the stability limit when some mode's ``D`` is below this.
    refine_factor : float
        An interval is also near the limit when the least ``D`` at its ends less this
        many times the steepest change of it seen so far over half its width is below
        0: the lowest it could fall between its ends if it changed no faster.
    resolution : float
        Bisection stops at this fraction of ``speed_max``.
    """

    grid: int = 41
    xtol: float = 1e-6
    growth_tolerance: float = 1e-9
    near_zero_damping: float = 2e-3
    refine_factor: float = 2.0
    resolution: float = 1e-3


@dataclass(frozen=True)
class StabilityScan:
    """Result of :func:`scan_stability`.

    Attributes
    ----------
    threshold : float or None
        Lowest speed with a growing mode [rad/s]; None when stable up to ``speed_max``.
    grid_step : float
        Spacing of the coarse grid [rad/s].
    resolution : float
        Finest spacing the scan reached where the modes came near the stability limit
        [rad/s] (``grid_step`` where they never did): an unstable window narrower than
        this can be missed there, one narrower than ``grid_step`` elsewhere.
    evaluations : int
        Eigen-solutions made.
    """

    threshold: float | None
    grid_step: float
    resolution: float
    evaluations: int


def least_damping(eigenvalues: np.ndarray) -> float:
    """The least damping coefficient ``D = -alpha/|lambda|`` among eigenvalues (-1 for a
    growing real one); 1 when there are none."""
    lam = np.asarray(eigenvalues)
    lam = lam[lam != 0]
    return float(np.min(-lam.real / np.abs(lam))) if lam.size else 1.0


def scan_stability(eigenvalues: Callable[[float], np.ndarray], speed_max: float,
                   options: ScanOptions = ScanOptions(), progress: bool = False
                   ) -> StabilityScan:
    """Lowest speed in ``0..speed_max`` where a mode grows [rad/s].

    The scanned quantity is the least damping coefficient ``D(W)`` of the eigenvalues
    (:func:`least_damping`); a mode grows where it is below ``-growth_tolerance``, the
    same sign change as the largest growth rate's.  A grid of speeds, refined by
    bisection wherever ``D`` comes near the limit (:class:`ScanOptions`), brackets the
    first sign change; Brent's method refines it to ``options.xtol`` relative.

    Parameters
    ----------
    eigenvalues : callable
        Speed [rad/s] -> the eigenvalues that decide stability there [1/s].
    speed_max : float
        [rad/s]
    """
    o = options

    def margin(w: float) -> float:  # > 0 stable, < 0 a mode grows
        return least_damping(eigenvalues(w)) + o.growth_tolerance

    speeds = np.linspace(0.0, speed_max, o.grid)
    values = [margin(w) for w in bar(speeds, desc="stability scan", unit="speed",
                                     enabled=progress)]
    evaluations = len(values)
    step = float(speeds[1] - speeds[0])
    finest = step
    slope = float(np.max(np.abs(np.diff(values)))) / step
    if values[0] < 0:
        return StabilityScan(0.0, step, step, evaluations)
    # Intervals still to examine, the lowest speed last: (a, b, margin(a), margin(b)).
    pending = list(zip(speeds[:-1], speeds[1:], values[:-1], values[1:]))[::-1]
    while pending:
        a, b, ma, mb = pending.pop()
        if mb < 0:
            threshold = brentq(margin, a, b, xtol=o.xtol * b, rtol=1e-12)
            return StabilityScan(float(threshold), step, finest, evaluations)
        width = b - a
        lowest = min(ma, mb)
        near = (lowest < o.near_zero_damping
                or lowest - o.refine_factor * slope * width / 2 < 0)
        if not near or width / 2 < o.resolution * speed_max:
            continue
        m = 0.5 * (a + b)
        mm = margin(m)
        evaluations += 1
        finest = min(finest, float(width / 2))
        slope = max(slope, abs(mm - ma) / (m - a), abs(mb - mm) / (b - m))
        pending += [(m, b, mm, mb), (a, m, ma, mm)]
    return StabilityScan(None, step, finest, evaluations)


def threshold_scan(matrices: Matrices, damping: DampingSpec, speed_max: float,
                   count: int = 8, eigen: EigenOptions = EigenOptions(),
                   options: ScanOptions = ScanOptions(), progress: bool = False
                   ) -> StabilityScan | None:
    """:func:`scan_stability` of the lowest ``count`` modes of the full model
    (``progress``: a bar over the scan's grid).

    ``None`` without any damping: every ``alpha`` is then zero up to round-off and the
    threshold is undefined.
    """
    if damping.frame == "none" and not matrices.C_bearing.nnz:
        return None
    return scan_stability(
        lambda w: elastic_eigenvalues(matrices, w, damping, count, eigen), speed_max, options,
        progress)


def stability_threshold(matrices: Matrices, damping: DampingSpec, speed_max: float,
                        count: int = 8, eigen: EigenOptions = EigenOptions(),
                        options: ScanOptions = ScanOptions()) -> float | None:
    """The lowest speed in ``0..speed_max`` where some mode has ``alpha > 0`` [rad/s]
    (:func:`threshold_scan`); ``None`` when every mode is stable up to ``speed_max``
    or the model has no damping."""
    scan = threshold_scan(matrices, damping, speed_max, count, eigen, options)
    return None if scan is None else scan.threshold
