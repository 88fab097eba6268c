"""``wheelset sweep``: run a design study, store its results, print and plot a summary.

Exit status 0 when every variant is stored (failed variants are results too, with their
error), 1 when some are missing (tasks lost with their workers: run again), 2 for an
invalid study file or an output folder of another study, 130 when interrupted (run the
same command again to compute the rest).  Errors read ``wheelset sweep: error: ...``.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import CancelledError
from pathlib import Path

import numpy as np

from ..commandline import add_command, error, missing_extra, progress_of
from ..fileio import write_text
from ..studies.evaluate import speed_label
from ..studies.run import RunOptions, cluster_client, run_sweep
from ..studies.spec import load_study
from ..studies.summary import markdown, sensitivities


def add_sweep_command(subparsers) -> None:
    """Register ``sweep`` on an ``argparse`` sub-parser collection."""
    p = add_command(subparsers, "sweep", run_sweep_command,
                    help="design study over wheelset variants (dask)")
    p.add_argument("study", help="study file (TOML)")
    p.add_argument("--scheduler", help="address of a running dask scheduler "
                                       "(tcp://HOST:PORT); default: a local cluster")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes of the local cluster (default: one a core); "
                        "0 runs in this process, one variant after another")
    p.add_argument("-o", "--output", help="output folder (default build/STUDY)")
    p.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    p.add_argument("--chunk", type=int, default=16, help="rows a result chunk holds")
    p.add_argument("--no-plots", action="store_true")


def run_sweep_command(args) -> int:
    study = load_study(args.study)
    if args.workers < 0 or args.chunk < 1:
        return error(args.prog, "--workers expects 0 or more, --chunk 1 or more")
    needed = ["pyarrow"] + (["distributed"] if args.workers or args.scheduler else [])
    refused = missing_extra(args.prog, "sweep", needed)
    if refused is not None:
        return refused
    folder = Path(args.output) if args.output else Path("build") / study.name
    options = RunOptions(fmt=args.format, chunk_rows=args.chunk, progress=progress_of(args))
    if args.scheduler:
        where = f"on the cluster at {args.scheduler}"
    elif args.workers:
        where = f"on a local cluster of {args.workers} workers"
    else:
        where = "in this process"
    print(f"{study.source}: {len(study.variants())} variants {where} -> {folder}")
    try:
        if args.scheduler is None and args.workers == 0:
            outcome = run_sweep(study, folder, None, options)
        else:
            with cluster_client(args.scheduler, args.workers) as client:
                outcome = run_sweep(study, folder, client, options)
    except KeyboardInterrupt:
        print(f"\n{args.prog}: interrupted; the results so far are in {folder}: run the "
              "same command again to compute the rest", file=sys.stderr)
        return 130
    except (OSError, TimeoutError, CancelledError) as exc:  # the scheduler went away
        return error(args.prog, f"lost the cluster ({type(exc).__name__}: {exc}); the "
                                f"results so far are in {folder}: run again to compute the "
                                "rest", status=1)
    print(summary(study, outcome, folder, plots=not args.no_plots))
    if outcome.missing:
        return error(args.prog, f"{outcome.missing} variants missing (tasks lost with "
                                "their workers); run again to compute them", status=1)
    return 0


def overview_quantities(study) -> list[str]:
    """The quantities of the overview figure: each branch's frequency at the first
    speed, then the critical speed, the threshold and the peaks."""
    q = study.quantities
    columns = list(q.columns())
    first = [f"f_{b}_at_{speed_label(q.speeds[0])}" for b in q.branches] if q.speeds else []
    rest = [c for c in columns if c in ("critical_speed_first", "stability_threshold")
            or c.startswith("peak_")]
    return first + rest


def summary(study, outcome, folder: Path, plots: bool = True) -> str:
    """Counts, failures, the range of each quantity, the sensitivity table and figures
    (written beside the results)."""
    table = outcome.table
    units = dict(study.quantities.columns()) | {p.name: p.unit for p in study.parameters}
    names = [p.name for p in study.parameters]
    quantities = list(study.quantities.columns())
    status = np.array(table["status"].to_pylist(), dtype=object)
    ok = status == "ok"
    columns = {n: np.array(table[n].to_pylist()) for n in names + quantities}
    good = {n: v[ok] for n, v in columns.items()}
    lines = [f"{outcome.variants} variants: {int(ok.sum())} ok, {int((~ok).sum())} failed "
             f"or invalid, {outcome.missing} missing; {outcome.computed} computed now, "
             f"results {outcome.path}"]
    for index, failure in zip(table["variant"].to_pylist(), table["error"].to_pylist()):
        if failure:
            lines.append(f"  variant {index}: {failure.splitlines()[0]}"
                         + (" ..." if "\n" in failure else ""))
    if ok.any():
        lines.append("\n| quantity | unit | min | max |\n|---|---|---|---|")
        for q in quantities:
            v = np.asarray(good[q], float)
            finite = v[np.isfinite(v)]
            lo, hi = (f"{finite.min():.6g}", f"{finite.max():.6g}") if finite.size \
                else ("nan", "nan")
            lines.append(f"| {q} | {units[q]} | {lo} | {hi} |")
    found = sensitivities(good, names, quantities) if ok.sum() > 2 else ()
    text = markdown(found, units)
    md = write_text(folder / f"{study.name}_sensitivity.md",
                    f"# Sensitivities: {study.name}\n\n{study.description}\n\n"
                    "SRC: standardised regression coefficient; E: elasticity at the mean "
                    "(see wheelset.studies.summary).\n\n" + text)
    lines += ["", "sensitivities (linear fit over the successful variants):", text.rstrip(),
              f"sensitivity table: {md}"]
    if plots and ok.any():
        from ..plots import sweep as figures

        numeric = [p.name for p in study.parameters if p.is_numeric]
        png = figures.quantities_overview(good, names, overview_quantities(study), units,
                                          folder / f"{study.name}_quantities.png",
                                          title=study.name)
        lines.append(f"figures: {png}")
        if len(numeric) >= 2 and "stability_threshold" in columns:
            bad = {n: columns[n][~ok] for n in numeric[:2]}
            png = figures.threshold_map(good, numeric[0], numeric[1], units,
                                        folder / f"{study.name}_threshold.png", failed=bad,
                                        title=f"{study.name}: stability threshold")
            lines.append(f"         {png}")
    return "\n".join(lines)
