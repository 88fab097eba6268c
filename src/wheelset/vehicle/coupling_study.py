"""The closed loop's checks against the monolithic reference: convergence with the
communication step, closed-loop poles identified from a co-simulation, the largest
stable step and what sets it.

- Convergence: the largest difference between a run and the monolithic response
  (:func:`wheelset.vehicle.coupled.response`) over the compared columns, each relative to its own
  peak (:func:`difference`); its order is the slope of ``log(error)`` over ``log(h)``
  (:func:`observed_order`).
- Poles: a test excitation (Hann pulses of the rails, no profile, :func:`pulse_test`),
  ERA (:func:`wheelset.fmu.identify.era`) on the wheelset's outputs of the free response,
  matched one to one to the monolithic eigenvalues below ``frequency_limit``
  (:func:`identify_poles`); which modes the pulse excites is predicted from the
  monolithic model's modal decomposition, not read off the identification.
- Stable step: explicit coupling feeds the contact force back two communication steps
  after the motion it answers (:mod:`wheelset.vehicle.cosim`), so the stiff contact spring on the
  light wheel limits the step.  :func:`single_mass_stable_step` gives the limit of one
  mass ``m`` on a spring ``k`` and damper ``c`` coupled the same way; with ``m`` the
  contact point's apparent mass (:func:`apparent_mass`: ``1/(C_v B)``, the response of
  its velocity to a force step) it predicts the limit of the whole loop.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import coupled, cosim, track
from ..fe.eigen import match_eigenvalues
from ..fmu.validation import PoleMatch, ValidationOptions, match_poles
from ..fmu.identify import EraOptions, IdentifiedPoles, era
from ..reduction.stepping import zoh


@dataclass(frozen=True)
class StudyOptions:
    """Choices of the pole identification.

    Attributes
    ----------
    pulse_vertical, pulse_lateral : float
        Rail pulse heights under the left wheel [m]; the right wheel's are
        ``-right_ratio`` times them, so that symmetric and antisymmetric modes are both
        excited.
    pulse_longitudinal : float
        Longitudinal pulse of the bogie frame above the left journal [m] (the right
        one's ``-right_ratio`` times it): at standstill the only way in to the modes of
        the longitudinal plane.
    right_ratio : float
    pulse_duration : float
        [s]
    settle : float
        Time after the pulse before the first sample given to ERA [s].
    record : float
        Length of the record given to ERA [s].
    sample_interval : float
        ERA's sample interval [s] (a multiple of the communication step).
    frequency_limit : float
        Modes below this are checked [Hz].
    frequency_target, decay_target : float
        Relative error targets.
    observable : float
        Predicted relative amplitude below which a mode counts as not excited.
    negligible : float
        Outputs whose peak is below this times the largest of their kind are round-off
        and left out of the identification (:func:`era_columns`).
    era : EraOptions
    """

    pulse_vertical: float = 1e-5
    pulse_lateral: float = 1e-5
    pulse_longitudinal: float = 1e-3
    right_ratio: float = 0.6
    pulse_duration: float = 1e-3
    settle: float = 4e-3
    record: float = 0.05
    sample_interval: float = 1e-4
    frequency_limit: float = 200.0
    frequency_target: float = 1e-3
    decay_target: float = 5e-2
    observable: float = 1e-4
    negligible: float = 1e-8
    era: EraOptions = EraOptions(rows=40, columns=900)


def pulse_test(desc, options: StudyOptions = StudyOptions()):
    """``desc`` with the rail profiles removed and the test pulses of ``options``."""
    suspensions = {}
    for i, (bearing, params) in enumerate(desc.suspensions.items()):
        sign = 1.0 if i == 0 else -options.right_ratio
        suspensions[bearing] = dataclasses.replace(
            params, pulse_x=sign * options.pulse_longitudinal, pulse_y=0.0, pulse_z=0.0,
            pulse_duration=options.pulse_duration)
    contacts = {}
    for i, (wheel, params) in enumerate(desc.contacts.items()):
        sign = 1.0 if i == 0 else -options.right_ratio
        contacts[wheel] = dataclasses.replace(
            params, spectrum_vertical=0.0, spectrum_lateral=0.0, harmonic_vertical=0.0,
            harmonic_lateral=0.0, pulse_vertical=sign * options.pulse_vertical,
            pulse_lateral=sign * options.pulse_lateral,
            pulse_duration=options.pulse_duration)
    stop = options.pulse_duration + options.settle + options.record
    return dataclasses.replace(desc, contacts=contacts, suspensions=suspensions,
                               stop_time=stop)


def difference(run, reference, names) -> float:
    """``max_t |run - reference|`` over ``max_t |reference|``, the largest over
    ``names`` (columns of both histories, on the same times)."""
    if not np.allclose(run.time, reference.time, rtol=1e-12, atol=1e-15):
        raise ValueError("difference: the histories have different times")
    worst = 0.0
    for name in names:
        ref = reference[name]
        worst = max(worst, float(np.max(np.abs(run[name] - ref)) / np.max(np.abs(ref))))
    return worst


def observed_order(steps, errors) -> float:
    """Slope of ``log(error)`` over ``log(step)``."""
    return float(np.polyfit(np.log(np.asarray(steps, float)),
                            np.log(np.asarray(errors, float)), 1)[0])


def monolithic_poles(desc, limit_hz: float, damping_limit: float = 1 / math.sqrt(2)
                     ) -> np.ndarray:
    """The monolithic closed loop's vibration modes below ``limit_hz``: eigenvalues with
    ``0 < Im < 2 pi limit_hz`` and damping ratio ``-Re/|lambda|`` below ``damping_limit``
    (the overdamped elastic modes, whose eigenvalues of rotating damping sit near
    ``-1/b + i omega``, are not vibrations), lowest frequency first."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    lam = closed.eigenvalues()
    lam = lam[(lam.imag > 0) & (lam.imag < 2 * math.pi * limit_hz)
              & (-lam.real < damping_limit * np.abs(lam))]
    return lam[np.argsort(lam.imag)]


@dataclass(frozen=True)
class PoleCheck:
    """Result of :func:`identify_poles`."""

    speed: float  #: [rad/s]
    matches: tuple  #: of :class:`wheelset.fmu.validation.PoleMatch`
    fit: IdentifiedPoles

    @property
    def passed(self) -> bool:
        return all(m.passed for m in self.matches)

    @property
    def checked(self) -> tuple:
        return tuple(m for m in self.matches if m.checked)


def era_columns(history, negligible: float) -> list[str]:
    """The wheelset's outputs of a run that the excitation moves, for the
    identification: a displacement (velocity) whose peak is below ``negligible`` times
    the largest displacement (velocity) peak holds only round-off (the longitudinal
    journal motion at rest, uncoupled from the vertical and lateral pulses) and is left
    out, since ERA scales every output to unit RMS and would blow it up."""
    names = [n for n in history.names if n.startswith("wheelset.")]
    peaks = {n: float(np.max(np.abs(history[n]))) for n in names}
    kept = []
    for kind in ("wheelset.d_", "wheelset.v_"):
        group = [n for n in names if n.startswith(kind)]
        top = max((peaks[n] for n in group), default=0.0)
        kept += [n for n in group if peaks[n] > negligible * top]
    return kept


def identify_poles(desc, history, options: StudyOptions = StudyOptions()) -> PoleCheck:
    """ERA on the free response of a :func:`pulse_test` run, matched to the monolithic
    eigenvalues below ``options.frequency_limit``."""
    h = float(history.time[1] - history.time[0])
    stride = int(round(options.sample_interval / h))
    if stride < 1 or abs(stride * h - options.sample_interval) > 1e-9 * h:
        raise ValueError(f"sample_interval {options.sample_interval!r} s: expected a "
                         f"multiple of the communication step {h!r} s")
    start = options.pulse_duration + options.settle
    first = int(np.searchsorted(history.time, start - 1e-9 * h))
    names = era_columns(history, options.negligible)
    y = np.column_stack([history[n] for n in names])[first::stride]
    fit = era(y, options.sample_interval, options.era)
    fe = monolithic_poles(desc, options.frequency_limit)
    excitation = predicted_excitation(desc, names, history.time[first], fe, y)
    check = ValidationOptions(frequency_target=options.frequency_target,
                              decay_target=options.decay_target,
                              observable=options.observable)
    # only the excited modes are matched one to one: a mode the excitation cannot reach
    # must not take the pole of one it does
    excited = excitation >= options.observable
    found = iter(match_poles(fe[excited], ["closed loop"] * int(excited.sum()), fit,
                             excitation[excited], check))
    matches = tuple(next(found) if e else PoleMatch(
        fe=complex(lam), identified=complex(math.nan, math.nan), kind="closed loop",
        excitation=float(x), amplitude=math.nan, frequency_error=math.nan,
        decay_error=math.nan, checked=False, passed=True)
        for lam, x, e in zip(fe, excitation, excited))
    return PoleCheck(desc.omega, matches, fit)


def predicted_excitation(desc, names, t_start: float, fe: np.ndarray,
                         samples: np.ndarray) -> np.ndarray:
    """How strongly each monolithic mode shows in the outputs ``names`` from
    ``t_start`` on: its contribution ``(C v_i)(w_i^T x_0)`` to each output, scaled by
    the output's RMS over ``samples`` (as ERA scales them), the largest over the largest
    of all modes."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    steps = max(1, int(round(t_start / 1e-4)))
    x, _ = coupled.states(closed, np.linspace(0.0, t_start, steps + 1))
    x0 = x[-1]
    lam, V = np.linalg.eig(closed.system.A)
    z = np.linalg.solve(V, x0)
    rows = [closed.system.output_names.index(n.split(".", 1)[1]) for n in names]
    contribution = (closed.system.C[rows] @ V) * z[None, :]
    rms = np.sqrt(np.mean(samples**2, axis=0))
    rms = np.where(rms > 0, rms, 1.0)
    scaled = np.max(np.abs(contribution) / rms[:, None], axis=0)
    relative = scaled / scaled.max()
    match = match_eigenvalues(fe, lam)
    return np.where(match >= 0, relative[match], 0.0)


def implied_history(wheelset: coupled.LinearSystem, desc, h: float | None = None,
                    initial: str = "rail", order: str = "jacobi"):
    """The discrete-time system a fixed-step master implies (:func:`wheelset.vehicle.cosim.simulate`,
    with its ``initial`` and ``order``) as a :class:`~.History` with a run's column
    names."""
    from .system.description import (RAIL_CONNECTORS, contact_element, rail_element,
                                     recorded_outputs, suspension_element)
    from .system.run import History

    h = desc.step if h is None else h
    steps = int(round(desc.stop_time / h))
    trajectory = cosim.simulate(wheelset, desc.loop, h, steps, initial, order)
    fb = cosim.feedback(wheelset, desc.loop)
    elements = {contact_element(w): w for w in desc.contacts}
    elements.update({rail_element(w): w for w in desc.contacts})
    elements.update({suspension_element(b): b for b in desc.suspensions})
    rails = [rail for rail, _ in RAIL_CONNECTORS]
    names, columns = [], []
    for element, outputs in recorded_outputs(desc).items():
        for n in outputs:
            if element == "wheelset":
                columns.append(trajectory.outputs[:, wheelset.output_index(n)])
            elif n in rails:
                j = list(desc.contacts).index(elements[element])
                columns.append(trajectory.rail[:, 4 * j + rails.index(n)])
            else:
                columns.append(trajectory.forces[:, fb.force_names.index(
                    f"{elements[element]}.{n}")])
            names.append(f"{element}.{n}")
    return History(trajectory.time, tuple(names), np.column_stack(columns))


#: Column groups of the convergence table: recorded outputs of a run (``ELEMENT.NAME``)
#: that each group compares.
COLUMN_GROUPS = {
    "wheel displacements": lambda n: n.startswith("wheelset.d_") and "_wheel_" in n,
    "contact forces": lambda n: (n.startswith("contact_") and ".F_" in n)
    or n.startswith("wheelset.F_rail_"),
    "journal forces": lambda n: n.startswith("suspension_") and ".F_" in n}


@dataclass(frozen=True)
class Convergence:
    """The difference co-simulation vs monolithic loop over communication steps.

    Attributes
    ----------
    steps : tuple of float
        Communication steps [s].
    errors : tuple of dict
        Per step, :data:`COLUMN_GROUPS` name -> the largest :func:`difference` of its
        columns.
    order : float
        :func:`observed_order` of the worst group's error (nan for one step).
    """

    steps: tuple[float, ...]
    errors: tuple[dict[str, float], ...]
    order: float


def step_convergence(wheelset: coupled.LinearSystem, desc, steps, time: float) -> Convergence:
    """Run the discrete-time system a master implies (:func:`implied_history`) for
    ``time`` [s] at each of ``steps`` [s] and compare it with the monolithic loop on the
    same samples (:func:`~.monolithic_history`)."""
    from .system.monolithic import monolithic_history

    errors = []
    for h in steps:
        d = dataclasses.replace(desc, step=h, stop_time=time)
        run = implied_history(wheelset, d)
        reference = monolithic_history(d, run.time)
        errors.append({group: difference(run, reference, list(filter(keep, run.names)))
                       for group, keep in COLUMN_GROUPS.items()})
    order = (observed_order(steps, [max(e.values()) for e in errors]) if len(errors) > 1
             else math.nan)  # one step: no slope
    return Convergence(steps=tuple(float(h) for h in steps), errors=tuple(errors),
                       order=float(order))


# --------------------------------------------------------------------------- stability

def apparent_mass(wheelset: coupled.LinearSystem, point: str, axis: str) -> float:
    """``1 / (C_v B)``: the mass [kg] a force step at ``point`` meets at first (the
    initial slope of the point's velocity), from the velocity output ``v_{point}_{axis}``
    and the force input ``F_{point}_{axis}``."""
    c = wheelset.C[wheelset.output_index(f"v_{point}_{axis}")]
    b = wheelset.B[:, wheelset.input_index(f"F_{point}_{axis}")]
    return 1.0 / float(c @ b)


def single_mass_radius(stiffness: float, damping: float, mass: float, h: float) -> float:
    """Spectral radius of one mass on a spring and damper to ground, coupled as the
    co-simulation couples the contact: force read two steps after the motion, held over
    the step (:mod:`wheelset.vehicle.cosim`)."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0 / mass]])
    Ad, Bd = zoh(A, B, h)
    K = np.array([[-stiffness, -damping]])
    S = np.block([[Ad, Bd @ K], [np.eye(2), np.zeros((2, 2))]])
    return float(np.max(np.abs(np.linalg.eigvals(S))))


def delay_limit(stiffness: float, damping: float) -> float:
    """First-order stability limit [s] of a spring and damper coupled explicitly:
    ``2 c / (3 k)``.

    The force held over ``[t_{k+1}, t_{k+2}]`` answers the motion at ``t_k``: a delay of
    ``1.5 h`` on average.  To first order in ``h``, ``-k x(t - 1.5h) - c x'(t - 1.5h) =
    -k x - (c - 1.5 h k) x'``: the delay turns the spring into a negative damper
    ``-1.5 h k``, and the loop is stable while the contact damper outweighs it.  The mass
    drops out (it sets only how small ``omega h`` is, i.e. how good the first order is).
    """
    return 2.0 * damping / (3.0 * stiffness)


def single_mass_stable_step(stiffness: float, damping: float, mass: float,
                            rtol: float = 1e-4) -> float:
    """Largest stable step [s] of :func:`single_mass_radius`, by bisection between
    ``delay_limit/10`` and ``10 delay_limit``.

    Raises
    ------
    ValueError
        Without damping (an undamped spring coupled with a delay is unstable at every
        step), or without a boundary in the bracket.
    """
    if damping <= 0.0:
        raise ValueError("single_mass_stable_step: an undamped spring coupled with a "
                         "delay is unstable at every step")
    guess = delay_limit(stiffness, damping)
    lo, hi = 0.1 * guess, 10.0 * guess
    if single_mass_radius(stiffness, damping, mass, lo) >= 1.0 or \
            single_mass_radius(stiffness, damping, mass, hi) < 1.0:
        raise ValueError("single_mass_stable_step: no stability boundary between "
                         f"{lo:g} s and {hi:g} s")
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        if single_mass_radius(stiffness, damping, mass, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class StabilityStudy:
    """The largest stable step of a loop and its explanation.

    Attributes
    ----------
    bisection : cosim.StableStep
        Of the whole loop.
    masses : dict
        ``(point, axis)`` -> apparent mass [kg] of each contact direction.
    predictions : dict
        ``(point, axis)`` -> the single-mass limit [s] with that mass and that coupled
        spring and damper.
    critical_frequency : float
        Frequency of the mode that goes unstable at the boundary [Hz].
    delay_limits : dict
        ``(point, axis)`` -> :func:`delay_limit` of that spring and damper [s].
    """

    bisection: cosim.StableStep
    masses: dict
    predictions: dict
    critical_frequency: float
    delay_limits: dict = dataclasses.field(default_factory=dict)

    @property
    def limiting(self) -> tuple:
        """The coupled direction with the smallest delay limit ``2c/(3k)``
        (:func:`delay_limit`, the mass-free first-order limit)."""
        return min(self.delay_limits, key=self.delay_limits.get)


def stability_study(wheelset: coupled.LinearSystem, loop: coupled.Loop,
                    bracket: tuple | None = None, rtol: float = 1e-3) -> StabilityStudy:
    """Bisection of the loop's stability boundary, the single-mass limit of every
    direction coupled by the master (with its apparent mass), and the mode that goes
    unstable.

    Cut at the contact, the master couples the contact springs (at the wheels' contact
    points); cut at the suspension, the primary suspension's (at the journals), and
    ``wheelset`` has its contact inside.  Default ``bracket``: ``(1e-6, 1e-3)`` s at the
    contact, ``(1e-5, 1e-2)`` s at the suspension.
    """
    if bracket is None:
        bracket = (1e-6, 1e-3) if loop.cut == "contact" else (1e-5, 1e-2)
    fb = cosim.feedback(wheelset, loop)
    found = cosim.largest_stable_step(wheelset, fb, *bracket, rtol=rtol)
    masses, predictions, limits = {}, {}, {}
    for point, axis, stiffness, damping in coupled_directions(loop):
        if stiffness == 0.0:
            continue  # nothing fed back in that direction
        m = apparent_mass(wheelset, point, axis)
        masses[(point, axis)] = m
        predictions[(point, axis)] = single_mass_stable_step(stiffness, damping, m)
        limits[(point, axis)] = delay_limit(stiffness, damping)
    z = np.linalg.eigvals(cosim.step_matrix(wheelset, fb, found.unstable_step))
    critical = np.log(z[np.argmax(np.abs(z))].astype(complex)) / found.unstable_step
    return StabilityStudy(found, masses, predictions, abs(critical.imag) / (2 * math.pi),
                          limits)


def coupled_directions(loop: coupled.Loop) -> list[tuple[str, str, float, float]]:
    """``(point, axis, k, c)`` of every spring and damper the master couples: the
    contacts' lateral and vertical ones (cut at the contact) or the suspensions' three
    (cut at the suspension)."""
    if loop.cut == "contact":
        out = []
        for wheel, params in loop.contacts.items():
            _, law = track.contact_rail(params)
            out += [(wheel, axis, law.stiffness[i + 1], law.damping[i + 1])
                    for i, axis in enumerate("yz")]
        return out
    out = []
    for bearing, params in loop.suspensions.items():
        law = track.suspension_law(params)
        out += [(bearing, axis, law.stiffness[i], law.damping[i])
                for i, axis in enumerate("xyz")]
    return out


__all__ = ["COLUMN_GROUPS", "Convergence", "PoleCheck", "PoleMatch", "StabilityStudy",
           "StudyOptions", "apparent_mass", "difference", "step_convergence", "identify_poles", "monolithic_poles", "observed_order",
           "pulse_test", "delay_limit", "single_mass_stable_step", "stability_study",
           "coupled_directions"]
