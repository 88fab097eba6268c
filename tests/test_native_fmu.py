"""The native FMU (generated C, no Python at run time): its model description, its
generated header, its binaries, and its behaviour in fmpy (Co-Simulation and Model
Exchange), libcosimpy and a C host, against the pythonfmu FMU and against exact steps
computed here with scipy.  FMU runs from Python happen in a subprocess
(:mod:`fmu_runner`), as for the pythonfmu FMU."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from fmu_helpers import (ROOT, build_variant, constant_input, exact_outputs, fmpy_command,
                         relative, run_scenario)
from native_helpers import (c_compiler, derivatives_command, description, exports_exactly,
                            guid_of, linux_library, valgrind_clean)

from wheelset.reduction import statespace

H = 1e-4
HERE = Path(__file__).parent
FORCE = {"F_left_wheel_z": -2e4, "F_right_wheel_y": 5e3, "F_left_wheel_x": 1e3}


def outputs_of(result, reduced, prefix=""):
    return np.column_stack([result[prefix + n] for n in reduced.output_names])


def driven(reduced, steps, speed):
    """An input signal on the step grid: ``speed(t)``, a sine on every force."""
    t = np.arange(steps + 1) * H
    signal = {"time": t.tolist(), "omega": speed(t).tolist()}
    for j, name in enumerate(reduced.input_names):
        signal[name] = (1e4 * (1 - 0.1 * j) * np.sin(2 * np.pi * (30 + 17 * j) * t)).tolist()
    forces = np.column_stack([signal[n] for n in reduced.input_names])
    return signal, np.asarray(signal["omega"])[:-1], forces[:-1]


# --------------------------------------------------------------------------- the build

def test_native_fmu_validates_cleanly(native_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(native_fmu)) == []


def test_model_description_has_the_pythonfmu_fmus_interface(native_fmu, built_fmu):
    native, python = description(native_fmu), description(built_fmu)
    by_name = {sv.get("name"): sv for sv in native.find("ModelVariables")}
    python_vars = list(python.find("ModelVariables"))
    for sv in python_vars:
        mine = by_name[sv.get("name")]
        for key in ("valueReference", "causality", "variability", "description"):
            assert mine.get(key) == sv.get(key), (sv.get("name"), key)
        assert mine.find("Real").attrib == sv.find("Real").attrib, sv.get("name")
    extra = [sv.get("name") for sv in native.find("ModelVariables")][len(python_vars):]
    n = len(extra) // 2
    assert extra == [f"x[{i}]" for i in range(1, n + 1)] + [f"der(x[{i}])"
                                                          for i in range(1, n + 1)]
    for tag in ("UnitDefinitions", "DefaultExperiment", "LogCategories"):
        assert ET.tostring(native.find(tag)) == ET.tostring(python.find(tag)), tag
    # the outputs' dependencies on inputs are the pythonfmu FMU's; on states, C's columns
    inputs = {sv.get("name"): i + 1 for i, sv in enumerate(python_vars)
              if sv.get("causality") == "input"}
    mine = {u.get("index"): u.get("dependencies").split()
            for u in native.find("ModelStructure/Outputs")}
    for unknown in python.find("ModelStructure/Outputs"):
        theirs = unknown.get("dependencies").split()
        assert [d for d in mine[unknown.get("index")] if int(d) in inputs.values()] == theirs
    assert len(native.find("ModelStructure/Derivatives")) == n


def test_both_interfaces_need_no_execution_tool_and_list_their_sources(native_fmu):
    root = description(native_fmu)
    with zipfile.ZipFile(native_fmu) as z:
        names = set(z.namelist())
    for tag in ("ModelExchange", "CoSimulation"):
        kind = root.find(tag)
        assert kind.get("needsExecutionTool") == "false"
        assert kind.get("modelIdentifier") == "WheelsetRu1sh"
        files = [f.get("name") for f in kind.find("SourceFiles")]
        assert files and all(f"sources/{f}" in names for f in files)
    for binary in ("linux64/WheelsetRu1sh.so", "win64/WheelsetRu1sh.dll",
                   "darwin64/WheelsetRu1sh.dylib"):
        assert f"binaries/{binary}" in names
    assert not any(name.endswith(".py") for name in names)


def _header_arrays(text):
    """``{name: values}`` of every ``static const double`` array of the header."""
    arrays = {}
    for name, body in re.findall(r"static const double (\w+)\[\d+\] = \{(.*?)\};", text, re.S):
        arrays[name] = np.array([float.fromhex(v) for v in body.replace("\n", "").split(",")])
    return arrays


def test_generated_header_round_trips_every_double(native_fmu, native_build,
                                                   reduced_for_fmu):  # noqa: F811
    with zipfile.ZipFile(native_fmu) as z:
        arrays = _header_arrays(z.read("sources/model_data.h").decode())
    r = reduced_for_fmu
    for name in ("A0", "A1", "B", "C", "D"):
        np.testing.assert_array_equal(arrays[name], getattr(r, name).ravel(), err_msg=name)
    table = native_build[1].table.coefficients
    np.testing.assert_array_equal(arrays["TABLE_COEFFICIENTS"],
                                  np.transpose(table, (0, 2, 1)).ravel())


def test_the_shipped_sources_compile_without_a_warning(native_dir, tmp_path):
    """sources/ as a user compiles them: C99, -Wall -Wextra -pedantic, no warning."""
    sources = native_dir / "sources"
    done = subprocess.run(c_compiler() + ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic",
                                          "-shared", "-fPIC", "-o", str(tmp_path / "lib.so"),
                                          *sorted(str(p) for p in sources.glob("*.c")), "-lm"],
                          capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr


FMI2_FUNCTIONS_HEADER = "fmi2Functions.h"


def fmi2_functions(native_dir):
    """Every FMI 2.0 function name, from the standard's header shipped in the FMU."""
    text = (native_dir / "sources" / FMI2_FUNCTIONS_HEADER).read_text()
    names = re.findall(r"#define (fmi2\w+)\s+fmi2FullName\(", text)
    assert len(names) == 44
    return set(names)


