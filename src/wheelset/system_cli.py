"""``wheelset system``: build the closed loop's SSP package from a description file, and
run it.

``wheelset system build DESCRIPTION [--backend native|pythonfmu]`` writes
``build/NAME.ssp`` (the free wheelset FMU of that backend, the contact and suspension
FMUs, ``SystemStructure.ssd``).  ``wheelset system run
DESCRIPTION`` builds it when missing or older than its inputs, runs it with libcosim (or
fmpy's SSP simulation), writes the time histories (``build/NAME_MASTER.csv``), the
monolithic reference on the same times (``build/NAME_reference.csv``) and a figure of
contact forces, journal forces and wheel displacements (``build/NAME_MASTER.png``).

Exit status 0 on success, 2 for a bad description or model file.  The process ends
through :func:`wheelset.fmu.run_then_exit` (pythonfmu FMUs ran in it).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from . import system
from .exceptions import ModelError

MASTERS = ("libcosim", "fmpy")


def add_system_command(subparsers) -> None:
    """Register ``system`` on an ``argparse`` sub-parser collection."""
    p = subparsers.add_parser("system", help="the closed loop: wheelset, wheel-rail "
                                             "contacts, primary suspension (SSP)")
    sub = p.add_subparsers(dest="action", required=True)
    default = str(Path("systems") / "closed_loop.toml")
    b = sub.add_parser("build", help="build the SSP package")
    b.add_argument("description", nargs="?", default=default)
    b.add_argument("--backend", choices=system.BACKENDS, default="native",
                   help="wheelset FMU backend (default native, as build_fmu.py)")
    b.add_argument("-o", "--output", help="the .ssp (default build/NAME.ssp)")
    b.set_defaults(handler=run_build)
    r = sub.add_parser("run", help="build if needed, run, write CSV and plots")
    r.add_argument("description", nargs="?", default=default)
    r.add_argument("--master", choices=MASTERS, default="libcosim")
    r.add_argument("--step", type=float, help="communication step [s] (default: the file's)")
    r.add_argument("--stop-time", type=float, help="[s] (default: the file's)")
    r.add_argument("--no-reference", action="store_true",
                   help="skip the monolithic reference")
    r.add_argument("--build-dir", default="build")
    r.add_argument("--backend", choices=system.BACKENDS, default="native",
                   help="wheelset FMU backend when the package is built (default native)")
    r.set_defaults(handler=run_run)
    st = sub.add_parser("study", help="largest stable step and convergence with the step "
                                      "against the monolithic loop")
    st.add_argument("description", nargs="?", default=default)
    st.add_argument("--steps", type=float, nargs="+",
                    default=[4e-5, 2e-5, 1e-5, 5e-6, 2.5e-6], help="steps [s]")
    st.add_argument("--time", type=float, default=0.02, help="simulated time [s]")
    st.add_argument("--build-dir", default="build")
    st.set_defaults(handler=run_study)


def _package(desc: system.SystemDescription, target: Path, build_dir: Path,
             backend: str) -> Path:
    """Build the free wheelset FMU and the package."""
    fmu = system.build_wheelset_fmu(desc.model, build_dir / f"{desc.model.name}_free.fmu",
                                    backend, step=desc.step)
    return system.build_ssp(desc, target, fmu, build_dir)


def _stale(target: Path, desc: system.SystemDescription) -> bool:
    if not target.exists():
        return True
    sources = [Path(desc.source), Path(desc.model.source)]
    return any(p.exists() and p.stat().st_mtime > target.stat().st_mtime for p in sources)


def run_build(args) -> int:
    try:
        desc = system.load_description(args.description)
    except (system.SystemDescriptionError, ModelError) as exc:
        print(f"wheelset system build: {exc}", file=sys.stderr)
        return 2
    target = Path(args.output or Path("build") / f"{desc.name}.ssp")
    print(_package(desc, target, target.parent, args.backend))
    return 0


def run_run(args) -> int:
    from .plots.closed_loop import time_histories

    try:
        desc = system.load_description(args.description)
        desc = dataclasses.replace(desc, step=args.step or desc.step,
                                   stop_time=args.stop_time or desc.stop_time)
    except (system.SystemDescriptionError, ModelError) as exc:
        print(f"wheelset system run: {exc}", file=sys.stderr)
        return 2
    build = Path(args.build_dir)
    ssp = build / f"{desc.name}.ssp"
    if _stale(ssp, desc):
        _package(desc, ssp, build, args.backend)
    run = system.run_libcosim if args.master == "libcosim" else system.run_fmpy
    start = time.perf_counter()
    history = run(ssp, desc)
    wall = time.perf_counter() - start
    csv = system.write_csv(history, build / f"{desc.name}_{args.master}.csv")
    print(f"{args.master}: {len(history.time)} steps of {desc.step:g} s in {wall:.1f} s "
          f"-> {csv}")
    reference = None
    if desc.contact_model != "spring":
        print("no monolithic time history for the rolling contact (its reference is "
              "the eigenvalues of `wheelset hunting`)")
    elif not args.no_reference:
        reference = system.monolithic_history(desc, history.time)
        print(f"monolithic reference -> "
              f"{system.write_csv(reference, build / f'{desc.name}_reference.csv')}")
    figure = time_histories(history, reference, build / f"{desc.name}_{args.master}.png",
                            title=f"{desc.name}: omega = {desc.omega:g} rad/s, step "
                                  f"{desc.step:g} s ({args.master})")
    print(f"figure -> {figure}")
    return 0


def run_study(args) -> int:
    """Stability boundary by bisection (at 0, the file's speed and speed.max) and the
    difference co-simulation vs monolithic loop per step.  The co-simulation here is the
    discrete-time system the master implies (:mod:`wheelset.cosim`), equal to a libcosim
    run to round-off (tests/test_closed_loop.py, plumbing): no FMU is run."""
    from . import coupled, coupling_study
    from .plots.closed_loop import convergence

    try:
        desc = system.load_description(args.description)
    except (system.SystemDescriptionError, ModelError) as exc:
        print(f"wheelset system study: {exc}", file=sys.stderr)
        return 2
    if desc.contact_model != "spring":
        print(f"wheelset system study: {desc.source}: contact_model "
              f"{desc.contact_model!r}: the step study is of spring contacts; the rolling "
              "contact's reference is `wheelset hunting`", file=sys.stderr)
        return 2
    build = Path(args.build_dir)
    from .fmu import reduce_for_fmu
    from .reduction import ReductionOptions

    reduced = reduce_for_fmu(desc.model, ReductionOptions(supports="free"))
    print(f"{desc.name}: largest stable communication step (bisection of the step "
          "matrix's spectral radius)")
    for omega in sorted({0.0, desc.omega, -desc.model.speed_max}, key=abs):
        study = coupling_study.stability_study(coupled.reduced_wheelset(reduced, omega),
                                               dataclasses.replace(desc.loop, omega=omega))
        point, axis = study.limiting
        print(f"  omega = {omega:7.1f} rad/s: {study.bisection.step:.4g} s (unstable at "
              f"{study.bisection.unstable_step:.4g} s), critical mode "
              f"{study.critical_frequency:.1f} Hz; delay limit 2c/(3k) of the {axis} "
              f"contact {study.predictions[(point, axis)]:.3g} s, its apparent mass "
              f"{study.masses[(point, axis)]:.0f} kg")
    found = coupling_study.step_convergence(coupled.reduced_wheelset(reduced, desc.omega),
                                            desc, args.steps, args.time)
    groups = coupling_study.COLUMN_GROUPS
    print(f"\ndifference co-simulation vs monolithic finite-element loop, {args.time:g} s "
          f"at omega = {desc.omega:g} rad/s (largest over time, relative to each "
          "column's peak):")
    print("| step [s] | " + " | ".join(groups) + " |")
    print("|---:|" + "---:|" * len(groups))
    for h, errors in zip(found.steps, found.errors):
        print(f"| {h:g} | " + " | ".join(f"{errors[g]:.2e}" for g in groups) + " |")
    print(f"observed order {found.order:.3f}")
    worst = [max(errors.values()) for errors in found.errors]
    figure = convergence(args.steps, worst, found.order,
                         build / f"{desc.name}_convergence.png")
    print(f"figure -> {figure}")
    return 0


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m wheelset.system_cli")
    add_system_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["system"] + list(sys.argv[1:] if argv is None else argv))
    return args.handler(args)


if __name__ == "__main__":
    from .fmu import run_then_exit

    run_then_exit(main)
