"""Runs one FMU scenario in its own process: ``python fmu_runner.py JOB.json RESULT.npz``.

The pythonfmu wrapper can abort at interpreter shutdown once FMUs have run in a process
(heap corruption in its exit-time destructors).  So every FMU simulation of the tests
runs here: the scenario's results are written to ``RESULT.npz`` (atomically), the
streams flushed, and the process ends with ``os._exit(0)``, before any shutdown code.
A scenario that fails prints its traceback and ends with ``os._exit(1)`` and no result
file, so a failed simulation still fails its test.

Each scenario returns a dict of arrays; log messages come back as the string array
``log`` (``"status|message"`` per message).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import json  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

NS = 1_000_000_000


def _signal(job):
    """fmpy input signal from ``job["input"] = {"time": [...], name: [...]}``."""
    spec = job.get("input")
    if not spec:
        return None
    names = [n for n in spec if n != "time"]
    out = np.zeros(len(spec["time"]), dtype=[("time", float)] + [(n, float) for n in names])
    for name in ["time"] + names:
        out[name] = spec[name]
    return out


def simulate(job):
    """``fmpy.simulate_fmu``; log captured; an exception is a result when expected."""
    from fmpy import simulate_fmu

    log = []

    def logger(*args):
        # FMI 2.0: (component, instance, status, category, message);
        # FMI 3.0: (environment, status, category, message)
        status, message = args[-3], args[-1]
        text = message.decode() if isinstance(message, bytes) else str(message)
        log.append(f"{status}|{text}")

    out = {}
    try:
        result = simulate_fmu(job["fmu"], stop_time=job.get("stop_time", 0.01),
                              output_interval=job.get("output_interval", 1e-4),
                              input=_signal(job), start_values=job.get("start_values", {}),
                              logger=logger, debug_logging=True)
        for name in result.dtype.names:
            out[name] = result[name]
    except Exception as exc:
        if not job.get("expect_error"):
            raise
        out["error"] = np.array(f"{type(exc).__name__}: {exc}")
    out["log"] = np.array(log, dtype=str)
    return out


class Fmi3AsFmi2:
    """An fmpy FMI 3.0 instance under the FMI 2.0 names the scenarios call, so that every
    scenario drives an FMU of either version unchanged (FMI 3.0's ``fmi3SetFloat64`` for
    ``setReal``, its derivatives for ``getDerivatives``, its start time at
    ``enterInitializationMode``, ...)."""

    def __init__(self, fmu):
        self.fmu, self.start_time = fmu, 0.0

    def __getattr__(self, name):
        return getattr(self.fmu, name)

    def setupExperiment(self, startTime=0.0):
        self.start_time = startTime

    def enterInitializationMode(self):
        self.fmu.enterInitializationMode(startTime=self.start_time)

    def setReal(self, vr, values):
        self.fmu.setFloat64(vr, values)

    def getReal(self, vr):
        return self.fmu.getFloat64(vr)

    def getFMUstate(self):
        return self.fmu.getFMUState()

    def setFMUstate(self, state):
        self.fmu.setFMUState(state)

    def serializeFMUstate(self, state):
        return self.fmu.serializeFMUState(state)

    def deSerializeFMUstate(self, blob):
        return self.fmu.deserializeFMUState(blob)

    def getDerivatives(self, dx, n):
        self.fmu.getContinuousStateDerivatives(dx, n)

    def doStep(self, t, h, noSetFMUStatePriorToCurrentPoint=True):
        self.fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint)


def fmi_instance(md, folder, interface, name, log):
    """An instantiated fmpy instance of ``interface`` (``"cs"`` or ``"me"``) of the FMU
    unzipped in ``folder``, FMI 2.0 or 3.0 as ``md`` says (3.0 under the 2.0 names:
    :class:`Fmi3AsFmi2`), logging on, its messages appended to ``log``."""
    identifier = (md.coSimulation if interface == "cs" else md.modelExchange).modelIdentifier
    common = dict(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier,
                  instanceName=name)
    if md.fmiVersion.startswith("3"):
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        fmu = (FMU3Slave if interface == "cs" else FMU3Model)(**common)
        fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                        log.append(f"{status}|{message.decode()}"))
        return Fmi3AsFmi2(fmu)
    from fmpy.fmi2 import FMU2Model, FMU2Slave

    fmu = (FMU2Slave if interface == "cs" else FMU2Model)(**common)
    fmu.instantiate(callbacks=_fmi2_callbacks(log, fmu), loggingOn=True)
    return fmu


def _fmi2_callbacks(log, owner):
    """FMI 2.0 host callbacks whose logger appends to ``log``, kept alive by ``owner``."""
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    def logger(component, instance, status, category, message):
        log.append(f"{status}|{message.decode()}")

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    owner.host_callbacks = callbacks  # the host must keep the callbacks alive
    return callbacks


class Slave:
    """One Co-Simulation instance driven through fmpy's low-level interface (FMI 2.0 or
    3.0, :func:`fmi_instance`)."""

    def __init__(self, fmu, name="instance", unzipped=None, start_values=None):
        from fmpy import extract, read_model_description

        self.md = read_model_description(fmu)
        self.dir = unzipped or extract(fmu)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.log = []
        self.fmu = fmi_instance(self.md, self.dir, "cs", name, self.log)
        self.start(start_values)

    def start(self, values=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(values)
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def set(self, values):
        if values:
            self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def run(self, steps, h, values=None):
        """``steps`` steps of ``h``; the outputs after each, shape (steps, p)."""
        rows = []
        for _ in range(steps):
            self.set(values)
            self.fmu.doStep(self.t, h)
            self.t += h
            rows.append(self.fmu.getReal([self.vr[n] for n in self.outputs]))
        return np.array(rows)


def state(job):
    """Get/set and serialize/deserialize state; reset; the trajectories after each."""
    s = Slave(job["fmu"])
    h, n, forces = job["h"], job["steps"], job["inputs"]
    first = s.run(n, h, forces)
    saved = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(saved)
    t_saved = s.t
    reference = s.run(n, h, forces)
    s.fmu.setFMUstate(saved)
    s.t = t_saved
    restored = s.run(n, h, forces)
    s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
    s.t = t_saved
    deserialized = s.run(n, h, forces)
    s.fmu.reset()
    s.start()
    after_reset = s.run(n, h, forces)
    s.fmu.terminate()
    s.fmu.freeInstance()
    return dict(first=first, reference=reference, restored=restored,
                deserialized=deserialized, after_reset=after_reset, blob_size=len(blob))


def instances(job):
    """Two instances of one FMU stepped in turn with different inputs, and each alone."""
    h, n = job["h"], job["steps"]
    a, b = Slave(job["fmu"], "front"), Slave(job["fmu"], "rear")
    together_a, together_b = [], []
    for _ in range(n):
        together_a.append(a.run(1, h, job["inputs_a"])[0])
        together_b.append(b.run(1, h, job["inputs_b"])[0])
    alone = Slave(job["fmu"], "alone")
    alone_a = alone.run(n, h, job["inputs_a"])
    return dict(together_a=np.array(together_a), together_b=np.array(together_b),
                alone_a=alone_a)


def variable_step(job):
    """The same interval in steps of varying size and in equal steps (constant inputs)."""
    sizes = job["sizes"]
    a = Slave(job["fmu"], "varying")
    varying = np.array([a.run(1, h, job["inputs"])[0] for h in sizes])
    b = Slave(job["fmu"], "equal")
    h = job["h"]
    equal = b.run(int(round(sum(sizes) / h)), h, job["inputs"])
    return dict(varying_end=varying[-1], equal_end=equal[-1])


def step_status(job):
    """A single ``doStep`` of size ``h`` after ``warmup`` good steps: its status."""
    from fmpy.fmi1 import FMICallException

    s = Slave(job["fmu"])
    before = s.run(job.get("warmup", 3), 1e-4, job.get("inputs"))
    s.set(job.get("bad", {}))
    try:
        s.fmu.doStep(s.t, job["h"])
        status = "ok"
    except FMICallException as exc:
        status = f"refused: {exc}"
    after = s.fmu.getReal([s.vr[n] for n in s.outputs])
    return dict(status=np.array(status), before=before[-1], after=np.array(after),
                log=np.array(s.log, dtype=str))


def foreign_state(job):
    """Set a state that is not this FMU's (a deserialized foreign blob), step, then set
    a good state again and step."""
    from fmpy.fmi1 import FMICallException

    s = Slave(job["fmu"])
    s.run(3, 1e-4, job["inputs"])
    good, t_good = s.fmu.getFMUstate(), s.t
    reference = s.run(2, 1e-4, job["inputs"])
    statuses = []
    for blob in job["blobs"]:
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob.encode()))
        try:
            s.fmu.doStep(s.t, 1e-4)
            statuses.append("ok")
        except FMICallException as exc:
            statuses.append(f"refused: {exc}")
    s.fmu.setFMUstate(good)
    s.t = t_good
    resumed = s.run(2, 1e-4, job["inputs"])
    return dict(statuses=np.array(statuses), reference=reference, resumed=resumed,
                log=np.array(s.log, dtype=str))


def two_models(job):
    """Two different wheelset FMUs simulated in turn in one process."""
    out = {}
    for key, fmu in job["fmus"].items():
        result = simulate(dict(job, fmu=fmu))
        out.update({f"{key}:{name}": value for name, value in result.items()})
    return out


def validate(job):
    """The time-domain validation of :mod:`wheelset.fmu.validation`."""
    from wheelset.fe.model import load_model
    from wheelset.fmu import validation as fmu_validation
    from wheelset.reduction import statespace

    report = fmu_validation.validate(job["fmu"], load_model(job["model"]),
                                     statespace.load(job["reduced"]))
    return dict(passed=np.array(report.passed), table=np.array(fmu_validation.table(report)),
                speeds=np.array([s.speed for s in report.speeds]),
                worst_frequency=np.array(max(m.frequency_error for s in report.speeds
                                             for m in s.matches)),
                worst_decay=np.array(max(m.decay_error for s in report.speeds
                                         for m in s.matches)))


def libcosim(job):
    """Two instances (front, rear) in one libcosim execution; the outputs every step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    fmu = os.path.abspath(job["fmu"])
    execution = CosimExecution.from_step_size(step_size=int(round(job["h"] * NS)))
    out = {}
    indices = {}
    for name in ("front", "rear"):
        indices[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=fmu,
                                                                  instance_name=name))
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(indices["front"])}
    outputs = job["outputs"]
    for name, values in job["start_values"].items():
        for var, value in values.items():
            execution.real_initial_value(indices[name], refs[var], float(value))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    rows = {name: [] for name in indices}
    for _ in range(job["steps"]):
        if not execution.step(1):
            raise RuntimeError("libcosim step failed")
        for name, index in indices.items():
            rows[name].append(observer.last_real_values(index, [refs[o] for o in outputs]))
    for name in indices:
        out[name] = np.array(rows[name])
    return out