@pytest.mark.parametrize("binary", ["win64/WheelsetRu1sh.dll",
                                    "darwin64/WheelsetRu1sh.dylib",
                                    "linux64/WheelsetRu1sh.so"],
                         ids=["windows", "macos", "linux"])
def test_every_binary_exports_every_fmi2_function(native_dir, binary):
    exports_exactly(native_dir / "binaries" / binary, fmi2_functions(native_dir), "fmi2")


def test_linux_binary_needs_only_libc_and_libm_of_glibc_2_17(native_dir):
    import lief

    parsed = lief.parse(str(native_dir / "binaries" / "linux64" / "WheelsetRu1sh.so"))
    assert set(parsed.libraries) <= {"libc.so.6", "libm.so.6"}
    versions = {s.symbol_version.symbol_version_auxiliary.name
                for s in parsed.imported_symbols
                if s.symbol_version and s.symbol_version.has_auxiliary_version}
    numbers = [tuple(int(p) for p in v.split("_")[1].split(".")) for v in versions]
    assert numbers and max(numbers) <= (2, 17), versions


# --------------------------------------------------------------------------- fmpy

@pytest.mark.parametrize("case", ["constant", "run-up"])
def test_native_equals_pythonfmu_and_exact_steps(native_fmu, built_fmu, reduced_for_fmu,
                                                 tmp_path, case):  # noqa: F811
    steps, top = 400, reduced_for_fmu.speed_max
    speed = ((lambda t: np.full_like(t, 300.0)) if case == "constant"
             else (lambda t: top * t / (steps * H)))
    signal, speeds, forces = driven(reduced_for_fmu, steps, speed)
    results = {}
    for name, fmu in (("native", native_fmu), ("pythonfmu", built_fmu)):
        job = dict(scenario="simulate", fmu=str(fmu), stop_time=steps * H, output_interval=H,
                   input=signal)
        results[name] = outputs_of(run_scenario(job, tmp_path), reduced_for_fmu)[1:]
    reference = exact_outputs(reduced_for_fmu, speeds, forces)
    # Here and below: speed tables within 1e-12 of the exact step (2.1e-13 for this
    # model), 400 steps: the Python table stepper is 3.5e-12 (constant) and 2.6e-11
    # (run-up) from the exact steps (measured).
    assert relative(results["native"], results["pythonfmu"]).max() < 1e-10
    assert relative(results["native"], reference).max() < 1e-10
    assert np.abs(reference).max() > 0


#: fmpy's CVode takes at most 500 steps per output interval, and the forces switched on
#: at t = 0 excite the static-correction pseudo-modes (real eigenvalues to 7e5 1/s) that
#: its error control resolves with steps of about 1e-7 s until they have died out:
#: output every 10 us.
CVODE_JOB = dict(scenario="simulate_me", rtol=1e-7, stop_time=0.02, output_interval=1e-5,
                 start_values={"omega": 300.0, **FORCE})


@pytest.fixture(scope="module")
def fmi2_cvode_outputs(native_fmu, reduced_for_fmu, tmp_path_factory):  # noqa: F811
    """The FMI 2.0 FMU's outputs under :data:`CVODE_JOB` (for the Model Exchange test
    and the comparison of the FMI versions)."""
    return outputs_of(run_scenario(dict(CVODE_JOB, fmu=str(native_fmu)),
                                   tmp_path_factory.mktemp("cvode")), reduced_for_fmu)


