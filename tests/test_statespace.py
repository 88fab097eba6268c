"""The reduced model object and its file format: round trip, damaged, foreign and
wrong-version files, damping re-derivation, and the standalone-module contract."""

from __future__ import annotations

import ast
import importlib.util
import sys
import tomllib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from wheelset.reduction import statespace
from wheelset.fe.model import parse_model
from wheelset.reduction import reduce_model
from wheelset.reduction.statespace import FORMAT_VERSION, StateSpaceFileError, load, save

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src" / "wheelset" / "reduction" / "statespace.py"


def model_data(**damping) -> dict:
    data = tomllib.loads((ROOT / "models" / "ru1sh_wheelset.toml").read_text())
    data["mesh"]["max_element_length"] = 0.2
    data["damping"].update(damping)
    return data


@pytest.fixture(scope="module")
def reduced():
    return reduce_model(parse_model(model_data())).reduced


@pytest.fixture()
def saved(reduced, tmp_path):
    return save(reduced, tmp_path / "model.npz")


def rewrite(path: Path, **changes) -> Path:
    """Copy of a saved file with entries replaced (None: removed)."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    target = path.with_name("changed.npz")
    np.savez(target, **arrays)
    return target


def test_round_trip(reduced, saved):
    back = load(saved)
    for f in fields(reduced):
        a, b = getattr(back, f.name), getattr(reduced, f.name)
        if isinstance(b, (np.ndarray, float)):
            assert np.array_equal(a, b, equal_nan=True), f.name
        else:
            assert a == b, f.name
    for key in ("model_name", "model_sha256", "package_version", "reduction_options",
                "created"):
        assert key in back.metadata
    np.testing.assert_array_equal(back.A(123.0), reduced.A0 + 123.0 * reduced.A1)


def test_ports_and_shapes(reduced):
    assert reduced.input_names == ("F_left_wheel_x", "F_left_wheel_y", "F_left_wheel_z",
                                   "F_right_wheel_x", "F_right_wheel_y", "F_right_wheel_z",
                                   "T_left_wheel", "T_right_wheel")
    wheel = ("d_{w}_x", "d_{w}_y", "d_{w}_z", "phi_{w}", "v_{w}_x", "v_{w}_y", "v_{w}_z",
             "phi_rate_{w}")
    bearing = ("F_{b}_x", "F_{b}_y", "F_{b}_z")
    assert reduced.output_names == tuple(
        [n.format(w=w) for w in ("left_wheel", "right_wheel") for n in wheel]
        + [n.format(b=b) for b in ("left_bearing", "right_bearing") for n in bearing])
    assert reduced.B.shape == (reduced.n_states, 8)
    assert reduced.C.shape == (len(reduced.output_names), reduced.n_states)
    units = dict(zip(reduced.output_names, reduced.output_units))
    assert [units[n] for n in ("phi_left_wheel", "v_left_wheel_y", "phi_rate_right_wheel",
                               "F_left_bearing_z")] == ["rad", "m/s", "rad/s", "N"]
    assert dict(zip(reduced.input_names, reduced.input_units))["T_left_wheel"] == "N.m"
    with pytest.raises(KeyError, match="no input port 'omega'"):
        reduced.input_index("omega")


def test_with_damping_rederives_the_model():
    a, b = 0.5, 3e-4
    base = reduce_model(parse_model(model_data())).reduced
    direct = reduce_model(parse_model(model_data(mass_coefficient=a,
                                                 stiffness_coefficient=b))).reduced
    changed = base.with_damping(a, b)
    scale = np.abs(direct.A0).max()
    # The same arithmetic on the same modal quantities: equal to the bit (measured);
    # 1e-12 of the largest entry allows a reordered sum.
    np.testing.assert_allclose(changed.A0, direct.A0, atol=1e-12 * scale)
    np.testing.assert_allclose(changed.A1, direct.A1, atol=1e-12 * np.abs(direct.A1).max())
    with pytest.raises(ValueError, match="stiffness_coefficient"):
        base.with_damping(0.0, -1.0)


def test_discretize_matches_eigenvalues(reduced):
    h = 1e-4
    Ad, _ = reduced.discretize(300.0, h)
    lam = np.log(np.linalg.eigvals(Ad).astype(complex)) / h
    cont = reduced.eigenvalues(300.0)
    slow = cont[np.abs(cont) < 0.5 * np.pi / h]
    # Round-off of expm and of eig(Ad), eps/h = 2e-12 1/s times the eigenvalues'
    # condition, against |lambda| >= 264 1/s: measured 3.7e-13 (Euler's step: 1.3e-2).
    assert max(np.min(np.abs(lam - z)) / abs(z) for z in slow) < 1e-9


def test_damaged_file(saved):
    saved.write_bytes(saved.read_bytes()[:200])
    with pytest.raises(StateSpaceFileError, match=f"{saved.name}.*not a reduced-model file"):
        load(saved)


def test_missing_file(tmp_path):
    with pytest.raises(StateSpaceFileError, match="no such reduced-model file"):
        load(tmp_path / "absent.npz")


@pytest.mark.parametrize("changes, message", [
    (dict(format=None), "no 'format' entry"),
    (dict(format=np.array("wheelset-reduced-model/0")), "is not supported"),
    (dict(B=np.zeros((3, 3))), "B: expected shape"),
    (dict(A1=None), "A1: missing"),
    (dict(output_units=np.array(["m"])), "output_units: expected"),
    (dict(metadata=np.array("{not json")), "metadata: not valid JSON"),
    (dict(speed_max=np.array("fast")), "speed_max: expected a real number"),
], ids=["foreign", "wrong-version", "bad-shape", "missing-entry", "units", "metadata",
        "scalar-type"])
def test_bad_files_are_named(saved, changes, message):
    bad = rewrite(saved, **changes)
    with pytest.raises(StateSpaceFileError, match=message) as info:
        load(bad)
    assert str(bad) in str(info.value)


def test_pickled_file_is_refused(saved):
    bad = rewrite(saved, metadata=np.array([{"a": 1}], dtype=object))
    with pytest.raises(StateSpaceFileError, match="not a reduced-model file"):
        load(bad)


def test_module_is_standalone(saved):
    """Only numpy, scipy and the standard library; importable by path alone."""
    tree = ast.parse(SOURCE.read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "relative import"
            roots.add(node.module.split(".")[0])
    assert roots - set(sys.stdlib_module_names) <= {"numpy", "scipy"}
    spec = importlib.util.spec_from_file_location("some_fmu_statespace", SOURCE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # not registered in sys.modules
    assert module.load(saved).n_states == statespace.load(saved).n_states
    assert module.FORMAT_VERSION == FORMAT_VERSION


# --------------------------------------------------------------------------- forward Euler

def oscillator_eigenvalues(zeta: float, w: float) -> np.ndarray:
    """Of ``x'' + 2 zeta w x' + w^2 x = 0``, from its companion matrix."""
    return np.linalg.eigvals(np.array([[0.0, 1.0], [-w ** 2, -2.0 * zeta * w]]))


