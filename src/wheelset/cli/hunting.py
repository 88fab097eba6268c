"""``wheelset hunting``: critical (hunting) speed of the flexible wheelset against the
rigid one, with the root locus and the least damping over speed (PNG) and a CSV.

Exit status 0, or 2 for a bad model file or request (``wheelset hunting: error: ...``).
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

from ..vehicle import bogie, hunting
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
    p.add_argument("--f11", type=float,
                   help="Kalker's longitudinal creep coefficient per wheel [N] (default "
                        f"{_DEFAULT_CONTACT.longitudinal_creep:g}, or from --crown-radius)")
    p.add_argument("--f22", type=float,
                   help="Kalker's lateral creep coefficient per wheel [N] (default "
                        f"{_DEFAULT_CONTACT.lateral_creep:g}, or from --crown-radius)")
    p.add_argument("--crown-radius", type=float, metavar="R",
                   help="rail head's crown radius [m]: creep coefficients (f11, f22, and "
                        "f23 on the cone) and normal stiffness from Hertz's ellipse and "
                        "Kalker's table at the wheel load (given --f11, --f22 override)")
    p.add_argument("--contact", choices=("cone", "centre"), default="cone",
                   help="cone (default): the contact written on the coned tread, with the "
                        "kinematic roll, spin creepage and the normal loads at the "
                        "contact points; centre: the earlier contact without the kinematic "
                        "roll, for comparison")
    p.add_argument("--bogie", metavar="FILE",
                   help="also the bogie of two such wheelsets on the frame of FILE "
                        "(e.g. systems/bogie.toml), with rigid and with flexible wheelsets")
    p.add_argument("--bogie-band", type=float, default=500.0, metavar="FMAX",
                   help="band of the bogie's flexible wheelsets, reduced [Hz] (default "
                        "500)")
    p.add_argument("--kx", type=float, default=_DEFAULT_SUSPENSION.longitudinal_stiffness,
                   help="primary longitudinal stiffness per journal [N/m]")
    p.add_argument("--ky", type=float, default=_DEFAULT_SUSPENSION.lateral_stiffness,
                   help="primary lateral stiffness per journal [N/m]")
    p.add_argument("--speed-max", type=float,
                   help="highest travel speed [m/s] (default speed.max times r0)")
    p.add_argument("--reduced", type=float, metavar="FMAX",
                   help="also analyse the reduced model of band FMAX [Hz]")
    p.add_argument("--sweep", type=int, default=41, help="speeds of the root locus")
    p.add_argument("--json", action="store_true",
                   help="print every parameter used and the results as JSON instead of text")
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


def _contact_parameters(args, model) -> dict:
    """The contact's parameters from the command line: given creep coefficients, or
    computed from Hertz's ellipse and Kalker's table (``--crown-radius``)."""
    given = {"longitudinal_creep": args.f11, "lateral_creep": args.f22}
    on_cone = args.contact == "cone"
    values = {"axle_load": args.axle_load, "on_cone": on_cone}
    if args.crown_radius is not None:
        from ..vehicle.kalker import creep_coefficients

        wheel = next(d for d in model.disks if d.is_wheel)
        found = creep_coefficients(0.5 * args.axle_load, wheel.rolling_radius,
                                   args.crown_radius)
        values.update(longitudinal_creep=found.f11, lateral_creep=found.f22,
                      normal_stiffness=found.hertz.normal_stiffness,
                      spin_creep=found.f23 if on_cone else 0.0)
    for name, value in given.items():
        if value is not None:
            values[name] = value
        else:
            values.setdefault(name, getattr(_DEFAULT_CONTACT, name))
    return values


def run_hunting(args) -> int:
    model = load_model(args.model)
    suspension = hunting.Suspension(longitudinal_stiffness=args.kx, lateral_stiffness=args.ky)
    options = hunting.HuntingOptions(speed_max=args.speed_max, sweep=args.sweep)
    progress, stage = progress_of(args), stages_of(args)
    frame = None if args.bogie is None else bogie.load_bogie(args.bogie)
    parameters = _contact_parameters(args, model)
    if args.reduced is not None:
        stage(f"reducing the model (band {args.reduced:g} Hz)")
    basis = None if args.reduced is None else hunting.reduced_basis(model, args.reduced)
    if frame is not None:
        stage(f"reducing the model for the bogie (band {args.bogie_band:g} Hz)")
        bogie_basis = hunting.reduced_basis(model, args.bogie_band)
    results, bogies = [], []
    for conicity in args.conicity:
        contact = hunting.Contact(conicity=conicity, **parameters)
        variants = [("flexible", None), ("rigid", None)]
        if basis is not None:
            variants.append(("reduced", basis))
        row = []
        for variant, b in variants:
            stage(f"conicity {conicity:g}, {variant} wheelset: critical speed, root locus")
            system = hunting.build_system(model, contact, suspension, variant, b)
            row.append(hunting.analyse(system, options, progress))
        results.append(tuple(row))
        if frame is not None:
            found = {}
            for variant, b in (("flexible", bogie_basis), ("rigid", None)):
                stage(f"conicity {conicity:g}, bogie with {variant} wheelsets: critical "
                      "speed")
                built = bogie.build_bogie(model, frame, contact,
                                          "reduced" if b is not None else "rigid", b)
                found[variant] = bogie.critical_speed(
                    built, hunting.HuntingOptions(count=16, speed_max=args.speed_max),
                    progress)[0]
            bogies.append((conicity, found))
    geo = system.geometry

    from ..plots.hunting import hunting_figure

    out = Path(args.output) if args.output else Path("build") / f"{model.name}_hunting"
    png = hunting_figure(results, out.with_suffix(".png"),
                         title=f"{model.name}: hunting of the wheelset on a fixed bogie frame")
    lines = ["conicity,variant,critical_speed_m_s,critical_spin_rad_s,frequency_hz,"
             "growth_rate_1_s,yaw_over_lateral,torsion_over_lateral"]
    say = print if not args.json else (lambda *a, **k: None)
    c = parameters
    spin = f", f23 = {c['spin_creep']:.4g} N m" if c.get("spin_creep") else ""
    say(f"{model.name}: r0 = {geo.rolling_radius:g} m, a0 = {geo.semi_distance:g} m, axle "
          f"load {args.axle_load:g} N, f11 = {c['longitudinal_creep']:.4g} N, f22 = "
          f"{c['lateral_creep']:.4g} N{spin}, k_N = "
          f"{c.get('normal_stiffness', _DEFAULT_CONTACT.normal_stiffness):.4g} N/m, contact "
          f"{'on the cone' if c['on_cone'] else 'without kinematic roll'}; primary kx = "
          f"{args.kx:g} N/m, ky = {args.ky:g} N/m per journal; bogie frame fixed")
    for row in results:
        lam = row[0].conicity
        wavelength = hunting.klingel_wavelength(geo.rolling_radius, geo.semi_distance, lam)
        say(f"conicity {lam:g} (Klingel wavelength {wavelength:.2f} m):")
        for res in row:
            if res.critical_speed is None:
                say(f"  {res.variant:<9} stable up to {res.speed_max:.1f} m/s")
                lines.append(f"{lam:g},{res.variant},,,,,,")
                continue
            h = res.hunting
            say(f"  {res.variant:<9} critical speed {res.critical_speed:9.3f} m/s "
                  f"({res.critical_speed * 3.6:6.1f} km/h, spin {res.critical_spin:8.2f} "
                  f"rad/s), hunting {h.frequency_hz:.3f} Hz; {_shape(h)}")
            lines.append(f"{lam:g},{res.variant},{res.critical_speed:.10g},"
                         f"{res.critical_spin:.10g},{h.frequency_hz:.10g},"
                         f"{h.eigenvalue.real:.6g},{abs(h.yaw):.6g},{abs(h.torsion):.6g}")
        flexible, rigid = row[0].critical_speed, row[1].critical_speed
        if flexible is not None and rigid is not None:
            say(f"  flexible - rigid: {flexible - rigid:+.3f} m/s "
                  f"({(flexible - rigid) / rigid:+.2%})")
    for conicity, found in bogies:
        say(f"bogie ({args.bogie}), conicity {conicity:g}:")
        for variant, speed in found.items():
            text = ("stable" if speed is None else
                    f"critical speed {speed:9.3f} m/s ({speed * 3.6:6.1f} km/h)")
            say(f"  {variant + ' wheelsets':<19} {text}")
            lines.append(f"{conicity:g},bogie-{variant},"
                         f"{'' if speed is None else format(speed, '.10g')},,,,,")
        if None not in found.values():
            difference = found["flexible"] - found["rigid"]
            say(f"  flexible - rigid: {difference:+.3f} m/s "
                  f"({difference / found['rigid']:+.2%})")
    csv = write_text(out.with_suffix(".csv"), "\n".join(lines) + "\n")
    say(f"root locus and damping: {png}\ncritical speeds: {csv}")
    if args.json:
        print(json.dumps(_report(model, geo, parameters, suspension, frame, args, results,
                                 bogies, png, csv), indent=2))
    return 0


def _mode(res: hunting.HuntingResult) -> dict:
    if res.critical_speed is None:
        return {"variant": res.variant, "critical_speed_m_s": None,
                "stable_up_to_m_s": res.speed_max}
    h = res.hunting
    return {"variant": res.variant, "critical_speed_m_s": res.critical_speed,
            "critical_spin_rad_s": res.critical_spin, "frequency_hz": h.frequency_hz,
            "growth_rate_1_s": h.eigenvalue.real, "yaw_over_lateral": abs(h.yaw),
            "torsion_over_lateral": abs(h.torsion), "scan_resolution_m_s": res.scan_resolution}


def _report(model, geo, parameters, suspension, frame, args, results, bogies, png,
            csv) -> dict:
    """Every parameter the analysis used, beside its results."""
    contact = hunting.Contact(conicity=args.conicity[0], **parameters)
    used = {
        "model": model.name, "rolling_radius_m": geo.rolling_radius,
        "contact_semi_distance_m": geo.semi_distance, "axle_load_N": contact.axle_load,
        "f11_N": contact.longitudinal_creep, "f22_N": contact.lateral_creep,
        "f23_N_m": contact.spin_creep, "f33_N_m2": contact.spin_moment_creep,
        "normal_stiffness_N_m": contact.normal_stiffness, "on_cone": contact.on_cone,
        "creep_from": ("Hertz and Kalker, crown radius "
                       f"{args.crown_radius:g} m" if args.crown_radius is not None
                       else "given"),
        "gravitational_stiffness": contact.gravitational_stiffness,
        "primary_per_journal": {"kx_N_m": suspension.longitudinal_stiffness,
                                "ky_N_m": suspension.lateral_stiffness,
                                "kz_N_m": suspension.vertical_stiffness,
                                "cx_N_s_m": suspension.longitudinal_damping,
                                "cy_N_s_m": suspension.lateral_damping,
                                "cz_N_s_m": suspension.vertical_damping},
    }
    if frame is not None:
        used["bogie"] = {"file": str(args.bogie), "band_hz": args.bogie_band,
                         **{f.name: (getattr(frame, f.name) if f.name != "primary"
                                     else dict(zip(("kx_N_m", "ky_N_m", "kz_N_m", "cx_N_s_m",
                                                    "cy_N_s_m", "cz_N_s_m"),
                                                   (*frame.primary.stiffness,
                                                    *frame.primary.damping))))
                            for f in fields(frame)}}
    rows = []
    for row in results:
        lam = row[0].conicity
        rows.append({"conicity": lam,
                     "contact_angle_rad": hunting.Contact(conicity=lam, **parameters).angle
                     if parameters.get("on_cone") else None,
                     "klingel_wavelength_m": hunting.klingel_wavelength(
                         geo.rolling_radius, geo.semi_distance, lam),
                     "wheelset": [_mode(res) for res in row]})
    for entry, (lam, found) in zip(rows, bogies):
        entry["bogie"] = {f"{variant}_wheelsets_critical_speed_m_s": speed
                          for variant, speed in found.items()}
    return {"parameters": used, "results": rows, "plot": str(png), "csv": str(csv)}
