"""Shared helpers and fixtures: the default model file and small models built in memory.

Test models are built from the dictionary a TOML file parses to, through
:func:`wheelset.fe.model.parse_model`, so every one of them passes the same validation as a
user's file.
"""

from __future__ import annotations

import os

# The matrices here are small; a multi-threaded BLAS on a busy machine spends far longer
# synchronising its threads than computing (a 200-state eigen-solution went from 0.06 s
# to 4 s).  Set before numpy loads; a caller's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import copy  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import scipy.linalg as sla  # noqa: E402

from wheelset.fe.assembly import assemble, damping_spec, system_at  # noqa: E402
from wheelset.fe.eigen import EigenOptions, modes  # noqa: E402
from wheelset.fe.model import load_model, parse_model  # noqa: E402

# The FMU fixtures (the default model reduced and built once per session) are plugins, so
# that every test module shares one instance of each instead of building its own.
pytest_plugins = ("fmu_helpers", "native_helpers")

DEFAULT_MODEL_PATH = Path(__file__).resolve().parents[1] / "models" / "ru1sh_wheelset.toml"

STEEL = {"youngs_modulus": 2.1e11, "shear_modulus": 8.076e10, "density": 7850.0}

#: Radial stiffness that makes a bearing a pin for the test shafts [N/m]: the spring's
#: share of the strain energy, ~ 4*E*J*beta^2/(k*L), is below 1e-9 for them.
PIN_STIFFNESS = 1e14

DENSE = EigenOptions(method="dense")
ARNOLDI = EigenOptions(method="arnoldi")


def shaft_dict(length: float = 1.0, diameter: float = 0.05, elements: int = 8, *,
               density: float = STEEL["density"], disks=(), bearings=(),
               damping: dict | None = None) -> dict:
    """Model dictionary of one uniform solid shaft of ``elements`` equal elements
    (disks and bearings placed on element boundaries keep them equal)."""
    data = {
        "name": "shaft",
        "material": {**STEEL, "density": density},
        "mesh": {"max_element_length": length / elements * (1.0 + 1e-9)},
        "speed": {"max": 700.0},
        "sections": [{"length": length, "outer_diameter": diameter}],
        "disks": [dict(d) for d in disks],
        "bearings": [dict(b) for b in bearings],
    }
    if damping is not None:
        data["damping"] = dict(damping)
    return data


def shaft_model(*args, **kwargs):
    """:func:`shaft_dict`, validated into a Model."""
    return parse_model(shaft_dict(*args, **kwargs))


def pin(name: str, position: float, **extra) -> dict:
    """A bearing that restrains the two lateral deflections only: a pin."""
    return {"name": name, "position": position, "radial_stiffness": PIN_STIFFNESS, **extra}


def disk(name: str, position: float, mass: float, polar_inertia: float,
         diametral_inertia: float) -> dict:
    return {"name": name, "position": position, "mass": mass,
            "polar_inertia": polar_inertia, "diametral_inertia": diametral_inertia}


def model_modes(model, speed: float = 0.0, count: int = 12, damping: str = "none",
                frame: str = "inertial", options: EigenOptions = DENSE):
    """Lowest modes of a model at one speed."""
    system = system_at(assemble(model), speed, damping_spec(model, damping), frame)
    return modes(system, count, options)


def spectral_radius(model) -> float:
    """Largest ``|lambda|`` [1/s] of the undamped model at rest, ``sqrt`` of the largest
    eigenvalue of ``(K, M)``: a dense eigen-solver's backward error is about ``eps`` times
    it, the scale of the round-off in every eigenvalue it returns."""
    matrices = assemble(model)
    return float(np.sqrt(sla.eigh(matrices.K.toarray(), matrices.M.toarray(),
                                  eigvals_only=True)[-1]))


def of_kind(mode_set, *kinds: str) -> np.ndarray:
    """Eigenvalues of the modes of the given kinds, lowest first."""
    return np.array([lam for lam, k in zip(mode_set.eigenvalues, mode_set.kinds)
                     if k in kinds])


def pair_frequencies(mode_set, rho: float) -> np.ndarray:
    """Angular frequencies [rad/s] of the lateral modes at zero speed, one per
    degenerate (forward, backward) pair; ``rho`` [1/s] the model's :func:`spectral_radius`."""
    beta = of_kind(mode_set, "forward", "backward").imag
    beta = beta[: len(beta) // 2 * 2]  # a pair cut in two by the mode count
    # Round-off splits a double eigenvalue by eps*rho times up to the state dimension n
    # (measured 130 eps*rho on the free-free beam's 396 states, on one BLAS kernel).
    split = 2 * mode_set.shapes.shape[0] * np.finfo(float).eps * rho
    np.testing.assert_allclose(beta[0::2], beta[1::2], rtol=0, atol=split,
                               err_msg="lateral pairs are not degenerate at zero speed")
    return beta[0::2]


def rigid_count(mode_set) -> int:
    return sum(k == "rigid" for k in mode_set.kinds)


def observed_rate(elements, errors) -> float:
    """Slope of log(error) over log(element length)."""
    h = 1.0 / np.asarray(elements, float)
    return np.polyfit(np.log(h), np.log(np.abs(errors)), 1)[0]


#: Test files that take longest (measured, both cores busy: 50 to 125 s each), in the
#: order the workers start them: longest first, so that no long file is left for the
#: end while the other worker has nothing to do (longest-processing-time-first
#: scheduling).  The native FMU's file comes first and the other files that need the
#: session's native FMU (tests/fmu_helpers.py) come after a few minutes of work that
#: needs none: on a fresh environment that first native build also compiles the C
#: toolchain's libraries for each platform (200 s), and the other worker should not
#: spend it waiting.  The FMI 3.0 file comes early: its worker builds the FMI 3.0 FMU
#: (which the native file's shared scenarios need too) while the other builds FMI 2.0.
LONGEST_FIRST = ("test_native_fmu.py", "test_docs.py", "test_fmi3.py", "test_cli.py",
                 "test_fmu.py", "test_sweep.py", "test_system_command.py",
                 "test_closed_loop.py", "test_port_truth.py", "test_fmu_limits.py",
                 "test_model_structure.py", "test_reduction.py", "test_identities.py",
                 "test_hunting.py", "test_hunting_cosim.py", "test_compliance_checker.py",
                 "test_hunting_cone.py", "test_bogie.py")


def pytest_collection_modifyitems(items):
    """The test files in :data:`LONGEST_FIRST`'s order, then the others as collected
    (pytest-xdist keeps this order with ``--no-loadscope-reorder``)."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture(scope="session")
def default_data() -> dict:
    """The default model file as a dictionary (copy it before changing it)."""
    return tomllib.loads(DEFAULT_MODEL_PATH.read_text())


@pytest.fixture(scope="session")
def default_model():
    return load_model(DEFAULT_MODEL_PATH)


@pytest.fixture(scope="session")
def default_matrices(default_model):
    return assemble(default_model)


@pytest.fixture(scope="session")
def coarse_default_model(default_data):
    """The default wheelset on a coarse mesh: nodes at the key points, few between."""
    data = copy.deepcopy(default_data)
    data["mesh"]["max_element_length"] = 0.25
    return parse_model(data)