def simulate_each(job):
    """Several ``simulate`` runs in one process: ``job["runs"] = {key: job}``; the
    results of each run prefixed ``key:``."""
    out = {}
    for key, run in job["runs"].items():
        out.update({f"{key}:{name}": value for name, value in simulate(run).items()})
    return out


def feedthrough(job):
    """Finite differences of the outputs after one step of ``h`` against each input:
    a fresh instance per run (inputs ``job["inputs"]`` set from initialization on, then
    each input moved by ``job["delta"]`` times its value); ``change[j, i]`` output j's
    change for input i."""
    base = dict(job["inputs"])

    def outputs_with(values, k):
        slave = Slave(job["fmu"], name=f"run{k}", start_values=values)
        return slave.run(1, job["h"])[0], slave

    reference, slave = outputs_with(base, 0)
    changes = []
    for k, name in enumerate(slave.inputs, start=1):
        moved = {**base, name: base[name] * (1.0 + job["delta"])}
        changes.append(outputs_with(moved, k)[0] - reference)
    return dict(inputs=np.array(slave.inputs), outputs=np.array(slave.outputs),
                reference=reference, change=np.array(changes).T)


def held_outputs(job):
    """After ``steps`` steps with ``inputs``: the outputs, then the outputs again after
    every input is set to ``moved`` without a step (direct feedthrough would show)."""
    slave = Slave(job["fmu"])
    before = slave.run(job["steps"], job["h"], job["inputs"])[-1]
    slave.set({name: job["moved"].get(name, 1e3) for name in slave.inputs})
    after = np.array(slave.fmu.getReal([slave.vr[n] for n in slave.outputs]))
    return dict(before=before, after=after, outputs=np.array(slave.outputs))


