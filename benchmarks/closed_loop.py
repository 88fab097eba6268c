"""Wall time of one simulated second of the closed loop (wheelset, two contacts, two
suspensions) in libcosim, cut at the contact with each wheelset backend available and
cut at the suspension (the contact inside the native wheelset FMU), each at its step.
The hunting system (``systems/hunting.toml``, the rolling contact) runs the same way,
without the contact-force comparison (its reference is the hunting eigenvalue,
docs/hunting.md).

    python benchmarks/closed_loop.py [systems/closed_loop.toml] [--step H]
                                     [--suspension-step H] [--time T] [--fmpy-time T]
                                     [--backend pythonfmu|native ...]
                                     [--components pythonfmu|native ...]
                                     [--cut contact|suspension ...] [--repeat N]
                                     [--own-time T]

For each case the package is built (free wheelset FMU of that backend, with its contact
inside when cut at the suspension; the component FMUs, pythonfmu or native; the SSP),
then run in a fresh
process for ``--time`` simulated seconds (default 0.2) with the description's rail; the
figure printed is the wall time scaled to one simulated second and the real-time factor
(each step's outputs read from Python, as ``wheelset system run`` records them; and
libcosim's own loop, ``simulate_until`` with its time-series observer on the contact
forces, as a co-simulation that records in C runs; the same on one core; and fmpy's SSP
simulation over ``--fmpy-time``, default 0.02 s), with the steps per second, the
contact forces' largest difference from the monolithic loop on the same samples
(relative to each force's peak; libcosim's own loop, where a run of ``--time`` takes
under 5 s: the median and the best of ``--repeat`` runs of ``--own-time``), and the time of the monolithic finite-element
reference (numpy, exact), for scale.  Steps: 1e-5 s cut at the contact (the
description's, 3 % contact forces), 2e-4 s at the suspension (3 %, with its rails'
chords and extrapolated suspension forces, docs/coupling.md).  Ratios within one run are
the figures to compare (shared, noisy machines).

One core: libcosim's fixed-step algorithm hands each FMU's step to a pool of worker
threads, one fewer than the processors it sees, and its C interface (so libcosimpy)
cannot choose their number.  On a one-core machine there is no worker and every FMU
steps in the master's own thread.  The one-core run is that: its process bound to one
processor, and libcosim made to see one (a preloaded ``get_nprocs`` returning 1, what
libstdc++ asks on Linux, compiled here with the native build's ``zig cc``; left out
elsewhere).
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

#: The recommended communication step of each cut [s] (docs/coupling.md).
RECOMMENDED_STEP = 1e-5
SUSPENSION_STEP = 2e-4


def backends() -> list[str]:
    """Wheelset FMU backends this checkout can build."""
    from wheelset.vehicle import system

    found = []
    for backend in system.BACKENDS:
        if backend == "native" and importlib.util.find_spec("wheelset.fmu.native") is None:
            continue
        found.append(backend)
    return found


def build(desc, backend: str, components: str, out: Path, step: float) -> Path:
    """The package of ``desc`` (its cut) with the wheelset FMU of ``backend`` and
    ``components`` component FMUs (native ones: Linux binaries only), the wheelset's
    default step (speed table) the run's step."""
    from wheelset.vehicle import system

    inside = desc.cut == "suspension"
    tag = f"{backend}_{components}_{desc.cut}"
    wheelset = system.build_wheelset_fmu(desc.model, out / f"ru1sh_free_{tag}.fmu",
                                         backend, platforms=("linux64",), step=step,
                                         contacts=desc.contacts if inside else None,
                                         omega=desc.omega)
    return system.build_ssp(dataclasses.replace(desc, step=step),
                            out / f"closed_loop_{tag}.ssp", wheelset, out / tag,
                            components=components, platforms=("linux64",))


