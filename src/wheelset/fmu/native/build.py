"""Build the native FMU: generated header + the C runtime, compiled for Linux, Windows
and macOS, with a model description for Co-Simulation and Model Exchange, for FMI 2.0
(the default) or FMI 3.0.

One C model (``model.c``, ``instance.c`` and the stepping code) serves both versions;
each FMU ships it with one generic layer, ``fmi2Functions.c`` or ``fmi3Functions.c``,
and the FMI headers of its version (fmpy's copies).

Pipeline: :func:`~.checked_table` (the speed table at the default step, checked over a
fine speed grid against the exact step; the build fails when it misses the tolerance)
-> :func:`~wheelset.fmu.native.header.model_header` -> :func:`compile_binaries` (the
``ziglang`` package's ``zig cc``, one cross-compiler for every target, warnings are
errors) -> :func:`model_description` -> zip, ``fmpy`` validation, atomic rename.

The FMU carries its C sources (``sources/``, listed in the model description), so a
user can compile it for another platform.
"""

from __future__ import annotations

import datetime
import hashlib
import platform as host_platform
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ... import __version__
from ...exceptions import FmuBuildError
from ...fileio import atomic_path
from ...reduction.statespace import ReducedModel
from ...reduction.stepping import TABLE_TOLERANCE, Stepper
from ...threads import limited_blas
from ..description import (BASE_UNITS, check_model_description, default_experiment,
                           in_schema_order, omega_bounds, output_dependencies,
                           variable_info)
from ..options import (FmuOptions, TableCheck, checked_table, default_step, identifiers,
                       speed_limit, table_shape)
from .header import HeaderData, model_header, omega_start, variables

RUNTIME = Path(__file__).with_name("runtime")
#: The model's C files, the same in an FMU of either FMI version.
MODEL_SOURCES = ("instance.c", "host.c", "model.c", "stepping.c", "expm.c")
C_HEADERS = ("instance.h", "host.h", "model.h", "stepping.h", "stepping_kernels.h",
             "expm.h")
#: Each FMI version's generic layer and the standard's headers it includes.
FMI_LAYERS = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
FMI_VERSIONS = tuple(FMI_LAYERS)
#: Every C file of the runtime.
C_SOURCES = (*FMI_LAYERS.values(), *MODEL_SOURCES)
GENERATED_HEADER = "model_data.h"
DESCRIPTION = "Rotating railway wheelset: reduced finite-element model, exact ZOH steps"
LOG_CATEGORIES = (("logStatusWarning", "Log messages with {fmi}Warning status."),
                  ("logStatusDiscard", "Log messages with {fmi}Discard status."),
                  ("logStatusError", "Log messages with {fmi}Error status."),
                  ("logStatusFatal", "Log messages with {fmi}Fatal status."),
                  ("logAll", "Log all messages."))


def c_sources(fmi_version: int = 2) -> tuple[str, ...]:
    """The C files an FMU of ``fmi_version`` compiles and ships."""
    return (FMI_LAYERS[fmi_version], *MODEL_SOURCES)


def fmi_identifier(identifier: str, fmi_version: int = 2) -> str:
    """The model identifier of the FMU of ``fmi_version``: the FMI 2.0 FMU's, and for
    FMI 3.0 that with ``Fmi3`` appended, so that both load into one process.

    Examples
    --------
    >>> fmi_identifier("WheelsetRu1sh"), fmi_identifier("WheelsetRu1sh", 3)
    ('WheelsetRu1sh', 'WheelsetRu1shFmi3')
    """
    if fmi_version not in FMI_LAYERS:
        raise ValueError(f"FMI version: expected one of {FMI_VERSIONS}, found {fmi_version!r}")
    return identifier if fmi_version == 2 else f"{identifier}Fmi{fmi_version}"


@dataclass(frozen=True)
class Target:
    """A platform of the FMU: its folder under ``binaries/`` (FMI 2.0's name; FMI 3.0
    names it by its platform tuple), the compiler's target triple and the shared
    library's suffix."""

    platform: str
    triple: str
    suffix: str
    fmi3_platform: str

    def folder(self, fmi_version: int = 2) -> str:
        """The folder under ``binaries/`` in an FMU of ``fmi_version``."""
        return self.platform if fmi_version == 2 else self.fmi3_platform


