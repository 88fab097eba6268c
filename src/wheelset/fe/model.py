"""Model file (TOML) -> validated, immutable :class:`~.Model`.

The model file is the user's interface: everything the finite-element model needs,
in SI units.  Validation collects every problem it finds, each with its key path
(``sections[2].inner_diameter``), and raises a single :class:`~.ModelError` listing them
all, so a user fixes the whole file in one pass.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..exceptions import ModelError

DAMPING_FRAMES = ("rotating", "stationary")
SHAFT_THEORIES = ("euler-bernoulli", "timoshenko")
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material of the axle."""

    youngs_modulus: float  #: E [Pa]
    shear_modulus: float  #: G [Pa]
    density: float  #: rho [kg/m^3]


@dataclass(frozen=True)
class Damping:
    """Proportional damping ``B_s = a*M_s + b*K_s`` of the shaft (not the disks)."""

    mass_coefficient: float = 0.0  #: a [1/s]
    stiffness_coefficient: float = 0.0  #: b [s]
    frame: str = "rotating"  #: "rotating" (material damping) or "stationary"


@dataclass(frozen=True)
class ShaftTheory:
    """Beam theory of the shaft elements.

    ``euler-bernoulli`` (the paper's, the default): plane sections stay normal to the
    deflected axis, with rotary inertia.  ``timoshenko``: shear deformation as well, with
    the shear coefficient ``kappa`` given, or (None) Cowper's for each hollow circular
    section from Poisson's ratio ``E/(2G) - 1``.
    """

    theory: str = "euler-bernoulli"
    shear_coefficient: float | None = None  #: kappa [-]; None: Cowper's formula


@dataclass(frozen=True)
class Section:
    """A prismatic, possibly hollow, stretch of the axle."""

    length: float  #: [m]
    outer_diameter: float  #: [m]
    inner_diameter: float = 0.0  #: [m], 0 for a solid section


@dataclass(frozen=True)
class Disk:
    """A rigid disk (a wheel, a brake disk) attached at one axle position."""

    name: str
    position: float  #: [m] from x = 0
    mass: float  #: [kg]
    polar_inertia: float  #: I0 [kg m^2]
    diametral_inertia: float  #: I [kg m^2]
    rolling_radius: float | None = None  #: [m]; a disk with one is a wheel
    contact_offset: float = 0.0  #: [m] along x from the disk centre to the rolling circle

    @property
    def is_wheel(self) -> bool:
        return self.rolling_radius is not None


@dataclass(frozen=True)
class Bearing:
    """A linear bearing at one axle position.

    ``longitudinal_stiffness`` and ``vertical_stiffness`` (track frame, see
    :mod:`wheelset.fe.ports`) default to ``radial_stiffness``; a bearing where they differ is
    anisotropic, and the rotating-frame analysis refuses such a model.
    """

    name: str
    position: float  #: [m]
    radial_stiffness: float  #: [N/m]
    axial_stiffness: float = 0.0  #: [N/m]
    radial_damping: float = 0.0  #: [N s/m], stationary
    longitudinal_stiffness: float = math.nan  #: [N/m], track x (axle y); nan: radial
    vertical_stiffness: float = math.nan  #: [N/m], track z (axle z); nan: radial

    @property
    def stiffness_y(self) -> float:
        """Lateral stiffness along the axle y axis [N/m]."""
        k = self.longitudinal_stiffness
        return self.radial_stiffness if math.isnan(k) else k

    @property
    def stiffness_z(self) -> float:
        """Lateral stiffness along the axle z axis [N/m]."""
        k = self.vertical_stiffness
        return self.radial_stiffness if math.isnan(k) else k

    @property
    def is_isotropic(self) -> bool:
        return self.stiffness_y == self.stiffness_z


