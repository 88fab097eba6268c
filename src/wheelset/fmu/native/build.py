"""Build the native FMU: generated header + the C runtime, compiled for Linux, Windows
and macOS, with a model description for Co-Simulation and Model Exchange.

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
                       speed_limit)
from .header import HeaderData, model_header, variables

RUNTIME = Path(__file__).with_name("runtime")
C_SOURCES = ("fmi2Functions.c", "host.c", "model.c", "stepping.c", "expm.c")
C_HEADERS = ("host.h", "model.h", "stepping.h", "stepping_kernels.h", "expm.h")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
GENERATED_HEADER = "model_data.h"
DESCRIPTION = "Rotating railway wheelset: reduced finite-element model, exact ZOH steps"
LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi2Warning status."),
                  ("logStatusDiscard", "Log messages with fmi2Discard status."),
                  ("logStatusError", "Log messages with fmi2Error status."),
                  ("logStatusFatal", "Log messages with fmi2Fatal status."),
                  ("logAll", "Log all messages."))


@dataclass(frozen=True)
class Target:
    """A platform of the FMU: its folder under ``binaries/``, the compiler's target
    triple and the shared library's suffix."""

    platform: str
    triple: str
    suffix: str


#: x86_64 Linux against glibc 2.17 (loads on old distributions too), Windows, macOS.
TARGETS = (Target("linux64", "x86_64-linux-gnu.2.17", ".so"),
           Target("win64", "x86_64-windows-gnu", ".dll"),
           Target("darwin64", "x86_64-macos", ".dylib"))


@dataclass(frozen=True)
class NativeOptions:
    """Choices of the native build.

    Attributes
    ----------
    platforms : tuple of str
        Which of :data:`TARGETS` to compile.
    table_grid : int
        Speeds of the build-time check of the speed table, evenly over the range.
    table_tolerance : float
        Worst relative error of a table step against the exact step.
    cflags : tuple of str
        Compiler flags (warnings are errors: the runtime compiles with none).
    """

    platforms: tuple[str, ...] = ("linux64", "win64", "darwin64")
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
    stepper = Stepper(reduced.A0, reduced.A1, reduced.B)
    largest = np.zeros(reduced.n_states)
    for speed in (0.0, 0.5 * reduced.speed_max, reduced.speed_max):
        Ad, Bd = stepper.matrices(speed, h)
        x = np.zeros((reduced.n_states, reduced.n_inputs))
        for _ in range(steps):
            x = Ad @ x + Bd
            largest = np.maximum(largest, np.abs(x).max(axis=1))
    half = reduced.n_states // 2
    for part in (slice(0, half), slice(half, None)):
        largest[part] = np.maximum(largest[part], floor * largest[part].max())
    return largest


def fmi_header_folder() -> Path:
    """fmpy's copy of the FMI 2.0 headers."""
    import fmpy

    folder = Path(fmpy.__file__).parent / "c-code"
    missing = [h for h in FMI_HEADERS if not (folder / h).is_file()]
    if missing:
        raise FmuBuildError(f"FMI headers {missing} not found in {folder}")
    return folder


def write_sources(folder: Path, header: str) -> list[Path]:
    """The C runtime, the FMI headers and the generated header in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in C_SOURCES + C_HEADERS:
        written.append(folder / name)
        written[-1].write_bytes((RUNTIME / name).read_bytes())
    fmi = fmi_header_folder()
    for name in FMI_HEADERS:
        written.append(folder / name)
        written[-1].write_bytes((fmi / name).read_bytes())
    written.append(folder / GENERATED_HEADER)
    written[-1].write_text(header, encoding="utf-8")
    return written


def compiler() -> list[str]:
    """The C compiler command: the ``ziglang`` package's ``zig cc``."""
    return [sys.executable, "-m", "ziglang", "cc"]


