"""Running the closed loop's SSP package with either master, and its time histories.

:func:`run_libcosim` and :func:`run_fmpy` run a package (:mod:`.ssp`) with libcosim's
fixed-step algorithm (``CosimExecution.from_ssp_file``) and with fmpy's SSP simulation;
both return a :class:`History`, written by :func:`write_csv`; :func:`wheelset_motion`
reads the wheelset's lateral motion and yaw from one.
"""

from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...fileio import atomic_path
from ...progress import bar
from .description import (INTEGER_KEYS, WHEELSET, SystemDescription, parameter_bindings,
                          recorded_outputs, rolling_geometry)
from .ssp import SSD

#: libcosim counts time in nanoseconds.
NANOSECONDS = 1_000_000_000


@dataclass(frozen=True, eq=False)
class History:
    """Time histories of a run.

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s], from 0 (the initial values) in communication steps.
    names : tuple of str
        ``element.variable`` of each column.
    values : ndarray, shape (N, len(names))
        SI units (those of each FMU variable).
    """

    time: np.ndarray = field(repr=False)
    names: tuple
    values: np.ndarray = field(repr=False)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; the run recorded {', '.join(self.names)}") \
                from None


def extracted(ssp: str | Path, into: str | Path) -> Path:
    """Unpack ``ssp`` into the folder ``into``; the path of its ``SystemStructure.ssd``."""
    with zipfile.ZipFile(ssp) as z:
        z.extractall(into)
    return Path(into) / SSD


def run_libcosim(ssp: str | Path, desc: SystemDescription, step: float | None = None,
                 stop_time: float | None = None, progress: bool = False) -> History:
    """Run the package with libcosim's fixed-step algorithm; the recorded outputs
    (:func:`~.recorded_outputs`) after every step (``progress``: a bar over the steps).

    The parameters are ``desc``'s (set as initial values over the package's own
    bindings), so one package runs any speed, rail or test pulse of its loop.

    Run it in a process that ends with :func:`~.run_then_exit` (pythonfmu).
    """
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    step = desc.step if step is None else step
    stop_time = desc.stop_time if stop_time is None else stop_time
    steps = int(round(stop_time / step))
    ns = int(round(step * NANOSECONDS))
    if abs(ns / NANOSECONDS - step) > 1e-12 * step:
        raise ValueError(f"step {step!r} s: libcosim counts whole nanoseconds")
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="wheelset_ssp_") as tmp:
        execution, index, refs = libcosim_execution(extracted(ssp, tmp), desc, ns)
        recorded = recorded_outputs(desc)
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        rows = []

        def sample():
            rows.append(np.concatenate([observer.last_real_values(index[e], refs[e])
                                        for e in recorded]))

        for _ in bar(range(steps), desc="libcosim", unit="step", enabled=progress,
                     mininterval=0.5):
            if not execution.step(1):
                raise RuntimeError(f"libcosim step failed at step {len(rows)}")
            sample()
        names = tuple(f"{e}.{n}" for e in recorded for n in recorded[e])
    time = step * np.arange(1, steps + 1)
    return History(time, names, np.array(rows))


def libcosim_execution(ssd: Path, desc: SystemDescription, step_ns: int):
    """``(execution, index, refs)``: libcosim's execution of the extracted package
    ``ssd`` at the step ``step_ns`` [ns] with ``desc``'s parameters set as initial
    values, each element's slave index, and the value references of each element's
    recorded outputs (:func:`~.recorded_outputs`)."""
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(str(ssd.parent), step_size=step_ns)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {}
    for element, names in recorded_outputs(desc).items():
        table = {v.name.decode(): v.reference for v in execution.slave_variables(index[element])}
        refs[element] = [table[n] for n in names]
    for element, values in parameter_bindings(desc).items():
        variables = {v.name.decode(): v.reference
                     for v in execution.slave_variables(index[element])}
        for name, value in values.items():
            if name in INTEGER_KEYS:
                execution.integer_initial_value(index[element], variables[name], int(value))
            else:
                execution.real_initial_value(index[element], variables[name], float(value))
    return execution, index, refs


def run_fmpy(ssp: str | Path, desc: SystemDescription, step: float | None = None,
             stop_time: float | None = None) -> History:
    """Run the package with ``fmpy.ssp.simulation.simulate_ssp`` (parameter bindings
    passed as its parameter set; fmpy's SSP simulation applies no bindings itself)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    step = desc.step if step is None else step
    stop_time = desc.stop_time if stop_time is None else stop_time
    pset = ParameterSet(name="bindings")
    for element, values in parameter_bindings(desc).items():
        for name, value in values.items():
            p = Parameter(name=f"{element}.{name}")
            p.type = "Integer" if name in INTEGER_KEYS else "Real"
            p.value = value
            pset.parameters.append(p)
    result = simulate_ssp(str(ssp), stop_time=stop_time, step_size=step, parameter_set=pset)
    recorded = recorded_outputs(desc)
    names = tuple(f"{e}.{n}" for e in recorded for n in recorded[e])
    # simulate_ssp records each row after its step, stamped with the step's start time,
    # and sums its time in floating point (one step too many when the sum falls short)
    steps = int(round(stop_time / step))
    values = np.column_stack([result[n] for n in names])[:steps]
    return History(step * np.arange(1, len(values) + 1), names, values)


def write_csv(history: History, target: str | Path) -> Path:
    """The history as CSV (``time`` then one column per name, SI units), atomically."""
    header = ",".join(("time",) + history.names)
    with atomic_path(target) as tmp:
        np.savetxt(tmp, np.column_stack([history.time, history.values]), delimiter=",",
                   header=header, comments="", fmt="%.17g")
    return Path(target)


#: Columns of :func:`wheelset_motion`.
LATERAL, YAW = f"{WHEELSET}.lateral", f"{WHEELSET}.yaw"


def wheelset_motion(desc: SystemDescription, history: History) -> History:
    """The wheelset's lateral displacement and yaw in a run of the rolling contact, from
    the journals' outputs: hunting is their oscillation.

    Returns
    -------
    History
        ``wheelset.lateral``: the mean of the journals' ``d_y`` [m], the axle
        centreline midway between them; ``wheelset.yaw``: ``(d_right_x - d_left_x) /
        journal_span`` [rad], the yaw of the journals' chord (about the track's z axis,
        up).

    Raises
    ------
    ValueError
        For a description without the rolling contact's geometry (two wheels, two
        journals).
    """
    if desc.contact_model != "rolling":
        raise ValueError(f"{desc.source}: contact_model {desc.contact_model!r}: the "
                         "wheelset's lateral motion and yaw are a rolling wheelset's")
    g = next(iter(rolling_geometry(desc.model).values()))
    left, right = g.left_journal, g.right_journal
    lateral = 0.5 * (history[f"{WHEELSET}.d_{left}_y"] + history[f"{WHEELSET}.d_{right}_y"])
    yaw = (history[f"{WHEELSET}.d_{right}_x"] - history[f"{WHEELSET}.d_{left}_x"]) \
        / g.journal_span
    return History(history.time, (LATERAL, YAW), np.column_stack([lateral, yaw]))
