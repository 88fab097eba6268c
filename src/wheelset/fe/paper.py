"""The paper's Tables 1 and 2 beside this model's values, row by row, with reasons.

The paper prints ``lambda/(2*pi)`` in Hz (real and imaginary parts alike) and
``D = -alpha/|lambda|``.  Its Table 1 lost every value but the rigid-body row; its
Table 2 is at ``W = 700 rad/s``, ``a = 0``, ``b = 0.0002``.  The section lengths of the
axle are not in the paper (docs/physics.md, "Corrections to the paper"): a frequency
that differs is first of all a consequence of the reconstructed geometry.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .assembly import DampingSpec, assemble, system_at
from .eigen import EigenOptions, ModeSet, modes
from .model import Model

PAPER_SPEED = 700.0  #: [rad/s]
PAPER_STIFFNESS_COEFFICIENT = 0.0002  #: b [s]
FREQUENCY_AGREEMENT = 0.05  #: relative difference below which a frequency "agrees"
DAMPING_AGREEMENT = 0.10  #: relative difference below which a damping coefficient agrees

#: Table 2 as printed: (role, undamped alpha/2pi, beta/2pi [Hz], D, damped alpha/2pi,
#: beta/2pi [Hz], D).
PAPER_TABLE_2 = (
    ("rigid", -3.84e-6, 0.0, 1.0, 0.0027, 0.0, 1.0),
    ("lateral 1", -1.72e-5, 47.88, 3.59e-7, -1.75, 47.84, 0.0366),
    ("lateral 2", -1.06e-5, 66.97, 1.58e-7, -2.45, 66.93, 0.0366),
    ("torsional", -2.02e-7, 80.11, 2.52e-9, -4.03, 79.97, 0.0503),
    ("lateral 3", -1.2e-3, 153.60, 7.84e-6, -15.80, 152.73, 0.1029),
    ("lateral 4", -1.6e-3, 173.24, 9.28e-6, -17.83, 172.36, 0.1029),
    ("lateral 5", -5.21e-5, 350.8, 1.49e-7, -78.06, 341.96, 0.2225),
    ("lateral 6", -5.27e-5, 357.4, 1.48e-7, -79.54, 348.51, 0.2225),
)
#: Table 1's mode descriptions (its frequencies are lost): the rigid row survives.
PAPER_TABLE_1_ROLES = ("rigid", "lateral 1", "lateral 2", "torsional", "lateral 3",
                       "lateral 4", "lateral 5", "lateral 6")


@dataclass(frozen=True)
class Row:
    """One row of a comparison: the paper's value (None where lost) and ours."""

    role: str
    paper_hz: float | None
    ours_hz: float | None
    ours_kind: str
    paper_damping: float | None = None
    ours_damping: dict | None = None  #: reading -> D
    ours_real_hz: dict | None = None  #: reading -> alpha/(2 pi)
    verdict: str = ""


@dataclass(frozen=True)
class PaperTables:
    model: str
    table1: tuple[Row, ...]
    table2: tuple[Row, ...]
    extra2: tuple[str, ...]  #: modes of ours that the paper's first eight do not list

    def as_dict(self) -> dict:
        return {"model": self.model, "speed": PAPER_SPEED,
                "stiffness_coefficient": PAPER_STIFFNESS_COEFFICIENT,
                "table1": [asdict(r) for r in self.table1],
                "table2": [asdict(r) for r in self.table2], "not_in_paper": list(self.extra2)}

    def markdown(self, level: int = 2) -> str:
        """Both tables as markdown, their headings at ``level`` (``##`` by default)."""
        return _markdown(self, "#" * level)


def _by_role(found: ModeSet) -> tuple[dict[str, int], list[int]]:
    """Map the paper's row roles onto our modes: the rigid mode, the torsional mode, and
    the lateral modes in order of frequency.  Returns the map and the unmatched modes."""
    roles: dict[str, int] = {}
    lateral = [j for j, k in enumerate(found.kinds) if k in ("forward", "backward", "mixed")]
    lateral.sort(key=lambda j: found.eigenvalues[j].imag)
    for n, j in enumerate(lateral[:6], 1):
        roles[f"lateral {n}"] = j
    for kind, role in (("rigid", "rigid"), ("torsional", "torsional")):
        hits = [j for j, k in enumerate(found.kinds) if k == kind]
        if hits:
            roles[role] = hits[0]
    unmatched = [j for j in range(len(found)) if j not in roles.values()]
    return roles, unmatched


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b) if b else abs(a - b)


