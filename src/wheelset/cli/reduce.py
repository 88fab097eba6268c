"""``wheelset reduce``: reduce a model, measure the truncation error, write the reduced
model (``.npz``) and the report (markdown and plots under ``build/``).

Exit status 0 when every target of the report is met, 1 when one is missed (each named
on stderr), 2 for a request that cannot be met (bad model file, bad mode count; one
message ``wheelset reduce: error: ...``, printed by :func:`wheelset.cli.main.run_command`).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from ..reduction import statespace
from ..commandline import add_command, progress_of
from ..fileio import atomic_path, check_writable, write_text
from ..fe.model import load_model
from ..reduction import ErrorReport, ReductionOptions, ReportOptions, finish, reduce_model, \
    truncation_error


def add_reduce_command(subparsers) -> None:
    """Register ``reduce`` on an ``argparse`` sub-parser collection."""
    p = add_command(subparsers, "reduce", run_reduce, help="modal reduction to a "
                    "speed-dependent state-space model, with its truncation error")
    p.add_argument("model", nargs="?", default=str(Path("models") / "ru1sh_wheelset.toml"))
    band = p.add_mutually_exclusive_group()
    band.add_argument("--fmax", type=float, default=500.0,
                      help="keep every elastic mode below this frequency [Hz] (default 500)")
    band.add_argument("--modes", type=int, help="keep the lowest N elastic modes instead")
    p.add_argument("--no-static-correction", action="store_true",
                   help="leave out the static-correction vectors (to compare)")
    p.add_argument("--no-augmentation", action="store_true",
                   help="leave out the gyroscopic/damping augmentation vectors (to compare)")
    p.add_argument("--supports", choices=("ground", "free"), default="ground",
                   help="ground: bearing springs to a fixed axle box (default); free: the "
                        "journals are force inputs, rigid-body motion included")
    p.add_argument("--speeds", type=int, default=5, help="report speeds (>= 5)")
    p.add_argument("-o", "--output", help="reduced model file (default build/NAME_reduced.npz)")
    p.add_argument("--report-dir", default="build", help="folder of the report and plots")
    p.add_argument("--no-plots", action="store_true")


def run_reduce(args) -> int:
    model = load_model(args.model)
    out = Path(args.output or Path(args.report_dir) / f"{model.name}_reduced.npz")
    for target in (out, Path(args.report_dir) / f"{model.name}_reduction.md"):
        check_writable(target)  # before the work, not after it
    options = ReductionOptions(
        fmax=None if args.modes is not None else args.fmax, modes=args.modes,
        static_correction=not args.no_static_correction,
        augmentation=not args.no_augmentation, supports=args.supports)
    reduction = reduce_model(model, options)
    report = truncation_error(reduction, ReportOptions(speeds=args.speeds),
                              progress=progress_of(args))
    reduced = finish(reduction, report)
    name = reduced.metadata["model_name"]  # with the variant
    out = Path(args.output or Path(args.report_dir) / f"{name}_reduced.npz")
    with atomic_path(out) as tmp:
        statespace.save(reduced, tmp)
    folder = Path(args.report_dir)
    figures = []
    if not args.no_plots:
        from ..plots import reduction as plots
        figures = plots.report_figures(report, reduced, folder / f"{name}_reduction")
    text = markdown(report, reduction, out, figures)
    md = write_text(folder / f"{name}_reduction.md", text)
    print(summary_table(report, reduction))
    print(f"\nreduced model: {out}\nreport: {md}")
    for line in report.missed:
        print(f"TARGET MISSED: {line}", file=sys.stderr)
    if not report.missed:
        print("every target met")
    return 1 if report.missed else 0


def _fmt_speed(value: float | None) -> str:
    return "none up to speed.max" if value is None else f"{value:.4f} rad/s"


def summary_table(report: ErrorReport, reduction) -> str:
    """The error table: one row per target, measured value, target, verdict."""
    o = report.options
    basis = reduction.basis
    rows = [
        ("eigenvalues, modes under fmax/2 (freq., decay)", report.eigen_error, o.eigen_target),
        ("frequency responses, all pairs, 0..fmax/2", float(report.response_error.max()),
         o.frf_target),
        ("static gain with static correction", report.static_error, o.static_target),
        ("static gain without static correction (not a target)",
         report.static_error_without, math.nan),
    ]
    if report.supports == "ground":
        rows.append(("stability threshold, reduced vs full", report.threshold_error,
                     o.threshold_target))
    rigid = f"{basis.n_carried} rigid-body + " if basis.n_carried else ""
    lines = [f"reduced model: {rigid}{basis.n_modes} modes + {basis.n_static} static-correction + "
             f"{basis.n_augmented} augmentation vectors = {reduction.reduced.n_states // 2} "
             f"DOFs ({reduction.reduced.n_states} states) from {reduction.matrices.n_dof} "
             f"DOFs; fmax {report.band:g} Hz; speeds "
             f"{', '.join(f'{w:g}' for w in report.speeds)} rad/s", "",
             "| quantity | worst relative error | target | met |", "|---|---|---|---|"]
    for name, value, target in rows:
        verdict = "-" if math.isnan(target) else ("yes" if value < target else "**NO**")
        tgt = "-" if math.isnan(target) else f"{target:g}"
        lines.append(f"| {name} | {value:.3e} | {tgt} | {verdict} |")
    if report.supports == "ground":
        lines.append(f"\nstability threshold: full {_fmt_speed(report.threshold_full)}, "
                     f"reduced {_fmt_speed(report.threshold_reduced)}")
    else:
        lines.append("\nfree supports: the eigenvalues compared include the nutation modes "
                     "and exclude the rigid-body zeros; the static gain is elastic (every "
                     "rigid-body mode relieved); the frequency responses start above 0 Hz; no "
                     "stability threshold (a free body's forward nutation grows from any "
                     "speed under material damping)")
    return "\n".join(lines)


def markdown(report: ErrorReport, reduction, model_file: Path, figures) -> str:
    """The whole report as markdown."""
    o, model, red = report.options, reduction.model, reduction.reduced
    parts = [f"# Truncation error of the reduced model `{model.name}`", "",
             f"Model file `{model.source}` (SHA-256 `{model.sha256[:16]}...`); reduced model "
             f"`{model_file}`; package {red.metadata['package_version']}, "
             f"{red.metadata['created']}.", "", summary_table(report, reduction), "",
             "## Definitions", "",
             "- Reference: the full finite-element model, fixed frame, the model file's damping "
             f"({model.damping.frame}, a = {model.damping.mass_coefficient:g} 1/s, "
             f"b = {model.damping.stiffness_coefficient:g} s). The reduced model computes "
             "elastic deformation (inertia relief): the full model's rigid-body mode is left "
             "out of the eigenvalue comparison, and its frequency responses are those of the "
             "inertia-relieved loads with the rigid spin held.",
             "- Modes compared: every elastic mode of the full model with |lambda|/(2 pi) "
             "under fmax; held to the target: those under fmax/2.",
             "- Frequency error `|d beta|/|beta|`; decay-rate error "
             f"`|d alpha| / max(|alpha|, {o.decay_floor:g}*|lambda|)` (a mode damped less than "
             f"{o.decay_floor:g}, near the stability boundary, is measured against "
             f"{o.decay_floor:g}*|lambda|); the plain `|d alpha|/|alpha|` is listed too.",
             "- Frequency responses: per input-output pair and speed, `max |H_r - H_f|` over "
             f"{o.frequencies} frequencies in 0..fmax/2 plus the resonances, divided by the "
             "pair's peak `max |H_f|`. A pair whose peak is below "
             f"{o.negligible_pair:g} of its output's largest peak is decoupled (by symmetry, "
             "or at rest by the plane split) and is measured against that floor.",
             "- Static gain at rest: each output's worst error relative to its largest gain "
             "over the inputs.",
             "- Stability threshold: lowest speed with a growing mode, grid of "
             f"{o.threshold_scan.grid} speeds, bisected where a mode's damping coefficient "
             f"falls below {o.threshold_scan.near_zero_damping:g} or the growth rate could "
             f"reach zero between samples (scan resolution there "
             f"{report.threshold_resolution:.3g} rad/s), then Brent to "
             f"{o.threshold_scan.xtol:g} relative.",
             "", "## Eigenvalues, full vs reduced", "",
             "| speed [rad/s] | kind | full alpha [1/s] | full f [Hz] | reduced alpha [1/s] | "
             "reduced f [Hz] | freq. error | decay error | plain decay error | target |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for m in report.modes:
        parts.append(f"| {m.speed:g} | {m.kind} | {m.full.real:.6g} | "
                     f"{m.full.imag / (2 * np.pi):.6g} | {m.reduced.real:.6g} | "
                     f"{m.reduced.imag / (2 * np.pi):.6g} | {m.frequency_error:.2e} | "
                     f"{m.decay_error:.2e} | {m.decay_error_raw:.2e} | "
                     f"{'under fmax/2' if m.checked else '-'} |")
    parts += ["", "## Frequency responses: worst relative error per output (all inputs)", "",
              "| output | " + " | ".join(f"{w:g} rad/s" for w in report.speeds) + " |",
              "|---|" + "---|" * len(report.speeds)]
    for i, name in enumerate(red.output_names):
        parts.append(f"| {name} | " + " | ".join(
            f"{report.response_error[s, i].max():.2e}" for s in range(len(report.speeds)))
            + " |")
    if figures:
        parts += ["", "## Figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in figures]
    return "\n".join(parts) + "\n"
