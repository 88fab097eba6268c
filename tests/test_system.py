"""The closed-loop system description and its SSP structure (no FMU runs)."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from wheelset.vehicle import system

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = ROOT / "systems" / "closed_loop.toml"


@pytest.fixture(scope="module")
def raw() -> dict:
    return tomllib.loads(DESCRIPTION.read_text())


@pytest.fixture(scope="module")
def desc():
    return system.load_description(DESCRIPTION)


def parse(data):
    return system.parse_description(data, source="closed_loop.toml", base=DESCRIPTION.parent)


def test_default_description(desc):
    assert set(desc.contacts) == {"left_wheel", "right_wheel"}
    assert set(desc.suspensions) == {"left_bearing", "right_bearing"}
    left, right = desc.contacts["left_wheel"], desc.contacts["right_wheel"]
    assert left.rolling_radius == 0.4785  # from the model file
    assert (left.seed_vertical, right.seed_vertical) == (1, 3)  # per-wheel override
    assert left.vertical_stiffness == right.vertical_stiffness == 1e9  # shared
    assert desc.loop.omega == desc.omega == -350.0


@pytest.mark.parametrize("change, message", [
    (lambda d: d.pop("omega"), "omega: missing"),
    (lambda d: d.update(omega="fast"), "omega: expected a finite number"),
    (lambda d: d.update(step=0.0), "step: expected a positive"),
    (lambda d: d.update(colour="red"), "colour: unknown entry"),
    (lambda d: d["contact"].update(vertical_stiffnes=1e9), "contact.vertical_stiffnes: unknown"),
    (lambda d: d["contact"].update(vertical_stiffness=-1.0),
     "contact.vertical_stiffness: expected a finite non-negative number"),
    (lambda d: d["contact"]["left_wheel"].update(harmonics=2.5),
     "contact.left_wheel.harmonics: expected a non-negative integer"),
    (lambda d: d["contact"].update(middle_wheel={"seed_vertical": 1}),
     "contact.middle_wheel: no such wheel"),
    (lambda d: d["suspension"].update(front_bearing={}), "suspension.front_bearing: no such"),
    (lambda d: d["suspension"].update(rolling_radius=0.5), "suspension.rolling_radius: unknown"),
    (lambda d: d.update(model=3), "model: expected the path"),
], ids=["no-omega", "omega-text", "step-zero", "unknown-top", "typo", "negative",
        "harmonics-float", "no-such-wheel", "no-such-bearing", "wrong-table", "model-type"])
def test_bad_description(raw, change, message):
    data = copy.deepcopy(raw)
    change(data)
    with pytest.raises(system.SystemDescriptionError, match=message) as info:
        parse(data)
    assert "closed_loop.toml" in str(info.value)


def test_every_problem_reported_once(raw):
    data = copy.deepcopy(raw)
    data.update(step=-1.0, stop_time="long")
    data["contact"]["lateral_damping"] = -5.0
    with pytest.raises(system.SystemDescriptionError) as info:
        parse(data)
    problems = info.value.problems
    assert any(p.startswith("step:") for p in problems)
    assert any(p.startswith("stop_time:") for p in problems)
    # a shared entry applies to both wheels: reported once, where the file writes it
    assert [p for p in problems if "lateral_damping" in p] == [
        "contact.lateral_damping: expected a finite non-negative number, found -5.0"]


def test_a_bad_override_is_reported_at_its_table(raw):
    data = copy.deepcopy(raw)
    data["contact"]["right_wheel"]["vertical_damping"] = -1.0
    with pytest.raises(system.SystemDescriptionError) as info:
        parse(data)
    assert info.value.problems == (
        "contact.right_wheel.vertical_damping: expected a finite non-negative number, "
        "found -1.0",)


def test_a_bad_model_file_is_one_of_the_problems(raw, tmp_path):
    """The model file's problems come with the description's own, in one error."""
    model = tmp_path / "model.toml"
    model.write_text((ROOT / "models" / "ru1sh_wheelset.toml").read_text().replace(
        "density = 7850.0", "density = -1.0"))
    data = copy.deepcopy(raw)
    data.update(model=str(model), step=0.0)
    with pytest.raises(system.SystemDescriptionError) as info:
        parse(data)
    model_problem, = [p for p in info.value.problems if p.startswith("model: ")]
    assert str(model) in model_problem and "material.density" in model_problem
    assert any(p.startswith("step: expected a positive") for p in info.value.problems)
    # the wheels' tables are not checked against a model that did not load
    assert not any("no such wheel" in p for p in info.value.problems)


def test_system_command_names_a_bad_shared_entry_once(tmp_path):
    """``wheelset system build`` on a copy of the closed loop with one bad shared contact
    entry: one message, the file and the entry named once each, nothing built."""
    bad = tmp_path / "bad.toml"
    text = DESCRIPTION.read_text().replace("vertical_stiffness = 1.0e9",
                                           "vertical_stiffness = -1.0e9")
    bad.write_text(text.replace('model = "../models/', f'model = "{ROOT}/models/'))
    done = subprocess.run([sys.executable, "-m", "wheelset.cli", "system", "build", str(bad),
                           "-o", str(tmp_path / "build" / "bad.ssp")],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"wheelset system build: error: {bad}: 1 problem(s)")
    assert done.stderr.count(str(bad)) == 1
    assert done.stderr.count("vertical_stiffness") == 1
    assert "contact.vertical_stiffness: expected a finite non-negative number, found " \
           "-1000000000.0" in done.stderr
    assert not (tmp_path / "build").exists()


def test_unreadable_description(tmp_path):
    with pytest.raises(system.SystemDescriptionError, match="cannot read"):
        system.load_description(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(system.SystemDescriptionError, match="not a valid TOML"):
        system.load_description(bad)


def test_connections_close_both_loops(desc):
    """Every wheelset force input is driven by exactly one component output, every
    component input by exactly one wheelset output, with matching axes."""
    links = system.connections(desc)
    ends = [(e, c) for _, _, e, c in links]
    assert len(ends) == len(set(ends))
    ws_inputs = {c for e, c in ends if e == system.WHEELSET}
    assert ws_inputs == ({f"F_{w}_{a}" for w in desc.contacts for a in "yz"}
                         | {f"F_{b}_{a}" for b in desc.suspensions for a in "xyz"})
    for start, sc, end, ec in links:
        assert sc[-1] == ec[-1]  # same track axis on both ends
        if start == system.WHEELSET:
            point = end.split("_", 1)[1]
            assert sc in (f"d_{point}_{ec[-1]}", f"v_{point}_{ec[-1]}")
            assert ec[0] == sc[0]  # displacement to displacement, velocity to velocity


def test_ssd_is_valid_ssp(desc, tmp_path):
    """The system structure validates against the SSP 1.0 schema (fmpy's copy) and
    reads back with its connections and parameter bindings."""
    from fmpy.ssp.ssd import read_ssd

    sources = {system.WHEELSET: "resources/w.fmu"}
    sources.update({system.contact_element(w): "resources/c.fmu" for w in desc.contacts})
    sources.update({system.suspension_element(b): "resources/s.fmu"
                    for b in desc.suspensions})
    ssp = tmp_path / "x.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr(system.SSD, system.ssd_xml(desc, sources))
    ssd = read_ssd(str(ssp), validate=True)
    assert len(ssd.system.connections) == len(system.connections(desc))
    names = {c.name for c in ssd.system.elements}
    assert names == set(sources)
    wheelset = next(c for c in ssd.system.elements if c.name == system.WHEELSET)
    params = {p.name: p.value for b in wheelset.parameterBindings
              for s in b.parameterValues for p in s.parameters}
    assert float(params["omega"]) == desc.omega
    left = next(c for c in ssd.system.elements if c.name == "contact_left_wheel")
    params = {p.name: (p.type, p.value) for b in left.parameterBindings
              for s in b.parameterValues for p in s.parameters}
    assert params["seed_vertical"] == ("Integer", "1")
    assert float(params["vertical_stiffness"][1]) == 1e9


def test_system_command_reports_a_bad_description(tmp_path):
    """``wheelset system run`` with a bad file: exit status 2 and one message naming the
    file and the entry, nothing built."""
    bad = tmp_path / "bad.toml"
    text = DESCRIPTION.read_text().replace("step = 1e-5", "step = -1e-5")
    text = text.replace('model = "../models/', f'model = "{ROOT}/models/')
    bad.write_text(text)
    done = subprocess.run([sys.executable, "-m", "wheelset.cli", "system", "run", str(bad),
                           "--build-dir", str(tmp_path / "build")],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "bad.toml" in done.stderr and "step: expected a positive" in done.stderr
    assert not (tmp_path / "build").exists()


def test_time_history_figure(tmp_path):
    import numpy as np

    from wheelset.plots.closed_loop import convergence, time_histories

    t = np.linspace(0, 0.01, 50)
    names = ("contact_left_wheel.F_z", "suspension_left_bearing.F_z",
             "wheelset.d_left_wheel_z")
    history = system.History(t, names, np.column_stack([np.sin(100 * t)] * 3))
    path = time_histories(history, history, tmp_path / "h.png", "test")
    assert path.stat().st_size > 10_000
    path = convergence([4e-5, 2e-5, 1e-5], [4e-3, 2e-3, 1e-3], 1.0, tmp_path / "c.png")
    assert path.stat().st_size > 5_000
