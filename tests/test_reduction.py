"""Modal reduction: convergence, static correction, reciprocity, gyroscopic split and
stability threshold against the full model, ports, and requests that cannot be met."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.campbell import ScanOptions, stability_threshold
from wheelset.fe.eigen import EigenOptions, modes
from wheelset.exceptions import ReductionError
from wheelset.fe.model import parse_model
from wheelset.fe.ports import contact_kinematics
from wheelset.reduction import (ReductionOptions, full_frequency_response, full_static_gain,
                                gain_error, reduce_model, reduced_stability_threshold,
                                rigid_body_modes)

MODEL_FILE = Path(__file__).resolve().parents[1] / "models" / "ru1sh_wheelset.toml"
DENSE = EigenOptions(method="dense")
MODAL_ONLY = dict(static_correction=False, augmentation=False)


def coarse(**changes) -> dict:
    """The default model's data on a coarse mesh (fast), with top-level tables changed."""
    data = tomllib.loads(MODEL_FILE.read_text())
    data["mesh"]["max_element_length"] = 0.15
    for key, value in changes.items():
        data[key] = value
    return data


@pytest.fixture(scope="module")
def model():
    return parse_model(coarse())


@pytest.fixture(scope="module")
def matrices(model):
    return assemble(model)


@pytest.fixture(scope="module")
def reduction(model, matrices):
    return reduce_model(model, ReductionOptions(), matrices)


def full_modes(model, matrices, speed, count=10):
    found = modes(system_at(matrices, speed, damping_spec(model)), count, DENSE)
    keep = [k != "rigid" for k in found.kinds]
    return found.eigenvalues[keep], np.array(found.kinds)[keep]


def nearest_error(full, reduced):
    return np.array([np.min(np.abs(reduced - lam)) / abs(lam) for lam in full])


def test_eigenvalues_converge_as_modes_are_added(model, matrices):
    """Pure modal truncation at top speed: the first forward and backward whirl converge
    as bending pairs are added (counts 2, 8, 12 keep 1, 3 and 5 pairs)."""
    speed = model.speed_max
    full, kinds = full_modes(model, matrices, speed)
    whirl = full[np.isin(kinds, ("forward", "backward"))][:2]
    pairs, errors = np.array([1, 3, 5]), []
    for count in (2, 8, 12):
        r = reduce_model(model, ReductionOptions(modes=count, **MODAL_ONLY), matrices)
        errors.append(nearest_error(whirl, r.reduced.eigenvalues(speed)).max())
    rate = np.polyfit(np.log(pairs), np.log(errors), 1)[0]
    assert np.all(np.diff(errors) < 0), errors
    assert rate < -2.0, f"observed rate {rate:.2f} (errors {errors})"  # measured -3.85
    # the augmentation vectors restore the gyroscopic coupling of the omitted modes: the
    # truncation error left is 5.1e-8 (measured), round-off eps*rho/|lambda| is 4e-10
    r = reduce_model(model, ReductionOptions(modes=2), matrices)
    assert nearest_error(whirl, r.reduced.eigenvalues(speed)).max() < 1e-6


def test_static_correction_makes_static_gain_exact(model, matrices, reduction):
    exact = full_static_gain(reduction)
    # The report's static target; the correction vectors are the full model's static
    # solutions, so what is left is the projection's round-off (measured 2.8e-10).
    assert gain_error(exact, reduction.reduced.static_gain()) < 1e-8
    without = reduce_model(model, ReductionOptions(**MODAL_ONLY), matrices)
    error = gain_error(exact, without.reduced.static_gain())
    assert error > 1e-4, "modal truncation alone should miss the static gain visibly"  # 0.70


