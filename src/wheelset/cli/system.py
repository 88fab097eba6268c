"""``wheelset system``: build the closed loop's SSP package from a description file, and
run it.

``wheelset system build DESCRIPTION [--backend native|pythonfmu]`` writes
``build/NAME.ssp`` (the free wheelset FMU of that backend, the contact and suspension
FMUs, ``SystemStructure.ssd``) from the FMUs it builds in the package's own folder
``build/NAME/`` (:func:`~.fmu_folder`).  ``wheelset system run
DESCRIPTION`` builds it when missing or older than its inputs, runs it with libcosim (or
fmpy's SSP simulation), writes the time histories (``build/NAME_MASTER.csv``), the
monolithic reference on the same times (``build/NAME_reference.csv``) and a figure of
the run (``build/NAME_MASTER.png``, :func:`wheelset.plots.closed_loop.time_histories`).

Exit status 0 on success, 2 for a bad description or model file or a missing libcosimpy
(the cosim extra; ``--master fmpy`` needs none), in one message ``wheelset system ACTION:
error: ...``.  The process ends through :func:`~.run_then_exit` (pythonfmu
FMUs ran in it).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from ..vehicle import coupled, system
from ..commandline import (add_command, error, missing_extra, positive_float, progress_of,
                          stages_of)
from ..progress import Stages

MASTERS = ("libcosim", "fmpy")


def add_system_command(subparsers) -> None:
    """Register ``system`` on an ``argparse`` sub-parser collection."""
    p = subparsers.add_parser("system", help="the closed loop: wheelset, wheel-rail "
                                             "contacts, primary suspension (SSP)")
    sub = p.add_subparsers(dest="action", required=True)
    default = str(Path("systems") / "closed_loop.toml")
    b = add_command(sub, "build", run_build, help="build the SSP package")
    b.add_argument("description", nargs="?", default=default)
    b.add_argument("--backend", choices=system.BACKENDS, default="native",
                   help="wheelset FMU backend (default native, as build_fmu.py)")
    add_components(b)
    b.add_argument("-o", "--output", help="the .ssp (default build/NAME.ssp, "
                                          "build/NAME_suspension.ssp cut at the "
                                          "suspension; its FMUs in build/NAME/ beside)")
    add_cut(b)
    b.add_argument("--step", type=positive_float,
                   help="communication step [s]: the package's, and the wheelset FMU's "
                        "default step (default: the file's; cut at the suspension, 2e-4 "
                        "gives 3 %% contact forces)")
    r = add_command(sub, "run", run_run, help="build if needed, run, write CSV and plots")
    r.add_argument("description", nargs="?", default=default)
    r.add_argument("--master", choices=MASTERS, default="libcosim",
                   help="libcosim (the cosim extra, default) or fmpy")
    r.add_argument("--step", type=positive_float,
                   help="communication step [s] (default: the file's)")
    r.add_argument("--stop-time", type=positive_float, help="[s] (default: the file's)")
    r.add_argument("--no-reference", action="store_true",
                   help="skip the monolithic reference")
    r.add_argument("--build-dir", default="build")
    r.add_argument("--backend", choices=system.BACKENDS, default="native",
                   help="wheelset FMU backend when the package is built (default native)")
    add_components(r)
    add_cut(r)
    st = add_command(sub, "study", run_study, help="largest stable step and convergence "
                                                   "with the step against the monolithic loop")
    st.add_argument("description", nargs="?", default=default)
    st.add_argument("--steps", type=positive_float, nargs="+",
                    help="steps [s] (default, cut at the contact: "
                         + " ".join(f"{h:g}" for h in STUDY_STEPS["contact"])
                         + "; at the suspension: "
                         + " ".join(f"{h:g}" for h in STUDY_STEPS["suspension"]) + ")")
    st.add_argument("--cut", choices=coupled.CUTS + ("both",), default="both",
                    help="the cut or cuts studied (default both)")
    st.add_argument("--time", type=positive_float, default=0.02, help="simulated time [s]")
    st.add_argument("--build-dir", default="build")


#: Default steps of ``wheelset system study`` by cut [s].
STUDY_STEPS = {"contact": (4e-5, 2e-5, 1e-5, 5e-6, 2.5e-6),
               "suspension": (4e-4, 2e-4, 1e-4, 5e-5, 2.5e-5)}


def add_components(parser) -> None:
    parser.add_argument("--components", choices=system.COMPONENT_BACKENDS, default="native",
                        help="component FMUs when the package is built: native (C, "
                             "default) or pythonfmu")


def add_cut(parser) -> None:
    parser.add_argument("--cut", choices=coupled.CUTS,
                        help="where the co-simulation cuts the loop (default: the file's "
                             "cut, else contact)")


def described(args) -> system.SystemDescription:
    """The description file of ``args``, its cut replaced by ``--cut`` when given."""
    desc = system.load_description(args.description)
    cut = getattr(args, "cut", None)
    if cut in coupled.CUTS and cut != desc.cut:
        problem = system.cut_problem(cut, desc.contact_model)
        if problem:
            raise system.SystemDescriptionError(f"{desc.source}: --cut {cut}: {problem}")
        desc = dataclasses.replace(desc, cut=cut)
    return desc


def package_name(desc: system.SystemDescription) -> str:
    """``NAME`` cut at the contact, ``NAME_suspension`` cut at the suspension."""
    return desc.name if desc.cut == "contact" else f"{desc.name}_{desc.cut}"


def _package(desc: system.SystemDescription, target: Path, backend: str,
             stage: Stages, components: str = "native") -> Path:
    """Build the free wheelset FMU (cut at the suspension: with the contact inside) and
    the components in the package's folder, then the package."""
    folder = system.fmu_folder(target)
    inside = desc.cut == "suspension"
    if inside and backend != "native":
        raise system.SystemDescriptionError(
            f"{desc.source}: cut 'suspension': the wheelset FMU with its contact inside is "
            f"built by the native backend only (its rail positions ramp over a step, its "
            f"creep forces divide by the speed), not {backend}")
    variant = "_free_rolling" if system.rolling_inside(desc) else (
        "_free_contact" if inside else "_free")
    stage(f"building the free wheelset FMU{' with its contact inside' if inside else ''} "
          f"({backend} backend) in {folder}")
    fmu = system.build_wheelset_fmu(desc.model, folder / f"{desc.model.name}{variant}.fmu",
                                    backend, step=desc.step,
                                    contacts=desc.contacts if inside else None,
                                    omega=desc.omega)
    stage("building the contact and suspension FMUs and the package")
    return system.build_ssp(desc, target, fmu, folder, components=components)