SCENARIOS = dict(simulate=simulate, state=state, instances=instances,
                 variable_step=variable_step, step_status=step_status, libcosim=libcosim,
                 two_models=two_models, validate=validate, foreign_state=foreign_state,
                 simulate_each=simulate_each, feedthrough=feedthrough,
                 held_outputs=held_outputs)


def main(job_file, result_file):
    with open(job_file) as handle:
        job = json.load(handle)
    result = SCENARIOS[job["scenario"]](job)
    tmp = result_file + ".tmp.npz"
    np.savez(tmp, **result)
    shutil.move(tmp, result_file)


def simulate_me(job):
    """``fmpy.simulate_fmu`` as Model Exchange with CVode at ``job["rtol"]``."""
    from fmpy import simulate_fmu

    result = simulate_fmu(job["fmu"], fmi_type="ModelExchange", solver="CVode",
                          relative_tolerance=job["rtol"], stop_time=job["stop_time"],
                          output_interval=job["output_interval"],
                          start_values=job.get("start_values", {}), input=_signal(job))
    return {name: result[name] for name in result.dtype.names}


def set_status(job):
    """After ``warmup`` good steps, ``fmi2SetReal`` of the bad values: its status, the
    outputs and states before and after, and one more good step."""
    from fmpy.fmi1 import FMICallException

    s = Slave(job["fmu"])
    s.run(job.get("warmup", 3), job["h"], job.get("inputs"))
    states = [s.vr[n] for n in job.get("states", [])]
    before = s.fmu.getReal([s.vr[n] for n in s.outputs] + states)
    try:
        s.set(job["bad"])
        status = "ok"
    except FMICallException as exc:
        status = f"refused: {exc}"
    after = s.fmu.getReal([s.vr[n] for n in s.outputs] + states)
    good = s.run(1, job["h"], job.get("inputs"))[0]
    return dict(status=np.array(status), before=np.array(before), after=np.array(after),
                next=good, log=np.array(s.log, dtype=str))


