"""The closed loop's SSP 1.0 package: its FMUs and ``SystemStructure.ssd``.

The component FMUs are native (C) by default, pythonfmu on request
(:data:`COMPONENT_BACKENDS`).

:func:`build_ssp` builds one wheel-rail contact FMU and one primary-suspension FMU type
(:mod:`wheelset.vehicle.components`) and writes the package (``.ssp``:
``SystemStructure.ssd`` and the FMUs under ``resources/``) with one component instance
per wheel and per journal, their connections and their parameter bindings
(:mod:`wheelset.vehicle.system.description`); :func:`build_wheelset_fmu` builds the free wheelset FMU it
carries.  The FMUs a package is built from live in its own folder (:func:`fmu_folder`,
``build/closed_loop/`` for ``build/closed_loop.ssp``): a system's FMUs, built for its
step, never replace those of another system or of ``build_fmu.py``.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from ...fe.model import Model
from ...fileio import atomic_path
from ...fmu import BACKENDS as fmu_backends
from .description import (CONTACT_MODELS, INTEGER_KEYS, WHEELSET, SystemDescription,
                          connections, elements, parameter_bindings, recorded_outputs,
                          rolling_inside, suspension_element, wheel_elements)

SSD = "SystemStructure.ssd"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
#: The annotation type by which OMSimulator reads its master algorithm from an SSD.
OMS_ANNOTATION = "org.openmodelica"


def connector_units(desc: SystemDescription) -> dict[str, dict[str, str]]:
    """Element -> {variable: unit} of every variable of the system's FMUs, as each FMU
    declares it: the free wheelset's ports (:func:`wheelset.fe.ports.build_ports`) and
    ``omega``, each component's :attr:`~wheelset.vehicle.components.Component.units`."""
    from ...fe.assembly import build_mesh
    from ...fe.ports import build_ports
    from .. import embedded_contact, track
    from ..components import COMPONENTS

    ports = build_ports(desc.model, build_mesh(desc.model), "free")
    wheelset = {"omega": "rad/s",
                **dict(zip(ports.input_names, ports.input_units)),
                **dict(zip(ports.output_names, ports.output_units))}
    contact = COMPONENTS[CONTACT_MODELS[desc.contact_model][0]].units
    units = {WHEELSET: wheelset}
    if rolling_inside(desc):  # the rolling contact inside: its loads
        for wheel in desc.contacts:
            wheelset.update(zip(track.rolling_outputs(wheel), track.ROLLING_LOAD_UNITS))
    elif desc.cut == "suspension":  # the contact inside: its rail inputs, force outputs
        for wheel in desc.contacts:
            wheelset.update(zip(embedded_contact.rail_inputs(wheel),
                                embedded_contact.RAIL_UNITS))
            wheelset.update({name: "N" for name in embedded_contact.force_outputs(wheel)})
    units.update({element: contact for element in wheel_elements(desc).values()})
    units.update({suspension_element(b): COMPONENTS["suspension"].units
                  for b in desc.suspensions})
    return units


