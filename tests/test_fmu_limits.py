"""The FMU's limits, the same in both backends (native C and pythonfmu): the admitted
speed range and its refusal, a response that outgrows double precision, the default
experiment a host takes its step from, and Model Exchange at and beyond the range.

Every FMU run happens in a subprocess (:mod:`fmu_runner`)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import (built_fmu, exact_outputs, fmpy_command,  # noqa: F401
                         reduced_for_fmu, relative, run_scenario)
from native_helpers import native_build, native_dir, native_fmu  # noqa: F401

from wheelset.fmu import speed_limit

H = 1e-4
BACKENDS = ("native", "pythonfmu")


@pytest.fixture(params=BACKENDS)
def fmu(request) -> tuple[str, Path]:
    """``(backend, path)`` of the default model's FMU, each backend in turn."""
    fixture = "native_fmu" if request.param == "native" else "built_fmu"
    return request.param, request.getfixturevalue(fixture)


def errors(log) -> list[str]:
    return [m for m in log if m.startswith("3|")]


def refusal_text(speed: float, reduced) -> str:
    """What the refusal of ``speed`` [rad/s] says: the variable, the value, the range."""
    return (f"omega = {speed:.10g} rad/s is outside the admitted range |omega| <= "
            f"{speed_limit(reduced):g} rad/s")


# --------------------------------------------------------------------------- speed range

def test_the_admitted_range_is_in_the_model_description(fmu, reduced_for_fmu):  # noqa: F811
    _, path = fmu
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    omega = next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == "omega")
    real = omega.find("Real")
    # the default model: speed.max = 700 rad/s, admitted to twice that
    assert (float(real.get("min")), float(real.get("max"))) == (-1400.0, 1400.0)
    assert speed_limit(reduced_for_fmu) == 1400.0


@pytest.mark.parametrize("speed", [2e4, 1e6, -1e6, 1400.0 * (1 + 1e-6)],
                         ids=["2e4", "1e6", "-1e6", "just-above"])
def test_a_speed_beyond_the_admitted_range_is_refused_naming_it(fmu, reduced_for_fmu,  # noqa: F811
                                                                tmp_path, speed):
    """Native: the ``fmi2SetReal`` of omega returns fmi2Error; pythonfmu (whose setters
    cannot fail): the next step is refused.  Either way nothing changes, and the log
    names omega, the value and the admitted range."""
    backend, path = fmu
    inputs = {"omega": 100.0, "F_left_wheel_z": -1e4}
    scenario = "set_status" if backend == "native" else "step_status"
    r = run_scenario(dict(scenario=scenario, fmu=str(path), h=H, bad={"omega": speed},
                          inputs=inputs), tmp_path)
    assert r["status"].startswith("refused")
    np.testing.assert_array_equal(r["after"], r["before"])
    assert np.abs(r["before"]).max() > 0
    assert any(refusal_text(speed, reduced_for_fmu) in m for m in errors(r["log"])), r["log"]


def test_the_reported_run_beyond_the_range_gives_no_nan(fmu, reduced_for_fmu, tmp_path):  # noqa: F811
    """``fmpy simulate ru1sh.fmu --start-values omega 1e6`` with a force on: it used to
    give NaN from 4.8 ms on (the reduced model grows there at 1.5e5 1/s) and exit 0.
    Native: fmpy raises; pythonfmu: fmpy ends the run at its start.  No NaN either way."""
    backend, path = fmu
    job = dict(scenario="simulate", fmu=str(path), stop_time=0.02, output_interval=1.6e-3,
               start_values={"omega": 1e6}, expect_error=True,
               input={"time": [0.0, 0.02], "F_left_wheel_z": [-1e4, -1e4]})
    r = run_scenario(job, tmp_path)
    assert any(refusal_text(1e6, reduced_for_fmu) in m for m in errors(r["log"])), r["log"]
    if backend == "native":
        assert "error" in r, "fmpy returned a result for a refused speed"
    else:
        assert r["time"][-1] == 0.0  # not one step taken
    outputs = [r[name] for name in reduced_for_fmu.output_names if name in r]
    assert all(np.isfinite(y).all() for y in outputs)