@dataclass(frozen=True)
class Model:
    """A validated wheelset model.  Build it with :func:`load_model` or :func:`parse_model`."""

    name: str
    description: str
    material: Material
    damping: Damping
    max_element_length: float  #: [m]
    speed_max: float  #: [rad/s]
    sections: tuple[Section, ...]
    disks: tuple[Disk, ...] = ()
    bearings: tuple[Bearing, ...] = ()
    shaft: ShaftTheory = ShaftTheory()
    source: str = "<memory>"  #: the file the model came from
    sha256: str = ""  #: SHA-256 of that file's bytes

    @property
    def length(self) -> float:
        """Total axle length [m]."""
        return math.fsum(s.length for s in self.sections)

    @property
    def wheels(self) -> tuple[Disk, ...]:
        return tuple(d for d in self.disks if d.is_wheel)

    @property
    def is_isotropic(self) -> bool:
        """Every support is axisymmetric, so the rotating frame is time-invariant."""
        return all(b.is_isotropic for b in self.bearings)


# --------------------------------------------------------------------------- parsing

_TOP_KEYS = {"name", "description", "material", "damping", "shaft", "mesh", "speed",
             "sections", "disks", "bearings"}
_TABLE_KEYS = {
    "material": ({"youngs_modulus", "shear_modulus", "density"}, set()),
    "damping": (set(), {"mass_coefficient", "stiffness_coefficient", "frame"}),
    "shaft": (set(), {"theory", "shear_coefficient"}),
    "mesh": ({"max_element_length"}, set()),
    "speed": ({"max"}, set()),
}
_ARRAY_KEYS = {
    "sections": ({"length", "outer_diameter"}, {"inner_diameter"}),
    "disks": ({"name", "position", "mass", "polar_inertia", "diametral_inertia"},
              {"rolling_radius", "contact_offset"}),
    "bearings": ({"name", "position", "radial_stiffness"},
                 {"axial_stiffness", "radial_damping", "longitudinal_stiffness",
                  "vertical_stiffness"}),
}


class _Problems:
    """Collects validation problems, each with its key path."""

    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.items.append(f"{path}: {message}")

    def number(self, table: dict, key: str, path: str, *, positive: bool = False,
               nonnegative: bool = False, default: float | None = None) -> float:
        """Read a finite real number, recording what is wrong with it."""
        where = f"{path}.{key}" if path else key
        if key not in table:
            if default is not None:
                return default
            return math.nan  # the missing key is reported by the key check
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(where, f"expected a number, found {value!r}")
            return math.nan
        value = float(value)
        if not math.isfinite(value):
            self.add(where, f"expected a finite number, found {value!r}")
        elif positive and value <= 0.0:
            self.add(where, f"expected a positive number, found {value!r}")
        elif nonnegative and value < 0.0:
            self.add(where, f"expected a non-negative number, found {value!r}")
        return value

    def keys(self, table: Any, path: str, required: set[str], optional: set[str]) -> bool:
        if not isinstance(table, dict):
            self.add(path, f"expected a table, found {type(table).__name__}")
            return False
        for key in sorted(required - table.keys()):
            self.add(f"{path}.{key}" if path else key, "missing required key")
        for key in sorted(table.keys() - required - optional):
            self.add(f"{path}.{key}" if path else key, "unknown key")
        return True


def load_model(path: str | Path) -> Model:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or Path
        TOML model file.

    Raises
    ------
    ModelError
        Naming the file and every problem found in it.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"{path}: cannot read model file ({exc.strerror})") from exc
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: not a valid TOML file: {exc}") from exc
    return parse_model(data, source=str(path), sha256=hashlib.sha256(raw).hexdigest())


