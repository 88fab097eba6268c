"""Communication steps per second of the native and the pythonfmu wheelset FMU, in
``fmpy.simulate_fmu`` and in libcosimpy, at constant speed and in a speed run-up, and the
time of one native step in a C host; all in one run.

    python benchmarks/fmu_steps.py [build/ru1sh.fmu] [--steps N] [--repeat R]

The native FMU is the one ``build_fmu.py`` builds (``build/ru1sh.fmu``); the pythonfmu
FMU of the same reduced model (``build/ru1sh_fmu_model.npz``, written by that build) is
built here into a temporary folder, beside a trivial pythonfmu FMU with the same
variables whose step does nothing.

- fmpy: ``omega`` and every force input driven by an input signal (the forces vary
  every step); constant speed, then ``omega`` ramped 0 -> speed.max over the run (a new
  speed every step).  Timed around ``simulate_fmu`` as a whole.
- libcosimpy: one instance, the whole run in one ``execution.step(N)``, so no Python
  runs between steps; ``omega`` is set before every step by a libcosim scenario
  (override events: the same value at constant speed, a ramp in the run-up), and once
  more at constant speed without any events (the rate the 10x target compares).
- C host (``tests/native/host.c``, compiled here): one native step with its setReal and
  getReal calls, constant speed and run-up.

Targets: native at least 10x the pythonfmu FMU in libcosimpy; a run-up at least half the
constant-speed rate for both backends in both hosts; one native step at most 5 us;
the pythonfmu FMU at least half the trivial FMU's rate at constant speed in fmpy.  Each
figure is the best of ``--repeat`` rounds, each round measuring every case once, in CPU
time of the process (the machines are shared: wall time would count other jobs' turns).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import xml.etree.ElementTree as ET  # noqa: E402
import zipfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from wheelset.fmu import run_then_exit  # noqa: E402

TRIVIAL = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

INPUTS = {inputs!r}
OUTPUTS = {outputs!r}
PARAMETERS = {parameters!r}


class TrivialWheelset(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0,
                                        variability=Fmi2Variability.continuous))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))
        for name in PARAMETERS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        return True
'''


def variables(fmu: Path) -> tuple[list[str], list[str], list[str]]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    by = {c: [v.name for v in md.modelVariables if v.causality == c]
          for c in ("input", "output", "parameter")}
    return by["input"], by["output"], by["parameter"]


def trivial_fmu(fmu: Path, folder: Path) -> Path:
    """A pythonfmu FMU with the variables of ``fmu`` and an empty step."""
    from pythonfmu import FmuBuilder

    inputs, outputs, parameters = variables(fmu)
    script = folder / "trivial_wheelset.py"
    script.write_text(TRIVIAL.format(inputs=inputs, outputs=outputs, parameters=parameters))
    return FmuBuilder.build_FMU(script, dest=folder / "trivial.fmu")


def signal(inputs: list[str], steps: int, h: float, speed) -> np.ndarray:
    """Every input driven: ``omega`` by ``speed(t)``, the forces by sines."""
    t = np.arange(steps + 1) * h
    out = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in inputs])
    out["time"] = t
    for j, name in enumerate(inputs):
        out[name] = speed(t) if name == "omega" else 1e4 * np.sin(2 * np.pi * (5 + j) * t)
    return out


def steps_per_second(fmu: Path, inputs, steps: int, h: float, speed, repeat: int) -> float:
    from fmpy import simulate_fmu

    data = signal(inputs, steps, h, speed)
    best = np.inf
    for _ in range(repeat):
        start = time.process_time()
        result = simulate_fmu(str(fmu), stop_time=steps * h, output_interval=h, input=data)
        best = min(best, time.process_time() - start)
        if len(result) != steps + 1:
            raise RuntimeError(f"{fmu}: the simulation stopped after {len(result) - 1} steps")
    return steps / best


def libcosim_steps_per_second(fmu: Path, steps: int, h: float, speed, repeat: int,
                              folder: Path, events: bool = True) -> float:
    """One instance in libcosim, all steps in one ``execution.step(steps)``; with
    ``events``, ``omega`` is set before every step by a libcosim scenario (override
    events: a new value every step in a run-up, the same at constant speed)."""
    import json

    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    times = np.arange(steps) * h
    speeds = speed(times)
    scenario = folder / "run_up.json"
    events = [dict(time=float(t), model="wheelset", variable="omega", action="override",
                   value=float(w)) for t, w in zip(times[1:], speeds[1:])] if events else []
    scenario.write_text(json.dumps(dict(events=events, end=float(steps * h))))
    best = np.inf
    for _ in range(repeat):
        execution = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
        index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu.resolve()),
                                                          instance_name="wheelset"))
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        execution.real_initial_value(index, refs["omega"], float(speeds[0]))
        if events:
            manager = CosimManipulator.create_scenario_manager()
            execution.add_manipulator(manager)
            if not execution.load_scenario(manager, str(scenario)):
                raise RuntimeError(f"libcosim could not load the scenario {scenario}")
        start = time.process_time()
        if not execution.step(steps):
            raise RuntimeError(f"{fmu}: libcosim step failed")
        best = min(best, time.process_time() - start)
    return steps / best


def c_host_step(fmu: Path, folder: Path, steps: int = 20000,
                repeat: int = 3) -> tuple[float, float]:
    """Microseconds of one native step in the C host, best of ``repeat`` runs: constant
    speed, run-up."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    guid = ET.parse(folder / "modelDescription.xml").getroot().get("guid")
    compiler = shutil.which("gcc") or shutil.which("cc")
    command = [compiler] if compiler else [sys.executable, "-m", "ziglang", "cc"]
    host = folder / "host"
    subprocess.run(command + ["-std=c99", "-O2", "-I", str(folder / "sources"), "-o",
                              str(host), str(ROOT / "tests" / "native" / "host.c"), "-ldl",
                              "-lm"], check=True)
    library = next((folder / "binaries" / "linux64").glob("*.so"))
    best = (np.inf, np.inf)
    for _ in range(repeat):
        out = subprocess.run([str(host), str(library), guid, "bench", str(steps)],
                             check=True, capture_output=True, text=True).stdout
        found = dict(re.findall(r"(\w+)_us=([0-9.]+)", out))
        best = (min(best[0], float(found["constant"])), min(best[1], float(found["runup"])))
    return best