def test_model_exchange_with_cvode_agrees_with_co_simulation(native_fmu, reduced_for_fmu,
                                                             fmi2_cvode_outputs,
                                                             tmp_path):  # noqa: F811
    # At rtol 1e-7 the agreement is 3e-7 (1e-6 at 3e-7).
    cs = run_scenario(dict(CVODE_JOB, fmu=str(native_fmu), scenario="simulate"), tmp_path)
    assert relative(fmi2_cvode_outputs, outputs_of(cs, reduced_for_fmu)).max() < 1e-6


# ------------------------------------------------------------ directional derivatives

def _jacobian_point(reduced, speed):
    """A state (1e-6 m scale, alternating signs), forces and a speed to linearise at."""
    n = reduced.n_states
    x = 1e-6 * np.arange(1, n + 1) / n * np.where(np.arange(n) % 2, -1.0, 1.0)
    values = {"omega": speed, **FORCE, **{f"x[{i + 1}]": float(v) for i, v in enumerate(x)}}
    return x, values


@pytest.mark.parametrize("version, speed", [(2, -450.0), (2, 0.0), (2, 450.0), (3, -450.0)],
                         ids=["fmi2-negative", "fmi2-zero", "fmi2-positive", "fmi3-negative"])
def test_directional_derivatives_are_the_state_space_matrices(request, reduced_for_fmu,
                                                              tmp_path, version,
                                                              speed):  # noqa: F811
    """``fmi2GetDirectionalDerivative`` column by column, at a negative, zero and positive
    speed (and ``fmi3GetDirectionalDerivative`` of the FMI 3.0 FMU at a negative one):
    the derivatives' Jacobian is ``[A(omega) | B | A1 x]`` and the outputs'
    ``[C | D | 0]``, from the reduced model in numpy; and it equals central differences
    of the FMU's own derivatives and outputs to 1e-7."""
    r = reduced_for_fmu
    fmu = request.getfixturevalue("native_fmu" if version == 2 else "native_fmi3")
    flag = "providesDirectionalDerivative" + ("s" if version == 3 else "")
    assert description(fmu).find("ModelExchange").get(flag) == "true"
    assert description(fmu).find("CoSimulation").get(flag) == "true"
    x, values = _jacobian_point(r, speed)
    seed = np.linspace(-1.0, 1.0, r.n_states + r.n_inputs + 1).tolist()
    got = run_scenario(dict(scenario="jacobian", fmu=str(fmu), values=values,
                            seed=seed, relative_step=1e-3,
                            absolute_step=dict(state=1e-9, input=1.0, omega=1.0)), tmp_path)
    n, m = r.n_states, r.n_inputs
    knowns = list(got["knowns"])
    assert knowns == [f"x[{i}]" for i in range(1, n + 1)] + ["omega", *r.input_names]
    columns = np.r_[np.arange(n), n + 1 + np.arange(m), n]  # states, forces, omega
    exact = got["exact"][:, columns]
    expected = np.block([[r.A(speed), r.B, (r.A1 @ x)[:, None]],
                         [r.C, r.D, np.zeros((r.C.shape[0], 1))]])
    # The entries are the model's doubles; A0 + omega A1 and the speed column (a sum of n
    # products) carry the round-off of those operations: 1e-13 of each row's largest
    # (measured: 2e-25; a row that is zero must be zero).
    scale = np.abs(expected).max(axis=1, keepdims=True)
    assert np.all(np.abs(exact - expected) <= 1e-13 * scale + 1e-300)
    # The model is linear in x, u and omega: central differences have no truncation
    # error, only the round-off of a difference of derivatives (|A x| eps / step), far
    # below 1e-7 of each row's largest entry (measured: 2.5e-10).
    differences = got["differences"][:, columns]
    assert np.all(np.abs(differences - expected) <= 1e-7 * scale)
    # Several knowns at once: the seed's combination of the columns.
    combined = got["exact"] @ np.array(seed)
    np.testing.assert_allclose(got["combined"], combined, rtol=0,
                               atol=1e-12 * np.abs(got["exact"]).max() * len(seed))
    assert str(got["refused"]).startswith("refused")
    assert any("expected an output or a state derivative" in line for line in got["log"])


