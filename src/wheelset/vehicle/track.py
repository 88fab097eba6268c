"""The wheelset's surroundings in the closed loop: rail irregularity, wheel-rail contact
and primary suspension, as linear force laws.

Frames and signs
----------------
Track frame as in :mod:`wheelset.fe.ports`: ``x`` direction of travel, ``y`` lateral towards
the left wheel, ``z`` up.  Every interface quantity is a track-frame component.

- Contact (per wheel): a vertical and a lateral spring and damper between the wheel's
  contact point (displacement ``d``, velocity ``v``, outputs of the wheelset) and the
  rail (``r``, ``r'``).  The force **on the wheel**, the wheelset's ``F_{wheel}`` input::

      F = -k (d - r) - c (v - r')          (y and z; no longitudinal component)

  A rail that rises (``r_z > 0``) pushes the wheel up.
- Primary suspension (per journal): a spring and damper in ``x``, ``y`` and ``z`` from
  the journal (``d``, ``v``, outputs of the free wheelset) to a bogie frame held fixed
  (``f = 0``) but for an optional test pulse of its position.  The force **on the axle
  from the axle box**, the wheelset's ``F_{bearing}`` input::

      F = -k (d - f) - c (v - f')

All forces are dynamic increments about the static equilibrium (weight and preload are
not modelled: the laws are linear).

Rail irregularity
-----------------
A rail's vertical profile ``r_z(s)`` and lateral alignment ``r_y(s)`` along the travel
distance ``s`` [m] are sums of harmonics ``a cos(2 pi s / L + p)``.  A random profile is
drawn from a published track spectrum by the harmonic superposition method (Shinozuka):
``n`` wavelengths spaced evenly in spatial frequency ``Omega = 2 pi / L`` between
``wavelength_max`` and ``wavelength_min``, amplitudes ``sqrt(2 S(Omega) dOmega)``, phases
uniform on ``[0, 2 pi)`` from a seeded generator, so the same seed gives the same rail.

The spectrum is the one of ORE/ERRI report B 176 (the "German" spectrum of low and high
track quality used across Europe for vehicle acceptance simulations)::

    S(Omega) = A Omega_c^2 / ((Omega^2 + Omega_r^2) (Omega^2 + Omega_c^2))   [m^2/(rad/m)]

with ``Omega_c = 0.8246 rad/m``, ``Omega_r = 0.0206 rad/m`` and ``A`` [m rad]: vertical
4.032e-7 (low irregularity) or 1.080e-6 (high), lateral alignment 2.119e-7 or 6.125e-7.
``S`` is read as one-sided: the variance of the profile is the integral of ``S`` over
``Omega > 0``.

Each profile is measured from its value at the start, ``r(0) = 0``, so the wheelset
starts at rest on the rail (a constant term, wavenumber 0, is added).

Travel: the wheelset rolls without sliding, ``omega = -V/r`` (README, the FMU's
convention), so the contact point has travelled ``s(t) = -r * integral omega dt``.

A test excitation, a Hann pulse ``r = P sin^2(pi t / T)`` for ``0 <= t <= T`` added to
either rail direction or to the bogie frame's position in any direction, excites the
closed loop at any speed, standstill included, and leaves it in free vibration after
``T``.  (At standstill the rail's vertical and lateral pulses cannot reach the modes of
the longitudinal plane; a longitudinal frame pulse does.)

This module is shipped inside the component FMUs and imported there by file path: it
imports only numpy and the standard library, and has no ``from __future__ import
annotations`` (see :mod:`wheelset.reduction.statespace`).
"""

import math
from dataclasses import dataclass

import numpy as np

#: ORE B 176 spectrum's break frequencies [rad/m].
OMEGA_C = 0.8246
OMEGA_R = 0.0206
#: ORE B 176 spectrum's roughness coefficients A [m rad].
SPECTRUM_LEVELS = {
    "low": {"vertical": 4.032e-7, "lateral": 2.119e-7},
    "high": {"vertical": 1.080e-6, "lateral": 6.125e-7},
}


