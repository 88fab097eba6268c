"""The quantities of one variant: what a study computes for each wheelset.

- Frequency [Hz] and damping coefficient ``D`` of named Campbell branches at given
  speeds: ``forward1`` is the lowest forward-whirl branch of the tracked Campbell
  diagram (:func:`wheelset.fe.campbell.sweep`, branches ordered by ``|lambda|`` at rest,
  kinds from the highest speed), ``torsional1`` the lowest torsional one.  The given
  speeds are points of the sweep, so these are eigenvalues there, not interpolations.
- Critical speeds [rad/s]: the lowest crossing of each named whirl branch with the
  1x line, and the lowest of every tracked whirl branch
  (:func:`wheelset.fe.campbell.critical_speeds`; linear interpolation between sweep
  points, an error of the order of the branch's curvature times the squared speed step).
- The stability threshold [rad/s] (:func:`wheelset.fe.campbell.threshold_scan`); nan
  where every mode is stable up to ``speed.max`` (or the model has no damping).
- Optionally a time-domain quantity: the peak of chosen outputs after a rectangular
  force pulse on one input, at a held speed.  It is computed from the variant's reduced
  model (:func:`~.reduce_model`, default options) stepped with the
  exact zero-order-hold step of :mod:`wheelset.reduction.stepping`, which is what the variant's
  FMU would step; no FMU is built (packaging and validating one per variant takes
  seconds and adds nothing to the numbers).  The peak is over the step samples.

A failure of the variant itself (the parameters make the model invalid, a solver does
not converge, a named branch is not among the tracked ones) is one of
:data:`VARIANT_FAILURES`: the sweep records it with its message.  Anything else is a
defect and stops the sweep.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from ..fe.assembly import Matrices, assemble, damping_spec
from ..exceptions import EigenSolverError, FrameError, ModelError, ReductionError
from ..fe.model import Model, parse_model
from ..threads import blas_threads

BRANCH_KINDS = ("forward", "backward", "torsional", "axial")


class VariantError(ValueError):
    """A quantity that a variant cannot give (a named branch it does not have)."""


#: Exceptions that make a variant fail, recorded with their message.
VARIANT_FAILURES = (ModelError, EigenSolverError, FrameError, ReductionError, VariantError,
                    np.linalg.LinAlgError, ArithmeticError, spla.ArpackError)


@dataclass(frozen=True)
class Pulse:
    """A rectangular pulse on one input and the outputs whose peaks are wanted.

    Attributes
    ----------
    input : str
        Input port (:mod:`wheelset.fe.ports`), e.g. ``F_left_wheel_z``.
    amplitude : float
        [N] (a force) or [N m] (a torque).
    duration : float
        Length of the pulse [s], a whole number of steps.
    outputs : tuple of str
        Output ports whose peak ``max |y|`` over the response is reported.
    speed : float
        Spin speed held over the response [rad/s].
    step : float
        Sampling (zero-order-hold) step [s].
    time : float
        Length of the response [s].
    output_units : tuple of str
        Unit of each output (for tables and plots).
    """

    input: str
    amplitude: float
    duration: float
    outputs: tuple[str, ...]
    speed: float = 0.0
    step: float = 1e-4
    time: float = 0.2
    output_units: tuple[str, ...] = ()


@dataclass(frozen=True)
class Quantities:
    """What a study computes for every variant.

    Attributes
    ----------
    speeds : tuple of float
        Speeds of the branch frequencies and damping coefficients [rad/s].
    branches : tuple of str
        Named branches, ``KIND`` and a count from 1: ``forward1``, ``backward2``...
    campbell_speeds : int
        Points of the Campbell sweep over ``0..speed.max`` (the ``speeds`` are added).
    modes : int
        Branches tracked (and modes of the stability scan).
    critical_speeds, stability_threshold : bool
        Whether to compute them.
    threshold_grid : int
        Coarse grid of the stability scan (:class:`wheelset.fe.campbell.ScanOptions`).
    solver : {"arnoldi", "dense", "auto"}
        Eigen-solver (:class:`wheelset.fe.eigen.EigenOptions`).
    pulse : Pulse or None
        The time-domain quantity, if any.
    """

    speeds: tuple[float, ...] = (0.0,)
    branches: tuple[str, ...] = ("forward1", "backward1", "torsional1")
    campbell_speeds: int = 36
    modes: int = 8
    critical_speeds: bool = True
    stability_threshold: bool = True
    threshold_grid: int = 41
    solver: str = "arnoldi"
    pulse: Pulse | None = None

    def columns(self) -> dict[str, str]:
        """Result column -> unit, in table order."""
        out = {}
        for name in self.branches:
            for w in self.speeds:
                out[f"f_{name}_at_{speed_label(w)}"] = "Hz"
                out[f"D_{name}_at_{speed_label(w)}"] = "-"
        if self.critical_speeds:
            for name in self.branches:
                if branch_kind(name) in ("forward", "backward"):
                    out[f"critical_speed_{name}"] = "rad/s"
            out["critical_speed_first"] = "rad/s"
        if self.stability_threshold:
            out["stability_threshold"] = "rad/s"
        if self.pulse is not None:
            units = self.pulse.output_units or ("",) * len(self.pulse.outputs)
            for name, unit in zip(self.pulse.outputs, units):
                out[f"peak_{name}"] = unit
        return out


def speed_label(speed: float) -> str:
    """A speed [rad/s] as it appears in a column name: ``350``, ``12p5``, ``m300``."""
    return f"{speed:g}".replace("-", "m").replace(".", "p").replace("+", "")


def branch_kind(name: str) -> str:
    return name.rstrip("0123456789")


def branch_index(kinds: tuple[str, ...], name: str) -> int:
    """Column of the Campbell diagram of a named branch (``forward1``...).

    Raises
    ------
    VariantError
        When the tracked branches have fewer of that kind.
    """
    kind, count = branch_kind(name), int(name[len(branch_kind(name)):])
    found = [j for j, k in enumerate(kinds) if k == kind]
    if count > len(found):
        raise VariantError(f"branch {name}: the {len(kinds)} tracked branches have "
                           f"{len(found)} of kind {kind} ({', '.join(kinds)}); raise "
                           "quantities.modes")
    return found[count - 1]


def evaluate(model: Model, quantities: Quantities, matrices: Matrices | None = None
             ) -> dict[str, float]:
    """Every quantity of one variant, by column (:meth:`~.Quantities.columns`).

    Parameters
    ----------
    model : Model
    quantities : Quantities
    matrices : Matrices, optional
        The model's assembled matrices, when another variant of the same structure
        (differing only in damping or speed range) has them already.
    """
    from ..fe.campbell import ScanOptions, SweepOptions, critical_speeds, sweep, threshold_scan
    from ..fe.eigen import EigenOptions

    q = quantities
    matrices = assemble(model) if matrices is None else matrices
    damping = damping_spec(model)
    eigen = EigenOptions(method=q.solver)
    out: dict[str, float] = {}
    if q.branches or q.critical_speeds:
        speeds = np.unique(np.concatenate([np.linspace(0.0, model.speed_max,
                                                       q.campbell_speeds), q.speeds]))
        campbell = sweep(matrices, speeds, damping,
                         options=SweepOptions(count=q.modes, eigen=eigen))
        columns = {name: branch_index(campbell.kinds, name) for name in q.branches}
        for name, j in columns.items():
            for w in q.speeds:
                i = int(np.flatnonzero(speeds == w)[0])
                out[f"f_{name}_at_{speed_label(w)}"] = float(campbell.frequency_hz[i, j])
                out[f"D_{name}_at_{speed_label(w)}"] = float(campbell.damping_ratio[i, j])
        if q.critical_speeds:
            crossings = critical_speeds(campbell)
            for name, j in columns.items():
                if branch_kind(name) in ("forward", "backward"):
                    mine = [c.speed for c in crossings if c.branch == j]
                    out[f"critical_speed_{name}"] = min(mine, default=math.nan)
            out["critical_speed_first"] = min((c.speed for c in crossings), default=math.nan)
    if q.stability_threshold:
        scan = threshold_scan(matrices, damping, model.speed_max, q.modes, eigen,
                              ScanOptions(grid=q.threshold_grid))
        out["stability_threshold"] = (math.nan if scan is None or scan.threshold is None
                                      else float(scan.threshold))
    if q.pulse is not None:
        out.update(pulse_peaks(model, matrices, q.pulse))
    return out


def pulse_response(model: Model, matrices: Matrices, pulse: Pulse) -> np.ndarray:
    """Outputs of the reduced model after each step of a pulse response from rest,
    shape ``(steps, len(pulse.outputs))``, in the outputs' units."""
    from ..reduction import ReductionOptions, reduce_model
    from ..reduction.stepping import Stepper

    reduced = reduce_model(model, ReductionOptions(), matrices).reduced
    steps = round(pulse.time / pulse.step)
    on = round(pulse.duration / pulse.step)
    rows = [reduced.output_index(name) for name in pulse.outputs]
    u = np.zeros(reduced.n_inputs)
    u[reduced.input_index(pulse.input)] = pulse.amplitude
    zero = np.zeros_like(u)
    stepper = Stepper(reduced.A0, reduced.A1, reduced.B)
    x = np.zeros(reduced.n_states)
    out = np.empty((steps, len(rows)))
    for k in range(steps):
        x = stepper.step(x, u if k < on else zero, pulse.speed, pulse.step)
        held = u if k + 1 < on else zero  # the input at the end of the step
        out[k] = reduced.C[rows] @ x + reduced.D[rows] @ held
    return out


