"""The pythonfmu slave of a wheelset FMU: maps FMI variables onto the reduced model.

This file is a template.  The build (``wheelset.fmu``) writes one copy per model with a
unique module and class name (``wheelset_ru1sh`` / ``WheelsetRu1sh``), so that FMUs of
different wheelsets can run in one process, and fills in ``INTERFACE``: the port names,
units and descriptions, parameter start values, speed limits and resource file names.
The variables are registered from ``INTERFACE`` alone, so an FMU whose resources are
missing or damaged still instantiates and answers every step with an error naming the
file, instead of failing somewhere inside the host.

No physics lives here.  The reduced model (``statespace.py``, its ``.npz``) and the
exact zero-order-hold stepping (``stepping.py``) travel in the FMU's resources and are
imported by file path under names unique to this FMU.

Hold assumption: ``omega`` and the forces are held constant over each communication
step at the values set before it (zero-order hold); within that assumption every step is
exact.

No exception may leave a callback: pythonfmu's wrapper mishandles the reference counts
of a Python exception and corrupts the heap.  Every callback that fails logs with status
error and returns ``False``.  pythonfmu passes that on to the host only from ``do_step``
(``fmi2Discard``); it discards the result of ``exit_initialization_mode`` and of the
state callbacks.  So a failure there is also kept (``_failure``) and refuses every later
step with its message, until a valid state is set or the instance is reset: the host
learns of it at the next step at the latest, and nothing goes on from a state that was
not restored.
"""

import importlib.util
import json
import math
import os
import sys
import traceback

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

try:  # BLAS threads: the reduced model is small, threads only cost (wheelset.threads)
    from threadpoolctl import ThreadpoolController
except ImportError:  # reported by every instance
    ThreadpoolController = None

INTERFACE = json.loads("{}")  # written by the build

_OWN_STATE = ("x", "over_speed", "unstable")
#: Relative margin on the speed limits: hosts interpolate a constant speed with round-off.
_SPEED_TOLERANCE = 1e-9


def _load_module(name, path):
    """Import the file ``path`` as module ``name`` (reused if already loaded from it)."""
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == path:
        return module
    if not os.path.isfile(path):
        raise FileNotFoundError(f"resource {path} is missing")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look the module up while it executes
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


