#!/usr/bin/env python3
"""Deliberate bugs, and which tests catch them.

Usage::

    python3 scripts/mutations.py [--only NAME ...] [--first] [--keep] [--list]

For each mutation below the script copies the repository (without ``.git``, ``build``
and caches) to a scratch folder, applies one targeted textual change to the library,
the FMU slave or the stepping, and runs the tests named for it there, with the scratch
copy's ``src`` first on ``PYTHONPATH`` and the scratch root as working directory (the
FMU build then packages the scratch copy's slave, stepping and state-space modules).
It first runs the same tests on an unchanged copy, which must pass.

It prints a table ``mutation -> tests that fail`` and exits 0 when every mutation is
caught by at least one test, 1 when any is not caught, 2 when the unchanged copy fails
or a mutation no longer applies (its target text is not found exactly once: the code
changed, update the mutation).

Run it with the interpreter of an environment that has the project's dependencies and
test extras installed (``python3 -m pip install -e ".[test]"``).  Standard library only.

Options: ``--only NAME`` runs the named mutations alone; ``--first`` stops each run at its
first failing test (faster; the table then names one test); ``--keep`` leaves the scratch
folders in place and prints where; ``--list`` prints the mutations and exits.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUR_TESTS = ("tests/test_port_truth.py", "tests/test_identities.py")
LOOP_TESTS = ("tests/test_coupled.py", "tests/test_system.py", "tests/test_closed_loop.py")
CONE_TESTS = ("tests/test_hunting_cone.py",)
HUNTING_TESTS = ("tests/test_hunting.py",)
IGNORED = shutil.ignore_patterns(".git", "build", "__pycache__", ".pytest_cache",
                                 "*.egg-info", ".venv", "*.pyc", "*.fmu")


@dataclass(frozen=True)
class Mutation:
    """One deliberate bug: replace ``old`` (found exactly once) by ``new`` in ``path``."""

    name: str
    path: str
    old: str
    new: str
    what: str
    tests: tuple[str, ...] = OUR_TESTS


MUTATIONS = (
    Mutation("abs-omega", "fmu_src/wheelset_slave.py",
             "self._stepper.matrices(float(self.omega), float(h))",
             "self._stepper.matrices(abs(float(self.omega)), float(h))",
             "the slave steps with |omega|"),
    Mutation("abs-omega-native", "src/wheelset/fmu/native/runtime/model.c",
             "const double omega = v->omega;", "const double omega = fabs(v->omega);",
             "the native FMU's step with |omega|"),
    Mutation("bearing-force-sign", "src/wheelset/fe/ports.py",
             "rows[i] = sign * stiffness[dof]", "rows[i] = -sign * stiffness[dof]",
             "bearing-force outputs with their sign flipped"),
    Mutation("bearing-damping-half", "src/wheelset/fe/assembly.py",
             "bearing_element.damping(b.radial_damping)",
             "bearing_element.damping(0.5 * b.radial_damping)",
             "bearing damping halved in the assembly"),
    Mutation("bearing-damper-output-dropped", "src/wheelset/fe/ports.py",
             "outputs_v.append(place(bearing_force_map(c), node))",
             "outputs_v.append(0.0 * place(bearing_force_map(c), node))",
             "the damper part c*q' left out of F_bearing"),
    Mutation("contact-offset-sign", "src/wheelset/fe/ports.py",
             "r, a = rolling_radius, contact_offset",
             "r, a = rolling_radius, -contact_offset",
             "contact point on the wrong side of the wheel centre"),
    Mutation("rolling-radius-twist-sign", "src/wheelset/fe/ports.py",
             "s[0, V], s[0, PSI], s[0, PHI] = 1.0, a, r",
             "s[0, V], s[0, PSI], s[0, PHI] = 1.0, a, -r",
             "contact point above the centre for the twist (x_t <- phi)"),
    Mutation("torsion-output-sign", "src/wheelset/fe/ports.py",
             "twist = _unit_row(PHI)", "twist = -_unit_row(PHI)",
             "phi_{wheel} with its sign flipped"),
    Mutation("wheel-yaw-output-sign", "src/wheelset/fe/ports.py",
             "tilt = place(np.vstack([_unit_row(THETA), _unit_row(PSI)]), node)",
             "tilt = place(np.vstack([_unit_row(THETA), -_unit_row(PSI)]), node)",
             "psi_{wheel} and psi_rate_{wheel} of the free variant with their sign flipped",
             ("tests/test_reduction.py",)),
    Mutation("bearing-lateral-axis-sign", "src/wheelset/fe/ports.py",
             "_TRACK_FROM_AXLE = ((V, 1.0), (U, -1.0), (W, 1.0))",
             "_TRACK_FROM_AXLE = ((V, 1.0), (U, 1.0), (W, 1.0))",
             "F_bearing_y as axle x instead of track y = -axle x"),
    Mutation("gyroscopic-sign-reduced", "src/wheelset/reduction/statespace.py",
             "-sla.cho_solve(factor, gyroscopic)]])",
             "sla.cho_solve(factor, gyroscopic)]])",
             "gyroscopic sign flipped in the reduced model the FMU steps"),
    Mutation("gyroscopic-sign-assembly", "src/wheelset/fe/assembly.py",
             "C = speed * G + stationary + b_rot", "C = -speed * G + stationary + b_rot",
             "gyroscopic sign flipped in the full model",
             OUR_TESTS + ("tests/test_analytic.py", "tests/test_eigen.py")),
    Mutation("zoh-input-half", "src/wheelset/reduction/stepping.py",
             "augmented[:n, n:] = B * step", "augmented[:n, n:] = 0.5 * B * step",
             "the exact step's input term halved"),
    Mutation("contact-force-sign", "src/wheelset/vehicle/track.py",
             "return law.force(np.asarray(d, float) - r, np.asarray(v, float) - rdot)",
             "return law.force(r - np.asarray(d, float), rdot - np.asarray(v, float))",
             "contact force on the rail instead of on the wheel", LOOP_TESTS),
    Mutation("frame-pulse-sign", "src/wheelset/vehicle/track.py",
             "return law.force(np.asarray(d, float) - np.asarray(frame_position, float),",
             "return law.force(np.asarray(d, float) + np.asarray(frame_position, float),",
             "bogie frame's motion entering the suspension with the wrong sign", LOOP_TESTS),
    Mutation("travel-speed-sign", "src/wheelset/vehicle/track.py",
             "return -omega * rolling_radius", "return omega * rolling_radius",
             "travel speed +omega*r instead of -omega*r", LOOP_TESTS),
    Mutation("spectrum-amplitude", "src/wheelset/vehicle/track.py",
             "amplitudes = np.sqrt(2.0 * ore_b176_spectrum(k, coefficient) * step)",
             "amplitudes = np.sqrt(ore_b176_spectrum(k, coefficient) * step)",
             "random-profile amplitudes of a two-sided reading", LOOP_TESTS),
    Mutation("connection-axes-swapped", "src/wheelset/vehicle/system/description.py",
             'out += [(WHEELSET, f"d_{wheel}_{axis}", c, f"d_{axis}"),',
             'out += [(WHEELSET, f"d_{wheel}_{\'yz\'[axis == \'y\']}", c, f"d_{axis}"),',
             "the contact reads the other axis's displacement", LOOP_TESTS),
    Mutation("implied-system-no-delay", "src/wheelset/vehicle/cosim.py",
             "w = fb.Ky @ held + fb.Kr @ rail[k + 1]",
             "w = fb.Ky @ y_new + fb.Kr @ rail[k + 1]",
             "the implied system without the connections' one-step delay", LOOP_TESTS),
    Mutation("monolithic-rail-damper-half", "src/wheelset/vehicle/coupled.py",
             "Kr[row, 4 * j + 2 + i] = c", "Kr[row, 4 * j + 2 + i] = 0.5 * c",
             "the monolithic loop's rail-rate force halved", LOOP_TESTS),
    Mutation("creep-coefficients-swapped", "src/wheelset/vehicle/hunting.py",
             "contact.longitudinal_creep * (Sx.T @ Sx) + contact.lateral_creep * (Sy.T @ Sy)",
             "contact.lateral_creep * (Sx.T @ Sx) + contact.longitudinal_creep * (Sy.T @ Sy)",
             "f11 and f22 swapped in the hunting model's creep damping", HUNTING_TESTS),
    Mutation("cone-spin-coupling-sign", "src/wheelset/vehicle/hunting.py",
             "+ f23 * (Sy.T @ normal_rate)", "- f23 * (Sy.T @ normal_rate)",
             "the spin creepage's lateral force with its sign flipped", CONE_TESTS),
    Mutation("cone-axle-not-compressed", "src/wheelset/vehicle/hunting.py",
             "K = K + _axle_under_axial_force(matrices, geo.wheel_nodes, -load * t)",
             "K = K + _axle_under_axial_force(matrices, geo.wheel_nodes, 0.0 * load * t)",
             "the axle between the wheels without the normal loads' compression",
             CONE_TESTS),
    Mutation("cone-gap-slope-sign", "src/wheelset/vehicle/hunting.py",
             "gap = Sz - side * t * Sy", "gap = Sz + side * t * Sy",
             "the normal gap on the cone with the tread sloping the wrong way", CONE_TESTS),
    Mutation("bogie-wheelbase-lever-half", "src/wheelset/vehicle/bogie.py",
             "[1.0, 0.0, 0.0, X]", "[1.0, 0.0, 0.0, 0.5 * X]",
             "the frame point's lateral motion under the frame's yaw halved (a sign flip "
             "of the yaw's longitudinal part is the same bogie seen with its wheelsets "
             "swapped: no test can see it)", ("tests/test_bogie.py",)),
    Mutation("bogie-frame-roll-lever-dropped", "src/wheelset/vehicle/bogie.py",
             "[0.0, 1.0, Y, 0.0]", "[0.0, 1.0, 0.0, 0.0]",
             "the frame's roll left out of the primary springs' vertical motion",
             ("tests/test_bogie.py",)),
    Mutation("kalker-c11-c22-swapped", "src/wheelset/vehicle/kalker.py",
             'f11=G * ab * c["C11"], f22=G * ab * c["C22"]',
             'f11=G * ab * c["C22"], f22=G * ab * c["C11"]',
             "Kalker's C11 and C22 swapped in the creep coefficients",
             ("tests/test_kalker.py",)),
    Mutation("hunting-yaw-by-radius", "src/wheelset/vehicle/hunting.py",
             "yaw = 0.5 * (at(nl, PSI) + at(nr, PSI)) * geo.semi_distance",
             "yaw = 0.5 * (at(nl, PSI) + at(nr, PSI)) * geo.rolling_radius",
             "the hunting mode's yaw scaled by r0 instead of a0", HUNTING_TESTS),
    Mutation("normal-contact-half", "src/wheelset/vehicle/hunting.py",
             "+ contact.normal_stiffness * (Sz.T @ Sz)",
             "+ 0.5 * contact.normal_stiffness * (Sz.T @ Sz)",
             "the hunting model's normal contact spring halved", HUNTING_TESTS),
    Mutation("rolling-contact-structure-without-y", "src/wheelset/vehicle/components.py",
             'return {"F_x": ["omega", "v_x", "d_y"]',
             'return {"F_x": ["omega", "v_x"]',
             "the rolling-contact FMU's F_x declared independent of d_y",
             ("tests/test_model_structure.py",)),
    Mutation("rolling-contact-roll-moment-sign", "src/wheelset/vehicle/track.py",
             "-load * (d_y - r0 * theta) - s * t * load * (d_z + a * theta),",
             "-load * (d_y - r0 * theta) + s * t * load * (d_z + a * theta),",
             "the rolling contact's roll moment from the wheel centre's vertical motion "
             "with the wrong sign",
             ("tests/test_hunting_cosim.py::test_rolling_contact_law_is_the_hunting_models_"
              "contact_on_the_cone",)),
    Mutation("expm-scaling-off-by-one", "src/wheelset/fmu/native/runtime/expm.c",
             "const double c1 = ldexp(1.0, -s), c2",
             "const double c1 = ldexp(1.0, -s - 1), c2",
             "the native exponential scales A by one halving too many",
             ("tests/test_native_runtime.py",)),
    Mutation("chebyshev-recurrence-sign", "src/wheelset/fmu/native/runtime/stepping.c",
             "weights[k] = 2.0 * s * weights[k - 1] - weights[k - 2]",
             "weights[k] = 2.0 * s * weights[k - 1] + weights[k - 2]",
             "the native Chebyshev recurrence with a wrong sign",
             ("tests/test_native_runtime.py",)),
    Mutation("native-table-at-abs-omega", "src/wheelset/fmu/native/runtime/stepping.c",
             "chebyshev_weights(table->degree, omega / table->speed_max, weights);",
             "chebyshev_weights(table->degree, fabs(omega) / table->speed_max, weights);",
             "the native speed table read at |omega|", ("tests/test_native_runtime.py",)),
    Mutation("me-derivative-at-abs-omega", "src/wheelset/fmu/native/runtime/model.c",
             "sum += (a0[j] + v->omega * a1[j]) * v->x[j];",
             "sum += (a0[j] + fabs(v->omega) * a1[j]) * v->x[j];",
             "the native Model Exchange derivatives at |omega|",
             ("tests/test_native_fmu.py::test_c_host_model_exchange_derivatives_are_the_state_equation",
              "tests/test_compliance_checker.py::test_wheelset_fmu_model_exchange_is_forward_"
              "euler_on_the_reduced_model")),
    Mutation("directional-derivative-at-abs-omega", "src/wheelset/fmu/native/runtime/model.c",
             "partial = instance->A0[i * N_STATES + j] + v->omega * instance->A1[i * N_STATES + j];",
             "partial = instance->A0[i * N_STATES + j] + fabs(v->omega) * instance->A1[i * N_STATES + j];",
             "the native Jacobian of the derivatives at |omega|",
             ("tests/test_native_fmu.py::test_directional_derivatives_are_the_state_space_"
              "matrices",)),
    Mutation("directional-derivative-speed-column-sign",
             "src/wheelset/fmu/native/runtime/model.c",
             "partial += instance->A1[i * N_STATES + l] * v->x[l];",
             "partial -= instance->A1[i * N_STATES + l] * v->x[l];",
             "the native Jacobian's speed column with the wrong sign",
             ("tests/test_native_fmu.py::test_directional_derivatives_are_the_state_space_"
              "matrices",)),
    Mutation("omsimulator-order-one-step-late", "src/wheelset/vehicle/cosim.py",
             'w = fb.Ky @ (y_new if order == "sorted" else held) + fb.Kr @ rail[k + 1]',
             'w = fb.Ky @ held + fb.Kr @ rail[k + 1]',
             "the dependency-ordered master's forces one step late, as Jacobi's",
             ("tests/test_closed_loop.py::test_omsimulator_runs_the_package_with_no_"
              "algebraic_loop",)),
    Mutation("parameter-set-per-element", "src/wheelset/vehicle/system/ssp.py",
             "                             name=desc.name)",
             '                             name=f"{element}_parameters")',
             "each element's parameter set under its own name (ecos applies one set)",
             ("tests/test_closed_loop.py::test_ecos_runs_the_package_with_every_binding",)),
    Mutation("table-beyond-minus-speed-max", "src/wheelset/reduction/stepping.py",
             "table = self.table(h) if abs(speed) <= self.speed_max else None",
             "table = self.table(h) if speed <= self.speed_max else None",
             "a speed table extrapolated below -speed.max", ("tests/test_speed_tables.py",)),
    Mutation("expression-log10", "src/wheelset/studies/expressions.py",
             '"log": math.log}', '"log": math.log10}',
             "log in a linked-parameter expression as log10",
             ("tests/test_sweep.py::test_every_expression_function_means_what_numpy_means",)),
    Mutation("cowper-m-not-squared", "src/wheelset/fe/elements/timoshenko.py",
             "m2 = (inner_diameter / outer_diameter) ** 2",
             "m2 = (inner_diameter / outer_diameter)",
             "Cowper's coefficient with m for m^2", ("tests/test_timoshenko.py",)),
    Mutation("vertical-bearing-stiffness-ignored", "src/wheelset/fe/model.py",
             "k = self.vertical_stiffness\n"
             "        return self.radial_stiffness if math.isnan(k) else k",
             "k = self.vertical_stiffness\n        return self.radial_stiffness",
             "a bearing's vertical stiffness ignored (radial used)",
             ("tests/test_eigen.py::test_bearings_with_equal_directional_stiffnesses_are_isotropic",)),
    Mutation("table-check-multithreaded", "src/wheelset/fmu/options.py",
             "@limited_blas\ndef checked_table", "def checked_table",
             "the FMU build's table check on the caller's BLAS threads",
             ("tests/test_threads.py",)),
    Mutation("binary-check-multithreaded", "src/wheelset/fmu/native/build.py",
             "@limited_blas\ndef check_binary_steps", "def check_binary_steps",
             "the native binary's check on the caller's BLAS threads",
             ("tests/test_threads.py",)),
    Mutation("initial-unknowns-depend-on-everything", "src/wheelset/fmu/native/build.py",
             'ET.SubElement(initial, "Unknown", index=index[name], dependencies=output_refs[name])',
             'ET.SubElement(initial, "Unknown", index=index[name])',
             "the native FMU's outputs at initialization on every known, inputs included",
             ("tests/test_model_structure.py::test_wheelset_outputs_depend_on_no_input",)),
)


def scratch_copy(parent: Path, name: str) -> Path:
    target = parent / name
    shutil.copytree(ROOT, target, ignore=IGNORED)
    return target


def apply(mutation: Mutation, root: Path) -> None:
    """Apply a mutation in the copy at ``root``; ValueError when its target text is not
    found exactly once."""
    path = root / mutation.path
    text = path.read_text(encoding="utf-8")
    count = text.count(mutation.old)
    if count != 1:
        raise ValueError(f"{mutation.path}: expected the text {mutation.old!r} once, "
                         f"found it {count} times")
    path.write_text(text.replace(mutation.old, mutation.new), encoding="utf-8")


def run_tests(root: Path, tests, first: bool) -> tuple[int, list[str], float, str]:
    """pytest in the copy: (exit status, failing test ids, seconds, output tail)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(root / "src")] + [p for p in [os.environ.get("PYTHONPATH")] if p]),
        OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONDONTWRITEBYTECODE="1")
    # The copy is not beside the third-party hosts (../shared/tools): point its tests at
    # the repository's, and require them where they are, so that a mutation their tests
    # should catch is not passed by a skip.
    tools = Path(os.environ.get("WHEELSET_FMI_TOOLS", ROOT.parent / "shared" / "tools"))
    if (tools / "fmuCheck.linux64").is_file():
        env.update(WHEELSET_FMI_TOOLS=str(tools), WHEELSET_REQUIRE_HOSTS="1")
    command = [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider",
               *(["-x"] if first else []), *tests]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True,
                          timeout=1800)
    seconds = time.perf_counter() - start
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", done.stdout, flags=re.MULTILINE)
    return done.returncode, failed, seconds, (done.stdout + done.stderr)[-2000:]


