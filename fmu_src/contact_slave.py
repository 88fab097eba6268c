"""The pythonfmu slave of the wheel-rail contact FMU (model identifier
``WheelRailContact``): one wheel on one rail.

Thin: the rail irregularity and the contact law are :mod:`wheelset.vehicle.track`, shipped in the
FMU's resources (``track.py``) and imported by file path.

Causality: inputs ``omega`` (spin speed of the wheelset, for the travel speed
``V = -omega * rolling_radius``) and the contact point's lateral and vertical
displacement ``d_y``, ``d_z`` and velocity ``v_y``, ``v_z`` (track frame, outputs of the
wheelset); outputs the contact force **on the wheel** ``F_y``, ``F_z`` (inputs of the
wheelset), a direct function of the inputs and of the rail at the current time, and the
rail's own position ``r_y``, ``r_z`` and rate ``r_rate_y``, ``r_rate_z`` (the rail of a
wheelset FMU with its contact inside, this FMU's springs then at zero; with
``rate_chord`` > 0, the rate is the rail's chord over that span ahead).  The state is the time and the travel distance,
advanced by each step with ``omega`` held.
"""

import importlib.util
import math
import os
import sys
import traceback

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

#: Parameters with their start values: (name, start, description).
PARAMETERS = (
    ("rolling_radius", 0.4785, "rolling radius r of the wheel, V = -omega*r [m]"),
    ("lateral_stiffness", 1.0e8, "lateral contact spring [N/m]"),
    ("lateral_damping", 4.0e4, "lateral contact damper [N s/m]"),
    ("vertical_stiffness", 1.0e9, "vertical contact spring [N/m]"),
    ("vertical_damping", 1.0e5, "vertical contact damper [N s/m]"),
    ("spectrum_vertical", 0.0, "ORE B 176 coefficient A of the vertical profile [m rad]"),
    ("spectrum_lateral", 0.0, "ORE B 176 coefficient A of the lateral alignment [m rad]"),
    ("wavelength_min", 2.0, "shortest wavelength of the random profile [m]"),
    ("wavelength_max", 50.0, "longest wavelength of the random profile [m]"),
    ("harmonic_vertical", 0.0, "amplitude of a vertical harmonic [m]"),
    ("harmonic_lateral", 0.0, "amplitude of a lateral harmonic [m]"),
    ("harmonic_wavelength", 10.0, "wavelength of the harmonics [m]"),
    ("harmonic_phase", 0.0, "phase of the harmonics at s = 0 [rad]"),
    ("pulse_vertical", 0.0, "height of a vertical Hann pulse of the rail [m]"),
    ("pulse_lateral", 0.0, "height of a lateral Hann pulse of the rail [m]"),
    ("pulse_duration", 1.0e-3, "duration of the Hann pulses from t = 0 [s]"),
    ("rate_chord", 0.0, "0: the rail's rate; a span > 0: its chord over the next span [s]"),
)
INTEGER_PARAMETERS = (
    ("harmonics", 64, "number of harmonics of the random profile"),
    ("seed_vertical", 1, "seed of the random vertical profile's phases"),
    ("seed_lateral", 2, "seed of the random lateral profile's phases"),
)
INPUTS = ("d_y", "d_z", "v_y", "v_z")


def _load_module(name, path):
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == path:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look the module up while it executes
    spec.loader.exec_module(module)
    return module


class WheelRailContact(Fmi2Slave):
    author = "wheelset"
    description = ("Wheel-rail contact: lateral and vertical spring and damper between "
                   "the contact point and an irregular rail; force on the wheel")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.omega = 0.0
        self.u = np.zeros(len(INPUTS))
        self.t = 0.0
        self.s = 0.0
        self._rail = None
        self._law = None
        self._position = np.zeros(2)
        self._rate = np.zeros(2)
        self._force_now = None  # cached until an input or the rail changes
        self._broken = None
        self.register_variable(Real("omega", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous, start=0.0,
                                    description="spin speed of the wheelset [rad/s]",
                                    getter=lambda: self.omega, setter=self._set_omega))
        for i, name in enumerate(INPUTS):
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                start=0.0, getter=lambda i=i: self.u[i],
                setter=lambda v, i=i: self._set_input(i, v)))
        for i, name in enumerate(("F_y", "F_z")):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=lambda i=i: self._force()[i + 1]))
        for i, name in enumerate(("r_y", "r_z")):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=lambda i=i: self._position[i]))
        for i, name in enumerate(("r_rate_y", "r_rate_z")):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=lambda i=i: self._rate[i]))
        for name, start, text in PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
        for name, start, text in INTEGER_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Integer(name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.fixed,
                                           description=text))
        try:
            self._track = _load_module(f"{__name__}_track",
                                       os.path.join(self.resources, "track.py"))
        except Exception as exc:
            self._broken = f"cannot load the FMU's resource track.py: {exc}"
            self.log(self._broken, Fmi2Status.error)

    def _set_omega(self, value):
        self.omega = value
        if self._rail is not None and math.isfinite(value):
            self._update_rail()  # the rail's rate follows the travel speed

    def _set_input(self, i, value):
        self.u[i] = value
        self._force_now = None

    def _force(self):
        if self._law is None:
            return np.zeros(3)
        if self._force_now is None:
            d = np.array([0.0, self.u[0], self.u[1]])
            v = np.array([0.0, self.u[2], self.u[3]])
            self._force_now = self._track.contact_force(self._law, d, v, self._position,
                                                        self._rate)
        return self._force_now

    def _speed(self):
        return self._track.travel_speed(float(self.omega), float(self.rolling_radius))

    def _update_rail(self):
        self._position = self._rail.position(self.t, self.s)
        self._rate = self._rail.chord(self.t, self.s, self._speed(), float(self.rate_chord))
        self._force_now = None

    def exit_initialization_mode(self):
        try:
            if self._broken is not None:
                self.log(self._broken, Fmi2Status.error)
                return False
            self._rail, self._law = self._track.contact_rail(self)
            self.t = self.s = 0.0
            self._update_rail()
            return True
        except Exception:
            self._broken = f"initialization failed:\n{traceback.format_exc()}"
            self.log(self._broken, Fmi2Status.error)
            return False

    def do_step(self, current_time, step_size):
        try:
            if self._broken is not None:
                self.log(self._broken, Fmi2Status.error)
                return False
            if not (step_size > 0 and math.isfinite(step_size)):
                self.log(f"communication step size {step_size!r} s: expected a positive "
                         "finite step", Fmi2Status.error)
                return False
            if not all(math.isfinite(x) for x in (self.omega, *self.u)):
                self.log("step refused: an input is not a finite number", Fmi2Status.error)
                return False
            self.s += self._speed() * step_size
            self.t = current_time + step_size
            self._update_rail()
            return True
        except Exception:
            self.log(f"step at t = {current_time!r} s failed:\n{traceback.format_exc()}",
                     Fmi2Status.error)
            return False
