"""Build, check and validate the wheelset FMU.

    python build_fmu.py [MODEL] [--fmax HZ | --modes N] [--backend native|pythonfmu]
                        [--fmi 2|3] [--supports ground|free]
                        [--contact linear|rolling [--system SYSTEM.toml]
                         [--min-speed M/S]]
                        [-o build/NAME.fmu] [--quiet]

Reduces the model (default ``models/ru1sh_wheelset.toml``), packages the FMU (atomically:
a failed build leaves none) with the chosen backend (``native``, the default: generated
C compiled for Linux, Windows and macOS, no Python at run time; ``pythonfmu``: the
Python slave; ``--fmi 3``: an FMI 3.0 FMU from the same C model, named
``NAME_fmi3.fmu`` with model identifier ``...Fmi3``; ``--supports free --contact
linear``: the free wheelset standing on the linear wheel-rail contacts of a system file,
default ``systems/closed_loop.toml``, the rails' motion as inputs, FMU
``NAME_free_contact.fmu``; ``--contact rolling``: the free wheelset rolling on the
coned-tread contacts of a rolling-contact system file, default ``systems/hunting.toml``,
its linear creep forces' ``1/V`` in the speed tables, forward travel from ``--min-speed``
[m/s] up, FMU ``NAME_free_rolling.fmu``), checks its speed table against
the exact steps over a fine speed grid, checks its model description with fmpy,
validates it in the time domain against the full finite-element model, writes the
report under ``build/`` and prints the result table.  Exit status 0 when every target is met; 1 when a
target is missed and 2 when the build itself fails, leaving no FMU in either case (one
message ``build_fmu.py: error: ...``, as a usage error).  On a terminal, a line on
stderr names each stage as it starts (``--quiet``: none).

The process ends with ``os._exit`` after flushing: the pythonfmu wrapper can abort at
interpreter shutdown after FMUs have run in the process, and that must not turn a
finished run into a failure.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

# The reduced model's matrices are small and dense: threaded BLAS gains nothing on them,
# and threaded OpenBLAS on a busy machine makes one matrix exponential 50 times slower.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

from wheelset.reduction import statespace  # noqa: E402
from wheelset.reduction.stepping import TABLE_TOLERANCE  # noqa: E402
from wheelset.fe.assembly import SUPPORTS, assemble  # noqa: E402
from wheelset.commandline import add_quiet, error, reported  # noqa: E402
from wheelset.fileio import atomic_path, write_text  # noqa: E402
from wheelset.fmu import (BACKENDS, build, default_step, euler_limit,  # noqa: E402
                          identifiers, reduce_for_fmu, run_then_exit, speed_limit)
from wheelset.fmu.native.build import FMI_VERSIONS, fmi_identifier  # noqa: E402
from wheelset.fmu.validation import markdown, table, validate  # noqa: E402
from wheelset.fe.model import load_model  # noqa: E402
from wheelset.plots import validation as plots  # noqa: E402
from wheelset.progress import Stages, wanted  # noqa: E402
from wheelset.reduction import ReductionOptions  # noqa: E402
from wheelset.threads import blas_threads  # noqa: E402
from wheelset.vehicle import embedded_contact  # noqa: E402
from wheelset.vehicle.embedded_contact import (MIN_TRAVEL_SPEED,  # noqa: E402
                                               contact_description)
from wheelset.vehicle.system import rolling_inside_reference  # noqa: E402

PROG = "build_fmu.py"


def parse(argv):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("model", nargs="?", default="models/ru1sh_wheelset.toml")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--fmax", type=float, help="keep every elastic mode below HZ "
                                                  "(default 500)")
    group.add_argument("--modes", type=int, help="keep the lowest N elastic modes")
    parser.add_argument("--supports", choices=SUPPORTS, default="ground",
                        help="ground: bearings are springs to a fixed axle box (default); "
                             "free: the journals are force inputs (FMU NAME_free)")
    parser.add_argument("--contact", choices=("none", "linear", "rolling"), default="none",
                        help="linear: the wheel-rail contacts inside the FMU (with "
                             "--supports free): rail positions and rates in, contact forces "
                             "out (FMU NAME_free_contact); rolling: the rolling contacts on "
                             "the coned tread, creep forces included, their loads out (FMU "
                             "NAME_free_rolling)")
    parser.add_argument("--system", default=None,
                        help="system file whose [contact] gives the contacts (default "
                             "systems/closed_loop.toml for --contact linear, "
                             "systems/hunting.toml for --contact rolling)")
    parser.add_argument("--min-speed", type=float, default=MIN_TRAVEL_SPEED,
                        help="--contact rolling: the lowest travel speed the FMU admits "
                             f"[m/s] (default {MIN_TRAVEL_SPEED:g}; the creep forces divide "
                             "by it, and below it the FMU refuses omega)")
    parser.add_argument("--backend", choices=BACKENDS, default="native",
                        help="native (C, no Python at run time; default) or pythonfmu")
    parser.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2,
                        help="FMI version: 2 (FMI 2.0, default) or 3 (FMI 3.0, native "
                             "backend only; FMU NAME_fmi3)")
    parser.add_argument("-o", "--output", help="FMU file (default build/<model name>.fmu, "
                                               "build/<model name>_fmi3.fmu for --fmi 3)")
    add_quiet(parser)
    args = parser.parse_args(argv)
    if args.contact != "none" and args.supports != "free":
        parser.error(f"--contact {args.contact}: needs --supports free (the contact replaces "
                     "the ground the bearings stand on)")
    if args.contact != "none" and args.backend != "native":
        parser.error(f"--contact {args.contact}: only the native backend builds it (its "
                     "rail positions ramp with their rates over a step)")
    if args.system is None:
        args.system = ("systems/hunting.toml" if args.contact == "rolling"
                       else "systems/closed_loop.toml")
    if not (math.isfinite(args.min_speed) and args.min_speed > 0):
        parser.error(f"--min-speed: expected a positive travel speed [m/s], found "
                     f"{args.min_speed!r}")
    if args.fmi != 2 and args.backend != "native":
        parser.error(f"--fmi {args.fmi}: only the native backend builds FMI {args.fmi}.0 "
                     f"FMUs (the {args.backend} backend builds FMI 2.0)")
    return args


def speed_range_text(reduced) -> str:
    """The speeds the FMU's tables (and its Model Exchange) cover, in words."""
    if reduced.has_inverse_terms:
        low, high = reduced.speed_range
        return f"{low:g} <= omega <= {high:g} rad/s"
    return f"|omega| <= {reduced.speed_max:g} rad/s"