def test_an_implicit_integrator_takes_steps_forward_euler_cannot(native_fmu, reduced_for_fmu,
                                                                tmp_path):  # noqa: F811
    """A Model Exchange host with backward Euler (one Newton step on the FMU's derivatives
    with its Jacobian from ``fmi2GetDirectionalDerivative``), at 50 times forward Euler's
    stable step: it follows backward Euler on the reduced model, where forward Euler at
    that step grows without bound."""
    from wheelset.fmu import euler_limit

    r = reduced_for_fmu
    speed = -350.0
    h = 50 * euler_limit(r).step
    steps = 200
    got = run_scenario(dict(scenario="implicit_euler", fmu=str(native_fmu),
                            values={"omega": speed, **FORCE}, h=h, steps=steps), tmp_path)
    u = np.array([FORCE.get(name, 0.0) for name in r.input_names])
    A = r.A(speed)
    step = np.eye(r.n_states) - h * A
    x, rows = np.zeros(r.n_states), []
    for _ in range(steps):
        x = np.linalg.solve(step, x + h * r.B @ u)
        rows.append(x)
    expected = np.array(rows)
    # Each step is one backward-stable solve with I - h A, here and in the host (the
    # host's Jacobian equals A to round-off, see the test above).  As a matrix I - h A is
    # ill-conditioned (4e11: the stiff static-correction pseudo-modes, h |lambda| >> 1),
    # but those directions are contracted by every step, so round-off does not grow:
    # measured 1.3e-11 of the displacements' peak and 2.4e-12 of the rates', in 200
    # steps; 1e-9 of each block's peak leaves room for any LAPACK.
    k = r.n_states // 2
    for block in (slice(0, k), slice(k, None)):
        peak = np.abs(expected[:, block]).max()
        assert peak > 0
        np.testing.assert_allclose(got["states"][:, block], expected[:, block], rtol=0,
                                   atol=1e-9 * peak)
    # Forward Euler at this step: amplification beyond 1 for some mode.
    assert np.abs(1 + h * np.linalg.eigvals(A)).max() > 1.5


def test_state_restore_gives_the_identical_trajectory_and_reset_restarts(versioned_fmu,
                                                                         tmp_path):
    """Get, set, serialize and deserialize the FMU state (FMI 2.0 and 3.0): the identical
    trajectory; reset: the first trajectory again."""
    job = dict(scenario="state", fmu=str(versioned_fmu), h=H, steps=100,
               inputs={"omega": 500.0, **FORCE})
    r = run_scenario(job, tmp_path)
    np.testing.assert_array_equal(r["restored"], r["reference"])
    np.testing.assert_array_equal(r["deserialized"], r["reference"])
    np.testing.assert_array_equal(r["after_reset"], r["first"])
    assert np.abs(r["first"]).max() > 0


def test_instances_do_not_share_state(versioned_fmu, tmp_path):
    job = dict(scenario="instances", fmu=str(versioned_fmu), h=H, steps=100,
               inputs_a={"omega": 200.0, "F_left_wheel_z": -1e4},
               inputs_b={"omega": 650.0, "F_right_wheel_y": 3e3})
    r = run_scenario(job, tmp_path)
    np.testing.assert_array_equal(r["together_a"], r["alone_a"])
    assert np.abs(r["together_b"] - r["together_a"]).max() > 0


def test_variable_step_sizes_are_exact(native_fmu, reduced_for_fmu, tmp_path):  # noqa: F811
    """Step sizes other than the default make the C runtime fit and check its own
    tables, with its own matrix exponential."""
    sizes = [H, 2 * H, 0.5 * H, 0.5 * H, 3 * H, H] * 5
    inputs = {"omega": 400.0, **FORCE}
    r = run_scenario(dict(scenario="variable_step", fmu=str(native_fmu), sizes=sizes,
                          h=0.5 * H, inputs=inputs), tmp_path)
    u = np.array([inputs.get(n, 0.0) for n in reduced_for_fmu.input_names])
    n, m = reduced_for_fmu.n_states, reduced_for_fmu.n_inputs
    x = np.zeros(n)
    for h in sizes:
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = reduced_for_fmu.A(400.0) * h, reduced_for_fmu.B * h
        e = sla.expm(big)
        x = e[:n, :n] @ x + e[:n, n:] @ u
    expected = reduced_for_fmu.C @ x + reduced_for_fmu.D @ u
    scale = np.abs(expected).max()
    # Each size its own table or exponential, within 1e-12 of exact: 30 steps, 3e-11.
    np.testing.assert_allclose(r["varying_end"], expected, atol=1e-10 * scale)


def test_changing_a_damping_parameter_re_derives_the_damping(native_fmu, reduced_for_fmu,
                                                             tmp_path):  # noqa: F811
    steps = 200
    b = 2 * reduced_for_fmu.damping_stiffness_coefficient
    signal, speeds, forces = driven(reduced_for_fmu, steps, lambda t: 150.0 + 2e4 * t)
    job = dict(scenario="simulate", fmu=str(native_fmu), stop_time=steps * H,
               output_interval=H, input=signal, start_values={"damping_stiffness_coefficient": b})
    got = outputs_of(run_scenario(job, tmp_path), reduced_for_fmu)[1:]
    changed = reduced_for_fmu.with_damping(reduced_for_fmu.damping_mass_coefficient, b)
    # The re-derived model's tables, 200 steps (see the first fmpy test).
    assert relative(got, exact_outputs(changed, speeds, forces)).max() < 1e-10
    # Doubling b changes the response far beyond the tables' error.
    assert relative(got, exact_outputs(reduced_for_fmu, speeds, forces)).max() > 1e-3


