"""Every FMU the project builds, run by the FMU Compliance Checker (FMI Library's
``fmuCheck``, a third-party host; prebuilt at ``../shared/tools/fmuCheck.linux64``,
see that folder's README): the wheelset FMU of both support variants, native and
pythonfmu, and each component FMU (wheel-rail contact, rolling contact, primary
suspension), native and pythonfmu.

Each run reads its inputs from a CSV file (``-i``) and must be clean: the checker's
report ``0 Warning(s)``, ``0 Error(s)``, no fatal error.  Co-Simulation (``-k cs``):
the outputs it writes are the ones fmpy gives for the same inputs and steps.  Model
Exchange (``-k me``, the native wheelset FMUs: the checker integrates with forward
Euler): at the step the build states as stable for forward Euler
(:func:`wheelset.fmu.euler_limit`), the outputs are forward Euler's on the reduced model,
computed here in numpy.

A pythonfmu FMU needs the interpreter's ``libpython`` loaded into the host (the checker
does not link it; ``LD_PRELOAD``), and the pythonfmu wrapper may abort the host at
exit after its work is done (README, "What a host needs"): such a run passes when the
report and the result are complete.

The checker is looked for in ``WHEELSET_FMI_TOOLS`` (a folder), else in
``../shared/tools`` beside the project.  Without it the tests skip, naming it; with
``WHEELSET_REQUIRE_HOSTS`` set (``.ci/run`` sets it when it finds the hosts) they fail
instead.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import (built_fmu, died_in_pythonfmu_teardown,  # noqa: F401
                         fresh_clone_builds, reduced_for_fmu, run_scenario)
from native_helpers import native_build, native_free_fmu, native_fmu  # noqa: F401
from third_party import CHECKER, ROOT, host_environment, require_host

#: Communication step of the Co-Simulation runs [s] and their length [s].
H, STOP = 1e-4, 5e-3
#: Spin speed of every run [rad/s]: forward travel (the rolling contact needs it).
SPIN = -300.0
#: Every other input's value: small, nonzero, so that each term shows.
VALUE = 1e-3
#: Forces on the wheelset's inputs [N] (the others at VALUE).
FORCES = {"F_left_wheel_z": -2.0e4, "F_right_wheel_y": 5.0e3, "F_left_bearing_x": 1.0e3}


@pytest.fixture(scope="module")
def checker() -> Path:
    return require_host(CHECKER, "the FMU Compliance Checker (fmuCheck.linux64, FMI Library)",
                        "build it from modelica-tools/FMUComplianceChecker and put it there")


def _inputs(fmu: Path) -> dict[str, float]:
    """Each input of the FMU with its constant value."""
    from fmpy import read_model_description

    names = [v.name for v in read_model_description(str(fmu)).modelVariables
             if v.causality == "input"]
    return {n: SPIN if n == "omega" else FORCES.get(n, VALUE) for n in names}


def run_checker(checker: Path, fmu: Path, mode: str, step: float, stop: float,
                folder: Path) -> tuple[list[str], np.ndarray]:
    """The checker on ``fmu`` in ``mode`` (``cs`` or ``me``) with the inputs of
    :func:`_inputs` from a CSV file; every step written.  Returns the output names and
    rows (time first); fails unless the report is clean."""
    folder.mkdir(parents=True, exist_ok=True)
    values = _inputs(fmu)
    source = folder / f"{fmu.stem}_{mode}_input.csv"
    header = ",".join(["time", *values])
    row = ",".join(repr(v) for v in values.values())
    source.write_text(f"{header}\n0.0,{row}\n{stop!r},{row}\n")
    result, log = folder / f"{fmu.stem}_{mode}.csv", folder / f"{fmu.stem}_{mode}.log"
    env = host_environment(_is_pythonfmu(fmu))
    done = subprocess.run([str(checker), "-k", mode, "-h", repr(step), "-s", repr(stop),
                           "-n", "0", "-i", str(source), "-o", str(result), "-e", str(log),
                           "-t", str(folder), str(fmu)], capture_output=True, text=True,
                          timeout=300, env=env)
    report = log.read_text()
    if done.returncode != 0 and not died_in_pythonfmu_teardown(done.returncode,
                                                                done.stderr, fmu):
        pytest.fail(f"fmuCheck -k {mode} {fmu.name}: exit {done.returncode}\n"
                    f"{report[-3000:]}\n{done.stderr[-2000:]}")
    tail = report[report.rfind("Checker reported:"):]
    assert "\t0 Warning(s)" in tail and "\t0 Error(s)" in tail, report[-3000:]
    assert "Fatal" not in tail, report[-3000:]
    with open(result) as handle:
        names = [n.strip('"') for n in handle.readline().strip().split(",")]
    data = np.loadtxt(result, delimiter=",", skiprows=1, ndmin=2)
    # The whole run: the last row at the stop time (a sum of steps, round-off 1e-13).
    assert data[-1, 0] == pytest.approx(stop, rel=1e-9), data[-3:, 0]
    # The checker writes the last point a second time at the end of a run (its time
    # summed again, equal to round-off): one row per time, the later kept; the two rows'
    # values agree to round-off.
    repeated = np.flatnonzero(np.diff(data[:, 0]) < 1e-6 * step)
    np.testing.assert_allclose(data[repeated], data[repeated + 1], rtol=1e-12, atol=0)
    return names, np.delete(data, repeated, axis=0)


def assert_within(found: np.ndarray, expected: np.ndarray, tolerance: np.ndarray,
                  names: list[str]) -> None:
    """Every column of ``found`` within its ``tolerance`` of ``expected``."""
    error = np.abs(found - expected).max(axis=0)
    bad = [f"{n}: {e:.3g} > {t:.3g}" for n, e, t in zip(names, error, tolerance) if e > t]
    assert not bad, bad


def _is_pythonfmu(fmu: Path) -> bool:
    from fmpy import read_model_description

    return read_model_description(str(fmu)).generationTool.startswith("PythonFMU")


def fmpy_outputs(fmu: Path, names: list[str], folder: Path) -> np.ndarray:
    """fmpy's Co-Simulation of ``fmu`` with the same inputs and step, in its own process
    (pythonfmu FMUs), at the checker's sample times: the columns ``names``."""
    values = _inputs(fmu)
    r = run_scenario(dict(scenario="simulate", fmu=str(fmu), stop_time=STOP,
                          output_interval=H,
                          input={"time": [0.0, STOP], **{k: [v, v] for k, v in
                                                          values.items()}}), folder)
    return np.column_stack([r[n] for n in names])