#: x86_64 Linux against glibc 2.17 (loads on old distributions too), Windows, macOS.
TARGETS = (Target("linux64", "x86_64-linux-gnu.2.17", ".so", "x86_64-linux"),
           Target("win64", "x86_64-windows-gnu", ".dll", "x86_64-windows"),
           Target("darwin64", "x86_64-macos", ".dylib", "x86_64-darwin"))


@dataclass(frozen=True)
class NativeOptions:
    """Choices of the native build.

    Attributes
    ----------
    platforms : tuple of str
        Which of :data:`TARGETS` to compile.
    fmi_version : int
        2 (FMI 2.0) or 3 (FMI 3.0).
    table_grid : int
        Speeds of the build-time check of the speed table, evenly over the range.
    table_tolerance : float
        Worst relative error of a table step against the exact step.
    cflags : tuple of str
        Compiler flags (warnings are errors: the runtime compiles with none).
    """

    platforms: tuple[str, ...] = ("linux64", "win64", "darwin64")
    fmi_version: int = 2
    table_grid: int = 2001
    table_tolerance: float = TABLE_TOLERANCE
    cflags: tuple[str, ...] = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                               "-fvisibility=hidden", "-fno-sanitize=undefined")


def state_nominals(reduced: ReducedModel, h: float, steps: int = 2000,
                   floor: float = 1e-2) -> np.ndarray:
    """Nominal magnitude of each state, for an integrator's absolute tolerance
    ``rtol*nominal``: its largest value in the responses to a unit step of each force
    input at speeds 0, ``speed_max/2`` and ``speed_max`` over ``steps`` steps of ``h``,
    floored at ``floor`` times the largest of its half of the state (coordinates or
    rates), so that a state the forces hardly reach still gets a usable tolerance."""
    stepper = Stepper(reduced.A0, reduced.A1, reduced.B, inverse=reduced.A_inverse)
    largest = np.zeros(reduced.n_states)
    low, high = reduced.speed_range
    speeds = ((high, 0.5 * (low + high), low) if reduced.has_inverse_terms
              else (0.0, 0.5 * reduced.speed_max, reduced.speed_max))
    for speed in speeds:
        Ad, Bd = stepper.matrices(speed, h)
        x = np.zeros((reduced.n_states, reduced.n_inputs))
        for _ in range(steps):
            x = Ad @ x + Bd
            largest = np.maximum(largest, np.abs(x).max(axis=1))
    half = reduced.n_states // 2
    for part in (slice(0, half), slice(half, None)):
        largest[part] = np.maximum(largest[part], floor * largest[part].max())
    return largest


def fmi_header_folder(fmi_version: int = 2) -> Path:
    """fmpy's copy of the FMI headers of ``fmi_version``."""
    import fmpy

    folder = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in FMI_HEADERS[fmi_version] if not (folder / h).is_file()]
    if missing:
        raise FmuBuildError(f"FMI headers {missing} not found in {folder}")
    return folder


def write_sources(folder: Path, header: str, fmi_version: int = 2) -> list[Path]:
    """The C runtime with the layer of ``fmi_version``, its FMI headers and the
    generated header in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in c_sources(fmi_version) + C_HEADERS:
        written.append(folder / name)
        written[-1].write_bytes((RUNTIME / name).read_bytes())
    fmi = fmi_header_folder(fmi_version)
    for name in FMI_HEADERS[fmi_version]:
        written.append(folder / name)
        written[-1].write_bytes((fmi / name).read_bytes())
    written.append(folder / GENERATED_HEADER)
    written[-1].write_text(header, encoding="utf-8")
    return written


def compiler() -> list[str]:
    """The C compiler command: the ``ziglang`` package's ``zig cc``."""
    return [sys.executable, "-m", "ziglang", "cc"]


