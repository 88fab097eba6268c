"""The pythonfmu slave of the rolling-contact FMU (model identifier ``RollingContact``):
one wheel rolling on one rail on a coned tread, linear creep forces.

Thin: the law is :func:`wheelset.vehicle.track.rolling_contact_force`, shipped in the FMU's
resources (``track.py``) and imported by file path.

Causality: inputs ``omega`` (spin speed, travel speed ``V = -omega * rolling_radius``)
and, from the free wheelset at this wheel (track frame), the contact point's velocity
``v_x``, ``v_y`` and displacement ``d_y``, ``d_z``, the wheel's tilt ``theta`` and yaw
``psi``, its yaw rate ``psi_rate`` and torsion rate ``phi_rate``; outputs the loads
**on the wheel**: ``F_x``, ``F_y``, ``F_z`` at the contact point, the moments ``M_x``,
``M_z`` about the track's x and z axes and the torque ``T`` about the axle, a direct
function of the inputs.  No state.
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
    ("contact_offset", -0.078, "contact point's offset from the wheel centre, axle x [m]"),
    ("side", 1.0, "+1 for the left wheel (+y_t), -1 for the right one"),
    ("conicity", 0.2, "equivalent conicity lambda"),
    ("contact_angle", 0.1973955598498808, "contact angle delta0, the tread's slope [rad]"),
    ("longitudinal_creep", 1.0e7, "Kalker's f11 [N]"),
    ("lateral_creep", 1.0e7, "Kalker's f22 [N]"),
    ("spin_creep", 0.0, "Kalker's f23 [N m]"),
    ("spin_moment_creep", 0.0, "Kalker's f33 [N m^2]"),
    ("normal_stiffness", 1.5e9, "linearised Hertz stiffness of the contact [N/m]"),
    ("axle_load", 230535.0, "axle load W, W/2 on each contact [N]"),
    ("yaw_gravitational_stiffness", 4412.4399,
     "the wheelset's yaw gravitational stiffness, half at each contact [N m/rad]"),
)
INPUTS = ("v_x", "v_y", "d_y", "d_z", "theta", "psi", "psi_rate", "phi_rate")
OUTPUTS = ("F_x", "F_y", "F_z", "M_x", "M_z", "T")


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
    description = ("Rolling contact on a coned tread: linear creep forces (Kalker f11, "
                   "f22, f23, f33), normal contact spring, gravitational terms; loads on "
                   "the wheel")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.omega = 0.0
        self.u = np.zeros(len(INPUTS))
        self._loads_now = None  # cached until an input changes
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
        for i, name in enumerate(OUTPUTS):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        getter=lambda i=i: self._loads()[i]))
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
        self._loads_now = None

    def _set_input(self, i, value):
        self.u[i] = value
        self._loads_now = None

    def _loads(self):
        if not self._ready:
            return np.zeros(len(OUTPUTS))
        if self._loads_now is None:
            self._loads_now = self._track.rolling_contact_force(
                self, float(self.omega), *(float(x) for x in self.u))
        return self._loads_now

    def exit_initialization_mode(self):
        if self._broken is not None:
            self.log(self._broken, Fmi2Status.error)
            return False
        problems = [f"{name} = {getattr(self, name)!r}: expected a positive number"
                    for name in ("rolling_radius", "semi_distance")
                    if not getattr(self, name) > 0]
        if self.side not in (1.0, -1.0):
            problems.append(f"side = {self.side!r}: expected +1 or -1")
        if not 0 <= self.contact_angle < 0.5 * math.pi:
            problems.append(f"contact_angle = {self.contact_angle!r}: expected in "
                            "[0, pi/2) rad")
        if not -self.omega * self.rolling_radius > 0:
            problems.append(f"omega = {self.omega!r} rad/s: the creep forces need forward "
                            "travel, V = -omega*rolling_radius > 0")
        if problems:
            self.log("initialization refused: " + "; ".join(problems), Fmi2Status.error)
            return False
        self._ready = True
        self._loads_now = None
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
