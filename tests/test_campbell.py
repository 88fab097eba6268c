"""Speed sweeps of the default wheelset: tracking, critical speeds, stability threshold."""

from __future__ import annotations

import numpy as np
import pytest

from wheelset.fe.assembly import damping_spec, system_at
from wheelset.fe.campbell import (ScanOptions, SweepOptions, critical_speeds, mac_matrix,
                               scan_stability, stability_threshold, sweep)
from wheelset.fe.eigen import modes


@pytest.fixture(scope="module")
def model(default_model):
    return default_model


@pytest.fixture(scope="module")
def matrices(default_matrices):
    return default_matrices


@pytest.fixture(scope="module")
def rotating_sweep(model, matrices):
    speeds = np.linspace(0.0, model.speed_max, 36)
    return sweep(matrices, speeds, damping_spec(model, "rotating"))


def test_branches_are_continuous(rotating_sweep):
    # Consecutive shapes of every tracked branch are nearly the same mode, and the
    # frequencies change by far less than the gap between neighbouring branches.
    # Measured: MAC 0.99992 at least (a branch swapped for another has MAC near 0), and
    # 1.2 Hz the steepest step (20 rad/s); the nearest other branch is 12 Hz away at rest.
    assert rotating_sweep.mac.min() > 0.99
    jumps = np.abs(np.diff(rotating_sweep.frequency_hz, axis=0)).max()
    assert jumps < 2.0


def test_gyroscopic_split_of_first_lateral_pair(rotating_sweep):
    kinds = rotating_sweep.kinds
    forward = kinds.index("forward")
    backward = kinds.index("backward")
    f = rotating_sweep.frequency_hz
    # Equal at rest, forward rising and backward falling with speed.  Round-off splits a
    # double eigenvalue by up to n*eps*rho, 2.5e-7 of this pair (n = 648, rho = 5.7e8 1/s
    # with the damping); measured 9e-11.
    assert f[0, forward] == pytest.approx(f[0, backward], rel=1e-6)
    assert np.all(np.diff(f[:, forward]) > 0)
    assert np.all(np.diff(f[:, backward]) < 0)


def test_critical_speed_lies_on_the_1x_line(model, matrices, rotating_sweep):
    crossings = critical_speeds(rotating_sweep)
    forward = [c for c in crossings if c.kind == "forward"]
    assert forward, "the first forward branch must cross the 1x line below 700 rad/s"
    c = forward[0]
    found = modes(system_at(matrices, c.speed, damping_spec(model, "rotating")), 8)
    f_forward = [f for f, k in zip(found.frequency_hz, found.kinds) if k == "forward"]
    one_x = c.speed / (2 * np.pi)
    # Linear interpolation on the 20 rad/s grid: curvature times step^2, measured 5.5e-6.
    assert min(abs(f - one_x) for f in f_forward) / one_x < 1e-4


@pytest.fixture(scope="module")
def coarse(coarse_default_model):
    """``(model, matrices)`` of the default wheelset on the coarse mesh (132 DOFs): the
    threshold identities below hold on any mesh, and a threshold scan takes one dense
    eigen-solution per speed, 0.4 s each on the default mesh."""
    from wheelset.fe.assembly import assemble

    return coarse_default_model, assemble(coarse_default_model)


def test_rotating_damping_threshold_is_the_first_forward_critical_speed(coarse):
    # With stiffness-proportional material damping alone, the forward whirl's effective
    # damping is proportional to (whirl frequency - spin speed): it vanishes exactly where
    # the forward branch crosses the 1x line.
    model, matrices = coarse
    rotating = damping_spec(model, "rotating")
    crossings = sweep(matrices, np.linspace(0.0, model.speed_max, 36), rotating)
    threshold = stability_threshold(matrices, rotating, model.speed_max)
    first_forward = next(c for c in critical_speeds(crossings) if c.kind == "forward")
    assert threshold is not None
    # The crossing's interpolation error (7.7e-6, the threshold is 3e-8 off the true one).
    assert threshold == pytest.approx(first_forward.speed, rel=1e-4)
    below = modes(system_at(matrices, 0.98 * threshold, rotating), 8)
    above = modes(system_at(matrices, 1.02 * threshold, rotating), 8)
    assert below.eigenvalues.real.max() <= 0 < above.eigenvalues.real.max()


