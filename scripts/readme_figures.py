"""The computed figures of the README and the manual, produced from the library and
written into README.md and docs/*.md.

    python3 scripts/readme_figures.py [--check] [--only NAME ...] [--jobs N] [--force]

Every figure the README or a manual page quotes from a computation (the paper's tables,
Campbell figures, reduction reports, speed tables, the FMU's validation, the closed
loop's step study, hunting speeds and their convergence, the wear study, ...) stands in
its page between markers, around a whole block or an inline span::

    <!-- figure: reduction-size -->10 modes + ...<!-- /figure -->

Each figure is defined below with the function that renders it from the library's
results and a tolerance, stated with its reason: exact text (whitespace aside) for a
figure well-conditioned at its printed precision; order of magnitude and target for
round-off-level figures, which change with the BLAS build.  The figures are computed by
groups, one per expensive computation (a reduction, a sweep, an FMU build), run side by
side in ``--jobs`` processes: about four minutes of computing in all (on a shared
two-core machine under other work, 6 to 7 minutes with ``--jobs 2``).

A figure may stand in several pages; every marked page (:func:`marked_files`: the
README and every page of the manual) is read, and every figure of the script must stand
in at least one of them.  Without ``--check`` each page is rewritten (atomically) where
a printed figure is outside its tolerance of the computed one (``--force``: every
figure).  With ``--check`` nothing is written: each such figure is reported with its
page, line and marker, printed against computed, and the exit status is 1.  Exit status
2: a page's markers are broken or a computation failed.

Benchmark figures are not here: they are measurements, each stated with its date and
machine.  Neither are the figures the tests measure on running FMUs (port outputs
against the full model, co-simulation runs, the pole identification from libcosim
runs): the tests hold them to their targets.
"""

from __future__ import annotations

import os

# Small dense matrices: threaded BLAS gains nothing here and loses much on a busy
# machine (see wheelset.threads).  Set before numpy loads.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import copy  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from types import SimpleNamespace  # noqa: E402
from typing import Callable  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "scripts"))

import numpy as np  # noqa: E402


class ReadmeError(ValueError):
    """A page's figure markers are broken (unclosed, nested, unknown)."""


# =========================================================================== checks

_NUMBER = re.compile(r"[+-]?(?:\d+(?:,\d{3})*(?:\.\d*)?|\.\d+)(?:e[+-]?\d+)?", re.IGNORECASE)


def _squash(text: str) -> str:
    """Whitespace runs as one space, ends stripped: line wrapping does not count."""
    return " ".join(text.split())


def normalised(text: str, block: bool) -> str:
    """An inline figure squashed (:func:`_squash`: the pages wrap their lines); a block
    line by line, trailing spaces and the blank ends dropped."""
    if not block:
        return _squash(text)
    return "\n".join(line.rstrip() for line in text.strip("\n").split("\n"))


def _numbers(text: str) -> tuple[list[float], str]:
    """The numbers of ``text`` and the text with each replaced by ``#``."""
    values = [float(m.group().replace(",", "")) for m in _NUMBER.finditer(text)]
    return values, _NUMBER.sub("#", _squash(text))


@dataclass(frozen=True)
class Exact:
    """The printed text is the computed text.

    Every check compares texts normalised by :func:`normalised` and answers None when
    ``printed`` is within its tolerance of ``computed``, else why not.
    """

    reason: str

    def differs(self, printed: str, computed: str) -> str | None:
        return None if printed == computed else "the text differs"


@dataclass(frozen=True)
class Magnitude:
    """Every number within ``factor`` of the computed one (in magnitude, either way)
    and below ``target``; the text around them equal.  ``factor`` inf: below ``target``
    only.  Two numbers both at most ``floor`` in magnitude match whatever their
    ratio."""

    reason: str
    factor: float = 10.0
    target: float = math.inf
    floor: float = 0.0

    def differs(self, printed: str, computed: str) -> str | None:
        (p_values, p_text), (c_values, c_text) = _numbers(printed), _numbers(computed)
        if p_text != c_text or len(p_values) != len(c_values):
            return "the text around the numbers differs"
        for p, c in zip(p_values, c_values):
            for what, value in (("printed", p), ("computed", c)):
                if not abs(value) < self.target:
                    return f"{what} {value:g} is not below its target {self.target:g}"
            small, big = sorted((abs(p), abs(c)))
            if math.isfinite(self.factor) and big > self.floor:
                if not (small > 0 and big <= self.factor * small):
                    return f"{p:g} and {c:g} are more than a factor {self.factor:g} apart"
        return None


@dataclass(frozen=True)
class Bound:
    """A printed upper bound: every printed number at least the computed one (in
    magnitude) and at most ``factor`` times it, so that it stays a tight bound
    (``factor`` inf: any bound); the text around equal."""

    reason: str
    factor: float = 3.0

    def differs(self, printed: str, computed: str) -> str | None:
        (p_values, p_text), (c_values, c_text) = _numbers(printed), _numbers(computed)
        if p_text != c_text or len(p_values) != len(c_values):
            return "the text around the numbers differs"
        for p, c in zip(p_values, c_values):
            if abs(p) < abs(c):
                return f"{p:g} is not a bound of {c:g}"
            if math.isfinite(self.factor) and abs(p) > self.factor * abs(c):
                return f"{p:g} is more than a factor {self.factor:g} above {c:g}"
        return None


@dataclass(frozen=True)
class Within:
    """Each number within its own absolute ``slack`` of the computed one (one entry a
    number, in order); the text around equal."""

    reason: str
    slack: tuple[float, ...]

    def differs(self, printed: str, computed: str) -> str | None:
        (p_values, p_text), (c_values, c_text) = _numbers(printed), _numbers(computed)
        if p_text != c_text or not len(p_values) == len(c_values) == len(self.slack):
            return "the text around the numbers differs"
        for p, c, s in zip(p_values, c_values, self.slack):
            if abs(p - c) > s:
                return f"{p:g} and {c:g} differ by more than {s:g}"
        return None


@dataclass(frozen=True)
class Relative:
    """Each number within ``rel`` of the computed one, relative, sign included; the
    text around equal."""

    reason: str
    rel: float

    def differs(self, printed: str, computed: str) -> str | None:
        (p_values, p_text), (c_values, c_text) = _numbers(printed), _numbers(computed)
        if p_text != c_text or len(p_values) != len(c_values):
            return "the text around the numbers differs"
        for p, c in zip(p_values, c_values):
            if abs(p - c) > self.rel * abs(c):
                return f"{p:g} and {c:g} differ by more than {self.rel:g} relative"
        return None


@dataclass(frozen=True)
class Table:
    """A markdown table: the same rows, each cell exact but those of ``columns``
    (``(index, check)`` pairs, index from 0), which their own check compares."""

    reason: str
    columns: tuple[tuple[int, object], ...] = ()

    def differs(self, printed: str, computed: str) -> str | None:
        p_rows = [r.strip() for r in printed.strip().splitlines()]
        c_rows = [r.strip() for r in computed.strip().splitlines()]
        if len(p_rows) != len(c_rows):
            return f"{len(p_rows)} rows printed, {len(c_rows)} computed"
        special = dict(self.columns)
        for i, (p_row, c_row) in enumerate(zip(p_rows, c_rows), 1):
            p_cells, c_cells = _cells(p_row), _cells(c_row)
            if len(p_cells) != len(c_cells):
                return f"row {i}: {len(p_cells)} cells printed, {len(c_cells)} computed"
            for j, (p, c) in enumerate(zip(p_cells, c_cells)):
                check = special.get(j) if i > 2 else None  # not the header or the rule
                why = (check.differs(p, c) if check is not None
                       else None if _squash(p) == _squash(c) else "the text differs")
                if why:
                    return f"row {i}, column {j + 1} ({p.strip()!r} against {c.strip()!r}): {why}"
        return None


def _cells(row: str) -> list[str]:
    return row.strip().strip("|").split("|") if row.startswith("|") else [row]


# =========================================================================== figures


@dataclass(frozen=True)
class Figure:
    """A computed figure of the README or the manual: its marker name, the group that
    computes it, its tolerance and the function that renders it from the group's results."""

    name: str
    group: str
    check: object
    render: Callable[[SimpleNamespace], str]


@dataclass(frozen=True)
class Group:
    """An expensive computation whose results several figures render."""

    name: str
    seconds: float  #: measured computing time [s], roughly: the longest start first
    compute: Callable[["Sources"], SimpleNamespace]


FIGURES: dict[str, Figure] = {}
GROUPS: dict[str, Group] = {}


def group(name: str, seconds: float):
    """Register a group's compute function."""
    def register(compute):
        GROUPS[name] = Group(name, seconds, compute)
        return compute
    return register


def figure(name: str, group_name: str, check):
    """Register a figure's render function."""
    def register(render):
        if name in FIGURES:
            raise ValueError(f"figure {name!r} defined twice")
        FIGURES[name] = Figure(name, group_name, check, render)
        return render
    return register


@dataclass(frozen=True)
class Sources:
    """The files the figures are computed from."""

    readme: Path = ROOT / "README.md"
    manual: Path = ROOT / "docs"
    model: Path = ROOT / "models" / "ru1sh_wheelset.toml"
    system: Path = ROOT / "systems" / "closed_loop.toml"
    hunting_system: Path = ROOT / "systems" / "hunting.toml"
    study: Path = ROOT / "studies" / "wear.toml"


def e(value: float, digits: int = 2) -> str:
    """``value`` in scientific notation with ``digits`` significant digits and no
    padded exponent: ``4.3e-7``."""
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def percent(value: float) -> str:
    return f"{100 * value:.0f} %"


def rounded_up(value: float, digits: int) -> float:
    """``value`` > 0 rounded up to ``digits`` significant digits: a bound of it."""
    exponent = math.floor(math.log10(value)) - digits + 1
    return math.ceil(value / 10.0 ** exponent * (1 - 1e-12)) * 10.0 ** exponent


def decade(value: float) -> str:
    """The power of ten at or above ``value`` > 0: a bound of a round-off-level figure
    that holds where its digits move."""
    return f"1e{math.ceil(math.log10(value) - 1e-12)}"


#: Reasons of the tolerances used more than once.
EXACT = Exact("well-conditioned at the printed digits")
ROUND_OFF = "round-off level: moves with the BLAS build"