def by_function(test_ids: list[str]) -> str:
    """``file::test[param]`` ids grouped by test function: ``test (count), ...``."""
    counts: dict[str, int] = {}
    for test_id in test_ids:
        name = test_id.split("::", 1)[-1].split("[", 1)[0]
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(f"{name} ({n})" for name, n in counts.items())


def check_import_path(root: Path) -> None:
    """The tests must import the copy's package, not an installed one."""
    env = dict(os.environ, PYTHONPATH=str(root / "src"))
    done = subprocess.run([sys.executable, "-c", "import wheelset; print(wheelset.__file__)"],
                          cwd=root, env=env, capture_output=True, text=True)
    found = Path(done.stdout.strip()).resolve()
    if done.returncode != 0 or root.resolve() not in found.parents:
        sys.exit(f"the scratch copy's package is not the one imported (got "
                 f"{done.stdout.strip() or done.stderr.strip()}); is wheelset installed "
                 "in a way that shadows PYTHONPATH?")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run these mutations")
    parser.add_argument("--first", action="store_true", help="stop at the first failure")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folders")
    parser.add_argument("--list", action="store_true", help="list the mutations")
    args = parser.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        unknown = sorted(set(args.only) - {m.name for m in MUTATIONS})
        if unknown:
            parser.error(f"unknown mutation(s) {', '.join(unknown)}; known: "
                         + ", ".join(m.name for m in MUTATIONS))
        chosen = tuple(m for m in MUTATIONS if m.name in args.only)
    if args.list:
        for m in chosen:
            print(f"{m.name:32s} {m.path:28s} {m.what}")
        return 0

    scratch = Path(tempfile.mkdtemp(prefix="wheelset_mutations_"))
    try:
        base = scratch_copy(scratch, "unchanged")
        check_import_path(base)
        tests = sorted({t for m in chosen for t in m.tests})
        status, failed, seconds, tail = run_tests(base, tests, first=False)
        print(f"unchanged copy: {' '.join(tests)}: exit {status} in {seconds:.0f} s",
              flush=True)
        if status != 0:
            print(tail)
            print("the unchanged copy fails its tests: no mutation result would mean "
                  "anything", file=sys.stderr)
            return 2
        rows, stale = [], []
        for mutation in chosen:
            root = scratch_copy(scratch, mutation.name)
            try:
                apply(mutation, root)
            except ValueError as exc:
                stale.append(f"{mutation.name}: {exc}")
                rows.append((mutation, "NOT APPLIED", []))
                continue
            status, failed, seconds, tail = run_tests(root, mutation.tests, args.first)
            verdict = (f"caught ({len(failed)} failing)" if status != 0 and failed
                       else "NOT CAUGHT" if status == 0 else f"ERROR (exit {status})")
            if verdict.startswith("ERROR"):
                print(tail)
            rows.append((mutation, verdict, failed))
            print(f"  {mutation.name}: {verdict} in {seconds:.0f} s", flush=True)
            if not args.keep:
                shutil.rmtree(root, ignore_errors=True)
        print()
        print("| mutation | file | what | result | failing tests (count) |")
        print("|---|---|---|---|---|")
        for mutation, verdict, failed in rows:
            print(f"| {mutation.name} | {mutation.path} | {mutation.what} | {verdict} | "
                  f"{by_function(failed)} |")
        for line in stale:
            print(f"stale mutation: {line}", file=sys.stderr)
        if stale:
            return 2
        return 0 if all(v.startswith("caught") for _, v, _ in rows) else 1
    finally:
        if args.keep:
            print(f"scratch copies kept in {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