def test_reciprocity_at_rest_without_damping():
    m = parse_model(coarse(damping={"mass_coefficient": 0.0, "stiffness_coefficient": 0.0}))
    r = reduce_model(m)
    # Force and torque inputs against the displacement and torsion outputs at the same
    # points, in the same order: d_w_x, d_w_y, d_w_z (F_w_*), phi_w (T_w), per wheel.
    wheels = ("left_wheel", "right_wheel")
    outputs = [f"{kind}_{w}{axis}" for w in wheels
               for kind, axis in (("d", "_x"), ("d", "_y"), ("d", "_z"), ("phi", ""))]
    inputs = [f"{kind}_{w}{axis}" for w in wheels
              for kind, axis in (("F", "_x"), ("F", "_y"), ("F", "_z"), ("T", ""))]
    d = [r.reduced.output_index(n) for n in outputs]
    u = [r.reduced.input_index(n) for n in inputs]
    for H in (r.reduced.frequency_response(0.0, [0.0, 30.0, 120.0]),
              full_frequency_response(r, 0.0, [0.0, 30.0, 120.0])):
        block = H[:, d, :][:, :, u]
        scale = np.abs(block).max()
        # Symmetric in exact arithmetic; the full model's solve leaves eps times K's
        # condition on the elastic motions (8.5e7) at most: measured 1.4e-12 of the peak.
        np.testing.assert_allclose(block, np.swapaxes(block, 1, 2), atol=1e-10 * scale)


def test_gyroscopic_split_matches_full(model, matrices, reduction):
    speed = model.speed_max
    full, kinds = full_modes(model, matrices, speed)
    lam = reduction.reduced.eigenvalues(speed)
    whirl = np.isin(kinds, ("forward", "backward"))
    # Truncation error measured 6.6e-8; round-off eps*rho/|lambda| is 4e-10.
    assert nearest_error(full[whirl][:4], lam).max() < 1e-6
    fw, bw = full[kinds == "forward"][0], full[kinds == "backward"][0]
    assert fw.imag > bw.imag  # the gyroscopic split: forward stiffens, backward softens


def test_stability_threshold_matches_full(model, matrices, reduction):
    scan = ScanOptions(grid=11)
    full = stability_threshold(matrices, damping_spec(model), model.speed_max, 10, DENSE,
                               scan)
    reduced = reduced_stability_threshold(reduction.reduced, model.speed_max, scan)
    assert full is not None and reduced is not None
    # Each threshold to Brent's xtol, 1e-6 of its bracket's upper end (700 rad/s at most:
    # 1.6e-6 of the 454 rad/s threshold); the truncation error is 3e-8 (measured).
    assert abs(reduced - full) / full < 5e-6


def test_rigid_body_modes(model, matrices):
    assert rigid_body_modes(matrices).shape[1] == 1  # the spin; the left bearing holds u
    bearings = coarse()["bearings"]
    for b in bearings:
        b["axial_stiffness"] = 0.0
    free = parse_model(coarse(bearings=bearings))
    assert rigid_body_modes(assemble(free)).shape[1] == 2  # spin and axial translation
    r = reduce_model(free)
    # As in the static-correction test: the report's target, measured 8.6e-11.
    assert gain_error(full_static_gain(r), r.reduced.static_gain()) < 1e-8


def test_inertia_relief_measures_twist_from_the_mean_spin(matrices, reduction):
    """The basis is M-orthogonal to the rigid spin; a longitudinal force on the left wheel
    (a net torque) twists the left wheel forward and the right one back from the mean."""
    basis = reduction.basis
    overlap = basis.rigid.T @ (matrices.M @ basis.vectors)
    # Projecting the spin out cancels a vector's rigid part: round-off of eps times the
    # cancelled part, measured 1.5e-12 of the largest entry.
    assert np.abs(overlap).max() < 1e-10 * np.abs(basis.vectors).max()
    red = reduction.reduced
    gain = red.static_gain()[:, red.input_index("F_left_wheel_x")]
    assert gain[red.output_index("phi_left_wheel")] > 0 > gain[red.output_index("phi_right_wheel")]