def compile_binaries(sources: Path, binaries: Path, identifier: str,
                     options: NativeOptions = NativeOptions(),
                     files: tuple[str, ...] | None = None) -> dict[str, Path]:
    """Compile the runtime in ``sources`` (its C ``files``, default the wheelset's,
    :func:`c_sources`) for every platform of ``options``, in parallel; ``{platform:
    shared library}`` (platforms as in ``options``, the libraries in the folders of its
    FMI version).

    Raises
    ------
    FmuBuildError
        Naming the platform and quoting the compiler, on any error or warning.
    """
    jobs = {}
    for target in TARGETS:
        if target.platform not in options.platforms:
            continue
        out = (binaries / target.folder(options.fmi_version)
               / f"{identifier}{target.suffix}")
        out.parent.mkdir(parents=True, exist_ok=True)
        command = (compiler() + ["-target", target.triple, "-shared", *options.cflags,
                                 "-o", str(out)]
                   + [str(sources / c)
                      for c in (files or c_sources(options.fmi_version))]
                   + (["-fPIC", "-lm"] if target.platform != "win64" else [])
                   + ([f"-Wl,-install_name,@rpath/{out.name}"]
                      if target.platform == "darwin64" else []))
        jobs[target.platform] = (out, subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            cwd=sources))
    built, problems = {}, []
    for platform, (out, process) in jobs.items():
        stdout, stderr = process.communicate()
        text = (stdout + stderr).strip()
        if process.returncode != 0 or "warning" in text.lower():
            problems.append(f"{platform}: exit {process.returncode}\n{text[-4000:]}")
        else:
            built[platform] = out
    if problems:
        raise FmuBuildError("compiling the native runtime failed:\n" + "\n".join(problems))
    return built


@dataclass(frozen=True)
class _Entry:
    """One variable of the model description, in either FMI version's terms."""

    name: str
    value_reference: int
    kind: str  #: as :class:`~wheelset.fmu.native.header.Variable`
    attributes: dict  #: name, valueReference, description, causality, variability, initial
    values: dict  #: unit, min, max, start (FMI 2.0: of the ``Real`` child)


def _entries(reduced: ReducedModel, options: FmuOptions) -> list[_Entry]:
    """The variables of the native FMU, with the attributes both versions give them."""
    info = variable_info(reduced)
    starts = {"damping_mass_coefficient": reduced.damping_mass_coefficient,
              "damping_stiffness_coefficient": reduced.damping_stiffness_coefficient}
    entries = []
    for var in variables(reduced):
        attrs = dict(name=var.name, valueReference=str(var.value_reference))
        values = {}
        if var.kind in ("omega", "input", "output", "parameter"):
            attrs["description"] = info[var.name]["description"]
            values["unit"] = info[var.name]["unit"]
        if var.kind in ("omega", "input"):
            attrs.update(causality="input", variability="continuous")
            values["start"] = "0"
            if var.kind == "omega":
                values.update(omega_bounds(reduced, options))
                start = omega_start(reduced)
                values["start"] = repr(start) if start else "0"
        elif var.kind == "output":
            attrs.update(causality="output", variability="continuous")
        elif var.kind == "parameter":
            attrs.update(causality="parameter", variability="tunable")
            value = float(starts[var.name])
            values["start"] = str(int(value)) if value.is_integer() else repr(value)
        elif var.kind == "state":
            attrs.update(description="state of the reduced model: generalised coordinate "
                                     "of the Ritz basis, then its rate",
                         causality="local", variability="continuous", initial="exact")
            values["start"] = "0"
        else:
            attrs.update(description=f"time derivative of {var.name[4:-1]}",
                         causality="local", variability="continuous")
        entries.append(_Entry(var.name, var.value_reference, var.kind, attrs, values))
    return entries


