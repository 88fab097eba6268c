"""A validated study (:class:`~.Study`): its parameters and quantities, and its variants
(:meth:`~.Study.variants`): the full-factorial product of the listed and gridded
parameters, each combined with every sample of the distributed ones (Latin hypercube or
plain random, with a seed), each variant identified by the hash of its model data.
Build a study from its file with :func:`~.load_study`."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .evaluate import Quantities
from .expressions import Expression
from .keypaths import locate

#: Model-file tables that do not change the assembled matrices (see
#: :func:`structure_hash`).
MATRIX_FREE_TABLES = ("name", "description", "damping", "speed")


class StudyError(ValueError):
    """A study file is invalid.  ``problems`` holds every problem, each with its key path."""

    def __init__(self, message: str, problems: tuple[str, ...] = ()):
        super().__init__(message)
        self.problems = problems


@dataclass(frozen=True)
class Parameter:
    """One parameter of a study.

    Attributes
    ----------
    name : str
        Column name of the results (the key path of a single-path parameter).
    targets : tuple of (str, Expression)
        Key paths set by the parameter and the expression of each.
    values : tuple or None
        Listed or gridded values (numbers, or strings for a string entry).
    distribution : tuple or None
        ``(kind, a, b)``: ``("uniform", low, high)``, ``("normal", mean, std)``,
        ``("loguniform", low, high)``.
    unit : str
    """

    name: str
    targets: tuple[tuple[str, Expression | None], ...]
    values: tuple | None = None
    distribution: tuple[str, float, float] | None = None
    unit: str = ""  #: for tables and figures

    @property
    def is_numeric(self) -> bool:
        return self.values is None or all(isinstance(v, float) for v in self.values)


@dataclass(frozen=True)
class Variant:
    """One wheelset of a study: its parameter values and its model-file data."""

    index: int
    parameters: dict  #: name -> value
    data: dict  #: the model file's dictionary with the parameters applied
    hash: str  #: :func:`model_hash` of ``data``
    structure: str  #: :func:`structure_hash` of ``data``


@dataclass(frozen=True)
class Study:
    """A validated study.  Build it with :func:`~.load_study` or :func:`~.parse_study`."""

    name: str
    description: str
    source: str
    base_data: dict
    parameters: tuple[Parameter, ...]
    quantities: Quantities
    sampling: tuple[str, int, int] | None = None  #: (method, count, seed)

    def variants(self) -> tuple[Variant, ...]:
        """Every variant, in design order (listed values nested as written: the last
        parameter varies fastest, each sample after the grid point it belongs to).
        Parameter values that give identical model data are one variant."""
        return design(self)


def canonical(data: Any) -> Any:
    """Model data with integers as floats (``2`` and ``2.0`` are the same model)."""
    if isinstance(data, dict):
        return {k: canonical(v) for k, v in data.items()}
    if isinstance(data, list):
        return [canonical(v) for v in data]
    if isinstance(data, int) and not isinstance(data, bool):
        return float(data)
    return data


def model_hash(data: dict) -> str:
    """SHA-256 of a variant's model data in canonical JSON (sorted keys, floats in their
    round-trip ``repr``): the variant's identity."""
    text = json.dumps(canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def structure_hash(data: dict) -> str:
    """:func:`model_hash` of the entries that the assembled matrices depend on: all but
    :data:`MATRIX_FREE_TABLES` (damping enters only at :func:`wheelset.fe.assembly.system_at`,
    the speed range only the analyses).  Variants with equal structure hashes share one
    assembly."""
    return model_hash({k: v for k, v in data.items() if k not in MATRIX_FREE_TABLES})


# --------------------------------------------------------------------------- the design

def samples(method: str, count: int, seed: int, distributions) -> np.ndarray:
    """``(count, len(distributions))`` samples: Latin hypercube (``scipy.stats.qmc``) or
    plain random (``numpy.random.default_rng``) in the unit cube, mapped through each
    distribution's inverse CDF."""
    from scipy.stats import norm, qmc

    d = len(distributions)
    if method == "lhs":
        # ``seed`` is the keyword of every scipy the project admits (1.15 added ``rng``
        # as its new name); given a Generator, both use it as it is.
        unit = qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed)).random(count)
    else:
        unit = np.random.default_rng(seed).random((count, d))
    out = np.empty_like(unit)
    for j, (kind, a, b) in enumerate(distributions):
        u = unit[:, j]
        if kind == "uniform":
            out[:, j] = a + u * (b - a)
        elif kind == "loguniform":
            out[:, j] = np.exp(np.log(a) + u * (np.log(b) - np.log(a)))
        else:
            out[:, j] = norm.ppf(u, loc=a, scale=b)
    return out


def apply(base: dict, parameter: Parameter, value) -> None:
    """Set ``parameter``'s key paths in ``base`` (in place) for one value.

    An expression that cannot be evaluated there (``log`` of a negative number, an
    overflow) sets nan, which the variant's model validation then reports.
    """
    for path, expression in parameter.targets:
        table, key = locate(base, path)
        if expression is None:
            table[key] = value
        else:
            try:
                table[key] = expression.evaluate({parameter.name: value,
                                                  "base": table.get(key, math.nan)})
            except (ArithmeticError, ValueError):  # log(-1), overflow: an invalid variant
                table[key] = math.nan


def design(study: Study) -> tuple[Variant, ...]:
    """The variants of :meth:`Study.variants`."""
    listed = [x for x in study.parameters if x.values is not None]
    drawn = [x for x in study.parameters if x.distribution is not None]
    if drawn:
        method, count, seed = study.sampling
        sampled = samples(method, count, seed, [x.distribution for x in drawn])
    else:
        sampled = np.zeros((1, 0))
    out, seen = [], set()
    for combination in itertools.product(*(x.values for x in listed)):
        for row in sampled:
            values = dict(zip((x.name for x in listed), combination))
            values.update({x.name: float(v) for x, v in zip(drawn, row)})
            data = copy.deepcopy(study.base_data)
            for parameter in study.parameters:  # in file order: later ones see earlier
                apply(data, parameter, values[parameter.name])
            h = model_hash(data)
            if h in seen:
                continue
            seen.add(h)
            ordered = {x.name: values[x.name] for x in study.parameters}
            out.append(Variant(index=len(out), parameters=ordered, data=data, hash=h,
                               structure=structure_hash(data)))
    return tuple(out)