@pytest.mark.parametrize("dofs, expected", [
    ((1, 1.0), (1.0, 0.0, 0.0)),  # axle v: track x
    ((0, 1.0), (0.0, -1.0, 0.0)),  # axle u: against track y
    ((2, 1.0), (0.0, 0.0, 1.0)),  # axle w: track z
    ((3, 1e-3), (0.5e-3, 0.0, 0.0)),  # twist: the contact point moves along x_t
    ((4, 1e-3), (0.0, 0.5e-3, -0.1e-3)),  # theta: lateral and vertical
    ((5, 1e-3), (0.1e-3, 0.0, 0.0)),  # psi: longitudinal
], ids=["v", "u", "w", "phi", "theta", "psi"])
def test_contact_kinematics(dofs, expected):
    q = np.zeros(6)
    q[dofs[0]] = dofs[1]
    # One product an entry: an ulp of 1e-3 is 2e-19.
    np.testing.assert_allclose(contact_kinematics(0.5, 0.1) @ q, expected, atol=1e-15)


@pytest.mark.parametrize("data, options, message", [
    (coarse(), ReductionOptions(fmax=10.0), "below the first elastic mode"),
    (coarse(), ReductionOptions(modes=10_000), "elastic modes"),
    (coarse(), ReductionOptions(modes=1), "splits the lateral pair"),
    (coarse(), ReductionOptions(fmax=-1.0), "fmax"),
    (coarse(disks=[dict(d, rolling_radius=None) for d in coarse()["disks"]]), ReductionOptions(),
     "no wheel"),
], ids=["fmax-too-low", "modes-beyond-dofs", "split-pair", "negative-fmax", "no-wheels"])
def test_bad_requests_fail_clearly(data, options, message):
    for disk in data.get("disks", []):
        if disk.get("rolling_radius", 0) is None:
            del disk["rolling_radius"], disk["contact_offset"]
    with pytest.raises(ReductionError, match=message):
        reduce_model(parse_model(data), options)


@pytest.mark.parametrize("extra, code, expected", [
    ((), 0, "every target met"),
    (("--modes", "2", "--no-augmentation", "--no-static-correction"), 1, "TARGET MISSED"),
], ids=["default-meets-targets", "modal-truncation-misses"])
def test_reduce_command_exit_status(tmp_path, capsys, extra, code, expected):
    import argparse

    from wheelset.cli.reduce import add_reduce_command

    text = MODEL_FILE.read_text().replace("max_element_length = 0.05",
                                          "max_element_length = 0.15")
    path = tmp_path / "coarse.toml"
    path.write_text(text)
    parser = argparse.ArgumentParser()
    add_reduce_command(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["reduce", str(path), "--quiet", "--no-plots", "--report-dir",
                              str(tmp_path), *extra])
    assert args.handler(args) == code
    captured = capsys.readouterr()
    assert expected in captured.out + captured.err
    assert (tmp_path / "ru1sh_reduced.npz").exists()
    assert "| quantity |" in (tmp_path / "ru1sh_reduction.md").read_text()


def test_mode_comparison_is_one_to_one():
    """Two full modes near one reduced eigenvalue: the second gets none (infinite error,
    a missed target), instead of sharing the first one's."""
    from wheelset.reduction import compare_modes

    full = np.array([-2.0 + 400j, -2.0 + 401j])
    reduced = np.array([-2.0 + 400.5j, -2.0 - 400.5j])
    rows = compare_modes(full, ("forward", "backward"), reduced, 100.0, band=500.0,
                         decay_floor=1e-3)
    assert sorted(r.frequency_error for r in rows)[0] <= 0.5 / 400
    assert sorted(r.frequency_error for r in rows)[1] == np.inf
    assert all(r.checked for r in rows)


# --------------------------------------------------------------------------- free supports

@pytest.fixture(scope="module")
def free_reduction(model):
    return reduce_model(model, ReductionOptions(supports="free"))


