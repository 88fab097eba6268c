"""Key paths: how a study file names an entry of the model file:

::

    material.youngs_modulus            a table entry
    sections[6].outer_diameter         an entry of an array of tables, by index
    disks.left_wheel.mass              ... or, for disks and bearings, by name
"""

from __future__ import annotations

import re

from ..fe.model import _ARRAY_KEYS, _TABLE_KEYS

#: Arrays of tables whose entries a key path may name by their ``name``.
NAMED_ARRAYS = ("disks", "bearings")

_SEGMENT = re.compile(r"^([a-z_][a-z0-9_]*)(?:\[(\d+)\])?$")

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
