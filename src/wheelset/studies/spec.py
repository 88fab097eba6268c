"""Study file (TOML) -> validated, immutable :class:`~.Study`: the base model, the
parameters and how they are sampled, and the quantities to compute.

A study file names model-file entries by their key path::

    material.youngs_modulus            a table entry
    sections[6].outer_diameter         an entry of an array of tables, by index
    disks.left_wheel.mass              ... or, for disks and bearings, by name

A parameter either sets one key path (``path = ...``) or, under a ``name``, several
together through expressions (``[parameters.set]``), for example a wear law that moves
both wheels' rolling radius, mass and inertia with the radius.  Its values are a list
(``values``), a grid (``grid = {start, stop, num, spacing}``) or a distribution
(``distribution = {kind, ...}``).  Listed and gridded parameters form the full-factorial
product; distributed ones are sampled together (``[sampling]``: Latin hypercube or plain
random, with a seed), and each sample is combined with every grid point.

Validation collects every problem with its key path in the study file
(``parameters[1].grid.num``), like the model file's, and raises one :class:`StudyError`.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import itertools
import json
import math
import operator
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ModelError
from ..fe.model import _ARRAY_KEYS, _TABLE_KEYS, parse_model
from .evaluate import BRANCH_KINDS, Pulse, Quantities

SAMPLING_METHODS = ("lhs", "random")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                 "loguniform": ("low", "high")}
GRID_SPACINGS = ("linear", "log")
#: Arrays of tables whose entries a key path may name by their ``name``.
NAMED_ARRAYS = ("disks", "bearings")
#: Model-file tables that do not change the assembled matrices (see
#: :func:`structure_hash`).
MATRIX_FREE_TABLES = ("name", "description", "damping", "speed")

_SEGMENT = re.compile(r"^([a-z_][a-z0-9_]*)(?:\[(\d+)\])?$")
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TOP_KEYS = {"model", "description", "sampling", "parameters", "quantities"}
_PARAMETER_KEYS = {"path", "name", "set", "values", "grid", "distribution", "unit"}
_QUANTITY_KEYS = {"speeds", "branches", "campbell_speeds", "modes", "critical_speeds",
                  "stability_threshold", "threshold_grid", "solver", "pulse"}
_PULSE_KEYS = {"input", "amplitude", "duration", "speed", "step", "time", "outputs"}
SOLVERS = ("arnoldi", "dense", "auto")


class StudyError(ValueError):
    """A study file is invalid.  ``problems`` holds every problem, each with its key path."""

    def __init__(self, message: str, problems: tuple[str, ...] = ()):
        super().__init__(message)
        self.problems = problems


# --------------------------------------------------------------------------- key paths

def parse_key_path(path: str) -> tuple[tuple[str, int | None], ...]:
    """``"sections[6].outer_diameter"`` -> ``(("sections", 6), ("outer_diameter", None))``.

    Raises
    ------
    ValueError
        For a path that is not dot-separated identifiers with optional ``[index]``.

    Examples
    --------
    >>> parse_key_path("disks.left_wheel.mass")
    (('disks', None), ('left_wheel', None), ('mass', None))
    """
    if not isinstance(path, str) or not path:
        raise ValueError(f"expected a key path like 'disks.left_wheel.mass', found {path!r}")
    out = []
    for segment in path.split("."):
        match = _SEGMENT.match(segment)
        if not match:
            raise ValueError(f"{segment!r} in {path!r}: expected a key or key[index]")
        out.append((match[1], None if match[2] is None else int(match[2])))
    return tuple(out)


def locate(data: dict, path: str) -> tuple[dict, str]:
    """The table of a model-file dictionary holding ``path``'s last key, and that key.

    The key need not be present (an optional entry the base model leaves out), but it
    must be one the model file knows.

    Raises
    ------
    ValueError
        Saying what part of the path does not resolve and what would.
    """
    segments = parse_key_path(path)
    (head, index), rest = segments[0], segments[1:]
    if head in _TABLE_KEYS:
        if index is not None or len(rest) != 1 or rest[0][1] is not None:
            raise ValueError(f"{path!r}: expected {head}.KEY")
        required, optional = _TABLE_KEYS[head]
        return _entry(data.setdefault(head, {}), rest[0][0], required | optional, head, path)
    if head in _ARRAY_KEYS:
        items = data.get(head, [])
        required, optional = _ARRAY_KEYS[head]
        if index is not None:
            if len(rest) != 1 or rest[0][1] is not None:
                raise ValueError(f"{path!r}: expected {head}[INDEX].KEY")
            if index >= len(items):
                raise ValueError(f"{path!r}: the model has {len(items)} {head} "
                                 f"(indices 0..{len(items) - 1})")
            return _entry(items[index], rest[0][0], required | optional, head, path)
        if head not in NAMED_ARRAYS or len(rest) != 2 or any(i is not None for _, i in rest):
            how = f"{head}.NAME.KEY or " if head in NAMED_ARRAYS else ""
            raise ValueError(f"{path!r}: expected {how}{head}[INDEX].KEY")
        names = [item.get("name") for item in items]
        if rest[0][0] not in names:
            raise ValueError(f"{path!r}: no {head[:-1]} named {rest[0][0]!r}; the model has "
                             + (", ".join(map(str, names)) or "none"))
        return _entry(items[names.index(rest[0][0])], rest[1][0], required | optional, head,
                      path)
    if head in ("name", "description"):
        raise ValueError(f"{path!r}: the model's name and description are not parameters")
    raise ValueError(f"{path!r}: {head!r} is not a model-file table; expected one of "
                     + ", ".join(sorted(set(_TABLE_KEYS) | set(_ARRAY_KEYS))))


def _entry(table: dict, key: str, known: set[str], head: str, path: str) -> tuple[dict, str]:
    if key not in known:
        raise ValueError(f"{path!r}: {head} have no key {key!r}; expected one of "
                         + ", ".join(sorted(known)))
    if key == "name":
        raise ValueError(f"{path!r}: names identify entries and ports; not a parameter")
    return table, key


# --------------------------------------------------------------------------- expressions

_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
              ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
              ast.UAdd: operator.pos}
_FUNCTIONS = {"sqrt": math.sqrt, "exp": math.exp, "log": math.log}
_CONSTANTS = {"pi": math.pi}


@dataclass(frozen=True)
class Expression:
    """An arithmetic expression of a linked parameter: numbers, ``+ - * / **``,
    ``sqrt``, ``exp``, ``log``, ``pi``, the parameter's name and ``base`` (the base
    model's value at the key path being set).

    Examples
    --------
    >>> Expression.parse("base * (r / 0.5)**2", {"r", "base"}).evaluate({"r": 0.25, "base": 8.0})
    2.0
    """

    text: str
    tree: ast.Expression

    @classmethod
    def parse(cls, text: Any, names: set[str]) -> "Expression":
        """Parse and check ``text``; ``names`` are the variables it may use."""
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise ValueError(f"expected an expression (string) or a number, found {text!r}")
        source = repr(float(text)) if not isinstance(text, str) else text
        try:
            tree = ast.parse(source, mode="eval")
        except SyntaxError as exc:
            raise ValueError(f"{source!r} is not an expression: {exc.msg}") from None
        for node in ast.walk(tree):
            if isinstance(node, ast.Name):
                if node.id not in names | set(_CONSTANTS) | set(_FUNCTIONS):
                    raise ValueError(f"{source!r}: unknown name {node.id!r}; expected "
                                     + ", ".join(sorted(names | set(_CONSTANTS))))
            elif isinstance(node, ast.Call):
                if not (isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS
                        and len(node.args) == 1 and not node.keywords):
                    raise ValueError(f"{source!r}: only {', '.join(_FUNCTIONS)} of one "
                                     "argument may be called")
            elif isinstance(node, ast.Constant):
                if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                    raise ValueError(f"{source!r}: only numbers may appear, found "
                                     f"{node.value!r}")
            elif not isinstance(node, (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Load,
                                       *_OPERATORS)):
                raise ValueError(f"{source!r}: {type(node).__name__} is not allowed; use "
                                 "numbers, names, + - * / ** and parentheses")
        return cls(text=source, tree=tree)

    @property
    def names(self) -> set[str]:
        """The variables the expression uses."""
        return {n.id for n in ast.walk(self.tree) if isinstance(n, ast.Name)} \
            - set(_CONSTANTS) - set(_FUNCTIONS)

    def evaluate(self, variables: dict[str, float]) -> float:
        def value(node):
            if isinstance(node, ast.Expression):
                return value(node.body)
            if isinstance(node, ast.Constant):
                return float(node.value)
            if isinstance(node, ast.Name):
                return float(variables.get(node.id, _CONSTANTS.get(node.id, math.nan)))
            if isinstance(node, ast.UnaryOp):
                return _OPERATORS[type(node.op)](value(node.operand))
            if isinstance(node, ast.Call):
                return _FUNCTIONS[node.func.id](value(node.args[0]))
            return _OPERATORS[type(node.op)](value(node.left), value(node.right))

        return float(value(self.tree))


# --------------------------------------------------------------------------- the study

@dataclass(frozen=True)
class Parameter:
    """One parameter of a study.

    Attributes
    ----------
    name : str
        Column name of the results (the key path of a single-path parameter).
    targets : tuple of (str, Expression)
        Key paths set by the parameter and the expression of each.
    values : tuple or None
        Listed or gridded values (numbers, or strings for a string entry).
    distribution : tuple or None
        ``(kind, a, b)``: ``("uniform", low, high)``, ``("normal", mean, std)``,
        ``("loguniform", low, high)``.
    unit : str
    """

    name: str
    targets: tuple[tuple[str, Expression | None], ...]
    values: tuple | None = None
    distribution: tuple[str, float, float] | None = None
    unit: str = ""  #: for tables and figures

    @property
    def is_numeric(self) -> bool:
        return self.values is None or all(isinstance(v, float) for v in self.values)


@dataclass(frozen=True)
class Variant:
    """One wheelset of a study: its parameter values and its model-file data."""

    index: int
    parameters: dict  #: name -> value
    data: dict  #: the model file's dictionary with the parameters applied
    hash: str  #: :func:`model_hash` of ``data``
    structure: str  #: :func:`structure_hash` of ``data``


@dataclass(frozen=True)
class Study:
    """A validated study.  Build it with :func:`load_study` or :func:`parse_study`."""

    name: str
    description: str
    source: str
    base_data: dict
    parameters: tuple[Parameter, ...]
    quantities: Quantities
    sampling: tuple[str, int, int] | None = None  #: (method, count, seed)

    def variants(self) -> tuple[Variant, ...]:
        """Every variant, in design order (listed values nested as written: the last
        parameter varies fastest, each sample after the grid point it belongs to).
        Parameter values that give identical model data are one variant."""
        return design(self)


def canonical(data: Any) -> Any:
    """Model data with integers as floats (``2`` and ``2.0`` are the same model)."""
    if isinstance(data, dict):
        return {k: canonical(v) for k, v in data.items()}
    if isinstance(data, list):
        return [canonical(v) for v in data]
    if isinstance(data, int) and not isinstance(data, bool):
        return float(data)
    return data


def model_hash(data: dict) -> str:
    """SHA-256 of a variant's model data in canonical JSON (sorted keys, floats in their
    round-trip ``repr``): the variant's identity."""
    text = json.dumps(canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def structure_hash(data: dict) -> str:
    """:func:`model_hash` of the entries that the assembled matrices depend on: all but
    :data:`MATRIX_FREE_TABLES` (damping enters only at :func:`wheelset.fe.assembly.system_at`,
    the speed range only the analyses).  Variants with equal structure hashes share one
    assembly."""
    return model_hash({k: v for k, v in data.items() if k not in MATRIX_FREE_TABLES})


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; the model path in it is relative to the file.

    Raises
    ------
    StudyError
        Naming the file and every problem found in it (the base model's too).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyError(f"{path}: cannot read study file ({exc.strerror})") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: not a valid TOML file: {exc}") from exc
    return parse_study(data, source=str(path), folder=path.parent, name=path.stem)


class _Problems:
    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, path: str, message: str) -> None:
        self.items.append(f"{path}: {message}")

    def keys(self, table: Any, path: str, required: set[str], allowed: set[str]) -> bool:
        if not isinstance(table, dict):
            self.add(path, f"expected a table, found {type(table).__name__}")
            return False
        for key in sorted(required - table.keys()):
            self.add(f"{path}.{key}" if path else key, "missing required key")
        for key in sorted(table.keys() - allowed):
            self.add(f"{path}.{key}" if path else key, "unknown key; expected one of "
                     + ", ".join(sorted(allowed)))
        return True

    def number(self, table: dict, key: str, path: str, *, default: float | None = None,
               positive: bool = False, nonnegative: bool = False) -> float:
        where = f"{path}.{key}"
        if key not in table:
            if default is None:
                self.add(where, "missing required key")
                return math.nan
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            self.add(where, f"expected a finite number, found {value!r}")
            return math.nan
        if positive and value <= 0:
            self.add(where, f"expected a positive number, found {value!r}")
        elif nonnegative and value < 0:
            self.add(where, f"expected a non-negative number, found {value!r}")
        return float(value)

    def integer(self, table: dict, key: str, path: str, default: int, least: int) -> int:
        value = table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            self.add(f"{path}.{key}", f"expected an integer of at least {least}, "
                                      f"found {value!r}")
            return default
        return value

    def flag(self, table: dict, key: str, path: str, default: bool) -> bool:
        value = table.get(key, default)
        if not isinstance(value, bool):
            self.add(f"{path}.{key}", f"expected true or false, found {value!r}")
            return default
        return value


def parse_study(data: dict, *, source: str = "<memory>", folder: str | Path = ".",
                name: str = "study", base_data: dict | None = None) -> Study:
    """Validate a study given as the dictionary its TOML file parses to.

    ``base_data`` (the base model's dictionary) replaces reading ``model`` from
    ``folder``; the study's ``model`` key is then optional.
    """
    p = _Problems()
    p.keys(data, "", set() if base_data is not None else {"model", "parameters"},
           _TOP_KEYS)
    if base_data is None and isinstance(data.get("model"), str):
        model_path = Path(folder) / data["model"]
        try:
            base_data = tomllib.loads(model_path.read_text(encoding="utf-8"))
        except OSError as exc:
            p.add("model", f"cannot read model file {model_path} ({exc.strerror})")
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            p.add("model", f"{model_path} is not a valid TOML file: {exc}")
    elif base_data is None and "model" in data:
        p.add("model", f"expected the model file's path (a string), found {data['model']!r}")
    base_model = None
    if base_data is not None:
        try:
            base_model = parse_model(copy.deepcopy(base_data), source=str(data.get("model")))
        except ModelError as exc:
            p.add("model", str(exc))
    description = data.get("description", "")
    if not isinstance(description, str):
        p.add("description", f"expected a string, found {description!r}")

    raw = data.get("parameters", [])
    if not isinstance(raw, list) or not raw:
        p.add("parameters", "expected at least one [[parameters]] table")
        raw = []
    parameters = [_parameter(item, f"parameters[{i}]", p, base_data)
                  for i, item in enumerate(raw)]
    parameters = [x for x in parameters if x is not None]
    seen: dict[str, str] = {}
    for i, item in enumerate(parameters):
        for target, _ in item.targets:
            if target in seen:
                p.add(f"parameters[{i}]", f"sets {target!r}, which {seen[target]} also sets")
            seen.setdefault(target, f"parameters[{i}]")
    names = [x.name for x in parameters]
    for duplicate in sorted({n for n in names if names.count(n) > 1}):
        p.add("parameters", f"two parameters named {duplicate!r}")

    sampling = _sampling(data.get("sampling"), p,
                         any(x.distribution is not None for x in parameters))
    quantities = _quantities(data.get("quantities", {}), p, base_model)

    if p.items:
        listing = "\n".join(f"  - {item}" for item in p.items)
        raise StudyError(f"{source}: {len(p.items)} problem(s) in the study file:\n{listing}",
                         problems=tuple(p.items))
    return Study(name=name, description=description, source=source,
                 base_data=base_data, parameters=tuple(parameters), quantities=quantities,
                 sampling=sampling)


def _parameter(item: Any, where: str, p: _Problems, base: dict | None) -> Parameter | None:
    if not p.keys(item, where, set(), _PARAMETER_KEYS):
        return None
    kinds = [k for k in ("values", "grid", "distribution") if k in item]
    if len(kinds) != 1:
        p.add(where, "expected exactly one of values, grid, distribution"
                     + (f"; found {', '.join(kinds)}" if kinds else ""))
    if ("path" in item) == ("set" in item):
        p.add(where, "expected either path (one key path) or name and set (linked key paths)")
        return None
    if "path" in item:
        name = item.get("name", item["path"])
        targets_raw = {item["path"]: None}
    else:
        name = item.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            p.add(f"{where}.name", "a linked parameter needs a name of letters, digits and _ "
                                   f"(it appears in its expressions), found {name!r}")
            return None
        if name in {"base"} | set(_CONSTANTS) | set(_FUNCTIONS):
            p.add(f"{where}.name", f"{name!r} is a name of the expressions; choose another")
            return None
        if not isinstance(item["set"], dict) or not item["set"]:
            p.add(f"{where}.set", "expected a table of key path = expression")
            return None
        targets_raw = item["set"]
    if not isinstance(name, str):
        p.add(f"{where}.name", f"expected a string, found {name!r}")
        return None
    targets = []
    for path, text in targets_raw.items():
        at = f"{where}.path" if text is None else f"{where}.set.{path!r}"
        if base is not None:
            try:
                table, key = locate(copy.deepcopy(base), path)
            except ValueError as exc:
                p.add(at, str(exc))
                continue
        expression = None
        if text is not None:
            try:
                expression = Expression.parse(text, {name, "base"})
            except ValueError as exc:
                p.add(at, str(exc))
                continue
            if "base" in expression.names and base is not None \
                    and not _is_number(table.get(key)):
                p.add(at, f"uses base, but the base model's {path} is "
                          f"{'not set' if key not in table else repr(table[key])}")
        targets.append((path, expression))

    values = distribution = None  # each one given is checked, even when two are
    if "values" in item:
        values = _values(item["values"], f"{where}.values", p, linked="set" in item)
    if "grid" in item:
        values = _grid(item["grid"], f"{where}.grid", p)
    if "distribution" in item:
        distribution = _distribution(item["distribution"], f"{where}.distribution", p)
    unit = item.get("unit", "")
    if not isinstance(unit, str):
        p.add(f"{where}.unit", f"expected a string, found {unit!r}")
        unit = ""
    return Parameter(name=name, targets=tuple(targets), values=values,
                     distribution=distribution, unit=unit)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _values(raw: Any, where: str, p: _Problems, linked: bool) -> tuple | None:
    if not isinstance(raw, list) or not raw:
        p.add(where, f"expected a non-empty list, found {raw!r}")
        return None
    if all(_is_number(v) and math.isfinite(v) for v in raw):
        return tuple(float(v) for v in raw)
    if not linked and all(isinstance(v, str) for v in raw):
        return tuple(raw)
    p.add(where, "expected finite numbers" + ("" if linked else ", or strings for a string "
                                              "entry") + f", found {raw!r}")
    return None


def _grid(raw: Any, where: str, p: _Problems) -> tuple | None:
    if not p.keys(raw, where, {"start", "stop", "num"}, {"start", "stop", "num", "spacing"}):
        return None
    start, stop = p.number(raw, "start", where), p.number(raw, "stop", where)
    num = p.integer(raw, "num", where, 2, 2)
    spacing = raw.get("spacing", "linear")
    if spacing not in GRID_SPACINGS:
        p.add(f"{where}.spacing", f"expected one of {', '.join(GRID_SPACINGS)}, "
                                  f"found {spacing!r}")
        return None
    if not (math.isfinite(start) and math.isfinite(stop)):
        return None
    if spacing == "log":
        if start <= 0 or stop <= 0:
            p.add(where, f"a log grid needs positive start and stop, found {start!r}, {stop!r}")
            return None
        return tuple(float(v) for v in np.geomspace(start, stop, num))
    return tuple(float(v) for v in np.linspace(start, stop, num))


def _distribution(raw: Any, where: str, p: _Problems) -> tuple | None:
    if not isinstance(raw, dict):
        p.add(where, f"expected a table, found {raw!r}")
        return None
    kind = raw.get("kind")
    if kind not in DISTRIBUTIONS:
        p.add(f"{where}.kind", f"expected one of {', '.join(DISTRIBUTIONS)}, found {kind!r}")
        return None
    a_key, b_key = DISTRIBUTIONS[kind]
    p.keys(raw, where, {"kind", a_key, b_key}, {"kind", a_key, b_key})
    a, b = p.number(raw, a_key, where), p.number(raw, b_key, where)
    if kind == "normal" and math.isfinite(b) and b <= 0:
        p.add(f"{where}.std", f"expected a positive number, found {b!r}")
    if kind != "normal" and math.isfinite(a) and math.isfinite(b) and not a < b:
        p.add(f"{where}.high", f"expected above low = {a!r}, found {b!r}")
    if kind == "loguniform" and math.isfinite(a) and a <= 0:
        p.add(f"{where}.low", f"expected a positive number, found {a!r}")
    return (kind, a, b)


def _sampling(raw: Any, p: _Problems, needed: bool) -> tuple[str, int, int] | None:
    if raw is None:
        if needed:
            p.add("sampling", "distributed parameters need [sampling] with method, count "
                              "and seed")
        return None
    if not p.keys(raw, "sampling", {"method", "count", "seed"}, {"method", "count", "seed"}):
        return None
    if not needed:
        p.add("sampling", "given, but no parameter has a distribution")
    method = raw.get("method")
    if method not in SAMPLING_METHODS:
        p.add("sampling.method", f"expected one of {', '.join(SAMPLING_METHODS)}, "
                                 f"found {method!r}")
    count = p.integer(raw, "count", "sampling", 1, 1)
    seed = p.integer(raw, "seed", "sampling", 0, 0)
    return (method, count, seed)


def _quantities(raw: Any, p: _Problems, model) -> Quantities:
    where = "quantities"
    default = Quantities()
    if not p.keys(raw, where, set(), _QUANTITY_KEYS):
        return default
    speed_max = model.speed_max if model is not None else math.inf
    speeds = raw.get("speeds", list(default.speeds))
    if not isinstance(speeds, list) or not all(_is_number(w) for w in speeds):
        p.add(f"{where}.speeds", f"expected a list of speeds [rad/s], found {speeds!r}")
        speeds = []
    for i, w in enumerate(speeds):
        if not 0 <= w <= speed_max:
            p.add(f"{where}.speeds[{i}]", f"expected within 0 .. speed.max = {speed_max!r} "
                                          f"rad/s, found {w!r}")
    branches = raw.get("branches", list(default.branches))
    pattern = re.compile(rf"^({'|'.join(BRANCH_KINDS)})([1-9][0-9]*)$")
    if not isinstance(branches, list) or not all(isinstance(b, str) for b in branches):
        p.add(f"{where}.branches", f"expected a list of branch names, found {branches!r}")
        branches = []
    for i, b in enumerate(branches):
        if not pattern.match(b):
            p.add(f"{where}.branches[{i}]", f"expected KIND and a number (forward1, "
                                            f"backward2, torsional1; kinds "
                                            f"{', '.join(BRANCH_KINDS)}), found {b!r}")
    modes = p.integer(raw, "modes", where, default.modes, 2)
    solver = raw.get("solver", default.solver)
    if solver not in SOLVERS:
        p.add(f"{where}.solver", f"expected one of {', '.join(SOLVERS)}, found {solver!r}")
    pulse = None
    if "pulse" in raw:
        pulse = _pulse(raw["pulse"], f"{where}.pulse", p, model)
    return Quantities(
        speeds=tuple(float(w) for w in speeds), branches=tuple(branches),
        campbell_speeds=p.integer(raw, "campbell_speeds", where, default.campbell_speeds, 2),
        modes=modes,
        critical_speeds=p.flag(raw, "critical_speeds", where, default.critical_speeds),
        stability_threshold=p.flag(raw, "stability_threshold", where,
                                   default.stability_threshold),
        threshold_grid=p.integer(raw, "threshold_grid", where, default.threshold_grid, 3),
        solver=solver if solver in SOLVERS else default.solver, pulse=pulse)


def _pulse(raw: Any, where: str, p: _Problems, model) -> Pulse | None:
    if not p.keys(raw, where, {"input", "amplitude", "duration", "outputs"}, _PULSE_KEYS):
        return None
    default = Pulse(input="", amplitude=0.0, duration=0.0, outputs=())
    values = dict(
        amplitude=p.number(raw, "amplitude", where),
        duration=p.number(raw, "duration", where, positive=True),
        speed=p.number(raw, "speed", where, default=default.speed),
        step=p.number(raw, "step", where, default=default.step, positive=True),
        time=p.number(raw, "time", where, default=default.time, positive=True))
    inputs = outputs = None
    units: dict[str, str] = {}
    if model is not None:
        from ..fe.assembly import build_mesh
        from ..fe.ports import build_ports

        ports = build_ports(model, build_mesh(model))
        inputs, outputs = ports.input_names, ports.output_names
        units = dict(zip(ports.output_names, ports.output_units))
    name = raw.get("input")
    if not isinstance(name, str) or (inputs is not None and name not in inputs):
        p.add(f"{where}.input", f"expected an input port ({', '.join(inputs or ())}), "
                                f"found {name!r}")
    chosen = raw.get("outputs")
    if not isinstance(chosen, list) or not chosen:
        p.add(f"{where}.outputs", f"expected a non-empty list of output ports, found "
                                  f"{chosen!r}")
        chosen = []
    for i, out in enumerate(chosen):
        if not isinstance(out, str) or (outputs is not None and out not in outputs):
            p.add(f"{where}.outputs[{i}]", f"expected an output port ({', '.join(outputs)}), "
                                           f"found {out!r}")
    step, duration, time = values["step"], values["duration"], values["time"]
    if step > 0 and duration > 0:
        ratio = duration / step
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            p.add(f"{where}.duration", f"expected a whole number of steps of {step!r} s, "
                                       f"found {duration!r} s")
        if time < duration:
            p.add(f"{where}.time", f"expected at least the pulse duration {duration!r} s, "
                                   f"found {time!r} s")
    speed_max = model.speed_max if model is not None else math.inf
    if math.isfinite(values["speed"]) and abs(values["speed"]) > speed_max:
        p.add(f"{where}.speed", f"expected within -speed.max .. speed.max = {speed_max!r} "
                                f"rad/s, found {values['speed']!r}")
    chosen = tuple(map(str, chosen))
    return Pulse(input=name if isinstance(name, str) else "", outputs=chosen,
                 output_units=tuple(units.get(c, "") for c in chosen), **values)


# --------------------------------------------------------------------------- the design

def samples(method: str, count: int, seed: int, distributions) -> np.ndarray:
    """``(count, len(distributions))`` samples: Latin hypercube (``scipy.stats.qmc``) or
    plain random (``numpy.random.default_rng``) in the unit cube, mapped through each
    distribution's inverse CDF."""
    from scipy.stats import norm, qmc

    d = len(distributions)
    if method == "lhs":
        # ``seed`` is the keyword of every scipy the project admits (1.15 added ``rng``
        # as its new name); given a Generator, both use it as it is.
        unit = qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed)).random(count)
    else:
        unit = np.random.default_rng(seed).random((count, d))
    out = np.empty_like(unit)
    for j, (kind, a, b) in enumerate(distributions):
        u = unit[:, j]
        if kind == "uniform":
            out[:, j] = a + u * (b - a)
        elif kind == "loguniform":
            out[:, j] = np.exp(np.log(a) + u * (np.log(b) - np.log(a)))
        else:
            out[:, j] = norm.ppf(u, loc=a, scale=b)
    return out


