"""The closed-loop system's description file, and the loop's structure it implies.

A description file (``systems/closed_loop.toml``) names the wheelset model, the spin
speed, the communication step, and the contact and suspension parameters
(:func:`load_description`; every problem is reported with its location).  From it follow
the loop's elements, their connections, their parameter bindings and the outputs a run
records (:func:`connections`, :func:`parameter_bindings`, :func:`~.recorded_outputs`).

Causality (who computes what):

- ``wheelset`` (free variant): in ``F_{wheel}_{x,y,z}``, ``F_{bearing}_{x,y,z}``;
  out ``d_`` and ``v_`` of every contact point and journal.  ``omega`` is a parameter
  binding (held).
- ``contact_{wheel}``: in ``d_y, d_z, v_y, v_z`` of its wheel's contact point; out
  ``F_y, F_z``, the force **on the wheel**.  With ``contact_model = "rolling"`` (the
  rolling contact on a coned tread with linear creep forces, ``systems/hunting.toml``):
  in ``v_x, v_y, d_y, d_z`` of its wheel's contact point and the wheel's ``theta, psi,
  psi_rate, phi_rate``; out ``F_x, F_y, F_z`` (to ``F_{wheel}_{x,y,z}``), ``M_x, M_z``
  (to ``M_{wheel}_{x,z}``) and ``T`` (to ``T_{wheel}``).  ``[contact]`` may give
  ``crown_radius``, the rail head's crown radius [m]: the creep coefficients and the
  normal stiffness not given are then Kalker's and Hertz's for the ellipse under
  ``axle_load/2`` (:func:`wheelset.vehicle.kalker.creep_coefficients`; ``f33`` stays
  as given, default 0), as ``wheelset hunting --crown-radius`` computes them.  Not
  given, ``contact_angle`` is ``arctan(conicity)`` and ``yaw_gravitational_stiffness``
  is ``axle_load * r0 * tan(contact_angle)^2``.
- ``suspension_{bearing}``: in ``d_, v_`` of its journal; out ``F_{x,y,z}``, the force
  **on the axle from the axle box**.

With ``cut = "suspension"`` the contacts are inside the wheelset FMU.  Rolling contacts
(``build_fmu.py --supports free --contact rolling``): the wheelset rolls on them on a
perfect track and gives their loads ``F_rail_{wheel}_{x,y,z}``, ``M_rail_{wheel}_{x,z}``,
``T_rail_{wheel}``; there is no element under a wheel.  Spring contacts
(``build_fmu.py --supports free --contact linear``,
:mod:`wheelset.vehicle.embedded_contact`), which takes each wheel's rail
``r_{wheel}_{y,z}``, ``r_rate_{wheel}_{y,z}`` and gives the contact forces
``F_rail_{wheel}_{y,z}``; the rail comes from ``rail_{wheel}``, the contact component
with its springs and dampers at zero (:data:`RAIL_ONLY_ZEROS`): out ``r_y, r_z,
r_rate_y, r_rate_z``, the rate being its chord over the communication step
(``rate_chord``).  Only the suspension is then coupled by the master, and each
suspension extrapolates its force over the description's ``extrapolation``
communication steps (default 1.5 cut at the suspension, 0 at the contact;
:func:`coupling_parameters`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from ...exceptions import ModelError
from ...fe.model import Model, load_model
from ...fe.ports import TRACK_AXES
from ...fileio import read_toml
from .. import coupled, track

#: The wheelset FMU's element name in the system.
WHEELSET = "wheelset"

_TOP_KEYS = {"name", "model", "omega", "step", "stop_time", "contact_model", "contact",
             "suspension", "cut", "extrapolation"}
#: The contact's entries; its rail rate's chord is the cut's (:func:`coupling_parameters`).
_CONTACT_KEYS = {f.name for f in dataclasses.fields(track.ContactParameters)} - {
    "rolling_radius", "rate_chord"}
#: The rolling contact's geometry, set from the model file.
_ROLLING_GEOMETRY = ("rolling_radius", "semi_distance", "contact_offset", "side")
_ROLLING_KEYS = ({f.name for f in dataclasses.fields(track.RollingContactParameters)}
                 - set(_ROLLING_GEOMETRY)) | {"crown_radius"}
#: ``contact_model`` -> (component kind, parameter entries of ``[contact]``).
CONTACT_MODELS = {"spring": ("contact", _CONTACT_KEYS),
                  "rolling": ("rolling_contact", _ROLLING_KEYS)}
#: The suspension's entries; its extrapolation is the description's ``extrapolation``.
_SUSPENSION_KEYS = {f.name for f in dataclasses.fields(track.SuspensionParameters)} - {
    "extrapolation"}
#: Communication steps the suspension forces are extrapolated over in a loop cut at the
#: suspension unless the description says otherwise: a fixed-step master passes every
#: value one step late, and the wheelset holds the force over the next step, so the
#: force it holds is of the motion 1.5 steps before the step's middle
#: (:class:`wheelset.vehicle.track.SuspensionParameters`, docs/coupling.md).
SUSPENSION_CUT_EXTRAPOLATION = 1.5
#: Contact parameters that are FMU ``Integer`` variables (the others are ``Real``).
INTEGER_KEYS = {f.name for f in dataclasses.fields(track.ContactParameters)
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
        Wheel name -> :class:`wheelset.vehicle.track.ContactParameters` (or
        :class:`wheelset.vehicle.track.RollingContactParameters` for ``contact_model``
        ``"rolling"``).
    suspensions : dict
        Bearing name -> :class:`wheelset.vehicle.track.SuspensionParameters`.
    contact_model : str
        ``"spring"``: spring and damper on an irregular rail; ``"rolling"``: linear
        creep forces.
    cut : str
        Where the co-simulation cuts the loop (:data:`wheelset.vehicle.coupled.CUTS`):
        ``"contact"`` (contact components outside the wheelset FMU) or ``"suspension"``
        (the spring contact inside it, the rail components feeding it).
    extrapolation : float or None
        Communication steps the suspensions extrapolate their forces over
        (:class:`wheelset.vehicle.track.SuspensionParameters`); None: the cut's,
        :data:`SUSPENSION_CUT_EXTRAPOLATION` cut at the suspension, 0 at the contact.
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
    cut: str = "contact"
    extrapolation: float | None = None

    @property
    def loop(self) -> coupled.Loop:
        """The same attachments for the monolithic reference (spring contacts; the
        rolling contact's reference is :mod:`wheelset.vehicle.hunting`), with the
        coupling parameters of the cut (:func:`coupling_parameters`)."""
        if self.contact_model != "spring":
            raise ValueError(f"{self.source}: contact_model {self.contact_model!r}: the "
                             "monolithic loop has spring contacts only; see "
                             "wheelset.vehicle.hunting")
        contacts, suspensions = coupling_parameters(self)
        return coupled.Loop(contacts, suspensions, self.omega, self.cut)


def coupling_parameters(desc: SystemDescription) -> tuple[dict, dict]:
    """``(contacts, suspensions)`` of ``desc`` with what its cut sets for the master's
    sake, the physics unchanged: cut at the suspension, each rail gives its chord over
    the communication step (``rate_chord``), and the suspensions extrapolate their
    forces over ``desc.extrapolation`` steps (None: :data:`SUSPENSION_CUT_EXTRAPOLATION`
    cut at the suspension, 0 at the contact)."""
    inside = desc.cut == "suspension"
    steps = desc.extrapolation
    if steps is None:
        steps = SUSPENSION_CUT_EXTRAPOLATION if inside else 0.0
    contacts = {w: dataclasses.replace(p, rate_chord=desc.step)
                if inside and desc.contact_model == "spring" else p
                for w, p in desc.contacts.items()}
    suspensions = {b: dataclasses.replace(p, extrapolation=float(steps))
                   for b, p in desc.suspensions.items()}
    return contacts, suspensions


def cut_problem(cut, contact_model: str) -> str | None:
    """What is wrong with cutting a loop of ``contact_model`` at ``cut``, or None."""
    if cut not in coupled.CUTS:
        return f"expected one of {', '.join(coupled.CUTS)}, found {cut!r}"
    return None


def rolling_inside(desc: SystemDescription) -> bool:
    """True for a rolling-contact system cut at the suspension: the wheelset FMU rolls
    on its contacts inside (:func:`wheelset.vehicle.embedded_contact.rolling_fmu_model`),
    the track is perfect, and nothing but the suspensions is coupled."""
    return desc.contact_model == "rolling" and desc.cut == "suspension"


def load_description(path: str | Path) -> SystemDescription:
    """Read and validate a system description file (TOML).

    Raises
    ------
    SystemDescriptionError
        Naming the file and every problem found in it.
    """
    path = Path(path)
    data = read_toml(path, "system description", SystemDescriptionError)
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
    extrapolation = number("extrapolation") if "extrapolation" in data else None
    if extrapolation is not None and extrapolation < 0:
        problems.append(f"extrapolation: expected a non-negative number of communication "
                        f"steps, found {extrapolation!r}")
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
    cut = data.get("cut", "contact")
    problem = cut_problem(cut, contact_model)
    if problem:
        problems.append(f"cut: {problem}")
        cut = "contact"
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
        try:
            contact_params = {w: track.RollingContactParameters(
                **geometry[w].parameters, **_rolling_values(values, geometry[w]))
                for w, values in contacts.items()}
        except ValueError as exc:  # Hertz's or Kalker's range
            raise SystemDescriptionError(f"{source}: contact: {exc}", (str(exc),)) from exc
    else:
        contact_params = {w: track.ContactParameters(
            rolling_radius=wheels[w].rolling_radius, **values) for w, values in contacts.items()}
    suspension_params = {b: track.SuspensionParameters(**values)
                         for b, values in suspensions.items()}
    return SystemDescription(name=name, source=source, model=model, omega=omega, step=step,
                             stop_time=stop, contacts=contact_params,
                             suspensions=suspension_params, contact_model=contact_model,
                             cut=cut, extrapolation=extrapolation)


@dataclass(frozen=True)
class RollingGeometry:
    """Where one wheel of a two-wheel, two-journal wheelset rolls, from its model file.

    Attributes
    ----------
    parameters : dict
        The :class:`wheelset.vehicle.track.RollingContactParameters` geometry entries:
        ``rolling_radius``, ``semi_distance`` (half the distance between the contact
        points), ``contact_offset`` [m] and ``side`` (+1 left, the wheel at the
        smaller axle ``x``; -1 right).
    journal : str
        The bearing on this wheel's side.
    left_journal, right_journal : str
        The bearings at the smaller and the larger axle ``x``.
    journal_span : float
        The distance between them [m] (the wheelset's yaw from their longitudinal
        displacements).
    """

    parameters: dict
    journal: str
    left_journal: str
    right_journal: str
    journal_span: float


def rolling_geometry(model: Model) -> dict[str, RollingGeometry]:
    """Wheel name -> :class:`RollingGeometry` of a model with two wheels and two bearings
    (the same geometry as :func:`wheelset.vehicle.hunting.wheel_geometry`)."""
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
                            contact_offset=wheel.contact_offset, side=side),
            journal=journal.name, left_journal=left_b.name, right_journal=right_b.name,
            journal_span=span)
    return out


def _rolling_values(values: dict, geometry: RollingGeometry) -> dict:
    """A rolling contact's ``[contact]`` entries with the derived ones filled in: the
    creep coefficients from ``crown_radius``, the contact angle and the yaw
    gravitational stiffness from the conicity (see the module's docstring)."""
    values = dict(values)
    crown = values.pop("crown_radius", None)
    defaults = track.RollingContactParameters()
    load = values.get("axle_load", defaults.axle_load)
    r0 = geometry.parameters["rolling_radius"]
    if crown is not None:
        from ..kalker import creep_coefficients

        found = creep_coefficients(0.5 * load, r0, crown)
        for key, value in (("longitudinal_creep", found.f11), ("lateral_creep", found.f22),
                           ("spin_creep", found.f23),
                           ("normal_stiffness", found.hertz.normal_stiffness)):
            values.setdefault(key, value)
    angle = values.setdefault("contact_angle",
                              math.atan(values.get("conicity", defaults.conicity)))
    values.setdefault("yaw_gravitational_stiffness", load * r0 * math.tan(angle) ** 2)
    return values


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
        elif key in INTEGER_KEYS:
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


def rail_element(wheel: str) -> str:
    return f"rail_{wheel}"


#: The rail outputs of a contact component, and the rail inputs of a wheelset with its
#: contact inside that they feed (``{wheel}`` filled in), in the order of
#: :data:`wheelset.vehicle.coupled.RAIL_CHANNELS`.
RAIL_CONNECTORS = (("r_y", "r_{wheel}_y"), ("r_z", "r_{wheel}_z"),
                   ("r_rate_y", "r_rate_{wheel}_y"), ("r_rate_z", "r_rate_{wheel}_z"))


def wheel_element(desc: SystemDescription, wheel: str) -> str:
    """The element under ``wheel``: its contact (cut at the contact) or its rail (cut at
    the suspension)."""
    return rail_element(wheel) if desc.cut == "suspension" else contact_element(wheel)


def wheel_elements(desc: SystemDescription) -> dict[str, str]:
    """Wheel -> the element under it (:func:`wheel_element`); none for the rolling
    contact inside the wheelset FMU (:func:`rolling_inside`: a perfect track)."""
    return {} if rolling_inside(desc) else {w: wheel_element(desc, w) for w in desc.contacts}


def elements(desc: SystemDescription) -> list[str]:
    """The system's elements: the wheelset, the elements under the wheels
    (:func:`wheel_elements`), a suspension per journal."""
    return ([WHEELSET] + list(wheel_elements(desc).values())
            + [suspension_element(b) for b in desc.suspensions])


def connections(desc: SystemDescription) -> list[tuple[str, str, str, str]]:
    """Every connection ``(start element, start connector, end element, end connector)``,
    output to input."""
    out = []
    if desc.contact_model == "rolling" and not rolling_inside(desc):
        for wheel in desc.contacts:
            c = contact_element(wheel)
            out += [(WHEELSET, port, c, name) for name, port
                    in zip(track.ROLLING_INPUTS, track.rolling_law_ports(wheel))]
            out += [(c, name, WHEELSET, track.wheel_port(name, wheel))
                    for name in track.ROLLING_OUTPUTS]
    for wheel in desc.contacts if desc.cut == "suspension" and desc.contact_model == "spring" \
            else ():
        out += [(rail_element(wheel), rail, WHEELSET, port.format(wheel=wheel))
                for rail, port in RAIL_CONNECTORS]
    for wheel in desc.contacts if desc.contact_model == "spring" and desc.cut == "contact" \
            else ():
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


#: A contact component's springs and dampers, set to zero where it serves as the rail of
#: a loop cut at the suspension (the contact is inside the wheelset FMU there).
RAIL_ONLY_ZEROS = ("lateral_stiffness", "lateral_damping", "vertical_stiffness",
                   "vertical_damping")


def parameter_bindings(desc: SystemDescription) -> dict[str, dict[str, float | int]]:
    """Element -> {variable: value} set before initialization."""
    bindings = {WHEELSET: {"omega": desc.omega}}
    contacts, suspensions = coupling_parameters(desc)
    for wheel, params in contacts.items() if wheel_elements(desc) else ():
        values = {"omega": desc.omega, **dataclasses.asdict(params)}
        if desc.cut == "suspension":  # the contact component as the rail alone
            values.update({key: 0.0 for key in RAIL_ONLY_ZEROS})
        bindings[wheel_element(desc, wheel)] = values
    for bearing, params in suspensions.items():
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
        if desc.cut == "suspension":  # the contact inside: its forces and motion
            out[WHEELSET] += [f"F_rail_{wheel}_{axis}" for axis in "yz"]
            out[WHEELSET] += [f"{kind}_{wheel}_{axis}" for kind in "dv" for axis in "yz"]
        else:
            out[contact_element(wheel)] += ["r_y", "r_z"]
    if rolling_inside(desc):  # the contact inside: each wheel's motion and its loads
        for wheel in desc.contacts:
            out[WHEELSET] += [*track.rolling_law_ports(wheel), *track.rolling_outputs(wheel)]
    return out