# --------------------------------------------------------------------------- paper, FE model


@group("paper", 5)
def _paper(sources: Sources) -> SimpleNamespace:
    import scipy.linalg as sla

    from wheelset.fe.assembly import DampingSpec, assemble, damping_spec, system_at
    from wheelset.fe.campbell import ScanOptions
    from wheelset.fe.eigen import EigenOptions, modes, state_matrix, without_rigid_zeros
    from wheelset.fe.model import load_model, parse_model
    from wheelset.fe.paper import paper_tables

    model = load_model(sources.model)
    matrices = assemble(model)
    data = tomllib.loads(sources.model.read_text())
    data["shaft"] = {**data.get("shaft", {}), "theory": "timoshenko"}
    pairs = {}
    for theory, m in (("euler-bernoulli", model), ("timoshenko", parse_model(data))):
        found = modes(system_at(assemble(m), 0.0, DampingSpec()), 12,
                      EigenOptions(method="dense"))
        whirl = sorted(lam.imag / (2 * math.pi) for lam, k in zip(found.eigenvalues,
                                                                   found.kinds)
                       if k in ("forward", "backward"))
        if len(whirl) < 6:
            raise RuntimeError(f"{theory}: {len(whirl)} whirl modes among the lowest 12, "
                               "expected three lateral pairs")
        pairs[theory] = whirl[0:6:2]
    system = system_at(matrices, 0.0, damping_spec(model))
    lam, vec = sla.eig(state_matrix(system))
    _, kept, _ = without_rigid_zeros(system, lam, vec)
    wheels = [d for d in model.disks if d.is_wheel]
    return SimpleNamespace(model=model, tables=paper_tables(model), pairs=pairs,
                           rigid_split=float(np.abs(np.setdiff1d(lam, kept)).max()),
                           inboard=min(abs(w.position - b.position) for w in wheels
                                       for b in model.bearings),
                           scan=ScanOptions())


@figure("shear-pairs", "paper", EXACT)
def _(r):
    eb, tim = (" / ".join(f"{f:.2f}" for f in r.pairs[t])
               for t in ("euler-bernoulli", "timoshenko"))
    return f"{eb} Hz to {tim} Hz"


@figure("rigid-split", "paper", Magnitude(f"{ROUND_OFF} (a double zero split by round-off)",
                                          factor=10))
def _(r):
    return f"`+-{e(r.rigid_split, 1)}`"


@figure("paper-tables", "paper", EXACT)
def _(r):
    return r.tables.markdown(level=3)


def _paper_differences(r) -> list[float]:
    return [abs(row.ours_hz - row.paper_hz) / row.paper_hz for row in r.tables.table2
            if row.role != "rigid"]


@figure("paper-frequency-range", "paper", EXACT)
def _(r):
    d = _paper_differences(r)
    return f"{100 * min(d):.0f} % to {100 * max(d):.0f} %"


def _row(r, role: str):
    return next(row for row in r.tables.table2 if row.role == role)


@figure("paper-torsion", "paper", EXACT)
def _(r):
    row = _row(r, "torsional")
    return f"{row.ours_hz:.1f} Hz here, {row.paper_hz:.1f} Hz in the paper"


@figure("paper-torsion-stiffness", "paper", EXACT)
def _(r):
    row = _row(r, "torsional")
    return f"{(row.paper_hz / row.ours_hz) ** 2:.2f}"  # f ~ sqrt(k): the stiffness ratio


@figure("paper-split", "paper", EXACT)
def _(r):
    return f"{_row(r, 'lateral 1').paper_hz:.1f} / {_row(r, 'lateral 2').paper_hz:.1f} Hz"


@figure("ours-split", "paper", EXACT)
def _(r):
    rest = r.tables.table1[1].ours_hz
    return (f"{_row(r, 'lateral 1').ours_hz:.1f} / {_row(r, 'lateral 2').ours_hz:.1f} Hz, "
            f"from {rest:.1f} Hz at rest")


@figure("wheel-inboard", "paper", EXACT)
def _(r):
    return f"{r.inboard:.2f} m"


@figure("scan-grid", "paper", EXACT)
def _(r):
    return f"{r.scan.grid} speeds ({r.model.speed_max / (r.scan.grid - 1):g} rad/s apart"


# --------------------------------------------------------------------------- Campbell


@group("campbell", 4)
def _campbell(sources: Sources) -> SimpleNamespace:
    from wheelset.fe.assembly import assemble, damping_spec
    from wheelset.fe.campbell import SweepOptions, critical_speeds, sweep, threshold_scan
    from wheelset.fe.eigen import EigenOptions
    from wheelset.fe.model import load_model

    # What `wheelset campbell` computes: its default 101 speeds and 8 branches, the
    # scan by Arnoldi.
    model = load_model(sources.model)
    matrices = assemble(model)
    damping = damping_spec(model)
    result = sweep(matrices, np.linspace(0.0, model.speed_max, 101), damping,
                   options=SweepOptions(count=8))
    critical = critical_speeds(result)
    arnoldi = EigenOptions(method="arnoldi")
    thresholds = {frame: threshold_scan(matrices, damping_spec(model, frame),
                                        model.speed_max, eigen=arnoldi).threshold
                  for frame in ("rotating", "stationary")}
    return SimpleNamespace(
        model=model, thresholds=thresholds,
        backward=next(c.speed for c in critical if c.kind == "backward"),
        forward=next(c.speed for c in critical if c.kind == "forward"))


@figure("campbell-backward", "campbell", EXACT)
def _(r):
    return f"{r.backward:.1f}"


@figure("campbell-forward", "campbell", EXACT)
def _(r):
    return f"{r.forward:.1f}"


@figure("campbell-threshold", "campbell", EXACT)
def _(r):
    return f"{r.thresholds['rotating']:.2f}"


@figure("campbell-stationary", "campbell", EXACT)
def _(r):
    t = r.thresholds["stationary"]
    return f"none up to {r.model.speed_max:g} rad/s" if t is None else f"{t:.2f} rad/s"


# --------------------------------------------------------------------------- reduction


def _report(sources: Sources, **options) -> SimpleNamespace:
    """What `wheelset reduce` computes: the reduction and its truncation-error report."""
    from wheelset.fe.model import load_model
    from wheelset.reduction import ReductionOptions, reduce_model, truncation_error

    model = load_model(sources.model)
    reduction = reduce_model(model, ReductionOptions(**options))
    return SimpleNamespace(model=model, reduction=reduction,
                           report=truncation_error(reduction))


@group("reduction", 30)
def _reduction(sources: Sources) -> SimpleNamespace:
    return _report(sources)


@figure("reduction-size", "reduction", Exact("counts of a reduction whose rank cuts sit in "
                                             "wide gaps (x18 and more)"))
def _(r):
    b, red, rep = r.reduction.basis, r.reduction.reduced, r.report
    return (f"fmax {rep.band:g} Hz: {b.n_modes} modes + {b.n_static} static-correction + "
            f"{b.n_augmented} augmentation vectors = {red.n_states // 2} DOFs, "
            f"{red.n_states} states (from {r.reduction.matrices.n_dof} DOFs); speeds "
            + ", ".join(f"{w:g}" for w in rep.speeds) + " rad/s")


@figure("reduction-eigen-error", "reduction",
        Magnitude("a truncation error whose digits move with the BLAS build (4.3e-7 and "
                  "3.8e-7 measured)", factor=3, target=1e-3))
def _(r):
    return f"{r.report.eigen_error:.0e}"


@figure("reduction-response-error", "reduction", EXACT)
def _(r):
    return f"{r.report.response_error.max():.1e}"


@figure("reduction-static-error", "reduction", Magnitude(ROUND_OFF, factor=10, target=1e-8))
def _(r):
    return f"{r.report.static_error:.0e}"


@figure("reduction-static-error-without", "reduction", EXACT)
def _(r):
    return f"{r.report.static_error_without:.1e}"


@figure("reduction-threshold", "reduction", EXACT)
def _(r):
    full, reduced = r.report.threshold_full, r.report.threshold_reduced
    if f"{full:.4f}" != f"{reduced:.4f}":
        return f"{full:.4f} rad/s full, {reduced:.4f} rad/s reduced"
    return f"{full:.4f} rad/s both"


@figure("reduction-threshold-error", "reduction",
        Magnitude("the scans' Brent tolerance (1e-7) and round-off", factor=10, target=1e-2))
def _(r):
    return f"{r.report.threshold_error:.0e}"


@figure("full-size", "reduction", EXACT)
def _(r):
    return f"{r.reduction.matrices.n_dof} DOFs, {2 * r.reduction.matrices.n_dof} states"


@figure("reduced-states", "reduction", EXACT)
def _(r):
    return f"{r.reduction.reduced.n_states}"


@group("reduction-no-augmentation", 25)
def _no_augmentation(sources: Sources) -> SimpleNamespace:
    return _report(sources, augmentation=False)


@figure("no-augmentation-decay", "reduction-no-augmentation", EXACT)
def _(r):
    top = r.model.speed_max
    first = min((m for m in r.report.modes if m.speed == top and m.kind == "forward"),
                key=lambda m: abs(m.full))
    return percent(first.decay_error_raw)


@figure("no-augmentation-bearing-forces", "reduction-no-augmentation", EXACT)
def _(r):
    names = r.reduction.reduced.output_names
    rows = [i for i, n in enumerate(names) if n.startswith("F_") and "_bearing_" in n]
    return percent(r.report.response_error[:, rows, :].max())


# --------------------------------------------------------------------------- free supports


@group("free", 11)
def _free(sources: Sources) -> SimpleNamespace:
    from wheelset.fe.assembly import assemble, damping_spec, system_at
    from wheelset.fe.eigen import modes

    found = _report(sources, supports="free")
    free = assemble(found.model, supports="free")
    top = found.model.speed_max
    nutation = modes(system_at(free, top, damping_spec(found.model)), 12)
    growing = max(nutation.eigenvalues, key=lambda lam: lam.real)
    return SimpleNamespace(**vars(found), nutation=complex(growing), top=top)


@figure("free-size", "free",
        Within("the augmentation cut of the free basis falls among gaps of like width "
               "(x5.0 at 23, x4.9 at 25, x6.9 at 27 vectors): round-off picks among them",
               slack=(0, 0, 0, 4, 8)))