class WheelsetSlave(Fmi2Slave):
    author = "wheelset"
    description = "Rotating railway wheelset: reduced finite-element model, exact ZOH steps"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = INTERFACE.get("description", self.description)
        inputs, outputs = INTERFACE.get("inputs", []), INTERFACE.get("outputs", [])
        self.omega = 0.0
        self.u = np.zeros(len(inputs))
        self.y = np.zeros(len(outputs))
        self.x = None
        parameters = INTERFACE.get("parameters", {})
        self.damping_mass_coefficient = float(parameters.get("damping_mass_coefficient", 0.0))
        self.damping_stiffness_coefficient = float(
            parameters.get("damping_stiffness_coefficient", 0.0))
        self.over_speed = False
        self.unstable = False
        self._table_failure_logged = False
        self._model = self._damped = self._stepper = None
        self._broken = None
        self._failure = None  # a failed callback whose status the wrapper cannot return
        self._feedthrough = bool(INTERFACE.get("feedthrough"))  # D != 0 somewhere
        self._register(inputs, outputs)
        self._blas = None if ThreadpoolController is None else ThreadpoolController()
        if self._blas is None:
            self.log("threadpoolctl is not importable in the host's Python: BLAS threads "
                     "are not limited (on a busy machine set OPENBLAS_NUM_THREADS=1)",
                     Fmi2Status.warning)
        try:
            self._load_resources()
        except Exception as exc:  # reported by every later step
            self._broken = f"cannot load the FMU's resources: {exc}"
            self.log(self._broken, Fmi2Status.error)

    # ---------------------------------------------------------------- variables
    def _register(self, inputs, outputs):
        self.register_variable(Real("omega", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous, start=0.0,
                                    description="spin speed of the axle"))
        for i, port in enumerate(inputs):
            self.register_variable(Real(
                port["name"], causality=Fmi2Causality.input, start=0.0,
                variability=Fmi2Variability.continuous, description=port["description"],
                getter=lambda i=i: self.u[i], setter=lambda v, i=i: self._set_input(i, v)))
        for i, port in enumerate(outputs):
            self.register_variable(Real(
                port["name"], causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous, description=port["description"],
                getter=lambda i=i: self.y[i]))
        for name, text in (("damping_mass_coefficient", "a of the shaft damping a*M_s + b*K_s"),
                           ("damping_stiffness_coefficient",
                            "b of the shaft damping a*M_s + b*K_s")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable,
                                        description=text))

    def _set_input(self, i, value):
        self.u[i] = value
        if self._feedthrough and self._damped is not None:
            self._update_outputs()

    def _load_resources(self):
        prefix = __name__
        modules = INTERFACE["modules"]
        statespace = _load_module(f"{prefix}_statespace",
                                  os.path.join(self.resources, modules["statespace"]))
        self._stepping = _load_module(f"{prefix}_stepping",
                                      os.path.join(self.resources, modules["stepping"]))
        self._model = statespace.load(os.path.join(self.resources, INTERFACE["model_file"]))
        table_file = INTERFACE.get("speed_table")  # the build's checked speed table
        self._tables = ({} if table_file is None else
                        self._stepping.load_tables(os.path.join(self.resources, table_file)))
        ports = ([p["name"] for p in INTERFACE["inputs"]], [p["name"] for p in INTERFACE["outputs"]])
        if (list(self._model.input_names), list(self._model.output_names)) != ports:
            raise ValueError(f"{INTERFACE['model_file']}: its ports differ from the FMU's "
                             "model description")
        self.x = np.zeros(self._model.n_states)
        self._use_damping()

    def _use_damping(self):
        """Re-derive the damping when the parameters differ from the stepped model's."""
        a, b = self.damping_mass_coefficient, self.damping_stiffness_coefficient
        current = self._damped
        if current is not None and (a, b) == (current.damping_mass_coefficient,
                                              current.damping_stiffness_coefficient):
            return
        model = self._model
        if (a, b) != (model.damping_mass_coefficient, model.damping_stiffness_coefficient):
            model = model.with_damping(a, b)
        self._damped = model
        self._stepper = self._stepping.TableStepper(
            model.A0, model.A1, model.B, model.speed_max,
            tables=self._tables if model is self._model else None, on_fit=self._log_fit)
        self._threshold = model.stability_threshold
        self._threshold_known = model is self._model
        self._unstable_at = None
        self._update_outputs()

    def _log_fit(self, h, table, error, seconds):
        """Log a speed table fitted at run time, as the native FMU does."""
        if table is not None:
            self.log(f"speed table for h = {h:.17g} s: degree {table.degree}, worst relative "
                     f"error {error:.1e} at {table.degree + 2} check speeds, built in "
                     f"{1e3 * seconds:.1f} ms")
        elif not self._table_failure_logged:
            self.log(f"no speed table for h = {h:.17g} s meets the relative accuracy "
                     f"{self._stepping.TABLE_TOLERANCE:g} (last error {error:.1e}): every "
                     "step at a new speed is a matrix exponential", Fmi2Status.warning)
            self._table_failure_logged = True

    def _outputs(self, x):
        """``y = C x + D u``."""
        y = self._damped.C @ x
        if self._feedthrough:
            y += self._damped.D @ self.u
        return y

    def _update_outputs(self):
        self.y = self._outputs(self.x)

    # ---------------------------------------------------------------- checks
    def _bad_values(self):
        """Names of the inputs and parameters that are not finite numbers."""
        total = (self.omega + self.damping_mass_coefficient
                 + self.damping_stiffness_coefficient + float(self.u.sum()))
        if math.isfinite(total):  # the common case, in one test
            return []
        bad = [] if math.isfinite(self.omega) else ["omega"]
        bad += [p["name"] for p, v in zip(INTERFACE["inputs"], self.u) if not math.isfinite(v)]
        bad += [name for name in ("damping_mass_coefficient", "damping_stiffness_coefficient")
                if not math.isfinite(getattr(self, name))]
        return bad

    def _speed_problem(self):
        """Why ``omega`` is not admitted, or None."""
        limit, speed_max = INTERFACE["speed_limit"], INTERFACE["speed_max"]
        if abs(self.omega) <= limit * (1.0 + _SPEED_TOLERANCE):
            return None
        return (f"omega = {self.omega:.10g} rad/s is outside the admitted range |omega| <= "
                f"{limit:g} rad/s ({limit / speed_max:g} times the speed range |omega| <= "
                f"{speed_max:g} rad/s the model was reduced and checked for)")

    def _warn_speed(self):
        speed = abs(self.omega)
        limit = INTERFACE["speed_max"]
        over = speed > limit * (1.0 + _SPEED_TOLERANCE)
        if over and not self.over_speed:
            self.log(f"omega = {self.omega:g} rad/s is above the model's speed range "
                     f"|omega| <= {limit:g} rad/s: results are extrapolated",
                     Fmi2Status.warning)
        self.over_speed = over
        if self._threshold_known:
            unstable = (math.isfinite(self._threshold)
                        and speed > self._threshold * (1.0 + _SPEED_TOLERANCE))
        else:  # damping changed: threshold unknown, ask the step matrix (once a speed)
            if self._unstable_at is None or self._unstable_at[0] != self.omega:
                # A mode grows when its damping coefficient is below -1e-9, as in the
                # model's stability scan: round-off of an undamped mode does not count,
                # nor do the zeros of carried rigid-body coordinates (free supports).
                lam = self._damped.elastic_eigenvalues(float(self.omega))
                self._unstable_at = (self.omega, bool(np.any(lam.real > 1e-9 * np.abs(lam))))
            unstable = self._unstable_at[1]
        if unstable and not self.unstable:
            where = (f"above its stability threshold {self._threshold:g} rad/s"
                     if self._threshold_known else "with the damping parameters set")
            self.log(f"omega = {self.omega:g} rad/s: the model is unstable there "
                     f"({where}); its response grows without bound", Fmi2Status.warning)
        self.unstable = unstable

    # ---------------------------------------------------------------- FMI callbacks
    def exit_initialization_mode(self):
        try:
            if self._broken is not None:
                self.log(self._broken, Fmi2Status.error)
                return False
            bad = self._bad_values()
            if bad:
                self.log(f"initialization: {', '.join(bad)} not a finite number; every step "
                         "is refused until it is", Fmi2Status.error)
                return False
            speed = self._speed_problem()
            if speed:
                self.log(f"initialization: {speed}; every step is refused until it is "
                         "admitted", Fmi2Status.error)
                return False
            self._use_damping()
            self._update_outputs()
            return True
        except ValueError as exc:
            self.log(f"initialization: damping parameters: {exc}; every step is refused "
                     "until they are valid", Fmi2Status.error)
            return False
        except Exception:
            self.log(f"initialization failed; every step is refused until the cause is "
                     f"fixed:\n{traceback.format_exc()}", Fmi2Status.error)
            return False

    def do_step(self, current_time, step_size):
        try:
            if self._blas is None or self._cached_step(step_size):
                return self._step(current_time, step_size)
            # A new discretisation (a matrix exponential): one BLAS thread.
            with self._blas.limit(limits=1, user_api="blas"):
                return self._step(current_time, step_size)
        except Exception:
            self.log(f"step at t = {current_time!r} s failed:\n{traceback.format_exc()}",
                     Fmi2Status.error)
            return False

    def _cached_step(self, h):
        """True when this step reuses the last discretisation (no heavy linear algebra)."""
        damped = self._damped
        return (damped is not None and self._stepper is not None
                and (self.damping_mass_coefficient, self.damping_stiffness_coefficient)
                == (damped.damping_mass_coefficient, damped.damping_stiffness_coefficient)
                and self._stepper.cached(float(self.omega), float(h)))

    def _step(self, t, h):
        for failure in (self._broken, self._failure):
            if failure is not None:
                self.log(failure, Fmi2Status.error)
                return False
        if not (h > 0.0 and math.isfinite(h)):
            self.log(f"communication step size {h!r} s: expected a positive finite step",
                     Fmi2Status.error)
            return False
        bad = self._bad_values()
        if bad:
            self.log(f"step refused, state unchanged: {', '.join(bad)} not a finite number",
                     Fmi2Status.error)
            return False
        speed = self._speed_problem()
        if speed:
            self.log(f"step refused, state unchanged: {speed}", Fmi2Status.error)
            return False
        try:
            self._use_damping()
        except ValueError as exc:
            self.log(f"step refused, state unchanged: damping parameters: {exc}",
                     Fmi2Status.error)
            return False
        Ad, Bd = self._stepper.matrices(float(self.omega), float(h))
        self._warn_speed()
        with np.errstate(over="ignore", invalid="ignore"):
            x = Ad @ self.x + Bd @ self.u
            y = self._outputs(x)
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            cause = ("the model is unstable at this speed and its response has outgrown the "
                     "range of double precision" if self.unstable else
                     "the state or the inputs set are too large for double precision")
            self.log(f"step refused, state unchanged: the step from t = {t:g} s "
                     f"over h = {h:g} s at omega = {self.omega:g} rad/s gives a state or "
                     f"outputs that are not finite numbers: {cause}", Fmi2Status.error)
            return False
        self.x, self.y = x, y
        return True

    def _get_fmu_state(self):
        try:
            state = super()._get_fmu_state()
            state["x"] = None if self.x is None else self.x.tolist()
            state["over_speed"], state["unstable"] = self.over_speed, self.unstable
            return state
        except Exception:
            self._fail(f"getFMUstate failed:\n{traceback.format_exc()}")
            return None

    def _set_fmu_state(self, state):
        try:
            problem = self._state_problem(state)
            if problem:
                self._fail(f"setFMUstate: {problem}; the instance's state is unchanged")
                return False
            state = dict(state)
            own = {key: state.pop(key) for key in _OWN_STATE}
            outputs = {p["name"] for p in INTERFACE["outputs"]}
            super()._set_fmu_state({k: v for k, v in state.items() if k not in outputs})
            self.x = None if own["x"] is None else np.array(own["x"], dtype=float)
            self.over_speed = bool(own["over_speed"])
            self.unstable = bool(own["unstable"])
            self._failure = None
            if self._broken is None and not self._bad_values():
                self._use_damping()
                self._update_outputs()
            return True
        except Exception:
            self._fail(f"setFMUstate failed:\n{traceback.format_exc()}")
            return False

    def _state_problem(self, state):
        """What is wrong with a state to be set, or None."""
        if not isinstance(state, dict):
            return f"expected a state of this FMU, found {type(state).__name__}"
        missing = [key for key in _OWN_STATE if key not in state]
        if missing:
            return f"not a state of this FMU (no {', '.join(missing)})"
        x = state["x"]
        if x is not None and (self.x is None or len(x) != len(self.x)):
            return (f"its state vector has {len(x)} entries, this model "
                    f"{'none' if self.x is None else len(self.x)}")
        return None

    def _fail(self, message):
        """Log a failure that the wrapper cannot return, and refuse later steps."""
        self._failure = message
        self.log(message, Fmi2Status.error)
