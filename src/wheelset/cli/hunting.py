"""``wheelset hunting``: critical (hunting) speed of the flexible wheelset against the
rigid one, with the root locus and the least damping over speed (PNG) and a CSV.

Exit status 0, or 2 for a bad model file or request (``wheelset hunting: error: ...``).
"""

from __future__ import annotations

import math
from pathlib import Path

from ..vehicle import hunting
from ..commandline import add_command, progress_of, stages_of
from ..fileio import write_text
from ..fe.model import load_model

_DEFAULT_CONTACT = hunting.Contact()
_DEFAULT_SUSPENSION = hunting.Suspension()


def add_hunting_command(subparsers) -> None:
    """Register ``hunting`` on an ``argparse`` sub-parser collection."""
    p = add_command(subparsers, "hunting", run_hunting, help="hunting stability: critical "
                    "speed of the flexible wheelset against the rigid one")
    p.add_argument("model")
    p.add_argument("--conicity", type=float, nargs="+", default=[0.05, 0.2],
                   help="equivalent conicities (default 0.05 0.2)")
    p.add_argument("--axle-load", type=float, default=_DEFAULT_CONTACT.axle_load,
                   help=f"axle load [N] (default {_DEFAULT_CONTACT.axle_load:g})")
    p.add_argument("--f11", type=float, default=_DEFAULT_CONTACT.longitudinal_creep,
                   help="Kalker's longitudinal creep coefficient per wheel [N]")
    p.add_argument("--f22", type=float, default=_DEFAULT_CONTACT.lateral_creep,
                   help="Kalker's lateral creep coefficient per wheel [N]")
    p.add_argument("--kx", type=float, default=_DEFAULT_SUSPENSION.longitudinal_stiffness,
                   help="primary longitudinal stiffness per journal [N/m]")
    p.add_argument("--ky", type=float, default=_DEFAULT_SUSPENSION.lateral_stiffness,
                   help="primary lateral stiffness per journal [N/m]")
    p.add_argument("--speed-max", type=float,
                   help="highest travel speed [m/s] (default speed.max times r0)")
    p.add_argument("--reduced", type=float, metavar="FMAX",
                   help="also analyse the reduced model of band FMAX [Hz]")
    p.add_argument("--sweep", type=int, default=41, help="speeds of the root locus")
    p.add_argument("-o", "--output", help="output path without extension "
                                          "(default build/NAME_hunting)")


def polar(z: complex) -> str:
    """A mode-shape ratio as magnitude and phase: ``0.532 at +118 deg`` (``0`` below
    1e-12)."""
    if abs(z) < 1e-12:
        return "0"
    return f"{abs(z):.3f} at {math.degrees(math.atan2(z.imag, z.real)):+.0f} deg"


def _shape(mode: hunting.HuntingMode) -> str:
    return f"a0*yaw {polar(mode.yaw)}, torsion r0*dphi/2 {polar(mode.torsion)}"


def run_hunting(args) -> int:
    model = load_model(args.model)
    suspension = hunting.Suspension(longitudinal_stiffness=args.kx, lateral_stiffness=args.ky)
    options = hunting.HuntingOptions(speed_max=args.speed_max, sweep=args.sweep)
    progress, stage = progress_of(args), stages_of(args)
    if args.reduced is not None:
        stage(f"reducing the model (band {args.reduced:g} Hz)")
    basis = None if args.reduced is None else hunting.reduced_basis(model, args.reduced)
    results = []
    for conicity in args.conicity:
        contact = hunting.Contact(conicity=conicity, axle_load=args.axle_load,
                                  longitudinal_creep=args.f11, lateral_creep=args.f22)
        variants = [("flexible", None), ("rigid", None)]
        if basis is not None:
            variants.append(("reduced", basis))
        row = []
        for variant, b in variants:
            stage(f"conicity {conicity:g}, {variant} wheelset: critical speed, root locus")
            system = hunting.build_system(model, contact, suspension, variant, b)
            row.append(hunting.analyse(system, options, progress))
        results.append(tuple(row))
    geo = system.geometry

    from ..plots.hunting import hunting_figure

    out = Path(args.output) if args.output else Path("build") / f"{model.name}_hunting"
    png = hunting_figure(results, out.with_suffix(".png"),
                         title=f"{model.name}: hunting of the wheelset on a fixed bogie frame")
    lines = ["conicity,variant,critical_speed_m_s,critical_spin_rad_s,frequency_hz,"
             "growth_rate_1_s,yaw_over_lateral,torsion_over_lateral"]
    print(f"{model.name}: r0 = {geo.rolling_radius:g} m, a0 = {geo.semi_distance:g} m, axle "
          f"load {args.axle_load:g} N, f11 = {args.f11:g} N, f22 = {args.f22:g} N, primary "
          f"kx = {args.kx:g} N/m, ky = {args.ky:g} N/m per journal; bogie frame fixed")
    for row in results:
        lam = row[0].conicity
        wavelength = hunting.klingel_wavelength(geo.rolling_radius, geo.semi_distance, lam)
        print(f"conicity {lam:g} (Klingel wavelength {wavelength:.2f} m):")
        for res in row:
            if res.critical_speed is None:
                print(f"  {res.variant:<9} stable up to {res.speed_max:.1f} m/s")
                lines.append(f"{lam:g},{res.variant},,,,,,")
                continue
            h = res.hunting
            print(f"  {res.variant:<9} critical speed {res.critical_speed:9.3f} m/s "
                  f"({res.critical_speed * 3.6:6.1f} km/h, spin {res.critical_spin:8.2f} "
                  f"rad/s), hunting {h.frequency_hz:.3f} Hz; {_shape(h)}")
            lines.append(f"{lam:g},{res.variant},{res.critical_speed:.10g},"
                         f"{res.critical_spin:.10g},{h.frequency_hz:.10g},"
                         f"{h.eigenvalue.real:.6g},{abs(h.yaw):.6g},{abs(h.torsion):.6g}")
        flexible, rigid = row[0].critical_speed, row[1].critical_speed
        if flexible is not None and rigid is not None:
            print(f"  flexible - rigid: {flexible - rigid:+.3f} m/s "
                  f"({(flexible - rigid) / rigid:+.2%})")
    csv = write_text(out.with_suffix(".csv"), "\n".join(lines) + "\n")
    print(f"root locus and damping: {png}\ncritical speeds: {csv}")
    return 0
