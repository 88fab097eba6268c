"""The native runtime's numerical kernels, called one by one from a shared library of
``expm.c`` and ``stepping.c`` compiled here, against scipy and numpy: a fault in the
matrix exponential (its scaling and squaring), in the Chebyshev weights or sum, or in
the speed tables' range fails a test that names it, not only the FMU build's check of
whole steps."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

import wheelset.fmu.native
from wheelset.fmu.native.build import compiler
from wheelset.reduction.stepping import SpeedTable

RUNTIME = Path(wheelset.fmu.native.__file__).with_name("runtime")
P = ctypes.POINTER
DOUBLES = P(ctypes.c_double)


class ExpmWork(ctypes.Structure):
    _fields_ = [("work", DOUBLES), ("pivot", P(ctypes.c_int))]


class StepWork(ctypes.Structure):
    _fields_ = [("augmented", DOUBLES), ("exponential", DOUBLES), ("phi_exact", DOUBLES),
                ("phi_table", DOUBLES), ("weights", DOUBLES), ("expm", ExpmWork),
                ("wide", ctypes.c_bool)]


class SpeedAffine(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("m", ctypes.c_int), ("A0", DOUBLES), ("A1", DOUBLES),
                ("B", DOUBLES), ("A_inverse", DOUBLES), ("n_ramps", ctypes.c_int),
                ("ramp_position", ctypes.POINTER(ctypes.c_int)),
                ("ramp_rate", ctypes.POINTER(ctypes.c_int))]


class CTable(ctypes.Structure):
    _fields_ = [("h", ctypes.c_double), ("speed_min", ctypes.c_double),
                ("speed_max", ctypes.c_double), ("logarithmic", ctypes.c_bool),
                ("degree", ctypes.c_int), ("coefficients", DOUBLES)]


def pointer(array: np.ndarray):
    return array.ctypes.data_as(DOUBLES)


@pytest.fixture(scope="module")
def runtime(tmp_path_factory):
    """expm.c and stepping.c as a shared library for this machine, with their functions'
    signatures."""
    library = tmp_path_factory.mktemp("runtime") / "kernels.so"
    done = subprocess.run(compiler() + ["-std=c99", "-O2", "-shared", "-fPIC", "-o",
                                        str(library), str(RUNTIME / "expm.c"),
                                        str(RUNTIME / "stepping.c"), "-lm"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lib = ctypes.CDLL(str(library))
    lib.expm_work_doubles.restype = ctypes.c_size_t
    lib.expm.argtypes = [ctypes.c_int, DOUBLES, DOUBLES, ExpmWork]
    lib.step_work_doubles.restype = ctypes.c_size_t
    lib.step_work_init.argtypes = [P(StepWork), ctypes.c_int, ctypes.c_int, DOUBLES,
                                   P(ctypes.c_int)]
    lib.zoh.argtypes = [P(SpeedAffine), ctypes.c_double, ctypes.c_double, DOUBLES,
                        P(StepWork)]
    lib.chebyshev_weights.argtypes = [ctypes.c_int, ctypes.c_double, DOUBLES]
    lib.speed_table_matrices.argtypes = [P(CTable), ctypes.c_int, ctypes.c_int,
                                         ctypes.c_double, DOUBLES, DOUBLES]
    return lib


def c_expm(lib, A: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    A = np.ascontiguousarray(A, dtype=float)
    E = np.empty_like(A)
    work = np.empty(lib.expm_work_doubles(n))
    pivots = np.empty(n, dtype=np.intc)
    assert lib.expm(n, pointer(A), pointer(E),
                    ExpmWork(pointer(work), pivots.ctypes.data_as(P(ctypes.c_int)))) == 0
    return E


def oscillators(n_pairs: int, rng) -> np.ndarray:
    """A non-normal state matrix of damped oscillators from 1 to 1e4 rad/s (the
    reduced wheelset's range), mixed by a random well-conditioned similarity."""
    w = np.geomspace(1.0, 1e4, n_pairs)
    blocks = [np.array([[-0.02 * wk, wk], [-wk, -0.02 * wk]]) for wk in w]
    S = np.eye(2 * n_pairs) + 0.3 * rng.standard_normal((2 * n_pairs,) * 2) / np.sqrt(n_pairs)
    return S @ sla.block_diag(*blocks) @ np.linalg.inv(S)


@pytest.mark.parametrize("norm", [1e-3, 0.5, 5.0, 60.0, 3e3],
                         ids=["tiny", "no-scaling", "scaled", "many-squarings", "huge"])
def test_the_exponential_at_every_scaling(runtime, norm):
    """From a norm that needs no scaling to one that needs a dozen squarings: the
    scaling and squaring and the Pade approximant against scipy's expm."""
    rng = np.random.default_rng(3)
    A = oscillators(6, rng)
    A *= norm / np.abs(A).sum(axis=0).max()
    expected = sla.expm(A)
    # Two backward-stable expm's: each within a few eps*||A|| relative of exp(A) times
    # its condition, which the squarings multiply (1e-11 covers 3e3; measured 1e-13).
    np.testing.assert_allclose(c_expm(runtime, A), expected, rtol=0,
                               atol=1e-11 * np.abs(expected).max())


def test_the_chebyshev_weights_are_cosines(runtime):
    theta = np.linspace(0.0, np.pi, 9)
    for t in theta:
        weights = np.empty(13)
        runtime.chebyshev_weights(12, np.cos(t), pointer(weights))
        # The recurrence to degree 12: degree^2 eps at worst.
        np.testing.assert_allclose(weights, np.cos(np.arange(13) * t), rtol=0, atol=2e-13)


def test_the_exact_step_is_the_augmented_exponential(runtime):
    """``zoh``: ``[Ad | Bd]`` at a negative and a positive speed against scipy, and with
    a ramped input (the rate's column differs from the held one's)."""
    rng = np.random.default_rng(5)
    n, m = 8, 3
    A0 = oscillators(n // 2, rng)
    A1 = 1e-3 * rng.standard_normal((n, n)) * np.abs(A0).max()
    B = rng.standard_normal((n, m))
    system = SpeedAffine(n, m, pointer(A0), pointer(A1), pointer(B))
    doubles = np.empty(runtime.step_work_doubles(n, m))
    ints = np.empty(n + m, dtype=np.intc)
    work = StepWork()
    runtime.step_work_init(ctypes.byref(work), n, m, pointer(doubles),
                           ints.ctypes.data_as(P(ctypes.c_int)))
    h = 2e-4
    for speed in (-700.0, 0.0, 450.0):
        phi = np.empty((n, n + m))
        assert runtime.zoh(ctypes.byref(system), speed, h, pointer(phi),
                           ctypes.byref(work)) == 0
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = (A0 + speed * A1) * h, B * h
        expected = sla.expm(big)[:n]
        # As for the exponential alone (||big|| ~ 2): round-off.
        np.testing.assert_allclose(phi, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
    # input 0 ramping with input 2 over the step (a rail position with its rate): the
    # exponential of [[A, B], [0, N]] h, N[0, 2] = 1
    position, rate = np.array([0], dtype=np.intc), np.array([2], dtype=np.intc)
    system.n_ramps = 1
    system.ramp_position = position.ctypes.data_as(P(ctypes.c_int))
    system.ramp_rate = rate.ctypes.data_as(P(ctypes.c_int))
    phi = np.empty((n, n + m))
    assert runtime.zoh(ctypes.byref(system), 300.0, h, pointer(phi), ctypes.byref(work)) == 0
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = (A0 + 300.0 * A1) * h, B * h
    big[n + 0, n + 2] = h
    expected = sla.expm(big)[:n]
    np.testing.assert_allclose(phi, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
    held = sla.expm(np.block([[big[:n, :n], big[:n, n:]], [np.zeros((m, n + m))]]))[:n]
    # the ramp's share of the rate's column, h Gamma_1 B_0 (measured 1.4e-4 of it), is far
    # above the tolerance above (a thousand times at least): the check sees a held input
    column = np.abs(expected[:, n + 2]).max()
    assert np.abs(held[:, n + 2] - expected[:, n + 2]).max() > 1e-5 * column
    assert 1e-5 * column > 1e3 * 1e-13 * np.abs(expected).max()


def test_the_table_sum_over_its_whole_speed_range(runtime):
    """``speed_table_matrices`` against the Python table of the same coefficients, at
    both ends of the range, at negative and positive speeds between."""
    rng = np.random.default_rng(6)
    n, m, degree, top = 4, 2, 7, 700.0
    decay = 1.0 / (1.0 + np.arange(degree + 1))[:, None, None]
    coefficients = rng.standard_normal((degree + 1, n, n + m)) * decay
    table = SpeedTable(h=1e-4, speed_max=top, coefficients=coefficients)
    # The runtime's layout: each degree's block column-major.
    blocks = np.ascontiguousarray(np.stack([c.T for c in coefficients]))
    c_table = CTable(1e-4, -top, top, False, degree, pointer(blocks))
    weights = np.empty(degree + 1)
    for speed in (-top, -523.1, -0.5 * top, 0.0, 12.5, 0.9 * top, top):
        phi = np.empty((n + m, n))  # column-major n x (n + m)
        runtime.speed_table_matrices(ctypes.byref(c_table), n, m, speed, pointer(phi),
                                     pointer(weights))
        expected = table.matrices(speed)
        # A sum of degree + 1 terms of size one: a few eps.
        np.testing.assert_allclose(phi.T, expected, rtol=0, atol=1e-14 * degree,
                                   err_msg=f"omega = {speed}")