def ore_b176_spectrum(omega, coefficient: float):
    """ORE B 176 one-sided spectral density ``S(Omega)`` [m^2/(rad/m)].

    Parameters
    ----------
    omega : float or ndarray
        Spatial frequency Omega = 2 pi / wavelength [rad/m].
    coefficient : float
        A [m rad] (see ``SPECTRUM_LEVELS``).

    Examples
    --------
    >>> round(float(ore_b176_spectrum(OMEGA_C, 4.032e-7)), 10)   # A / (2 Omega_c^2) nearly
    2.963e-07
    """
    w2 = np.asarray(omega, dtype=float) ** 2
    return coefficient * OMEGA_C**2 / ((w2 + OMEGA_R**2) * (w2 + OMEGA_C**2))


@dataclass(frozen=True)
class Profile:
    """A rail direction's profile: ``sum_i a_i cos(k_i s + p_i)``.

    Attributes
    ----------
    amplitudes : tuple of float
        a_i [m].
    wavenumbers : tuple of float
        k_i = 2 pi / wavelength [rad/m].
    phases : tuple of float
        p_i [rad].
    """

    amplitudes: tuple = ()
    wavenumbers: tuple = ()
    phases: tuple = ()

    def __post_init__(self):
        n = len(self.amplitudes)
        if len(self.wavenumbers) != n or len(self.phases) != n:
            raise ValueError(f"profile: expected as many wavenumbers and phases as "
                             f"amplitudes ({n}), found {len(self.wavenumbers)} and "
                             f"{len(self.phases)}")
        for name in ("amplitudes", "wavenumbers", "phases"):
            values = tuple(float(v) for v in getattr(self, name))
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"profile {name}: expected finite numbers, found {values}")
            object.__setattr__(self, name, values)

    def __add__(self, other: "Profile") -> "Profile":
        return Profile(self.amplitudes + other.amplitudes,
                       self.wavenumbers + other.wavenumbers, self.phases + other.phases)

    def at(self, s) -> np.ndarray:
        """Profile ``r(s)`` [m] at travel distance ``s`` [m] (scalar or array)."""
        s = np.asarray(s, dtype=float)
        a, k, p = (np.array(v) for v in (self.amplitudes, self.wavenumbers, self.phases))
        return np.cos(np.multiply.outer(s, k) + p) @ a if a.size else np.zeros(s.shape)

    def slope(self, s) -> np.ndarray:
        """``dr/ds`` [-] at travel distance ``s`` [m]."""
        s = np.asarray(s, dtype=float)
        a, k, p = (np.array(v) for v in (self.amplitudes, self.wavenumbers, self.phases))
        return -np.sin(np.multiply.outer(s, k) + p) @ (a * k) if a.size else np.zeros(s.shape)


def harmonic(amplitude: float, wavelength: float, phase: float = 0.0) -> Profile:
    """One harmonic ``amplitude cos(2 pi s / wavelength + phase)``; none if the
    amplitude is zero.

    Parameters
    ----------
    amplitude : float
        [m]
    wavelength : float
        [m], > 0
    phase : float
        [rad]
    """
    if amplitude == 0.0:
        return Profile()
    if not (math.isfinite(wavelength) and wavelength > 0):
        raise ValueError(f"harmonic wavelength: expected a positive length [m], found "
                         f"{wavelength!r}")
    return Profile((amplitude,), (2.0 * math.pi / wavelength,), (phase,))


def random_profile(coefficient: float, wavelengths: tuple, count: int, seed: int) -> Profile:
    """A seeded random profile of the ORE B 176 spectrum (module docstring).

    Parameters
    ----------
    coefficient : float
        A [m rad]; 0 gives an empty profile.
    wavelengths : (float, float)
        Shortest and longest wavelength [m].
    count : int
        Number of harmonics.
    seed : int
        Seed of ``numpy.random.default_rng`` for the phases.

    Examples
    --------
    >>> p = random_profile(4.032e-7, (2.0, 50.0), 64, seed=1)
    >>> len(p.amplitudes), p == random_profile(4.032e-7, (2.0, 50.0), 64, seed=1)
    (64, True)
    """
    if coefficient == 0.0 or count == 0:
        return Profile()
    shortest, longest = (float(w) for w in wavelengths)
    if not (0 < shortest < longest and math.isfinite(longest)):
        raise ValueError(f"wavelengths: expected 0 < shortest < longest [m], found "
                         f"{wavelengths!r}")
    if count < 0 or coefficient < 0:
        raise ValueError(f"random profile: expected count >= 0 and coefficient >= 0, found "
                         f"{count!r}, {coefficient!r}")
    lo, hi = 2.0 * math.pi / longest, 2.0 * math.pi / shortest
    step = (hi - lo) / count
    k = lo + step * (np.arange(count) + 0.5)
    amplitudes = np.sqrt(2.0 * ore_b176_spectrum(k, coefficient) * step)
    phases = np.random.default_rng(int(seed)).uniform(0.0, 2.0 * math.pi, count)
    return Profile(tuple(amplitudes), tuple(k), tuple(phases))


