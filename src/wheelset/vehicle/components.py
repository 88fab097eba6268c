"""The closed loop's component FMUs: the wheel-rail contact (a spring and damper on an
irregular rail, or the rolling contact with linear creep forces) and the primary
suspension.

Each is a pythonfmu FMU (slaves ``fmu_src/contact_slave.py``,
``fmu_src/rolling_contact_slave.py`` and ``fmu_src/suspension_slave.py``, thin)
carrying :mod:`wheelset.vehicle.track` in its resources.
:func:`build_component` packages one, finishes its model description (units, the
outputs' direct dependencies on the inputs, the default experiment), checks it with
fmpy's validation and renames it onto its target only then.

Model identifiers: ``WheelRailContact``, ``RollingContact`` and ``PrimarySuspension``,
distinct from every wheelset FMU's (``Wheelset...``).
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from . import track
from ..exceptions import FmuBuildError
from ..fileio import atomic_path
from ..fmu.description import (BASE_UNITS, check_model_description, default_experiment,
                              finish_tail)
from ..fmu.pythonfmu_backend import SLAVE_TEMPLATES, replace_member


@dataclass(frozen=True)
class Component:
    """A component FMU's kind: its slave, model identifier, units and dependencies.

    Attributes
    ----------
    slave : str
        File name of the slave in ``fmu_src/``.
    model_identifier : str
    units : dict
        Unit of every variable.
    dependencies : dict
        Output -> the inputs it depends on directly.
    parameters : type
        The :mod:`wheelset.vehicle.track` dataclass whose fields are the FMU's parameters.
    """

    slave: str
    model_identifier: str
    units: dict
    dependencies: dict
    parameters: type


def _contact_units() -> dict:
    units = {"omega": "rad/s", "d_y": "m", "d_z": "m", "v_y": "m/s", "v_z": "m/s",
             "F_y": "N", "F_z": "N", "r_y": "m", "r_z": "m", "r_rate_y": "m/s",
             "r_rate_z": "m/s", "rolling_radius": "m",
             "lateral_stiffness": "N/m", "vertical_stiffness": "N/m",
             "lateral_damping": "N.s/m", "vertical_damping": "N.s/m",
             "spectrum_vertical": "m.rad", "spectrum_lateral": "m.rad",
             "wavelength_min": "m", "wavelength_max": "m", "harmonic_vertical": "m",
             "harmonic_lateral": "m", "harmonic_wavelength": "m", "harmonic_phase": "rad",
             "pulse_vertical": "m", "pulse_lateral": "m", "pulse_duration": "s",
             "rate_chord": "s"}
    return units


def _rolling_contact_units() -> dict:
    units = {"omega": "rad/s", "v_x": "m/s", "v_y": "m/s", "d_y": "m", "d_z": "m",
             "theta": "rad", "psi": "rad", "psi_rate": "rad/s", "phi_rate": "rad/s",
             "F_x": "N", "F_y": "N", "F_z": "N", "M_x": "N.m", "M_z": "N.m", "T": "N.m",
             "rolling_radius": "m", "semi_distance": "m", "contact_offset": "m",
             "side": "1", "conicity": "1", "contact_angle": "rad",
             "longitudinal_creep": "N", "lateral_creep": "N", "spin_creep": "N.m",
             "spin_moment_creep": "N.m2", "normal_stiffness": "N/m", "axle_load": "N",
             "yaw_gravitational_stiffness": "N.m/rad"}
    return units


def _rolling_contact_dependencies() -> dict:
    """Which inputs each load of :func:`wheelset.vehicle.track.rolling_contact_force`
    reads (``omega`` wherever a creepage divides by the speed)."""
    creep = ["omega", "v_y", "psi", "psi_rate", "phi_rate"]
    return {"F_x": ["omega", "v_x", "d_y"], "F_y": [*creep, "d_y", "d_z", "theta"],
            "F_z": ["d_y", "d_z", "theta"], "M_x": ["d_y", "d_z", "theta"],
            "M_z": creep, "T": creep}


def _suspension_units() -> dict:
    units = {}
    for axis in "xyz":
        units.update({f"d_{axis}": "m", f"v_{axis}": "m/s", f"F_{axis}": "N",
                      f"stiffness_{axis}": "N/m", f"damping_{axis}": "N.s/m",
                      f"pulse_{axis}": "m"})
    units["pulse_duration"] = "s"
    units["extrapolation"] = "1"  # communication steps
    return units


CONTACT = Component(
    slave="contact_slave.py", model_identifier="WheelRailContact", units=_contact_units(),
    # The rail's rate (and so the force) moves with omega too, through the slope of a
    # profile: the default rail has none (what the structure test differentiates), and
    # every system holds omega as a parameter binding.
    dependencies={"F_y": ["d_y", "v_y"], "F_z": ["d_z", "v_z"], "r_y": [], "r_z": [],
                  "r_rate_y": [], "r_rate_z": []},
    parameters=track.ContactParameters)
ROLLING_CONTACT = Component(
    slave="rolling_contact_slave.py", model_identifier="RollingContact",
    units=_rolling_contact_units(),
    dependencies=_rolling_contact_dependencies(),
    parameters=track.RollingContactParameters)
SUSPENSION = Component(
    slave="suspension_slave.py", model_identifier="PrimarySuspension",
    units=_suspension_units(),
    dependencies={f"F_{a}": [f"d_{a}", f"v_{a}"] for a in "xyz"},
    parameters=track.SuspensionParameters)
COMPONENTS = {"contact": CONTACT, "rolling_contact": ROLLING_CONTACT,
              "suspension": SUSPENSION}

#: Units beyond the wheelset FMU's, as SI base-unit exponents.
MORE_UNITS = {"m/s": {"m": 1, "s": -1}, "N/m": {"kg": 1, "s": -2},
               "N.m2": {"kg": 1, "m": 3, "s": -2}, "N.m/rad": {"kg": 1, "m": 2, "s": -2,
                                                             "rad": -1},
               "N.s/m": {"kg": 1, "s": -1}, "m.rad": {"m": 1, "rad": 1}, "1": {}}
#: Every unit of the system's FMUs, as SI base-unit exponents (the FMUs'
#: ``UnitDefinitions``, the SSD's ``ssd:Units``).
UNIT_DEFINITIONS = {**BASE_UNITS, **MORE_UNITS}


def _slave_path(name: str) -> Path:
    for template in SLAVE_TEMPLATES:
        path = template.with_name(name)
        if path.is_file():
            return path
    raise FmuBuildError(f"component slave {name} not found beside "
                        + ", ".join(str(p.parent) for p in SLAVE_TEMPLATES))


def finish_model_description(xml: bytes, component: Component, step: float) -> bytes:
    """pythonfmu's model description with units, the outputs' direct dependencies and a
    default experiment, its children in schema order."""
    root = ET.fromstring(xml)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): str(i + 1) for i, sv in enumerate(variables)}
    reals = {sv.get("name") for sv in variables if sv.find("Real") is not None}
    missing = sorted(reals - set(component.units))
    if missing:
        raise FmuBuildError(f"{component.model_identifier}: no unit for {missing}")
    for sv in variables:
        real = sv.find("Real")
        if real is not None:
            real.set("unit", component.units[sv.get("name")])
            if sv.get("causality") == "output":
                real.attrib.pop("start", None)
    outputs = [sv.get("name") for sv in variables if sv.get("causality") == "output"]
    return finish_tail(root, index, component.units.values(), UNIT_DEFINITIONS,
                       default_experiment(step),
                       {name: component.dependencies[name] for name in outputs}, "fixed")


def build_component(kind: str, target: str | Path, step: float = 1e-5) -> Path:
    """Build the component FMU ``kind`` (``"contact"``, ``"rolling_contact"`` or
    ``"suspension"``) at
    ``target``, atomically.

    Parameters
    ----------
    kind : str
    target : str or Path
    step : float
        Step of the default experiment [s].

    Raises
    ------
    FmuBuildError
        When pythonfmu fails, the slave's parameters differ from :mod:`wheelset.vehicle.track`'s,
        or fmpy's validation reports any problem.
    """
    from pythonfmu import FmuBuilder

    if kind not in COMPONENTS:
        raise ValueError(f"component kind: expected one of {', '.join(COMPONENTS)}, "
                         f"found {kind!r}")
    component = COMPONENTS[kind]
    with tempfile.TemporaryDirectory(prefix=f"wheelset_{kind}_") as tmp:
        work = Path(tmp)
        script = Path(shutil.copy2(_slave_path(component.slave), work / component.slave))
        files = [Path(shutil.copy2(track.__file__, work / "track.py"))]
        raw = work / "raw.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=raw, project_files=files)
        except Exception as exc:
            raise FmuBuildError(f"pythonfmu could not build {target}: {exc}") from exc
        with zipfile.ZipFile(raw) as z:
            xml = z.read("modelDescription.xml")
        check_parameters(xml, component)
        xml = finish_model_description(xml, component, step)
        with atomic_path(target) as tmp_fmu:
            replace_member(raw, "modelDescription.xml", xml, tmp_fmu)
            check_model_description(tmp_fmu, target)
    return Path(target)


def check_parameters(xml: bytes, component: Component) -> None:
    """The slave's parameters and their start values must be the fields and defaults
    of its :mod:`wheelset.vehicle.track` dataclass (one definition of each default)."""
    root = ET.fromstring(xml)
    found = {}
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        if sv.get("causality") == "parameter":
            value = next(iter(sv)).get("start")
            found[sv.get("name")] = float(value)
    expected = {f.name: float(f.default) for f in dataclasses.fields(component.parameters)}
    if found != expected:
        raise FmuBuildError(f"{component.slave}: parameters {found} differ from "
                            f"{component.parameters.__name__}'s {expected}")
