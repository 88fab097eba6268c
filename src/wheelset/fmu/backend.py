"""The choice of backend of the wheelset FMU: ``"native"`` (:mod:`wheelset.fmu.native`:
C, no Python at run time) or ``"pythonfmu"`` (:mod:`wheelset.fmu.pythonfmu_backend`: the
Python slave)."""

from __future__ import annotations

from pathlib import Path

from ..reduction.statespace import ReducedModel
from .native import build_native_fmu
from .options import FmuOptions, TableCheck, checked_table, default_step
from .pythonfmu_backend import build_fmu

BACKENDS = ("native", "pythonfmu")


def build(reduced: ReducedModel, target: str | Path, description: str = "",
          options: FmuOptions = FmuOptions(), backend: str = "native") -> TableCheck:
    """Build the FMU of ``reduced`` at ``target`` with ``backend`` (``"native"``: C,
    no Python at run time; ``"pythonfmu"``: the Python slave); the build-time check of
    the speed table it ships."""
    if backend == "native":
        return build_native_fmu(reduced, target, description, options)[1]
    if backend == "pythonfmu":
        check = checked_table(reduced, default_step(reduced, options.samples_per_period))
        build_fmu(reduced, target, description, options, check)
        return check
    raise ValueError(f"backend: expected one of {BACKENDS}, found {backend!r}")