@dataclass(frozen=True)
class Pulse:
    """A Hann pulse ``height sin^2(pi t / duration)`` over ``0 <= t <= duration``."""

    height: float = 0.0  #: [m]
    duration: float = 1e-3  #: [s], > 0

    def __post_init__(self):
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"pulse duration: expected a positive time [s], found "
                             f"{self.duration!r}")

    def at(self, t) -> np.ndarray:
        """Value [m] at time ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        inside = (t >= 0.0) & (t <= self.duration)
        return np.where(inside, self.height * np.sin(math.pi * t / self.duration) ** 2, 0.0)

    def rate(self, t) -> np.ndarray:
        """Time derivative [m/s] at time ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        inside = (t >= 0.0) & (t <= self.duration)
        w = math.pi / self.duration
        return np.where(inside, self.height * w * np.sin(2.0 * w * t), 0.0)


@dataclass(frozen=True)
class Rail:
    """One rail under one wheel: vertical and lateral profile and test pulses."""

    vertical: Profile = Profile()
    lateral: Profile = Profile()
    vertical_pulse: Pulse = Pulse()
    lateral_pulse: Pulse = Pulse()

    def position(self, t, s) -> np.ndarray:
        """``(r_y, r_z)`` [m] at time ``t`` [s] and travel distance ``s`` [m];
        shape ``(..., 2)``."""
        return np.stack([self.lateral.at(s) + self.lateral_pulse.at(t),
                         self.vertical.at(s) + self.vertical_pulse.at(t)], axis=-1)

    def rate(self, t, s, speed: float) -> np.ndarray:
        """``(r_y', r_z')`` [m/s] at travel speed ``speed`` = ds/dt [m/s]."""
        return np.stack([self.lateral.slope(s) * speed + self.lateral_pulse.rate(t),
                         self.vertical.slope(s) * speed + self.vertical_pulse.rate(t)],
                        axis=-1)

    def chord(self, t, s, speed: float, span: float) -> np.ndarray:
        """``(r_y, r_z)`` [m/s]: the rate over the next ``span`` [s] at travel speed
        ``speed``, ``(r(t + span, s + speed span) - r(t, s)) / span``; the rate itself
        (:meth:`rate`) when ``span`` is 0.

        A wheelset that moves its rail input with the rate over a communication step
        (:mod:`wheelset.vehicle.embedded_contact`) then follows the rail's chord between
        the communication points: linear interpolation, exact at both ends.

        >>> rail = Rail(vertical=harmonic(1e-3, 10.0))
        >>> float(rail.chord(0.0, 0.0, 20.0, 0.25)[1])  # half a wavelength: down 2 mm
        -0.008
        """
        if span == 0.0:
            return self.rate(t, s, speed)
        return (self.position(t + span, s + speed * span) - self.position(t, s)) / span


def travel_speed(omega: float, rolling_radius: float) -> float:
    """``V = -omega * r`` [m/s] from the spin speed ``omega`` [rad/s] (rolling without
    sliding, the FMU's sign convention)."""
    return -omega * rolling_radius


@dataclass(frozen=True)
class SpringDamper:
    """Diagonal spring and damper in the track frame, per axis ``(x, y, z)``.

    Attributes
    ----------
    stiffness : tuple of 3 float
        [N/m]
    damping : tuple of 3 float
        [N s/m]
    """

    stiffness: tuple = (0.0, 0.0, 0.0)
    damping: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("stiffness", "damping"):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 3 or not all(math.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f"{name}: expected three finite non-negative numbers "
                                 f"(x, y, z), found {getattr(self, name)!r}")
            object.__setattr__(self, name, values)

    def force(self, relative_displacement, relative_velocity) -> np.ndarray:
        """``-k dd - c dv`` [N] for the relative motion (x, y, z) [m, m/s]."""
        return (-np.asarray(self.stiffness) * np.asarray(relative_displacement, float)
                - np.asarray(self.damping) * np.asarray(relative_velocity, float))