def _direct_dependencies(reduced: ReducedModel, options: FmuOptions) -> dict[str, list[str]]:
    """Each output -> the variables it depends on directly, ``y = C x + D u``: the
    inputs with ``D != 0`` (as the pythonfmu FMU lists them) and, for Model Exchange,
    the states with ``C != 0``.

    At initialization too an output is ``C x0 + D u``: the same knowns (the states'
    start values and the feedthrough inputs).  Without the dependencies a host must
    assume an output depends on every known, inputs included, and finds an algebraic
    loop wherever a component closes the loop through its own feedthrough.
    """
    depends = output_dependencies(reduced, options.feedthrough_tolerance)
    states = [v.name for v in variables(reduced) if v.kind == "state"]
    C = np.abs(reduced.C) + (0.0 if reduced.C_inverse is None else np.abs(reduced.C_inverse))
    # an output with a term C_inverse x / omega depends on omega directly
    by_speed = (np.zeros(len(C), bool) if reduced.C_inverse is None
                else np.any(reduced.C_inverse != 0, axis=1))
    return {name: ["omega"] * bool(by_speed[i]) + depends[name]
            + [states[j] for j in np.flatnonzero(C[i])]
            for i, name in enumerate(reduced.output_names)}


def _header_elements(root: ET.Element, step: float, options: FmuOptions, fmi_version: int,
                     units: set[str]) -> None:
    """``UnitDefinitions``, ``LogCategories`` and ``DefaultExperiment``."""
    unit_definitions = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted(units):
        ET.SubElement(ET.SubElement(unit_definitions, "Unit", name=unit), "BaseUnit",
                      {k: str(v) for k, v in BASE_UNITS[unit].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name,
                      description=text.format(fmi=f"fmi{fmi_version}"))
    ET.SubElement(root, "DefaultExperiment",
                  default_experiment(step, options.experiment_steps, options.tolerance))


def _root(fmi_version: str, identifier: str, description: str, **identity) -> ET.Element:
    """``fmiModelDescription`` with its attributes; ``identity`` the GUID (FMI 2.0) or the
    instantiation token (FMI 3.0)."""
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    return ET.Element("fmiModelDescription", dict(
        fmiVersion=fmi_version, modelName=identifier, **identity,
        description=description or DESCRIPTION,
        author="wheelset", generationTool=f"wheelset {__version__} (native)",
        generationDateAndTime=now.isoformat().replace("+00:00", "Z"),
        variableNamingConvention="structured",
        **({"numberOfEventIndicators": "0"} if fmi_version == "2.0" else {})))


def model_description(reduced: ReducedModel, identifier: str, guid: str, step: float,
                      options: FmuOptions = FmuOptions(), description: str = "",
                      fmi_version: int = 2) -> bytes:
    """The model description of ``fmi_version``: the pythonfmu FMU's variables, units,
    model structure and default experiment, and for Model Exchange the states and their
    derivatives; ``ModelExchange`` and ``CoSimulation`` with ``needsExecutionTool="false"``
    and (FMI 2.0) the source files.

    FMI 3.0 (``_fmi3_description``) names the same variables with the same value
    references, units and dependencies; it adds the independent variable ``time``
    (value reference one past the model's, as ``fmi3Functions.c`` expects) and carries
    ``guid`` as the instantiation token.
    """
    if fmi_version == 3:
        return _fmi3_description(reduced, identifier, guid, step, options, description)
    if fmi_version != 2:
        raise ValueError(f"FMI version: expected one of {FMI_VERSIONS}, found {fmi_version!r}")
    root = _root("2.0", identifier, description, guid=guid)
    common = dict(modelIdentifier=identifier, needsExecutionTool="false",
                  canBeInstantiatedOnlyOncePerProcess="false",
                  canNotUseMemoryManagementFunctions="false", canGetAndSetFMUstate="true",
                  canSerializeFMUstate="true", providesDirectionalDerivative="true")
    me = ET.SubElement(root, "ModelExchange", dict(common, completedIntegratorStepNotNeeded="false"))
    cs = ET.SubElement(root, "CoSimulation", dict(
        common, canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
        maxOutputDerivativeOrder="0"))
    for kind in (me, cs):
        files = ET.SubElement(kind, "SourceFiles")
        for name in c_sources(2):
            ET.SubElement(files, "File", name=name)
    entries = _entries(reduced, options)
    _header_elements(root, step, options, 2,
                     {e.values["unit"] for e in entries if "unit" in e.values})
    model_variables = ET.SubElement(root, "ModelVariables")
    index = {e.name: str(i + 1) for i, e in enumerate(entries)}
    for e in entries:
        real = dict(e.values)
        if e.kind == "derivative":
            real["derivative"] = index[e.name[4:-1]]
        sv = ET.SubElement(model_variables, "ScalarVariable", e.attributes)
        ET.SubElement(sv, "Real", {k: real[k] for k in ("unit", "min", "max", "start",
                                                         "derivative") if k in real})
    structure = ET.SubElement(root, "ModelStructure")
    parts = {kind: ET.SubElement(structure, kind)
             for kind in ("Outputs", "Derivatives", "InitialUnknowns")}
    _model_structure(entries, _direct_dependencies(reduced, options), index, "index",
                     lambda kind: (parts[kind], "Unknown"))
    return in_schema_order(root)


def _model_structure(entries: list[_Entry], dependencies: dict[str, list[str]],
                     ref: dict[str, str], key: str, place) -> None:
    """The model structure's unknowns, the same for both versions: each output with the
    variables it depends on directly (their ``ref``, ascending, all ``constant``), each
    state derivative, then the initial unknowns (the outputs with the same dependencies,
    and the derivatives).  ``place(kind)`` gives the parent element and the tag of an
    unknown of ``kind`` (FMI 2.0's ``Outputs``, ``Derivatives``, ``InitialUnknowns``);
    ``key`` names the attribute that refers to a variable (``index`` or
    ``valueReference``)."""
    refs = {name: " ".join(sorted((ref[d] for d in depends), key=int))
            for name, depends in dependencies.items()}
    derivatives = [e.name for e in entries if e.kind == "derivative"]

    def unknown(kind: str, name: str, **attributes: str) -> None:
        parent, tag = place(kind)
        ET.SubElement(parent, tag, {key: ref[name], **attributes})

    for name, depends in refs.items():
        unknown("Outputs", name, dependencies=depends,
                dependenciesKind=" ".join("constant" for _ in depends.split()))
    for name in derivatives:
        unknown("Derivatives", name)
    for name, depends in refs.items():
        unknown("InitialUnknowns", name, dependencies=depends)
    for name in derivatives:
        unknown("InitialUnknowns", name)


def _fmi3_description(reduced: ReducedModel, identifier: str, token: str, step: float,
                      options: FmuOptions, description: str) -> bytes:
    """The FMI 3.0 model description (:func:`model_description`), its elements in the
    schema's order."""
    root = _root("3.0", identifier, description, instantiationToken=token)
    common = dict(modelIdentifier=identifier, needsExecutionTool="false",
                  canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUState="true",
                  canSerializeFMUState="true", providesDirectionalDerivatives="true",
                  providesAdjointDerivatives="false", providesPerElementDependencies="false")
    ET.SubElement(root, "ModelExchange", dict(common, needsCompletedIntegratorStep="true",
                                              providesEvaluateDiscreteStates="false"))
    ET.SubElement(root, "CoSimulation", dict(
        common, canHandleVariableCommunicationStepSize="true", maxOutputDerivativeOrder="0",
        providesIntermediateUpdate="false", mightReturnEarlyFromDoStep="false",
        canReturnEarlyAfterIntermediateUpdate="false", hasEventMode="false"))
    entries = _entries(reduced, options)
    _header_elements(root, step, options, 3,
                     {e.values["unit"] for e in entries if "unit" in e.values} | {"s"})
    model_variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(model_variables, "Float64", dict(
        name="time", valueReference=str(len(entries)), description="simulation time",
        causality="independent", variability="continuous", unit="s"))
    ref = {e.name: str(e.value_reference) for e in entries}
    for e in entries:
        attributes = {**e.attributes, **e.values}
        if e.kind == "derivative":
            attributes["derivative"] = ref[e.name[4:-1]]
        ET.SubElement(model_variables, "Float64", attributes)
    structure = ET.SubElement(root, "ModelStructure")
    tags = {"Outputs": "Output", "Derivatives": "ContinuousStateDerivative",
            "InitialUnknowns": "InitialUnknown"}
    _model_structure(entries, _direct_dependencies(reduced, options), ref, "valueReference",
                     lambda kind: (structure, tags[kind]))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


class _QuietSlave:
    """A co-simulation instance of the FMU in ``folder`` (FMI 2.0 or 3.0, as its model
    description says) whose logger drops the speed warnings of the check; ``set``,
    ``get`` and ``step`` the same for both versions."""

    def __init__(self, folder: str, md):
        from fmpy import calloc, free

        common = dict(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="build_check")
        if md.fmiVersion.startswith("3"):
            from fmpy.fmi3 import FMU3Slave

            self.slave = FMU3Slave(**common)
            self.slave.instantiate(logMessage=lambda *args: None)
            self.slave.enterInitializationMode(startTime=0.0)
            self.set, self.get = self.slave.setFloat64, self.slave.getFloat64
        else:
            from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                                   fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                                   fmi2CallbackLoggerTYPE)

            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.slave = FMU2Slave(**common)
            self.slave.instantiate(callbacks=callbacks)
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
            self.set, self.get = self.slave.setReal, self.slave.getReal
        self.slave.exitInitializationMode()

    def step(self, h: float) -> None:
        self.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