def main(argv) -> int:
    from wheelset.reduction import statespace
    from wheelset.fmu import build_fmu

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("fmu", nargs="?", default=str(ROOT / "build" / "ru1sh.fmu"),
                        help="the native FMU (default build/ru1sh.fmu)")
    parser.add_argument("--model", default=str(ROOT / "build" / "ru1sh_fmu_model.npz"),
                        help="its reduced model, for the pythonfmu FMU")
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--step-size", type=float, default=1e-4)
    args = parser.parse_args(argv)
    native, h, n = Path(args.fmu), args.step_size, args.steps
    reduced = statespace.load(args.model)
    top = reduced.speed_max
    inputs, _, _ = variables(native)
    constant = lambda t: np.full_like(t, 0.5 * top)  # noqa: E731
    ramp = lambda t: top * t / (n * h)  # noqa: E731
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        python = build_fmu(reduced, folder / "ru1sh_pythonfmu.fmu")
        trivial = trivial_fmu(native, folder)
        cases = {("trivial", "fmpy", "constant"): lambda: steps_per_second(
            trivial, inputs, n, h, constant, 1)}
        for backend, fmu in (("native", native), ("pythonfmu", python)):
            for case, speed in (("constant", constant), ("run-up", ramp)):
                cases[backend, "fmpy", case] = (
                    lambda fmu=fmu, speed=speed: steps_per_second(fmu, inputs, n, h, speed, 1))
                cases[backend, "libcosimpy", case] = (
                    lambda fmu=fmu, speed=speed: libcosim_steps_per_second(
                        fmu, n, h, speed, 1, folder))
            cases[backend, "libcosimpy", "free"] = (
                lambda fmu=fmu: libcosim_steps_per_second(fmu, n, h, constant, 1, folder,
                                                          events=False))
        # rounds over every case, best of each: a machine whose load changes during the
        # run slows every case alike instead of one
        for _ in range(args.repeat):
            for key, measure in cases.items():
                rates[key] = max(rates.get(key, 0.0), measure())
        host_constant, host_runup = c_host_step(native, folder / "host",
                                                repeat=args.repeat)
    lines = ["| FMU | host | constant speed [steps/s] | run-up 0..%g rad/s [steps/s] | "
             "run-up / constant |" % top, "|---|---|---:|---:|---:|"]
    for backend in ("native", "pythonfmu"):
        lines.append(f"| {backend} | libcosimpy, no events | "
                     f"{rates[backend, 'libcosimpy', 'free']:,.0f} | - | - |")
    for backend in ("native", "pythonfmu"):
        for host in ("fmpy", "libcosimpy"):
            c, r = rates[backend, host, "constant"], rates[backend, host, "run-up"]
            lines.append(f"| {backend} | {host} | {c:,.0f} | {r:,.0f} | {r / c:.2f} |")
    lines.append(f"| trivial pythonfmu | fmpy | {rates['trivial', 'fmpy', 'constant']:,.0f} "
                 "| - | - |")
    lines.append(f"| native | C host | {1e6 / host_constant:,.0f} ({host_constant:.2f} us) | "
                 f"{1e6 / host_runup:,.0f} ({host_runup:.2f} us) | "
                 f"{host_constant / host_runup:.2f} |")
    print("\n".join(lines))
    speedup = rates["native", "libcosimpy", "free"] / rates["pythonfmu", "libcosimpy", "free"]
    checks = [(f"native / pythonfmu in libcosimpy at constant speed: {speedup:.1f}x",
               speedup >= 10, ">= 10")]
    for backend in ("native", "pythonfmu"):
        for host in ("fmpy", "libcosimpy"):
            ratio = rates[backend, host, "run-up"] / rates[backend, host, "constant"]
            checks.append((f"{backend} in {host}: run-up at {ratio:.2f} of the constant-speed "
                           "rate", ratio >= 0.5, ">= 0.5"))
    checks.append((f"one native step in the C host: {host_constant:.2f} us at constant speed, "
                   f"{host_runup:.2f} us in a run-up", host_constant <= 5.0, "<= 5 us"))
    trivial_ratio = rates["pythonfmu", "fmpy", "constant"] / rates["trivial", "fmpy", "constant"]
    checks.append((f"pythonfmu FMU at {trivial_ratio:.2f} of the trivial FMU's rate in fmpy",
                   trivial_ratio >= 0.5, ">= 0.5"))
    for text, ok, target in checks:
        print(f"{text} (target {target}: {'met' if ok else 'MISSED'})")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    run_then_exit(lambda: main(sys.argv[1:]))
