"""The parts of the model description both backends write: the SI base units of every
unit, the description and unit of every variable, the outputs' direct dependencies, the
``DefaultExperiment``, the admitted range of ``omega`` and the children in the FMI 2.0
schema's order.

pythonfmu writes neither units nor dependencies; the pythonfmu backend finishes its
model description with these (:func:`wheelset.fmu.pythonfmu_backend.finish_model_description`),
the native backend writes its own from them (:func:`wheelset.fmu.native.build.model_description`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..exceptions import FmuBuildError
from ..reduction.statespace import ReducedModel
from .options import EXPERIMENT_STEPS, FmuOptions, speed_limit

#: SI base-unit exponents of every unit the FMU uses (FMI 2.0 ``BaseUnit`` attributes).
BASE_UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
}
_AXES = {"x": "track x (longitudinal, direction of travel)",
         "y": "track y (lateral, towards the left wheel)",
         "z": "track z (vertical, up)"}
#: Child order of ``fmiModelDescription`` in the FMI 2.0 schema.
_SCHEMA_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
                 "LogCategories", "DefaultExperiment", "VendorAnnotations",
                 "ModelVariables", "ModelStructure")


def default_experiment(step: float, steps: int = EXPERIMENT_STEPS,
                       tolerance: float | None = None) -> dict[str, str]:
    """The attributes of a model description's ``DefaultExperiment``: ``stepSize`` the
    FMU's step [s], ``stopTime`` ``steps`` of them.

    A host that takes its communication step from the default experiment keeps it only
    if the run has no more steps than it allows itself output points: fmpy, given a
    ``stopTime`` of 10000 steps, doubles the step four times and makes the FMU fit a
    speed table for a step it was not built for.

    Examples
    --------
    >>> default_experiment(1e-4, tolerance=1e-7)
    {'startTime': '0.0', 'stopTime': '0.1', 'stepSize': '0.0001', 'tolerance': '1e-07'}
    """
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"default experiment: expected a positive finite step [s], "
                         f"found {step!r}")
    attributes = dict(startTime="0.0", stopTime=repr(float(steps * step)),
                      stepSize=repr(float(step)))
    if tolerance is not None:
        attributes["tolerance"] = repr(float(tolerance))
    return attributes


def omega_bounds(reduced: ReducedModel, options: FmuOptions = FmuOptions()) -> dict[str, str]:
    """``min`` and ``max`` of the ``omega`` variable: the admitted range [rad/s] (a model
    with terms in ``1/omega`` admits its speed range alone)."""
    if reduced.has_inverse_terms:
        low, high = reduced.speed_range
        return {"min": repr(low), "max": repr(high)}
    limit = speed_limit(reduced, options)
    return {"min": repr(-limit), "max": repr(limit)}


def port_description(name: str) -> str:
    """A sentence for a port of :mod:`wheelset.fe.ports` from its name."""
    kind, rest = name.split("_", 1)
    if kind in ("F", "M", "T") and rest.startswith("rail_"):  # a contact inside
        load = {"F": "contact force", "M": "contact moment", "T": "contact torque"}[kind]
        if kind == "T":
            return (f"{load} on {rest[5:]} about the axle from its rolling contact inside "
                    "the FMU")
        where, axis = rest[5:].rsplit("_", 1)
        return f"{load} on {where} from its contact inside the FMU, {_AXES[axis]}"
    if kind == "phi" and rest.startswith("rate_"):
        return f"elastic torsion rate of {rest[5:]} about the axle"
    if kind == "phi":
        return (f"elastic torsion angle of {rest} about the axle, from the inertia-weighted "
                "mean rotation of the wheelset")
    if kind == "T":
        return (f"torque on {rest} about the axle x axis (drive or brake), positive in the "
                "sense of positive omega")
    for angle, about in (("theta", "the track x axis (tilt)"),
                         ("psi", "the track z axis (yaw)")):
        if kind == angle and rest.startswith("rate_"):
            return f"rotation rate of {rest[5:]} about {about}"
        if kind == angle:
            return f"rotation of {rest} about {about}"
    where, axis = rest.rsplit("_", 1)
    if kind == "M":
        return f"moment on {where} about {_AXES[axis]}"
    if kind == "F" and where.endswith("wheel"):
        return f"contact force on {where} at its contact point, {_AXES[axis]}"
    if kind == "F":
        return f"force of the axle on the axle box through {where}, {_AXES[axis]}"
    point = "contact point" if where.endswith("wheel") else "journal"
    if kind == "v":
        return f"elastic velocity of the {where} {point}, {_AXES[axis]}"
    return f"elastic displacement of the {where} {point}, {_AXES[axis]}"


def port_entries(names, units) -> list[dict[str, str]]:
    """``name``, ``unit`` and ``description`` of each port of ``names`` with ``units``."""
    return [dict(name=n, unit=u, description=port_description(n))
            for n, u in zip(names, units)]


def variable_info(reduced: ReducedModel) -> dict[str, dict[str, str]]:
    """``{name: {"unit", "description"}}`` of every FMU variable."""
    info = {"omega": dict(unit="rad/s", description="spin speed of the axle (scheduling "
                                                    "input of A(omega))")}
    for port in (port_entries(reduced.input_names, reduced.input_units)
                 + port_entries(reduced.output_names, reduced.output_units)):
        info[port["name"]] = dict(unit=port["unit"], description=port["description"])
    info["damping_mass_coefficient"] = dict(
        unit="1/s", description="a of the shaft damping a*M_s + b*K_s; changing it "
                                "re-derives the damping")
    info["damping_stiffness_coefficient"] = dict(
        unit="s", description="b of the shaft damping a*M_s + b*K_s; changing it "
                              "re-derives the damping")
    return info


def output_dependencies(reduced: ReducedModel, tolerance: float = 0.0) -> dict[str, list[str]]:
    """The inputs each output depends on directly: those with ``D != 0``.

    Through the state every output depends on every input's past, which is not a direct
    dependency; only the feedthrough ``D`` is.
    """
    scale = float(np.max(np.abs(reduced.D), initial=0.0))
    direct = np.abs(reduced.D) > tolerance * scale if scale > 0 else np.zeros(reduced.D.shape,
                                                                               bool)
    return {out: [reduced.input_names[j] for j in np.flatnonzero(direct[i])]
            for i, out in enumerate(reduced.output_names)}


def finish_tail(root: ET.Element, index: dict[str, str], units, unit_table: dict,
                experiment: dict[str, str], dependencies: dict[str, list[str]],
                dependency_kind: str) -> bytes:
    """A model description's ``UnitDefinitions``, ``DefaultExperiment`` and
    ``ModelStructure`` written anew, its children in schema order, as bytes.

    Parameters
    ----------
    root : Element
        ``fmiModelDescription``; its variables already carry their units.
    index : dict
        Variable name -> its 1-based index (as a string).
    units : iterable of str
        Units used; ``unit_table`` gives their SI base-unit exponents.
    experiment : dict
        Attributes of ``DefaultExperiment``.
    dependencies : dict
        Each output (in declaration order) -> the variables it depends on directly.
    dependency_kind : str
        ``dependenciesKind`` of every dependency.
    """
    for tag in ("UnitDefinitions", "DefaultExperiment", "ModelStructure"):
        for old in root.findall(tag):
            root.remove(old)
    unit_definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted(set(units)):
        ET.SubElement(ET.SubElement(unit_definitions, "Unit", name=unit), "BaseUnit",
                      {k: str(v) for k, v in unit_table[unit].items()})
    ET.SubElement(root, "DefaultExperiment", experiment)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for name, depends in dependencies.items():
        deps = sorted(depends, key=lambda n: int(index[n]))
        refs = " ".join(index[d] for d in deps)
        ET.SubElement(outputs, "Unknown", index=index[name], dependencies=refs,
                      dependenciesKind=" ".join(dependency_kind for _ in deps))
        ET.SubElement(initial, "Unknown", index=index[name], dependencies=refs)
    return in_schema_order(root)


def in_schema_order(root: ET.Element) -> bytes:
    """A model description's bytes, its children in the FMI 2.0 schema's order."""
    children = sorted(root, key=lambda c: _SCHEMA_ORDER.index(c.tag))
    for child in list(root):
        root.remove(child)
    root.extend(children)
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def check_model_description(fmu: str | Path, target: str | Path) -> None:
    """Check a built FMU with ``fmpy.validation.validate_fmu``.

    Raises
    ------
    FmuBuildError
        Naming ``target`` (the FMU's final path) and every problem fmpy reports.
    """
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    if problems:
        raise FmuBuildError(f"{target}: the model description does not validate:\n"
                            + "\n".join(f"  - {p}" for p in problems))