def _stale(target: Path, desc: system.SystemDescription) -> bool:
    if not target.exists():
        return True
    sources = [Path(desc.source), Path(desc.model.source)]
    return any(p.exists() and p.stat().st_mtime > target.stat().st_mtime for p in sources)


def run_build(args) -> int:
    desc = described(args)
    desc = dataclasses.replace(desc, step=args.step or desc.step)
    target = Path(args.output or Path("build") / f"{package_name(desc)}.ssp")
    print(_package(desc, target, args.backend, stages_of(args), args.components))
    return 0


def run_run(args) -> int:
    from ..plots.closed_loop import time_histories

    if args.master == "libcosim":  # before any work: the run would end in an ImportError
        refused = missing_extra(args.prog, "cosim", ["libcosimpy"])
        if refused is not None:
            return refused
    desc = described(args)
    desc = dataclasses.replace(desc, step=args.step or desc.step,
                               stop_time=args.stop_time or desc.stop_time)
    stage = stages_of(args)
    build = Path(args.build_dir)
    ssp = build / f"{package_name(desc)}.ssp"
    if _stale(ssp, desc):
        _package(desc, ssp, args.backend, stage, args.components)
    start = time.perf_counter()
    if args.master == "libcosim":
        history = system.run_libcosim(ssp, desc, progress=progress_of(args))
    else:
        stage(f"running with fmpy ({round(desc.stop_time / desc.step)} steps)")
        history = system.run_fmpy(ssp, desc)
    wall = time.perf_counter() - start
    stem = package_name(desc)
    csv = system.write_csv(history, build / f"{stem}_{args.master}.csv")
    print(f"{args.master}: {len(history.time)} steps of {desc.step:g} s in {wall:.1f} s "
          f"-> {csv}")
    reference = None
    if desc.contact_model != "spring":
        print("no monolithic time history for the rolling contact (its reference is "
              "the eigenvalues of `wheelset hunting`)")
    elif not args.no_reference:
        stage("computing the monolithic reference")
        reference = system.monolithic_history(desc, history.time)
        print(f"monolithic reference -> "
              f"{system.write_csv(reference, build / f'{stem}_reference.csv')}")
    figure = time_histories(history, reference, build / f"{stem}_{args.master}.png",
                            title=f"{desc.name}, cut at the {desc.cut}: omega = "
                                  f"{desc.omega:g} rad/s, step "
                                  f"{desc.step:g} s ({args.master})",
                            motion=system.wheelset_motion(desc, history)
                            if desc.contact_model == "rolling" else None)
    print(f"figure -> {figure}")
    return 0


