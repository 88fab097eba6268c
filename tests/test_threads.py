"""BLAS thread control: the package's numerical work runs on one BLAS thread whatever the
caller's setting, and gives the caller's setting back."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from conftest import DEFAULT_MODEL_PATH, shaft_model
from wheelset import cli
from wheelset.fe import eigen
from wheelset.fe.assembly import assemble, damping_spec, system_at
from wheelset.fe.campbell import SweepOptions, sweep
from wheelset.threads import BLAS_THREADS

CALLER_THREADS = 2


def blas_threads() -> set[int]:
    return {pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"}


def record_threads(monkeypatch, owner, *names) -> list[set[int]]:
    """The BLAS thread counts seen on entry to each call of ``owner``'s functions
    ``names`` (each replaced by a spy that records, then calls it)."""
    seen = []
    for name in names:
        original = getattr(owner, name)

        def spy(*args, _original=original, **kwargs):
            seen.append(blas_threads())
            return _original(*args, **kwargs)

        monkeypatch.setattr(owner, name, spy)
    return seen


@pytest.fixture
def recorded(monkeypatch):
    """BLAS thread counts seen inside every dense and Arnoldi eigen-solution."""
    return record_threads(monkeypatch, eigen, "_solve_dense", "_solve_arnoldi")


@pytest.fixture
def caller_setting():
    if not blas_threads():
        pytest.skip("no BLAS thread pool that threadpoolctl can control")
    with threadpool_limits(limits=CALLER_THREADS, user_api="blas"):
        before = blas_threads()
        yield before
        assert blas_threads() == before, "the caller's BLAS setting was not restored"


def test_modes_runs_on_one_blas_thread(recorded, caller_setting):
    model = shaft_model(elements=4)
    system = system_at(assemble(model), 100.0, damping_spec(model, "none"))
    eigen.modes(system, 4, eigen.EigenOptions(method="dense"))
    assert recorded == [{BLAS_THREADS}]


def test_a_sweep_runs_on_one_blas_thread(recorded, caller_setting):
    model = shaft_model(elements=8)
    sweep(assemble(model), np.linspace(0.0, 100.0, 3), damping_spec(model, "none"),
          options=SweepOptions(count=4))
    assert recorded and all(seen == {BLAS_THREADS} for seen in recorded)


def test_the_command_line_runs_on_one_blas_thread(recorded, caller_setting, capsys):
    assert cli.main(["modes", str(DEFAULT_MODEL_PATH), "--speed", "700"]) == 0
    assert recorded == [{BLAS_THREADS}]
    assert "speed 700 rad/s" in capsys.readouterr().out


@pytest.fixture
def expm_threads(monkeypatch):
    """BLAS thread counts seen inside every matrix exponential (the exact steps of the
    FMU builds' checks)."""
    import scipy.linalg

    return record_threads(monkeypatch, scipy.linalg, "expm")


def test_the_fmu_builds_table_check_runs_on_one_blas_thread(expm_threads, caller_setting,
                                                            reduced_for_fmu):
    from wheelset.fmu import checked_table, default_step

    checked_table(reduced_for_fmu, default_step(reduced_for_fmu), grid=5)
    assert expm_threads and all(seen == {BLAS_THREADS} for seen in expm_threads)


def test_the_native_binarys_check_runs_on_one_blas_thread(expm_threads, caller_setting,
                                                          native_fmu, reduced_for_fmu):
    from wheelset.fmu import default_step, speed_limit
    from wheelset.fmu.native.build import check_binary_steps

    check_binary_steps(native_fmu, reduced_for_fmu, default_step(reduced_for_fmu),
                       speed_limit(reduced_for_fmu), speeds=3)
    assert expm_threads and all(seen == {BLAS_THREADS} for seen in expm_threads)