def contact_force(law: SpringDamper, d, v, rail_position, rail_rate) -> np.ndarray:
    """Contact force on the wheel ``(F_x, F_y, F_z)`` [N].

    Parameters
    ----------
    law : SpringDamper
        Contact spring and damper (the x entries are 0: no longitudinal contact force).
    d, v : array_like, shape (3,)
        Contact-point displacement [m] and velocity [m/s], track frame.
    rail_position, rail_rate : array_like, shape (2,)
        ``(r_y, r_z)`` [m] and their rates [m/s].

    Examples
    --------
    >>> law = SpringDamper((0.0, 1e8, 1e9), (0.0, 0.0, 0.0))
    >>> contact_force(law, [0, 0, 0], [0, 0, 0], [0.0, 1e-6], [0, 0])   # rail up: push up
    array([  -0.,   -0., 1000.])
    """
    r = np.concatenate([[0.0], np.asarray(rail_position, float)])
    rdot = np.concatenate([[0.0], np.asarray(rail_rate, float)])
    return law.force(np.asarray(d, float) - r, np.asarray(v, float) - rdot)


def extrapolated(now, previous, steps) -> np.ndarray:
    """``now + steps (now - previous)``: a force extrapolated linearly over ``steps``
    communication steps (a number, or one per force) from its values at the last two
    communication points (:class:`SuspensionParameters`, ``extrapolation``); ``now``
    when ``steps`` is 0.

    >>> float(extrapolated(3.0, 1.0, 1.5))
    6.0
    """
    now, steps = np.asarray(now, float), np.asarray(steps, float)
    return now + steps * (now - np.asarray(previous, float)) if np.any(steps) else now