#: Largest relative difference of the compiled binary's steps from scipy's exact steps.
#: A step of the binary carries the error of the table it sums (the build holds that to
#: TABLE_TOLERANCE against scipy) and that of its own arithmetic: above the table's
#: range its own exponential, with changed damping a table it fits itself, held to
#: TABLE_TOLERANCE against that exponential.  The two add up: twice the table's
#: tolerance (measured 4e-13 to 9e-13 on the default models with current scipy, 1.07e-12
#: for the wheelset on its contact with the oldest numpy and scipy admitted).
BINARY_TOLERANCE = 2 * TABLE_TOLERANCE


@dataclass(frozen=True)
class BinaryCheck:
    """The compiled Linux binary's steps against exact steps (scipy), at the build."""

    worst_error: float  #: relative, per half of the state (coordinates, rates)
    speeds: int  #: speeds and damping settings checked


@limited_blas
def check_binary_steps(fmu: Path, reduced: ReducedModel, h: float, limit: float,
                       speeds: int = 101,
                       tolerance: float = BINARY_TOLERANCE) -> BinaryCheck:
    """Step the compiled Linux binary of ``fmu`` once from a random state with random
    forces at each of ``speeds`` speeds over the range, each speed twice (the first step
    at a new speed sums the table into the state directly, a repeated speed forms the
    step matrix), and compare the new state with one exact step computed here; then the
    same midway between the top speed and the admitted ``limit`` [rad/s] and at the
    limit (the C runtime's own matrix exponential) and, with the stiffness-proportional
    damping doubled, at 11 speeds (its damping re-derivation and a table it fits at run
    time).

    This checks the C runtime's use of the table and everything it computes itself (the
    shipped table is checked by :func:`~.checked_table`).

    Raises
    ------
    FmuBuildError
        When a step differs from the exact step by more than ``tolerance`` relative.
    """
    from fmpy import extract, read_model_description

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    top = reduced.speed_max
    b = 2.0 * reduced.damping_stiffness_coefficient or 1e-4
    damped = reduced.with_damping(reduced.damping_mass_coefficient, b)
    if reduced.has_inverse_terms:  # no speed beyond the range: refused
        shape = table_shape(reduced, h)
        cases = ([(reduced, w, {}) for w in shape.grid(speeds)]
                 + [(damped, w, {"damping_stiffness_coefficient": b})
                    for w in shape.grid(11)])
    else:
        cases = ([(reduced, w, {}) for w in np.linspace(-top, top, speeds)]
                 + [(reduced, w, {}) for w in (-limit, -(top + limit) / 2,
                                               (top + limit) / 2, limit)]
                 + [(damped, w, {"damping_stiffness_coefficient": b})
                    for w in np.linspace(-top, top, 11)])
    rng = np.random.default_rng(8)
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="wheelset_check_") as tmp:
        slave = _QuietSlave(extract(str(fmu), unzipdir=tmp), md)
        try:
            for model, speed, parameters in cases:
                worst = max(worst, _binary_step_error(slave, vr, model, speed, parameters,
                                                      h, rng))
        finally:
            slave.close()
    if not worst <= tolerance:
        raise FmuBuildError(f"{fmu}: the compiled binary's steps differ from the exact steps "
                            f"by {worst:.2e} relative over {len(cases)} cases (tolerance "
                            f"{tolerance:g})")
    return BinaryCheck(worst_error=float(worst), speeds=len(cases))


