"""Design-study throughput: variants per second of ``run_sweep`` on a local dask
cluster of 1 and of 2 workers, against a plain loop over the same variants, all in one
run; and the cost of a task that does nothing on the same cluster.

Two overheads per task: against the plain loop, ``(wall time on 1 worker - loop time) /
variants``, and within the same run, ``(wall time on 1 worker - the variants' own
computing time in the worker) / variants``: what scheduling, transfer and storing the
rows add to each variant.  The second does not depend on how fast the shared machine
happened to be while the loop ran.  Starting the cluster and
the workers' first imports (about a second each) are timed apart: they are paid once a
sweep, not once a variant.  The speed-up of 2
workers over 1 is bounded by the two cores, which on a shared machine other work may be
using (the load average is printed before and after).  Each measurement is repeated
(``--repeat``) in turn with the others and the fastest kept, so that a burst of other
work on the machine does not land on one side only.

Target: overhead per task (against the computing time) below 5 % of a variant's
computing time; 2 workers at least 1.5x the variants per second of 1 worker on an idle
two-core machine.

    python benchmarks/sweep_throughput.py [--study studies/wear.toml] [--variants 8]
                                          [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

# The plain loop runs on single-threaded BLAS, as the variants do (wheelset.threads).
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

from wheelset.fe.model import parse_model  # noqa: E402
from wheelset.studies import RunOptions, cluster_client, load_study, run_sweep  # noqa: E402
from wheelset.studies.evaluate import evaluate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OVERHEAD_TARGET = 0.05
SPEEDUP_TARGET = 1.5


class _First:
    """A study limited to its first ``n`` variants."""

    def __init__(self, study, n):
        self._study, self._variants = study, study.variants()[:n]

    def __getattr__(self, name):
        return getattr(self._study, name)

    def variants(self):
        return self._variants


def _nothing(i: int) -> int:
    return i


def _import_modules() -> None:
    """What a worker imports for its first variant (a plain loop in this process has
    them already): done before the clock starts, and timed apart."""
    import wheelset.threads  # noqa: F401

    import wheelset.fe.campbell  # noqa: F401
    import wheelset.reduction  # noqa: F401
    import wheelset.reduction.stepping  # noqa: F401
    import wheelset.studies.evaluate  # noqa: F401


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default=str(ROOT / "studies" / "wear.toml"))
    parser.add_argument("--variants", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--empty-tasks", type=int, default=500)
    args = parser.parse_args()

    study = _First(load_study(args.study), args.variants)
    variants = study.variants()
    n = len(variants)
    print(f"study {args.study}: first {n} variants; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    loops, walls, empties, busy = [], {1: [], 2: []}, [], {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        for attempt in range(args.repeat):
            t0 = time.perf_counter()
            for v in variants:
                evaluate(parse_model(v.data), study.quantities)
            loops.append(time.perf_counter() - t0)
            for workers in (1, 2):
                t0 = time.perf_counter()
                with cluster_client(workers=workers) as client:
                    client.wait_for_workers(workers)
                    start_up = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    client.run(_import_modules)
                    imports = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    outcome = run_sweep(study, Path(tmp) / f"w{workers}-{attempt}", client,
                                        RunOptions(progress=False))
                    walls[workers].append(time.perf_counter() - t0)
                    busy[workers].append(sum(outcome.table["seconds"].to_pylist()))
                    if workers == 1:
                        t0 = time.perf_counter()
                        client.gather(client.map(_nothing, range(args.empty_tasks),
                                                 pure=False))
                        empties.append((time.perf_counter() - t0) / args.empty_tasks)
                if outcome.table.num_rows != n or outcome.failed:
                    print(f"{workers} workers: {outcome.failed} failed, "
                          f"{n - outcome.table.num_rows} missing", file=sys.stderr)
                    return 1
            print(f"  round {attempt + 1}: loop {loops[-1]:.2f} s, 1 worker "
                  f"{walls[1][-1]:.2f} s, 2 workers {walls[2][-1]:.2f} s (not counted: "
                  f"cluster start {start_up:.2f} s, imports on the workers {imports:.2f} s)")
    loop, empty = min(loops), min(empties)
    best = {w: int(np.argmin(t)) for w, t in walls.items()}
    rates = {w: n / walls[w][best[w]] for w in walls}
    print(f"plain loop: {loop:7.2f} s, {n / loop:6.3f} variants/s ({loop / n:.3f} s a "
          "variant)")
    for w, rate in rates.items():
        print(f"{w} worker{'s' if w > 1 else ' '}:  {n / rate:7.2f} s, {rate:6.3f} variants/s, "
              f"the variants' own computing {busy[w][best[w]]:.2f} s")
    overhead = (n / rates[1] - loop) / n
    inside = (n / rates[1] - busy[1][best[1]]) / n
    speedup = rates[2] / rates[1]
    print(f"overhead per task (1 worker - plain loop): {overhead * 1e3:8.1f} ms "
          f"({overhead / (loop / n):+.1%} of a variant)")
    print(f"overhead per task (1 worker - computing):  {inside * 1e3:8.1f} ms "
          f"({inside / (busy[1][best[1]] / n):+.1%} of a variant)")
    print(f"an empty task on 1 worker:                 {empty * 1e3:8.2f} ms")
    print(f"2 workers / 1 worker:                      {speedup:8.2f}x")
    ok = inside / (busy[1][best[1]] / n) < OVERHEAD_TARGET and speedup >= SPEEDUP_TARGET
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    print("targets met" if ok else
          f"target missed (overhead < {OVERHEAD_TARGET:.0%}, speed-up >= {SPEEDUP_TARGET}x)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