@pytest.mark.parametrize("fraction", [0.5, 1.0], ids=["midway", "at-limit"])
def test_between_the_table_range_and_the_limit_each_step_is_exact(fmu, reduced_for_fmu,  # noqa: F811
                                                                  tmp_path, fraction):
    """Above speed.max, up to the limit, each step is the matrix exponential at that
    speed: the outputs equal exact scipy steps (the model is unstable there and grows)."""
    _, path = fmu
    top, limit = reduced_for_fmu.speed_max, speed_limit(reduced_for_fmu)
    speed, steps = -(top + fraction * (limit - top)), 200
    t = np.arange(steps + 1) * H
    signal = {"time": t.tolist(), "omega": [speed] * len(t)}
    for j, name in enumerate(reduced_for_fmu.input_names):
        signal[name] = (1e4 * (1 - 0.1 * j) * np.sin(2 * np.pi * (30 + 17 * j) * t)).tolist()
    forces = np.column_stack([signal[n] for n in reduced_for_fmu.input_names])[:-1]
    r = run_scenario(dict(scenario="simulate", fmu=str(path), stop_time=steps * H,
                          output_interval=H, input=signal), tmp_path)
    got = np.column_stack([r[n] for n in reduced_for_fmu.output_names])[1:]
    expected = exact_outputs(reduced_for_fmu, [speed] * steps, forces)
    # the table steps are 1e-12 relative; 200 exact steps of a growing model, 1e-10
    assert relative(got, expected).max() < 1e-10
    assert any("results are extrapolated" in m for m in r["log"])


def test_a_response_that_outgrows_double_precision_is_refused(fmu, reduced_for_fmu,  # noqa: F811
                                                              tmp_path):
    """At the limit (1400 rad/s) the default model's forward whirl grows at 24.5 1/s:
    steps of 1 s with the forces held reach 1e301 after 28 s.  Every accepted step is
    finite and exact; the one that would not be finite is refused with an error naming
    the speed, and nothing changes."""
    _, path = fmu
    r = reduced_for_fmu
    limit = speed_limit(r)
    u = np.array([1e4 * (1 - 0.1 * j) for j in range(r.n_inputs)])
    job = dict(scenario="until_refused", fmu=str(path), h=1.0, steps=60,
               inputs={"omega": limit, **dict(zip(r.input_names, u.tolist()))})
    out = run_scenario(job, tmp_path)
    assert out["status"].startswith("refused")
    got = out["outputs"]
    assert 20 <= len(got) < 60 and np.isfinite(got).all()
    assert np.abs(got).max() > 1e250  # it did grow to the edge of double precision
    np.testing.assert_array_equal(out["after"], got[-1])
    expected = exact_outputs(r, [limit] * len(got), [u] * len(got), h=1.0)
    # The whirl is a bending mode.  The torsion angles and the axial bearing force are
    # decoupled from it and carry only its round-off (1e-19 of its size), which is not
    # compared; the bending outputs are exact to 1e-8 of their peaks (2e-10 measured:
    # each step multiplies them by e^24.5, and the C and scipy exponentials of A*h,
    # ||A h|| = 4e11, differ by round-off).
    bending = [i for i, name in enumerate(r.output_names)
               if not (name.startswith("phi") or re.fullmatch(r"F_\w+_bearing_y", name))]
    assert relative(got[:, bending], expected[:, bending]).max() < 1e-8
    message = [m for m in errors(out["log"]) if "not finite numbers" in m]
    assert message and f"omega = {limit:g} rad/s" in message[0], out["log"]
    assert "unstable at this speed" in message[0]


# --------------------------------------------------------------------------- Model Exchange