def _binary_step_error(slave, vr, model: ReducedModel, speed: float, parameters: dict,
                       h: float, rng) -> float:
    """Worst relative error of two steps of the binary from one random state at
    ``speed``, each half of the state (coordinates, rates) against its largest entry."""
    n, m = model.n_states, model.n_inputs
    half = n // 2
    states = [vr[f"x[{i + 1}]"] for i in range(n)]
    names = ["omega", *model.input_names, *parameters]
    x0 = rng.standard_normal(n) * np.repeat([1e-6, 1e-3], half)
    u0 = rng.standard_normal(m) * 1e4
    values = [float(speed), *u0, *parameters.values()]
    Ad, Bd = model.discretize(speed, h)  # exact, with any ramped inputs
    expected = Ad @ x0 + Bd @ u0
    worst = 0.0
    for _ in range(2):
        slave.set([vr[name] for name in names] + states, values + list(x0))
        slave.step(h)
        got = np.array(slave.get(states))
        for part in (slice(0, half), slice(half, None)):
            scale = np.abs(expected[part]).max()
            worst = max(worst, np.abs(got[part] - expected[part]).max() / scale)
    return worst


def build_description(identifier: str) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 FMU: how to compile its sources."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=identifier)
    files = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in c_sources(3):
        ET.SubElement(files, "SourceFile", name=name)
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def model_guid(header: str) -> str:
    """A GUID derived from the generated numbers: the same model gives the same GUID."""
    digest = hashlib.sha256(header.encode()).hexdigest()
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_OID, digest)) + "}"