def ssd_xml(desc: SystemDescription, sources: dict[str, str]) -> bytes:
    """``SystemStructure.ssd`` (SSP 1.0) of the closed loop; ``sources`` maps each
    element to its FMU inside the package (``resources/...``).  Every connector carries
    its FMU variable's unit (:func:`connector_units`), defined in the SSD's
    ``ssd:Units`` by its SI base-unit exponents, as in the FMUs."""
    from ..components import UNIT_DEFINITIONS

    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)

    def q(prefix, tag):
        return f"{{{NS[prefix]}}}{tag}"

    def simulation_information(parent, **attributes):
        """OMSimulator's ``oms:SimulationInformation`` in its annotation of ``parent``."""
        annotation = ET.SubElement(ET.SubElement(parent, q("ssd", "Annotations")),
                                   q("ssc", "Annotation"), type=OMS_ANNOTATION)
        return ET.SubElement(ET.SubElement(annotation, q("oms", "Annotations")),
                             q("oms", "SimulationInformation"), attributes)

    root = ET.Element(q("ssd", "SystemStructureDescription"), version="1.0", name=desc.name)
    system = ET.SubElement(root, q("ssd", "System"), name=desc.name)
    element_list = ET.SubElement(system, q("ssd", "Elements"))
    links = connections(desc)
    connectors: dict[str, dict[str, str]] = {}
    for start, sc, end, ec in links:
        connectors.setdefault(start, {})[sc] = "output"
        connectors.setdefault(end, {})[ec] = "input"
    for element, names in recorded_outputs(desc).items():
        for n in names:
            connectors.setdefault(element, {})[n] = "output"
    bindings = parameter_bindings(desc)
    units = connector_units(desc)
    used = set()
    for element in elements(desc):
        comp = ET.SubElement(element_list, q("ssd", "Component"), name=element,
                             source=sources[element], type="application/x-fmu-sharedlibrary")
        conns = ET.SubElement(comp, q("ssd", "Connectors"))
        for name, kind in connectors.get(element, {}).items():
            c = ET.SubElement(conns, q("ssd", "Connector"), name=name, kind=kind)
            ET.SubElement(c, q("ssc", "Real"), unit=units[element][name])
            used.add(units[element][name])
        pbs = ET.SubElement(comp, q("ssd", "ParameterBindings"))
        values = ET.SubElement(ET.SubElement(pbs, q("ssd", "ParameterBinding")),
                               q("ssd", "ParameterValues"))
        # One name for every element's set: a host that applies one named set per run
        # (ecos: --parameterSet NAME) applies them all; the others apply every binding.
        pset = ET.SubElement(values, q("ssv", "ParameterSet"), version="1.0",
                             name=desc.name)
        params = ET.SubElement(pset, q("ssv", "Parameters"))
        for name, value in bindings[element].items():
            p = ET.SubElement(params, q("ssv", "Parameter"), name=name)
            if isinstance(value, int) and not isinstance(value, bool) and name in INTEGER_KEYS:
                ET.SubElement(p, q("ssv", "Integer"), value=str(value))
            else:
                ET.SubElement(p, q("ssv", "Real"), value=repr(float(value)))
    conn_el = ET.SubElement(system, q("ssd", "Connections"))
    for start, sc, end, ec in links:
        ET.SubElement(conn_el, q("ssd", "Connection"), startElement=start, startConnector=sc,
                      endElement=end, endConnector=ec)
    # OMSimulator adds a system only with its master algorithm named in its own
    # annotation (without, the import fails): its fixed-step master at the loop's step,
    # the algorithm every other host applies.  Hosts ignore annotations of other types.
    ET.SubElement(simulation_information(system), q("oms", "FixedStepMaster"),
                  description="oms-ma",
                  stepSize=repr(desc.step), relativeTolerance="1e-06",
                  absoluteTolerance="1e-06")
    definitions = ET.SubElement(root, q("ssd", "Units"))
    for name in sorted(used):
        unit = ET.SubElement(definitions, q("ssc", "Unit"), name=name)
        ET.SubElement(unit, q("ssc", "BaseUnit"),
                      {k: str(v) for k, v in UNIT_DEFINITIONS[name].items()})
    experiment = ET.SubElement(root, q("ssd", "DefaultExperiment"), startTime="0.0",
                               stopTime=repr(desc.stop_time))
    # OMSimulator reads its result settings from its annotation here and warns of
    # "deprecated content" without one: every step recorded, to the system's name.
    simulation_information(experiment, resultFile=f"{desc.name}_res.csv",
                           loggingInterval="0.0", bufferSize="1")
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


#: How the component FMUs are built: ``native`` (C,
#: :mod:`~wheelset.vehicle.native_components`) or ``pythonfmu``.
COMPONENT_BACKENDS = ("native", "pythonfmu")


def component_fmu_name(kind: str, components: str) -> str:
    """The file name of a component FMU in a package.

    Examples
    --------
    >>> component_fmu_name("suspension", "native"), component_fmu_name("contact", "pythonfmu")
    ('primary_suspension_native.fmu', 'wheel_rail_contact.fmu')
    """
    from ..native_components import NATIVE_KINDS

    stem = {"contact": "wheel_rail_contact", "rolling_contact": "rolling_contact",
            "suspension": "primary_suspension"}[kind]
    native = components == "native" and kind in NATIVE_KINDS
    return f"{stem}_native.fmu" if native else f"{stem}.fmu"


def build_component_fmu(kind: str, target: Path, step: float, components: str,
                        platforms: tuple[str, ...] | None = None) -> Path:
    """Build one component FMU with the ``components`` backend (native where the kind
    has a native model)."""
    from ..components import build_component
    from ..native_components import NATIVE_KINDS, build_native_component

    if components not in COMPONENT_BACKENDS:
        raise ValueError(f"components: expected one of {', '.join(COMPONENT_BACKENDS)}, "
                         f"found {components!r}")
    if components == "native" and kind in NATIVE_KINDS:
        return build_native_component(kind, target, step=step, platforms=platforms)
    return build_component(kind, target, step=step)