def run_study(args) -> int:
    """Per cut: the stability boundary by bisection (at 0, the file's speed and
    speed.max) and the difference co-simulation vs monolithic loop per step.  The
    co-simulation here is the discrete-time system the master implies
    (:mod:`wheelset.vehicle.cosim`), equal to a libcosim run to round-off
    (tests/test_closed_loop.py, plumbing): no FMU is run."""
    from ..vehicle import coupling_study, embedded_contact
    from ..plots.closed_loop import convergence

    desc = system.load_description(args.description)
    if desc.contact_model != "spring":
        return error(args.prog, f"{desc.source}: contact_model {desc.contact_model!r}: the "
                                "step study is of spring contacts; the rolling contact's "
                                "reference is `wheelset hunting`")
    build = Path(args.build_dir)
    from ..fmu import reduce_for_fmu
    from ..reduction import ReductionOptions

    stage = stages_of(args)
    stage("reducing the model (free supports)")
    free = reduce_for_fmu(desc.model, ReductionOptions(supports="free"))
    cuts = coupled.CUTS if args.cut == "both" else (args.cut,)
    for cut in cuts:
        reduced = (embedded_contact.with_contact(free, embedded_contact.contact_laws(
            desc.contacts)) if cut == "suspension" else free)
        d = dataclasses.replace(desc, cut=cut)
        print(f"{desc.name}, cut at the {cut}: largest stable communication step "
              "(bisection of the step matrix's spectral radius)")
        for omega in sorted({0.0, desc.omega, -desc.model.speed_max}, key=abs):
            stage(f"cut at the {cut}: bisection of the step at omega = {omega:g} rad/s")
            study = coupling_study.stability_study(coupled.reduced_wheelset(reduced, omega),
                                                   dataclasses.replace(d.loop, omega=omega))
            point, axis = study.limiting
            print(f"  omega = {omega:7.1f} rad/s: {study.bisection.step:.4g} s (unstable at "
                  f"{study.bisection.unstable_step:.4g} s), critical mode "
                  f"{study.critical_frequency:.1f} Hz; smallest delay limit 2c/(3k): the "
                  f"{axis} {cut} at {point}, {study.delay_limits[(point, axis)]:.3g} s "
                  f"(single mass of its apparent mass {study.masses[(point, axis)]:.0f} kg: "
                  f"{study.predictions[(point, axis)]:.3g} s)")
        steps = args.steps or STUDY_STEPS[cut]
        stage(f"cut at the {cut}: co-simulations and monolithic loops at "
              + ", ".join(f"{h:g}" for h in steps) + " s")
        found = coupling_study.step_convergence(coupled.reduced_wheelset(reduced, desc.omega),
                                                d, steps, args.time)
        groups = coupling_study.COLUMN_GROUPS
        print(f"\ndifference co-simulation (cut at the {cut}) vs monolithic finite-element "
              f"loop, {args.time:g} s at omega = {desc.omega:g} rad/s (largest over time, "
              "relative to each column's peak):")
        print("| step [s] | " + " | ".join(groups) + " |")
        print("|---:|" + "---:|" * len(groups))
        for h, errors in zip(found.steps, found.errors):
            print(f"| {h:g} | " + " | ".join(f"{errors[g]:.2e}" for g in groups) + " |")
        print(f"observed order {found.order:.3f}")
        worst = [max(errors.values()) for errors in found.errors]
        figure = convergence(steps, worst, found.order,
                             build / f"{package_name(d)}_convergence.png")
        print(f"figure -> {figure}\n")
    return 0
