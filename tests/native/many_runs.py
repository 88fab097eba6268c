"""``python many_runs.py FMU_FOLDER N``: N runs of fmpy.simulate_fmu on the (unzipped)
native FMU in this one process, which then ends normally: a clean exit returns 0.  The
runs' speeds go up to 7 (N - 1) rad/s: for N = 200 inside the default model's admitted
|omega| <= 1400 rad/s.

Each run loads the binary, instantiates, simulates, frees and unloads it; the model
description is read (and validated) once, which is not what these runs test."""

import sys

import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu


def main(folder: str, count: int) -> None:
    problems = validate_fmu(folder)
    if problems:
        raise SystemExit(f"{folder}: {problems}")
    description = read_model_description(folder)
    last = None
    for k in range(count):
        result = simulate_fmu(folder, validate=False, model_description=description,
                              stop_time=2e-3, output_interval=1e-4,
                              start_values={"omega": 7.0 * k, "F_left_wheel_z": -1e4})
        last = result["d_left_wheel_z"][-1]
        if not np.isfinite(last) or len(result) != 21:
            raise SystemExit(f"run {k}: bad result")
    print(f"{count} simulations, last d_left_wheel_z = {last:.6e} m")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
