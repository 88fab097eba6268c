"""Campbell diagram of the default model, full finite-element model: the sparse
shift-invert Arnoldi sweep against a dense ``scipy.linalg.eig`` of the state matrix at
every speed, both measured in this run.

Target: the sweep at least 10x faster than the dense reference, with the tracked
frequencies equal to 1e-8 relative.

    python benchmarks/campbell_speed.py [--speeds 200] [--model models/ru1sh_wheelset.toml]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# Both sides run on single-threaded BLAS (a caller's own setting wins, and is printed):
# the matrices are small, and on a shared two-core machine a threaded BLAS spends more
# time synchronising than computing, worst for the Arnoldi side's many small products.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402

from wheelset.assembly import assemble, damping_spec, system_at  # noqa: E402
from wheelset.campbell import SweepOptions, sweep  # noqa: E402
from wheelset.eigen import state_matrix  # noqa: E402
from wheelset.model import load_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPEEDUP_TARGET = 10.0
ACCURACY_TARGET = 1e-8


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "models" / "ru1sh_wheelset.toml"))
    parser.add_argument("--speeds", type=int, default=200)
    args = parser.parse_args()

    model = load_model(args.model)
    matrices = assemble(model)
    damping = damping_spec(model, "model")
    speeds = np.linspace(0.0, model.speed_max, args.speeds)
    print(f"model {model.name}: {matrices.n_dof} DOFs, state dimension {2 * matrices.n_dof}, "
          f"{args.speeds} speeds 0..{model.speed_max:g} rad/s, damping {damping.frame}, "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")

    t0 = time.perf_counter()
    campbell = sweep(matrices, speeds, damping, options=SweepOptions())
    t_sparse = time.perf_counter() - t0

    worst = 0.0
    t0 = time.perf_counter()
    dense = [sla.eigvals(state_matrix(system_at(matrices, w, damping))) for w in speeds]
    t_dense = time.perf_counter() - t0
    for i, lam_all in enumerate(dense):
        for lam in campbell.eigenvalues[i]:
            if lam == 0:
                continue  # the rigid spin: a double zero, split by round-off densely
            nearest = lam_all[np.argmin(np.abs(lam_all - lam))]
            worst = max(worst, abs(nearest.imag - lam.imag) / abs(lam))

    speedup = t_dense / t_sparse
    print(f"{'':24}{'wall [s]':>10}{'per speed [ms]':>16}")
    print(f"{'Arnoldi sweep':24}{t_sparse:>10.2f}{1e3 * t_sparse / len(speeds):>16.2f}")
    print(f"{'dense scipy eig':24}{t_dense:>10.2f}{1e3 * t_dense / len(speeds):>16.2f}")
    print(f"speed-up: {speedup:.1f}x (target >= {SPEEDUP_TARGET:g}x)")
    print(f"worst relative frequency difference: {worst:.2e} (target <= {ACCURACY_TARGET:g})")
    ok = speedup >= SPEEDUP_TARGET and worst <= ACCURACY_TARGET
    print("targets met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
