"""Sensitivities of a study's quantities to its parameters.

Each quantity ``y`` is fitted over the successful variants (where it is finite) by least
squares as a linear function of the numeric parameters, ``y ~ c + sum_j b_j x_j``:

- the standardised regression coefficient ``SRC_j = b_j std(x_j) / std(y)``: the share
  of the spread of ``y`` that the spread of ``x_j`` explains, signed (for independent
  parameters ``sum SRC_j^2 = R^2``);
- the elasticity ``E_j = b_j mean(x_j) / mean(y)``: the relative change of ``y`` per
  relative change of ``x_j`` at the mean, unit-free (``y ~ x^0.5`` gives 0.5 over a
  narrow range);
- ``R^2`` of the fit: how far a linear model describes ``y`` at all.

A positive parameter spanning more than a decade is fitted on its logarithm
(:data:`LOG_SPAN`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


#: A positive parameter spanning more than this ratio (max/min) is fitted on its
#: logarithm: a log-spaced stiffness grid is not a straight line's domain.
LOG_SPAN = 10.0


@dataclass(frozen=True)
class Sensitivity:
    """Linear sensitivities of one quantity (see the module docstring).

    For a parameter fitted on its logarithm (``log_scaled``) ``SRC`` is that of
    ``log x`` and the elasticity is ``d ln y / d ln x`` at the mean.
    """

    quantity: str
    parameters: tuple[str, ...]
    log_scaled: tuple[bool, ...]
    src: np.ndarray  #: standardised regression coefficient of each parameter
    elasticity: np.ndarray  #: relative change of y per relative change of x_j, at the mean
    r2: float  #: coefficient of determination of the fit
    samples: int  #: variants used


def sensitivities(columns: dict[str, np.ndarray], parameters, quantities) -> tuple[
        Sensitivity, ...]:
    """Sensitivities of every quantity to every numeric, non-constant parameter.

    Parameters
    ----------
    columns : dict
        Column name -> values over the variants (the result table's, successful rows).
    parameters, quantities : sequence of str
        Column names.

    The parameters are standardised before the least-squares fit (their scales differ
    by twenty orders of magnitude).  Quantities with fewer finite values than
    parameters plus two, or constant ones, are left out.
    """
    names = [p for p in parameters if np.issubdtype(np.asarray(columns[p]).dtype, np.number)
             and np.ptp(np.asarray(columns[p], float)) > 0]
    if not names:
        return ()
    raw = np.column_stack([np.asarray(columns[p], float) for p in names])
    logs = np.array([bool(np.all(c > 0) and c.max() / c.min() > LOG_SPAN) for c in raw.T])
    X = np.where(logs, np.log(np.where(logs, raw, 1.0)), raw)
    out = []
    for q in quantities:
        y = np.asarray(columns[q], float)
        ok = np.isfinite(y)
        if ok.sum() < len(names) + 2 or np.ptp(y[ok]) == 0:
            continue
        x, yy = X[ok], y[ok]
        if np.any(np.ptp(raw[ok], axis=0) == 0):  # a parameter constant where y is finite
            continue
        mean, std = x.mean(axis=0), x.std(axis=0)
        z = (x - mean) / std
        design = np.column_stack([np.ones(len(yy)), z])
        coef, *_ = np.linalg.lstsq(design, yy, rcond=None)
        slope = coef[1:] / std  # dy/dx (or dy/d ln x)
        fit = design @ coef
        r2 = 1.0 - np.sum((yy - fit) ** 2) / np.sum((yy - yy.mean()) ** 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            elasticity = np.where(logs, slope, slope * raw[ok].mean(axis=0)) / yy.mean()
        out.append(Sensitivity(
            quantity=q, parameters=tuple(names), log_scaled=tuple(bool(v) for v in logs),
            src=coef[1:] / yy.std(), elasticity=elasticity, r2=float(r2),
            samples=int(ok.sum())))
    return tuple(out)


def markdown(found: tuple[Sensitivity, ...], units: dict[str, str]) -> str:
    """The sensitivity table: one row a quantity, SRC and elasticity a parameter."""
    if not found:
        return "No quantity varies over enough successful variants for a sensitivity.\n"
    s0 = found[0]
    names = [f"log {p}" if log else p for p, log in zip(s0.parameters, s0.log_scaled)]
    head = ["quantity", "unit", "R^2", "n"] + [f"SRC {p}" for p in names] \
        + [f"E {p}" for p in s0.parameters]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in found:
        cells = [s.quantity, units.get(s.quantity, ""), f"{s.r2:.4f}", str(s.samples)]
        cells += [f"{v:+.3f}" for v in s.src] + [f"{v:+.4g}" for v in s.elasticity]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
