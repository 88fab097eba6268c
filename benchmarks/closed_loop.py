"""Wall time of one simulated second of the closed loop (wheelset, two contacts, two
suspensions) in libcosim at the recommended communication step, with each wheelset
backend available.

    python benchmarks/closed_loop.py [systems/closed_loop.toml] [--step H] [--time T]
                                     [--backend pythonfmu|native ...]

For each backend the package is built (free wheelset FMU of that backend, the contact
and suspension FMUs, the SSP), then run in a fresh process for ``--time`` simulated
seconds (default 0.2) with the description's rail; the figure printed is the wall time
scaled to one simulated second, with the steps per second, and the time of the monolithic
finite-element reference on the same samples (numpy, exact), for scale.  Ratios within
one run are the figures to compare (shared, noisy machines).
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

#: The README's recommended communication step [s].
RECOMMENDED_STEP = 1e-5


def backends() -> list[str]:
    """Wheelset FMU backends this checkout can build."""
    from wheelset.vehicle import system

    found = []
    for backend in system.BACKENDS:
        if backend == "native" and importlib.util.find_spec("wheelset.fmu.native") is None:
            continue
        found.append(backend)
    return found


def build(desc, backend: str, out: Path, step: float) -> Path:
    """The package with the wheelset FMU of ``backend`` (native: Linux binary only), its
    default step (speed table) the run's step."""
    from wheelset.vehicle import system

    wheelset = system.build_wheelset_fmu(desc.model, out / f"ru1sh_free_{backend}.fmu",
                                         backend, platforms=("linux64",), step=step)
    return system.build_ssp(desc, out / f"closed_loop_{backend}.ssp", wheelset, out)


def child(job_file: str) -> int:
    """Run one package, or the wheelset FMU alone, in its own process and print the
    wall time as JSON."""
    from wheelset.vehicle import system

    job = json.loads(Path(job_file).read_text())
    if job.get("alone"):
        return alone(job)
    desc = dataclasses.replace(system.load_description(job["description"]),
                               step=job["step"], stop_time=job["time"])
    start = time.perf_counter()
    history = system.run_libcosim(job["ssp"], desc)
    wall = time.perf_counter() - start
    import numpy as np

    np.save(job["out"], history.values)
    print("RESULT " + json.dumps(dict(wall=wall, steps=len(history.time))))
    return 0


def alone(job) -> int:
    """The wheelset FMU alone in libcosim (no connections), its outputs read every step
    as a run reads them: the cost the loop adds on top of the wheelset is the rest."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    steps = int(round(job["time"] / job["step"]))
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=int(round(job["step"] * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=job["fmu"],
                                                      instance_name="wheelset"))
    refs = [v.reference for v in execution.slave_variables(index)
            if v.name.decode().startswith(("d_", "v_"))]
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    start = time.perf_counter()
    for _ in range(steps):
        execution.step(1)
        observer.last_real_values(index, refs)
    wall = time.perf_counter() - start
    print("RESULT " + json.dumps(dict(wall=wall, steps=steps)))
    return 0


def run_child(job: dict, work: Path) -> dict:
    job_file = work / f"job_{len(list(work.glob('job_*.json')))}.json"
    job_file.write_text(json.dumps(job))
    done = subprocess.run([sys.executable, __file__, "--child", str(job_file)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"benchmark run failed:\n{done.stdout}\n{done.stderr}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if not lines:
        raise RuntimeError(f"benchmark run printed no result:\n{done.stdout}\n{done.stderr}")
    return json.loads(lines[-1][len("RESULT "):])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("description", nargs="?",
                        default=str(ROOT / "systems" / "closed_loop.toml"))
    parser.add_argument("--step", type=float, default=RECOMMENDED_STEP)
    parser.add_argument("--time", type=float, default=0.2, help="simulated time [s]")
    parser.add_argument("--backend", action="append", help="default: every available")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        from wheelset.fmu import run_then_exit

        run_then_exit(lambda: child(args.child))

    from wheelset.vehicle import system

    desc = system.load_description(args.description)
    print(f"closed loop {desc.name}: omega = {desc.omega:g} rad/s, step {args.step:g} s, "
          f"{args.time:g} s simulated ({int(round(args.time / args.step))} steps), "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    histories = {}
    with tempfile.TemporaryDirectory(prefix="wheelset_bench_") as tmp:
        work = Path(tmp)
        for backend in args.backend or backends():
            ssp = build(desc, backend, work, args.step)
            out = work / f"history_{backend}.npy"
            result = run_child(dict(description=args.description, ssp=str(ssp),
                                    step=args.step, time=args.time, out=str(out)), work)
            histories[backend] = np.load(out)
            single = run_child(dict(alone=True, fmu=str(work / f"ru1sh_free_{backend}.fmu"),
                                    step=args.step, time=args.time), work)
            per_second = result["wall"] / args.time
            print(f"  {backend:9s} closed loop in libcosim: {per_second:8.1f} s wall per "
                  f"simulated second ({result['steps'] / result['wall']:,.0f} steps/s, "
                  f"{1e3 * result['wall'] / result['steps']:.3f} ms a step, 5 FMUs)")
            print(f"  {backend:9s} wheelset FMU alone:      {single['wall'] / args.time:8.1f} s "
                  f"wall per simulated second; the loop costs "
                  f"{result['wall'] / single['wall']:.2f}x the wheelset alone")
    if len(histories) == 2:
        a, b = histories.values()
        diff = float(np.max(np.abs(a - b) / np.maximum(np.abs(b).max(axis=0), 1e-300)))
        print(f"  the two backends' runs agree to {diff:.1e} of each output's peak")
    times = args.step * np.arange(int(round(args.time / args.step)) + 1)
    start = time.perf_counter()
    system.monolithic_history(dataclasses.replace(desc, step=args.step), times[1:])
    mono = time.perf_counter() - start
    print("  monolithic finite-element reference (exact, numpy): "
          f"{mono / args.time:.1f} s wall per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
