"""The generated part of the native FMU: ``model_data.h``, the model's numbers and its
variable table.

Everything else in the C runtime is hand-written and the same for every model
(``runtime/*.c``, ``runtime/*.h``).  Every double is written as a C99 hexadecimal
floating constant (``float.hex``), so the C runtime sees exactly the bits of the
reduced model and of the speed table that the build checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...reduction.statespace import ReducedModel
from ...reduction.stepping import SpeedTable

#: Doubles per line of a generated array.
_PER_LINE = 4


@dataclass(frozen=True)
class Variable:
    """One FMU variable as the C runtime and the model description see it."""

    name: str
    value_reference: int
    kind: str  #: omega, input, output, parameter, state, derivative


def variables(reduced: ReducedModel) -> tuple[Variable, ...]:
    """The FMU's variables in value-reference order: those of the pythonfmu FMU (speed,
    forces, outputs, damping parameters), then the continuous states ``x[i]`` and their
    derivatives ``der(x[i])`` that Model Exchange needs."""
    names = ([("omega", "omega")] + [(n, "input") for n in reduced.input_names]
             + [(n, "output") for n in reduced.output_names]
             + [("damping_mass_coefficient", "parameter"),
                ("damping_stiffness_coefficient", "parameter")]
             + [(f"x[{i + 1}]", "state") for i in range(reduced.n_states)]
             + [(f"der(x[{i + 1}])", "derivative") for i in range(reduced.n_states)])
    return tuple(Variable(name, vr, kind) for vr, (name, kind) in enumerate(names))


def c_double(value: float) -> str:
    """A C99 constant with exactly the bits of ``value``.

    Examples
    --------
    >>> c_double(0.1), c_double(-2.0), c_double(0.0)
    ('0x1.999999999999ap-4', '-0x1.0000000000000p+1', '0x0.0p+0')
    """
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write {value!r} into the generated header: the model "
                         "must be finite")
    return value.hex()


def c_array(name: str, values: np.ndarray, comment: str) -> str:
    """``static const double NAME[size] = {...};`` of ``values`` in row-major order."""
    flat = np.ascontiguousarray(values, dtype=float).ravel()
    lines = []
    for start in range(0, flat.size, _PER_LINE):
        lines.append("    " + ", ".join(c_double(v) for v in flat[start:start + _PER_LINE]))
    shape = " x ".join(str(s) for s in np.shape(values))
    return (f"/* {comment} ({shape}, row-major) */\n"
            f"static const double {name}[{flat.size}] = {{\n" + ",\n".join(lines) + "\n};\n")


def _c_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def damping_derivatives(reduced: ReducedModel) -> dict[str, np.ndarray]:
    """``M^-1 M_s``, ``M^-1 K_s``, ``M^-1 M_s R``, ``M^-1 K_s R``: how the damping
    coefficients enter ``A0`` (velocity block, ``-a M^-1 M_s - b M^-1 K_s``) and, for
    rotating damping, ``A1`` (displacement block, ``+a M^-1 M_s R + b M^-1 K_s R``)."""
    import scipy.linalg as sla

    factor = sla.cho_factor(reduced.mass)
    return {name: sla.cho_solve(factor, getattr(reduced, field)) for name, field in (
        ("MINV_SHAFT_MASS", "shaft_mass"), ("MINV_SHAFT_STIFFNESS", "shaft_stiffness"),
        ("MINV_SHAFT_MASS_ROTATION", "shaft_mass_rotation"),
        ("MINV_SHAFT_STIFFNESS_ROTATION", "shaft_stiffness_rotation"))}


@dataclass(frozen=True)
class HeaderData:
    """What the header carries besides the reduced model."""

    identifier: str  #: model identifier
    guid: str
    default_step: float  #: [s], the step of ``table``
    table: SpeedTable  #: checked at the default step and the model file's damping
    nominals: np.ndarray  #: nominal magnitude of each state
    speed_limit: float  #: [rad/s], the largest ``|omega|`` the FMU admits


def omega_start(reduced: ReducedModel) -> float:
    """The start value of ``omega`` [rad/s]: 0, or for a model with terms in ``1/omega``
    (which refuses a speed outside its range) ``metadata["omega_start"]``, else the
    range's middle."""
    if not reduced.has_inverse_terms:
        return 0.0
    low, high = reduced.speed_range
    return float(reduced.metadata.get("omega_start", 0.5 * (low + high)))


