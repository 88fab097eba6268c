"""The closed-loop system: description file -> SSP package -> co-simulation run.

A description file (``systems/closed_loop.toml``) names the wheelset model, the spin
speed, the communication step, and the contact and suspension parameters.
:func:`build_ssp` builds the free wheelset FMU, one wheel-rail contact FMU and one
primary-suspension FMU type (:mod:`wheelset.components`), and writes an SSP 1.0 package
(``.ssp``: ``SystemStructure.ssd`` and the FMUs under ``resources/``) with one component
instance per wheel and per journal, their connections and their parameter bindings.  The
FMUs a package is built from live in its own folder (:func:`fmu_folder`,
``build/closed_loop/`` for ``build/closed_loop.ssp``): a system's FMUs, built for its
step, never replace those of another system or of ``build_fmu.py``.

Causality (who computes what):

- ``wheelset`` (free variant): in ``F_{wheel}_{x,y,z}``, ``F_{bearing}_{x,y,z}``;
  out ``d_`` and ``v_`` of every contact point and journal.  ``omega`` is a parameter
  binding (held).
- ``contact_{wheel}``: in ``d_y, d_z, v_y, v_z`` of its wheel's contact point; out
  ``F_y, F_z``, the force **on the wheel**.  With ``contact_model = "rolling"`` (the
  rolling contact with linear creep forces, ``systems/hunting.toml``): in ``v_x, v_y,
  d_z`` of its wheel's contact point, ``y`` = ``d_{bearing}_y`` of the journal on its
  side (the lateral displacement of the axle centreline) and ``x_left``, ``x_right`` =
  ``d_{bearing}_x`` of the two journals (the wheelset's yaw); out ``F_x, F_y, F_z``.
- ``suspension_{bearing}``: in ``d_, v_`` of its journal; out ``F_{x,y,z}``, the force
  **on the axle from the axle box**.

:func:`run_libcosim` and :func:`run_fmpy` run a package with libcosim's fixed-step
algorithm (``CosimExecution.from_ssp_file``) and with fmpy's SSP simulation; both return
a :class:`History`, written by :func:`write_csv`.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import coupled, track
from .exceptions import ModelError
from .fe.model import Model, load_model
from .fe.ports import TRACK_AXES
from .fileio import atomic_path
from .fmu import BACKENDS as fmu_backends
from .progress import bar

WHEELSET = "wheelset"
SSD = "SystemStructure.ssd"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
#: libcosim counts time in nanoseconds.
NANOSECONDS = 1_000_000_000

_TOP_KEYS = {"name", "model", "omega", "step", "stop_time", "contact_model", "contact",
             "suspension"}
_CONTACT_KEYS = {f.name for f in dataclasses.fields(track.ContactParameters)} - {
    "rolling_radius"}
#: The rolling contact's geometry, set from the model file.
_ROLLING_GEOMETRY = ("rolling_radius", "semi_distance", "side", "journal_span")
_ROLLING_KEYS = {f.name for f in dataclasses.fields(track.RollingContactParameters)} - set(
    _ROLLING_GEOMETRY)
#: ``contact_model`` -> (component kind, parameter entries of ``[contact]``).
CONTACT_MODELS = {"spring": ("contact", _CONTACT_KEYS),
                  "rolling": ("rolling_contact", _ROLLING_KEYS)}
_SUSPENSION_KEYS = {f.name for f in dataclasses.fields(track.SuspensionParameters)}
_INTEGER_KEYS = {f.name for f in dataclasses.fields(track.ContactParameters)
                 if f.type in (int, "int")}


class SystemDescriptionError(ValueError):
    """A system description file is invalid; ``problems`` lists every problem."""

    def __init__(self, message: str, problems: tuple[str, ...] = ()):
        super().__init__(message)
        self.problems = problems


@dataclass(frozen=True)
class SystemDescription:
    """A validated closed-loop description.

    Attributes
    ----------
    name : str
    source : str
        The description file.
    model : Model
        The wheelset model.
    omega : float
        Spin speed [rad/s].
    step : float
        Communication step [s].
    stop_time : float
        [s]
    contacts : dict
        Wheel name -> :class:`wheelset.track.ContactParameters` (or
        :class:`wheelset.track.RollingContactParameters` for ``contact_model``
        ``"rolling"``).
    suspensions : dict
        Bearing name -> :class:`wheelset.track.SuspensionParameters`.
    contact_model : str
        ``"spring"``: spring and damper on an irregular rail; ``"rolling"``: linear
        creep forces.
    """

    name: str
    source: str
    model: Model = field(repr=False)
    omega: float
    step: float
    stop_time: float
    contacts: dict
    suspensions: dict
    contact_model: str = "spring"

    @property
    def loop(self) -> coupled.Loop:
        """The same attachments for the monolithic reference (spring contacts; the
        rolling contact's reference is :mod:`wheelset.hunting`)."""
        if self.contact_model != "spring":
            raise ValueError(f"{self.source}: contact_model {self.contact_model!r}: the "
                             "monolithic loop has spring contacts only; see "
                             "wheelset.hunting")
        return coupled.Loop(dict(self.contacts), dict(self.suspensions), self.omega)


def load_description(path: str | Path) -> SystemDescription:
    """Read and validate a system description file (TOML).

    Raises
    ------
    SystemDescriptionError
        Naming the file and every problem found in it.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SystemDescriptionError(f"{path}: cannot read system description "
                                     f"({exc.strerror})") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SystemDescriptionError(f"{path}: not a valid TOML file: {exc}") from exc
    return parse_description(data, source=str(path), base=path.parent)


def parse_description(data: dict, *, source: str = "<memory>",
                      base: Path = Path(".")) -> SystemDescription:
    """Validate a description given as the dictionary its TOML file parses to; the
    ``model`` path is relative to ``base``."""
    problems: list[str] = []
    for key in sorted(set(data) - _TOP_KEYS):
        problems.append(f"{key}: unknown entry; expected one of {', '.join(sorted(_TOP_KEYS))}")
    for key in ("name", "model", "omega", "step", "stop_time"):
        if key not in data:
            problems.append(f"{key}: missing")

    def number(key, positive=False):
        value = data.get(key, math.nan)
        if key in data and (isinstance(value, bool) or not isinstance(value, (int, float))
                            or not math.isfinite(value) or (positive and value <= 0)):
            problems.append(f"{key}: expected a {'positive ' if positive else ''}finite "
                            f"number, found {value!r}")
            return math.nan
        return float(value)

    omega, step, stop = number("omega"), number("step", True), number("stop_time", True)
    name = data.get("name", "")
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        problems.append(f"name: expected an identifier of letters, digits and _, found {name!r}")
    model = None
    if isinstance(data.get("model"), str):
        try:
            model = load_model(base / data["model"])
        except ModelError as exc:  # its own problems, each with its location
            problems.append(f"model: {exc}")
    elif "model" in data:
        problems.append(f"model: expected the path of a model file, found {data['model']!r}")
    wheels = {d.name: d for d in model.disks if d.is_wheel} if model else {}
    bearings = [b.name for b in model.bearings] if model else []
    contact_model = data.get("contact_model", "spring")
    if contact_model not in CONTACT_MODELS:
        problems.append(f"contact_model: expected one of {', '.join(CONTACT_MODELS)}, "
                        f"found {contact_model!r}")
        contact_model = "spring"
    geometry = {}
    if contact_model == "rolling" and model is not None:
        if len(wheels) != 2 or len(bearings) != 2:
            problems.append(f"contact_model: the rolling contact needs two wheels and two "
                            f"journals, the model has {len(wheels)} and {len(bearings)}")
        else:
            geometry = rolling_geometry(model)
    contacts = _tables(data.get("contact", {}), "contact", list(wheels) if model else None,
                       CONTACT_MODELS[contact_model][1], problems)
    if contact_model == "rolling" and math.isfinite(omega) and not omega < 0:
        problems.append(f"omega: the rolling contact needs forward travel, omega < 0 "
                        f"(V = -omega*r0), found {omega!r}")
    suspensions = _tables(data.get("suspension", {}), "suspension",
                          bearings if model else None, _SUSPENSION_KEYS, problems)
    if problems:
        listing = "\n".join(f"  - {p}" for p in problems)
        raise SystemDescriptionError(f"{source}: {len(problems)} problem(s) in the system "
                                     f"description:\n{listing}", tuple(problems))
    if contact_model == "rolling":
        contact_params = {w: track.RollingContactParameters(**geometry[w].parameters,
                                                            **values)
                          for w, values in contacts.items()}
    else:
        contact_params = {w: track.ContactParameters(
            rolling_radius=wheels[w].rolling_radius, **values) for w, values in contacts.items()}
    suspension_params = {b: track.SuspensionParameters(**values)
                         for b, values in suspensions.items()}
    return SystemDescription(name=name, source=source, model=model, omega=omega, step=step,
                             stop_time=stop, contacts=contact_params,
                             suspensions=suspension_params, contact_model=contact_model)


@dataclass(frozen=True)
class RollingGeometry:
    """Where one wheel of a two-wheel, two-journal wheelset rolls, from its model file.

    Attributes
    ----------
    parameters : dict
        The :class:`wheelset.track.RollingContactParameters` geometry entries:
        ``rolling_radius``, ``semi_distance`` (half the distance between the contact
        points), ``side`` (+1 left, the wheel at the smaller axle ``x``; -1 right),
        ``journal_span`` [m].
    journal : str
        The bearing on this wheel's side (its ``d_y`` is the wheel's ``y``).
    left_journal, right_journal : str
        The bearings at the smaller and the larger axle ``x`` (``x_left``, ``x_right``).
    """

    parameters: dict
    journal: str
    left_journal: str
    right_journal: str


def rolling_geometry(model: Model) -> dict[str, RollingGeometry]:
    """Wheel name -> :class:`RollingGeometry` of a model with two wheels and two bearings
    (the same geometry as :func:`wheelset.hunting.wheel_geometry`)."""
    wheels = sorted((d for d in model.disks if d.is_wheel),
                    key=lambda d: d.position + d.contact_offset)
    left_b, right_b = sorted(model.bearings, key=lambda b: b.position)
    semi = 0.5 * ((wheels[1].position + wheels[1].contact_offset)
                  - (wheels[0].position + wheels[0].contact_offset))
    span = right_b.position - left_b.position
    out = {}
    for wheel, side, journal in zip(wheels, (1.0, -1.0), (left_b, right_b)):
        out[wheel.name] = RollingGeometry(
            parameters=dict(rolling_radius=wheel.rolling_radius, semi_distance=semi,
                            side=side, journal_span=span),
            journal=journal.name, left_journal=left_b.name, right_journal=right_b.name)
    return out


def _tables(table, where: str, names: list | None, keys: set, problems: list) -> dict:
    """Shared entries of ``[where]`` merged with each ``[where.NAME]``: ``{name: {...}}``.

    Each entry is checked once, where the file writes it (``where.key`` for a shared
    one, ``where.NAME.key`` for an override), whatever the number of wheels or journals
    it applies to.  ``names`` None: the model is unknown (its own problem), the tables'
    names are not checked.
    """
    if not isinstance(table, dict):
        problems.append(f"{where}: expected a table, found {table!r}")
        return {}
    kind = "wheel" if where == "contact" else "bearing"
    shared = {key: value for key, value in table.items() if not isinstance(value, dict)}
    _check_entries(shared, where, keys, problems)
    for key, value in table.items():
        if isinstance(value, dict):
            if names is not None and key not in names:
                problems.append(f"{where}.{key}: no such {kind} in the model; expected one "
                                f"of {', '.join(names)}")
            _check_entries(value, f"{where}.{key}", keys, problems)
    own = {name: table.get(name) if isinstance(table.get(name), dict) else {}
           for name in names or ()}
    return {name: {**shared, **own[name]} for name in own}


def _check_entries(entries: dict, where: str, keys: set, problems: list) -> None:
    """Append a problem for each entry of ``[where]`` that is unknown or out of range."""
    for key, value in entries.items():
        path = f"{where}.{key}"
        signed = key.startswith(("harmonic_", "pulse_"))  # amplitudes of either sign
        if key not in keys:
            problems.append(f"{path}: unknown entry; expected one of {', '.join(sorted(keys))}")
        elif key in _INTEGER_KEYS:
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                problems.append(f"{path}: expected a non-negative integer, found {value!r}")
        elif (isinstance(value, bool) or not isinstance(value, (int, float))
              or not math.isfinite(value) or (value < 0 and not signed)):
            problems.append(f"{path}: expected a finite {'' if signed else 'non-negative '}"
                            f"number, found {value!r}")


# --------------------------------------------------------------------------- structure

def contact_element(wheel: str) -> str:
    return f"contact_{wheel}"


def suspension_element(bearing: str) -> str:
    return f"suspension_{bearing}"


def connections(desc: SystemDescription) -> list[tuple[str, str, str, str]]:
    """Every connection ``(start element, start connector, end element, end connector)``,
    output to input."""
    out = []
    if desc.contact_model == "rolling":
        geometry = rolling_geometry(desc.model)
        for wheel in desc.contacts:
            c, g = contact_element(wheel), geometry[wheel]
            out += [(WHEELSET, f"v_{wheel}_x", c, "v_x"), (WHEELSET, f"v_{wheel}_y", c, "v_y"),
                    (WHEELSET, f"d_{wheel}_z", c, "d_z"),
                    (WHEELSET, f"d_{g.journal}_y", c, "y"),
                    (WHEELSET, f"d_{g.left_journal}_x", c, "x_left"),
                    (WHEELSET, f"d_{g.right_journal}_x", c, "x_right")]
            out += [(c, f"F_{axis}", WHEELSET, f"F_{wheel}_{axis}") for axis in TRACK_AXES]
    for wheel in desc.contacts if desc.contact_model == "spring" else ():
        c = contact_element(wheel)
        for axis in "yz":
            out += [(WHEELSET, f"d_{wheel}_{axis}", c, f"d_{axis}"),
                    (WHEELSET, f"v_{wheel}_{axis}", c, f"v_{axis}"),
                    (c, f"F_{axis}", WHEELSET, f"F_{wheel}_{axis}")]
    for bearing in desc.suspensions:
        s = suspension_element(bearing)
        for axis in TRACK_AXES:
            out += [(WHEELSET, f"d_{bearing}_{axis}", s, f"d_{axis}"),
                    (WHEELSET, f"v_{bearing}_{axis}", s, f"v_{axis}"),
                    (s, f"F_{axis}", WHEELSET, f"F_{bearing}_{axis}")]
    return out


def parameter_bindings(desc: SystemDescription) -> dict[str, dict[str, float | int]]:
    """Element -> {variable: value} set before initialization."""
    bindings = {WHEELSET: {"omega": desc.omega}}
    for wheel, params in desc.contacts.items():
        bindings[contact_element(wheel)] = {"omega": desc.omega, **dataclasses.asdict(params)}
    for bearing, params in desc.suspensions.items():
        bindings[suspension_element(bearing)] = dataclasses.asdict(params)
    return bindings


def recorded_outputs(desc: SystemDescription) -> dict[str, list[str]]:
    """Element -> the outputs recorded by a run: every connected output and the rails."""
    out: dict[str, list[str]] = {}
    for start, connector, _, _ in connections(desc):
        out.setdefault(start, [])
        if connector not in out[start]:
            out[start].append(connector)
    for wheel in desc.contacts if desc.contact_model == "spring" else ():
        out[contact_element(wheel)] += ["r_y", "r_z"]
    return out


def ssd_xml(desc: SystemDescription, sources: dict[str, str]) -> bytes:
    """``SystemStructure.ssd`` (SSP 1.0) of the closed loop; ``sources`` maps each
    element to its FMU inside the package (``resources/...``)."""
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)

    def q(prefix, tag):
        return f"{{{NS[prefix]}}}{tag}"

    root = ET.Element(q("ssd", "SystemStructureDescription"), version="1.0", name=desc.name)
    system = ET.SubElement(root, q("ssd", "System"), name=desc.name)
    elements = ET.SubElement(system, q("ssd", "Elements"))
    links = connections(desc)
    connectors: dict[str, dict[str, str]] = {}
    for start, sc, end, ec in links:
        connectors.setdefault(start, {})[sc] = "output"
        connectors.setdefault(end, {})[ec] = "input"
    for element, names in recorded_outputs(desc).items():
        for n in names:
            connectors.setdefault(element, {})[n] = "output"
    bindings = parameter_bindings(desc)
    for element in [WHEELSET] + [contact_element(w) for w in desc.contacts] + \
            [suspension_element(b) for b in desc.suspensions]:
        comp = ET.SubElement(elements, q("ssd", "Component"), name=element,
                             source=sources[element], type="application/x-fmu-sharedlibrary")
        conns = ET.SubElement(comp, q("ssd", "Connectors"))
        for name, kind in connectors.get(element, {}).items():
            c = ET.SubElement(conns, q("ssd", "Connector"), name=name, kind=kind)
            ET.SubElement(c, q("ssc", "Real"))
        pbs = ET.SubElement(comp, q("ssd", "ParameterBindings"))
        values = ET.SubElement(ET.SubElement(pbs, q("ssd", "ParameterBinding")),
                               q("ssd", "ParameterValues"))
        pset = ET.SubElement(values, q("ssv", "ParameterSet"), version="1.0",
                             name=f"{element}_parameters")
        params = ET.SubElement(pset, q("ssv", "Parameters"))
        for name, value in bindings[element].items():
            p = ET.SubElement(params, q("ssv", "Parameter"), name=name)
            if isinstance(value, int) and not isinstance(value, bool) and name in _INTEGER_KEYS:
                ET.SubElement(p, q("ssv", "Integer"), value=str(value))
            else:
                ET.SubElement(p, q("ssv", "Real"), value=repr(float(value)))
    conn_el = ET.SubElement(system, q("ssd", "Connections"))
    for start, sc, end, ec in links:
        ET.SubElement(conn_el, q("ssd", "Connection"), startElement=start, startConnector=sc,
                      endElement=end, endConnector=ec)
    ET.SubElement(root, q("ssd", "DefaultExperiment"), startTime="0.0",
                  stopTime=repr(desc.stop_time))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def fmu_folder(package: str | Path) -> Path:
    """The folder of the FMUs a package is built from: the package's path without its
    suffix (``build/closed_loop.ssp`` -> ``build/closed_loop``).

    Examples
    --------
    >>> fmu_folder("build/closed_loop.ssp").as_posix()
    'build/closed_loop'
    """
    return Path(package).with_suffix("")


def build_ssp(desc: SystemDescription, target: str | Path, wheelset_fmu: str | Path,
              component_dir: str | Path | None = None) -> Path:
    """Write the SSP package of ``desc`` at ``target`` (atomically).

    Parameters
    ----------
    desc : SystemDescription
    target : str or Path
        The ``.ssp`` file.
    wheelset_fmu : str or Path
        The free wheelset FMU of ``desc.model``.
    component_dir : str or Path, optional
        Where the contact and suspension FMUs are built (default: the package's own
        folder, :func:`fmu_folder`).
    """
    from .components import build_component

    target = Path(target)
    component_dir = Path(component_dir) if component_dir else fmu_folder(target)
    contact_kind = CONTACT_MODELS[desc.contact_model][0]
    fmus = {"contact": component_dir / ("wheel_rail_contact.fmu" if contact_kind == "contact"
                                        else "rolling_contact.fmu"),
            "suspension": component_dir / "primary_suspension.fmu"}
    for kind, path in fmus.items():
        build_component(contact_kind if kind == "contact" else kind, path, step=desc.step)
    wheelset_fmu = Path(wheelset_fmu)
    sources = {WHEELSET: f"resources/{wheelset_fmu.name}"}
    sources.update({contact_element(w): f"resources/{fmus['contact'].name}"
                    for w in desc.contacts})
    sources.update({suspension_element(b): f"resources/{fmus['suspension'].name}"
                    for b in desc.suspensions})
    with atomic_path(target) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD, ssd_xml(desc, sources))
            for path in {wheelset_fmu, *fmus.values()}:
                z.write(path, f"resources/{path.name}")
    return target


#: Wheelset FMU backends (``build_fmu.py --backend``).
BACKENDS = fmu_backends


def build_wheelset_fmu(model: Model, target: str | Path, backend: str = "native",
                       platforms: tuple[str, ...] | None = None,
                       step: float | None = None) -> Path:
    """The free wheelset FMU of ``model`` (``--supports free``) at ``target``.

    Parameters
    ----------
    model : Model
    target : str or Path
    backend : str
        ``"native"`` (generated C, no Python at run time) or ``"pythonfmu"``.
    platforms : tuple of str, optional
        Native platforms to compile (default: every one of
        :class:`wheelset.fmu.native.NativeOptions`).
    step : float, optional
        The loop's communication step [s]: the FMU's default step, at which its speed
        table is built and checked, when the default-step rule gives it back exactly
        (1, 2 or 5 times a power of ten); otherwise the FMU keeps its own default.
    """
    from .fmu import FmuOptions, build_fmu, default_step, reduce_for_fmu
    from .reduction import ReductionOptions

    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
    reduced = reduce_for_fmu(model, ReductionOptions(supports="free"))
    options = FmuOptions()
    if step is not None:
        samples = options.samples_per_period * default_step(reduced) / step
        if math.isclose(default_step(reduced, samples), step, rel_tol=1e-12):
            options = dataclasses.replace(options, samples_per_period=samples)
    if backend == "pythonfmu":
        return build_fmu(reduced, target, options=options)
    from .fmu.native import NativeOptions, build_native_fmu

    native = NativeOptions() if platforms is None else NativeOptions(platforms=platforms)
    return build_native_fmu(reduced, target, options=options, native=native)[0]


def reduced_model_of(fmu: str | Path):
    """The reduced model a pythonfmu wheelset FMU steps, read from its resources."""
    from .fmu import MODEL_FILE
    from .reduction import statespace

    with tempfile.TemporaryDirectory(prefix="wheelset_fmu_model_") as tmp:
        with zipfile.ZipFile(fmu) as z:
            z.extract(f"resources/{MODEL_FILE}", tmp)
        return statespace.load(Path(tmp) / "resources" / MODEL_FILE)


# --------------------------------------------------------------------------- runs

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
    (:func:`recorded_outputs`) after every step (``progress``: a bar over the steps).

    The parameters are ``desc``'s (set as initial values over the package's own
    bindings), so one package runs any speed, rail or test pulse of its loop.

    Run it in a process that ends with :func:`wheelset.fmu.run_then_exit` (pythonfmu).
    """
    from libcosimpy.CosimExecution import CosimExecution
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
        ssd = extracted(ssp, tmp)
        execution = CosimExecution.from_ssp_file(str(ssd.parent), step_size=ns)
        index = {s.name.decode(): s.index for s in execution.slave_infos()}
        recorded = recorded_outputs(desc)
        refs = {}
        for element in recorded:
            table = {v.name.decode(): v.reference for v in execution.slave_variables(index[element])}
            refs[element] = [table[n] for n in recorded[element]]
        for element, values in parameter_bindings(desc).items():
            variables = {v.name.decode(): v.reference
                         for v in execution.slave_variables(index[element])}
            for name, value in values.items():
                if name in _INTEGER_KEYS:
                    execution.integer_initial_value(index[element], variables[name],
                                                    int(value))
                else:
                    execution.real_initial_value(index[element], variables[name],
                                                 float(value))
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
            p.type = "Integer" if name in _INTEGER_KEYS else "Real"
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
    the journals' outputs the rolling contact reads: hunting is their oscillation.

    Returns
    -------
    History
        ``wheelset.lateral``: the mean of the journals' ``d_y`` [m], the axle
        centreline midway between them; ``wheelset.yaw``: ``(d_right_x - d_left_x) /
        journal_span`` [rad], the rolling contact's yaw (about the track's z axis, up).

    Raises
    ------
    ValueError
        For a description without the rolling contact's geometry (two wheels, two
        journals).
    """
    if desc.contact_model != "rolling":
        raise ValueError(f"{desc.source}: contact_model {desc.contact_model!r}: the "
                         "wheelset's yaw is read as the rolling contact reads it")
    g = next(iter(rolling_geometry(desc.model).values()))
    left, right = g.left_journal, g.right_journal
    lateral = 0.5 * (history[f"{WHEELSET}.d_{left}_y"] + history[f"{WHEELSET}.d_{right}_y"])
    yaw = (history[f"{WHEELSET}.d_{right}_x"] - history[f"{WHEELSET}.d_{left}_x"]) \
        / g.parameters["journal_span"]
    return History(history.time, (LATERAL, YAW), np.column_stack([lateral, yaw]))


def monolithic_history(desc: SystemDescription, times: np.ndarray) -> History:
    """The monolithic finite-element reference at ``times`` with the same column names
    as a run (:func:`recorded_outputs`)."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    grid = np.concatenate([[0.0], np.asarray(times, float)])
    y = coupled.response(closed, grid)[1:]
    names = closed.system.output_names
    columns, out_names = [], []
    for element, outputs in recorded_outputs(desc).items():
        for n in outputs:
            if element == WHEELSET:
                key = n
            elif n in ("r_y", "r_z"):
                continue
            else:
                wheel_or_bearing = element.split("_", 1)[1]
                key = f"{wheel_or_bearing}.{n}"
            columns.append(y[:, names.index(key)])
            out_names.append(f"{element}.{n}")
    return History(np.asarray(times, float), tuple(out_names), np.column_stack(columns))


__all__ = ["History", "SystemDescription", "SystemDescriptionError", "build_ssp",
           "connections", "fmu_folder", "load_description", "monolithic_history", "parse_description",
           "run_fmpy", "run_libcosim", "ssd_xml", "wheelset_motion", "write_csv"]