def test_speed_warnings_once_per_excursion(native_fmu, reduced_for_fmu, tmp_path):  # noqa: F811
    top, end = reduced_for_fmu.speed_max, 0.05
    signal = {"time": [0.0, 0.01, 0.01, 0.02, 0.02, 0.03, 0.03, end],
              "omega": [100.0, 100.0, 1.1 * top, 1.1 * top, 100.0, 100.0, 1.2 * top,
                        1.2 * top]}
    job = dict(scenario="simulate", fmu=str(native_fmu), stop_time=end, output_interval=1e-3,
               input=signal)
    log = run_scenario(job, tmp_path)["log"]
    over = [m for m in log if "above the model's speed range" in m]
    unstable = [m for m in log if "unstable" in m]
    assert len(over) == 2 and all(m.startswith("1|") for m in over)  # fmi2Warning
    assert len(unstable) == 2
    assert f"{reduced_for_fmu.stability_threshold:g}" in unstable[0]


BAD = [({"F_left_wheel_z": float("nan")}, "F_left_wheel_z", "not a finite number"),
       ({"omega": float("inf")}, "omega", "not a finite number"),
       ({"damping_stiffness_coefficient": float("nan")}, "damping_stiffness_coefficient",
        "not a finite number"),
       ({"damping_mass_coefficient": -1.0}, "damping_mass_coefficient", "non-negative")]
BAD_IDS = ["nan-force", "inf-speed", "nan-parameter", "negative-damping"]


@pytest.mark.parametrize("bad, name, text", BAD, ids=BAD_IDS)
def test_bad_value_is_an_error_naming_it_and_changes_nothing(native_fmu, tmp_path, bad,
                                                              name, text):
    states = ["x[1]", "x[41]", "x[80]"]
    job = dict(scenario="set_status", fmu=str(native_fmu), h=H, bad=bad, states=states,
               inputs={"omega": 100.0, "F_left_wheel_z": -1e4})
    r = run_scenario(job, tmp_path)
    assert r["status"].startswith("refused")
    np.testing.assert_array_equal(r["after"], r["before"])
    assert np.abs(r["before"]).max() > 0
    errors = [m for m in r["log"] if m.startswith("3|")]
    assert any(name in m and text in m for m in errors), errors
    assert np.all(np.isfinite(r["next"]))  # the instance goes on with good values


@pytest.mark.parametrize("bad, name, text", BAD[:2], ids=BAD_IDS[:2])
def test_fmpy_fails_loudly_on_a_bad_input(native_fmu, tmp_path, bad, name, text):
    (key, value), = bad.items()
    signal = {"time": [0.0, 0.005, 0.005, 0.01], key: [1.0, 1.0, value, value]}
    job = dict(scenario="simulate", fmu=str(native_fmu), stop_time=0.01, output_interval=H,
               input=signal, expect_error=True)
    r = run_scenario(job, tmp_path)
    assert "error" in r, "fmpy returned a result for a run with a NaN/inf input"
    assert any(m.startswith("3|") and name in m and text in m for m in r["log"])


def test_time_domain_validation_meets_every_target(native_fmu, reduced_for_fmu,
                                                   tmp_path):  # noqa: F811
    path = statespace.save(reduced_for_fmu, tmp_path / "reduced.npz")
    r = run_scenario(dict(scenario="validate", fmu=str(native_fmu), reduced=str(path),
                          model=str(ROOT / "models" / "ru1sh_wheelset.toml")), tmp_path)
    assert bool(r["passed"]), r["table"]
    assert len(r["speeds"]) == 4


def test_libcosim_runs_two_instances(native_fmu, reduced_for_fmu, tmp_path):  # noqa: F811
    steps = 200
    starts = {"front": {"omega": 300.0, "F_left_wheel_z": -2e4, "F_left_wheel_x": 1e3,
                        "F_left_wheel_y": 2e3},
              "rear": {"omega": 600.0, "F_right_wheel_x": -2e3, "F_right_wheel_y": 5e3,
                       "F_right_wheel_z": 1e4}}
    cosim = run_scenario(dict(scenario="libcosim", fmu=str(native_fmu), h=H, steps=steps,
                              start_values=starts, outputs=list(reduced_for_fmu.output_names)),
                         tmp_path)
    for name, values in starts.items():
        u = np.array([values.get(n, 0.0) for n in reduced_for_fmu.input_names])
        expected = exact_outputs(reduced_for_fmu, [values["omega"]] * steps, [u] * steps)
        # Table steps, 200 of them (see the first fmpy test).
        assert relative(cosim[name], expected).max() < 1e-10, name


