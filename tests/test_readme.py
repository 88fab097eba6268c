"""The README's figures are what the code gives.

Each headline figure of the README is recomputed here and compared with the text at the
precision the README prints it, so that the README cannot drift from the code:

- the paper's Tables 1 and 2 (``wheelset paper``), verbatim;
- the Campbell figures: critical speeds and the stability threshold of the default model;
- the reduced model's size and its truncation-error table;
- the full FE eigenvalues (decay rate and frequency) in the FMU validation table.

Tolerances: a printed figure must equal the computed one rounded as printed.  The
truncation-error table prints two significant digits of errors of two kinds: truncation
errors (eigenvalues, frequency responses, the static gain without static correction),
held to 10 %, and round-off-level ones (the static gain with static correction at 1e-10,
the threshold difference at 1e-8), which change with the BLAS build and are held to a
factor of 3 and their target.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from wheelset.assembly import damping_spec
from wheelset.campbell import SweepOptions, critical_speeds, stability_threshold, sweep
from wheelset.fmu_validation import fe_eigenvalues
from wheelset.paper import paper_tables
from wheelset.reduction import reduce_model, truncation_error

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def figure(pattern: str) -> re.Match:
    """The README's match of ``pattern`` (line breaks in it as any whitespace)."""
    found = re.search(pattern.replace(" ", r"\s+"), README)
    assert found, f"the README no longer has {pattern!r}"
    return found


def test_paper_tables_are_what_the_command_prints(default_model):
    assert paper_tables(default_model).markdown().strip() in README


def test_campbell_figures(default_model, default_matrices):
    found = figure(r"critical speeds ([\d.]+) rad/s \(backward, first pair\) and ([\d.]+) "
                   r"rad/s \(forward, first pair\); stability threshold ([\d.]+) rad/s")
    damping = damping_spec(default_model)
    speeds = np.linspace(0.0, default_model.speed_max, 101)  # the command's default
    crossings = critical_speeds(sweep(default_matrices, speeds, damping, options=SweepOptions()))
    backward = next(c.speed for c in crossings if c.kind == "backward")
    forward = next(c.speed for c in crossings if c.kind == "forward")
    threshold = stability_threshold(default_matrices, damping, default_model.speed_max)
    assert (f"{backward:.1f}", f"{forward:.1f}", f"{threshold:.2f}") == found.groups()


@pytest.fixture(scope="module")
def report(default_model, default_matrices):
    reduction = reduce_model(default_model, matrices=default_matrices)
    return reduction, truncation_error(reduction)


def test_reduced_model_size(report):
    reduction, _ = report
    basis, reduced = reduction.basis, reduction.reduced
    found = figure(r"(\d+) modes \+ (\d+) static-correction \+ (\d+) augmentation vectors = "
                   r"(\d+) DOFs, (\d+) states \(from (\d+) DOFs\)")
    computed = (basis.n_modes, basis.n_static, basis.n_augmented, reduced.n_states // 2,
                reduced.n_states, reduction.matrices.n_dof)
    assert tuple(int(g) for g in found.groups()) == computed


def _printed(row: str) -> float:
    """The value in the README's table row that starts with ``row``."""
    literal = r"\s+".join(re.escape(word) for word in row.split())
    found = re.search(r"\| " + literal + r" \| ([0-9.e+-]+) \|", README)
    assert found, f"the README has no table row {row!r}"
    return float(found.group(1))


def test_truncation_error_table(report):
    _, r = report
    truncation = {"eigenvalues, modes under fmax/2 (frequency, decay rate)": r.eigen_error,
                  "frequency responses, every input-output pair, 0..fmax/2":
                      float(r.response_error.max()),
                  "static gain without static correction (reported, not a target)":
                      r.static_error_without}
    for row, value in truncation.items():
        assert value == pytest.approx(_printed(row), rel=0.1), row
    threshold_row = (f"stability threshold, reduced vs full ({r.threshold_full:.4f} rad/s "
                     "both)")
    assert f"{r.threshold_reduced:.4f}" == f"{r.threshold_full:.4f}"
    round_off = {"static gain with static correction": (r.static_error, 1e-8),
                 threshold_row: (r.threshold_error, 1e-2)}
    for row, (value, target) in round_off.items():
        printed = _printed(row)
        assert printed / 3 <= value <= 3 * printed and value < target, row


def test_fe_eigenvalues_of_the_validation_table(default_model, default_matrices):
    """Every row of the README's validation table names an FE eigenvalue of the model at
    its speed, to the printed digits."""
    rows = re.findall(r"^\| ([\d.]+) \| [a-z ()]+ \| ([+-][\d.]+) \| ([\d.]+) \|", README,
                      re.MULTILINE)
    assert len(rows) >= 12
    by_speed: dict[str, list[str]] = {}
    for speed, alpha, freq in rows:
        by_speed.setdefault(speed, []).append((alpha, freq))
    for speed, printed in by_speed.items():
        fe, _ = fe_eigenvalues(default_model, float(speed), 500.0, default_matrices)
        computed = {(f"{lam.real:+.5f}", f"{lam.imag / (2 * np.pi):.4f}") for lam in fe}
        for alpha, freq in printed:
            assert (alpha if alpha[0] in "+-" else "+" + alpha, freq) in computed, (speed,
                                                                                  alpha, freq)


def test_forward_euler_limit_of_model_exchange(report):
    """The Model Exchange section's forward-Euler step limit, over the FMU's speeds."""
    from wheelset.fmu import speed_limit
    from wheelset.statespace import euler_step_limit_over_speeds

    reduced = report[0].reduced
    found = figure(r"\*\*([\d.e+-]+) s\*\* for the default model at every speed up to "
                   r"([\d.]+) rad/s")
    limit = speed_limit(reduced)
    euler = euler_step_limit_over_speeds(reduced, np.linspace(-limit, limit, 401))
    assert float(found.group(1)) == float(f"{euler.step:.3g}")
    assert float(found.group(2)) == limit
