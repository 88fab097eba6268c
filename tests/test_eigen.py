"""Complex eigen-analysis: frame identity, damping physics, solver agreement."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from conftest import ARNOLDI, DENSE, model_modes, of_kind
from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.eigen import EigenOptions, modes, state_matrix, zero_eigenvalues
from wheelset.fe.elements import DOFS_PER_NODE, PSI, THETA, V, W
from wheelset.exceptions import EigenSolverError, FrameError
from wheelset.fe.model import parse_model

SPEEDS = [pytest.param(w, id=f"W={w:g}") for w in (150.0, 450.0, 700.0)]
DAMPINGS = ["rotating", "stationary"]

#: R x = i*kappa*x of each kind of mode.
KAPPA = {"forward": 1, "backward": -1, "torsional": 0, "axial": 0}


def coarse_data(default_data, **bearing_changes) -> dict:
    data = copy.deepcopy(default_data)
    data["mesh"]["max_element_length"] = 0.25
    for b in data["bearings"]:
        b.update(bearing_changes)
    return data


@pytest.fixture(scope="module")
def damped_bearings_model(default_data):
    """The default wheelset, coarse mesh, with (stationary) bearing damping as well."""
    return parse_model(coarse_data(default_data, radial_damping=2e5))


@pytest.mark.parametrize("damping", DAMPINGS)
@pytest.mark.parametrize("speed", SPEEDS)
def test_rotating_frame_eigenvalues_are_the_fixed_ones_shifted(damped_bearings_model,
                                                               speed, damping):
    """lambda_rot = lambda_fixed - i*kappa*W: lateral modes shift by the spin speed,
    torsional and axial ones do not, and the real parts (stability) are the same."""
    fixed = model_modes(damped_bearings_model, speed, count=14, damping=damping)
    matrices = assemble(damped_bearings_model)
    rotating = sla.eigvals(state_matrix(system_at(
        matrices, speed, damping_spec(damped_bearings_model, damping), "rotating")))
    assert set(KAPPA) <= set(fixed.kinds), fixed.kinds
    # Two dense solutions, each off by a few eps*rho (rho = 3.9e8 1/s, the damped state
    # matrix's spectral radius): measured 4.9 eps*rho apart on five BLAS kernels, where
    # the old 1e-8*|lambda| allowed 23 for the lowest mode.
    round_off = 100 * np.finfo(float).eps * np.abs(rotating).max()
    for lam, kind in zip(fixed.eigenvalues, fixed.kinds):
        if kind == "rigid":
            continue
        predicted = lam - 1j * KAPPA[kind] * speed
        nearest = rotating[np.argmin(np.abs(rotating - predicted))]
        assert abs(nearest - predicted) <= round_off, (kind, lam, nearest)


@pytest.mark.parametrize("key", ["longitudinal_stiffness", "vertical_stiffness"])
def test_anisotropic_bearings_refuse_the_rotating_frame(default_data, key):
    model = parse_model(coarse_data(default_data, **{key: 3e12}))
    matrices = assemble(model)
    assert not matrices.isotropic
    with pytest.raises(FrameError, match="isotropic"):
        system_at(matrices, 100.0, damping_spec(model), "rotating")
    inertial = modes(system_at(matrices, 100.0, damping_spec(model)), 4, DENSE)
    assert np.all(np.isfinite(inertial.eigenvalues))
    assert issubclass(FrameError, ValueError)


def quarter_turn(n_nodes: int) -> np.ndarray:
    """The lateral DOFs turned a quarter about the axle: ``(v, w) -> (-w, v)`` and
    ``(theta, psi) -> (-psi, theta)`` at every node, written here from the DOF layout."""
    turn = np.zeros((DOFS_PER_NODE * n_nodes,) * 2)
    for first in range(0, turn.shape[0], DOFS_PER_NODE):
        turn[first + V, first + W], turn[first + W, first + V] = -1.0, 1.0
        turn[first + THETA, first + PSI], turn[first + PSI, first + THETA] = -1.0, 1.0
    return turn


def test_bearings_with_equal_directional_stiffnesses_are_isotropic(default_data):
    """Equal longitudinal and vertical stiffnesses (soft, 2e8 N/m, so that the bearings
    shape the lateral modes) make the radial bearing of that stiffness: the stiffness
    commutes with a quarter turn about the axle, the rotating frame is admitted, and at
    rest the two lateral planes' eigenvalues are equal; 2e8 against 3e8 N/m is none of it."""
    def check(longitudinal, vertical):
        model = parse_model(coarse_data(default_data, longitudinal_stiffness=longitudinal,
                                        vertical_stiffness=vertical))
        matrices = assemble(model)
        K = matrices.K.toarray()
        turn = quarter_turn(K.shape[0] // DOFS_PER_NODE)
        # Exact sums of the same entries either way; a few ulps of the largest allowed.
        commutes = np.abs(turn @ K - K @ turn).max() <= 8 * np.finfo(float).eps * abs(K).max()
        at_rest = system_at(matrices, 0.0, damping_spec(model))
        # The damped state matrix's spectral radius (stiffness-proportional damping puts
        # it at b*rho_K^2, 3.9e8 1/s here) scales the dense solver's round-off.
        rho = np.abs(sla.eigvals(state_matrix(at_rest))).max()
        return model, matrices, commutes, modes(at_rest, 12, DENSE), rho

    def plane_split(at_rest, rho):
        """Largest |difference| of the lateral eigenvalues taken in sorted pairs, against
        the dense solver's splitting of a double eigenvalue (2 n eps rho, conftest)."""
        lateral = np.array([lam for lam, k in zip(at_rest.eigenvalues, at_rest.kinds)
                            if k not in ("rigid", "torsional", "axial")])[:8]
        split = 2 * at_rest.shapes.shape[0] * np.finfo(float).eps * rho
        return np.abs(lateral[0::2] - lateral[1::2]).max() / split

    model, matrices, commutes, at_rest, rho = check(2e8, 2e8)
    assert matrices.isotropic and commutes
    system_at(matrices, 100.0, damping_spec(model), "rotating")  # admitted, no FrameError
    assert set(at_rest.kinds) >= {"forward", "backward"}
    assert plane_split(at_rest, rho) <= 1.0  # the two planes' eigenvalues equal

    model, matrices, commutes, at_rest, rho = check(2e8, 3e8)
    assert not matrices.isotropic and not commutes
    assert plane_split(at_rest, rho) > 1e3  # 9.6 rad/s apart at the first pair


@pytest.mark.parametrize("speed", [0.0, 350.0, 700.0], ids=["W=0", "W=350", "W=700"])
def test_torsional_damping_coefficient_is_b_omega_over_2(default_model, speed):
    """Torsion has no gyroscopic or circulatory coupling (R x = 0), so it is a single
    DOF with damping b*K: D = b*omega/2 with omega = |lambda|, the undamped frequency."""
    b = default_model.damping.stiffness_coefficient
    mode_set = model_modes(default_model, speed, count=6, damping="model", options=ARNOLDI)
    torsion = [(lam, d) for lam, d, k in zip(mode_set.eigenvalues, mode_set.damping_ratio,
                                             mode_set.kinds) if k == "torsional"]
    assert torsion, mode_set.kinds
    # Exact for one DOF: what remains is Arnoldi's error in alpha = -d*|lambda|, measured
    # 1.7e-11 of it (7e-13 of |lambda|) at most on five BLAS kernels.
    for lam, d in torsion:
        assert abs(d - b * abs(lam) / 2) <= 1e-10 * d


def first_forward(matrices, model, speed, damping):
    mode_set = modes(system_at(matrices, speed, damping_spec(model, damping)), 6, ARNOLDI)
    return of_kind(mode_set, "forward")[0]


def test_rotating_damping_makes_the_forward_whirl_unstable_at_700(default_model,
                                                                  default_matrices):
    lam = first_forward(default_matrices, default_model, 700.0, "rotating")
    assert lam.real > 0
    assert lam.imag < 700.0, "unstable only above its critical speed"


def test_rotating_damping_threshold_is_the_forward_critical_speed(default_model,
                                                                  default_matrices):
    """At the critical speed the forward orbit is frozen in the material, so the
    material damping does no work: alpha changes sign exactly there."""
    def mistuning(speed):
        return first_forward(default_matrices, default_model, speed, "none").imag - speed

    critical = brentq(mistuning, 100.0, 700.0, xtol=1e-9)
    alpha = [first_forward(default_matrices, default_model, w, "rotating").real
             for w in (0.99 * critical, critical, 1.01 * critical)]
    assert alpha[0] < 0 < alpha[2]
    # alpha changes by 0.022 1/s per rad/s here: 1e-8*W places its zero within 5e-7 of W;
    # brentq's 1e-9 rad/s and Arnoldi's round-off in alpha (measured 8e-9 1/s) are below.
    assert abs(alpha[1]) < 1e-8 * critical


@pytest.mark.parametrize("model_name", ["default", "coarse-default"])
def test_stationary_damping_is_stable_at_every_speed(model_name, default_model,
                                                     coarse_default_model):
    """Every computed mode (all of them for the coarse mesh) has alpha <= 0 over a sweep
    to 700 rad/s: damping that does not turn with the shaft cannot feed the whirl."""
    model = {"default": default_model, "coarse-default": coarse_default_model}[model_name]
    matrices = assemble(model)
    options, count = (ARNOLDI, 10) if model_name == "default" else (DENSE, matrices.n_dof)
    for speed in np.linspace(0.0, 700.0, 15):
        mode_set = modes(system_at(matrices, speed, damping_spec(model, "stationary")),
                         count, options)
        assert mode_set.eigenvalues.real.max() <= 0.0, speed


@pytest.fixture(scope="module", params=[0.0, 700.0], ids=["W=0", "W=700"])
def both_solvers(request, default_model, default_matrices):
    system = system_at(default_matrices, request.param, damping_spec(default_model))
    return modes(system, 8, DENSE), modes(system, 8, ARNOLDI)


def test_dense_and_arnoldi_agree(both_solvers):
    dense, arnoldi = both_solvers
    assert dense.kinds == arnoldi.kinds
    scale = np.maximum(np.abs(dense.eigenvalues), 1.0)
    # Dense: a few eps*rho (rho = 5.7e8 1/s with the damping), 6e-10 of the lowest
    # |lambda|; Arnoldi's error grows with |lambda - shift|: measured 1.2e-9 at most.
    assert np.max(np.abs(arnoldi.eigenvalues - dense.eigenvalues) / scale) < 1e-8


def test_dense_and_arnoldi_find_the_same_shapes(both_solvers):
    dense, arnoldi = both_solvers
    for x, y, kind in zip(dense.shapes.T, arnoldi.shapes.T, dense.kinds):
        mac = abs(np.vdot(x, y)) ** 2 / (np.vdot(x, x).real * np.vdot(y, y).real)
        # 1 - MAC is the squared angle between the shapes, (eps*rho/gap)^2: measured 2e-14
        # at most; 1e-12 still sees an angle of 1e-6 (the old 1e-8: only 1e-4).
        assert mac > 1 - 1e-12, kind


def test_a_mode_does_not_depend_on_how_many_are_asked_for(default_model, default_matrices):
    """At zero speed the lateral modes are degenerate pairs; a count that cuts a pair in
    two still gets a circular (forward) mode, not an arbitrary mix of the pair."""
    system = system_at(default_matrices, 0.0, damping_spec(default_model))
    fewer, more = modes(system, 8, DENSE), modes(system, 9, DENSE)
    assert fewer.kinds == more.kinds[:8] and fewer.kinds[-2:] == ("axial", "forward")
    # One dense solution, the cut pair circularised whole either way: equal to the bit
    # (measured); 1e-9 of the unit largest entry allows a reordered sum, not a mixed pair.
    np.testing.assert_allclose(fewer.shapes, more.shapes[:, :8], atol=1e-9)


def test_modes_are_ordered_by_magnitude_one_of_each_pair(both_solvers):
    dense, _ = both_solvers
    lam = dense.eigenvalues
    assert len(dense) == 8
    assert np.all(np.diff(np.abs(lam)) >= 0) and np.all(lam.imag >= 0)
    # The definitions themselves, one or two flops: a few eps.
    np.testing.assert_allclose(dense.frequency_hz, lam.imag / (2 * np.pi), rtol=1e-15)
    nonzero = lam != 0
    np.testing.assert_allclose(dense.damping_ratio[nonzero],
                               -lam.real[nonzero] / np.abs(lam[nonzero]), rtol=1e-15)


def _spin_spring(system, stiffness: float, node: int = 10):
    """The system with a torsion spring [N m/rad] from one node to ground added."""
    import scipy.sparse as sp
    from dataclasses import replace

    n = system.M.shape[0]
    spring = sp.csr_matrix(([stiffness], ([6 * node + 3], [6 * node + 3])), shape=(n, n))
    return replace(system, K=(system.K + spring).tocsr())


@pytest.mark.parametrize("rate", [0.01, 0.003], ids=["1e-2", "3e-3"])
def test_a_slowly_growing_real_mode_is_not_taken_for_the_rigid_spin(default_model,
                                                                    default_matrices, rate):
    """A torsion spring of negative stiffness -k makes the spin diverge at
    lambda = +sqrt(k/I): a real eigenvalue far below the old |lambda| < 0.05 rad/s that
    was taken for the rigid spin.  It must be reported as computed, and its growth seen."""
    from wheelset.fe.campbell import max_growth_rate

    system = system_at(default_matrices, 300.0, damping_spec(default_model))
    spin = system.rigid_motions[:, 1]
    inertia = spin @ (system.M @ spin)
    diverging = _spin_spring(system, -rate**2 * inertia)
    found = modes(diverging, 4, DENSE)
    assert "rigid" not in found.kinds
    growing = found.eigenvalues[found.eigenvalues.real > 0]
    assert len(growing) == 1 and growing[0].imag == 0
    # The pair +-sqrt(k/I) is nearly defective: round-off in the state matrix moves
    # lambda^2 by c*eps*rho (rho = 5.7e8 1/s), c measured up to 8 on five BLAS kernels
    # (the old 2e-6 was 16); the unperturbed spin's pair splits by 2*sqrt(c*eps*rho) alike.
    rho = np.abs(sla.eigvals(state_matrix(diverging))).max()
    assert abs(growing[0].real ** 2 - rate**2) < 30 * np.finfo(float).eps * rho
    # And the free spin of the model itself is one exact rigid mode.
    plain = modes(system, 4, DENSE)
    assert plain.kinds[0] == "rigid" and plain.eigenvalues[0] == 0
    assert "rigid" not in plain.kinds[1:]
    assert max_growth_rate(default_matrices, 300.0, damping_spec(default_model)) < 0


@pytest.mark.parametrize("mass_coefficient, zeros", [(0.0, 2), (2.0, 1)],
                         ids=["undamped-spin", "mass-proportional"])
def test_zero_eigenvalue_count_follows_the_structure(default_data, mass_coefficient,
                                                     zeros):
    """The free spin is a Jordan pair of zeros when nothing damps it, a single zero and a
    decaying real mode (lambda = -a * I_shaft / I_total to first order in a) under
    mass-proportional damping."""
    data = coarse_data(default_data)
    data["damping"]["mass_coefficient"] = mass_coefficient
    model = parse_model(data)
    system = system_at(assemble(model), 200.0, damping_spec(model))
    rigid, count = zero_eigenvalues(system)
    assert rigid.shape[1] == 1 and count == zeros
    found = modes(system, 3, DENSE)
    assert found.kinds[0] == "rigid"
    if mass_coefficient:
        spin = system.rigid_motions[:, 1]
        shaft = assemble(model).M_shaft
        rate = -mass_coefficient * (spin @ (shaft @ spin)) / (spin @ (system.M @ spin))
        real = found.eigenvalues[found.eigenvalues.imag == 0][1:]
        # The decaying root sits beside the spin's zero: lambda^2 + r*lambda + delta = 0,
        # so a round-off stiffness delta ~ eps*rho(A) (the balanced dense solver's
        # backward error; rho the spectral radius, 3.9e8 1/s here) moves it by delta/r:
        # 1.4e-4 relative.  The neglected second order in a (the spin's coupling to the
        # torsion modes, sum (d_0k/omega_k)^2) is 4e-10 here, far below that.
        rho = np.abs(sla.eigvals(state_matrix(system))).max()
        assert real[0].real == pytest.approx(rate, rel=10 * np.finfo(float).eps * rho / rate**2)


def test_arnoldi_does_not_switch_solvers_silently(coarse_default_model):
    system = system_at(assemble(coarse_default_model), 100.0,
                       damping_spec(coarse_default_model))
    n_states = 2 * system.M.shape[0]
    with pytest.raises(EigenSolverError, match="method='dense' or 'auto'"):
        modes(system, n_states // 2 - 2, EigenOptions(method="arnoldi"))
    auto = modes(system, n_states // 2 - 2, EigenOptions(method="auto", dense_limit=0))
    assert len(auto) == n_states // 2 - 2