@pytest.mark.parametrize("speed", [-650.0, -300.0, 450.0])
def test_model_exchange_derivatives_are_the_state_equation(native_fmu, reduced_for_fmu,  # noqa: F811
                                                           tmp_path, speed):
    """``fmi2GetDerivatives`` of the native binary at negative and positive speeds equals
    ``A(omega) x + B u`` computed here from the reduced model's matrices, for a random
    state and forces on every input."""
    r = reduced_for_fmu
    rng = np.random.default_rng(7)
    x = rng.standard_normal(r.n_states) * np.repeat([1e-6, 1e-3], r.n_states // 2)
    u = rng.standard_normal(r.n_inputs) * 1e4
    values = {"omega": speed, **dict(zip(r.input_names, u.tolist())),
              **{f"x[{i + 1}]": float(v) for i, v in enumerate(x)}}
    out = run_scenario(dict(scenario="me_speed", fmu=str(native_fmu), values=values, bad=[]),
                       tmp_path)
    assert list(out["derivative_status"]) == ["ok"]
    expected = r.A(speed) @ x + r.B @ u
    # One matrix-vector product summed in another order: round-off of the largest term.
    np.testing.assert_allclose(out["derivatives"][0], expected, rtol=0,
                               atol=1e-12 * np.abs(expected).max())
    flipped = r.A(-speed) @ x + r.B @ u
    assert np.abs(flipped - expected).max() > 1e-6 * np.abs(expected).max()  # it shows


def test_model_exchange_refuses_the_speed_and_keeps_its_derivatives(
        native_fmu, reduced_for_fmu, tmp_path):  # noqa: F811
    """``fmi2SetReal`` of omega beyond the range returns fmi2Error and leaves the
    derivatives those of the speed before, A(omega) x + B u; a state that makes them
    overflow gives fmi2Error from ``fmi2GetDerivatives``, not inf or NaN."""
    r = reduced_for_fmu
    rng = np.random.default_rng(4)
    x = rng.standard_normal(r.n_states) * np.repeat([1e-6, 1e-3], r.n_states // 2)
    values = {"omega": 300.0, "F_left_wheel_z": -1e4,
              **{f"x[{i + 1}]": float(v) for i, v in enumerate(x)}}
    huge = {f"x[{i + 1}]": 1e300 for i in range(r.n_states)}
    job = dict(scenario="me_speed", fmu=str(native_fmu), values=values,
               bad=[{"omega": 1e6}, {"omega": -2e4}, huge])
    out = run_scenario(job, tmp_path)
    assert [s.split(":")[0] for s in out["set_status"]] == ["ok", "refused", "refused", "ok"]
    u = np.array([values.get(n, 0.0) for n in r.input_names])
    expected = r.A(300.0) @ x + r.B @ u
    for row in out["derivatives"][:3]:
        # one matrix-vector product in another order of summation: round-off
        np.testing.assert_allclose(row, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert list(out["derivative_status"][:3]) == ["ok"] * 3
    assert out["derivative_status"][3].startswith("refused")
    assert any("derivatives" in m and "not finite numbers" in m for m in errors(out["log"]))
    for speed in (1e6, -2e4):
        assert any(refusal_text(speed, r) in m for m in errors(out["log"]))


# --------------------------------------------------------------------------- default experiment

def shipped_table_step(backend: str, path: Path) -> float:
    """The step [s] of the speed table inside the FMU, read from the FMU itself: the
    generated header's ``DEFAULT_STEP`` (native) or ``speed_table.npz`` (pythonfmu)."""
    with zipfile.ZipFile(path) as z:
        if backend == "native":
            header = z.read("sources/model_data.h").decode()
            return float.fromhex(re.search(r"#define DEFAULT_STEP (\S+)", header).group(1))
        with z.open("resources/speed_table.npz") as handle, np.load(handle) as data:
            return float(data["h"])


def test_the_default_experiment_steps_at_the_shipped_tables_step(fmu):
    backend, path = fmu
    with zipfile.ZipFile(path) as z:
        experiment = ET.fromstring(z.read("modelDescription.xml")).find("DefaultExperiment")
    step = float(experiment.get("stepSize"))
    assert step == shipped_table_step(backend, path)
    assert float(experiment.get("stopTime")) == pytest.approx(1000 * step, rel=1e-12)
    assert float(experiment.get("tolerance")) == 1e-7


def test_fmpy_simulate_without_options_keeps_the_fmus_step(fmu, tmp_path):
    """The README's shell example: fmpy takes its step from the default experiment and
    the FMU steps from its shipped table, fitting none (the fit is logged)."""
    backend, path = fmu
    csv = tmp_path / "out.csv"
    done = fmpy_command(path, csv, "--debug-logging")
    log = done.stdout + done.stderr
    assert "speed table for h" not in log and "no speed table" not in log, log[-3000:]
    # The same command off the table's step: the fit is logged, so the log reaches us.
    other = fmpy_command(path, tmp_path / "other.csv", "--debug-logging",
                         "--output-interval", "3.3e-5", "--stop-time", "1e-3")
    assert "speed table for h = 3.3000000000000003e-05 s" in other.stdout, other.stdout[-3000:]
    time = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=0)
    np.testing.assert_allclose(np.diff(time), shipped_table_step(backend, path), rtol=1e-9)


@pytest.mark.parametrize("kind", ["contact", "rolling_contact", "suspension"])
def test_component_fmus_default_experiment_keeps_their_step(kind, tmp_path):
    """A component FMU built for a loop's step: fmpy with no options steps at it."""
    from wheelset.vehicle.components import build_component

    step = 2e-4
    path = build_component(kind, tmp_path / f"{kind}.fmu", step=step)
    csv = tmp_path / "out.csv"
    fmpy_command(path, csv)
    time = np.loadtxt(csv, delimiter=",", skiprows=1, usecols=0)
    np.testing.assert_allclose(np.diff(time), step, rtol=1e-9)  # times as sums of steps
    assert len(time) == 1001
