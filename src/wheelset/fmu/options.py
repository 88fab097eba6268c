"""The choices of an FMU build and what every backend derives from them: the slave's
and model's names, the reduced model as the FMU ships it, the default step, the speeds
the FMU admits, forward Euler's step limit, and the speed table checked at the build.

Both backends (:mod:`wheelset.fmu.pythonfmu_backend` and :mod:`wheelset.fmu.native`)
build on this module; it knows neither of them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import FmuBuildError
from ..fe.model import Model
from ..reduction import (ReductionOptions, reduce_model, reduced_stability_threshold,
                         statespace, stepping)
from ..reduction.statespace import ReducedModel
from ..threads import limited_blas

#: Output points a host is assumed to allow a run (fmpy doubles its output interval,
#: starting from the default experiment's ``stepSize``, until a run has at most 1000).
EXPERIMENT_STEPS = 1000


@dataclass(frozen=True)
class FmuOptions:
    """Choices of the FMU build.

    Attributes
    ----------
    samples_per_period : float
        The default experiment's step resolves the highest retained normal mode (the
        band ``fmax``) with this many steps per period.
    experiment_steps : int
        The default experiment's length in default steps (:func:`~.default_experiment`).
    tolerance : float
        The default experiment's relative tolerance, for a Model Exchange integrator
        (the co-simulation steps are exact).
    speed_limit_factor : float
        The FMU admits ``|omega|`` up to this times the model's ``speed_max``
        (:func:`speed_limit`); a speed beyond it is refused with an error.
    feedthrough_tolerance : float
        ``|D_ij|`` above this times ``max |D|`` counts as a direct dependency.
    """

    samples_per_period: float = 20.0
    experiment_steps: int = EXPERIMENT_STEPS
    tolerance: float = 1e-7
    speed_limit_factor: float = 2.0
    feedthrough_tolerance: float = 0.0


def identifiers(model_name: str) -> tuple[str, str]:
    """``(module, class)`` names of a model's slave, e.g. ``("wheelset_ru1sh",
    "WheelsetRu1sh")``; the class name is also the FMU's model identifier.

    Examples
    --------
    >>> identifiers("ru1sh")
    ('wheelset_ru1sh', 'WheelsetRu1sh')
    >>> identifiers("RU1-Sh new")
    ('wheelset_ru1_sh_new', 'WheelsetRu1ShNew')
    """
    words = [w for w in re.split(r"[^0-9A-Za-z]+", model_name) if w]
    if not words:
        raise ValueError(f"model name {model_name!r}: needs at least one letter or digit "
                         "to name the FMU")
    module = "wheelset_" + "_".join(w.lower() for w in words)
    return module, "Wheelset" + "".join(w[:1].upper() + w[1:].lower() for w in words)


def reduce_for_fmu(model: Model, options: ReductionOptions = ReductionOptions(),
                   progress: bool = False) -> ReducedModel:
    """The reduced model of ``model`` with its stability threshold (nan if stable up to
    ``speed.max``), as the FMU ships it.

    With free supports the threshold is nan: a free spinning wheelset's forward nutation
    grows under material damping from any speed (see
    :func:`~.truncation_error`); its stability is the coupled
    vehicle's.
    """
    reduced = reduce_model(model, options).reduced
    if reduced.rigid_coordinates:
        return replace(reduced, stability_threshold=math.nan)
    threshold = reduced_stability_threshold(reduced, model.speed_max, progress=progress)
    return replace(reduced, stability_threshold=math.nan if threshold is None else threshold)


def default_step(reduced: ReducedModel, samples_per_period: float = 20.0) -> float:
    """Default communication step [s]: ``samples_per_period`` steps per period of the
    highest retained normal mode (the reduction band ``fmax``), rounded down to 1, 2 or
    5 times a power of ten.

    The static-correction vectors add pseudo-modes far above the band (strongly
    overdamped by stiffness-proportional damping); the exact zero-order-hold step needs
    no resolution of them to stay exact and stable.
    """
    band = float(reduced.metadata.get("fmax_hz", math.nan))
    if not math.isfinite(band) or band <= 0:
        band = float(np.max(np.abs(reduced.eigenvalues(0.0).imag))) / (2.0 * math.pi)
    h = 1.0 / (samples_per_period * band)
    decade = 10.0 ** math.floor(math.log10(h))
    return max(m for m in (1.0, 2.0, 5.0) if m * decade <= h * (1 + 1e-12)) * decade


def speed_limit(reduced: ReducedModel, options: FmuOptions = FmuOptions()) -> float:
    """The largest ``|omega|`` [rad/s] the FMU admits: ``speed_limit_factor`` times the
    model's ``speed_max``.

    Up to ``speed_max`` a step comes from the speed table, above it from a matrix
    exponential at that speed (the build checks the compiled binary's at
    ``+-speed_limit``); beyond the limit the FMU refuses the speed with an error rather
    than extrapolate the reduced model without end.
    """
    return options.speed_limit_factor * reduced.speed_max


def euler_limit(reduced: ReducedModel, options: FmuOptions = FmuOptions(),
                speeds: int = 401) -> statespace.EulerLimit:
    """Forward Euler's step limit of the FMU's Model Exchange over its admitted speeds,
    ``speeds`` of them evenly over ``[-speed_limit, speed_limit]`` (a model with terms
    in ``1/omega``: over its speed range, evenly in ``log|omega|``)
    (:func:`wheelset.reduction.statespace.euler_step_limit_over_speeds`)."""
    if reduced.has_inverse_terms:
        return statespace.euler_step_limit_over_speeds(reduced,
                                                       table_shape(reduced, 1.0).grid(speeds))
    limit = speed_limit(reduced, options)
    return statespace.euler_step_limit_over_speeds(reduced,
                                                   np.linspace(-limit, limit, speeds))


# --------------------------------------------------------------------------- speed tables

#: Speeds of the build-time check of a speed table, evenly over the speed range.
TABLE_GRID = 2001


@dataclass(frozen=True)
class TableCheck:
    """The speed table the FMU ships and its build-time check."""

    table: stepping.SpeedTable
    worst_error: float  #: over the fine grid, relative
    speeds: int  #: grid size
    binary_error: float = math.nan  #: native: the compiled binary's steps, relative
    #: What the table was held to: the target, or :data:`REFERENCE_MARGIN` times the
    #: exact step's own accuracy where that is worse (:func:`reference_accuracy`).
    tolerance: float = stepping.TABLE_TOLERANCE


#: Points of the speed range, in its table's variable ``s`` in ``[-1, 1]`` (fractions of
#: ``speed_max`` for a symmetric range), at which :func:`reference_accuracy` looks.
REFERENCE_SPEEDS = np.linspace(-1.0, 1.0, 5)
#: A table is held to this many times :func:`reference_accuracy` where that exceeds the
#: target: twice for the table's own error beside the reference's, and twice again
#: because the estimate samples 5 speeds and the check 2001 (the wheelset on its
#: contact at 2e-4 s: 5.1e-13 sampled, the check's worst 1.5e-12).
REFERENCE_MARGIN = 4.0


def reference_accuracy(reduced: ReducedModel, h: float) -> float:
    """How well the exact step at ``h`` [s] is known: the largest difference
    (:func:`~wheelset.reduction.stepping.table_error`) between scipy's exponential of
    the augmented step matrix ``M`` and the cube of its exponential of ``M / 3``, two
    roundings of the same exact step, at :data:`REFERENCE_SPEEDS`.

    Scaling and squaring loses about one more bit for every doubling of ``|M|``; with a
    contact of 1e9 N/m inside, ``|M|`` is some 1e6 at 2e-4 s and the two disagree by
    some 1e-12 (measured 8.7e-13, growing with ``h``), while a wheelset without one
    agrees to round-off.  A table cannot be checked more closely than that.
    """
    import scipy.linalg as sla

    n, N = reduced.n_states, reduced.input_ramps()
    shape = table_shape(reduced, h)
    worst = 0.0
    for s in REFERENCE_SPEEDS:
        M = stepping.augmented(reduced.A(shape.speed_at(s)), reduced.B, h, N)
        once = sla.expm(M)[:n]
        thirds = np.linalg.matrix_power(sla.expm(M / 3.0), 3)[:n]
        worst = max(worst, stepping.table_error(thirds, once, n))
    return worst


def table_shape(reduced: ReducedModel, h: float) -> stepping.SpeedTable:
    """An empty table over ``reduced``'s speed range (its ends, its variable: in
    ``log|W|`` for a model with terms in ``1/W``) at step ``h`` [s]."""
    low, high = reduced.speed_range
    if not reduced.has_inverse_terms:
        return stepping.SpeedTable(h=h, speed_max=reduced.speed_max,
                                   coefficients=np.zeros((1, 0, 0)))
    return stepping.SpeedTable(h=h, speed_max=high, coefficients=np.zeros((1, 0, 0)),
                               speed_min=low, logarithmic=True)


@limited_blas
def checked_table(reduced: ReducedModel, h: float, grid: int = TABLE_GRID,
                  tolerance: float = stepping.TABLE_TOLERANCE) -> TableCheck:
    """The lowest-degree speed table at step ``h`` [s] whose every step over a fine grid
    of ``grid`` speeds over the model's speed range (:func:`table_shape`) equals the
    exact step
    to ``tolerance`` relative, or to :data:`REFERENCE_MARGIN` times the exact step's own
    accuracy (:func:`reference_accuracy`) where that is the larger.

    Raises
    ------
    FmuBuildError
        When no degree up to the runtime's largest meets it.
    """
    A0, A1, B, N = reduced.A0, reduced.A1, reduced.B, reduced.input_ramps()
    inverse = reduced.A_inverse
    tolerance = max(tolerance, REFERENCE_MARGIN * reference_accuracy(reduced, h))
    shape = table_shape(reduced, h)
    speeds = shape.grid(grid)
    degree, worst = stepping.TABLE_DEGREE, float("nan")
    while degree <= stepping.TABLE_MAX_DEGREE:
        table, _ = stepping.fit_table(A0, A1, B, h, shape.speed_max, degree, tolerance,
                                      ramps=N, speed_min=shape.speed_min, inverse=inverse)
        if table is None:
            break
        worst = table.error(A0, A1, B, speeds, ramps=N, inverse=inverse)
        if worst <= tolerance:
            return TableCheck(table=table, worst_error=worst, speeds=len(speeds),
                              tolerance=tolerance)
        degree = table.degree + 2
    raise FmuBuildError(f"speed table at h = {h:g} s: no Chebyshev degree up to "
                        f"{stepping.TABLE_MAX_DEGREE} gives every step over {grid} speeds to "
                        f"{tolerance:g} relative (last worst error {worst:.2e})")
