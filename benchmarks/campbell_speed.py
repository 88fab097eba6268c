"""Campbell diagram of the default model, full finite-element model, against ROSS.

    python benchmarks/campbell_speed.py [--speeds 200] [--ross-speeds 20] [--damped]
                                        [--model models/ru1sh_wheelset.toml]

In one run, on the same mesh (ROSS's shaft elements without shear, with rotary inertia
and gyroscopics: the assembled matrices are checked equal to ours first):

- our sweep (``wheelset.fe.campbell.sweep``, mode continuation) at ``--speeds`` speeds;
- ROSS's ``Rotor.run_campbell`` at ``--ross-speeds`` of them (it takes about 0.6 s a
  speed; its time per speed does not depend on how many);
- a dense ``scipy.linalg.eig`` of the state matrix at every speed, the accuracy
  reference (and a third time per speed);
- ``wheelset campbell`` end to end (a subprocess, interpreter start included).

Both sweeps solve the same problem: undamped, or with ``--damped`` the shaft's
stiffness-proportional damping ``b = damping.stiffness_coefficient`` read as stationary
(ROSS damps its shaft elements on the absolute velocity; it has no rotating damping).
Damped, ROSS's ARPACK run slows down about 13 times (the overdamped modes near ``-1/b``)
and ours does not: the undamped default is the fair, conservative comparison.  All
numerical work on one BLAS thread (the package limits its own; ROSS runs under the same
limit).

Targets: our sweep at least 200 times faster per speed than ROSS's ``run_campbell``,
its frequencies within 1e-8 (relative to ``|lambda|``) of the dense solution at every
speed.  ROSS is a test extra: ``pip install ".[test]"``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.campbell import sweep
from wheelset.fe.eigen import state_matrix
from wheelset.fe.model import load_model

ROOT = Path(__file__).resolve().parents[1]
SPEEDUP_TARGET = 200.0
ACCURACY_TARGET = 1e-8
#: ROSS's index of each of our node DOFs u, v, w, phi, theta, psi.
ROSS_DOF = (2, 0, 1, 5, 3, 4)


def ross_rotor(model, mesh, stiffness_coefficient):
    """The Euler-Bernoulli model as a ROSS rotor on our mesh, stationary shaft damping."""
    import ross as rs

    mat = model.material
    steel = rs.Material(name="axle_steel", rho=mat.density, E=mat.youngs_modulus,
                        G_s=mat.shear_modulus)
    shaft = [rs.ShaftElement(L=length, idl=inner, odl=outer, material=steel, n=i,
                             shear_effects=False, rotary_inertia=True, gyroscopic=True,
                             alpha=0.0, beta=stiffness_coefficient)
             for i, (length, outer, inner) in enumerate(zip(mesh.lengths, mesh.outer_diameter,
                                                            mesh.inner_diameter))]
    disks = [rs.DiskElement(n=node, m=d.mass, Id=d.diametral_inertia, Ip=d.polar_inertia)
             for d, node in zip(model.disks, mesh.disk_nodes)]
    bearings = [rs.BearingElement(n=node, kxx=b.stiffness_y, kyy=b.stiffness_z,
                                  kzz=b.axial_stiffness, cxx=b.radial_damping)
                for b, node in zip(model.bearings, mesh.bearing_nodes)]
    return rs.Rotor(shaft, disks, bearings)


def same_matrices(matrices, rotor) -> float:
    """Largest relative difference of M, K, G between our assembly and ROSS's."""
    n_nodes = len(matrices.mesh.nodes)
    order = (6 * np.arange(n_nodes)[:, None] + np.array(ROSS_DOF)).ravel()
    worst = 0.0
    for ours, theirs in ((matrices.M, rotor.M(0)), (matrices.K, rotor.K(0)),
                         (matrices.G, rotor.G())):
        ours = ours.toarray()
        worst = max(worst, np.abs(ours - theirs[np.ix_(order, order)]).max()
                    / np.abs(ours).max())
    return worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "models" / "ru1sh_wheelset.toml"))
    parser.add_argument("--speeds", type=int, default=200)
    parser.add_argument("--ross-speeds", type=int, default=20)
    parser.add_argument("--damped", action="store_true",
                        help="stationary shaft damping b on both sides (default: undamped)")
    args = parser.parse_args()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ROSS's import warns about optional libraries
            import ross  # noqa: F401
    except ImportError:
        print("ROSS is not installed: pip install \".[test]\"", file=sys.stderr)
        return 2

    model = load_model(args.model)
    if model.shaft.theory != "euler-bernoulli":
        print("this benchmark builds ROSS's rotor without shear: use an Euler-Bernoulli "
              "model", file=sys.stderr)
        return 2
    matrices = assemble(model)
    b = model.damping.stiffness_coefficient if args.damped else 0.0
    damping = damping_spec(model, "stationary" if args.damped else "none")
    speeds = np.linspace(0.0, model.speed_max, args.speeds)
    ross_speeds = speeds[np.linspace(0, len(speeds) - 1, args.ross_speeds).round().astype(int)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rotor = ross_rotor(model, matrices.mesh, b)
    print(f"model {model.name}: {matrices.n_dof} DOFs, state dimension {2 * matrices.n_dof}; "
          f"speeds 0..{model.speed_max:g} rad/s; "
          + (f"shaft damping b = {b:g} s, stationary" if args.damped else "undamped")
          + ", both sides; one BLAS thread")
    print(f"assembled M, K, G equal to ROSS's: worst relative difference "
          f"{same_matrices(matrices, rotor):.1e}")

    with threadpool_limits(limits=1, user_api="blas"):
        sweep(matrices, speeds[:3], damping)  # warm-up (imports, first factorisations)
        t0 = time.perf_counter()
        campbell = sweep(matrices, speeds, damping)
        t_ours = (time.perf_counter() - t0) / len(speeds)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            rotor.run_campbell(ross_speeds, frequencies=len(campbell.kinds))
            t_ross = (time.perf_counter() - t0) / len(ross_speeds)

        worst = 0.0
        t0 = time.perf_counter()
        dense = [sla.eigvals(state_matrix(system_at(matrices, w, damping))) for w in speeds]
        t_dense = (time.perf_counter() - t0) / len(speeds)
    for values, everything in zip(campbell.eigenvalues, dense):
        for lam in values[values != 0]:  # the rigid spin is a double zero
            nearest = everything[np.argmin(np.abs(everything - lam))]
            worst = max(worst, abs(nearest - lam) / abs(lam))

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "wheelset.cli", "campbell", args.model, "-o",
                        str(Path(tmp) / "campbell")], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        t_command = time.perf_counter() - t0

    speedup = t_ross / t_ours
    print("| | speeds | per speed [ms] | ROSS / this |")
    print("|---|---:|---:|---:|")
    print(f"| our sweep (mode continuation), {len(campbell.kinds)} branches | "
          f"{len(speeds)} | {1e3 * t_ours:.2f} | {speedup:.0f}x |")
    print(f"| ROSS run_campbell, {len(campbell.kinds)} frequencies | {len(ross_speeds)} | "
          f"{1e3 * t_ross:.1f} | 1x |")
    print(f"| dense scipy eig of the state matrix | {len(speeds)} | {1e3 * t_dense:.1f} | "
          f"{t_ross / t_dense:.1f}x |")
    print(f"`wheelset campbell` end to end (101 speeds, plot, CSV, critical speeds, "
          f"stability threshold): {t_command:.2f} s; ROSS's run_campbell alone would take "
          f"{101 * t_ross:.1f} s for those speeds ({101 * t_ross / t_command:.0f}x)")
    print(f"sweep speed-up over ROSS: {speedup:.0f}x (target >= {SPEEDUP_TARGET:g}x)")
    print(f"worst difference from the dense eigenvalues: {worst:.1e} of |lambda| "
          f"(target <= {ACCURACY_TARGET:g})")
    ok = speedup >= SPEEDUP_TARGET and worst <= ACCURACY_TARGET
    print("targets met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