def test_free_variant_ports_and_name(free_reduction):
    reduced = free_reduction.reduced
    assert reduced.metadata["model_name"] == "ru1sh_free"
    assert reduced.rigid_coordinates == 5  # three translations, two tilts; not the spin
    journals = [f"F_{b}_{a}" for b in ("left_bearing", "right_bearing") for a in "xyz"]
    assert reduced.input_names[-6:] == tuple(journals)
    for b in ("left_bearing", "right_bearing"):
        for kind, unit in (("d", "m"), ("v", "m/s")):
            for a in "xyz":
                assert reduced.output_units[reduced.output_index(f"{kind}_{b}_{a}")] == unit
    assert not any(n.startswith("F_") for n in reduced.output_names)


@pytest.mark.parametrize("speed", [-350.0, 0.0, 350.0], ids=["W=-350", "W=0", "W=350"])
def test_free_variant_wheel_rotations_and_moments_are_the_full_models(model, free_reduction,
                                                                      speed):
    """The free variant's wheel ports ``M_{wheel}_{x,z}`` (in) and ``theta_``,
    ``psi_{wheel}`` with their rates (out) against the full free finite-element model's
    receptance written out here: a moment about the track's x axis (the axle's y) loads
    the wheel node's theta, one about z (the axle's z) its psi, and the outputs read the
    same DOFs and i*Omega times them, at 15 and 60 Hz (between the rigid-body motions and
    the band), both wheels, at rest and spinning either way."""
    from wheelset.fe.elements import DOFS_PER_NODE, PSI, THETA

    reduced = free_reduction.reduced
    matrices = assemble(model, supports="free")
    fe = system_at(matrices, speed, damping_spec(model))
    M, C, K = (a.toarray() for a in (fe.M, fe.C, fe.K))
    wheels = [(d.name, node) for d, node in zip(model.disks, matrices.mesh.disk_nodes)
              if d.is_wheel]
    rows, inputs, outputs = [], [], []
    for name, node in wheels:
        for axis, dof in (("x", THETA), ("z", PSI)):
            row = np.zeros(matrices.n_dof)
            row[DOFS_PER_NODE * node + dof] = 1.0
            rows.append(row)
            inputs.append(f"M_{name}_{axis}")
            outputs.append(f"{'theta' if axis == 'x' else 'psi'}_{name}")
    R = np.array(rows)
    i_in = [reduced.input_index(n) for n in inputs]
    i_out = [reduced.output_index(n) for n in outputs]
    i_rate = [reduced.output_index(n.replace("_", "_rate_", 1)) for n in outputs]
    for f in (15.0, 60.0):
        w = 2 * np.pi * f
        full = R @ np.linalg.solve(K + 1j * w * C - w * w * M, R.T)
        found = reduced.frequency_response(speed, [f])[0]
        scale = np.abs(full).max()
        # The band's truncation error at these frequencies: the report's response target
        # is 1e-2; measured below 1e-4 of the largest receptance.
        np.testing.assert_allclose(found[np.ix_(i_out, i_in)], full, rtol=0,
                                   atol=1e-3 * scale)
        np.testing.assert_allclose(found[np.ix_(i_rate, i_in)], 1j * w * full, rtol=0,
                                   atol=1e-3 * w * scale)
    assert [reduced.output_units[i] for i in i_out + i_rate] == ["rad"] * 4 + ["rad/s"] * 4
    assert [reduced.input_units[i] for i in i_in] == ["N.m"] * 4


@pytest.mark.parametrize("speed, zeros", [(0.0, 10), (350.0, 8)], ids=["W=0", "W=350"])
def test_free_variant_rigid_body_zeros(free_reduction, speed, zeros):
    """Five rigid coordinates: a Jordan pair of zeros each at rest; spinning, the two
    tilts couple gyroscopically into one nutation pair and two zeros."""
    reduced = free_reduction.reduced
    assert reduced.n_states - len(reduced.elastic_eigenvalues(speed)) == zeros
    if speed:
        lam = reduced.elastic_eigenvalues(speed)
        assert np.abs(lam).min() > 1.0  # the nutation, not a leftover zero