def apply(base: dict, parameter: Parameter, value) -> None:
    """Set ``parameter``'s key paths in ``base`` (in place) for one value.

    An expression that cannot be evaluated there (``log`` of a negative number, an
    overflow) sets nan, which the variant's model validation then reports.
    """
    for path, expression in parameter.targets:
        table, key = locate(base, path)
        if expression is None:
            table[key] = value
        else:
            try:
                table[key] = expression.evaluate({parameter.name: value,
                                                  "base": table.get(key, math.nan)})
            except (ArithmeticError, ValueError):  # log(-1), overflow: an invalid variant
                table[key] = math.nan


def design(study: Study) -> tuple[Variant, ...]:
    """The variants of :meth:`Study.variants`."""
    listed = [x for x in study.parameters if x.values is not None]
    drawn = [x for x in study.parameters if x.distribution is not None]
    if drawn:
        method, count, seed = study.sampling
        sampled = samples(method, count, seed, [x.distribution for x in drawn])
    else:
        sampled = np.zeros((1, 0))
    out, seen = [], set()
    for combination in itertools.product(*(x.values for x in listed)):
        for row in sampled:
            values = dict(zip((x.name for x in listed), combination))
            values.update({x.name: float(v) for x, v in zip(drawn, row)})
            data = copy.deepcopy(study.base_data)
            for parameter in study.parameters:  # in file order: later ones see earlier
                apply(data, parameter, values[parameter.name])
            h = model_hash(data)
            if h in seen:
                continue
            seen.add(h)
            ordered = {x.name: values[x.name] for x in study.parameters}
            out.append(Variant(index=len(out), parameters=ordered, data=data, hash=h,
                               structure=structure_hash(data)))
    return tuple(out)
