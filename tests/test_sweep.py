"""Design studies: the study file's validation, the design, each quantity against an
independent path, and the runner (serial against a two-worker cluster, resumption after
a killed worker and after a stop, failed variants recorded)."""

from __future__ import annotations

import copy
import math
import os
import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.campbell import max_growth_rate
from wheelset.cli import main
from wheelset.fe.eigen import EigenOptions, modes, state_matrix
from wheelset.fe.model import parse_model
from wheelset.studies import (ResultStore, RunOptions, StudyError, load_study, model_hash,
                            parse_study, run_sweep, run_variant, sensitivities)
from wheelset.studies.evaluate import assemble_data, pulse_response
from wheelset.studies.expressions import _FUNCTIONS as EXPRESSION_FUNCTIONS
from wheelset.studies.expressions import Expression
from wheelset.studies.keypaths import locate
from wheelset.studies.study import samples

from full_reference import FullModel

ROOT = Path(__file__).resolve().parents[1]
QUIET = RunOptions(progress=False, chunk_rows=3)


@pytest.fixture(scope="module")
def coarse_data() -> dict:
    """The default wheelset on a coarse mesh (nodes at the key points, few between)."""
    data = tomllib.loads((ROOT / "models" / "ru1sh_wheelset.toml").read_text())
    data["mesh"]["max_element_length"] = 0.25
    return data


def quick(**changes) -> dict:
    """Quantities of a fast study: two speeds, a coarse Campbell sweep and scan."""
    q = {"speeds": [0.0, 300.0], "branches": ["forward1", "backward1", "torsional1"],
         "campbell_speeds": 8, "threshold_grid": 11}
    q.update(changes)
    return q


def study(base: dict, parameters: list[dict], **quantities):
    return parse_study({"parameters": parameters, "quantities": quick(**quantities)},
                       base_data=copy.deepcopy(base), name="test")


def column(table, name) -> np.ndarray:
    return np.array(table[name].to_pylist())


def chunk_hashes(folder: Path) -> list[str]:
    import pyarrow.parquet as pq

    out = []
    for path in sorted((folder / "chunks").glob("part-*.parquet")):
        out += pq.read_table(path)["hash"].to_pylist()
    return out


# --------------------------------------------------------------------------- the study file

GOOD = {"model": "../models/ru1sh_wheelset.toml",
        "parameters": [{"path": "disks.left_wheel.mass", "values": [300.0, 364.57]}]}


def _with(change):
    data = copy.deepcopy(GOOD)
    change(data)
    return data


BAD_STUDIES = [
    (lambda d: d["parameters"][0].update(path="disks.left_wheeel.mass"),
     ["parameters[0].path", "no disk named 'left_wheeel'", "left_wheel, right_wheel"]),
    (lambda d: d["parameters"][0].update(path="sections[13].outer_diameter"),
     ["parameters[0].path", "the model has 13 sections"]),
    (lambda d: d["parameters"][0].update(path="damping.stifness_coefficient"),
     ["parameters[0].path", "no key 'stifness_coefficient'", "stiffness_coefficient"]),
    (lambda d: d["parameters"][0].update(values=[1.0, "x"]),
     ["parameters[0].values", "expected finite numbers"]),
    (lambda d: d["parameters"][0].update(grid={"start": 1.0, "stop": 2.0, "num": 1}),
     ["parameters[0]: expected exactly one of values, grid, distribution",
      "parameters[0].grid.num: expected an integer of at least 2"]),
    (lambda d: d["parameters"].append({"path": "material.density",
                                       "distribution": {"kind": "uniform", "low": 2.0,
                                                        "high": 1.0}}),
     ["parameters[1].distribution.high: expected above low", "sampling: distributed "
      "parameters need [sampling]"]),
    (lambda d: d["parameters"].append({"name": "wear", "values": [0.1],
                                       "set": {"disks.left_wheel.mass": "base - wear*q"}}),
     ["parameters[1].set.'disks.left_wheel.mass'", "unknown name 'q'"]),
    (lambda d: d["parameters"].append({"name": "wear", "values": [0.1],
                                       "set": {"disks.left_wheel.mass": "__import__('os')"}}),
     ["parameters[1].set.'disks.left_wheel.mass'", "only sqrt, exp, log"]),
    (lambda d: d["parameters"].append({"path": "disks.left_wheel.mass", "values": [1.0]}),
     ["parameters[1]: sets 'disks.left_wheel.mass', which parameters[0] also sets"]),
    (lambda d: d.update(quantities={"speeds": [800.0], "branches": ["sideways1"]}),
     ["quantities.speeds[0]: expected within 0 .. speed.max = 700.0",
      "quantities.branches[0]: expected KIND and a number"]),
    (lambda d: d.update(quantities={"pulse": {"input": "F_left_wheel_q", "amplitude": 1.0,
                                              "duration": 1.5e-4, "outputs": ["nope"]}}),
     ["quantities.pulse.input: expected an input port", "quantities.pulse.outputs[0]",
      "quantities.pulse.duration: expected a whole number of steps"]),
    (lambda d: d.update(model="../models/missing.toml", colour="red"),
     ["model: cannot read model file", "colour: unknown key"]),
]