def paper_tables(model: Model, count: int = 12) -> PaperTables:
    """Tables 1 and 2 of the paper next to this model's values.

    Table 2 is computed without damping and with ``b = 0.0002`` in both readings,
    damping turning with the axle (``rotating``, material damping) and not
    (``stationary``).
    """
    matrices = assemble(model)
    options = EigenOptions(method="dense")
    none = DampingSpec()
    rest = modes(system_at(matrices, 0.0, none), count, options)
    roles0, _ = _by_role(rest)
    table1 = []
    for role in PAPER_TABLE_1_ROLES:
        j = roles0.get(role)
        f = float(rest.frequency_hz[j]) if j is not None else None
        verdict = ("agrees: the paper's surviving row is the rigid spin, f = 0"
                   if role == "rigid" else "paper value lost; not comparable")
        table1.append(Row(role=role, paper_hz=0.0 if role == "rigid" else None, ours_hz=f,
                          ours_kind=rest.kinds[j] if j is not None else "-", verdict=verdict))

    readings = {
        "none": none,
        "stationary": DampingSpec(0.0, PAPER_STIFFNESS_COEFFICIENT, "stationary"),
        "rotating": DampingSpec(0.0, PAPER_STIFFNESS_COEFFICIENT, "rotating"),
    }
    found = {name: modes(system_at(matrices, PAPER_SPEED, spec), count, options, spec.frame)
             for name, spec in readings.items()}
    role_maps = {name: _by_role(f)[0] for name, f in found.items()}
    table2 = []
    for role, _, f_und, _, _, f_damp, d_paper in PAPER_TABLE_2:
        j = role_maps["none"].get(role)
        ours = float(found["none"].frequency_hz[j]) if j is not None else None
        damping = {}
        real = {}
        for name in ("stationary", "rotating"):
            k = role_maps[name].get(role)
            if k is not None:
                damping[name] = float(found[name].damping_ratio[k])
                real[name] = float(found[name].eigenvalues[k].real / (2 * np.pi))
        table2.append(Row(role=role, paper_hz=f_und, ours_hz=ours,
                          ours_kind=found["none"].kinds[j] if j is not None else "-",
                          paper_damping=d_paper, ours_damping=damping, ours_real_hz=real,
                          verdict=_verdict(role, f_und, ours, d_paper, damping)))
    _, unmatched = _by_role(found["none"])
    extra = tuple(f"{found['none'].kinds[j]} mode at {found['none'].frequency_hz[j]:.2f} Hz"
                  for j in unmatched)
    return PaperTables(model=model.name, table1=tuple(table1), table2=tuple(table2),
                       extra2=extra)


def _verdict(role: str, paper_hz: float, ours_hz: float | None, paper_d: float,
             damping: dict) -> str:
    if ours_hz is None:
        return "no mode of ours in this role"
    if role == "rigid":
        return ("agrees: the rigid spin (lambda = 0; the paper's -3.84e-6 and +0.0027 are "
                "round-off of a double zero eigenvalue, its D = 1 an artefact of dividing "
                "round-off by round-off)")
    notes = []
    df = _rel(ours_hz, paper_hz)
    notes.append(("frequency agrees" if df <= FREQUENCY_AGREEMENT else "frequency differs")
                 + f" ({100 * df:.1f} %)")
    d_stat = damping.get("stationary")
    d_rot = damping.get("rotating")
    if role == "torsional":
        notes.append("both follow D = b*omega/2 exactly (no gyroscopic or circulatory "
                     "coupling in torsion); the frequency depends on the seat lengths, which "
                     "the paper does not give")
    elif df > FREQUENCY_AGREEMENT:
        notes.append("the section lengths are reconstructed, and a lateral pair's split "
                     "depends on wheel position and bearing span")
    if d_stat is not None:
        dd = _rel(d_stat, paper_d)
        notes.append(f"stationary D {'agrees' if dd <= DAMPING_AGREEMENT else 'differs'} "
                     f"({100 * dd:.0f} %)")
    if d_rot is not None and d_rot < 0:
        notes.append("rotating (material) damping makes this forward whirl UNSTABLE at "
                     "700 rad/s, above its critical speed; the paper's all-stable table fits "
                     "only the stationary reading")
    return "; ".join(notes)


def _fmt(v: float | None, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def _markdown(t: PaperTables, heading: str) -> str:
    lines = [f"{heading} Table 1: non-rotating wheelset (W = 0), model `{t.model}`", "",
             "| # | mode | paper f [Hz] | ours f [Hz] | ours kind | comparison |",
             "|---|---|---|---|---|---|"]
    for i, r in enumerate(t.table1, 1):
        lines.append(f"| {i} | {r.role} | {_fmt(r.paper_hz)} | {_fmt(r.ours_hz)} | "
                     f"{r.ours_kind} | {r.verdict} |")
    lines += ["", f"{heading} Table 2: rotating wheelset, W = {PAPER_SPEED:g} rad/s, "
                  f"b = {PAPER_STIFFNESS_COEFFICIENT:g} s (inertial frame)", "",
              "| # | mode | paper f [Hz] (no damping) | ours f [Hz] | ours kind | paper D "
              "(damped) | ours D, stationary | ours D, rotating | comparison |",
              "|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(t.table2, 1):
        d = r.ours_damping or {}
        lines.append(f"| {i} | {r.role} | {_fmt(r.paper_hz)} | {_fmt(r.ours_hz)} | "
                     f"{r.ours_kind} | {_fmt(r.paper_damping, '.4f')} | "
                     f"{_fmt(d.get('stationary'), '.4f')} | {_fmt(d.get('rotating'), '.4f')} | "
                     f"{r.verdict} |")
    if t.extra2:
        lines += ["", "Modes of ours among the lowest that the paper's first eight do not "
                      "list: " + "; ".join(t.extra2) + "."]
    return "\n".join(lines)