def _(r):
    b = r.reduction.basis
    return (f"{b.n_carried} rigid-body + {b.n_modes} modes + {b.n_static} static-correction "
            f"+ {b.n_augmented} augmentation vectors = {r.reduction.reduced.n_states} states")


_FREE_ERROR = "a truncation error of the free basis, whose size moves with its augmentation count"


@figure("free-eigen-error", "free", Magnitude(_FREE_ERROR, factor=3, target=1e-3))
def _(r):
    return e(r.report.eigen_error, 1)


@figure("free-lowest-frequency", "free", EXACT)
def _(r):
    return f"{r.report.frequencies_hz[0][0]:.1f} Hz"


@figure("free-response-error", "free", Magnitude(_FREE_ERROR, factor=3, target=1e-2))
def _(r):
    return e(r.report.response_error.max(), 1)


@figure("free-static-error", "free", Magnitude(ROUND_OFF, factor=10, target=1e-8))
def _(r):
    return e(r.report.static_error, 1)


@figure("free-nutation", "free", EXACT)
def _(r):
    lam = r.nutation
    return (f"`alpha = {lam.real:+.2f}` 1/s at {r.top:g} rad/s, "
            f"{abs(lam.imag) / (2 * math.pi):.0f} Hz")


# --------------------------------------------------------------------------- the FMU


@group("fmu", 27)
def _fmu(sources: Sources) -> SimpleNamespace:
    """What ``build_fmu.py`` computes, the native FMU compiled for Linux alone (the
    binary that runs here; the other platforms' compile changes no number)."""
    import platform

    from wheelset.reduction import stepping
    from wheelset.fmu import default_step, reduce_for_fmu
    from wheelset.fmu.validation import validate
    from wheelset.fe.model import load_model
    from wheelset.fmu.native.build import NativeOptions, build_native_fmu

    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise RuntimeError("the FMU figures need x86_64 Linux: the build steps its "
                           "compiled Linux binary")
    model = load_model(sources.model)
    reduced = reduce_for_fmu(model)
    with tempfile.TemporaryDirectory(prefix="readme_figures_") as tmp:
        fmu, check = build_native_fmu(reduced, Path(tmp) / f"{model.name}.fmu",
                                      model.description,
                                      native=NativeOptions(platforms=("linux64",)))
        report = validate(str(fmu), model, reduced)
    h = default_step(reduced)
    lower = {d: stepping.SpeedTable.fit(reduced.A0, reduced.A1, reduced.B, h,
                                        reduced.speed_max, d) for d in (4, 5)}
    worst = dict.fromkeys(lower, 0.0)
    for w in np.linspace(-reduced.speed_max, reduced.speed_max, check.speeds):
        exact = stepping.step_matrix(reduced.A0, reduced.A1, reduced.B, w, h)
        for d, table in lower.items():
            worst[d] = max(worst[d], stepping.table_error(table.matrices(w), exact,
                                                          reduced.n_states))
    rates = np.linalg.eigvals(reduced.A(0.0))
    return SimpleNamespace(reduced=reduced, check=check, report=report, step=h,
                           lower=worst, fastest=float(np.abs(rates).max()))


@figure("speed-table", "fmu", EXACT)
def _(r):
    return f"degree {r.check.table.degree} at the default step `h = {e(r.step, 1)} s`"


@figure("speed-table-error", "fmu", Magnitude(ROUND_OFF, factor=10, target=1e-12))
def _(r):
    return f"{e(r.check.worst_error, 1)}"


@figure("speed-table-lower", "fmu", Exact("Chebyshev truncation errors, far above round-off"))
def _(r):
    return "degree " + ", ".join(f"{d}: {e(v)}" for d, v in r.lower.items())


@figure("binary-error", "fmu", Magnitude(ROUND_OFF, factor=10, target=1e-12))
def _(r):
    return e(r.check.binary_error, 1)


@figure("stiff-rate", "fmu", EXACT)
def _(r):
    return e(r.fastest, 1)


@figure("fastest-step", "fmu", EXACT)
def _(r):
    return e(2.0 / r.fastest, 1)  # forward Euler's limit h < 2/|lambda| of that mode alone


@group("euler", 90.0)
def _euler(sources: Sources) -> SimpleNamespace:
    """Forward Euler's step limit over the FMU's admitted speeds, as build_fmu.py prints
    it, for the default model and the variants the README compares."""
    from wheelset.fmu import euler_limit, reduce_for_fmu, speed_limit
    from wheelset.fe.model import load_model
    from wheelset.reduction import ReductionOptions, reduce_model

    model = load_model(sources.model)
    reduced = reduce_for_fmu(model)
    free = reduce_model(model, ReductionOptions(supports="free")).reduced
    plain = reduce_model(model, ReductionOptions(static_correction=False)).reduced
    return SimpleNamespace(default=euler_limit(reduced), top=speed_limit(reduced),
                           free=euler_limit(free), plain=euler_limit(plain))


# Eigenvalues of the reduced model, well conditioned at 3 digits (their round-off is
# eps times the spectral radius, 1e-10 relative).
@figure("explicit-step", "euler", EXACT)
def _(r):
    return e(r.default.step, 1)


@figure("explicit-speed", "euler", EXACT)
def _(r):
    return f"{r.top:g}"


@figure("explicit-mode", "euler", EXACT)
def _(r):
    lam = r.default.eigenvalue
    zeta = -lam.real / abs(lam)
    def four(v):  # four significant digits, written out
        return f"{float(f'{v:.4g}'):.0f}"

    return (f"`lambda = {four(lam.real)} +- {four(abs(lam.imag))}i` 1/s "
            f"({abs(lam.imag) / (2 * np.pi) / 1e3:.0f} kHz, damping ratio {zeta:.2g}) at "
            f"`omega = {r.default.speed:g}` rad/s")


@figure("explicit-step-free", "euler", EXACT)
def _(r):
    return e(r.free.step, 1)


@figure("explicit-step-plain", "euler", EXACT)
def _(r):
    return e(r.plain.step, 1)


@figure("fmu-threshold", "fmu", EXACT)
def _(r):
    return f"{r.reduced.stability_threshold:.1f}"


_ERA = ("identification errors (ERA on exact steps) at round-off level, which moves "
        "with the BLAS build (9e-11 and 4e-9 seen for one): within a factor 30 above "
        "1e-8, any value below, and below the validation's target")


@figure("validation-table", "fmu",
        Table(f"FE eigenvalues exact; {_ERA}",
              columns=((4, Magnitude(_ERA, factor=30, target=1e-3, floor=1e-8)),
                       (5, Magnitude(_ERA, factor=30, target=1e-2, floor=1e-8)))))
