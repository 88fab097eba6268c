"""The pythonfmu slave of the primary-suspension FMU (model identifier
``PrimarySuspension``): one axle box on a bogie frame held fixed.

Thin: the force law is :mod:`wheelset.vehicle.track`, shipped in the FMU's resources
(``track.py``) and imported by file path.

Causality: inputs the journal's displacement ``d_{x,y,z}`` and velocity ``v_{x,y,z}``
(track frame, outputs of the free wheelset); outputs the force **on the axle from the
axle box** ``F_{x,y,z}`` (inputs of the wheelset), a direct function of the inputs and of
the bogie frame's position at the current time (fixed, or a test pulse), extrapolated
over ``extrapolation`` communication steps from the law's values at the last two
communication points (``track.extrapolated``).  The state is the time and the law's
values at the last two communication points.
"""

import importlib.util
import math
import os
import sys
import traceback

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

PARAMETERS = (
    ("stiffness_x", 1.0e7, "longitudinal spring [N/m]"),
    ("stiffness_y", 5.0e6, "lateral spring [N/m]"),
    ("stiffness_z", 1.2e6, "vertical spring [N/m]"),
    ("damping_x", 1.0e4, "longitudinal damper [N s/m]"),
    ("damping_y", 1.0e4, "lateral damper [N s/m]"),
    ("damping_z", 1.0e4, "vertical damper [N s/m]"),
    ("pulse_x", 0.0, "height of a longitudinal Hann pulse of the bogie frame [m]"),
    ("pulse_y", 0.0, "height of a lateral Hann pulse of the bogie frame [m]"),
    ("pulse_z", 0.0, "height of a vertical Hann pulse of the bogie frame [m]"),
    ("pulse_duration", 1.0e-3, "duration of the Hann pulses from t = 0 [s]"),
    ("extrapolation", 0.0, "communication steps the force is extrapolated over from its "
     "last two communication points (0: none)"),
)
AXES = ("x", "y", "z")


def _load_module(name, path):
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == path:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look the module up while it executes
    spec.loader.exec_module(module)
    return module


class PrimarySuspension(Fmi2Slave):
    author = "wheelset"
    description = ("Primary suspension: spring and damper in x, y, z from the journal to "
                   "a fixed bogie frame; force on the axle from the axle box")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = np.zeros(6)
        self.t = 0.0
        self._law = None
        self._frame = None
        self._frame_now = (np.zeros(3), np.zeros(3))  # position, rate at self.t
        self._force_now = None  # cached until an input or the time changes
        self._at_last_point = None  # the law at the last communication point, inputs held
        self._previous = None  # the same one communication point before
        self._broken = None
        for i, name in enumerate([f"d_{a}" for a in AXES] + [f"v_{a}" for a in AXES]):
            self.register_variable(Real(
                name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                start=0.0, getter=lambda i=i: self.u[i],
                setter=lambda v, i=i: self._set_input(i, v)))
        for i, axis in enumerate(AXES):
            self.register_variable(Real(f"F_{axis}", causality=Fmi2Causality.output,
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

    def _set_input(self, i, value):
        self.u[i] = value
        self._force_now = None

    def _force(self):
        if self._law is None:
            return np.zeros(3)
        if self._force_now is None:
            now = self._law_now()
            previous = now if self._previous is None else self._previous
            self._force_now = self._track.extrapolated(now, previous,
                                                       float(self.extrapolation))
        return self._force_now

    def _law_now(self):
        return self._track.suspension_force(self._law, self.u[:3], self.u[3:],
                                            *self._frame_now)

    def _update_frame(self):
        self._frame_now = (self._frame.position(self.t), self._frame.rate(self.t))
        self._force_now = None

    def exit_initialization_mode(self):
        try:
            if self._broken is not None:
                self.log(self._broken, Fmi2Status.error)
                return False
            self._law = self._track.suspension_law(self)
            self._frame = self._track.suspension_frame(self)
            self.t = 0.0
            self._at_last_point = self._previous = None
            self._update_frame()
            return True
        except Exception:
            self._broken = f"initialization failed:\n{traceback.format_exc()}"
            self.log(self._broken, Fmi2Status.error)
            return False

    def do_step(self, current_time, step_size):
        if self._broken is not None:
            self.log(self._broken, Fmi2Status.error)
            return False
        if not (step_size > 0 and math.isfinite(step_size)):
            self.log(f"communication step size {step_size!r} s: expected a positive finite "
                     "step", Fmi2Status.error)
            return False
        if not all(math.isfinite(x) for x in self.u):
            self.log("step refused: an input is not a finite number", Fmi2Status.error)
            return False
        # the law at the step's start with the inputs held over the previous step (none
        # before the first step: the law now), then at its end with those held over it
        self._previous = self._law_now() if self._at_last_point is None else self._at_last_point
        self.t = current_time + step_size
        self._update_frame()
        self._at_last_point = self._law_now()
        return True