@limited_blas
def build_native_fmu(reduced: ReducedModel, target: str | Path, description: str = "",
                     options: FmuOptions = FmuOptions(),
                     native: NativeOptions = NativeOptions()) -> tuple[Path, TableCheck]:
    """Build the native FMU of ``reduced`` at ``target``, atomically; the FMU and the
    build-time check of its speed table.

    Raises
    ------
    FmuBuildError
        When the speed table misses its tolerance, the compiler fails or warns, or
        ``fmpy.validation.validate_fmu`` reports any problem.
    """

    _, identifier = identifiers(reduced.metadata.get("model_name", ""))
    version = native.fmi_version
    identifier = fmi_identifier(identifier, version)
    step = default_step(reduced, options.samples_per_period)
    check = checked_table(reduced, step, native.table_grid, native.table_tolerance)
    limit = speed_limit(reduced, options)
    data = HeaderData(identifier=identifier, guid="", default_step=step, table=check.table,
                      nominals=state_nominals(reduced, step), speed_limit=limit)
    guid = model_guid(model_header(reduced, data))
    header = model_header(reduced, HeaderData(**{**data.__dict__, "guid": guid}))
    xml = model_description(reduced, identifier, guid, step, options, description, version)
    with tempfile.TemporaryDirectory(prefix="wheelset_native_") as tmp:
        work = Path(tmp)
        sources = write_sources(work / "sources", header, version)
        binaries = compile_binaries(work / "sources", work / "binaries", identifier, native)
        with atomic_path(target) as tmp_fmu:
            with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", xml)
                for path in sources:
                    z.write(path, f"sources/{path.name}")
                if version == 3:
                    z.writestr("sources/buildDescription.xml",
                               build_description(identifier))
                for path in binaries.values():
                    z.write(path, f"binaries/{path.parent.name}/{path.name}")
            check_model_description(tmp_fmu, target)
            if "linux64" in binaries and sys.platform == "linux" and host_platform.machine() in (
                    "x86_64", "AMD64"):
                binary = check_binary_steps(tmp_fmu, reduced, step, limit,
                                            tolerance=2 * check.tolerance)
                check = replace(check, binary_error=binary.worst_error)
    return Path(target), check