def until_refused(job):
    """Steps of ``h`` with ``inputs`` set before each until one is refused (or
    ``steps`` are done): the outputs after each accepted step, the outputs after the
    refusal, the time of the refused step and its status."""
    from fmpy.fmi1 import FMICallException

    s = Slave(job["fmu"])
    rows, status = [], "ok"
    for _ in range(job["steps"]):
        s.set(job["inputs"])
        try:
            s.fmu.doStep(s.t, job["h"])
        except FMICallException as exc:
            status = f"refused: {exc}"
            break
        s.t += job["h"]
        rows.append(s.fmu.getReal([s.vr[n] for n in s.outputs]))
    after = s.fmu.getReal([s.vr[n] for n in s.outputs])
    return dict(outputs=np.array(rows), after=np.array(after), time=np.array(s.t),
                status=np.array(status), log=np.array(s.log, dtype=str))


def _me_model(fmu, name="me"):
    """A Model Exchange instance through fmpy's low-level interface (FMI 2.0 or 3.0,
    :func:`fmi_instance`), in continuous-time mode; (model, value references by name,
    model description, host whose ``log`` holds the messages)."""
    from types import SimpleNamespace

    from fmpy import extract, read_model_description

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    host = SimpleNamespace(log=[])
    model = fmi_instance(md, extract(fmu), "me", name, host.log)
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.enterContinuousTimeMode()
    return model, vr, md, host


def me_speed(job):
    """Model Exchange through fmpy's low-level interface: ``fmi2SetReal`` of ``values``
    (omega, forces, states), then of each of ``bad`` in turn; after each, its status,
    the status of ``fmi2GetDerivatives`` and the derivatives it left."""
    import ctypes

    from fmpy.fmi1 import FMICallException

    model, vr, md, host = _me_model(job["fmu"])
    n = md.numberOfContinuousStates
    dx = (ctypes.c_double * n)()

    def status_of(call, *args):
        try:
            call(*args)
            return "ok"
        except FMICallException as exc:
            return f"refused: {exc}"

    rows, set_statuses, derivative_statuses = [], [], []
    for values in [job["values"]] + job["bad"]:
        set_statuses.append(status_of(model.setReal, [vr[k] for k in values],
                                      list(values.values())))
        derivative_statuses.append(status_of(model.getDerivatives, dx, n))
        rows.append(np.array(dx[:]))
    model.terminate()
    model.freeInstance()
    return dict(derivatives=np.array(rows), set_status=np.array(set_statuses),
                derivative_status=np.array(derivative_statuses),
                log=np.array(host.log, dtype=str))


