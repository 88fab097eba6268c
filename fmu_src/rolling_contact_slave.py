"""The pythonfmu slave of the rolling-contact FMU (model identifier ``RollingContact``):
one wheel rolling on one rail, linear creep forces.

Thin: the force law is :func:`wheelset.vehicle.track.rolling_contact_force`, shipped in the FMU's
resources (``track.py``) and imported by file path.

Causality: inputs ``omega`` (spin speed, travel speed ``V = -omega * rolling_radius``),
the contact point's velocity ``v_x``, ``v_y`` and vertical displacement ``d_z`` (track
frame, outputs of the wheelset), the lateral displacement ``y`` of the axle centreline
(the journal on this wheel's side) and the longitudinal displacements ``x_left``,
``x_right`` of the two journals, which give the wheelset's yaw
``(x_right - x_left) / journal_span``; outputs the force **on the wheel** ``F_x``,
``F_y``, ``F_z`` at the contact point, a direct function of the inputs.  No state.
"""

import importlib.util
import math
import os
import sys
import traceback

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: Parameters with their start values: (name, start, description).
PARAMETERS = (
    ("rolling_radius", 0.4785, "nominal rolling radius r0, V = -omega*r0 [m]"),
    ("semi_distance", 0.79, "half the lateral distance a0 between the contact points [m]"),
    ("side", 1.0, "+1 for the left wheel (+y_t), -1 for the right one"),
    ("journal_span", 2.04, "distance between the journals along the axle [m]"),
    ("conicity", 0.2, "equivalent conicity lambda"),
    ("longitudinal_creep", 1.0e7, "Kalker's f11 [N]"),
    ("lateral_creep", 1.0e7, "Kalker's f22 [N]"),
    ("normal_stiffness", 1.5e9, "linearised Hertz stiffness of the contact [N/m]"),
    ("axle_load", 23.5e3 * 9.81, "axle load W for the gravitational stiffness [N]"),
)
INPUTS = ("v_x", "v_y", "d_z", "y", "x_left", "x_right")


def _load_module(name, path):
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == path:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look the module up while it executes
    spec.loader.exec_module(module)
    return module


class RollingContact(Fmi2Slave):
    author = "wheelset"
    description = ("Rolling contact: linear creep forces (Kalker f11, f22), equivalent "
                   "conicity, normal contact spring, lateral gravitational stiffness; "
                   "force on the wheel")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.omega = 0.0
        self.u = np.zeros(len(INPUTS))
        self._force_now = None  # cached until an input changes
        self._ready = False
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
        for i, name in enumerate(("F_x", "F_y", "F_z")):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=lambda i=i: self._force()[i]))
        for name, start, text in PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=text))
        try:
            self._track = _load_module(f"{__name__}_track",
                                       os.path.join(self.resources, "track.py"))
        except Exception as exc:
            self._broken = f"cannot load the FMU's resource track.py: {exc}"
            self.log(self._broken, Fmi2Status.error)

    def _set_omega(self, value):
        self.omega = value
        self._force_now = None

    def _set_input(self, i, value):
        self.u[i] = value
        self._force_now = None

    def _force(self):
        if not self._ready:
            return np.zeros(3)
        if self._force_now is None:
            v_x, v_y, d_z, y, x_left, x_right = (float(x) for x in self.u)
            yaw = (x_right - x_left) / self.journal_span
            self._force_now = self._track.rolling_contact_force(
                self, float(self.omega), v_x, v_y, d_z, y, yaw)
        return self._force_now

    def exit_initialization_mode(self):
        if self._broken is not None:
            self.log(self._broken, Fmi2Status.error)
            return False
        problems = [f"{name} = {getattr(self, name)!r}: expected a positive number"
                    for name in ("rolling_radius", "semi_distance", "journal_span")
                    if not getattr(self, name) > 0]
        if self.side not in (1.0, -1.0):
            problems.append(f"side = {self.side!r}: expected +1 or -1")
        if not -self.omega * self.rolling_radius > 0:
            problems.append(f"omega = {self.omega!r} rad/s: the creep forces need forward "
                            "travel, V = -omega*rolling_radius > 0")
        if problems:
            self.log("initialization refused: " + "; ".join(problems), Fmi2Status.error)
            return False
        self._ready = True
        self._force_now = None
        return True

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
            return True
        except Exception:
            self.log(f"step at t = {current_time!r} s failed:\n{traceback.format_exc()}",
                     Fmi2Status.error)
            return False
