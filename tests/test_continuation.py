"""The Campbell sweep by mode continuation: every tracked value is the full model's
eigenvalue (against a dense solution of the state matrix at every speed), branches keep
their identity (against the per-speed solve matched by MAC), lateral pairs are tracked
whole, and a step that fails its checks is halved or reported."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import shaft_model
from wheelset.fe.assembly import assemble, damping_spec, speed_terms, system_at
from wheelset.fe.campbell import SweepOptions, sweep, whole_pairs
from wheelset.fe.continuation import ContinuationOptions, continue_branches
from wheelset.fe.eigen import EigenOptions, modes, state_matrix
from wheelset.exceptions import EigenSolverError
from wheelset.fe.model import parse_model

SPEEDS = np.linspace(0.0, 700.0, 15)


def dense_nearest(matrices, speed, damping, frame, values):
    """For each tracked value, the nearest eigenvalue of a dense solution; and ``rho``
    [1/s], the spectral radius of the state matrix solved."""
    everything = sla.eigvals(state_matrix(system_at(matrices, speed, damping, frame)))
    nearest = everything[np.argmin(np.abs(everything[None, :] - values[:, None]), axis=1)]
    return nearest, np.abs(everything).max()


def assert_dense(campbell, matrices, damping, frame="inertial"):
    """Every tracked value within ``100*eps*rho`` of the dense one: Newton converges to
    the full model's eigenvalue at round-off, and the dense solution is off by a few
    ``eps*rho`` (measured 3.4 on five BLAS kernels; the old ``1e-8*|lambda|`` allowed 16
    for the slowest branch, 200 1/s, with ``rho`` = 5.7e8 1/s of the damped model)."""
    for speed, values in zip(campbell.speeds, campbell.eigenvalues):
        elastic = values[values != 0]
        nearest, rho = dense_nearest(matrices, speed, damping, frame, elastic)
        round_off = 100 * np.finfo(float).eps * rho
        assert np.all(np.abs(elastic - nearest) <= round_off), f"at {speed} rad/s"


@pytest.mark.parametrize("frame", ["inertial", "rotating"])
@pytest.mark.parametrize("reading", ["rotating", "stationary", "none"])
def test_speed_terms_are_system_at(default_model, default_matrices, frame, reading):
    damping = damping_spec(default_model, reading)
    terms = speed_terms(default_matrices, damping, frame)
    for speed in (0.0, 350.0, -700.0):
        system = system_at(default_matrices, speed, damping, frame)
        C = (terms.C0 + speed * terms.C1).toarray()
        K = (terms.K0 + speed * terms.K1 + speed**2 * terms.K2).toarray()
        for got, want in ((C, system.C.toarray()), (K, system.K.toarray())):
            # At most three terms an entry: a few eps of the largest (measured 0.5 eps).
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


@pytest.fixture(scope="module")
def continued(default_model, default_matrices):
    damping = damping_spec(default_model, "model")
    return sweep(default_matrices, SPEEDS, damping)


def test_continued_values_are_dense_eigenvalues(default_model, default_matrices, continued):
    assert_dense(continued, default_matrices, damping_spec(default_model, "model"))


def test_continued_branches_are_the_solved_and_matched_ones(default_model, default_matrices,
                                                            continued):
    solved = sweep(default_matrices, SPEEDS, damping_spec(default_model, "model"),
                   options=SweepOptions(method="solve"))
    assert solved.kinds == continued.kinds
    # The solved sweep is Arnoldi's, whose error grows with |lambda - shift|: measured
    # 3.7e-9 relative at most (the continued values are within 3.4 eps*rho of dense ones).
    np.testing.assert_allclose(continued.eigenvalues, solved.eigenvalues, rtol=1e-7)
    # 50 rad/s steps: MAC 0.9995 at least (measured); a lost branch has MAC near 0.
    assert continued.mac.min() > 0.99


def test_the_default_branch_count_keeps_lateral_pairs_whole(continued):
    """Eight at rest would end on the forward half of the third pair (404 Hz)."""
    assert len(continued.kinds) == 9
    assert continued.kinds.count("forward") == continued.kinds.count("backward") == 3
    assert whole_pairs(continued.eigenvalues[0], 8) == 9
    assert whole_pairs(continued.eigenvalues[0], 7) == 7


def test_rotating_frame_continuation(default_model, default_matrices):
    damping = damping_spec(default_model, "model")
    campbell = sweep(default_matrices, SPEEDS, damping, frame="rotating")
    assert_dense(campbell, default_matrices, damping, frame="rotating")


def test_timoshenko_and_anisotropic_bearings(default_data):
    data = copy.deepcopy(default_data)
    data["shaft"] = {"theory": "timoshenko"}
    data["bearings"][0]["vertical_stiffness"] = 2e8  # the pairs split at rest
    data["bearings"][1]["vertical_stiffness"] = 2e8
    model = parse_model(data)
    matrices = assemble(model)
    damping = damping_spec(model, "model")
    assert_dense(sweep(matrices, SPEEDS, damping), matrices, damping)


@pytest.mark.parametrize("min_mac, halved", [(0.9, False), (0.999, True)],
                         ids=["one-step", "halved"])
def test_a_coarse_grid_ends_on_the_same_branches(default_model, default_matrices, continued,
                                                 min_mac, halved):
    """0 to 700 rad/s in one step: the shapes change (MAC down to 0.92), a strict
    ``min_mac`` halves the step until each part passes, and either way every branch
    ends where the fine sweep ends."""
    damping = damping_spec(default_model, "model")
    first = modes(system_at(default_matrices, 0.0, damping), 9, EigenOptions())
    result = continue_branches(speed_terms(default_matrices, damping), np.array([0.0, 700.0]),
                               first.eigenvalues, first.shapes,
                               ContinuationOptions(min_mac=min_mac))
    assert (result.halvings > 0) == halved
    assert result.mac.min() >= min_mac
    # Both converged by Newton on the same model: equal to its floor, measured 1.4e-10.
    np.testing.assert_allclose(result.eigenvalues[-1], continued.eigenvalues[-1], rtol=1e-8)


def test_a_step_that_cannot_pass_its_checks_is_reported():
    model = shaft_model(elements=8, bearings=[{"name": "a", "position": 0.0,
                                               "radial_stiffness": 1e9},
                                              {"name": "b", "position": 1.0,
                                               "radial_stiffness": 1e9}])
    options = SweepOptions(count=4, continuation=ContinuationOptions(min_mac=1.5,
                                                                     max_halvings=2))
    with pytest.raises(EigenSolverError, match="mode continuation lost a branch"):
        sweep(assemble(model), [0.0, 100.0], damping_spec(model, "none"), options=options)


def test_sweep_method_is_checked():
    with pytest.raises(ValueError, match="SweepOptions.method"):
        SweepOptions(method="fast")