def child(job_file: str) -> int:
    """Run one package in its own process and print the wall time as JSON."""
    from wheelset.vehicle import system

    job = json.loads(Path(job_file).read_text())
    if os.environ.get("WHEELSET_BENCH_ONE_CORE"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    desc = dataclasses.replace(system.load_description(job["description"]),
                               step=job["step"], stop_time=job["time"], cut=job["cut"])
    if job.get("series"):
        return series(job, desc)
    if job.get("fmpy"):
        start = time.perf_counter()
        history = system.run_fmpy(job["ssp"], desc)
        wall = time.perf_counter() - start
        print("RESULT " + json.dumps(dict(wall=wall, steps=len(history.time))))
        return 0
    start = time.perf_counter()
    history = system.run_libcosim(job["ssp"], desc)
    wall = time.perf_counter() - start
    np.save(job["out"], history.values)
    print("RESULT " + json.dumps(dict(wall=wall, steps=len(history.time),
                                      names=list(history.names))))
    return 0


def series(job, desc) -> int:
    """libcosim at its own speed: ``simulate_until`` the end, the contact forces recorded
    by its time-series observer (no Python between steps); the wall time as JSON."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from wheelset.vehicle import coupling_study, system

    log_output_level(CosimLogLevel.ERROR)
    ns = int(round(desc.step * system.NANOSECONDS))
    steps = int(round(desc.stop_time / desc.step))
    with tempfile.TemporaryDirectory(prefix="wheelset_bench_ssp_") as tmp:
        execution, index, refs = system.libcosim_execution(
            system.extracted(job["ssp"], tmp), desc, ns)
        observer = CosimObserver.create_time_series(buffer_size=steps + 10)
        execution.add_observer(observer)
        forces = coupling_study.COLUMN_GROUPS["contact forces"]
        for element, names in system.recorded_outputs(desc).items():
            for name, ref in zip(names, refs[element]):
                if forces(f"{element}.{name}"):
                    observer.start_time_series(index[element], ref, CosimVariableType.REAL)
        start = time.perf_counter()
        execution.simulate_until(steps * ns)
        wall = time.perf_counter() - start
    print("RESULT " + json.dumps(dict(wall=wall, steps=steps)))
    return 0


def one_processor_preload(work: Path) -> Path | None:
    """A shared library whose ``get_nprocs`` returns 1 (what libstdc++'s
    ``std::thread::hardware_concurrency`` asks on Linux), or None where it cannot be
    built or used."""
    if not (sys.platform.startswith("linux") and hasattr(os, "sched_setaffinity")):
        return None
    from wheelset.fmu.native.build import compiler

    source, library = work / "one_processor.c", work / "libone_processor.so"
    source.write_text("int get_nprocs(void) { return 1; }\n")
    done = subprocess.run([*compiler(), "-shared", "-fPIC", "-O2", "-target",
                           "x86_64-linux-gnu", str(source), "-o", str(library)],
                          capture_output=True, text=True, check=False)
    return library if done.returncode == 0 else None


#: A run of libcosim's own loop longer than this [s] is not repeated (the noise of a
#: shared machine is small beside it).
REPEAT_BELOW = 5.0


def median_run(job: dict, work: Path, repeat: int, longer: float,
               preload: Path | None = None) -> tuple[float, float]:
    """``(median, best)`` wall time per simulated second [s] of libcosim's own loop: one
    run of ``job`` (both the same); if it takes less than :data:`REPEAT_BELOW`, over
    ``repeat`` runs of ``longer`` simulated seconds instead (a short run's first steps,
    the observer's first allocations, weigh on it; the best is the run least disturbed
    by the machine's other work)."""
    first = run_child(job, work, preload)
    if first["wall"] >= REPEAT_BELOW:
        return (first["wall"] / job["time"],) * 2
    job = dict(job, time=max(longer, job["time"]))
    walls = sorted(run_child(job, work, preload)["wall"] / job["time"] for _ in range(repeat))
    return walls[len(walls) // 2], walls[0]


def run_child(job: dict, work: Path, preload: Path | None = None) -> dict:
    job_file = work / f"job_{len(list(work.glob('job_*.json')))}.json"
    job_file.write_text(json.dumps(job))
    env = dict(os.environ)
    if preload is not None:  # one core: bound to one processor, libcosim sees one
        env["LD_PRELOAD"] = str(preload)
        env["WHEELSET_BENCH_ONE_CORE"] = "1"
    done = subprocess.run([sys.executable, __file__, "--child", str(job_file)],
                          capture_output=True, text=True, check=False, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"benchmark run failed:\n{done.stdout}\n{done.stderr}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if not lines:
        raise RuntimeError(f"benchmark run printed no result:\n{done.stdout}\n{done.stderr}")
    return json.loads(lines[-1][len("RESULT "):])


def contact_force_error(desc, names, values, step: float) -> float:
    """The contact forces' largest difference from the monolithic loop, relative to each
    force's peak (the step study's ``contact forces``)."""
    from wheelset.vehicle import coupling_study, system

    times = step * np.arange(1, values.shape[0] + 1)
    run = system.History(times, tuple(names), values)
    reference = system.monolithic_history(dataclasses.replace(desc, step=step), times)
    forces = coupling_study.COLUMN_GROUPS["contact forces"]
    return coupling_study.difference(run, reference, list(filter(forces, reference.names)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("description", nargs="?",
                        default=str(ROOT / "systems" / "closed_loop.toml"))
    parser.add_argument("--step", type=float, default=RECOMMENDED_STEP,
                        help="step cut at the contact [s]")
    parser.add_argument("--suspension-step", type=float, default=SUSPENSION_STEP,
                        help="step cut at the suspension [s]")
    parser.add_argument("--time", type=float, default=0.2, help="simulated time [s]")
    parser.add_argument("--fmpy-time", type=float, default=0.02,
                        help="simulated time of the fmpy runs [s]")
    parser.add_argument("--backend", action="append", help="default: every available")
    parser.add_argument("--cut", action="append", choices=("contact", "suspension"),
                        help="default: both")
    parser.add_argument("--components", action="append", choices=("pythonfmu", "native"),
                        help="component FMUs (default: both)")
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs of libcosim's own loop, the median reported (default 5)")
    parser.add_argument("--own-time", type=float, default=5.0,
                        help="simulated time of those runs [s] (default 5)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        from wheelset.commandline import run_then_exit

        run_then_exit(lambda: child(args.child))

    from wheelset.vehicle import system

    base = system.load_description(args.description)
    rolling = base.contact_model == "rolling"
    print(f"closed loop {base.name}: omega = {base.omega:g} rad/s, {args.time:g} s "
          f"simulated, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    cases = []
    for cut in args.cut or ("contact", "suspension"):
        for backend in (args.backend or backends()):
            for components in args.components or ("pythonfmu", "native"):
                if cut == "suspension" and backend != "native":
                    continue  # the contact inside is native only
                if backend == "pythonfmu" and components == "native":
                    continue  # not a combination anyone needs
                cases.append((cut, backend, components))
    with tempfile.TemporaryDirectory(prefix="wheelset_bench_") as tmp:
        work = Path(tmp)
        preload = one_processor_preload(work)
        for cut, backend, components in cases:
            step = args.step if cut == "contact" else args.suspension_step
            desc = dataclasses.replace(base, cut=cut, step=step, stop_time=args.time)
            ssp = build(desc, backend, components, work, step)
            out = work / f"history_{backend}_{components}_{cut}.npy"
            result = run_child(dict(description=args.description, ssp=str(ssp), step=step,
                                    time=args.time, out=str(out), cut=cut), work)
            # the rolling loop's reference is its eigenvalues (tests/test_hunting_*.py)
            error = (None if rolling else
                     contact_force_error(desc, result["names"], np.load(out), step))
            series_job = dict(description=args.description, ssp=str(ssp), step=step,
                              time=args.time, cut=cut, series=True)
            fast = median_run(series_job, work, args.repeat, args.own_time)
            one = (median_run(series_job, work, args.repeat, args.own_time, preload)
                   if preload else None)
            in_fmpy = run_child(dict(description=args.description, ssp=str(ssp), step=step,
                                     time=args.fmpy_time, cut=cut, fmpy=True), work)
            per_second = result["wall"] / args.time
            print(f"  cut at the {cut:10s} wheelset {backend:9s} components {components:9s} "
                  f"step {step:g} s: {per_second:8.3f} s "
                  f"wall per simulated second (real-time factor {1 / per_second:.3g}; "
                  f"{result['steps'] / result['wall']:,.0f} steps/s, "
                  f"{1e3 * result['wall'] / result['steps']:.3f} ms a step, "
                  f"{len(system.elements(desc))} FMUs); "
                  + ("" if error is None else
                     f"contact forces within {100 * error:.1f} % of the monolithic loop; ")
                  + "libcosim's own loop (simulate_until, time-series observer): "
                  f"{fast[0]:.3f} s per simulated second (best {fast[1]:.3f}), real-time "
                  f"factor {1 / fast[0]:.3g}; "
                  + (f"on one core: {one[0]:.3f} s per simulated second (best {one[1]:.3f}), "
                     f"real-time factor {1 / one[0]:.3g}; " if one else "")
                  + "fmpy's SSP simulation: "
                  f"{in_fmpy['wall'] / args.fmpy_time:.2f} s per simulated second")
    if rolling:
        return 0
    times = args.step * np.arange(int(round(args.time / args.step)) + 1)
    start = time.perf_counter()
    system.monolithic_history(dataclasses.replace(base, step=args.step), times[1:])
    mono = time.perf_counter() - start
    print("  monolithic finite-element reference (exact, numpy) at "
          f"{args.step:g} s: {mono / args.time:.1f} s wall per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