def jacobian(job):
    """At ``values`` (omega, inputs, states by name): the Jacobian of the derivatives and
    the outputs with respect to the states, the inputs and omega, column by column from
    ``fmi2GetDirectionalDerivative`` (seed 1) and by central differences of the FMU's own
    ``fmi2GetDerivatives`` and outputs (steps ``relative_step`` times each known's size,
    at least ``absolute_step``); then the status and message of a refused call (an
    input as the unknown)."""
    import ctypes

    from fmpy.fmi1 import FMICallException

    model, vr, md, host = _me_model(job["fmu"])
    n = md.numberOfContinuousStates
    states = [md.derivatives[i].variable.derivative.name for i in range(n)]
    derivatives = [md.derivatives[i].variable.name for i in range(n)]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    knowns = states + inputs
    unknowns = derivatives + outputs
    values = {name: 0.0 for name in knowns}
    values.update(job["values"])
    model.setReal([vr[k] for k in values], list(values.values()))
    dx = (ctypes.c_double * n)()

    def evaluate():
        model.getDerivatives(dx, n)
        return np.concatenate([dx[:], model.getReal([vr[k] for k in outputs])])

    exact = np.array([model.getDirectionalDerivative([vr[u] for u in unknowns], [vr[k]], [1.0])
                      for k in knowns]).T
    combined = np.array(model.getDirectionalDerivative(
        [vr[u] for u in unknowns], [vr[k] for k in knowns], job["seed"]))
    differences = np.empty_like(exact)
    for column, name in enumerate(knowns):
        step = max(job["relative_step"] * abs(values[name]), job["absolute_step"][
            "state" if name in states else "omega" if name == "omega" else "input"])
        model.setReal([vr[name]], [values[name] + step])
        up = evaluate()
        model.setReal([vr[name]], [values[name] - step])
        down = evaluate()
        model.setReal([vr[name]], [values[name]])
        differences[:, column] = (up - down) / (2 * step)
    try:
        model.getDirectionalDerivative([vr[inputs[1]]], [vr[states[0]]], [1.0])
        refused = "ok"
    except FMICallException as exc:
        refused = f"refused: {exc}"
    model.terminate()
    model.freeInstance()
    return dict(exact=exact, differences=differences, combined=combined,
                knowns=np.array(knowns), unknowns=np.array(unknowns),
                refused=np.array(refused), log=np.array(host.log, dtype=str))


def implicit_euler(job):
    """A Model Exchange host with an implicit integrator: backward Euler steps of ``h``
    with ``values`` held, each one Newton iteration from the FMU's own derivatives and
    its Jacobian with respect to the states from ``fmi2GetDirectionalDerivative``
    (exact for a linear model: the iteration lands on the implicit step).  The states
    after every step."""
    import ctypes

    model, vr, md, _ = _me_model(job["fmu"])
    n = md.numberOfContinuousStates
    model.setReal([vr[k] for k in job["values"]], list(job["values"].values()))
    state_refs = [md.derivatives[i].variable.derivative.valueReference for i in range(n)]
    derivative_refs = [md.derivatives[i].variable.valueReference for i in range(n)]
    x = (ctypes.c_double * n)()
    dx = (ctypes.c_double * n)()
    model.getContinuousStates(x, n)
    h, t, rows = job["h"], 0.0, []
    for _ in range(job["steps"]):
        jac = np.array([model.getDirectionalDerivative(derivative_refs, [r], [1.0])
                        for r in state_refs]).T
        model.getDerivatives(dx, n)
        step = np.linalg.solve(np.eye(n) - h * jac, h * np.array(dx[:]))
        t += h
        model.setTime(t)
        x_new = np.array(x[:]) + step
        x = (ctypes.c_double * n)(*x_new)
        model.setContinuousStates(x, n)
        model.completedIntegratorStep()
        rows.append(x_new)
    model.terminate()
    model.freeInstance()
    return dict(states=np.array(rows))


SCENARIOS.update(simulate_me=simulate_me, set_status=set_status, until_refused=until_refused,
                 me_speed=me_speed, jacobian=jacobian, implicit_euler=implicit_euler)


if __name__ == "__main__":
    from wheelset.commandline import run_then_exit

    run_then_exit(lambda: main(*sys.argv[1:3]) or 0)