def parse_model(data: dict, *, source: str = "<memory>", sha256: str = "") -> Model:
    """Validate a model given as the dictionary a TOML file parses to."""
    p = _Problems()
    p.keys(data, "", {"name", "material", "mesh", "speed", "sections"},
           _TOP_KEYS - {"name", "material", "mesh", "speed", "sections"})

    name = data.get("name", "")
    if "name" in data and (not isinstance(name, str) or not NAME_PATTERN.match(name)):
        p.add("name", f"expected an identifier of [a-z0-9_] starting with a letter, found {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        p.add("description", f"expected a string, found {description!r}")
        description = ""

    tables = {}
    for key, (required, optional) in _TABLE_KEYS.items():
        # A missing table is reported once, as a missing top-level key.
        table = data.get(key, {})
        tables[key] = table if key not in data or p.keys(table, key, required, optional) else {}

    mat = tables["material"]
    material = Material(
        youngs_modulus=p.number(mat, "youngs_modulus", "material", positive=True),
        shear_modulus=p.number(mat, "shear_modulus", "material", positive=True),
        density=p.number(mat, "density", "material", positive=True),
    )

    dmp = tables["damping"]
    frame = dmp.get("frame", "rotating")
    if frame not in DAMPING_FRAMES:
        p.add("damping.frame", f"expected one of {', '.join(map(repr, DAMPING_FRAMES))}, "
                               f"found {frame!r}")
    damping = Damping(
        mass_coefficient=p.number(dmp, "mass_coefficient", "damping", nonnegative=True,
                                  default=0.0),
        stiffness_coefficient=p.number(dmp, "stiffness_coefficient", "damping",
                                       nonnegative=True, default=0.0),
        frame=frame if isinstance(frame, str) else "rotating",
    )
    shaft = _shaft_theory(tables["shaft"], material, p)
    max_element_length = p.number(tables["mesh"], "max_element_length", "mesh", positive=True)
    speed_max = p.number(tables["speed"], "max", "speed", positive=True)

    raw_sections = data.get("sections", [])
    sections = tuple(_sections(raw_sections, p))
    # Positions are checked against the axle's length only when every section length is
    # sound: a bad one would report good disks and bearings "outside the shaft".
    sound = (isinstance(raw_sections, list) and len(sections) == len(raw_sections)
             and all(math.isfinite(s.length) and s.length > 0 for s in sections))
    length = math.fsum(s.length for s in sections) if sound else math.nan
    disks = tuple(_disks(data.get("disks", []), p, length))
    bearings = tuple(_bearings(data.get("bearings", []), p, length))

    seen: dict[str, str] = {}
    for kind, items in (("disks", disks), ("bearings", bearings)):
        for i, item in enumerate(items):
            where = f"{kind}[{i}]"
            if item.name in seen:
                p.add(f"{where}.name", f"duplicate name {item.name!r} (also {seen[item.name]}); "
                                       "disk and bearing names name the ports")
            seen.setdefault(item.name, where)

    if p.items:
        listing = "\n".join(f"  - {item}" for item in p.items)
        raise ModelError(f"{source}: {len(p.items)} problem(s) in the model file:\n{listing}",
                         problems=tuple(p.items))
    return Model(name=name, description=description, material=material, damping=damping,
                 max_element_length=max_element_length, speed_max=speed_max,
                 sections=sections, disks=disks, bearings=bearings, shaft=shaft,
                 source=source, sha256=sha256)


def _shaft_theory(table: dict, material: Material, p: _Problems) -> ShaftTheory:
    theory = table.get("theory", "euler-bernoulli")
    if theory not in SHAFT_THEORIES:
        p.add("shaft.theory", f"expected one of {', '.join(map(repr, SHAFT_THEORIES))}, "
                              f"found {theory!r}")
        theory = "euler-bernoulli"
    coefficient = None
    if "shear_coefficient" in table:
        coefficient = p.number(table, "shear_coefficient", "shaft", positive=True)
        if theory != "timoshenko":
            p.add("shaft.shear_coefficient", f"used only with theory = 'timoshenko', found "
                                             f"with theory = {theory!r}")
    elif theory == "timoshenko":
        e, g = material.youngs_modulus, material.shear_modulus
        if e > 0 and g > 0:  # a bad modulus is reported where it is
            nu = e / (2.0 * g) - 1.0
            if not -1.0 < nu < 0.5:
                p.add("material.shear_modulus",
                      f"Cowper's shear coefficient (shaft.theory = 'timoshenko' without "
                      f"shear_coefficient) needs Poisson's ratio E/(2G) - 1 between -1 and "
                      f"0.5, found {nu:.6g}")
    return ShaftTheory(theory=theory, shear_coefficient=coefficient)


def _array(value: Any, path: str, p: _Problems) -> list[dict]:
    if not isinstance(value, list):
        p.add(path, f"expected an array of tables ([[{path}]]), found {type(value).__name__}")
        return []
    return value


def _sections(raw: Any, p: _Problems):
    items = _array(raw, "sections", p)
    if isinstance(raw, list) and not items:
        p.add("sections", "expected at least one section")
    required, optional = _ARRAY_KEYS["sections"]
    for i, table in enumerate(items):
        path = f"sections[{i}]"
        if not p.keys(table, path, required, optional):
            continue
        length = p.number(table, "length", path, positive=True)
        outer = p.number(table, "outer_diameter", path, positive=True)
        inner = p.number(table, "inner_diameter", path, nonnegative=True, default=0.0)
        if math.isfinite(outer) and math.isfinite(inner) and inner >= outer > 0:
            p.add(f"{path}.inner_diameter",
                  f"expected below outer_diameter = {outer!r}, found {inner!r}")
        yield Section(length=length, outer_diameter=outer, inner_diameter=inner)


def _position(table: dict, path: str, p: _Problems, length: float) -> float:
    x = p.number(table, "position", path)
    if math.isfinite(x) and length > 0 and not 0.0 <= x <= length:
        p.add(f"{path}.position", f"expected within the shaft, 0 .. {length:.12g} m, "
                                  f"found {x!r}")
    return x


def _name(table: dict, path: str, p: _Problems) -> str:
    name = table.get("name", "")
    if "name" in table and (not isinstance(name, str) or not NAME_PATTERN.match(name)):
        p.add(f"{path}.name", f"expected an identifier of [a-z0-9_] starting with a letter, "
                              f"found {name!r}")
        return str(name)
    return name


def _disks(raw: Any, p: _Problems, length: float):
    required, optional = _ARRAY_KEYS["disks"]
    for i, table in enumerate(_array(raw, "disks", p)):
        path = f"disks[{i}]"
        if not p.keys(table, path, required, optional):
            continue
        rolling_radius = None
        if "rolling_radius" in table:
            rolling_radius = p.number(table, "rolling_radius", path, positive=True)
        elif "contact_offset" in table:
            p.add(f"{path}.contact_offset", "given without rolling_radius; only a wheel has "
                                            "a contact point")
        yield Disk(
            name=_name(table, path, p),
            position=_position(table, path, p, length),
            mass=p.number(table, "mass", path, positive=True),
            polar_inertia=p.number(table, "polar_inertia", path, nonnegative=True),
            diametral_inertia=p.number(table, "diametral_inertia", path, nonnegative=True),
            rolling_radius=rolling_radius,
            contact_offset=p.number(table, "contact_offset", path, default=0.0),
        )


def _bearings(raw: Any, p: _Problems, length: float):
    required, optional = _ARRAY_KEYS["bearings"]
    for i, table in enumerate(_array(raw, "bearings", p)):
        path = f"bearings[{i}]"
        if not p.keys(table, path, required, optional):
            continue
        yield Bearing(
            name=_name(table, path, p),
            position=_position(table, path, p, length),
            radial_stiffness=p.number(table, "radial_stiffness", path, nonnegative=True),
            axial_stiffness=p.number(table, "axial_stiffness", path, nonnegative=True,
                                     default=0.0),
            radial_damping=p.number(table, "radial_damping", path, nonnegative=True,
                                    default=0.0),
            longitudinal_stiffness=p.number(table, "longitudinal_stiffness", path,
                                            nonnegative=True, default=math.nan),
            vertical_stiffness=p.number(table, "vertical_stiffness", path,
                                        nonnegative=True, default=math.nan),
        )