def euler_report(reduced) -> str:
    """The forward-Euler step limit of Model Exchange over the admitted speed range."""
    euler = euler_limit(reduced)
    admitted = (speed_range_text(reduced) if reduced.has_inverse_terms
                else f"|omega| <= {speed_limit(reduced):g} rad/s")
    left_out = (f"; eigenvalues damped less than zeta = {statespace.MARGINAL_DAMPING:g} "
                "(undamped, growing or at a stability threshold) left out"
                if euler.marginal else "")
    lam = euler.eigenvalue
    pair = f" +- {abs(lam.imag):.6g}i" if lam.imag else ""
    return (f"Model Exchange: forward Euler stable below {euler.step:.3g} s over "
            f"{admitted} (lambda = {lam.real:.6g}{pair} 1/s at omega = "
            f"{euler.speed:g} rad/s{left_out}); an implicit integrator has no such limit")


def run(argv) -> int:
    args = parse(argv)
    with blas_threads():  # small matrices: see wheelset.threads
        return reported(PROG, lambda: build_and_validate(args, Stages(PROG,
                                                                      wanted(args.quiet))))


def build_and_validate(args, stage: Stages) -> int:
    """Reduce, build, check and validate; the exit status (model, reduction and build
    errors raise, for :func:`wheelset.commandline.reported`)."""
    model = load_model(args.model)
    options = (ReductionOptions(fmax=None, modes=args.modes, supports=args.supports)
               if args.modes else ReductionOptions(fmax=args.fmax or 500.0,
                                                   supports=args.supports))
    stage(f"reducing {model.source} ({args.supports} supports)")
    reduced = reduce_for_fmu(model, options, progress=stage.enabled)
    if args.contact == "linear":
        laws = embedded_contact.laws_from_system(args.system, model)
        reduced = embedded_contact.with_contact(reduced, laws)
        print(f"contact inside: {embedded_contact.summary(laws)} (from {args.system})")
    elif args.contact == "rolling":
        desc = contact_description(args.system, model, "rolling")
        reduced = embedded_contact.rolling_fmu_model(reduced, desc.contacts, args.min_speed,
                                                     desc.omega)
        low, high = reduced.speed_range
        print(f"rolling contact inside: {embedded_contact.rolling_summary(desc.contacts)} "
              f"(from {args.system}); forward travel from {args.min_speed:g} m/s, "
              f"{low:g} <= omega <= {high:g} rad/s")
    name = reduced.metadata["model_name"]  # the model's, with the variant
    if args.fmi != 2:
        name = f"{name}_fmi{args.fmi}"  # the FMU, its report and its plots
    target = Path(args.output or f"build/{name}.fmu")
    out = target.parent
    out.mkdir(parents=True, exist_ok=True)
    # Built and validated under a temporary name; renamed onto the target only when
    # every target is met, so a failed build leaves no FMU behind.
    with tempfile.TemporaryDirectory(dir=out, prefix=f".{target.stem}.") as tmp:
        candidate = Path(tmp) / target.name
        stage(f"building the {args.backend} FMI {args.fmi}.0 FMU and checking its speed "
              "table")
        check = build(reduced, candidate, model.description, backend=args.backend,
                      fmi_version=args.fmi)
        identifier = fmi_identifier(identifiers(reduced.metadata["model_name"])[1], args.fmi)
        print(f"built {target} (FMI {args.fmi}.0, model identifier {identifier}, "
              f"{reduced.n_states} states, default step {default_step(reduced):g} s, "
              f"{args.backend} backend); model description valid")
        variable = " in log|omega|" if check.table.logarithmic else ""
        print(f"speed table: Chebyshev degree {check.table.degree}{variable} over "
              f"{speed_range_text(reduced)}; worst relative step error {check.worst_error:.1e} "
              f"over {check.speeds} speeds (target {check.tolerance:.1e}"
              + ("" if check.tolerance == TABLE_TOLERANCE else
                 ": the exact step's own accuracy, with a margin, above 1e-12") + ")")
        print(euler_report(reduced))
        if check.binary_error == check.binary_error:  # not nan: the native binary ran
            beyond = "" if reduced.has_inverse_terms else ", above it"
            print(f"compiled Linux binary: steps from random states (101 speeds over the "
                  f"range{beyond}, changed damping) equal exact steps to "
                  f"{check.binary_error:.1e} relative (target {2 * check.tolerance:.1e}: "
                  "the table's and the runtime's own)")
        with atomic_path(out / f"{name}_fmu_model.npz") as tmp_npz:
            statespace.save(reduced, tmp_npz)
        stage("validating the FMU in the time domain against the full model")
        matrices = full_system = None
        if args.contact == "linear":  # the full model stands on the same contact
            matrices = embedded_contact.full_matrices(
                model, assemble(model, supports="free"), laws)
        elif args.contact == "rolling":  # the full model rolls on the same contact
            full_system = rolling_inside_reference(desc).modes_below
        report = validate(str(candidate), model, reduced, matrices=matrices,
                          full_system=full_system)
        stem = f"{name}_fmu_validation"
        figures = {
            "Identified and FE poles": plots.pole_map(report, out / f"{stem}_poles.png").name,
            "Time responses with fitted envelopes":
                plots.responses(report, out / f"{stem}_responses.png").name,
            "Pole errors": plots.pole_errors(report, out / f"{stem}_errors.png").name,
        }
        path = write_text(out / f"{stem}.md", markdown(report, figures, target.name))
        print(table(report))
        print(f"report: {path}")
        if not report.passed:
            return error(PROG, "validation FAILED, no FMU written:\n"
                         + "\n".join(f"  {f}" for f in report.failures), status=1)
        os.replace(candidate, target)
    print("validation passed: every target met")
    return 0


if __name__ == "__main__":
    run_then_exit(lambda: run(sys.argv[1:]), failure_code=2)
