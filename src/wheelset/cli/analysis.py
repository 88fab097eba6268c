"""``wheelset mesh|modes|campbell|shapes|paper``: the finite-element model's mesh, its
modes at one speed, its Campbell diagram with critical speeds and stability threshold,
mode-shape plots, and the paper's tables."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..commandline import add_command, finite_float, positive_int, progress_of, speed_count
from ..fe.assembly import DAMPING_CHOICES, FRAMES, assemble, damping_spec, system_at
from ..fe.eigen import EigenOptions, ModeSet, modes
from ..fe.model import load_model
from ..fileio import check_writable

DEFAULT_BUILD = Path("build")


def _warn_above_speed_max(command: str, speed: float, model) -> None:
    if abs(speed) > model.speed_max:
        print(f"wheelset {command}: warning: --speed {speed:g} rad/s is above speed.max = "
              f"{model.speed_max:g} rad/s of {model.source}: the model is extrapolated "
              "there", file=sys.stderr)


def _modes_json(model_name: str, found: ModeSet) -> dict:
    return {
        "model": model_name,
        "speed": found.speed,
        "frame": found.frame,
        "damping": found.damping,
        "modes": [
            {"real": float(lam.real), "imag": float(lam.imag),
             "frequency_hz": float(f), "damping_ratio": float(d), "kind": kind}
            for lam, f, d, kind in zip(found.eigenvalues, found.frequency_hz,
                                       found.damping_ratio, found.kinds)
        ],
    }


def _print_modes(found: ModeSet) -> None:
    print(f"speed {found.speed:g} rad/s, {found.frame} frame, damping: {found.damping}")
    print(f"{'#':>3} {'alpha [1/s]':>14} {'beta [rad/s]':>14} {'f [Hz]':>10} "
          f"{'D [-]':>11}  kind")
    for i, (lam, f, d, kind) in enumerate(zip(found.eigenvalues, found.frequency_hz,
                                              found.damping_ratio, found.kinds), 1):
        print(f"{i:>3} {lam.real:>14.6g} {lam.imag:>14.6f} {f:>10.4f} {d:>11.4g}  {kind}")


def cmd_mesh(args) -> int:
    from ..fe.assembly import build_mesh, shear_coefficient

    model = load_model(args.model)
    mesh = build_mesh(model)
    marks: dict[int, list[str]] = {}
    for item, node in [*zip(model.disks, mesh.disk_nodes),
                       *zip(model.bearings, mesh.bearing_nodes)]:
        marks.setdefault(node, []).append(item.name)
    timoshenko = model.shaft.theory == "timoshenko"
    data = {
        "model": model.name,
        "shaft_theory": model.shaft.theory,
        "nodes": mesh.nodes.tolist(),
        "elements": [{"length": float(l), "outer_diameter": float(do),
                      "inner_diameter": float(di),
                      **({"shear_coefficient": shear_coefficient(model, do, di)}
                         if timoshenko else {})}
                     for l, do, di in zip(mesh.lengths, mesh.outer_diameter,
                                          mesh.inner_diameter)],
        "disks": [{"name": d.name, "position": d.position, "node": n}
                  for d, n in zip(model.disks, mesh.disk_nodes)],
        "bearings": [{"name": b.name, "position": b.position, "node": n}
                     for b, n in zip(model.bearings, mesh.bearing_nodes)],
    }
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        print(f"{model.name}: {len(mesh.nodes)} nodes, {len(mesh.lengths)} elements, "
              f"{mesh.n_dof} DOFs, axle length {model.length:.4f} m, "
              f"shaft theory {model.shaft.theory}")
        print(f"{'node':>4} {'x [m]':>8}  {'element':>7} {'length [m]':>10} "
              f"{'outer [m]':>9} {'inner [m]':>9}  at the node")
        for i, x in enumerate(mesh.nodes):
            element = (f"{i:>7} {mesh.lengths[i]:>10.4f} {mesh.outer_diameter[i]:>9.4f} "
                       f"{mesh.inner_diameter[i]:>9.4f}" if i < len(mesh.lengths)
                       else " " * 38)
            print(f"{i:>4} {x:>8.4f}  {element}  {', '.join(marks.get(i, []))}".rstrip())
    return 0


def cmd_modes(args) -> int:
    model = load_model(args.model)
    _warn_above_speed_max("modes", args.speed, model)
    damping = damping_spec(model, args.damping)
    system = system_at(assemble(model), args.speed, damping, args.frame)
    found = modes(system, args.count, EigenOptions(method=args.method), damping.frame)
    if args.json:
        print(json.dumps(_modes_json(model.name, found), indent=2))
    else:
        _print_modes(found)
    return 0


def cmd_campbell(args) -> int:
    from ..fe.campbell import SweepOptions, critical_speeds, sweep, threshold_scan
    from ..plots.campbell import campbell_diagram
    from ..fileio import write_text

    model = load_model(args.model)
    out = Path(args.output) if args.output else DEFAULT_BUILD / f"{model.name}_campbell"
    for suffix in (".png", ".csv"):
        check_writable(out.with_suffix(suffix))
    matrices = assemble(model)
    damping = damping_spec(model, args.damping)
    speeds = np.linspace(0.0, model.speed_max, args.speeds)
    progress = progress_of(args)
    result = sweep(matrices, speeds, damping, options=SweepOptions(count=args.count),
                   progress=progress)
    critical = critical_speeds(result)
    # Shift-invert Arnoldi per speed of the scan: 20 times faster than the dense default
    # here, and it raises rather than return an incomplete set.
    scan = threshold_scan(matrices, damping, model.speed_max,
                          eigen=EigenOptions(method="arnoldi"), progress=progress)
    threshold = None if scan is None else scan.threshold
    png = campbell_diagram(result, critical, threshold, out.with_suffix(".png"),
                           title=f"{model.name}: Campbell diagram (damping: {damping.frame})")
    header = ["speed_rad_s"] + [f"f{j + 1}_{k}_hz" for j, k in enumerate(result.kinds)] \
        + [f"D{j + 1}_{k}" for j, k in enumerate(result.kinds)]
    rows = np.column_stack([result.speeds, result.frequency_hz, result.damping_ratio])
    lines = [",".join(header)] + [",".join(f"{v:.10g}" for v in row) for row in rows]
    csv = write_text(out.with_suffix(".csv"), "\n".join(lines) + "\n")
    print(f"Campbell diagram: {png}\ntracked frequencies and damping: {csv}")
    print("critical speeds (crossings of the 1x line):")
    for c in critical:
        print(f"  {c.kind:<9} branch {c.branch + 1}: {c.speed:9.2f} rad/s "
              f"({c.speed * 30 / np.pi:7.0f} rpm), {c.frequency_hz:.2f} Hz")
    if not critical:
        print("  none in 0 .. speed.max")
    if scan is None:
        print("stability threshold: undefined without damping (every alpha is 0)")
    elif threshold is None:
        print(f"stability threshold: none up to {model.speed_max:g} rad/s (every mode stable; "
              f"scan resolution {scan.resolution:.3g} rad/s)")
    else:
        print(f"stability threshold: {threshold:.3f} rad/s ({threshold * 30 / np.pi:.0f} rpm; "
              f"scan resolution {scan.resolution:.3g} rad/s, {scan.evaluations} "
              "eigen-solutions)")
    return 0


def cmd_shapes(args) -> int:
    from ..plots.campbell import mode_shapes

    model = load_model(args.model)
    _warn_above_speed_max("shapes", args.speed, model)
    out = Path(args.output) if args.output else \
        DEFAULT_BUILD / f"{model.name}_shapes_{args.speed:g}.png"
    check_writable(out)
    matrices = assemble(model)
    damping = damping_spec(model, args.damping)
    found = modes(system_at(matrices, args.speed, damping), args.count, EigenOptions(),
                  damping.frame)
    png = mode_shapes(found, matrices.mesh, model.disks, model.bearings, out,
                      title=f"{model.name}: mode shapes at W = {args.speed:g} rad/s "
                            f"(damping: {damping.frame})")
    _print_modes(found)
    print(f"mode shapes: {png}")
    return 0


def cmd_paper(args) -> int:
    from ..fe.paper import paper_tables

    tables = paper_tables(load_model(args.model))
    if args.json:
        print(json.dumps(tables.as_dict(), indent=2))
    else:
        print(tables.markdown())
    return 0


def add_analysis_commands(sub) -> None:
    """The subcommands of the finite-element analysis, on the subparsers ``sub``."""
    p = add_command(sub, "mesh", cmd_mesh,
                    help="nodes, elements, disks and bearings of a model")
    p.add_argument("model")
    p.add_argument("--json", action="store_true")

    p = add_command(sub, "modes", cmd_modes, help="complex eigenvalues at one speed")
    p.add_argument("model")
    p.add_argument("--speed", type=finite_float, required=True, help="spin speed [rad/s]")
    p.add_argument("--frame", choices=FRAMES, default="inertial")
    p.add_argument("--damping", choices=DAMPING_CHOICES, default="model")
    p.add_argument("--count", type=positive_int, default=8)
    p.add_argument("--method", choices=("auto", "dense", "arnoldi"), default="auto")
    p.add_argument("--json", action="store_true")

    p = add_command(sub, "campbell", cmd_campbell,
                    help="Campbell diagram, critical speeds, stability")
    p.add_argument("model")
    p.add_argument("--speeds", type=speed_count, default=101,
                   help="number of speeds 0..speed.max")
    p.add_argument("--count", type=positive_int, default=8, help="branches tracked")
    p.add_argument("--damping", choices=DAMPING_CHOICES, default="model")
    p.add_argument("-o", "--output", help="output path without extension "
                                          "(default build/NAME_campbell)")

    p = add_command(sub, "shapes", cmd_shapes, help="mode-shape plots at one speed")
    p.add_argument("model")
    p.add_argument("--speed", type=finite_float, required=True, help="spin speed [rad/s]")
    p.add_argument("--count", type=positive_int, default=8)
    p.add_argument("--damping", choices=DAMPING_CHOICES, default="model")
    p.add_argument("-o", "--output", help="PNG path (default build/NAME_shapes_W.png)")

    p = add_command(sub, "paper", cmd_paper,
                    help="the paper's Tables 1 and 2 beside this model's values")
    p.add_argument("model", nargs="?", default=str(_default_model()))
    p.add_argument("--json", action="store_true")


def _default_model() -> Path:
    return Path("models") / "ru1sh_wheelset.toml"