def test_stationary_damping_has_no_threshold(coarse):
    model, matrices = coarse
    assert stability_threshold(matrices, damping_spec(model, "stationary"),
                               model.speed_max) is None


def test_mac_of_circular_modes():
    forward = np.array([[1.0], [-1j]])
    backward = np.array([[1.0], [1j]])
    # Two-entry vectors of 0, +-1, +-1j: a few exact flops.
    assert mac_matrix(forward, forward)[0, 0] == pytest.approx(1.0, rel=1e-15)
    assert mac_matrix(forward, backward)[0, 0] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("speeds", [[0.0], [0.0, 0.0, 1.0], [2.0, 1.0]],
                         ids=["one", "repeated", "decreasing"])
def test_sweep_rejects_bad_speed_grids(matrices, model, speeds):
    with pytest.raises(ValueError, match="strictly increasing"):
        sweep(matrices, speeds, damping_spec(model), options=SweepOptions(count=2))


def _lightly_damped_window(center: float, half_width: float):
    """Eigenvalues of a 50 Hz mode damped D = 1.6e-4 except in a window of speeds where
    it grows, and of a well-damped mode."""
    def eigenvalues(speed):
        alpha = -0.05 + 0.3 * np.exp(-((speed - center) / half_width) ** 2)
        return np.array([alpha + 2j * np.pi * 50.0, -20.0 + 800.0j])
    return eigenvalues


def test_stability_scan_finds_a_window_narrower_than_its_grid():
    """Unstable only within about 10 rad/s of 341 rad/s, between the grid speeds 332.5
    and 350: a plain grid sees a stable mode at every speed; the scan refines where the
    mode is near the limit and brackets the window's lower edge."""
    eigenvalues = _lightly_damped_window(341.0, 4.0)
    grid = np.linspace(0.0, 700.0, 41)
    assert max(eigenvalues(w).real.max() for w in grid) < 0
    scan = scan_stability(eigenvalues, 700.0, ScanOptions(grid=41, xtol=1e-9))
    # The edge where alpha = growth_tolerance * |lambda| = 3e-7 1/s, not 0.
    edge = 341.0 - 4.0 * np.sqrt(np.log(0.3 / (0.05 + 1e-9 * 2 * np.pi * 50.0)))
    # Brent's method to xtol = 1e-9 of the bracket's upper end (350 rad/s).
    assert scan.threshold == pytest.approx(edge, rel=1e-8)
    assert scan.grid_step == 17.5 and scan.resolution < 17.5 / 4


def test_stability_scan_reports_a_stable_model_and_its_resolution():
    stable = scan_stability(lambda w: np.array([-5.0 + 300j]), 700.0)
    assert stable.threshold is None
    assert stable.resolution == stable.grid_step == 17.5  # never near the limit
    near = scan_stability(lambda w: np.array([-0.01 + 300j]), 700.0, ScanOptions(
        resolution=1e-2))
    assert near.threshold is None and near.resolution == 8.75  # halved once: floor 7


def test_round_off_growth_of_an_undamped_mode_is_not_instability():
    """A mode without damping is computed with alpha of round-off, either sign; a
    damped-bearing model with an undamped shaft would otherwise be unstable at rest."""
    scan = scan_stability(lambda w: np.array([1e-12 + 330j, -3.0 + 900j]), 700.0)
    assert scan.threshold is None
    growing = scan_stability(lambda w: np.array([1e-12 + 330j, 2e-3 + 0j]), 700.0)
    assert growing.threshold == 0.0  # a real eigenvalue grows however slowly