def _nutation_error(default_data, stiffening: float, speed: float = 500.0) -> float:
    """Relative difference of the free wheelset's nutation frequency from the rigid
    body's ``W*Ip/Id``, with ``E`` and ``G`` multiplied by ``stiffening``."""
    import copy

    from wheelset.fe.assembly import rigid_motions

    data = copy.deepcopy(default_data)
    data["material"]["youngs_modulus"] *= stiffening
    data["material"]["shear_modulus"] *= stiffening
    stiff = parse_model(data)
    matrices = assemble(stiff, supports="free")
    X = rigid_motions(matrices.mesh.nodes)
    mass = X[:, 2] @ (matrices.M @ X[:, 2])
    polar = X[:, 1] @ (matrices.M @ X[:, 1])
    # The tilt about the centre of mass: rotation about z less its translation part.
    tilt = X[:, 4] - (X[:, 2] @ (matrices.M @ X[:, 4])) / mass * X[:, 2]
    diametral = tilt @ (matrices.M @ tilt)
    found = modes(system_at(matrices, speed, damping_spec(stiff, "none")), 8,
                  EigenOptions(method="dense"))
    elastic = found.eigenvalues[np.array(found.kinds) != "rigid"]
    nutation = elastic[np.argmin(np.abs(elastic))]
    return abs(nutation.imag / (speed * polar / diametral) - 1.0)


def test_free_rigid_wheelset_nutates_at_the_inertia_ratio(default_data):
    """A free rigid body spinning at W nutates at W*Ip/Id (Ip, Id its polar and
    diametral inertia about the centre of mass).  The FE wheelset in the free variant
    approaches it as its axle is made stiffer: the flexible correction falls as 1/E."""
    stiffening = np.array([10.0, 100.0, 1000.0])  # beyond 1e4 round-off takes over
    errors = [_nutation_error(default_data, s) for s in stiffening]
    rate = np.polyfit(np.log(stiffening), np.log(errors), 1)[0]
    assert rate == pytest.approx(-1.0, abs=0.02)  # measured -1.004: the 1/E^2 term
    assert errors[-1] < 1e-4  # measured 5.1e-5; 4.6e-2 with the real axle


def test_free_variant_meets_the_report_targets(free_reduction):
    from wheelset.reduction import truncation_error

    report = truncation_error(free_reduction)
    assert report.supports == "free" and not report.missed
    # The report's targets (measured 1.5e-4, 9.4e-5 and 3.2e-11).
    assert report.eigen_error < 1e-3 and report.response_error.max() < 1e-2
    assert report.static_error < 1e-8
    assert any(m.kind == "forward" and abs(m.full) < 2 * np.pi * 25 and m.checked
               for m in report.modes if m.speed > 0), "the nutation is compared"


def test_free_matrices_differ_from_ground_by_the_bearings_alone(model, matrices):
    free = assemble(model, supports="free")
    assert (matrices.M - free.M).nnz == 0 and (matrices.G - free.G).nnz == 0
    k = (matrices.K - free.K).tocoo()
    bearing_dofs = {6 * n + d for n in matrices.mesh.bearing_nodes for d in range(3)}
    assert set(k.row[k.data != 0]) <= bearing_dofs


def test_the_reduced_model_holds_up_to_the_fmus_speed_limit(model, matrices, reduction):
    """The FMU admits twice speed.max, extrapolating the reduced model beyond the range it
    was checked over: its eigenvalues under fmax/2 still match the full model's there."""
    from wheelset.fmu import speed_limit
    from wheelset.reduction.report import compare_modes

    speed = speed_limit(reduction.reduced)
    found = modes(system_at(matrices, speed, damping_spec(model)), 20, DENSE)
    compared = compare_modes(found.eigenvalues, found.kinds,
                             reduction.reduced.elastic_eigenvalues(speed), speed,
                             reduction.basis.fmax, decay_floor=1e-3)
    checked = [c for c in compared if c.checked]
    assert len(checked) >= 4
    # the truncation-error report's target is 1e-3; 3.4e-6 measured (3.5e-6 on the
    # default mesh): three times that leaves room for other meshes of the same wheelset
    assert max(max(c.frequency_error, c.decay_error) for c in checked) < 1e-5