def pulse_peaks(model: Model, matrices: Matrices, pulse: Pulse) -> dict[str, float]:
    """``peak_OUTPUT``: ``max |y|`` over :func:`pulse_response`."""
    peaks = np.max(np.abs(pulse_response(model, matrices, pulse)), axis=0)
    return {f"peak_{name}": float(v) for name, v in zip(pulse.outputs, peaks)}


def run_variant(data: dict, quantities: Quantities, matrices: Matrices | None = None,
                source: str = "<variant>") -> dict:
    """One variant from its model data, as a result record: ``status`` (``ok``,
    ``invalid`` for a model the parameters make invalid, ``failed`` for one of
    :data:`VARIANT_FAILURES` in the analysis), ``error``, ``seconds`` of computing,
    ``shared_matrices`` (assembled once for several variants) and ``values``.

    BLAS runs on one thread (:func:`wheelset.threads.blas_threads`): the matrices are
    small, and the processes of a cluster already use every core.
    """
    start = time.perf_counter()
    record = dict(status="ok", error="", shared_matrices=matrices is not None, values={})
    with blas_threads():
        try:
            model = parse_model(data, source=source)
        except ModelError as exc:
            record.update(status="invalid", error=str(exc))
        else:
            try:
                record["values"] = evaluate(model, quantities, matrices)
            except VARIANT_FAILURES as exc:
                record.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    record["seconds"] = time.perf_counter() - start
    return record


def assemble_data(data: dict) -> Matrices | None:
    """The assembled matrices of a model given as data; None for an invalid model (its
    variants then report the problem themselves)."""
    try:
        model = parse_model(data)
    except ModelError:
        return None
    with blas_threads():
        return assemble(model)
