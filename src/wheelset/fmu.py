"""Package a reduced wheelset model as an FMI 2.0 co-simulation FMU (pythonfmu), and
the parts both backends share: the model description's units, descriptions and
dependencies, the build-time check of the speed table (:func:`checked_table`) and the
choice of backend (:func:`build`; the native backend lives in :mod:`wheelset.native`).

Pipeline: :func:`reduce_for_fmu` (model file -> reduced model with its stability
threshold) -> :func:`build_fmu` (slave script with a per-model module and class name,
pythonfmu's builder with state handling, the finished model description, validation by
fmpy, atomic rename).

The FMU carries in its resources the reduced model (``.npz``), the module that reads it
(:mod:`wheelset.reduction.statespace`) and the exact zero-order-hold stepping
(:mod:`wheelset.reduction.stepping`); the slave (``fmu_src/wheelset_slave.py``) maps the FMI
variables onto them and holds no physics.

The model description is finished here, because pythonfmu writes neither units nor
dependencies: ``UnitDefinitions``, the unit and description of every variable, a
``ModelStructure`` whose outputs list their true dependencies (an output depends on a
force input directly only where the feedthrough ``D`` is non-zero), the
``InitialUnknowns`` and a ``DefaultExperiment``.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import sys
import tempfile
import traceback
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, NoReturn

import numpy as np

from .reduction import statespace, stepping
from .exceptions import FmuBuildError
from .fileio import atomic_path
from .fe.model import Model
from .reduction import ReductionOptions, reduce_model, reduced_stability_threshold
from .reduction.statespace import ReducedModel

#: Where the slave template is looked for: beside the package in a source checkout,
#: then inside an installed package (``fmu_src/`` ships as ``wheelset.slaves``).
SLAVE_TEMPLATES = (Path(__file__).resolve().parents[2] / "fmu_src" / "wheelset_slave.py",
                   Path(__file__).resolve().parent / "slaves" / "wheelset_slave.py")
MODEL_FILE = "reduced_model.npz"
_TEMPLATE_CLASS = "class WheelsetSlave(Fmi2Slave):"
_TEMPLATE_INTERFACE = 'INTERFACE = json.loads("{}")  # written by the build'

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
        The default experiment's length in default steps (:func:`default_experiment`).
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
    :func:`wheelset.reduction.truncation_error`); its stability is the coupled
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
    ``speeds`` of them evenly over ``[-speed_limit, speed_limit]``
    (:func:`wheelset.reduction.statespace.euler_step_limit_over_speeds`)."""
    limit = speed_limit(reduced, options)
    return statespace.euler_step_limit_over_speeds(reduced,
                                                   np.linspace(-limit, limit, speeds))


def omega_bounds(reduced: ReducedModel, options: FmuOptions = FmuOptions()) -> dict[str, str]:
    """``min`` and ``max`` of the ``omega`` variable: the admitted range [rad/s]."""
    limit = speed_limit(reduced, options)
    return {"min": repr(-limit), "max": repr(limit)}


def port_description(name: str) -> str:
    """A sentence for a port of :mod:`wheelset.fe.ports` from its name."""
    kind, rest = name.split("_", 1)
    if kind == "phi" and rest.startswith("rate_"):
        return f"elastic torsion rate of {rest[5:]} about the axle"
    if kind == "phi":
        return (f"elastic torsion angle of {rest} about the axle, from the inertia-weighted "
                "mean rotation of the wheelset")
    if kind == "T":
        return (f"torque on {rest} about the axle x axis (drive or brake), positive in the "
                "sense of positive omega")
    where, axis = rest.rsplit("_", 1)
    if kind == "F" and where.endswith("wheel"):
        return f"contact force on {where} at its contact point, {_AXES[axis]}"
    if kind == "F":
        return f"force of the axle on the axle box through {where}, {_AXES[axis]}"
    if kind == "v":
        return f"elastic velocity of the {where} contact point, {_AXES[axis]}"
    return f"elastic displacement of the {where} contact point, {_AXES[axis]}"