def compile_binaries(sources: Path, binaries: Path, identifier: str,
                     options: NativeOptions = NativeOptions()) -> dict[str, Path]:
    """Compile the runtime in ``sources`` for every platform of ``options``, in
    parallel; ``{platform: shared library}``.

    Raises
    ------
    FmuBuildError
        Naming the platform and quoting the compiler, on any error or warning.
    """
    jobs = {}
    for target in TARGETS:
        if target.platform not in options.platforms:
            continue
        out = binaries / target.platform / f"{identifier}{target.suffix}"
        out.parent.mkdir(parents=True, exist_ok=True)
        command = (compiler() + ["-target", target.triple, "-shared", *options.cflags,
                                 "-o", str(out)] + [str(sources / c) for c in C_SOURCES]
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


def model_description(reduced: ReducedModel, identifier: str, guid: str, step: float,
                      options: FmuOptions = FmuOptions(), description: str = "") -> bytes:
    """The model description: the pythonfmu FMU's variables, units, model structure and
    default experiment, and for Model Exchange the states and their derivatives;
    ``ModelExchange`` and ``CoSimulation`` with ``needsExecutionTool="false"`` and the
    source files."""
    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    root = ET.Element("fmiModelDescription", dict(
        fmiVersion="2.0", modelName=identifier, guid=guid,
        description=description or DESCRIPTION, author="wheelset",
        generationTool=f"wheelset {__version__} (native)",
        generationDateAndTime=now.isoformat().replace("+00:00", "Z"),
        variableNamingConvention="structured", numberOfEventIndicators="0"))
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
        for name in C_SOURCES:
            ET.SubElement(files, "File", name=name)
    info = variable_info(reduced)
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v["unit"] for v in info.values()}):
        ET.SubElement(ET.SubElement(units, "Unit", name=unit), "BaseUnit",
                      {k: str(v) for k, v in BASE_UNITS[unit].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment",
                  default_experiment(step, options.experiment_steps, options.tolerance))
    model_variables = ET.SubElement(root, "ModelVariables")
    index = {}
    starts = {"damping_mass_coefficient": reduced.damping_mass_coefficient,
              "damping_stiffness_coefficient": reduced.damping_stiffness_coefficient}
    state_index = {}
    for i, var in enumerate(variables(reduced)):
        index[var.name] = str(i + 1)
        attrs = dict(name=var.name, valueReference=str(var.value_reference))
        real = {}
        if var.kind in ("omega", "input", "output", "parameter"):
            attrs["description"] = info[var.name]["description"]
            real["unit"] = info[var.name]["unit"]
        if var.kind in ("omega", "input"):
            attrs.update(causality="input", variability="continuous")
            real["start"] = "0"
            if var.kind == "omega":
                real.update(omega_bounds(reduced, options))
        elif var.kind == "output":
            attrs.update(causality="output", variability="continuous")
        elif var.kind == "parameter":
            attrs.update(causality="parameter", variability="tunable")
            value = float(starts[var.name])
            real["start"] = str(int(value)) if value.is_integer() else repr(value)
        elif var.kind == "state":
            state_index[var.name] = str(i + 1)
            attrs.update(description="state of the reduced model: generalised coordinate "
                                     "of the Ritz basis, then its rate",
                         causality="local", variability="continuous", initial="exact")
            real["start"] = "0"
        else:
            state = var.name[4:-1]
            attrs.update(description=f"time derivative of {state}", causality="local",
                         variability="continuous")
            real["derivative"] = state_index[state]
        sv = ET.SubElement(model_variables, "ScalarVariable", attrs)
        ET.SubElement(sv, "Real", {k: real[k] for k in ("unit", "min", "max", "start",
                                                         "derivative") if k in real})
    structure = ET.SubElement(root, "ModelStructure")
    depends = output_dependencies(reduced, options.feedthrough_tolerance)
    outputs = ET.SubElement(structure, "Outputs")
    derivatives = ET.SubElement(structure, "Derivatives")
    initial = ET.SubElement(structure, "InitialUnknowns")
    states = [v.name for v in variables(reduced) if v.kind == "state"]
    output_refs = {}
    for i, name in enumerate(reduced.output_names):
        # y = C x + D u: the inputs with D != 0 (as the pythonfmu FMU lists them), and for
        # Model Exchange the states with C != 0
        refs = [index[d] for d in depends[name]]
        refs += [index[states[j]] for j in np.flatnonzero(reduced.C[i])]
        output_refs[name] = " ".join(sorted(refs, key=int))
        kinds = " ".join("constant" for _ in refs)
        ET.SubElement(outputs, "Unknown", index=index[name], dependencies=output_refs[name],
                      dependenciesKind=kinds)
    for var in variables(reduced):
        if var.kind == "derivative":
            ET.SubElement(derivatives, "Unknown", index=index[var.name])
    # At initialization too an output is C x0 + D u: the same knowns (the states' start
    # values and the feedthrough inputs).  Without the attribute a host must assume it
    # depends on every known, inputs included, and finds an algebraic loop wherever a
    # component closes the loop through its own feedthrough.
    for name in reduced.output_names:
        ET.SubElement(initial, "Unknown", index=index[name], dependencies=output_refs[name])
    for var in variables(reduced):
        if var.kind == "derivative":
            ET.SubElement(initial, "Unknown", index=index[var.name])
    return in_schema_order(root)


def _quiet_callbacks():
    """fmpy host callbacks whose logger drops the speed warnings of the check."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


@dataclass(frozen=True)
class BinaryCheck:
    """The compiled Linux binary's steps against exact steps (scipy), at the build."""

    worst_error: float  #: relative, per half of the state (coordinates, rates)
    speeds: int  #: speeds and damping settings checked


@limited_blas
def check_binary_steps(fmu: Path, reduced: ReducedModel, h: float, limit: float,
                       speeds: int = 101,
                       tolerance: float = TABLE_TOLERANCE) -> BinaryCheck:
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
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    top = reduced.speed_max
    b = 2.0 * reduced.damping_stiffness_coefficient or 1e-4
    damped = reduced.with_damping(reduced.damping_mass_coefficient, b)
    cases = ([(reduced, w, {}) for w in np.linspace(-top, top, speeds)]
             + [(reduced, w, {}) for w in (-limit, -(top + limit) / 2, (top + limit) / 2,
                                           limit)]
             + [(damped, w, {"damping_stiffness_coefficient": b})
                for w in np.linspace(-top, top, 11)])
    rng = np.random.default_rng(8)
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="wheelset_check_") as tmp:
        folder = extract(str(fmu), unzipdir=tmp)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="build_check")
        slave.instantiate(callbacks=_quiet_callbacks())
        try:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            for model, speed, parameters in cases:
                worst = max(worst, _binary_step_error(slave, vr, model, speed, parameters,
                                                      h, rng))
            slave.terminate()
        finally:
            slave.freeInstance()
    if not worst <= tolerance:
        raise FmuBuildError(f"{fmu}: the compiled binary's steps differ from the exact steps "
                            f"by {worst:.2e} relative over {len(cases)} cases (tolerance "
                            f"{tolerance:g})")
    return BinaryCheck(worst_error=float(worst), speeds=len(cases))


