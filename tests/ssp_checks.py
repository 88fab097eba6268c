"""Checks of an SSP package's ``SystemStructure.ssd`` against the FMUs it carries."""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _fmu_units(fmu: Path) -> tuple[dict[str, str], dict[str, dict[str, int]]]:
    """The FMU's own declarations, read from its model description: variable -> unit,
    and unit -> its base-unit exponents (the non-zero ones)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = {}
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        real = sv.find("Real")
        if real is not None and real.get("unit") is not None:
            variables[sv.get("name")] = real.get("unit")
    definitions = {}
    for unit in root.find("UnitDefinitions").findall("Unit"):
        base = unit.find("BaseUnit")
        definitions[unit.get("name")] = {k: int(base.get(k)) for k in _EXPONENTS
                                         if base is not None and base.get(k) not in
                                         (None, "0")}
    return variables, definitions


def assert_connectors_carry_the_fmus_units(ssp: Path) -> int:
    """Every connector's unit is its FMU variable's, every connection joins equal units,
    and every unit is defined in the SSD with the FMU's base-unit exponents.  Returns the
    number of connections checked."""
    with zipfile.ZipFile(ssp) as z, tempfile.TemporaryDirectory() as tmp:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        z.extractall(tmp)
        system = root.find("ssd:System", SSD_NS)
        connector_units, fmu_definitions = {}, {}
        for component in system.find("ssd:Elements", SSD_NS).findall("ssd:Component", SSD_NS):
            name = component.get("name")
            declared, definitions = _fmu_units(Path(tmp) / component.get("source"))
            fmu_definitions.update(definitions)
            for connector in component.find("ssd:Connectors", SSD_NS):
                real = connector.find("ssc:Real", SSD_NS)
                unit = real.get("unit")
                variable = connector.get("name")
                assert unit == declared[variable], (name, variable, unit, declared[variable])
                connector_units[name, variable] = unit
    ssd_definitions = {}
    for unit in root.find("ssd:Units", SSD_NS).findall("ssc:Unit", SSD_NS):
        base = unit.find("ssc:BaseUnit", SSD_NS)
        ssd_definitions[unit.get("name")] = {k: int(v) for k, v in base.attrib.items()
                                             if v != "0"}
    used = set(connector_units.values())
    assert set(ssd_definitions) == used, (set(ssd_definitions) ^ used)
    for unit in used:
        assert ssd_definitions[unit] == fmu_definitions[unit], unit
    count = 0
    for c in system.find("ssd:Connections", SSD_NS).findall("ssd:Connection", SSD_NS):
        start = connector_units[c.get("startElement"), c.get("startConnector")]
        end = connector_units[c.get("endElement"), c.get("endConnector")]
        assert start == end, (c.attrib, start, end)
        count += 1
    return count


def without_initial_dependencies(ssp: Path, out: Path, element: str = "wheelset") -> Path:
    """A copy of the package ``ssp`` at ``out`` whose ``element``'s FMU lists its
    ``InitialUnknowns`` without ``dependencies`` (which FMI 2.0 reads as "depends on every
    known", inputs included): the FMU as it was before its dependencies were declared."""
    import io
    import re

    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        source = next(c.get("source") for c in root.iter(f"{{{SSD_NS['ssd']}}}Component")
                      if c.get("name") == element)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as copy:
            for item in z.infolist():
                data = z.read(item.filename)
                if item.filename == source:
                    fmu, changed = zipfile.ZipFile(io.BytesIO(data)), io.BytesIO()
                    with zipfile.ZipFile(changed, "w", zipfile.ZIP_DEFLATED) as target:
                        for entry in fmu.infolist():
                            content = fmu.read(entry.filename)
                            if entry.filename == "modelDescription.xml":
                                head, tail = content.decode().split("<InitialUnknowns>")
                                tail = re.sub(r' dependencies(Kind)?="[^"]*"', "", tail)
                                content = (head + "<InitialUnknowns>" + tail).encode()
                            target.writestr(entry, content)
                    data = changed.getvalue()
                copy.writestr(item, data)
    return out