def interface(reduced: ReducedModel, description: str = "",
              options: FmuOptions = FmuOptions()) -> dict:
    """What the slave needs besides its resources: ports, parameters, limits."""
    def ports(names, units):
        return [dict(name=n, unit=u, description=port_description(n))
                for n, u in zip(names, units)]

    return dict(
        description=description or f"wheelset {reduced.metadata.get('model_name', '')}",
        inputs=ports(reduced.input_names, reduced.input_units),
        outputs=ports(reduced.output_names, reduced.output_units),
        parameters=dict(damping_mass_coefficient=reduced.damping_mass_coefficient,
                        damping_stiffness_coefficient=reduced.damping_stiffness_coefficient),
        speed_max=reduced.speed_max, speed_limit=speed_limit(reduced, options),
        feedthrough=bool(np.any(reduced.D != 0.0)), model_file=MODEL_FILE,
        modules=dict(statespace="statespace.py", stepping="stepping.py"),
        speed_table=TABLE_FILE)


def slave_template() -> Path:
    """The slave template ``fmu_src/wheelset_slave.py``."""
    for path in SLAVE_TEMPLATES:
        if path.is_file():
            return path
    raise FmuBuildError("slave template not found; looked for "
                        + ", ".join(str(p) for p in SLAVE_TEMPLATES))


def slave_source(model_name: str, data: dict) -> str:
    """The slave script of one model: the template with its class name and interface."""
    template = slave_template()
    text = template.read_text(encoding="utf-8")
    _, class_name = identifiers(model_name)
    for marker in (_TEMPLATE_CLASS, _TEMPLATE_INTERFACE):
        if text.count(marker) != 1:
            raise FmuBuildError(f"{template}: expected the line {marker!r} once")
    text = text.replace(_TEMPLATE_CLASS, f"class {class_name}(Fmi2Slave):")
    return text.replace(_TEMPLATE_INTERFACE,
                        f"INTERFACE = json.loads({json.dumps(data, sort_keys=True)!r})")


def variable_info(reduced: ReducedModel) -> dict[str, dict[str, str]]:
    """``{name: {"unit", "description"}}`` of every FMU variable."""
    info = {"omega": dict(unit="rad/s", description="spin speed of the axle (scheduling "
                                                    "input of A(omega))")}
    data = interface(reduced)
    for port in data["inputs"] + data["outputs"]:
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


def finish_model_description(xml: bytes, reduced: ReducedModel, step: float,
                             options: FmuOptions = FmuOptions()) -> bytes:
    """pythonfmu's model description with units, descriptions, model structure and the
    default experiment, its children in schema order."""
    root = ET.fromstring(xml)
    variables = list(root.find("ModelVariables").findall("ScalarVariable"))
    index = {sv.get("name"): str(i + 1) for i, sv in enumerate(variables)}
    info = variable_info(reduced)
    missing = sorted(set(index) - set(info))
    if missing:
        raise FmuBuildError(f"model description: no unit or description for {missing}")
    for sv in variables:
        name = sv.get("name")
        sv.set("description", info[name]["description"])
        real = sv.find("Real")
        real.set("unit", info[name]["unit"])
        if sv.get("causality") == "output":
            real.attrib.pop("start", None)  # outputs are calculated: no start value
        if name == "omega":
            real.attrib.update(omega_bounds(reduced, options))
    return finish_tail(root, index, {v["unit"] for v in info.values()}, BASE_UNITS,
                       default_experiment(step, options.experiment_steps, options.tolerance),
                       output_dependencies(reduced, options.feedthrough_tolerance),
                       "constant")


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


def run_then_exit(main: Callable[[], int], failure_code: int = 1) -> NoReturn:
    """Run ``main`` and end the process with its exit code through ``os._exit`` after
    flushing the streams; an exception prints its traceback and exits ``failure_code``.
    ``SystemExit`` (argparse's usage error, ``sys.exit``) is no failure of the code: it
    exits with its own status as the interpreter would, without a traceback.

    For every process that has run a pythonfmu FMU: its wrapper library can abort during
    interpreter shutdown (heap corruption in exit-time destructors, after the work is
    done), and that must not turn a finished run into a failure.
    """
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code
        if code is None:
            code = 0
        elif not isinstance(code, int):  # sys.exit("message"): printed, status 1
            print(code, file=sys.stderr)
            code = 1
    except BaseException:
        traceback.print_exc()
        code = failure_code
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _replace_member(fmu: Path, member: str, data: bytes, target: Path) -> None:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for item in zin.infolist():
            if item.filename != member:
                z.writestr(item, zin.read(item.filename))
        z.writestr(member, data)