def test_two_different_native_wheelset_fmus_in_one_process(native_fmu, reduced_for_fmu,
                                                           tmp_path):  # noqa: F811
    other = replace(reduced_for_fmu.with_damping(0.0, 4e-4), stability_threshold=float("nan"),
                    metadata={**reduced_for_fmu.metadata, "model_name": "other"})
    other_fmu = build_variant(other, tmp_path / "other.fmu", backend="native")
    steps = 100
    job = dict(scenario="two_models", fmus={"a": str(native_fmu), "b": str(other_fmu)},
               stop_time=steps * H, output_interval=H,
               input=constant_input(steps * H, omega=300.0, **FORCE))
    r = run_scenario(job, tmp_path)
    u = np.array([FORCE.get(n, 0.0) for n in reduced_for_fmu.input_names])
    for key, model in (("a", reduced_for_fmu), ("b", other)):
        expected = exact_outputs(model, [300.0] * steps, [u] * steps)
        # Each model's table steps, 100 of them (see the first fmpy test).
        assert relative(outputs_of(r, model, f"{key}:")[1:], expected).max() < 1e-10, key


def test_many_simulations_in_one_process_then_a_normal_exit(native_dir):
    """200 runs of fmpy.simulate_fmu in one process, which then exits normally (no
    os._exit): exit status 0, in each of 5 processes."""
    script = HERE / "native" / "many_runs.py"
    for run in range(5):
        done = subprocess.run([sys.executable, str(script), str(native_dir), "200"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (run, done.returncode, done.stderr[-2000:])
        assert "200 simulations" in done.stdout


# --------------------------------------------------------------------------- C host

def test_c_host_loads_two_instances_steps_restores_and_frees(c_host, native_dir):
    library = native_dir / "binaries" / "linux64" / "WheelsetRu1sh.so"
    done = subprocess.run([str(c_host), str(library), guid_of(native_dir), "check"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "all checks passed" in done.stdout


@pytest.fixture(scope="session")
def windows_host(native_dir, tmp_path_factory):
    """``(command prefix, environment)``: tests/native/host.c cross-compiled for win64 by
    the ziglang package's zig cc (the toolchain that builds the FMU's win64 binary), run
    under Wine with a prefix of its own."""
    from third_party import require_wine

    from wheelset.fmu.native.build import compiler

    wine = require_wine()
    folder = tmp_path_factory.mktemp("windows_host")
    out = folder / "host.exe"
    done = subprocess.run(compiler() + ["-target", "x86_64-windows-gnu", "-std=c99", "-O2",
                                        "-Wall", "-Wextra", "-I", str(native_dir / "sources"),
                                        "-o", str(out), str(HERE / "native" / "host.c")],
                          capture_output=True, text=True)
    assert done.returncode == 0 and "warning" not in done.stderr, done.stderr
    env = dict(os.environ, WINEDEBUG="-all", WINEPREFIX=str(folder / "wine"))
    return [str(wine), str(out)], env


def test_windows_binary_runs_under_wine_and_equals_linux(c_host, windows_host, native_dir):
    """The FMU's win64 DLL, loaded by a Windows host under Wine: the host's checks (two
    instances, state get/set/serialize, refused values, reset) pass, and its outputs at
    constant speed and over a run-up equal those of the Linux binary to 1e-12 of each
    output's peak.  The two binaries are one C source compiled for two ABIs, the sums in
    the same order: they differ by the C libraries' rounding of exp and sin (an ulp),
    measured 2.6e-16 of the largest output."""
    command, env = windows_host
    dll = native_dir / "binaries" / "win64" / "WheelsetRu1sh.dll"
    library = native_dir / "binaries" / "linux64" / "WheelsetRu1sh.so"
    guid = guid_of(native_dir)
    done = subprocess.run(command + [str(dll), guid, "check"], capture_output=True,
                          text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "all checks passed" in done.stdout
    traces = {}
    for name, run in (("windows", command + [str(dll)]), ("linux", [str(c_host), str(library)])):
        done = subprocess.run(run + [guid, "trace"], capture_output=True, text=True,
                              timeout=600, env=env)
        assert done.returncode == 0, (name, done.stderr[-3000:])
        traces[name] = np.loadtxt(done.stdout.splitlines(), ndmin=2)
    linux, windows = traces["linux"], traces["windows"]
    assert linux.shape == windows.shape and linux.shape[0] == 200
    assert np.all(np.isfinite(windows))
    peak = np.abs(linux).max(axis=0)
    # Columns nothing drives (the torsion here: 1e-23 and below) are round-off of the
    # driven ones: those are held to the largest output's round-off (1e-15 of it).
    allowed = 1e-12 * peak + 1e-15 * peak.max()
    difference = np.abs(windows - linux).max(axis=0)
    assert np.all(difference <= allowed), (difference, peak)
    assert np.abs(linux).max() > 0


@pytest.mark.parametrize("version, speed", [(2, -450.0), (2, 450.0), (3, -450.0)],
                         ids=["fmi2-negative", "fmi2-positive", "fmi3-negative"])
def test_c_host_model_exchange_derivatives_are_the_state_equation(request, reduced_for_fmu,
                                                                  version, speed):
    """``fmi2GetDerivatives`` called from C at a negative and a positive speed (and
    ``fmi3GetContinuousStateDerivatives`` from the FMI 3.0 host), for the host's state
    and forces, against ``A(omega) x + B u`` from the reduced model; and the directional
    derivatives of the derivatives along that state and those forces, the same product
    for a linear model."""
    r = reduced_for_fmu
    host, folder = ((request.getfixturevalue("c_host"), request.getfixturevalue("native_dir"))
                    if version == 2 else (request.getfixturevalue("c_host3"),
                                          request.getfixturevalue("native_fmi3_dir")))
    done = subprocess.run(derivatives_command(host, folder, speed, r.n_states),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    printed = np.array([float(line) for line in done.stdout.split()])
    found, directional = printed[:r.n_states], printed[r.n_states:]
    assert len(directional) == r.n_states
    x = 1e-6 * np.arange(1, r.n_states + 1) * np.where(np.arange(r.n_states) % 2, -1.0, 1.0)
    u = np.zeros(r.n_inputs)
    u[:6] = 1e3 * np.arange(1, 7)  # the host's six forces (value references 1 to 6)
    assert list(r.input_names[:6]) == [f"F_{w}_wheel_{a}" for w in ("left", "right")
                                       for a in "xyz"]
    expected = r.A(speed) @ x + r.B @ u
    # One matrix-vector product summed in another order: round-off of the largest term.
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(directional, expected, rtol=0,
                               atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("mode", ["check", "derivatives"])
def test_c_host_runs_clean_under_valgrind(c_host, native_dir, reduced_for_fmu,
                                          mode):  # noqa: F811
    """Both modes of the C host (Co-Simulation with states and reset; Model Exchange with
    derivatives and directional derivatives) under valgrind: no error, no leak."""
    command = ([str(c_host), str(linux_library(native_dir)), guid_of(native_dir), "check"]
               if mode == "check"
               else derivatives_command(c_host, native_dir, -450.0, reduced_for_fmu.n_states))
    valgrind_clean(command)


def test_the_build_checks_the_compiled_binarys_steps(native_fmu, native_build,
                                                     reduced_for_fmu):  # noqa: F811
    from wheelset.fmu import FmuBuildError
    from wheelset.fmu.native.build import BINARY_TOLERANCE, check_binary_steps

    assert native_build[1].binary_error <= BINARY_TOLERANCE  # the build's own check
    from wheelset.fmu import speed_limit

    other = reduced_for_fmu.with_damping(0.0, 4e-4)  # not the model the binary steps
    with pytest.raises(FmuBuildError, match="differ from the exact steps"):
        check_binary_steps(native_fmu, other, H, speed_limit(reduced_for_fmu), speeds=5)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_command_line_simulates_it(versioned_fmu, tmp_path, fmi_type):
    csv = tmp_path / "out.csv"
    # Exit 0 (a native FMU has no teardown abort) and the last row at 0.05 s.
    fmpy_command(versioned_fmu, csv, "--interface-type", fmi_type, "--stop-time", "0.05")
    assert '"d_left_wheel_z"' in csv.read_text().splitlines()[0]


@pytest.mark.parametrize("speed, unstable", [(300.0, False), (600.0, True)],
                         ids=["below-threshold", "above-threshold"])
def test_with_changed_damping_the_step_matrix_decides_the_instability_warning(
        native_fmu, tmp_path, speed, unstable):
    """Stiffness-proportional material damping alone: the threshold stays the first
    forward critical speed (453.7 rad/s) whatever b is, so doubling b keeps 600 rad/s
    unstable and 300 rad/s stable; with the damping changed the FMU cannot use the
    model file's threshold and asks the step matrix's spectral radius."""
    job = dict(scenario="simulate", fmu=str(native_fmu), stop_time=20 * H, output_interval=H,
               start_values={"omega": speed, "damping_stiffness_coefficient": 4e-4})
    log = run_scenario(job, tmp_path)["log"]
    warnings = [m for m in log if "unstable" in m and "damping parameters set" in m]
    assert len(warnings) == (1 if unstable else 0), log


@pytest.fixture(scope="session")
def c_expm(native_dir, tmp_path_factory):
    """The runtime's expm() (sources/expm.c of the FMU) compiled alone, through ctypes."""
    import ctypes

    library = tmp_path_factory.mktemp("expm") / "libexpm.so"
    subprocess.run(c_compiler() + ["-std=c99", "-O2", "-shared", "-fPIC", "-o", str(library),
                              str(native_dir / "sources" / "expm.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(library))

    class Work(ctypes.Structure):
        _fields_ = [("work", ctypes.POINTER(ctypes.c_double)),
                    ("pivot", ctypes.POINTER(ctypes.c_int))]

    doubles = ctypes.POINTER(ctypes.c_double)
    lib.expm.argtypes = [ctypes.c_int, doubles, doubles, Work]

    def expm(A):
        n = A.shape[0]
        A = np.ascontiguousarray(A, dtype=float)
        E, work = np.zeros_like(A), np.zeros(7 * n * n)
        pivot = np.zeros(n, dtype=np.int32)
        status = lib.expm(n, A.ctypes.data_as(doubles), E.ctypes.data_as(doubles),
                          Work(work.ctypes.data_as(doubles),
                               pivot.ctypes.data_as(ctypes.POINTER(ctypes.c_int))))
        assert status == 0
        return E

    return expm


@pytest.mark.parametrize("norm", [1e-3, 0.1, 0.8, 2.0, 30.0, 1e4],
                         ids=["pade3", "pade5", "pade7", "pade9", "pade13", "scaled"])
def test_c_matrix_exponential_equals_scipy(c_expm, norm):
    A = np.random.default_rng(3).standard_normal((12, 12))
    A *= norm / np.abs(A).sum(axis=0).max()
    if norm > 100:
        A -= 1.1 * norm * np.eye(12)  # a decaying system: exp stays representable
    expected = sla.expm(A)
    # Both Pade approximants of the same degree with the same scaling: a few eps of the
    # largest entry each (1e-14 is 45 eps).
    np.testing.assert_allclose(c_expm(A), expected, rtol=0, atol=1e-14 * np.abs(expected).max())


def test_c_matrix_exponential_of_the_stiff_step_matrix(c_expm, reduced_for_fmu):  # noqa: F811
    """The augmented wheelset matrix (||A h||_1 ~ 4e7, fast eigenvalues ~7e5 1/s): each
    half of a step from a random state to 1e-13 of scipy's."""
    r, n = reduced_for_fmu, reduced_for_fmu.n_states
    big = np.zeros((n + r.n_inputs, n + r.n_inputs))
    big[:n, :n], big[:n, n:] = r.A(300.0) * H, r.B * H
    z = np.random.default_rng(5).standard_normal(n + r.n_inputs) * np.repeat(
        [1e-6, 1e-3, 1e4], [n // 2, n // 2, r.n_inputs])
    got, expected = c_expm(big)[:n] @ z, sla.expm(big)[:n] @ z
    for half in (slice(0, n // 2), slice(n // 2, n)):
        assert np.abs(got[half] - expected[half]).max() < 1e-13 * np.abs(expected[half]).max()


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmi3_equals_fmi2_in_fmpy(request, native_fmi3, native_fmu, reduced_for_fmu,
                                  tmp_path, interface):  # noqa: F811
    """``fmpy.simulate_fmu`` of both FMUs: Co-Simulation (exact steps) over a run-up from
    -300 to 400 rad/s with a sine on every force, and Model Exchange (CVode at rtol 1e-7,
    :data:`CVODE_JOB`, the Model Exchange test's: forces and speed held) give the same
    outputs to 1e-12 of each output's peak.  One C model behind both layers performs the
    same operations in the same order, and CVode, given the same derivatives, takes the
    same steps: measured equal to the bit."""
    if interface == "CoSimulation":
        steps = 400
        signal, _, _ = driven(reduced_for_fmu, steps,
                              lambda t: -300.0 + 700.0 * t / (steps * H))
        job = dict(scenario="simulate", stop_time=steps * H, output_interval=H,
                   input=signal)
        two = outputs_of(run_scenario(dict(job, fmu=str(native_fmu)), tmp_path),
                         reduced_for_fmu)
    else:
        job = CVODE_JOB
        two = request.getfixturevalue("fmi2_cvode_outputs")
    three = outputs_of(run_scenario(dict(job, fmu=str(native_fmi3)), tmp_path),
                       reduced_for_fmu)
    assert two.shape == three.shape and len(two) >= 400
    peak = np.abs(two).max(axis=0)
    assert peak.max() > 0
    assert np.all(np.abs(three - two) <= 1e-12 * peak + 1e-15 * peak.max())