def _(r):
    """Every checked mode at every speed, a lateral pair at rest (one eigenvalue, two
    modes) as one row with the worse errors; the torsional mode at rest only (it does
    not depend on the speed)."""
    lines = ["| omega [rad/s] | mode | FE alpha [1/s] | FE f [Hz] | f error | alpha error |",
             "|---:|---|---:|---:|---:|---:|"]
    for s in r.report.speeds:
        rows: list[list] = []
        for m in (m for m in s.matches if m.checked):
            if m.kind == "torsional" and s.speed != 0:
                continue
            if rows and abs(rows[-1][1] - m.fe) <= r.report.options.degenerate * abs(m.fe):
                # the other half of a lateral pair: one eigenvalue, two modes
                rows[-1][0] = "lateral pair"
                rows[-1][2] = max(rows[-1][2], m.frequency_error)
                rows[-1][3] = max(rows[-1][3], m.decay_error)
                continue
            kind = f"{m.kind} (growing)" if m.fe.real > 0 else m.kind
            rows.append([kind, m.fe, m.frequency_error, m.decay_error])
        for kind, fe, df, da in rows:
            lines.append(f"| {s.speed:g} | {kind} | {fe.real:+.5f} | "
                         f"{fe.imag / (2 * math.pi):.4f} | {df:.0e} | {da:.0e} |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- closed loop


def _description(sources: Sources):
    from wheelset.vehicle import system

    return system.load_description(sources.system)


def _free_wheelset(desc, model=None):
    """The closed loop's wheelset: the free FMU's reduced model (as `wheelset system
    study`)."""
    from wheelset.fmu import reduce_for_fmu
    from wheelset.reduction import ReductionOptions

    return reduce_for_fmu(desc.model if model is None else model,
                          ReductionOptions(supports="free"))


@group("system-stability", 7)
def _system_stability(sources: Sources) -> SimpleNamespace:
    from wheelset.vehicle import coupled, coupling_study, cosim, track
    from wheelset.fmu import reduce_for_fmu
    from wheelset.fe.model import parse_model

    desc = _description(sources)
    reduced = _free_wheelset(desc)

    def study(omega, loop=None, wheelset=reduced):
        loop = dataclasses.replace(desc.loop if loop is None else loop, omega=omega)
        return coupling_study.stability_study(coupled.reduced_wheelset(wheelset, omega),
                                              loop)

    by_speed = {w: study(w) for w in sorted({0.0, desc.omega, -desc.model.speed_max},
                                            key=abs)}
    base = by_speed[desc.omega].bisection.step
    ratios = {}
    for key, change in (("damping", "vertical_damping"), ("stiffness", "vertical_stiffness")):
        contacts = {w: dataclasses.replace(p, **{change: 2 * getattr(p, change)})
                    for w, p in desc.contacts.items()}
        other = study(desc.omega, dataclasses.replace(desc.loop, contacts=contacts))
        ratios[key] = other.bisection.step / base
    data = tomllib.loads(Path(desc.model.source).read_text())
    mass_changes = []
    for scale in (0.5, 2.0):
        changed = copy.deepcopy(data)
        for disk in changed["disks"]:
            disk["mass"] *= scale
        other = study(desc.omega, wheelset=_free_wheelset(desc, parse_model(changed)))
        mass_changes.append(abs(other.bisection.step / base - 1.0))
    # The ground model on undamped vertical contact springs: material damping alone.
    contact = track.ContactParameters(vertical_damping=0.0, lateral_stiffness=0.0,
                                      lateral_damping=0.0)
    ground = coupled.reduced_wheelset(reduce_for_fmu(desc.model), 0.0)
    loop = coupled.Loop({w: contact for w in desc.contacts}, {}, 0.0)
    fb = cosim.feedback(ground, loop)
    radii = {h: cosim.spectral_radius(ground, fb, h) for h in (5e-5, 1e-4, 5e-4)}
    vertical = next(iter(desc.contacts.values()))
    return SimpleNamespace(desc=desc, by_speed=by_speed, ratios=ratios, radii=radii,
                           mass_change=max(mass_changes), contact=vertical)


def _at(r, omega):
    return r.by_speed[omega].bisection.step


@figure("system-step", "system-stability", EXACT)
def _(r):
    return f"{_at(r, r.desc.omega):.2e}"


@figure("system-step-rest", "system-stability", EXACT)
def _(r):
    return f"{_at(r, 0.0):.2e}"


@figure("system-step-top", "system-stability", EXACT)
def _(r):
    return f"{_at(r, -r.desc.model.speed_max):.2e}"


@figure("system-step-short", "system-stability", EXACT)
def _(r):
    return e(_at(r, r.desc.omega))


@figure("system-critical-frequency", "system-stability", EXACT)
def _(r):
    return f"{r.by_speed[r.desc.omega].critical_frequency:.0f} Hz"


@figure("system-mode-mass", "system-stability", EXACT)
def _(r):
    """The mass that the critical mode's frequency implies on the vertical contact
    spring, ``k_z / (2 pi f)^2``."""
    f = r.by_speed[r.desc.omega].critical_frequency
    mass = r.contact.vertical_stiffness / (2 * math.pi * f) ** 2
    return f"`sqrt(k_z/m) = 2 pi {f:.0f} Hz` with `m = {mass:.0f} kg`"


@figure("system-single-mass-limit", "system-stability", EXACT)
def _(r):
    study = r.by_speed[r.desc.omega]
    return f"`h < 2 c/(3 k) = {e(study.predictions[study.limiting])} s`"


@figure("system-damping-ratio", "system-stability", EXACT)
def _(r):
    return f"{r.ratios['damping']:.2f}"


@figure("system-stiffness-ratio", "system-stability", EXACT)
def _(r):
    return f"{r.ratios['stiffness']:.2f}"


@figure("system-mass-change", "system-stability", EXACT)
def _(r):
    return percent(r.mass_change)


@figure("system-undamped-radius", "system-stability", EXACT)
def _(r):
    return f"{r.radii[1e-4]:.4f}"


@figure("system-undamped-radius-large", "system-stability", EXACT)
def _(r):
    return f"{r.radii[5e-4]:.3f}"


@figure("system-limit-over-delay", "system-stability", EXACT)
def _(r):
    ratio = _at(r, r.desc.omega) * r.contact.vertical_stiffness / r.contact.vertical_damping
    return f"`h_max ~ {ratio:.1f} c_z/k_z`"


@group("system-accuracy", 31)
def _system_accuracy(sources: Sources) -> SimpleNamespace:
    """What `wheelset system study` computes for its table (its default steps and
    time)."""
    from wheelset.vehicle import coupled, coupling_study

    desc = _description(sources)
    wheelset = coupled.reduced_wheelset(_free_wheelset(desc), desc.omega)
    found = coupling_study.step_convergence(wheelset, desc, (4e-5, 2e-5, 1e-5, 5e-6, 2.5e-6),
                                            0.02)
    return SimpleNamespace(desc=desc, found=found, groups=tuple(coupling_study.COLUMN_GROUPS))


@figure("system-accuracy-table", "system-accuracy", EXACT)
def _(r):
    return _figure_table(r)


@figure("system-order", "system-accuracy", EXACT)
def _(r):
    return f"{r.found.order:.2f}"


def _contact_error(r) -> float:
    """The contact forces' error at the description file's step."""
    i = r.found.steps.index(r.desc.step)
    return r.found.errors[i]["contact forces"]


@figure("system-error-per-step", "system-accuracy", EXACT)
def _(r):
    return f"`{e(_contact_error(r) / r.desc.step)} * h`"


@figure("system-guidance-error", "system-accuracy", EXACT)
def _(r):
    return percent(_contact_error(r))


@group("suspension-cut", 40)
def _suspension_cut(sources: Sources) -> SimpleNamespace:
    """What `wheelset system study --cut suspension` computes: the loop cut at the
    primary suspension, the contact inside the wheelset FMU (its default steps and
    time), its stable step at the loop's speed; the same with the suspension forces
    passed as they are (no extrapolation), that step's c/k scaling; and the error at
    2e-4 s by extrapolation."""
    from wheelset.cli.system import STUDY_STEPS
    from wheelset.vehicle import coupled, coupling_study, embedded_contact
    from wheelset.vehicle.system.description import SUSPENSION_CUT_EXTRAPOLATION

    desc = dataclasses.replace(_description(sources), cut="suspension")
    inside = embedded_contact.with_contact(_free_wheelset(desc),
                                           embedded_contact.contact_laws(desc.contacts))
    wheelset = coupled.reduced_wheelset(inside, desc.omega)
    found = coupling_study.step_convergence(wheelset, desc, STUDY_STEPS["suspension"], 0.02)
    studies = {steps: coupling_study.stability_study(
        wheelset, dataclasses.replace(desc, extrapolation=steps).loop)
        for steps in EXTRAPOLATIONS}
    study, plain_study = studies[SUSPENSION_CUT_EXTRAPOLATION], studies[0.0]
    plain = dataclasses.replace(desc, extrapolation=0.0)
    ratios = {}
    for key, change in (("damping", "damping_x"), ("stiffness", "stiffness_x")):
        suspensions = {b: dataclasses.replace(p, **{change: 2 * getattr(p, change)})
                       for b, p in plain.suspensions.items()}
        other = coupling_study.stability_study(
            wheelset, dataclasses.replace(plain, suspensions=suspensions).loop)
        ratios[key] = other.bisection.step / plain_study.bisection.step
    by_extrapolation = {}
    for steps in EXTRAPOLATIONS:  # the description's own at the target step: `found`
        errors = (found.errors[found.steps.index(TARGET_STEP)]
                  if steps == SUSPENSION_CUT_EXTRAPOLATION else coupling_study.step_convergence(
                      wheelset, dataclasses.replace(desc, extrapolation=steps),
                      (TARGET_STEP,), 0.02).errors[0])
        by_extrapolation[steps] = (errors, studies[steps].bisection.step)
    sampled = {h: _rate_at_sample_error(wheelset, dataclasses.replace(desc, step=h,
                                                                      stop_time=0.02))
               for h in (2 * TARGET_STEP, TARGET_STEP, TARGET_STEP / 2)}
    return SimpleNamespace(desc=desc, found=found, study=study, plain=plain_study,
                           ratios=ratios, by_extrapolation=by_extrapolation, sampled=sampled,
                           groups=tuple(coupling_study.COLUMN_GROUPS))


def _rate_at_sample_error(wheelset, desc) -> float:
    """The contact forces' difference from the monolithic loop of the implied system cut
    at the suspension, its damper term's rail rate (the chord of the step before each
    sample) replaced by the rail's rate at the sample: what of the difference is that
    sampling."""
    from wheelset.vehicle import coupling_study, system, track

    run = coupling_study.implied_history(wheelset, desc)
    reference = system.monolithic_history(desc, run.time)
    h, values = desc.step, run.values.copy()
    for wheel, params in desc.loop.contacts.items():
        rail, law = track.contact_rail(params)
        speed = track.travel_speed(desc.omega, params.rolling_radius)
        s = np.cumsum(np.full(len(run.time), speed * h))  # the travel, summed as the FMU does
        held = rail.chord(run.time - h, s - speed * h, speed, h)
        change = rail.rate(run.time, s, speed) - held
        for i, axis in enumerate("yz"):
            values[:, run.names.index(f"wheelset.F_rail_{wheel}_{axis}")] += (
                law.damping[i + 1] * change[:, i])
    names = [n for n in run.names if n.startswith("wheelset.F_rail_")]
    return coupling_study.difference(system.History(run.time, run.names, values),
                                     reference, names)


#: The suspension cut's step of the issue's target, twenty times the contact cut's [s].
TARGET_STEP = 2e-4
#: Extrapolations [communication steps] of the table of the suspension cut.
EXTRAPOLATIONS = (0.0, 0.5, 1.0, 1.5, 2.0)


@figure("cut-accuracy-table", "suspension-cut", EXACT)
def _(r):
    return _figure_table(r)


def _figure_table(r) -> str:
    lines = ["| step [s] | " + " | ".join(r.groups) + " |", "|---:|" + "---:|" * len(r.groups)]
    for h, errors in zip(r.found.steps, r.found.errors):
        lines.append(f"| {h:g} | " + " | ".join(f"{errors[g]:.2e}" for g in r.groups) + " |")
    return "\n".join(lines)


@figure("cut-extrapolation-table", "suspension-cut", EXACT)
def _(r):
    lines = ["| extrapolation [steps] | " + " | ".join(r.groups) + " | largest stable step [s] |",
             "|---:|" + "---:|" * (len(r.groups) + 1)]
    for steps, (errors, stable) in r.by_extrapolation.items():
        lines.append(f"| {steps:g} | " + " | ".join(f"{errors[g]:.2e}" for g in r.groups)
                     + f" | {stable:.3g} |")
    return "\n".join(lines)


@figure("cut-order", "suspension-cut", EXACT)
def _(r):
    return f"{r.found.order:.2f}"


@figure("cut-contact-error", "suspension-cut", EXACT)
def _(r):
    """The contact forces' error at 2e-4 s, twenty times the contact cut's step."""
    return f"{100 * r.found.errors[r.found.steps.index(TARGET_STEP)]['contact forces']:.1f} %"


@figure("cut-plain-contact-error", "suspension-cut", EXACT)
def _(r):
    """The same with the suspension forces passed as they are."""
    return f"{100 * r.by_extrapolation[0.0][0]['contact forces']:.1f} %"


@figure("cut-sampled-error", "suspension-cut", EXACT)
def _(r):
    return f"{100 * r.sampled[TARGET_STEP]:.1f} %"


@figure("cut-sampled-order", "suspension-cut", EXACT)
def _(r):
    from wheelset.vehicle import coupling_study

    return f"{coupling_study.observed_order(list(r.sampled), list(r.sampled.values())):.1f}"


@figure("cut-step", "suspension-cut", EXACT)
def _(r):
    return f"{r.study.bisection.step:.2e}"


@figure("cut-plain-step", "suspension-cut", EXACT)
def _(r):
    return f"{r.plain.bisection.step:.2e}"


@figure("cut-delay-limit", "suspension-cut", EXACT)
def _(r):
    return f"`2 c_x/(3 k_x) = {e(r.plain.delay_limits[r.plain.limiting], 3)} s`"


@figure("cut-damping-ratio", "suspension-cut", EXACT)
def _(r):
    return f"{r.ratios['damping']:.2f}"


@figure("cut-stiffness-ratio", "suspension-cut", EXACT)
def _(r):
    return f"{r.ratios['stiffness']:.2f}"


# --------------------------------------------------------------------------- hunting


@group("hunting", 21)
def _hunting(sources: Sources) -> SimpleNamespace:
    """What `wheelset hunting MODEL --contact centre --conicity 0.05 0.2 0.4 --reduced 500`
    computes."""
    from wheelset.vehicle import hunting
    from wheelset.fe.model import load_model

    model = load_model(sources.model)
    basis = hunting.reduced_basis(model, 500.0)
    rows = {}
    for conicity in (0.05, 0.2, 0.4):
        contact = hunting.Contact(conicity=conicity, on_cone=False)
        rows[conicity] = {
            variant: hunting.analyse(hunting.build_system(
                model, contact, variant=variant, basis=basis if variant == "reduced"
                else None), hunting.HuntingOptions(sweep=2))
            for variant in ("flexible", "rigid", "reduced")}
    geo = hunting.build_system(model, variant="rigid").geometry
    return SimpleNamespace(model=model, rows=rows, geometry=geo)


@figure("hunting-table", "hunting", EXACT)
def _(r):
    from wheelset.vehicle.hunting import klingel_wavelength
    from wheelset.cli.hunting import polar

    def speed(res):
        return (f"stable to {res.speed_max:.1f}" if res.critical_speed is None
                else f"{res.critical_speed:.3f} ({res.critical_speed * 3.6:.1f})")

    def frequency(res):
        return "-" if res.hunting is None else f"{res.hunting.frequency_hz:.3f}"

    lines = ["| conicity | Klingel wavelength [m] | rigid `V_c` [m/s] (km/h) | rigid f [Hz] | "
             "flexible `V_c` [m/s] (km/h) | flexible f [Hz] | flexible - rigid | flexible "
             "mode: `a0*yaw`, torsion (per unit lateral) | reduced, fmax 500 Hz |",
             "|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    g = r.geometry
    for conicity, row in r.rows.items():
        flexible, rigid, reduced = row["flexible"], row["rigid"], row["reduced"]
        if flexible.critical_speed is None or rigid.critical_speed is None:
            gap = shape = "-"
        else:
            d = flexible.critical_speed - rigid.critical_speed
            gap = f"{d:+.3f} m/s ({100 * d / rigid.critical_speed:+.2f} %)"
            shape = f"{polar(flexible.hunting.yaw)}, {polar(flexible.hunting.torsion)}"
        reduced_speed = (f"stable to {reduced.speed_max:.1f}" if reduced.critical_speed is None
                         else f"{reduced.critical_speed:.3f}")
        lines.append(f"| {conicity:g} | "
                     f"{klingel_wavelength(g.rolling_radius, g.semi_distance, conicity):.2f} | "
                     f"{speed(rigid)} | {frequency(rigid)} | {speed(flexible)} | "
                     f"{frequency(flexible)} | {gap} | {shape} | {reduced_speed} |")
    return "\n".join(lines)


@figure("hunting-spin", "hunting", EXACT)
def _(r):
    return f"{r.rows[0.2]['flexible'].critical_spin:.1f} rad/s at conicity 0.2"


@figure("hunting-speed-range", "hunting", EXACT)
def _(r):
    return f"{r.model.speed_max * r.geometry.rolling_radius:.0f} m/s"


@figure("hunting-torsion-share", "hunting", EXACT)
def _(r):
    shares = [abs(row["flexible"].hunting.torsion) for row in r.rows.values()
              if row["flexible"].hunting is not None]
    return f"{100 * min(shares):.0f} to {100 * max(shares):.0f} %"


@group("hunting-checks", 7)
def _hunting_checks(sources: Sources) -> SimpleNamespace:
    """Klingel's limit and the rigid limit (the checks of tests/test_hunting.py), the
    geometry and the rigid wheelset's mass."""
    from wheelset.vehicle import hunting
    from wheelset.fe.assembly import rigid_motions
    from wheelset.fe.campbell import ScanOptions
    from wheelset.fe.model import load_model

    model = load_model(sources.model)
    coarse = hunting.with_mesh(model, 0.2)  # mesh-converged to 1e-8 for hunting
    contact = hunting.Contact(conicity=0.2, gravitational_stiffness=False, on_cone=False)
    klingel = {}
    for variant, m in (("rigid", model), ("flexible", coarse)):
        system = hunting.build_system(m, contact, hunting.NO_SUSPENSION, variant)
        g = system.geometry
        wavelength = hunting.klingel_wavelength(g.rolling_radius, g.semi_distance, 0.2)
        errors = []
        for v in (0.25, 0.5, 1.0):  # the kinematic mode: the oscillation of lowest frequency
            lam = hunting.modes_at(system, v).eigenvalues
            lam = lam[(lam != 0) & (lam.imag > 0)]
            f = lam[np.argmin(lam.imag)].imag / (2 * math.pi)
            errors.append(abs(f / (v / wavelength) - 1.0))
        klingel[variant] = errors
    rate = np.polyfit(np.log([0.25, 0.5, 1.0]), np.log(klingel["flexible"]), 1)[0]
    loaded = hunting.Contact(conicity=0.2, on_cone=False)
    rigid_system = hunting.build_system(model, loaded, variant="rigid")
    rigid, _ = hunting.critical_speed(rigid_system)
    bracket = hunting.HuntingOptions(speed_min=100.0, speed_max=200.0,
                                     scan=ScanOptions(grid=11))
    limit = []
    for factor in (1.0, 10.0, 100.0):  # no material damping: it would stiffen too
        stiff = dataclasses.replace(
            coarse, damping=dataclasses.replace(coarse.damping, stiffness_coefficient=0.0),
            material=dataclasses.replace(coarse.material,
                                         youngs_modulus=coarse.material.youngs_modulus * factor,
                                         shear_modulus=coarse.material.shear_modulus * factor))
        found, _ = hunting.critical_speed(hunting.build_system(stiff, loaded), bracket)
        limit.append((found - rigid) / rigid)
    matrices = rigid_system.matrices
    X = rigid_motions(matrices.mesh.nodes)
    lateral, yaw = X[:, 2], X[:, 4]  # translation along axle y, rotation about axle z
    mass = lateral @ (matrices.M @ lateral)
    inertia = yaw @ (matrices.M @ yaw) - (yaw @ (matrices.M @ lateral)) ** 2 / mass
    wheels = [d for d in model.disks if d.is_wheel]
    return SimpleNamespace(klingel=klingel, rate=rate, wavelength=wavelength, limit=limit,
                           mass=mass, inertia=inertia, geometry=rigid_system.geometry,
                           wheel_distance=abs(wheels[1].position - wheels[0].position),
                           axle_load=loaded.axle_load)


@figure("klingel-wavelength", "hunting-checks", EXACT)
def _(r):
    return f"{r.wavelength:.3f} m"


@figure("klingel-errors", "hunting-checks", EXACT)
def _(r):
    rigid, flexible = (", ".join(e(v) for v in r.klingel[k]) for k in ("rigid", "flexible"))
    return f"rigid {rigid}; flexible (0.2 m mesh) {flexible}; observed rate {r.rate:.0f}"


@figure("hunting-rigid-limit", "hunting-checks",
        Relative("the last difference (2.4e-5 of the speed) is 100 times the scan's "
                 "Brent iterates' spread: 5 % relative", rel=0.05))
def _(r):
    return ", ".join(e(v) for v in r.limit)


@figure("hunting-a0", "hunting-checks", EXACT)
def _(r):
    return f"{r.geometry.semi_distance:.2f} m"


@figure("hunting-wheel-distance", "hunting-checks", EXACT)
def _(r):
    return f"{r.wheel_distance:.3f} m"


@figure("hunting-axle-load", "hunting-checks", EXACT)
def _(r):
    return f"{r.axle_load / 1e3:.1f} kN"


@figure("hunting-rigid-inertia", "hunting-checks", EXACT)
def _(r):
    return f"mass ({r.mass:.1f} kg) and yaw inertia ({r.inertia:.1f} kg m^2)"


@group("hunting-cosim", 15)
def _hunting_cosim(sources: Sources) -> SimpleNamespace:
    """The monolithic side of tests/test_hunting_cosim.py: the hunting system's critical
    speed and its hunting eigenvalue at 0.8 and 1.2 times it, with and without the
    compressed axle."""
    from wheelset.vehicle import hunting, system

    desc = system.load_description(sources.hunting_system)
    full = system.hunting_reference(desc)
    without = system.hunting_reference(desc, compressed_axle=False)
    critical, _ = hunting.critical_speed(full)
    modes = {(factor, kind): hunting.lateral_eigenvalue(model, factor * critical)
             for factor in (0.8, 1.2) for kind, model in (("full", full), ("same", without))}
    return SimpleNamespace(critical=critical, modes=modes)


def _eigenvalue(lam: complex) -> str:
    return f"{lam.real:+.3f} + {lam.imag:.3f}i"


@figure("cosim-critical-speed", "hunting-cosim", EXACT)
def _(r):
    return f"{r.critical:.2f} m/s"  # the scan's Brent tolerance: 1e-6 of the speed


for _factor, _where in ((0.8, "below"), (1.2, "above")):
    @figure(f"cosim-speed-{_where}", "hunting-cosim", EXACT)
    def _(r, factor=_factor):
        return f"{factor * r.critical:.2f} ({factor:g} `V_c`)"

    @figure(f"cosim-mode-{_where}", "hunting-cosim", EXACT)
    def _(r, factor=_factor):
        lam = r.modes[factor, "full"]
        return f"{_eigenvalue(lam)} ({lam.imag / (2 * math.pi):.2f} Hz)"

    @figure(f"cosim-same-{_where}", "hunting-cosim", EXACT)
    def _(r, factor=_factor):
        return _eigenvalue(r.modes[factor, "same"])


@group("rolling-inside", 15)
def _rolling_inside(sources: Sources) -> SimpleNamespace:
    """The wheelset FMU rolling on its contacts (docs/hunting.md, "The rolling contact
    inside the wheelset model"): its speed table at the default step over the default
    range, as a series in omega at the runtime's highest degree and in log|omega| at the
    lowest degree meeting the tolerance (tests/test_rolling_inside.py)."""
    from wheelset.fmu import default_step, reduce_for_fmu
    from wheelset.fmu.options import table_shape
    from wheelset.reduction import ReductionOptions, stepping
    from wheelset.vehicle import embedded_contact, system

    desc = system.load_description(sources.hunting_system)
    free = reduce_for_fmu(desc.model, ReductionOptions(supports="free"))
    model = embedded_contact.rolling_fmu_model(free, desc.contacts,
                                               embedded_contact.MIN_TRAVEL_SPEED)
    h = default_step(model)
    shape = table_shape(model, h)
    low, high = model.speed_range
    args = (model.A0, model.A1, model.B, h, high)
    linear = stepping.SpeedTable.fit(*args, stepping.TABLE_MAX_DEGREE, speed_min=low,
                                     inverse=model.A_inverse)
    logarithmic, error = stepping.fit_table(*args, speed_min=low, inverse=model.A_inverse)
    return SimpleNamespace(h=h, range=(low, high), shape=shape,
                           linear=(linear.degree, linear.error(model.A0, model.A1, model.B,
                                                               inverse=model.A_inverse)),
                           logarithmic=(logarithmic.degree, error))


@figure("rolling-table-omega", "rolling-inside",
        Relative("a truncation far above round-off, well conditioned", 0.05))
def _(r):
    return f"degree {r.linear[0]}: worst relative step error {e(r.linear[1])}"


@figure("rolling-table-log-degree", "rolling-inside",
        Within("the lowest degree (in steps of 2) below the tolerance: a step of 2 where "
               "the error, at round-off, crosses it", (2.0,)))
def _(r):
    return f"degree {r.logarithmic[0]}"


@figure("rolling-table-log-error", "rolling-inside",
        Magnitude(ROUND_OFF, factor=10.0, target=1e-12))
def _(r):
    return e(r.logarithmic[1])


@figure("rolling-table-step", "rolling-inside", EXACT)
def _(r):
    return f"h = {r.h:g} s over {r.range[0]:g} <= omega <= {r.range[1]:g} rad/s"


def _convergence(sources: Sources, conicity: float, bands) -> SimpleNamespace:
    from hunting_convergence import MESHES, band_convergence, mesh_convergence

    from wheelset.vehicle import hunting
    from wheelset.fe.model import load_model

    model = load_model(sources.model)
    contact = hunting.Contact(conicity=conicity, on_cone=False)
    rigid, _ = hunting.critical_speed(hunting.build_system(model, contact, variant="rigid"))
    meshes = mesh_convergence(model, contact, MESHES)
    full = next(row.critical_speed for row in meshes
                if row.max_element_length == model.max_element_length)
    return SimpleNamespace(rigid=rigid, meshes=meshes, full=full,
                           bands=band_convergence(model, contact, bands))


@group("creep-coefficients", 1)
def _creep_coefficients(sources: Sources) -> SimpleNamespace:
    """Kalker's coefficients of the default wheel on a UIC 60 rail head under the
    default axle load's wheel load (tests/test_kalker.py)."""
    from wheelset.fe.model import load_model
    from wheelset.vehicle import hunting
    from wheelset.vehicle.kalker import creep_coefficients

    wheel = next(d for d in load_model(sources.model).disks if d.is_wheel)
    load = 0.5 * hunting.Contact().axle_load
    return SimpleNamespace(load=load, found=creep_coefficients(load, wheel.rolling_radius,
                                                                0.3))


@figure("creep-ratio", "creep-coefficients", EXACT)
def _(r):
    return f"a/b = {r.found.hertz.ratio:.2f}"


@figure("creep-f11-f22-f23", "creep-coefficients", EXACT)
def _(r):
    f = r.found
    return (f"f11 = {f.f11 / 1e6:.1f} MN, f22 = {f.f22 / 1e6:.1f} MN, "
            f"f23 = {f.f23 / 1e3:.1f} kN m")


@figure("creep-wheel-load", "creep-coefficients", EXACT)
def _(r):
    return f"{r.load / 1e3:.0f} kN"


@group("hunting-cone", 13)
def _hunting_cone(sources: Sources) -> SimpleNamespace:
    """Critical speeds at conicity 0.2 with the earlier contact and on the cone, rigid
    and flexible (docs/hunting.md, "The contact on the cone")."""
    from wheelset.fe.model import load_model
    from wheelset.vehicle import hunting

    model = load_model(sources.model)
    coarse = hunting.with_mesh(model, 0.2)  # mesh-converged to 1e-8 for hunting
    speeds = {}
    for on_cone in (False, True):
        contact = hunting.Contact(conicity=0.2, on_cone=on_cone)
        for variant, m in (("rigid", model), ("flexible", coarse)):
            speeds[on_cone, variant] = hunting.critical_speed(
                hunting.build_system(m, contact, variant=variant))[0]
    return SimpleNamespace(speeds=speeds)


@figure("hunting-cone-effect", "hunting-cone", EXACT)
def _(r):
    v = r.speeds
    return (f"{v[False, 'rigid']:.1f} to {v[True, 'rigid']:.1f} m/s (rigid) and from "
            f"{v[False, 'flexible']:.1f} to {v[True, 'flexible']:.1f} m/s (flexible, 0.2 m "
            f"mesh)")


@group("hunting-cone-table", 65)
def _hunting_cone_table(sources: Sources) -> SimpleNamespace:
    """Critical speeds with the contact on the cone and the Hertz-Kalker coefficients of
    a UIC 60 head, single wheelset and bogie, rigid and flexible, at four conicities,
    with each flexible figure's resolution (two meshes, two bands)."""
    from wheelset.fe.model import load_model
    from wheelset.vehicle import bogie, hunting
    from wheelset.vehicle.kalker import creep_coefficients

    model = load_model(sources.model)
    frame = bogie.load_bogie(ROOT / "systems" / "bogie.toml")
    wheel = next(d for d in model.disks if d.is_wheel)
    creep = creep_coefficients(0.5 * hunting.Contact().axle_load, wheel.rolling_radius, 0.3)
    meshes = {h: hunting.with_mesh(model, h) for h in (0.2, 0.1)}
    bands = {f: hunting.reduced_basis(model, f) for f in (150.0, 500.0)}
    options = hunting.HuntingOptions(count=16)
    rows = {}
    for conicity in (0.05, 0.1, 0.2, 0.4):
        contact = hunting.Contact(conicity=conicity, on_cone=True,
                                  longitudinal_creep=creep.f11, lateral_creep=creep.f22,
                                  spin_creep=creep.f23,
                                  normal_stiffness=creep.hertz.normal_stiffness)
        row = {"rigid": hunting.critical_speed(hunting.build_system(
                   model, contact, variant="rigid"))[0],
               "bogie-rigid": bogie.critical_speed(bogie.build_bogie(
                   model, frame, contact, "rigid"), options)[0]}
        for h, m in meshes.items():
            row[f"flexible-{h}"] = hunting.critical_speed(hunting.build_system(m, contact))[0]
        for f, basis in bands.items():
            row[f"bogie-{f:g}"] = bogie.critical_speed(bogie.build_bogie(
                model, frame, contact, "reduced", basis), options)[0]
        rows[conicity] = row
    return SimpleNamespace(rows=rows)


@figure("hunting-cone-table", "hunting-cone-table", EXACT)
def _(r):
    def speed(v):
        return "stable" if v is None else f"{v:.2f}"

    def difference(flexible, rigid):
        if flexible is None or rigid is None:
            return "-"
        return f"{flexible - rigid:+.2f} ({100 * (flexible - rigid) / rigid:+.2f} %)"

    def resolution(a, b):
        # Below the stability scan's own tolerance (Brent's 1e-6 of the speed) the two
        # figures agree as far as they are computed: a bound, not a figure.
        if a is None or b is None:
            return "-"
        floor = 1e-6 * max(a, b)
        return f"< {decade(floor)}" if abs(a - b) < floor else e(abs(a - b), 1)

    lines = ["| conicity | wheelset: rigid [m/s] | flexible [m/s] | flexible - rigid | "
             "mesh 0.2/0.1 m [m/s] | bogie: rigid wheelsets [m/s] | flexible [m/s] | "
             "flexible - rigid | band 150/500 Hz [m/s] |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for conicity, v in r.rows.items():
        lines.append(
            f"| {conicity:g} | {speed(v['rigid'])} | {speed(v['flexible-0.1'])} | "
            f"{difference(v['flexible-0.1'], v['rigid'])} | "
            f"{resolution(v['flexible-0.2'], v['flexible-0.1'])} | "
            f"{speed(v['bogie-rigid'])} | {speed(v['bogie-500'])} | "
            f"{difference(v['bogie-500'], v['bogie-rigid'])} | "
            f"{resolution(v['bogie-150'], v['bogie-500'])} |")
    return "\n".join(lines)


@figure("bogie-critical-speeds", "hunting-cone-table", EXACT)
def _(r):
    rigid, flexible = r.rows[0.2]["bogie-rigid"], r.rows[0.2]["bogie-500"]
    return (f"rigid wheelsets {rigid:.1f} m/s, flexible {flexible:.1f} m/s "
            f"({100 * (flexible - rigid) / rigid:+.1f} %)")


@figure("bogie-single-wheelset", "hunting-cone-table", EXACT)
def _(r):
    rigid, flexible = r.rows[0.2]["rigid"], r.rows[0.2]["flexible-0.2"]
    return (f"rigid {rigid:.1f} m/s, flexible {flexible:.1f} m/s "
            f"({100 * (flexible - rigid) / rigid:+.1f} %)")


@group("hunting-convergence", 32)
def _hunting_convergence(sources: Sources) -> SimpleNamespace:
    return _convergence(sources, 0.2, (70.0, 200.0, 500.0, 2000.0))


_BRENT = ("differences of critical speeds at the level of the scan's Brent iterates, "
          "which move with round-off (1e-8 to 8e-6 m/s seen; Brent's tolerance 1.6e-4 "
          "m/s): below 2e-5 m/s")
#: Its check: any value below 2e-5 m/s.
_SCAN_NOISE = Magnitude(_BRENT, factor=math.inf, target=2e-5)


@figure("hunting-mesh-table", "hunting-convergence",
        Table(f"critical speeds exact; {_BRENT}", columns=((4, _SCAN_NOISE),)))
def _(r):
    lines = ["| mesh `max_element_length` [m] | DOFs | flexible `V_c` [m/s] | "
             "`V_c - V_c,rigid` [m/s] | change from the coarser mesh [m/s] |",
             "|---:|---:|---:|---:|---:|"]
    previous = None
    for row in r.meshes:
        vc = row.critical_speed
        change = "-" if previous is None else f"{vc - previous:+.1e}"
        lines.append(f"| {row.max_element_length:g} | {row.dofs} | {vc:.4f} | "
                     f"{vc - r.rigid:+.4f} | {change} |")
        previous = vc
    return "\n".join(lines)


_RITZ = ("the free basis's augmentation count moves with round-off (46 to 48, 51 to 56 and "
         "60 to 74 vectors seen; the wheel-moment ports' static corrections added 1 to 5)")


@figure("hunting-band-table", "hunting-convergence",
        Table(f"normal modes alone exact; {_RITZ}; {_BRENT}",
              columns=((1, Within(_RITZ, slack=(10,))), (2, _SCAN_NOISE))))
def _(r):
    lines = ["| reduction `fmax` [Hz] | Ritz DOFs | `V_c - V_c,full` [m/s] | normal modes "
             "alone: DOFs | normal modes alone: `V_c - V_c,full` [m/s] |",
             "|---:|---:|---:|---:|---:|"]
    for row in r.bands:
        lines.append(f"| {row.fmax:g} | {row.dofs} | {row.critical_speed - r.full:+.1e} | "
                     f"{row.modes_only_dofs} | "
                     f"{row.modes_only_critical_speed - r.full:+.3g} |")
    return "\n".join(lines)


@figure("hunting-convergence-rigid", "hunting-convergence", EXACT)
def _(r):
    return f"rigid: {r.rigid:.4f} m/s"


@figure("hunting-convergence-full", "hunting-convergence", EXACT)
def _(r):
    return f"{r.full:.4f} m/s"


@group("hunting-convergence-0.4", 34)
def _hunting_convergence_04(sources: Sources) -> SimpleNamespace:
    return _convergence(sources, 0.4, (70.0, 200.0, 2000.0))


@figure("hunting-convergence-0.4", "hunting-convergence-0.4", EXACT)
def _(r):
    return (f"rigid {r.rigid:.4f} m/s, flexible {r.full:.4f} m/s, "
            f"{r.full - r.rigid:+.4f} m/s")


@figure("hunting-convergence-0.4-mesh", "hunting-convergence-0.4", _SCAN_NOISE)
def _(r):
    speeds = [row.critical_speed for row in r.meshes]
    return decade(float(np.max(np.abs(np.diff(speeds)))))


@figure("hunting-convergence-0.4-reduced", "hunting-convergence-0.4", _SCAN_NOISE)
def _(r):
    return decade(max(abs(row.critical_speed - r.full) for row in r.bands))


@figure("hunting-convergence-0.4-modes", "hunting-convergence-0.4", EXACT)
def _(r):
    d = [f"{row.modes_only_critical_speed - r.full:+.3g}" for row in r.bands]
    bands = [f"{row.fmax:g}" for row in r.bands]
    return f"{', '.join(d[:-1])} and {d[-1]} m/s at {', '.join(bands[:-1])} and {bands[-1]} Hz"


# --------------------------------------------------------------------------- wear study


@group("wear", 68)
def _wear(sources: Sources) -> SimpleNamespace:
    """What `wheelset sweep studies/wear.toml` computes (in this process)."""
    from wheelset.studies.run import RunOptions, run_sweep
    from wheelset.studies.spec import load_study
    from wheelset.studies.summary import sensitivities

    study = load_study(sources.study)
    with tempfile.TemporaryDirectory(prefix="readme_figures_") as tmp:
        outcome = run_sweep(study, tmp, None, RunOptions(progress=False))
    table = outcome.table
    names = [p.name for p in study.parameters]
    quantities = list(study.quantities.columns())
    status = np.array(table["status"].to_pylist(), dtype=object)
    ok = status == "ok"
    columns = {n: np.array(table[n].to_pylist(), dtype=float)[ok] for n in names + quantities}
    found = {s.quantity: s for s in sensitivities(columns, names, quantities)}
    return SimpleNamespace(study=study, columns=columns, ok=int(ok.sum()),
                           total=len(status), sensitivity=found)


def _wear_corner(r, stiffness: str, radius: str, column: str) -> float:
    c = r.columns
    k = c["bearing_stiffness"]
    k = k.max() if stiffness == "stiff" else k.min()
    rr = c["rolling_radius"]
    rr = rr.max() if radius == "new" else rr.min()
    hit = (c["bearing_stiffness"] == k) & (c["rolling_radius"] == rr)
    return float(c[column][hit][0])


def _new_worn(column: str, digits: int, stiffness: str = "stiff", joint: str = " -> "):
    def render(r):
        new, worn = (_wear_corner(r, stiffness, radius, column) for radius in ("new", "worn"))
        return f"{new:.{digits}f}{joint}{worn:.{digits}f}"
    return render


for _name, _column, _digits in (("wear-lateral", "f_forward1_at_0", 2),
                                ("wear-torsion", "f_torsional1_at_0", 2),
                                ("wear-backward", "critical_speed_backward1", 2),
                                ("wear-threshold", "stability_threshold", 2),
                                ("wear-peak", "peak_F_left_bearing_z", 0)):
    figure(_name, "wear", EXACT)(_new_worn(_column, _digits))
figure("wear-soft", "wear", EXACT)(_new_worn("stability_threshold", 2, "soft", " (new) .. "))


@figure("wear-variants", "wear", EXACT)
def _(r):
    return f"{r.total} variants"


@figure("wear-ok", "wear", EXACT)
def _(r):
    return f"all {r.ok} ok" if r.ok == r.total else f"{r.ok} of {r.total} ok"


@figure("wear-threshold-gap", "wear",
        Bound("a bound of interpolation errors of the sweep (36 speeds)", factor=3))
def _(r):
    gap = np.abs(r.columns["stability_threshold"] - r.columns["critical_speed_forward1"])
    return f"{rounded_up(float(gap.max()), 1):g}"


@figure("wear-ring", "wear", EXACT)
def _(r):
    """The tread ring at the wear limit: the study's own expressions there."""
    from wheelset.studies.keypaths import locate

    worn = min(r.columns["rolling_radius"])
    variant = next(v for v in r.study.variants() if v.parameters["rolling_radius"] == worn)
    lost = []
    for key in ("mass", "polar_inertia", "diametral_inertia"):
        path = f"disks.left_wheel.{key}"
        (new, entry), (worn_table, _) = locate(r.study.base_data, path), locate(variant.data,
                                                                              path)
        lost.append(new[entry] - worn_table[entry])
    return f"{lost[0]:.0f} kg, {lost[1]:.1f} kg m^2 and {lost[2]:.1f} kg m^2"


def _sensitivity(r, quantity: str, parameter: str):
    s = r.sensitivity[quantity]
    j = s.parameters.index(parameter)
    return s, j


@figure("wear-torsion-elasticity", "wear", EXACT)
def _(r):
    s, j = _sensitivity(r, "f_torsional1_at_0", "rolling_radius")
    return f"elasticity {s.elasticity[j]:+.2f} in the rolling radius, R^2 = {s.r2:.3f}"


@figure("wear-torsion-stiffness", "wear",
        Magnitude("the torsion does not feel the bearings: round-off", factor=math.inf,
                  target=1e-10))
def _(r):
    s, j = _sensitivity(r, "f_torsional1_at_0", "bearing_stiffness")
    return f"{abs(s.elasticity[j]):.0e}"


@figure("wear-threshold-src", "wear", EXACT)
def _(r):
    s, k = _sensitivity(r, "stability_threshold", "bearing_stiffness")
    _, j = _sensitivity(r, "stability_threshold", "rolling_radius")
    return f"SRC {s.src[k]:+.2f} for log stiffness, {s.src[j]:+.2f} for the radius"


# --------------------------------------------------------------------------- the manual


@group("manual", 0)
def _manual(sources: Sources) -> SimpleNamespace:
    return SimpleNamespace(manual=sources.manual, readme=sources.readme)


def manual_pages(manual: Path) -> list[str]:
    """The pages of the manual's table of contents (``docs/index.md``), in order."""
    index = (manual / "index.md").read_text(encoding="utf-8")
    toctree = re.search(r"^```\{toctree\}\n(.*?)^```", index, re.S | re.M)
    if toctree is None:
        raise ReadmeError(f"{manual / 'index.md'}: no toctree")
    return [line.strip() for line in toctree.group(1).splitlines()
            if line.strip() and not line.lstrip().startswith(":")]


def page_title(page: Path) -> str:
    """A page's level-1 heading."""
    title = re.search(r"^# (.+)$", page.read_text(encoding="utf-8"), re.M)
    if title is None:
        raise ReadmeError(f"{page}: no level-1 heading")
    return title.group(1).strip()


@figure("manual-contents", "manual",
        Exact("the manual's table of contents and its pages' titles"))
def _(r):
    folder = r.manual.relative_to(r.readme.parent).as_posix()
    return "\n".join(f"- [{page_title(r.manual / f'{name}.md')}]({folder}/{name}.md)"
                     for name in manual_pages(r.manual))


# =========================================================================== the pages


@dataclass(frozen=True)
class Span:
    """One marked figure in a page."""

    name: str
    start: int  #: offset of the body's first character
    end: int  #: offset after the body's last character
    line: int  #: line of the opening marker
    indent: str  #: a block's indentation ("" inline)
    block: bool

    def printed(self, text: str) -> str:
        body = text[self.start:self.end]
        if not self.block:
            return body
        return "\n".join(line[len(self.indent):] if line.startswith(self.indent) else line
                         for line in body.strip("\n").split("\n"))

    def replacement(self, computed: str) -> str:
        if not self.block:
            return computed
        lines = [self.indent + line if line else line for line in computed.split("\n")]
        return "\n" + "\n".join(lines) + "\n" + self.indent


_MARK = re.compile(r"<!-- (?:figure: (?P<name>[a-z0-9][a-z0-9.-]*)|(?P<close>/figure)) -->")


def parse(text: str, source: str = "README.md") -> tuple[Span, ...]:
    """Every marked figure of ``text``, in order.

    Raises
    ------
    ReadmeError
        Listing every problem, with its line: an unclosed, nested or stray marker.
    """
    problems, spans, open_ = [], [], None
    for m in _MARK.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        if m.group("name"):
            if open_ is not None:
                problems.append(f"{source}:{line}: figure {m.group('name')!r} opens inside "
                                f"figure {open_[0].group('name')!r} (line {open_[1]})")
            open_ = (m, line)
            continue
        if open_ is None:
            problems.append(f"{source}:{line}: a closing marker without its figure")
            continue
        start_mark, start_line = open_
        open_ = None
        line_start = text.rfind("\n", 0, start_mark.start()) + 1
        before = text[line_start:start_mark.start()]
        body = text[start_mark.end():m.start()]
        block = before.strip() == "" and body.startswith("\n")
        spans.append(Span(name=start_mark.group("name"), start=start_mark.end(),
                          end=m.start(), line=start_line, indent=before if block else "",
                          block=block))
    if open_ is not None:
        problems.append(f"{source}:{open_[1]}: figure {open_[0].group('name')!r} is never "
                        "closed")
    if problems:
        raise ReadmeError(f"{source}: the figure markers are broken:\n  "
                          + "\n  ".join(problems))
    return tuple(spans)


def marked_files(sources: Sources = Sources()) -> list[Path]:
    """The pages that hold figures: the README and every page of the manual."""
    return [sources.readme, *sorted(sources.manual.glob("*.md"))]


def check_markers(spans_by_page: dict[str, tuple[Span, ...]]) -> list[str]:
    """Problems with the set of markers over every page (page name -> its spans):
    unknown figures, figures with a marker in no page."""
    problems = [f"{page}:{s.line}: unknown figure {s.name!r}"
                for page, spans in spans_by_page.items() for s in spans
                if s.name not in FIGURES]
    present = {s.name for spans in spans_by_page.values() for s in spans}
    pages = ", ".join(spans_by_page)
    problems += [f"figure {name!r} has no marker in {pages}" for name in FIGURES
                 if name not in present]
    return problems


@dataclass(frozen=True)
class Difference:
    span: Span
    printed: str
    computed: str
    why: str

    def message(self, source: str = "README.md") -> str:
        f = FIGURES[self.span.name]
        return (f"{source}:{self.span.line}: figure {self.span.name} ({f.check.reason}): "
                f"{self.why}\n" + _diff(self.printed, self.computed))


def _diff(printed: str, computed: str) -> str:
    p, c = printed.strip("\n").split("\n"), computed.strip("\n").split("\n")
    if len(p) == 1 and len(c) == 1:
        return f"  - printed:  {p[0]}\n  + computed: {c[0]}"
    import difflib

    lines = difflib.unified_diff(p, c, "printed", "computed", lineterm="", n=1)
    return "\n".join("  " + line for line in lines)


def compare(text: str, computed: dict[str, str], spans) -> list[Difference]:
    """The marked figures whose printed text is outside its tolerance of the computed."""
    out = []
    for s in spans:
        if s.name not in computed:
            continue
        printed = normalised(s.printed(text), s.block)
        mine = normalised(computed[s.name], s.block)
        why = FIGURES[s.name].check.differs(printed, mine)
        if why:
            out.append(Difference(s, printed, mine, why))
    return out


def rewrite(text: str, computed: dict[str, str], spans, force: bool = False) -> tuple[str, list]:
    """``text`` with every marked figure outside its tolerance (every one: ``force``)
    replaced by its computed text, and the names replaced."""
    changed = {id(d.span) for d in compare(text, computed, spans)}
    out, done, last = [], [], 0
    for s in spans:
        if s.name not in computed or (not force and id(s) not in changed):
            continue
        new = s.replacement(computed[s.name])
        if text[s.start:s.end] != new:
            out += [text[last:s.start], new]
            last = s.end
            done.append(s.name)
    out.append(text[last:])
    return "".join(out), done


# =========================================================================== running


def run_group(name: str, sources: Sources) -> tuple[str, dict[str, str], float]:
    """Compute one group and render its figures: ``(name, {figure: text}, seconds)``."""
    from wheelset.threads import blas_threads

    start = time.perf_counter()
    # FMUs log through fmpy to stdout: keep it for the script's own report.
    with blas_threads(), contextlib.redirect_stdout(sys.stderr):
        results = GROUPS[name].compute(sources)
        texts = {}
        for f in FIGURES.values():
            if f.group == name:
                try:
                    texts[f.name] = f.render(results)
                except Exception as exc:
                    raise RuntimeError(f"figure {f.name}: {type(exc).__name__}: {exc}") from exc
    return name, texts, time.perf_counter() - start


@dataclass(frozen=True)
class Computed:
    """What :func:`compute` produced."""

    texts: dict  #: figure name -> its computed text
    failures: dict  #: group name -> the error that stopped it


def compute(groups, sources: Sources = Sources(), jobs: int = 1,
            progress: bool = True) -> Computed:
    """Every figure of ``groups``, computed in ``jobs`` processes (the longest first).
    A group that fails is recorded and the others go on."""
    order = sorted(groups, key=lambda g: -GROUPS[g].seconds)
    start = time.perf_counter()
    texts: dict[str, str] = {}
    failures: dict[str, str] = {}

    def done(i, name, outcome):
        if isinstance(outcome, BaseException):
            failures[name] = f"{type(outcome).__name__}: {outcome}"
            line = f"FAILED: {failures[name]}"
        else:
            _, found, seconds = outcome
            texts.update(found)
            line = f"({seconds:.1f} s)"
        if progress:
            print(f"[{time.perf_counter() - start:6.1f} s] {i}/{len(order)} {name} {line}",
                  file=sys.stderr, flush=True)

    if jobs <= 1 or len(order) <= 1:
        for i, g in enumerate(order, 1):
            try:
                outcome = run_group(g, sources)
            except Exception as exc:  # recorded, reported at the end
                outcome = exc
            done(i, g, outcome)
        return Computed(texts, failures)
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = {pool.submit(run_group, g, sources): g for g in order}
        for i, future in enumerate(as_completed(futures), 1):
            exc = future.exception()
            done(i, futures[future], exc if exc is not None else future.result())
    return Computed(texts, failures)


def selected(names) -> list[str]:
    """The groups that ``names`` (figure or group names) need."""
    if not names:
        return list(GROUPS)
    unknown = [n for n in names if n not in GROUPS and n not in FIGURES]
    if unknown:
        raise ValueError(f"--only: unknown figure or group {', '.join(unknown)}; known "
                         f"groups: {', '.join(GROUPS)}")
    return sorted({n if n in GROUPS else FIGURES[n].group for n in names},
                  key=list(GROUPS).index)


def page_name(path: Path) -> str:
    """A page as the messages name it: relative to the repository when inside it."""
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def read_pages(sources: Sources) -> dict[str, tuple[Path, str, tuple[Span, ...]]]:
    """Every marked page: its name -> ``(path, text, spans)``.

    Raises
    ------
    ReadmeError
        Naming every page whose markers are broken, with each problem's line.
    """
    pages, problems = {}, []
    for path in marked_files(sources):
        name = page_name(path)
        text = path.read_text(encoding="utf-8")
        try:
            pages[name] = (path, text, parse(text, name))
        except ReadmeError as exc:
            problems.append(str(exc))
    if problems:
        raise ReadmeError("\n".join(problems))
    return pages


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="compare the README and the manual with the computed figures; "
                             "write nothing")
    parser.add_argument("--force", action="store_true",
                        help="rewrite every figure, also those within their tolerance")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="only these figures or groups")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="processes computing the groups (default: one a core)")
    parser.add_argument("--quiet", action="store_true", help="no progress")
    args = parser.parse_args(argv)
    sources = Sources()
    try:
        pages = read_pages(sources)
        groups = selected(args.only)
    except (ReadmeError, ValueError) as exc:
        print(f"readme_figures: {exc}", file=sys.stderr)
        return 2
    problems = check_markers({name: spans for name, (_, _, spans) in pages.items()})
    if problems:
        print("readme_figures: " + "\n  ".join(problems), file=sys.stderr)
        return 2
    start = time.perf_counter()
    result = compute(groups, sources, args.jobs, not args.quiet)
    computed = result.texts
    if args.only:
        computed = {k: v for k, v in computed.items()
                    if k in args.only or FIGURES[k].group in args.only}
    differences = {name: compare(text, computed, spans)
                   for name, (_, text, spans) in pages.items()}
    elapsed = time.perf_counter() - start
    failed = "".join(f"\nreadme_figures: group {g} failed, its figures are not checked: {why}"
                     for g, why in result.failures.items())
    if args.check:
        for name, found in differences.items():
            for d in found:
                print(d.message(name))
        count = sum(len(found) for found in differences.values())
        verdict = f"{count} figures differ" if count else "every figure within its tolerance"
        print(f"readme_figures: {len(computed)} figures checked in {len(pages)} pages in "
              f"{elapsed:.0f} s: {verdict}" + failed)
        return 2 if result.failures else 1 if count else 0
    from wheelset.fileio import write_text

    rewritten = []
    for name, (path, text, spans) in pages.items():
        new, done = rewrite(text, computed, spans, args.force)
        if done:
            write_text(path, new)
            rewritten.append(f"{name} ({', '.join(dict.fromkeys(done))})")
    print(f"readme_figures: {len(computed)} figures computed in {elapsed:.0f} s; "
          + (f"rewritten: {'; '.join(rewritten)}" if rewritten else "none rewritten")
          + failed)
    return 2 if result.failures else 0


if __name__ == "__main__":
    sys.exit(main())