def model_header(reduced: ReducedModel, data: HeaderData) -> str:
    """The text of ``model_data.h``."""
    n, m, p = reduced.n_states, reduced.n_inputs, reduced.n_outputs
    table = data.table
    if table.coefficients.shape != (table.degree + 1, n, n + m):
        raise ValueError(f"speed table: expected coefficients of shape "
                         f"({table.degree + 1}, {n}, {n + m}), found "
                         f"{table.coefficients.shape}")
    threshold = reduced.stability_threshold
    known = math.isfinite(threshold)
    low, high = table.low, table.speed_max
    if (low, high) != reduced.speed_range:
        raise ValueError(f"speed table: covers [{low}, {high}] rad/s, the model "
                         f"{reduced.speed_range}")
    start = omega_start(reduced)
    all_variables = variables(reduced)
    first = {kind: next(v.value_reference for v in all_variables if v.kind == kind)
             for kind in ("input", "output", "state", "derivative")}
    by_name = {v.name: v.value_reference for v in all_variables}
    ramps = [(int(p), int(r)) for p, r in reduced.metadata.get("input_ramps") or ()]
    parts = [
        f"/* Generated by the wheelset build for model {reduced.metadata.get('model_name', '')!s}:"
        " do not edit.\n"
        " * The reduced model x' = (A0 + omega*A1) x + B u, y = C x + D u, its speed table\n"
        " * and its variable table; every double is a hexadecimal constant (exact bits). */",
        "#ifndef WHEELSET_MODEL_DATA_H",
        "#define WHEELSET_MODEL_DATA_H",
        "",
        f"#define MODEL_IDENTIFIER {_c_string(data.identifier)}",
        f"#define MODEL_GUID {_c_string(data.guid)}",
        f"#define N_STATES {n}",
        f"#define N_DOF {n // 2}",
        f"#define N_INPUTS {m}",
        f"#define N_OUTPUTS {p}",
        f"#define SPEED_MAX {c_double(reduced.speed_max)} /* {reduced.speed_max!r} rad/s */",
        "/* the speed tables' range and variable (log|omega|: a model with terms in 1/omega,",
        " * which refuses a speed outside the range) */",
        f"#define SPEED_LOW {c_double(low)} /* {low!r} rad/s */",
        f"#define SPEED_HIGH {c_double(high)} /* {high!r} rad/s */",
        f"#define TABLE_LOGARITHMIC {int(table.logarithmic)}",
        f"#define HAS_INVERSE {int(reduced.has_inverse_terms)}",
        f"#define OMEGA_START {c_double(start)} /* {start!r} rad/s */",
        f"#define SPEED_LIMIT {c_double(data.speed_limit)} /* {data.speed_limit!r} rad/s */",
        f"#define HAS_STABILITY_THRESHOLD {int(known)}",
        f"#define STABILITY_THRESHOLD {c_double(threshold if known else 0.0)}"
        f" /* {threshold!r} rad/s */",
        f"#define DAMPING_MASS_COEFFICIENT {c_double(reduced.damping_mass_coefficient)}"
        f" /* {reduced.damping_mass_coefficient!r} 1/s */",
        f"#define DAMPING_STIFFNESS_COEFFICIENT "
        f"{c_double(reduced.damping_stiffness_coefficient)}"
        f" /* {reduced.damping_stiffness_coefficient!r} s */",
        f"#define DAMPING_ROTATING {int(reduced.damping_frame == 'rotating')}",
        f"#define DEFAULT_STEP {c_double(data.default_step)} /* {data.default_step!r} s */",
        f"#define TABLE_DEGREE {table.degree}",
        "",
        "/* inputs that ramp over a step: position RAMP_POSITION[k] moves with the rate",
        " * input RAMP_RATE[k] (indices into u; a rail position and its rate) */",
        f"#define N_RAMPS {len(ramps)}",
        "static const int RAMP_POSITION[] = {"
        + ", ".join(str(p) for p, _ in ramps or [(-1, -1)]) + "};",
        "static const int RAMP_RATE[] = {"
        + ", ".join(str(r) for _, r in ramps or [(-1, -1)]) + "};",
        "",
        "/* value references */",
        "#define VR_OMEGA 0",
        f"#define VR_INPUTS {first['input']}",
        f"#define VR_OUTPUTS {first['output']}",
        f"#define VR_DAMPING_MASS_COEFFICIENT {by_name['damping_mass_coefficient']}",
        f"#define VR_DAMPING_STIFFNESS_COEFFICIENT {by_name['damping_stiffness_coefficient']}",
        f"#define VR_STATES {first['state']}",
        f"#define VR_DERIVATIVES {first['derivative']}",
        f"#define N_VARIABLES {len(all_variables)}",
        "",
        "/* the name of each variable, by value reference */",
        "static const char *const VARIABLE_NAMES[N_VARIABLES] = {",
        ",\n".join(f"    {_c_string(v.name)}" for v in all_variables),
        "};",
        "",
        c_array("A0", reduced.A0, "A0 [1/s], at the model file's damping"),
        c_array("A1", reduced.A1, "A1 [-], per unit speed"),
        c_array("B", reduced.B, "B, the force inputs"),
        c_array("C", reduced.C, "C, the outputs"),
        c_array("D", reduced.D, "D, the feedthrough"),
    ]
    if reduced.has_inverse_terms:
        parts.append(c_array("A_INVERSE", reduced.A_inverse,
                             "A_inverse [rad/s^2]: A(omega) gains A_inverse/omega"))
        parts.append(c_array("C_INVERSE", reduced.C_inverse,
                             "C_inverse [rad/s]: the outputs gain C_inverse x/omega"))
    for name, matrix in damping_derivatives(reduced).items():
        parts.append(c_array(name, matrix, f"{name}, for a change of the damping "
                                           "coefficients"))
    parts.append(c_array("STATE_NOMINALS", data.nominals, "nominal magnitude of each state "
                                                          "(Model Exchange tolerances)"))
    parts.append(c_array("TABLE_COEFFICIENTS", np.transpose(table.coefficients, (0, 2, 1)),
                         f"speed table: Chebyshev coefficients c_k of Phi = [Ad | Bd] over "
                         f"[SPEED_LOW, SPEED_HIGH] at h = DEFAULT_STEP, k = 0..{table.degree}, "
                         "each block transposed (column-major Phi)"))
    parts.append("#endif")
    return "\n".join(parts) + "\n"