@pytest.mark.parametrize("change, messages", BAD_STUDIES,
                         ids=["disk-name", "section-index", "table-key", "values",
                              "grid", "distribution", "expression-name", "expression-call",
                              "set-twice", "quantities", "pulse", "top-level"])
def test_invalid_study_lists_every_problem_with_its_key_path(tmp_path, change, messages):
    folder = tmp_path / "studies"
    folder.mkdir()
    with pytest.raises(StudyError) as info:
        parse_study(_with(change), source="s.toml", folder=ROOT / "studies")
    for message in messages:
        assert message in str(info.value), str(info.value)
    assert str(info.value).startswith("s.toml: ")


def test_cli_exits_2_naming_the_file_and_every_problem(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'model = "{ROOT / "models" / "ru1sh_wheelset.toml"}"\n'
                   '[[parameters]]\npath = "bearings.middle.radial_stiffness"\nvalues = [1]\n'
                   '[quantities]\nmodes = 0\n')
    assert main(["sweep", str(bad), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "2 problem(s)" in err
    assert "parameters[0].path" in err and "no bearing named 'middle'" in err
    assert "quantities.modes: expected an integer of at least 2" in err


def test_key_paths_by_name_and_by_index(coarse_data):
    data = copy.deepcopy(coarse_data)
    table, key = locate(data, "disks.right_wheel.mass")
    assert table is data["disks"][1] and key == "mass"
    table, key = locate(data, "sections[6].outer_diameter")
    assert table is data["sections"][6] and table[key] == 0.165
    table, key = locate(data, "bearings[0].radial_damping")  # optional, not in the file
    assert table is data["bearings"][0] and key not in table


def test_wear_law_of_the_example_removes_a_tread_ring():
    """The example's expressions against the ring written out here: width 0.135 m,
    r0 = 0.4785 m, centred 0.078 m off the wheel centre."""
    wear = load_study(ROOT / "studies" / "wear.toml")
    worn = [v for v in wear.variants() if v.parameters["rolling_radius"] == 0.44][0]
    base = {d["name"]: d for d in wear.base_data["disks"]}
    rho, b, r0, r, a = 7850.0, 0.135, 0.4785, 0.44, 0.078
    dm = rho * math.pi * b * (r0**2 - r**2)
    polar = dm * (r0**2 + r**2) / 2
    diametral = dm * ((r0**2 + r**2) / 4 + b**2 / 12) + dm * a**2
    for disk in worn.data["disks"]:
        new = base[disk["name"]]
        # A few flops either way, one subtraction losing a factor 1.5: some eps.
        assert disk["rolling_radius"] == r
        assert disk["mass"] == pytest.approx(new["mass"] - dm, rel=1e-13)
        assert disk["polar_inertia"] == pytest.approx(new["polar_inertia"] - polar, rel=1e-13)
        assert disk["diametral_inertia"] == pytest.approx(new["diametral_inertia"] - diametral,
                                                          rel=1e-13)
    assert dm == pytest.approx(117.7, abs=0.1)  # the figure to its last digit
    assert len(wear.variants()) == 24


def test_grid_design_is_the_full_product_in_file_order(coarse_data):
    s = study(coarse_data, [{"path": "disks.left_wheel.mass", "values": [300.0, 330.0]},
                            {"path": "damping.stiffness_coefficient",
                             "grid": {"start": 1e-4, "stop": 3e-4, "num": 3}}])
    got = [tuple(v.parameters.values()) for v in s.variants()]
    assert got == [(m, b) for m in (300.0, 330.0) for b in np.linspace(1e-4, 3e-4, 3)]
    assert [v.index for v in s.variants()] == list(range(6))
    assert len({v.structure for v in s.variants()}) == 2  # damping leaves the matrices


def test_latin_hypercube_puts_one_sample_in_each_stratum():
    x = samples("lhs", 20, 3, [("uniform", 2.0, 4.0), ("loguniform", 1e8, 1e12)])
    for j, (lo, hi, log) in enumerate([(2.0, 4.0, False), (1e8, 1e12, True)]):
        u = (np.log(x[:, j] / lo) / np.log(hi / lo)) if log else (x[:, j] - lo) / (hi - lo)
        assert sorted(np.floor(u * 20).astype(int)) == list(range(20))
    np.testing.assert_array_equal(x, samples("lhs", 20, 3, [("uniform", 2.0, 4.0),
                                                            ("loguniform", 1e8, 1e12)]))
    assert not np.array_equal(x, samples("lhs", 20, 4, [("uniform", 2.0, 4.0),
                                                        ("loguniform", 1e8, 1e12)]))
    normal = samples("random", 4000, 1, [("normal", 10.0, 2.0)])[:, 0]
    # Seeded; 0.1 is 3 standard errors of the mean of 4000 samples (0.032), 4.5 of the
    # standard deviation's (0.022).
    assert abs(normal.mean() - 10.0) < 0.1 and abs(normal.std() - 2.0) < 0.1


def test_model_hash_is_the_model_data(coarse_data):
    a = copy.deepcopy(coarse_data)
    b = copy.deepcopy(coarse_data)
    b["bearings"][1]["axial_stiffness"] = 0  # an integer: the same model as 0.0
    assert model_hash(a) == model_hash(b)
    b["disks"][0]["mass"] += 1e-9
    assert model_hash(a) != model_hash(b)


# --------------------------------------------------------------------------- quantities

def test_frequencies_and_critical_speeds_against_the_eigen_solution(coarse_data):
    """Branch frequencies against a dense eigen-solution of the model edited here; the
    critical speed where that branch meets the 1x line; the threshold where the largest
    growth rate changes sign and, with material damping only on stiff isotropic
    bearings, at the first forward critical speed."""
    s = study(coarse_data, [{"path": "disks.left_wheel.mass", "values": [300.0]}],
              campbell_speeds=29)
    record = run_variant(s.variants()[0].data, s.quantities)
    assert record["status"] == "ok", record["error"]
    values = record["values"]
    data = copy.deepcopy(coarse_data)
    data["disks"][0]["mass"] = 300.0
    model = parse_model(data)
    matrices, damping = assemble(model), damping_spec(model)

    def lowest(kind, speed):
        found = modes(system_at(matrices, speed, damping), 10, EigenOptions(method="dense"))
        return min(f for f, k in zip(found.frequency_hz, found.kinds) if k == kind)

    # Dense against the sweep's Newton (Arnoldi at rest): the dense solver's round-off,
    # eps*rho (rho = 3.9e8 1/s with the damping), is 2e-10 of the first forward whirl
    # and measured 0.9 of it, where the old 1e-9 allowed 3.5; 100 eps*rho in Hz.
    rho = np.abs(sla.eigvals(state_matrix(system_at(matrices, 300.0, damping)))).max()
    hz = 100 * np.finfo(float).eps * rho / (2 * np.pi)
    assert values["f_forward1_at_300"] == pytest.approx(lowest("forward", 300.0), abs=hz)
    assert values["f_backward1_at_300"] == pytest.approx(lowest("backward", 300.0), abs=hz)
    assert values["f_torsional1_at_0"] == pytest.approx(lowest("torsional", 0.0), abs=hz)
    for name, kind in (("forward1", "forward"), ("backward1", "backward")):
        w = values[f"critical_speed_{name}"]
        # Linear interpolation over 25 rad/s steps of a gently curved branch.
        assert lowest(kind, w) == pytest.approx(w / (2 * np.pi), rel=2e-4)
    threshold = values["stability_threshold"]
    # The scan's Brent tolerance is 1e-6; the growth rate at 1e-4 off is 1e-3 1/s.
    assert max_growth_rate(matrices, threshold * (1 - 1e-4), damping) < 0
    assert max_growth_rate(matrices, threshold * (1 + 1e-4), damping) > 0
    # The crossing's interpolation error, as above (measured 1.2e-5).
    assert threshold == pytest.approx(values["critical_speed_forward1"], rel=2e-4)


def test_torsion_follows_its_closed_forms_through_the_sweep(coarse_data, tmp_path):
    """Torsion alone: the frequency scales with sqrt(G) (undamped), so the sensitivity
    table's elasticity is 1/2; with rotating material damping D = b*omega_n/2 exactly,
    where omega_n = |lambda| and b is a damping-only parameter (shared matrices)."""
    data = copy.deepcopy(coarse_data)
    data["damping"]["stiffness_coefficient"] = 0.0
    g0 = data["material"]["shear_modulus"]
    s = study(data, [{"path": "material.shear_modulus", "values": [0.98 * g0, g0, 1.02 * g0]}],
              branches=["torsional1"], speeds=[0.0], critical_speeds=False,
              stability_threshold=False)
    table = run_sweep(s, tmp_path / "g", options=QUIET).table
    f = column(table, "f_torsional1_at_0")
    # Undamped: round-off eps*rho (rho = 1.4e6 1/s) is 8e-13 of the torsion frequency.
    np.testing.assert_allclose(f / f[1], np.sqrt(column(table, "material.shear_modulus") / g0),
                               rtol=1e-10)
    found = sensitivities({"g": column(table, "material.shear_modulus"), "f": f}, ["g"], ["f"])
    # A straight line through sqrt(G) over +-2 %: its curvature moves the slope by
    # delta^2/8 = 5e-5, and leaves 1 - R^2 ~ 1e-8.
    assert found[0].elasticity[0] == pytest.approx(0.5, abs=2e-4)
    assert found[0].r2 > 0.9999

    s = study(coarse_data, [{"path": "damping.stiffness_coefficient",
                             "values": [1e-4, 2e-4, 4e-4]}],
              branches=["torsional1"], speeds=[0.0, 300.0], critical_speeds=False,
              stability_threshold=False)
    table = run_sweep(s, tmp_path / "b", options=QUIET).table
    assert column(table, "shared_matrices").all()
    b = column(table, "damping.stiffness_coefficient")
    for w in ("0", "300"):
        d, fd = column(table, f"D_torsional1_at_{w}"), column(table, f"f_torsional1_at_{w}")
        omega_n = 2 * np.pi * fd / np.sqrt(1 - d**2)
        # Exact for one DOF: the round-off of the eigenvalue alone (measured 4e-12).
        np.testing.assert_allclose(d, b * omega_n / 2, rtol=1e-9)


def test_shaft_theory_as_a_string_parameter(coarse_data, tmp_path):
    """Listed strings set a string entry; shear deformation makes the axle softer, so
    every bending frequency drops and torsion (no shear in it) stays; each theory is
    its own structure (no shared assembly)."""
    s = study(coarse_data, [{"path": "shaft.theory", "values": ["euler-bernoulli",
                                                                "timoshenko"]}],
              branches=["forward1", "forward2", "torsional1"], speeds=[0.0],
              critical_speeds=False, stability_threshold=False)
    assert s.parameters[0].is_numeric is False
    table = run_sweep(s, tmp_path / "t", options=QUIET).table
    assert table.schema.field("shaft.theory").type == "string"
    assert column(table, "shaft.theory").tolist() == ["euler-bernoulli", "timoshenko"]
    assert not column(table, "shared_matrices").any()
    for name in ("forward1", "forward2"):
        eb, timoshenko = column(table, f"f_{name}_at_0")
        assert timoshenko < eb * (1 - 1e-4)  # shear: 5.0e-3 and 2.6e-2 lower (measured)
    # The same torsion matrices, two eigen-solutions: round-off alone, which differed by
    # 1.1e-11 with numpy 1.26 (the old 1e-12 failed there); 100 eps*rho of the damped
    # state matrix (rho = 3.9e8 1/s) is 2e-8 of the 64 Hz mode.
    model = parse_model(coarse_data)
    rho = np.abs(sla.eigvals(state_matrix(system_at(assemble(model), 0.0,
                                                    damping_spec(model))))).max()
    eb, timoshenko = column(table, "f_torsional1_at_0")
    assert timoshenko == pytest.approx(eb, abs=100 * np.finfo(float).eps * rho / (2 * np.pi))


def test_pulse_peak_against_the_full_model(coarse_data):
    """The peak bearing forces of the reduced model stepped as the FMU steps it, against
    the full finite-element model integrated exactly (tests/full_reference.py)."""
    pulse = {"input": "F_left_wheel_z", "amplitude": 1e4, "duration": 1e-3, "speed": 300.0,
             "step": 1e-4, "time": 0.05, "outputs": ["F_left_bearing_z", "F_right_bearing_z"]}
    s = study(coarse_data, [{"path": "disks.left_wheel.mass", "values": [330.0]}],
              pulse=pulse, branches=[], critical_speeds=False, stability_threshold=False)
    variant = s.variants()[0]
    record = run_variant(variant.data, s.quantities)
    assert record["status"] == "ok", record["error"]
    full = FullModel(parse_model(variant.data), 300.0)
    forces = np.zeros((500, len(full.input_names)))
    forces[:10, full.input_names.index("F_left_wheel_z")] = 1e4
    reference = full.response(forces, 1e-4)
    for name in pulse["outputs"]:
        peak = np.abs(reference[:, full.output_names.index(name)]).max()
        # The reduction's truncation alone (both sampled at the same steps): measured 6e-7
        # and 1.6e-6 (the old 2e-3 was a thousand times that).
        assert record["values"][f"peak_{name}"] == pytest.approx(peak, rel=2e-5)
        assert peak > 100.0  # a real response, not two zeros agreeing
    model = parse_model(variant.data)
    response = pulse_response(model, assemble(model), s.quantities.pulse)
    assert response.shape == (500, 2)


# --------------------------------------------------------------------------- the runner

def small_study(base: dict):
    """Twelve variants: two wheel masses x three damping values x two bores, the wider
    bore invalid (six invalid variants); each valid structure is shared by three.

    For the runner's tests: frequencies, a Campbell sweep and critical speeds, without
    the stability threshold (its scan is four fifths of a variant's time; the threshold
    quantity is checked by the tests of the wear study and of the command line)."""
    return study(base, [{"path": "disks.left_wheel.mass", "values": [300.0, 340.0]},
                        {"path": "damping.stiffness_coefficient",
                         "values": [5e-5, 1e-4, 2e-4]},
                        {"path": "sections[0].inner_diameter", "values": [0.026, 0.2]}],
                 campbell_speeds=5, stability_threshold=False)


def test_invalid_variant_is_recorded_and_the_others_finish(coarse_data, tmp_path):
    s = study(coarse_data, [{"path": "sections[0].inner_diameter",
                             "values": [0.026, 0.2, 0.03]}])
    outcome = run_sweep(s, tmp_path / "out", options=QUIET)
    status = column(outcome.table, "status")
    assert list(status) == ["ok", "invalid", "ok"]
    error = outcome.table["error"].to_pylist()[1]
    assert "sections[0].inner_diameter: expected below outer_diameter = 0.13, found 0.2" \
        in error and "variant 1" in error
    assert np.isnan(column(outcome.table, "f_forward1_at_0")[1])
    assert np.isfinite(column(outcome.table, "f_forward1_at_0")[[0, 2]]).all()
    assert outcome.missing == 0 and outcome.failed == 1


def test_variant_without_a_named_branch_fails_alone(coarse_data, tmp_path):
    """Without any axial bearing spring the axial motion is a rigid-body mode: that
    variant has no axial branch and is recorded as failed, with the branches it has."""
    s = study(coarse_data, [{"path": "bearings.left_bearing.axial_stiffness",
                             "values": [2e12, 0.0]}],
              branches=["axial1"], speeds=[0.0], critical_speeds=False,
              stability_threshold=False)
    table = run_sweep(s, tmp_path / "a", options=QUIET).table
    assert column(table, "status").tolist() == ["ok", "failed"]
    error = table["error"].to_pylist()[1]
    assert error.startswith("VariantError: branch axial1:") and "0 of kind axial" in error
    assert column(table, "f_axial1_at_0")[0] > 0 and np.isnan(column(table, "f_axial1_at_0")[1])


def test_shared_assembly_gives_the_same_numbers(coarse_data):
    s = small_study(coarse_data)
    v = s.variants()[0]
    alone = run_variant(v.data, s.quantities)
    shared = run_variant(v.data, s.quantities, assemble_data(v.data))
    assert (alone["shared_matrices"], shared["shared_matrices"]) == (False, True)
    assert alone["values"] == shared["values"]


@pytest.fixture(scope="module")
def serial_table(coarse_data, tmp_path_factory):
    return run_sweep(small_study(coarse_data), tmp_path_factory.mktemp("serial"),
                     options=QUIET).table


def _same(a, b, ignore=("seconds",)):
    """The two tables hold the same values, column by column, but for ``ignore``."""
    assert a.column_names == b.column_names
    for name in a.column_names:
        if name in ignore:
            continue
        x, y = a[name].to_pylist(), b[name].to_pylist()
        assert [v if v == v else "nan" for v in x] == [v if v == v else "nan" for v in y], name


def test_two_worker_cluster_equals_the_serial_run_exactly(coarse_data, serial_table,
                                                          tmp_path):
    from wheelset.studies import cluster_client

    s = small_study(coarse_data)
    with cluster_client(workers=2) as client:
        outcome = run_sweep(s, tmp_path / "dask", client, QUIET)
        workers = client.run(os.getpid)
    assert len(set(workers.values())) == 2
    _same(outcome.table, serial_table)
    assert outcome.table.num_rows == 12 and outcome.failed == 6
    # The three damping variants of each valid structure share one assembly.
    valid = column(outcome.table, "status") == "ok"
    np.testing.assert_array_equal(column(outcome.table, "shared_matrices"), valid)
    assert sorted(chunk_hashes(tmp_path / "dask")) == sorted(column(serial_table, "hash"))


def test_resume_after_a_killed_worker_computes_each_variant_once(coarse_data, serial_table,
                                                                 tmp_path):
    from wheelset.studies import cluster_client

    s = small_study(coarse_data)
    killed = []
    with cluster_client(workers=2) as client:
        def kill_one(count):
            if count == 2 and not killed:
                pids = client.run(os.getpid)
                pid = sorted(pids.values())[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        outcome = run_sweep(s, tmp_path / "k", client, QUIET, on_result=kill_one)
    assert killed
    assert outcome.missing == 0 and not outcome.lost
    _same(outcome.table, serial_table)
    hashes = chunk_hashes(tmp_path / "k")
    assert len(hashes) == len(set(hashes)) == 12


def test_stop_and_start_again_computes_only_the_missing_variants(coarse_data, serial_table,
                                                                 tmp_path):
    s = small_study(coarse_data)

    def stop(count):
        if count == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(s, tmp_path / "r", options=QUIET, on_result=stop)
    assert len(chunk_hashes(tmp_path / "r")) == 5  # flushed on the way out
    outcome = run_sweep(s, tmp_path / "r", options=QUIET)
    assert outcome.computed == 7 and outcome.missing == 0
    _same(outcome.table, serial_table)
    hashes = chunk_hashes(tmp_path / "r")
    assert len(hashes) == len(set(hashes)) == 12
    assert run_sweep(s, tmp_path / "r", options=QUIET).computed == 0


def test_csv_results_equal_parquet_ones(coarse_data, serial_table, tmp_path):
    s = small_study(coarse_data)
    outcome = run_sweep(s, tmp_path / "csv", options=RunOptions(fmt="csv", progress=False))
    assert outcome.path.name == "results.csv"
    _same(outcome.table, serial_table)
    again = ResultStore(tmp_path / "csv", s, "csv").stored()
    assert again.num_rows == 12


def test_a_folder_of_other_quantities_is_refused(coarse_data, tmp_path):
    s = study(coarse_data, [{"path": "disks.left_wheel.mass", "values": [300.0]}],
              critical_speeds=False, stability_threshold=False)
    run_sweep(s, tmp_path / "o", options=QUIET)
    other = study(coarse_data, [{"path": "disks.left_wheel.mass", "values": [300.0]}],
                  stability_threshold=False)
    with pytest.raises(StudyError, match="holds results of another study"):
        run_sweep(other, tmp_path / "o", options=QUIET)


def test_cli_runs_a_study_and_writes_table_plots_and_sensitivities(coarse_data, tmp_path,
                                                                    capsys):
    model = tmp_path / "coarse.toml"
    model.write_text((ROOT / "models" / "ru1sh_wheelset.toml").read_text().replace(
        "max_element_length = 0.05", "max_element_length = 0.25"))
    spec = tmp_path / "mini.toml"
    spec.write_text('model = "coarse.toml"\n'
                    '[[parameters]]\npath = "disks.left_wheel.mass"\nvalues = [300.0, 330.0, 360.0]\n'
                    '[[parameters]]\npath = "bearings.left_bearing.radial_stiffness"\n'
                    'values = [1e9, 6e12]\n'
                    '[quantities]\nspeeds = [0.0]\nbranches = ["forward1"]\n'
                    'campbell_speeds = 6\nthreshold_grid = 11\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--workers", "0", "-o", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "6 variants: 6 ok, 0 failed or invalid, 0 missing; 6 computed now" in text
    assert "| f_forward1_at_0 | Hz |" in text
    for name in ("results.parquet", "mini_sensitivity.md", "mini_quantities.png",
                 "mini_threshold.png"):
        assert (out / name).is_file(), name

    # The same study on a cluster that is already running, given by its address.
    from distributed import LocalCluster

    import pyarrow.parquet as pq

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        code = main(["sweep", str(spec), "--scheduler", cluster.scheduler_address,
                     "-o", str(tmp_path / "remote"), "--quiet", "--no-plots"])
    assert code == 0
    assert f"on the cluster at {cluster.scheduler_address}" in capsys.readouterr().out
    _same(pq.read_table(tmp_path / "remote" / "results.parquet"),
          pq.read_table(out / "results.parquet"))


def test_wear_corners_threshold_is_the_first_forward_critical_speed():
    """New and worn wheels on the stiff bearings of studies/wear.toml: the stability
    threshold is the first forward critical speed (stiffness-proportional material
    damping alone destabilises forward whirl above it), to the sweep's interpolation
    between its 36 speeds (0.004 rad/s)."""
    wear = load_study(ROOT / "studies" / "wear.toml")
    corners = [v for v in wear.variants() if v.parameters["bearing_stiffness"] == 6e12
               and v.parameters["rolling_radius"] in (0.4785, 0.44)]
    assert len(corners) == 2
    for values in (run_variant(v.data, wear.quantities)["values"] for v in corners):
        assert values["stability_threshold"] == pytest.approx(
            values["critical_speed_forward1"], abs=0.004)


def test_a_lost_scheduler_keeps_the_rows_that_arrived(coarse_data, serial_table, tmp_path):
    """The scheduler goes away mid-sweep: the rows that arrived are stored, the error
    leaves run_sweep, and a run started again completes the table."""
    from concurrent.futures import CancelledError

    import dask
    from distributed import Client, LocalCluster

    s = small_study(coarse_data)
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None)
        client = Client(cluster)

        def lose(count):
            if count == 3:
                cluster.close()

        try:
            with pytest.raises((CancelledError, OSError, TimeoutError)):
                run_sweep(s, tmp_path / "l", client, QUIET, on_result=lose)
        finally:
            client.close()
    first = set(chunk_hashes(tmp_path / "l"))
    assert len(first) == 3
    outcome = run_sweep(s, tmp_path / "l", options=QUIET)
    assert outcome.computed == 9 and outcome.missing == 0
    _same(outcome.table, serial_table, ignore=("seconds", "shared_matrices"))
    # Which rows arrived before the loss depends on the workers' timing; each run shares
    # an assembly among the variants of a valid structure it computes, so a variant
    # left alone in its structure for the second run is assembled for itself.
    variants = s.variants()
    second = [v.structure for v in variants if v.hash not in first]
    valid = column(outcome.table, "status") == "ok"
    expected = [bool(ok) and (v.hash in first or second.count(v.structure) > 1)
                for v, ok in zip(variants, valid)]
    assert outcome.table["shared_matrices"].to_pylist() == expected


#: Every function and operator of the linked-parameter expressions, with numpy's meaning.
_NUMPY_MEANING = {
    "sqrt(x)": np.sqrt, "exp(x)": np.exp, "log(x)": np.log, "pi * x": lambda x: np.pi * x,
    "x + 1.5": lambda x: x + 1.5, "x - 1.5": lambda x: x - 1.5, "3 * x": lambda x: 3 * x,
    "x / 3": lambda x: x / 3, "x ** 2.5": lambda x: np.power(x, 2.5), "-x": np.negative,
    "+x": np.positive, "base * x": lambda x: 2.0 * x,
}


def test_every_expression_function_means_what_numpy_means():
    """Each function (``log`` the natural one, not log10) and operator against numpy,
    at values from 1e-3 to 1e3; the list covers every function the language offers."""
    assert set(EXPRESSION_FUNCTIONS) == {"sqrt", "exp", "log"}  # each tested above
    for text, meaning in _NUMPY_MEANING.items():
        expression = Expression.parse(text, {"x", "base"})
        for x in (1e-3, 0.7, 2.0, 1e3 if "exp" not in text else 5.0):
            # One correctly rounded operation each side (libm and numpy): a few ulps.
            assert expression.evaluate({"x": x, "base": 2.0}) == pytest.approx(
                meaning(x), rel=4 * np.finfo(float).eps), (text, x)