def assert_same_as_fmpy(names: list[str], data: np.ndarray, fmu: Path, folder: Path):
    expected = fmpy_outputs(fmu, names, folder)
    # One sample per step in both, from t = 0: the same rows, unless a host writes the
    # initial point twice or not at all.
    assert data.shape == expected.shape, (data.shape, expected.shape)
    np.testing.assert_allclose(data[:, 0], expected[:, 0], rtol=0, atol=1e-12)
    peak = np.abs(expected[:, 1:]).max(axis=0)
    # An output that fmpy gives as identically zero (a radial bearing's axial force, a
    # flat rail) must be zero here too (tolerance 0 below); the others move.
    assert peak.max() > 0
    # The same binary, the same inputs and steps: the CSV's 16 digits and the steps'
    # round-off (fmpy's step sizes differ from the checker's by ~1e-16 relative, which
    # the FMU's step cache admits), far below 1e-9 of each output's peak.
    assert_within(data[:, 1:], expected[:, 1:], 1e-9 * peak, names[1:])


@pytest.fixture(scope="module")
def free_native(native_free_fmu):  # noqa: F811
    """The free variant's native FMU (this machine's binary) and its reduced model (the
    same reduction as the FMU's build)."""
    from wheelset.fe.model import load_model
    from wheelset.fmu import reduce_for_fmu
    from wheelset.reduction import ReductionOptions

    reduced = reduce_for_fmu(load_model(ROOT / "models" / "ru1sh_wheelset.toml"),
                             ReductionOptions(supports="free"))
    return native_free_fmu, reduced


