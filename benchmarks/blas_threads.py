"""The command line on a busy machine: BLAS threads are the package's business.

    python benchmarks/blas_threads.py [--model models/ru1sh_wheelset.toml] [--repeat 3]

While a second process keeps one core busy, ``wheelset modes --speed speed.max`` and
``wheelset campbell`` run twice each: with no BLAS environment variable at all (what a
new user does) and with ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1`` (one thread), in one
run, interleaved.  Target: the first within 1.5x of the second, that is, the package's
own thread control (``wheelset.threads``) does what the variable did.  Each figure is
the median of ``--repeat`` runs of the whole command (interpreter start included).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RATIO_TARGET = 1.5
#: Environment variables that set BLAS or OpenMP thread counts.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def environment(one_thread: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    if one_thread:
        env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return env


def timed(command: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "models" / "ru1sh_wheelset.toml"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    from wheelset.fe.model import load_model

    speed_max = load_model(args.model).speed_max
    cli = [sys.executable, "-m", "wheelset.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        commands = {
            f"wheelset modes --speed {speed_max:g}": cli + ["modes", args.model, "--speed",
                                                            repr(speed_max)],
            "wheelset campbell": cli + ["campbell", args.model, "-o",
                                        str(Path(tmp) / "campbell")],
        }
        busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        try:
            time.sleep(0.5)
            times = {name: {False: [], True: []} for name in commands}
            for _ in range(args.repeat):
                for name, command in commands.items():
                    for one_thread in (False, True):
                        times[name][one_thread].append(timed(command, environment(one_thread)))
        finally:
            busy.kill()
            busy.wait()

    print(f"os.cpu_count() = {os.cpu_count()}, one core kept busy by a second process; "
          f"median of {args.repeat} runs of each command")
    print("| command | no BLAS variable [s] | OPENBLAS_NUM_THREADS=1 [s] | ratio |")
    print("|---|---:|---:|---:|")
    ok = True
    for name in commands:
        free = statistics.median(times[name][False])
        one = statistics.median(times[name][True])
        ratio = free / one
        ok &= ratio <= RATIO_TARGET
        print(f"| `{name}` | {free:.2f} | {one:.2f} | {ratio:.2f} |")
    print(f"target: ratio <= {RATIO_TARGET:g}: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
