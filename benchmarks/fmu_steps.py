"""Communication steps per second of the wheelset FMU in ``fmpy.simulate_fmu``.

    python benchmarks/fmu_steps.py [build/ru1sh.fmu] [--steps N] [--repeat R]

``omega`` and every force input are driven by an input signal (the forces vary every
step, the speed is held constant), once for the wheelset FMU and once for a trivial
pythonfmu FMU with the same variables whose step does nothing, in the same run; the
target is at least half the trivial FMU's rate.  Then a speed run-up (``omega`` ramped
0 -> speed.max over the run, so every step re-discretises: one matrix exponential a
step) gives the cost per step of a run-up.  Each figure is the best of ``--repeat`` runs,
timed around ``simulate_fmu`` as a whole (instantiation included).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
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
        start = time.perf_counter()
        result = simulate_fmu(str(fmu), stop_time=steps * h, output_interval=h, input=data)
        best = min(best, time.perf_counter() - start)
        if len(result) != steps + 1:
            raise RuntimeError(f"{fmu}: the simulation stopped after {len(result) - 1} steps")
    return steps / best


def speed_max(fmu: Path) -> float:
    """``speed_max`` of the reduced model in the FMU's resources [rad/s]."""
    from wheelset.statespace import load

    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(fmu) as z:
        z.extract("resources/reduced_model.npz", tmp)
        return load(Path(tmp) / "resources" / "reduced_model.npz").speed_max


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("fmu", nargs="?", default=str(ROOT / "build" / "ru1sh.fmu"))
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--step-size", type=float, default=1e-4)
    args = parser.parse_args(argv)
    fmu, h, n = Path(args.fmu), args.step_size, args.steps
    inputs, _, _ = variables(fmu)
    top = speed_max(fmu)
    with tempfile.TemporaryDirectory() as tmp:
        trivial = trivial_fmu(fmu, Path(tmp))
        constant = lambda t: np.full_like(t, 0.5 * top)  # noqa: E731
        rate_trivial = steps_per_second(trivial, inputs, n, h, constant, args.repeat)
        rate = steps_per_second(fmu, inputs, n, h, constant, args.repeat)
    ramp_steps = max(n // 10, 50)
    ramp = lambda t: top * t / (ramp_steps * h)  # noqa: E731
    rate_ramp = steps_per_second(fmu, inputs, ramp_steps, h, ramp, args.repeat)
    ratio = rate / rate_trivial
    print(f"| case | steps/s | cost per step |\n|---|---:|---:|\n"
          f"| trivial pythonfmu FMU, same variables | {rate_trivial:,.0f} | "
          f"{1e6 / rate_trivial:.1f} us |\n"
          f"| wheelset FMU, constant speed | {rate:,.0f} | {1e6 / rate:.1f} us |\n"
          f"| wheelset FMU, speed run-up 0..{top:g} rad/s | {rate_ramp:,.0f} | "
          f"{1e3 / rate_ramp:.2f} ms |")
    verdict = "met" if ratio >= 0.5 else "MISSED"
    print(f"constant speed: {ratio:.2f} of the trivial FMU's rate (target >= 0.5: {verdict})")
    return 0 if ratio >= 0.5 else 1


if __name__ == "__main__":
    run_then_exit(lambda: main(sys.argv[1:]))