@pytest.fixture(scope="module")
def components(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """Every component FMU of both backends: ``(kind, backend) -> FMU``."""
    from wheelset.vehicle.components import COMPONENTS
    from wheelset.vehicle.system import build_component_fmu, component_fmu_name

    folder = tmp_path_factory.mktemp("components")
    return {(kind, backend): build_component_fmu(
                kind, folder / component_fmu_name(kind, backend), H, backend,
                platforms=("linux64",))
            for kind in COMPONENTS for backend in ("pythonfmu", "native")}


def wheelset_fmu(request, which: str) -> Path:
    if which == "ground-native":
        return request.getfixturevalue("native_fmu")
    if which == "ground-pythonfmu":
        return request.getfixturevalue("built_fmu")
    if which == "free-native":
        return request.getfixturevalue("free_native")[0]
    return request.getfixturevalue("fresh_clone_builds")["work"] / "build" / "ru1sh_free.fmu"


@pytest.mark.parametrize("which", ["ground-native", "ground-pythonfmu", "free-native",
                                   "free-pythonfmu"])
def test_wheelset_fmu_co_simulation_is_clean_and_is_fmpys(checker, request, which,
                                                          tmp_path):
    fmu = wheelset_fmu(request, which)
    names, data = run_checker(checker, fmu, "cs", H, STOP, tmp_path)
    assert len(names) > 20  # every output written
    assert_same_as_fmpy(names, data, fmu, tmp_path)


@pytest.mark.parametrize("backend", ["pythonfmu", "native"])
@pytest.mark.parametrize("kind", ["contact", "rolling_contact", "suspension"])
def test_component_fmu_co_simulation_is_clean_and_is_fmpys(checker, components, kind,
                                                           backend, tmp_path):
    fmu = components[(kind, backend)]
    names, data = run_checker(checker, fmu, "cs", H, STOP, tmp_path)
    assert_same_as_fmpy(names, data, fmu, tmp_path)


@pytest.mark.parametrize("which", ["ground-native", "free-native"])
def test_wheelset_fmu_model_exchange_is_forward_euler_on_the_reduced_model(
        checker, request, reduced_for_fmu, which, tmp_path):  # noqa: F811
    """``-k me`` at the build's stable forward-Euler step for 2000 steps: the checker's
    outputs against ``x_{k+1} = x_k + h (A(omega) x_k + B u)``, ``y = C x``."""
    from wheelset.fmu import euler_limit

    if which == "free-native":
        fmu, reduced = request.getfixturevalue("free_native")
    else:
        fmu, reduced = request.getfixturevalue("native_fmu"), reduced_for_fmu
    limit = euler_limit(reduced)
    h = 0.5 * limit.step  # inside the limit (the build prints the limit itself)
    steps = 2000
    names, data = run_checker(checker, fmu, "me", h, steps * h, tmp_path)
    values = _inputs(fmu)
    u = np.array([values[n] for n in reduced.input_names])
    A = reduced.A(values["omega"])
    x = np.zeros(reduced.n_states)
    rows = [reduced.C @ x]
    for _ in range(len(data) - 1):
        x = x + h * (A @ x + reduced.B @ u)
        rows.append(reduced.C @ x)
    expected = np.array(rows)[:, [reduced.output_index(n) for n in names[1:]]]
    np.testing.assert_allclose(data[:, 0], h * np.arange(len(data)), rtol=1e-9)
    peak = np.abs(expected).max(axis=0)
    assert peak.max() > 0
    # 2000 Euler steps of the same arithmetic in another order (the FMU's C loops
    # against numpy's BLAS): round-off grows with the step count, 1e-12 a step at most.
    assert_within(data[:, 1:], expected, 1e-8 * peak, names[1:])
