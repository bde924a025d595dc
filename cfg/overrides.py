"""Command-line config overrides: ``--set env.rewards.only_positive=false``.

A key is a dotted path from a root (``env``: the task's ``EnvCfg``; ``agent``: its ``RunnerCfg``)
through dataclass fields and dict entries; the value is JSON (``true``, ``5e-4``, ``[512, 256]``,
``"text"``), or a bare string where it is not valid JSON. The new value must have the type of the
one it replaces: a bool for a bool, a number for a float (ints are widened), an int for an int, a
list for a list or tuple (tuples keep their length, but a ``tuple[X, ...]`` field takes any
length, each entry of type X), a string for a string; ``None`` fields take
anything JSON gives. Functions (a reward term's ``func``) cannot be set. Errors name the key and,
for a misspelt field, the closest existing names.

    apply_overrides({"env": env_cfg, "agent": agent_cfg}, ["env.rewards.contact_forces.weight=-0.01"])
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import typing
from typing import Any


class OverrideError(ValueError):
    """A ``--set`` item that cannot be applied (syntax, unknown key, wrong type)."""


def parse_item(item: str) -> tuple[str, Any]:
    """``"a.b=1"`` -> ``("a.b", 1)``: JSON value, bare string where it is not JSON."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise OverrideError(f"--set {item!r}: expected KEY=VALUE (e.g. env.rewards.only_positive=false)")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key, value


def _names(node: Any) -> list[str]:
    if dataclasses.is_dataclass(node):
        return [f.name for f in dataclasses.fields(node)]
    if isinstance(node, dict):
        return [str(k) for k in node]
    return []


def _unknown(key: str, part: str, node: Any) -> OverrideError:
    names = _names(node)
    close = difflib.get_close_matches(part, names, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else (f"; it has {', '.join(names)}" if names else "")
    return OverrideError(f"--set {key}: no field {part!r} there{hint}")


def _get(node: Any, part: str, key: str) -> Any:
    if dataclasses.is_dataclass(node) and part in _names(node):
        return getattr(node, part)
    if isinstance(node, dict) and part in node:
        return node[part]
    raise _unknown(key, part, node)


def _coerce(key: str, old: Any, new: Any) -> Any:
    """``new`` in the type of ``old``, or an ``OverrideError``."""
    if old is None:
        return new
    if callable(old) and not isinstance(old, type):
        raise OverrideError(f"--set {key}: a function cannot be set from the command line")
    if isinstance(old, bool):
        if isinstance(new, bool):
            return new
    elif isinstance(old, int):
        if isinstance(new, int) and not isinstance(new, bool):
            return new
    elif isinstance(old, float):
        if isinstance(new, (int, float)) and not isinstance(new, bool):
            return float(new)
    elif isinstance(old, str):
        if isinstance(new, str):
            return new
    elif isinstance(old, tuple):
        if isinstance(new, list) and len(new) == len(old):
            return tuple(_coerce(f"{key}[{i}]", o, n) for i, (o, n) in enumerate(zip(old, new, strict=True)))
        if isinstance(new, list):
            raise OverrideError(f"--set {key}: expected {len(old)} values like {list(old)}, got {len(new)}")
    elif isinstance(old, list):
        if isinstance(new, list):
            return new
    elif isinstance(old, dict):
        if isinstance(new, dict):
            return new
    else:
        raise OverrideError(f"--set {key}: a {type(old).__name__} cannot be set from the command line")
    raise OverrideError(f"--set {key}: expected a value like {json.dumps(old, default=str)}, got {json.dumps(new)}")


def _variable_tuple_hint(node: Any, name: str) -> Any:
    """The type hint of dataclass field ``name`` of ``node`` where it is ``tuple[X, ...]`` (any
    length, e.g. ``commands.curriculum_stages``), else None."""
    if not dataclasses.is_dataclass(node):
        return None
    try:
        hint = typing.get_type_hints(type(node)).get(name)
    except (NameError, TypeError):
        return None
    args = typing.get_args(hint)
    return hint if typing.get_origin(hint) is tuple and args and args[-1] is Ellipsis else None


def _read_hinted(key: str, hint: Any, value: Any) -> Any:
    """``value`` as the type ``hint`` (the run record's reader), or an ``OverrideError``."""
    from cfg.records import RecordError, read_typed

    try:
        return read_typed(key, hint, value)
    except RecordError as e:
        raise OverrideError(f"--set {e}") from None


def apply_overrides(roots: dict[str, Any], items: list[str]) -> list[str]:
    """Apply ``KEY=VALUE`` items in order to the config objects in ``roots`` (in place).

    Returns the items in canonical form (``key=<JSON value>``), as a run's ``config.json`` records them.
    """
    done = []
    for item in items:
        key, value = parse_item(item)
        parts = key.split(".")
        if parts[0] not in roots:
            raise OverrideError(f"--set {key}: keys start with {' or '.join(r + '.' for r in roots)}")
        if len(parts) < 2:
            raise OverrideError(f"--set {key}: name a field inside {parts[0]}")
        node = roots[parts[0]]
        for part in parts[1:-1]:
            node = _get(node, part, key)
        last = parts[-1]
        old = _get(node, last, key)
        hint = _variable_tuple_hint(node, last)
        new = _read_hinted(key, hint, value) if hint is not None else _coerce(key, old, value)
        if isinstance(node, dict):
            node[last] = new
        else:
            setattr(node, last, new)
        done.append(f"{key}={json.dumps(new)}")
    return done


def jsonable(x: Any) -> Any:
    """A config tree (``dataclasses.asdict`` output) as JSON values: tuples become lists and
    functions their dotted names (what a run's ``config.json`` records)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if callable(x):
        return f"{x.__module__}.{x.__name__}"
    return x
