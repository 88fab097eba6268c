"""The native wheelset FMU alone in third-party hosts, against fmpy's Co-Simulation of
the same FMU with the same constant forces and speed:

- OMSimulator (OpenModelica's FMI/SSP host; prebuilt at ``../shared/tools/omsimulator/``,
  see that folder's README), driven by a Lua script: Co-Simulation (its fixed-step
  master) and Model Exchange (its CVode); the FMI 3.0 FMU in Co-Simulation;
- ecos (ecospy, from the test extras; its engine needs the Debian package libtbb12):
  Co-Simulation, FMI 2.0 and FMI 3.0.

The SSP packages in these hosts: tests/test_closed_loop.py, tests/test_hunting_cosim.py.
Without a host its tests skip, naming it (``WHEELSET_REQUIRE_HOSTS``: they fail,
tests/third_party.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import SYSTEM_RUNNER, reduced_for_fmu, run_scenario  # noqa: F401
from native_helpers import native_build, native_fmu  # noqa: F401
from third_party import require_ecos, run_omsimulator

#: Communication step [s] and length of the runs [s].
H, STOP = 1e-4, 0.01
INPUTS = {"omega": -300.0, "F_left_wheel_z": -2.0e4, "F_right_wheel_y": 5.0e3,
          "F_left_wheel_x": 1.0e3}


def lua_script(fmu: Path, result: Path, kind: str) -> str:
    """OMSimulator's Lua script: the FMU alone, Co-Simulation in a weakly coupled
    (master) system or Model Exchange in a strongly coupled one with CVode at a
    relative tolerance of 1e-8; the inputs set before initialization and held."""
    path = "m.root.ws" if kind == "cs" else "m.root.sc.ws"
    lines = ['oms_newModel("m")', 'oms_addSystem("m.root", oms_system_wc)']
    if kind == "me":
        lines += ['oms_addSystem("m.root.sc", oms_system_sc)']
    lines += [f'oms_addSubModel("{path}", "{fmu}")', f'oms_setResultFile("m", "{result}")',
              f'oms_setStopTime("m", {STOP!r})', f'oms_setFixedStepSize("m.root", {H!r})']
    if kind == "me":
        lines += ['oms_setSolver("m.root.sc", oms_solver_sc_cvode)',
                  f'oms_setVariableStepSize("m.root.sc", 1e-9, 1e-12, {H!r})',
                  'oms_setTolerance("m.root.sc", 1e-8)']
    lines += ['oms_instantiate("m")']
    lines += [f'oms_setReal("{path}.{name}", {value!r})' for name, value in INPUTS.items()]
    lines += ['oms_initialize("m")', 'oms_simulate("m")', 'oms_terminate("m")',
              'oms_delete("m")']
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def fmpy_run(native_fmu, tmp_path_factory):  # noqa: F811
    """fmpy's Co-Simulation of the FMU: the same inputs, a point every step."""
    return run_scenario(dict(scenario="simulate", fmu=str(native_fmu), stop_time=STOP,
                             output_interval=H, start_values=INPUTS),
                        tmp_path_factory.mktemp("omsimulator_fmpy"))


@pytest.mark.parametrize("kind, version, tolerance",
                         [("cs", 2, 1e-10), ("me", 2, 1e-6), ("cs", 3, 1e-10)],
                         ids=["cs-fmi2", "me-fmi2", "cs-fmi3"])
def test_omsimulator_runs_the_fmu_as_fmpy_does(request, reduced_for_fmu,  # noqa: F811
                                               fmpy_run, tmp_path, kind, version, tolerance):
    """Every output of OMSimulator's run against fmpy's Co-Simulation of the FMI 2.0 FMU,
    relative to its peak.  Co-Simulation (the FMI 2.0 and the FMI 3.0 FMU): the same
    model's steps at the same step (its speed table, within 1e-12 of the exact step),
    written with 12 significant digits: measured 4.7e-12 and 4.9e-12, limit 1e-10.  Model
    Exchange: CVode at rtol 1e-8 on the FMU's derivatives against the exact steps:
    measured 5e-8 (the forces switched on at t = 0 excite the stiff static-correction
    modes, which the error control resolves only to its tolerance), limit 1e-6.
    OMSimulator 3.0 imports FMI 3.0 FMUs in Co-Simulation only (a strongly coupled system
    refuses them: "Unsupported FMI version: 3")."""
    fmu = request.getfixturevalue("native_fmu" if version == 2 else "native_fmi3")
    script = tmp_path / f"{kind}.lua"
    result = tmp_path / f"{kind}.csv"
    script.write_text(lua_script(fmu, result, kind))
    prefix = "m.root.ws." if kind == "cs" else "m.root.sc.ws."
    run = run_omsimulator([str(script)], tmp_path, result, prefix)
    n = round(STOP / H) + 1
    assert len(run.time) == n and run.time[-1] == pytest.approx(STOP, rel=1e-9)
    np.testing.assert_allclose(run.time, fmpy_run["time"], rtol=0, atol=1e-12)
    worst = 0.0
    for name in reduced_for_fmu.output_names:
        reference = fmpy_run[name]
        peak = np.abs(reference).max()
        if peak == 0.0:
            assert np.abs(run[name]).max() <= 1e-300, name
            continue
        worst = max(worst, np.abs(run[name] - reference).max() / peak)
    print(f"\nOMSimulator {kind}: largest difference from fmpy {worst:.1e} of the peak")
    assert worst < tolerance
    # the inputs reached the FMU: the left wheel's vertical force moved it
    assert np.abs(run["d_left_wheel_z"]).max() > 1e-6


def test_ecos_runs_the_fmu_as_fmpy_does(versioned_fmu, reduced_for_fmu,  # noqa: F811
                                       fmpy_run, tmp_path):
    """ecos steps the FMU alone (its inputs set after initialization, before the first
    step), the FMI 2.0 and the FMI 3.0 FMU, exactly as fmpy steps the FMI 2.0 FMU: the
    same model's steps at the same step size, so every output equals fmpy's to 1e-12 of
    its peak (one step's round-off of the speed table; measured: equal for both)."""
    require_ecos()
    names = [f"wheelset.{n}" for n in reduced_for_fmu.output_names]
    job = dict(scenario="ecos", fmu=str(versioned_fmu), step=H, steps=round(STOP / H),
               inputs=INPUTS, names=names)
    result = run_scenario(job, tmp_path, timeout=600.0, runner=SYSTEM_RUNNER)
    time, values = result["time"], result["values"]
    np.testing.assert_allclose(time, fmpy_run["time"], rtol=0, atol=1e-12)
    worst = 0.0
    for j, name in enumerate(reduced_for_fmu.output_names):
        peak = np.abs(fmpy_run[name]).max()
        if peak > 0:
            worst = max(worst, np.abs(values[:, j] - fmpy_run[name]).max() / peak)
    print(f"\necos: largest difference from fmpy {worst:.1e} of the peak")
    assert worst < 1e-12
    assert np.abs(values[:, names.index("wheelset.d_left_wheel_z")]).max() > 1e-6