def build_fmu(reduced: ReducedModel, target: str | Path, description: str = "",
              options: FmuOptions = FmuOptions(), table: "TableCheck | None" = None) -> Path:
    """Build the FMU of ``reduced`` at ``target``, atomically: a failed build leaves no
    file (and an existing one untouched).

    The slave steps from the speed table at the default step (``table``, checked by
    :func:`checked_table` when not given) and fits its own for other steps.

    Raises
    ------
    FmuBuildError
        When pythonfmu fails, the speed table misses its tolerance or
        ``fmpy.validation.validate_fmu`` reports any problem.
    """
    from fmpy.validation import validate_fmu
    from pythonfmu import FmuBuilder

    name = reduced.metadata.get("model_name", "")
    module, _ = identifiers(name)
    step = default_step(reduced, options.samples_per_period)
    with tempfile.TemporaryDirectory(prefix="wheelset_fmu_") as tmp:
        work = Path(tmp)
        script = work / f"{module}.py"
        script.write_text(slave_source(name, interface(reduced, description, options)),
                          "utf-8")
        files = [statespace.save(reduced, work / MODEL_FILE)]
        table = checked_table(reduced, step) if table is None else table
        files.append(Path(stepping.save_table(table.table, work / TABLE_FILE)))
        for source in (statespace, stepping):
            files.append(Path(shutil.copy2(source.__file__, work / Path(source.__file__).name)))
        raw = work / "raw.fmu"
        try:
            FmuBuilder.build_FMU(script, dest=raw, project_files=files,
                                 canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        except Exception as exc:
            raise FmuBuildError(f"pythonfmu could not build {target}: {exc}") from exc
        with zipfile.ZipFile(raw) as z:
            xml = finish_model_description(z.read("modelDescription.xml"), reduced, step,
                                           options)
        with atomic_path(target) as tmp_fmu:
            _replace_member(raw, "modelDescription.xml", xml, tmp_fmu)
            problems = validate_fmu(str(tmp_fmu))
            if problems:
                raise FmuBuildError(f"{target}: the model description does not validate:\n"
                                    + "\n".join(f"  - {p}" for p in problems))
    return Path(target)


# --------------------------------------------------------------------------- speed tables

#: Speeds of the build-time check of a speed table, evenly over the speed range.
TABLE_GRID = 2001
TABLE_FILE = "speed_table.npz"


@dataclass(frozen=True)
class TableCheck:
    """The speed table the FMU ships and its build-time check."""

    table: stepping.SpeedTable
    worst_error: float  #: over the fine grid, relative
    speeds: int  #: grid size
    binary_error: float = math.nan  #: native: the compiled binary's steps, relative


def checked_table(reduced: ReducedModel, h: float, grid: int = TABLE_GRID,
                  tolerance: float = stepping.TABLE_TOLERANCE) -> TableCheck:
    """The lowest-degree speed table at step ``h`` [s] whose every step over a fine grid
    of ``grid`` speeds in ``[-speed_max, speed_max]`` equals the exact step
    to ``tolerance`` relative.

    Raises
    ------
    FmuBuildError
        When no degree up to the runtime's largest meets it.
    """
    A0, A1, B = reduced.A0, reduced.A1, reduced.B
    speeds = np.linspace(-reduced.speed_max, reduced.speed_max, grid)
    degree, worst = stepping.TABLE_DEGREE, float("nan")
    while degree <= stepping.TABLE_MAX_DEGREE:
        table, _ = stepping.fit_table(A0, A1, B, h, reduced.speed_max, degree, tolerance)
        if table is None:
            break
        worst = table.error(A0, A1, B, speeds)
        if worst <= tolerance:
            return TableCheck(table=table, worst_error=worst, speeds=len(speeds))
        degree = table.degree + 2
    raise FmuBuildError(f"speed table at h = {h:g} s: no Chebyshev degree up to "
                        f"{stepping.TABLE_MAX_DEGREE} gives every step over {grid} speeds to "
                        f"{tolerance:g} relative (last worst error {worst:.2e})")


# --------------------------------------------------------------------------- backends

BACKENDS = ("native", "pythonfmu")


def build(reduced: ReducedModel, target: str | Path, description: str = "",
          options: FmuOptions = FmuOptions(), backend: str = "native") -> TableCheck:
    """Build the FMU of ``reduced`` at ``target`` with ``backend`` (``"native"``: C,
    no Python at run time; ``"pythonfmu"``: the Python slave); the build-time check of
    the speed table it ships."""
    if backend == "native":
        from .native import build_native_fmu

        return build_native_fmu(reduced, target, description, options)[1]
    if backend == "pythonfmu":
        check = checked_table(reduced, default_step(reduced, options.samples_per_period))
        build_fmu(reduced, target, description, options, check)
        return check
    raise ValueError(f"backend: expected one of {BACKENDS}, found {backend!r}")
