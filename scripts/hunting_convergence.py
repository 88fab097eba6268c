"""Convergence of the flexible wheelset's critical (hunting) speed, and of its
difference from the rigid wheelset's, as the mesh and the reduction's band are refined.

    python3 scripts/hunting_convergence.py [MODEL] [--conicity 0.2] [--contact cone|centre]

Prints two Markdown tables: the full finite-element model over the mesh's
``max_element_length``, and the reduced model (free supports, spin added back) over
its band ``fmax`` at the model file's mesh.  :func:`mesh_convergence` and
:func:`band_convergence` compute their rows (``scripts/readme_figures.py`` uses them).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from wheelset.vehicle import hunting  # noqa: E402
from wheelset.fe.model import Model, load_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Mesh sizes ``max_element_length`` [m] and reduction bands ``fmax`` [Hz] studied.
MESHES = (0.2, 0.1, 0.05, 0.025, 0.0125)
BANDS = (70.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)


@dataclass(frozen=True)
class MeshRow:
    """The full model's critical speed on one mesh."""

    max_element_length: float  #: [m]
    dofs: int
    critical_speed: float  #: [m/s]
    seconds: float  #: computing time


@dataclass(frozen=True)
class BandRow:
    """The reduced model's critical speed at one band, with and without the static
    correction and augmentation vectors."""

    fmax: float  #: [Hz]
    dofs: int  #: Ritz vectors, spin included
    critical_speed: float  #: [m/s]
    modes_only_dofs: int  #: normal modes alone, spin included
    modes_only_critical_speed: float  #: [m/s]


def mesh_convergence(model: Model, contact: hunting.Contact,
                     meshes=MESHES) -> tuple[MeshRow, ...]:
    """The full model's critical speed on each mesh of ``meshes`` [m]."""
    rows = []
    for h in meshes:
        start = time.perf_counter()
        system = hunting.build_system(hunting.with_mesh(model, h), contact)
        vc, _ = hunting.critical_speed(system)
        rows.append(MeshRow(h, system.n_dof, vc, time.perf_counter() - start))
    return tuple(rows)


def band_convergence(model: Model, contact: hunting.Contact,
                     bands=BANDS) -> tuple[BandRow, ...]:
    """The reduced model's critical speed at each band of ``bands`` [Hz], on the model
    file's mesh."""
    rows = []
    for fmax in bands:
        found = []
        for corrections in (True, False):
            basis = hunting.reduced_basis(model, fmax, corrections)
            system = hunting.build_system(model, contact, variant="reduced", basis=basis)
            vc, _ = hunting.critical_speed(system)
            found.append((basis.shape[1], vc))
        (n, vc), (n0, vc0) = found
        rows.append(BandRow(fmax, n, vc, n0, vc0))
    return tuple(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", default=str(ROOT / "models" / "ru1sh_wheelset.toml"))
    parser.add_argument("--conicity", type=float, default=0.2)
    parser.add_argument("--contact", choices=("cone", "centre"), default="cone",
                        help="the contact on the coned tread (default) or the earlier one "
                             "without the kinematic roll")
    args = parser.parse_args()
    model = load_model(args.model)
    contact = hunting.Contact(conicity=args.conicity, on_cone=args.contact == "cone")
    rigid, _ = hunting.critical_speed(hunting.build_system(model, contact, variant="rigid"))
    print(f"conicity {args.conicity:g}; rigid wheelset: critical speed {rigid:.4f} m/s\n")
    print("| mesh max_element_length [m] | DOFs | flexible V_c [m/s] | V_c - V_c,rigid [m/s] "
          "| change from the previous row [m/s] | time [s] |")
    print("|---:|---:|---:|---:|---:|---:|")
    previous = None
    for row in mesh_convergence(model, contact):
        vc = row.critical_speed
        change = "-" if previous is None else f"{vc - previous:+.2e}"
        print(f"| {row.max_element_length:g} | {row.dofs} | {vc:.4f} | {vc - rigid:+.4f} | "
              f"{change} | {row.seconds:.1f} |")
        previous = vc
    print("\n| reduction fmax [Hz] | Ritz DOFs | reduced V_c [m/s] | V_c - V_c,full [m/s] "
          "| modes only: DOFs | modes only: V_c - V_c,full [m/s] |")
    print("|---:|---:|---:|---:|---:|---:|")
    same_mesh, _ = hunting.critical_speed(hunting.build_system(model, contact))
    for row in band_convergence(model, contact):
        print(f"| {row.fmax:g} | {row.dofs} | {row.critical_speed:.4f} | "
              f"{row.critical_speed - same_mesh:+.2e} | {row.modes_only_dofs} | "
              f"{row.modes_only_critical_speed - same_mesh:+.2e} |")
    print(f"\n(full model at the model file's mesh: {same_mesh:.6f} m/s)")


if __name__ == "__main__":
    main()