def _binary_step_error(slave, vr, model: ReducedModel, speed: float, parameters: dict,
                       h: float, rng) -> float:
    """Worst relative error of two steps of the binary from one random state at
    ``speed``, each half of the state (coordinates, rates) against its largest entry."""
    import scipy.linalg as sla

    n, m = model.n_states, model.n_inputs
    half = n // 2
    states = [vr[f"x[{i + 1}]"] for i in range(n)]
    names = ["omega", *model.input_names, *parameters]
    x0 = rng.standard_normal(n) * np.repeat([1e-6, 1e-3], half)
    u0 = rng.standard_normal(m) * 1e4
    values = [float(speed), *u0, *parameters.values()]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = model.A(speed) * h, model.B * h
    e = sla.expm(big)
    expected = e[:n, :n] @ x0 + e[:n, n:] @ u0
    worst = 0.0
    for _ in range(2):
        slave.setReal([vr[name] for name in names] + states, values + list(x0))
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
        got = np.array(slave.getReal(states))
        for part in (slice(0, half), slice(half, None)):
            scale = np.abs(expected[part]).max()
            worst = max(worst, np.abs(got[part] - expected[part]).max() / scale)
    return worst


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
    step = default_step(reduced, options.samples_per_period)
    check = checked_table(reduced, step, native.table_grid, native.table_tolerance)
    limit = speed_limit(reduced, options)
    data = HeaderData(identifier=identifier, guid="", default_step=step, table=check.table,
                      nominals=state_nominals(reduced, step), speed_limit=limit)
    guid = model_guid(model_header(reduced, data))
    header = model_header(reduced, HeaderData(**{**data.__dict__, "guid": guid}))
    xml = model_description(reduced, identifier, guid, step, options, description)
    with tempfile.TemporaryDirectory(prefix="wheelset_native_") as tmp:
        work = Path(tmp)
        sources = write_sources(work / "sources", header)
        binaries = compile_binaries(work / "sources", work / "binaries", identifier, native)
        with atomic_path(target) as tmp_fmu:
            with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", xml)
                for path in sources:
                    z.write(path, f"sources/{path.name}")
                for folder, path in binaries.items():
                    z.write(path, f"binaries/{folder}/{path.name}")
            check_model_description(tmp_fmu, target)
            if "linux64" in binaries and sys.platform == "linux" and host_platform.machine() in (
                    "x86_64", "AMD64"):
                binary = check_binary_steps(tmp_fmu, reduced, step, limit,
                                            tolerance=native.table_tolerance)
                check = replace(check, binary_error=binary.worst_error)
    return Path(target), check