@pytest.mark.parametrize("eigenvalues, step, marginal", [
    (oscillator_eigenvalues(0.05, 100.0), 2 * 0.05 / 100.0, 0),  # 2 zeta / w
    (oscillator_eigenvalues(3.0, 10.0), 2.0 / (10.0 * (3.0 + np.sqrt(8.0))), 0),  # 2 / fastest
    (np.concatenate([oscillator_eigenvalues(0.3, 5.0), [0.0, 5j, -5j, 0.5 + 2j]]),
     2 * 0.3 / 5.0, 4),  # a zero, an undamped pair and a growing mode: left out, counted
    (np.concatenate([oscillator_eigenvalues(0.3, 5.0), oscillator_eigenvalues(1e-4, 1.0)]),
     2 * 0.3 / 5.0, 2),  # damped below zeta = 1e-3: marginal
    (np.array([0.0, 2j, -2j]), np.inf, 3),  # nothing damped: no limit
], ids=["damped-oscillator", "overdamped", "zero-undamped-growing", "barely-damped",
        "none-damped"])
def test_forward_euler_step_limit_closed_forms(eigenvalues, step, marginal):
    limit = statespace.euler_step_limit(eigenvalues)
    assert limit.step == pytest.approx(step, rel=1e-12)  # eigvals of a 2x2: round-off
    assert limit.marginal == marginal
    if np.isfinite(step):  # at the limit its eigenvalue sits on the unit circle
        assert abs(1 + limit.step * limit.eigenvalue) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("speed", [0.0, 300.0], ids=["rest", "300-rad-s"])
def test_forward_euler_grows_above_the_limit_and_not_below(reduced, speed):
    """x[k+1] = (I + h A) x[k] from a random state, 2^16 and 2^20 steps: 10 % above the
    limit it grows without bound, 10 % below it does not grow (the model is stable at
    both speeds; the non-normal A amplifies a state transiently either way)."""
    limit = statespace.euler_step_limit_over_speeds(reduced, [speed])
    assert limit.speed == speed and limit.marginal == 0
    x0 = np.random.default_rng(1).standard_normal(reduced.n_states)
    eye = np.eye(reduced.n_states)

    def norms(h):
        early = np.linalg.matrix_power(eye + h * reduced.A(speed), 2 ** 16)
        late = np.linalg.matrix_power(early, 2 ** 4)
        return np.linalg.norm(early @ x0), np.linalg.norm(late @ x0)

    early, late = norms(1.1 * limit.step)
    assert late > 1e20 * early  # |1 + h lambda| = 1 + 1.6e-4: e^150 over 2^20 steps
    early, late = norms(0.9 * limit.step)
    assert late <= early


def test_forward_euler_limit_over_speeds_takes_the_smallest(reduced):
    speeds = [0.0, 200.0, reduced.speed_max]
    each = [statespace.euler_step_limit(reduced.elastic_eigenvalues(w)).step for w in speeds]
    limit = statespace.euler_step_limit_over_speeds(reduced, speeds)
    assert limit.step == min(each) and limit.speed == speeds[int(np.argmin(each))]
    with pytest.raises(ValueError, match="speeds"):
        statespace.euler_step_limit_over_speeds(reduced, [])
