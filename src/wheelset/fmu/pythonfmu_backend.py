"""The pythonfmu backend: package a reduced wheelset model as an FMI 2.0 co-simulation
FMU whose slave is Python.

Pipeline: :func:`~wheelset.fmu.options.reduce_for_fmu` (model file -> reduced model
with its stability threshold) -> :func:`build_fmu` (slave script with a per-model module
and class name, pythonfmu's builder with state handling, the finished model description,
validation by fmpy, atomic rename).

The FMU carries in its resources the reduced model (``.npz``), the module that reads it
(:mod:`wheelset.reduction.statespace`) and the exact zero-order-hold stepping
(:mod:`wheelset.reduction.stepping`); the slave (``fmu_src/wheelset_slave.py``) maps the
FMI variables onto them and holds no physics.

The model description is finished here (:mod:`wheelset.fmu.description`), because
pythonfmu writes neither units nor dependencies: ``UnitDefinitions``, the unit and
description of every variable, a ``ModelStructure`` whose outputs list their true
dependencies (an output depends on a force input directly only where the feedthrough
``D`` is non-zero), the ``InitialUnknowns`` and a ``DefaultExperiment``.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from ..commandline import run_then_exit  # noqa: F401  (the FMU package's too)
from ..exceptions import FmuBuildError
from ..fileio import atomic_path
from ..reduction import statespace, stepping
from ..reduction.statespace import ReducedModel
from ..threads import limited_blas
from .description import (BASE_UNITS, check_model_description, default_experiment,
                          finish_tail, omega_bounds, output_dependencies, port_entries,
                          variable_info)
from .options import (FmuOptions, TableCheck, checked_table, default_step, identifiers,
                      speed_limit)

#: Where the slave template is looked for: beside the package in a source checkout,
#: then inside an installed package (``fmu_src/`` ships as ``wheelset.slaves``).
SLAVE_TEMPLATES = (Path(__file__).resolve().parents[3] / "fmu_src" / "wheelset_slave.py",
                   Path(__file__).resolve().parents[1] / "slaves" / "wheelset_slave.py")
MODEL_FILE = "reduced_model.npz"
TABLE_FILE = "speed_table.npz"
_TEMPLATE_CLASS = "class WheelsetSlave(Fmi2Slave):"
_TEMPLATE_INTERFACE = 'INTERFACE = json.loads("{}")  # written by the build'


def interface(reduced: ReducedModel, description: str = "",
              options: FmuOptions = FmuOptions()) -> dict:
    """What the slave needs besides its resources: ports, parameters, limits."""
    return dict(
        description=description or f"wheelset {reduced.metadata.get('model_name', '')}",
        inputs=port_entries(reduced.input_names, reduced.input_units),
        outputs=port_entries(reduced.output_names, reduced.output_units),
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


def replace_member(fmu: Path, member: str, data: bytes, target: Path) -> None:
    """Write ``fmu`` to ``target`` with its ``member`` replaced by ``data``."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for item in zin.infolist():
            if item.filename != member:
                z.writestr(item, zin.read(item.filename))
        z.writestr(member, data)


@limited_blas
def build_fmu(reduced: ReducedModel, target: str | Path, description: str = "",
              options: FmuOptions = FmuOptions(), table: "TableCheck | None" = None) -> Path:
    """Build the FMU of ``reduced`` at ``target``, atomically: a failed build leaves no
    file (and an existing one untouched).

    The slave steps from the speed table at the default step (``table``, checked by
    :func:`~.checked_table` when not given) and fits its own for other steps.

    Raises
    ------
    FmuBuildError
        When pythonfmu fails, the speed table misses its tolerance or
        ``fmpy.validation.validate_fmu`` reports any problem.
    """
    from pythonfmu import FmuBuilder

    if reduced.input_ramps() is not None:
        raise FmuBuildError("the pythonfmu backend holds every input over a step; this "
                            "model has inputs that ramp with their rates (a contact "
                            "inside): build it with the native backend")
    if reduced.has_inverse_terms:
        raise FmuBuildError("the pythonfmu backend steps A0 + omega A1; this model has "
                            "terms in 1/omega (a rolling contact inside): build it with "
                            "the native backend")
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
            replace_member(raw, "modelDescription.xml", xml, tmp_fmu)
            check_model_description(tmp_fmu, target)
    return Path(target)
