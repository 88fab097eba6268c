"""Closed-loop scenarios run in a fresh process (pythonfmu FMUs): the test sends a job
file, the runner writes the result arrays and ends with ``os._exit``.

Jobs: ``component`` (one component FMU alone in ``fmpy.simulate_fmu`` with constant
inputs), ``libcosim`` and ``fmpy`` (the SSP package by each master), ``ecos`` (the
package or one FMU in ecos's engine).  A run's system is
the description file with the job's overrides: ``omega``, ``step``, ``stop_time``,
``cut`` and,
with ``"pulse": true``, the pulse test of :mod:`wheelset.vehicle.coupling_study`.
"""

import dataclasses
import json
import shutil
import sys

import numpy as np


def description(job):
    from wheelset.vehicle import coupling_study, system

    desc = system.load_description(job["description"])
    overrides = ("omega", "step", "stop_time", "cut")
    desc = dataclasses.replace(desc, **{k: job[k] for k in overrides if k in job})
    if job.get("pulse"):
        stop = desc.stop_time
        desc = dataclasses.replace(coupling_study.pulse_test(desc), stop_time=stop)
    return desc


def component(job):
    from fmpy import simulate_fmu

    inputs = job["inputs"]
    signal = np.array([(0.0, *inputs.values()), (job["stop_time"], *inputs.values())],
                      dtype=[("time", float)] + [(n, float) for n in inputs])
    result = simulate_fmu(job["fmu"], stop_time=job["stop_time"],
                          output_interval=job["step"], start_values=job["parameters"],
                          input=signal, output=job["outputs"])
    return {"time": result["time"], **{n: result[n] for n in job["outputs"]}}


def run(job, master):
    from wheelset.vehicle import system

    desc = description(job)
    history = (system.run_libcosim if master == "libcosim" else system.run_fmpy)(
        job["ssp"], desc)
    return {"time": history.time, "values": history.values,
            "names": np.array(history.names)}


def ecos(job):
    """The SSP package ``job["ssp"]`` (its parameter set ``job["parameter_set"]``
    applied), or the FMU ``job["fmu"]`` alone as instance ``wheelset`` with the constant
    ``job["inputs"]``, in ecos's engine (ecospy): ``job["steps"]`` steps of
    ``job["step"]``, the variables ``job["names"]`` (``element.variable``) read at the
    start and after each step."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    if "ssp" in job:
        sim = EcosSimulation(ssp_path=job["ssp"], step_size=job["step"])
    else:
        structure = EcosSimulationStructure()
        structure.add_model("wheelset", job["fmu"])
        sim = EcosSimulation(structure=structure, step_size=job["step"])
    sim.init(parameter_set=job.get("parameter_set"))
    for name, value in job.get("inputs", {}).items():
        sim.set_real(f"wheelset::{name}", value)
    identifiers = [name.replace(".", "::", 1) for name in job["names"]]
    times, rows = [sim.get_time()], [[sim.get_real(i) for i in identifiers]]
    for _ in range(job["steps"]):
        sim.step()
        times.append(sim.get_time())
        rows.append([sim.get_real(i) for i in identifiers])
    sim.terminate()
    sim.free()
    return {"time": np.array(times), "values": np.array(rows),
            "names": np.array(job["names"])}


SCENARIOS = dict(component=component, libcosim=lambda job: run(job, "libcosim"),
                 fmpy=lambda job: run(job, "fmpy"), ecos=ecos)


def main(job_file, result_file):
    with open(job_file) as handle:
        job = json.load(handle)
    result = SCENARIOS[job["scenario"]](job)
    tmp = result_file + ".tmp.npz"
    np.savez(tmp, **result)
    shutil.move(tmp, result_file)
    return 0


if __name__ == "__main__":
    from wheelset.commandline import run_then_exit

    run_then_exit(lambda: main(*sys.argv[1:3]))