def suspension_force(law: SpringDamper, d, v, frame_position=(0.0, 0.0, 0.0),
                     frame_rate=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Force on the axle from the axle box ``(F_x, F_y, F_z)`` [N].

    Parameters
    ----------
    law : SpringDamper
    d, v : array_like, shape (3,)
        Journal displacement [m] and velocity [m/s], track frame.
    frame_position, frame_rate : array_like, shape (3,)
        The bogie frame's position [m] and velocity [m/s] (zero: held fixed).
    """
    return law.force(np.asarray(d, float) - np.asarray(frame_position, float),
                     np.asarray(v, float) - np.asarray(frame_rate, float))


@dataclass(frozen=True)
class ContactParameters:
    """Parameters of one wheel-rail contact: the contact FMU's parameter names.

    Attributes
    ----------
    rolling_radius : float
        r [m], for the travel speed ``V = -omega*r``.
    lateral_stiffness, vertical_stiffness : float
        [N/m]
    lateral_damping, vertical_damping : float
        [N s/m]
    spectrum_vertical, spectrum_lateral : float
        ORE B 176 coefficients A [m rad] of the random profile (0: none).
    wavelength_min, wavelength_max : float
        Band of the random profile [m].
    harmonics : int
        Number of harmonics of the random profile.
    seed_vertical, seed_lateral : int
        Seeds of its phases.
    harmonic_vertical, harmonic_lateral : float
        Amplitudes of one more harmonic in each direction [m].
    harmonic_wavelength : float
        [m]
    harmonic_phase : float
        [rad]
    pulse_vertical, pulse_lateral : float
        Heights of Hann pulses of the rail from t = 0 [m].
    pulse_duration : float
        [s]
    rate_chord : float
        The rail rate the component gives (its ``r_rate_y``, ``r_rate_z``, and the rate in
        its damper): 0, the rate itself; a span ``tau`` > 0 [s], the chord over the next
        ``tau``, :meth:`Rail.chord`.  A loop cut at the suspension sets the
        communication step, so that the wheelset with its contact inside follows the
        rail's chord over each step.
    """

    rolling_radius: float = 0.4785
    lateral_stiffness: float = 1.0e8
    lateral_damping: float = 4.0e4
    vertical_stiffness: float = 1.0e9
    vertical_damping: float = 1.0e5
    spectrum_vertical: float = 0.0
    spectrum_lateral: float = 0.0
    wavelength_min: float = 2.0
    wavelength_max: float = 50.0
    harmonic_vertical: float = 0.0
    harmonic_lateral: float = 0.0
    harmonic_wavelength: float = 10.0
    harmonic_phase: float = 0.0
    pulse_vertical: float = 0.0
    pulse_lateral: float = 0.0
    pulse_duration: float = 1.0e-3
    harmonics: int = 64
    seed_vertical: int = 1
    seed_lateral: int = 2
    rate_chord: float = 0.0


@dataclass(frozen=True)
class SuspensionParameters:
    """Parameters of one primary suspension: the suspension FMU's parameter names.

    Attributes
    ----------
    stiffness_x, stiffness_y, stiffness_z : float
        [N/m], track axes.
    damping_x, damping_y, damping_z : float
        [N s/m]
    pulse_x, pulse_y, pulse_z : float
        Heights of Hann pulses of the bogie frame's position from t = 0 [m].
    pulse_duration : float
        [s]
    extrapolation : float
        Communication steps ``e`` over which the component extrapolates its force from
        its last two communication points, :func:`extrapolated` (0: the law as it is).
        A fixed-step master that passes every value one step late (libcosim, fmpy)
        makes the wheelset hold, over a step, the force of the journal's motion 1.5 steps
        before the step's middle; ``e = 1.5`` puts it back there, and a loop cut at the
        suspension sets it (docs/coupling.md).
    """

    stiffness_x: float = 1.0e7
    stiffness_y: float = 5.0e6
    stiffness_z: float = 1.2e6
    damping_x: float = 1.0e4
    damping_y: float = 1.0e4
    damping_z: float = 1.0e4
    pulse_x: float = 0.0
    pulse_y: float = 0.0
    pulse_z: float = 0.0
    pulse_duration: float = 1.0e-3
    extrapolation: float = 0.0


def contact_rail(p) -> tuple:
    """``(Rail, SpringDamper)`` of a contact from its parameters ``p`` (a
    :class:`ContactParameters`, or any object with those attributes: the FMU slave)."""
    vertical = (random_profile(p.spectrum_vertical, (p.wavelength_min, p.wavelength_max),
                               int(p.harmonics), int(p.seed_vertical))
                + harmonic(p.harmonic_vertical, p.harmonic_wavelength, p.harmonic_phase))
    lateral = (random_profile(p.spectrum_lateral, (p.wavelength_min, p.wavelength_max),
                              int(p.harmonics), int(p.seed_lateral))
               + harmonic(p.harmonic_lateral, p.harmonic_wavelength, p.harmonic_phase))
    vertical, lateral = from_start(vertical), from_start(lateral)
    if not (math.isfinite(p.rate_chord) and p.rate_chord >= 0.0):
        raise ValueError(f"rate_chord: expected a finite non-negative span [s], found "
                         f"{p.rate_chord!r}")
    rail = Rail(vertical, lateral, Pulse(p.pulse_vertical, p.pulse_duration),
                Pulse(p.pulse_lateral, p.pulse_duration))
    law = SpringDamper((0.0, p.lateral_stiffness, p.vertical_stiffness),
                       (0.0, p.lateral_damping, p.vertical_damping))
    return rail, law


def from_start(profile: Profile) -> Profile:
    """The profile measured from its value at ``s = 0`` (a constant term, wavenumber 0,
    added), so the wheelset starts at rest on the rail: ``r(0) = 0``."""
    start = float(profile.at(0.0))
    return profile + Profile((-start,), (0.0,), (0.0,)) if start != 0.0 else profile


def suspension_law(p) -> SpringDamper:
    """The :class:`SpringDamper` of a suspension from its parameters ``p``."""
    if not (math.isfinite(p.extrapolation) and p.extrapolation >= 0.0):
        raise ValueError(f"extrapolation: expected a finite non-negative number of "
                         f"communication steps, found {p.extrapolation!r}")
    return SpringDamper((p.stiffness_x, p.stiffness_y, p.stiffness_z),
                        (p.damping_x, p.damping_y, p.damping_z))


@dataclass(frozen=True)
class Frame:
    """The bogie frame above one journal: held fixed but for test pulses (x, y, z)."""

    pulses: tuple = (Pulse(), Pulse(), Pulse())

    def position(self, t) -> np.ndarray:
        """``(f_x, f_y, f_z)`` [m] at time ``t`` [s]; shape ``(..., 3)``."""
        return np.stack([p.at(t) for p in self.pulses], axis=-1)

    def rate(self, t) -> np.ndarray:
        """``(f_x', f_y', f_z')`` [m/s] at time ``t`` [s]; shape ``(..., 3)``."""
        return np.stack([p.rate(t) for p in self.pulses], axis=-1)


def suspension_frame(p) -> Frame:
    """The :class:`Frame` of a suspension from its parameters ``p``."""
    return Frame(tuple(Pulse(h, p.pulse_duration) for h in (p.pulse_x, p.pulse_y, p.pulse_z)))




@dataclass(frozen=True)
class RollingContactParameters:
    """Parameters of one rolling contact on a coned tread (linear creep forces): the
    rolling-contact FMU's parameter names.

    The geometry (``rolling_radius``, ``semi_distance``, ``contact_offset``, ``side``)
    comes from the wheelset model file; the rest from the system description.

    Attributes
    ----------
    rolling_radius : float
        ``r0`` [m], nominal rolling radius; ``V = -omega*r0``.
    semi_distance : float
        ``a0`` [m], half the lateral distance between the two contact points.
    contact_offset : float
        The contact point's offset from the wheel centre along the axle ``x`` [m] (the
        model file's ``contact_offset``).
    side : float
        ``s``: +1 for the left wheel (``+y_t``), -1 for the right one [-].
    conicity : float
        Equivalent conicity ``lambda`` [-]: the rolling radius changes by ``s lambda``
        per lateral shift of the contact point.
    contact_angle : float
        ``delta0`` [rad], the tread's slope at the contact (the normal's tilt); the
        cone's is ``arctan(lambda)``.
    longitudinal_creep, lateral_creep : float
        Kalker's ``f11``, ``f22`` of this contact [N].
    spin_creep : float
        Kalker's ``f23`` [N m].
    spin_moment_creep : float
        Kalker's ``f33`` [N m^2].
    normal_stiffness : float
        Linearised Hertz stiffness ``k_N`` [N/m].
    axle_load : float
        ``W`` [N]; each contact carries ``W/2`` (0: no gravitational terms).
    yaw_gravitational_stiffness : float
        The wheelset's yaw gravitational stiffness from the contact points' shift along
        the rails [N m/rad], half of it at each contact; a cone on a knife-edge rail
        has ``W r0 tan(delta0)^2``.
    """

    rolling_radius: float = 0.4785
    semi_distance: float = 0.79
    contact_offset: float = -0.078
    side: float = 1.0
    conicity: float = 0.2
    contact_angle: float = 0.1973955598498808  # arctan(0.2) in the FMU's 16 digits
    longitudinal_creep: float = 1.0e7
    lateral_creep: float = 1.0e7
    spin_creep: float = 0.0
    spin_moment_creep: float = 0.0
    normal_stiffness: float = 1.5e9
    axle_load: float = 23.5e3 * 9.81
    yaw_gravitational_stiffness: float = 4412.4399  # W r0 0.2^2


#: The rolling contact's inputs (outputs of the free wheelset at this wheel) and
#: outputs (loads on the wheel), in the order of :func:`rolling_contact_force`.
ROLLING_INPUTS = ("v_x", "v_y", "d_y", "d_z", "theta", "psi", "psi_rate", "phi_rate")
ROLLING_OUTPUTS = ("F_x", "F_y", "F_z", "M_x", "M_z", "T")
#: Units of ROLLING_OUTPUTS.
ROLLING_LOAD_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")


def wheel_port(name: str, wheel: str) -> str:
    """The free wheelset's port of a rolling-law input or output at ``wheel``
    (``v_x`` -> ``v_{wheel}_x``, ``theta`` -> ``theta_{wheel}``, ``F_x`` ->
    ``F_{wheel}_x``, ``T`` -> ``T_{wheel}``)."""
    if name[:2] in ("v_", "d_", "F_", "M_"):
        return f"{name[:2]}{wheel}_{name[2:]}"
    return f"{name}_{wheel}"


def rolling_law_ports(wheel: str) -> tuple[str, ...]:
    """The free wheelset's outputs the rolling-contact law reads at ``wheel``, in the
    order of :data:`ROLLING_INPUTS`."""
    return tuple(wheel_port(name, wheel) for name in ROLLING_INPUTS)


def rolling_outputs(wheel: str) -> tuple[str, ...]:
    """The loads on ``wheel`` of its rolling contact inside the wheelset FMU
    (``F_rail_{wheel}_x`` ..., in the order of ``ROLLING_OUTPUTS``)."""
    return tuple(f"{name[0]}_rail_{wheel}_{name[2:]}" if "_" in name else
                 f"{name}_rail_{wheel}" for name in ROLLING_OUTPUTS)


def rolling_contact_force(p, omega: float, v_x: float, v_y: float, d_y: float, d_z: float,
                          theta: float, psi: float, psi_rate: float,
                          phi_rate: float) -> np.ndarray:
    """Loads on the wheel from its contact on a coned tread ``(F_x, F_y, F_z, M_x, M_z,
    T)``: the forces at the contact point [N], the moments about the track's ``x`` and
    ``z`` axes and the torque about the axle (its ``x``, ``-y_t``) [N m].

    The perturbation about the centred wheelset rolling at ``V = -omega*r0``, with
    ``t = tan(delta0)``, ``c, s_d = cos, sin(delta0)``, ``s`` the side, ``N = W/2``,
    ``a`` the contact offset (docs/hunting.md, "The contact on the cone")::

        gap   g    = d_z - s t d_y                    (the rail meets the tread lower)
        xi_x       = v_x/V - s lambda d_y / r0        (rolling radius r0 + s lambda d_y)
        xi_y       = v_y/V - psi
        xi_sp      = (c psi_rate + s s_d phi_rate)/V  (rotation rate about the normal)
        M_n        = f23 xi_y - f33 xi_sp             (creep moment about the normal)
        F_x = -f11 xi_x
        F_y = -f22 xi_y - f23 xi_sp + s t k_N g - N theta
        F_z = -k_N g - s t N theta
        M_x = -N (d_y - r0 theta) - s t N (d_z + a theta)
        M_z = c M_n - (G_psi/2 + s a t N) psi
        T   = s s_d M_n

    ``d_y - r0 theta`` and ``d_z + a theta`` are the wheel centre's lateral and
    vertical displacements: the normal load's arm about it.  ``G_psi`` is
    :attr:`RollingContactParameters.yaw_gravitational_stiffness`.

    Parameters
    ----------
    p : RollingContactParameters
        Or any object with its attributes (the FMU slave).
    omega : float
        Spin speed [rad/s]; the travel speed ``-omega*r0`` must be positive.
    v_x, v_y : float
        Velocity of the wheel's material at the contact point, track frame [m/s]
        (translation, rotation rates and torsion rate included).
    d_y, d_z : float
        Displacement of the wheel's material at the contact point [m].
    theta, psi : float
        The wheel's rotation about the track's ``x`` (tilt) and ``z`` (yaw) [rad].
    psi_rate, phi_rate : float
        The wheel's yaw rate and its torsion rate about the axle [rad/s].

    Examples
    --------
    A yaw of 1 mrad at 100 m/s, no gravity: the lateral creep force alone.

    >>> p = RollingContactParameters(axle_load=0.0, yaw_gravitational_stiffness=0.0)
    >>> v = -100.0 / p.rolling_radius
    >>> rolling_contact_force(p, v, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-3, 0.0, 0.0).round(6)
    array([   -0., 10000.,    -0.,    -0.,    -0.,    -0.])
    """
    speed = travel_speed(omega, p.rolling_radius)
    if not speed > 0:
        raise ValueError(f"omega: the creep forces need forward travel, V = -omega*r0 > 0; "
                         f"found omega = {omega!r} rad/s")
    s, r0, a = p.side, p.rolling_radius, p.contact_offset
    t, c, s_d = math.tan(p.contact_angle), math.cos(p.contact_angle), math.sin(p.contact_angle)
    load = 0.5 * p.axle_load
    gap = d_z - s * t * d_y
    xi_x = v_x / speed - s * p.conicity * d_y / r0
    xi_y = v_y / speed - psi
    xi_sp = (c * psi_rate + s * s_d * phi_rate) / speed
    moment = p.spin_creep * xi_y - p.spin_moment_creep * xi_sp
    return np.array([
        -p.longitudinal_creep * xi_x,
        -p.lateral_creep * xi_y - p.spin_creep * xi_sp + s * t * p.normal_stiffness * gap
        - load * theta,
        -p.normal_stiffness * gap - s * t * load * theta,
        -load * (d_y - r0 * theta) - s * t * load * (d_z + a * theta),
        c * moment - (0.5 * p.yaw_gravitational_stiffness + s * a * t * load) * psi,
        s * s_d * moment])
