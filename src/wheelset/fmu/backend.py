"""The choice of backend of the wheelset FMU: ``"native"`` (:mod:`wheelset.fmu.native`:
C, no Python at run time) or ``"pythonfmu"`` (:mod:`wheelset.fmu.pythonfmu_backend`: the
Python slave)."""

from __future__ import annotations

from pathlib import Path

from ..reduction.statespace import ReducedModel
from .native import NativeOptions, build_native_fmu
from .options import FmuOptions, TableCheck, checked_table, default_step
from .pythonfmu_backend import build_fmu

BACKENDS = ("native", "pythonfmu")


def build(reduced: ReducedModel, target: str | Path, description: str = "",
          options: FmuOptions = FmuOptions(), backend: str = "native",
          fmi_version: int = 2) -> TableCheck:
    """Build the FMU of ``reduced`` at ``target`` with ``backend`` (``"native"``: C,
    no Python at run time, FMI 2.0 or 3.0; ``"pythonfmu"``: the Python slave, FMI 2.0);
    the build-time check of the speed table it ships."""
    if backend == "native":
        return build_native_fmu(reduced, target, description, options,
                                NativeOptions(fmi_version=fmi_version))[1]
    if fmi_version != 2:
        raise ValueError(f"the {backend} backend builds FMI 2.0 FMUs only, not FMI "
                         f"{fmi_version}: build FMI 3.0 with the native backend")
    if backend == "pythonfmu":
        check = checked_table(reduced, default_step(reduced, options.samples_per_period))
        build_fmu(reduced, target, description, options, check)
        return check
    raise ValueError(f"backend: expected one of {BACKENDS}, found {backend!r}")