def build_ssp(desc: SystemDescription, target: str | Path, wheelset_fmu: str | Path,
              component_dir: str | Path | None = None, components: str = "native",
              platforms: tuple[str, ...] | None = None) -> Path:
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
    components : str
        :data:`COMPONENT_BACKENDS`: native (default) or pythonfmu component FMUs.
    platforms : tuple of str, optional
        Platforms of the native components (default every one).
    """
    target = Path(target)
    component_dir = Path(component_dir) if component_dir else fmu_folder(target)
    contact_kind = CONTACT_MODELS[desc.contact_model][0]
    fmus = {"contact": component_dir / component_fmu_name(contact_kind, components),
            "suspension": component_dir / component_fmu_name("suspension", components)}
    if not wheel_elements(desc):  # the contact inside, on a perfect track
        del fmus["contact"]
    for kind, path in fmus.items():
        build_component_fmu(contact_kind if kind == "contact" else kind, path, desc.step,
                            components, platforms)
    wheelset_fmu = Path(wheelset_fmu)
    sources = {WHEELSET: f"resources/{wheelset_fmu.name}"}
    sources.update({element: f"resources/{fmus['contact'].name}"
                    for element in wheel_elements(desc).values()})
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
                       step: float | None = None, contacts: dict | None = None,
                       omega: float | None = None) -> Path:
    """The free wheelset FMU of ``model`` (``--supports free``) at ``target``; with
    ``contacts`` (wheel -> :class:`~wheelset.vehicle.track.ContactParameters`), standing
    on them (``--contact linear``, :mod:`wheelset.vehicle.embedded_contact`; native
    backend only); with rolling ones (wheel ->
    :class:`~wheelset.vehicle.track.RollingContactParameters`), rolling on them from
    :data:`~wheelset.vehicle.embedded_contact.MIN_TRAVEL_SPEED` up, ``omega`` [rad/s]
    its start (``--contact rolling``).

    Parameters
    ----------
    model : Model
    target : str or Path
    backend : str
        ``"native"`` (generated C, no Python at run time) or ``"pythonfmu"``.
    platforms : tuple of str, optional
        Native platforms to compile (default: every one of
        :class:`~.NativeOptions`).
    step : float, optional
        The loop's communication step [s]: the FMU's default step, at which its speed
        table is built and checked, when the default-step rule gives it back exactly
        (1, 2 or 5 times a power of ten); otherwise the FMU keeps its own default.
    """
    from ...fmu import FmuOptions, build_fmu, default_step, reduce_for_fmu
    from ...reduction import ReductionOptions

    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, found {backend!r}")
    reduced = reduce_for_fmu(model, ReductionOptions(supports="free"))
    if contacts:
        from .. import embedded_contact
        from ..track import RollingContactParameters

        if all(isinstance(p, RollingContactParameters) for p in contacts.values()):
            reduced = embedded_contact.rolling_fmu_model(
                reduced, contacts, embedded_contact.MIN_TRAVEL_SPEED, omega)
        else:
            reduced = embedded_contact.with_contact(reduced,
                                                    embedded_contact.contact_laws(contacts))
    options = FmuOptions()
    if step is not None:
        samples = options.samples_per_period * default_step(reduced) / step
        if math.isclose(default_step(reduced, samples), step, rel_tol=1e-12):
            options = dataclasses.replace(options, samples_per_period=samples)
    if backend == "pythonfmu":
        return build_fmu(reduced, target, options=options)
    from ...fmu.native import NativeOptions, build_native_fmu

    native = NativeOptions() if platforms is None else NativeOptions(platforms=platforms)
    return build_native_fmu(reduced, target, options=options, native=native)[0]


def reduced_model_of(fmu: str | Path):
    """The reduced model a pythonfmu wheelset FMU steps, read from its resources."""
    from ...fmu import MODEL_FILE
    from ...reduction import statespace

    with tempfile.TemporaryDirectory(prefix="wheelset_fmu_model_") as tmp:
        with zipfile.ZipFile(fmu) as z:
            z.extract(f"resources/{MODEL_FILE}", tmp)
        return statespace.load(Path(tmp) / "resources" / MODEL_FILE)
