"""The measured truncation error of a reduced model against the full FE model:
eigenvalues (matched one to one), frequency responses, static gain, stability threshold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..fe.eigen import EigenOptions, match_eigenvalues, modes
from ..fe.assembly import damping_spec, system_at
from ..fe.campbell import ScanOptions
from ..exceptions import ReductionError
from ..progress import bar
from .statespace import ReducedModel
from ..threads import limited_blas
from .basis import ReductionOptions
from .projection import (Reduction, full_frequency_response, full_stability_scan,
                         full_static_gain, reduce_model, reduced_stability_scan,
                         reduced_static_gain)


@dataclass(frozen=True)
class ReportOptions:
    """Speeds, grids and targets of the truncation-error report.

    Attributes
    ----------
    speeds : int
        Report speeds, evenly spaced over ``0..speed_max`` (at least 5).
    frequencies : int
        Points of the frequency-response grid over ``0..fmax/2``; the full model's
        resonance frequencies in that band are added to it.
    eigen_target, frf_target, static_target, threshold_target : float
        Relative error targets: eigenvalues (frequency and decay rate, modes under
        ``fmax/2``), frequency responses (to the pair's peak), static gain (with static
        correction), stability threshold.
    decay_floor : float
        The decay-rate error is ``|d alpha| / max(|alpha|, decay_floor*|lambda|)``: a mode
        damped less than ``decay_floor`` (near a stability boundary) is measured relative
        to ``decay_floor*|lambda|`` instead of its vanishing ``alpha``.  The plain
        ``|d alpha|/|alpha|`` is reported beside it.
    negligible_pair : float
        A pair whose peak is below this fraction of its output's largest peak over all
        inputs is structurally zero (decoupled by symmetry); its error is measured
        relative to that floor.
    threshold_scan : ScanOptions
        Stability scan of both models (grid, refinement near the limit, Brent tolerance).
    eigen : EigenOptions
        Solver of the full model's eigenvalues.
    """

    speeds: int = 5
    frequencies: int = 400
    eigen_target: float = 1e-3
    frf_target: float = 1e-2
    static_target: float = 1e-8
    threshold_target: float = 1e-2
    decay_floor: float = 1e-3
    negligible_pair: float = 1e-6
    threshold_scan: ScanOptions = ScanOptions(grid=21, xtol=1e-7)
    eigen: EigenOptions = EigenOptions(method="dense")


@dataclass(frozen=True)
class ModeError:
    """One full-model mode against its reduced eigenvalue (matched one to one)."""

    speed: float  #: [rad/s]
    kind: str
    full: complex  #: [1/s, rad/s]
    reduced: complex
    frequency_error: float  #: ``|d beta|/|beta|`` (``|d lambda|/|lambda|`` for a real eigenvalue)
    decay_error: float  #: ``|d alpha|/max(|alpha|, decay_floor*|lambda|)``
    decay_error_raw: float  #: ``|d alpha|/|alpha|``
    checked: bool  #: under fmax/2: held to the target


@dataclass(frozen=True)
class ErrorReport:
    """Measured truncation error of a reduced model against the full FE model."""

    speeds: np.ndarray  #: [rad/s]
    band: float  #: fmax [Hz]
    modes: tuple[ModeError, ...]
    full_eigenvalues: np.ndarray  #: (s, e), elastic modes under fmax, nan-padded
    frequencies_hz: tuple[np.ndarray, ...]  #: frequency grid per speed [Hz]
    response_full: tuple[np.ndarray, ...]  #: (n_freq, p, m) per speed
    response_reduced: tuple[np.ndarray, ...]
    response_error: np.ndarray  #: (s, p, m) worst error relative to the pair's peak
    negligible: np.ndarray  #: (s, p, m) structurally zero pairs
    static_error: float  #: with static correction (:func:`gain_error`)
    static_error_without: float  #: the same basis without static correction
    threshold_full: float | None  #: [rad/s]
    threshold_reduced: float | None
    threshold_resolution: float  #: coarser of the two scans' resolutions [rad/s]
    options: ReportOptions
    #: ``free``: the stability threshold is not a target (the free wheelset's forward
    #: nutation is destabilised by material damping at any speed; see truncation_error)
    supports: str = "ground"

    @property
    def eigen_error(self) -> float:
        """Worst frequency or decay-rate error of the checked modes."""
        return max((max(m.frequency_error, m.decay_error) for m in self.modes if m.checked),
                   default=0.0)

    @property
    def threshold_error(self) -> float:
        """Relative difference of the thresholds; 0 when neither exists, inf when one."""
        a, b = self.threshold_full, self.threshold_reduced
        if self.supports == "free" or (a is None and b is None):
            return 0.0
        if a is None or b is None:
            return math.inf
        return abs(b - a) / a if a > 0 else abs(b - a)

    @property
    def missed(self) -> tuple[str, ...]:
        """One line per target missed; empty when all are met."""
        o, out = self.options, []
        if self.eigen_error >= o.eigen_target:
            out.append(f"eigenvalues: worst relative error {self.eigen_error:.3g} under "
                       f"fmax/2 = {self.band / 2:g} Hz, target {o.eigen_target:g}")
        if self.response_error.max() >= o.frf_target:
            out.append(f"frequency responses: worst relative error "
                       f"{self.response_error.max():.3g}, target {o.frf_target:g}")
        if self.static_error >= o.static_target:
            out.append(f"static gain: relative error {self.static_error:.3g} with static "
                       f"correction, target {o.static_target:g}")
        if self.threshold_error >= o.threshold_target:
            out.append(f"stability threshold: full {self.threshold_full}, reduced "
                       f"{self.threshold_reduced} rad/s, relative difference "
                       f"{self.threshold_error:.3g}, target {o.threshold_target:g}")
        return tuple(out)


def pair_errors(full: np.ndarray, reduced: np.ndarray,
                negligible: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Worst error of each input-output pair relative to the pair's peak magnitude.

    Parameters
    ----------
    full, reduced : ndarray, shape (n_freq, p, m)
    negligible : float
        Pairs whose peak is below ``negligible`` times their output's largest peak are
        structurally zero; they are measured relative to that floor.

    Returns
    -------
    error : ndarray, shape (p, m)
    is_negligible : ndarray of bool, shape (p, m)
    """
    peak = np.abs(full).max(axis=0)
    floor = negligible * peak.max(axis=1, keepdims=True)
    diff = np.abs(reduced - full).max(axis=0)
    ref = np.maximum(peak, floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        error = np.where(ref > 0, diff / ref, np.where(diff > 0, np.inf, 0.0))
    return error, peak < floor


def gain_error(full: np.ndarray, reduced: np.ndarray) -> float:
    """Worst static-gain error, each output relative to its largest gain over the inputs
    (``max_ij |dG_ij| / max_j |G_ij|``); an output that no input moves counts 0 if the
    reduced model agrees."""
    scale = np.abs(full).max(axis=1)
    diff = np.abs(reduced - full).max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        error = np.where(scale > 0, diff / scale, np.where(diff > 0, np.inf, 0.0))
    return float(error.max())


def compare_modes(full: np.ndarray, kinds, reduced: np.ndarray, speed: float, band: float,
                  decay_floor: float) -> list[ModeError]:
    """Each elastic full-model eigenvalue (upper half plane, under ``band`` [Hz]) against
    its reduced eigenvalue, matched one to one (:func:`wheelset.fe.eigen.match_eigenvalues`):
    no reduced eigenvalue stands for two full ones.  A full mode left without a reduced
    one (the reduced model has fewer) gets ``reduced = nan`` and infinite errors."""
    candidates = reduced[reduced.imag >= 0]
    compared = [(lam, kind) for lam, kind in zip(full, kinds)
                if kind != "rigid" and abs(lam) / (2 * np.pi) < band]
    match = match_eigenvalues(np.array([lam for lam, _ in compared]), candidates)
    out = []
    for (lam, kind), j in zip(compared, match):
        checked = abs(lam) / (2 * np.pi) < band / 2
        if j < 0:
            out.append(ModeError(speed=speed, kind=kind, full=complex(lam),
                                 reduced=complex(math.nan, math.nan),
                                 frequency_error=math.inf, decay_error=math.inf,
                                 decay_error_raw=math.inf, checked=checked))
            continue
        near = candidates[j]
        d = near - lam
        freq_err = abs(d.imag) / abs(lam.imag) if lam.imag > 0 else abs(d) / abs(lam)
        out.append(ModeError(
            speed=speed, kind=kind, full=complex(lam), reduced=complex(near),
            frequency_error=float(freq_err),
            decay_error=float(abs(d.real) / max(abs(lam.real), decay_floor * abs(lam))),
            decay_error_raw=float(abs(d.real) / abs(lam.real)) if lam.real else math.inf,
            checked=checked))
    return out


@limited_blas
def truncation_error(reduction: Reduction, options: ReportOptions = ReportOptions(),
                     progress: bool = False) -> ErrorReport:
    """Measure the reduced model against the full FE model (the issue's four targets).

    Raises
    ------
    ReductionError
        For fewer than 5 report speeds.
    """
    if options.speeds < 5:
        raise ReductionError(f"speeds: the report needs at least 5 speeds, {options.speeds} "
                             "requested")
    model, basis, reduced = reduction.model, reduction.basis, reduction.reduced
    band = basis.fmax if math.isfinite(basis.fmax) else basis.frequencies_hz[basis.n_modes - 1]
    speeds = np.linspace(0.0, model.speed_max, options.speeds)
    spec = damping_spec(model)
    count = basis.n_modes + basis.all_rigid.shape[1] + 4
    # With free supports the rigid-body mobility is infinite at rest: start above it.
    lowest = band / (2 * options.frequencies) if basis.n_carried else 0.0
    rows, eig_rows, grids, h_full, h_red, errors, zero = [], [], [], [], [], [], []
    for speed in bar(speeds, desc="report speeds", unit="speed", enabled=progress):
        m = modes(system_at(reduction.matrices, speed, spec), count, options.eigen)
        compared = compare_modes(m.eigenvalues, m.kinds, reduced.elastic_eigenvalues(speed),
                                 speed, band, options.decay_floor)
        rows += compared
        eig_rows.append([c.full for c in compared])
        resonances = [c.full.imag / (2 * np.pi) for c in compared if c.checked]
        grid = np.unique(np.concatenate([np.linspace(lowest, band / 2, options.frequencies),
                                         resonances]))
        grids.append(grid)
        h_full.append(full_frequency_response(reduction, speed, grid))
        h_red.append(reduced.frequency_response(speed, grid))
        e, z = pair_errors(h_full[-1], h_red[-1], options.negligible_pair)
        errors.append(e)
        zero.append(z)
    width = max(len(r) for r in eig_rows)
    full_eigs = np.full((len(speeds), width), np.nan + 1j * np.nan)
    for i, r in enumerate(eig_rows):
        full_eigs[i, :len(r)] = r

    static_full = full_static_gain(reduction)
    other = replace(basis_options(reduction), static_correction=not basis_options(
        reduction).static_correction)
    other_reduction = reduce_model(model, other, reduction.matrices)
    static_errors = {red.reduced.metadata["n_static"] > 0:
                     gain_error(static_full, reduced_static_gain(red))
                     for red in (reduction, other_reduction)}

    supports = "free" if basis.n_carried else "ground"
    if supports == "free":
        # A free spinning body under material damping: its forward nutation whirls below
        # the spin speed and grows from any speed above zero (at 2e-7 1/s at 1 rad/s for
        # the default wheelset), so a threshold is 0+ and its computed value is the
        # resolution of a near-zero eigenvalue.  The growth rates themselves are compared
        # with the modes.  Stability is a question for the coupled vehicle.
        threshold_full = threshold_reduced = None
        resolution = math.nan
    else:
        scan_full = full_stability_scan(reduction, model.speed_max, options.threshold_scan,
                                        options.eigen)
        scan_reduced = reduced_stability_scan(reduced, model.speed_max,
                                              options.threshold_scan, progress)
        threshold_full = None if scan_full is None else scan_full.threshold
        threshold_reduced = scan_reduced.threshold
        resolution = max(scan_reduced.resolution, scan_reduced.resolution
                         if scan_full is None else scan_full.resolution)
    return ErrorReport(
        speeds=speeds, band=float(band), modes=tuple(rows), full_eigenvalues=full_eigs,
        frequencies_hz=tuple(grids), response_full=tuple(h_full),
        response_reduced=tuple(h_red), response_error=np.array(errors),
        negligible=np.array(zero), static_error=static_errors[True],
        static_error_without=static_errors[False], threshold_full=threshold_full,
        threshold_reduced=threshold_reduced, threshold_resolution=resolution,
        options=options, supports=supports)


def basis_options(reduction: Reduction) -> ReductionOptions:
    """The options a reduction was built with (from its metadata)."""
    return ReductionOptions(**reduction.reduced.metadata["reduction_options"])


def finish(reduction: Reduction, report: ErrorReport) -> ReducedModel:
    """The reduced model with the report's results: stability threshold (nan if none),
    report speeds and the full model's eigenvalues there."""
    threshold = report.threshold_reduced
    return replace(reduction.reduced, report_speeds=report.speeds,
                   full_eigenvalues=report.full_eigenvalues,
                   stability_threshold=math.nan if threshold is None else threshold)
