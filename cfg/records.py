"""A run's recorded config, read back into config objects.

A run folder's ``config.json`` records the resolved config the run trained with; its ``env``
section is ``jsonable(dataclasses.asdict(env_cfg))``. ``env_from_record`` turns that section back
into the ``EnvCfg`` tree, so ``train.py --resume``, ``play.py`` and ``evaluate.py`` build the env
a run trained in whatever the code's defaults are now; a command's own ``--set`` items then go on
top of it.

Reading rules:

- Every value is checked against its field's type: a bool for a bool, a number for a float (ints
  are widened), an int for an int, a string for a string (one of the choices for a ``Literal``),
  a list for a tuple (made a tuple again, of the tuple's length), ``null`` where the field allows
  ``None``. ``Infinity`` (how JSON writes ``float("inf")``) reads back as ``inf``.
- A reward term's ``func`` is recorded as the function's dotted name
  (``"envs.mdp.rewards.tracking_lin_vel"``) and imported again.
- Dict fields (a reward term's ``params``, ``terrain.proportions``) are read key by key, as
  dataclass fields are: their keys are the ones the default config has.
- A field whose recorded form changed is read in its old form too (``ENV_UPGRADES``):
  ``terrain.rough_noise`` recorded as one number ``x`` (one amplitude for every level) reads as
  ``[x, x]`` (level 0 and the top level).
- A field removed from the code (``ENV_RETIRED``) reads as absent where the record holds the value
  that meant "off" (``commands.turning_share`` at 0: the record trained without it); any other
  value is an error naming the field: this code cannot build the env that run trained in.
- Any other key the code's config does not have (a field since renamed or removed) is an error
  that names every such key: the record is from other code; rename or remove the key in
  ``config.json``.
- A field the record lacks (added to the code after the run was recorded) takes the default of
  the task's config, and one ``RecordWarning`` names every such field. Where that default is not
  how the run trained, write the value into the run's ``config.json``.

    env_cfg = env_from_record(read_record(run_dir)["env"], get_task(task).env_cfg(), source=...)

Round trip: ``env_from_record(jsonable(asdict(cfg))) == cfg``.

``update_from_record`` reads the ``agent`` section's algorithm and action noise back into a task's
``RunnerCfg`` by the same rules (a resume keeps the update its run trained with).
"""

from __future__ import annotations

import collections.abc
import copy
import dataclasses
import importlib
import json
import types
import typing
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

# the run folder and its record file are tmp_rsl.run_folder's; this module reads the env section
from tmp_rsl.run_folder import RecordError, read_record  # noqa: F401 (re-exported)

T = TypeVar("T")


class RecordWarning(UserWarning):
    """A run record without some of this code's config fields: they take the current defaults."""


@dataclasses.dataclass
class _Report:
    missing: list[str] = dataclasses.field(default_factory=list)
    unknown: list[str] = dataclasses.field(default_factory=list)


def _show(value: Any) -> str:
    return json.dumps(value, default=str)


def _type_name(hint: Any) -> str:
    if isinstance(hint, type):
        return {"bool": "a bool", "int": "an int", "float": "a number", "str": "a string"}.get(
            hint.__name__, f"a {hint.__name__}"
        )
    return str(hint).replace("typing.", "")


def _function(key: str, value: Any) -> Any:
    """A recorded dotted function name (``"pkg.module.name"``) imported again."""
    if callable(value):
        return value
    if not isinstance(value, str) or "." not in value:
        raise RecordError(
            f'{key}: expected a function\'s dotted name like "envs.mdp.rewards.collision", got {_show(value)}'
        )
    module, _, name = value.rpartition(".")
    try:
        fn = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise RecordError(f"{key}: no function {value!r} in this code ({e})") from e
    if not callable(fn):
        raise RecordError(f"{key}: {value!r} is not a function")
    return fn


def _scalar(key: str, hint: type, value: Any) -> Any:
    if hint is bool and isinstance(value, bool):
        return value
    if hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if hint is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if hint is str and isinstance(value, str):
        return value
    raise RecordError(f"{key}: expected {_type_name(hint)}, got {_show(value)}")


def _read(key: str, hint: Any, value: Any, default: Any, report: _Report) -> Any:
    """``value`` (JSON) as the field ``key`` of type ``hint`` whose default is ``default``."""
    if hint is None or hint is Any:  # no annotation (a dict entry): the default's type, where it has one
        hint = Any if default is None or callable(default) else type(default)
        if hint is Any:
            return copy.deepcopy(value)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:
            return _read(key, options[0], value, default, report)
        for option in options:
            try:
                return _read(key, option, value, default, report)
            except RecordError:
                continue
        raise RecordError(f"{key}: expected {_type_name(hint)}, got {_show(value)}")
    if origin is typing.Literal:
        if value in args:
            return value
        raise RecordError(f"{key}: expected one of {', '.join(_show(a) for a in args)}, got {_show(value)}")
    if dataclasses.is_dataclass(hint) or (dataclasses.is_dataclass(default) and not isinstance(default, type)):
        if not isinstance(value, dict):
            raise RecordError(f"{key}: expected a section (JSON object), got {_show(value)}")
        if not dataclasses.is_dataclass(default) or isinstance(default, type):
            default = (hint if isinstance(hint, type) else type(default))()
        return _dataclass(key, value, default, report)
    if hint in (bool, int, float, str):
        return _scalar(key, hint, value)
    if hint is collections.abc.Callable or origin is collections.abc.Callable:
        return _function(key, value)
    if hint is tuple or origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise RecordError(f"{key}: expected a list, got {_show(value)}")
        if args and args[-1] is not Ellipsis and len(args) != len(value):
            raise RecordError(f"{key}: expected {len(args)} values, got {_show(value)}")
        kinds = [args[0]] * len(value) if args and args[-1] is Ellipsis else list(args) or [Any] * len(value)
        return tuple(
            _read(f"{key}[{i}]", k, v, None, report) for i, (k, v) in enumerate(zip(kinds, value, strict=True))
        )
    if hint is list or origin is list:
        if not isinstance(value, (list, tuple)):
            raise RecordError(f"{key}: expected a list, got {_show(value)}")
        kind = args[0] if args else Any
        return [_read(f"{key}[{i}]", kind, v, None, report) for i, v in enumerate(value)]
    if hint is dict or origin is dict:
        if not isinstance(value, dict):
            raise RecordError(f"{key}: expected a JSON object, got {_show(value)}")
        return _dict(key, value, default if isinstance(default, dict) else None, args[1] if args else None, report)
    return copy.deepcopy(value)  # a type this reader does not know: as recorded


def read_typed(key: str, hint: Any, value: Any) -> Any:
    """``value`` (JSON) read as a value of type ``hint`` by the rules above (``RecordError`` naming
    ``key`` otherwise): ``--set`` reads a variable-length tuple field (``tuple[X, ...]``) with it."""
    return _read(key, hint, value, None, _Report())


def _dict(key: str, value: dict, default: dict | None, kind: Any, report: _Report) -> dict:
    """A dict field read key by key: the default's keys, each missing one filled in from it."""
    if default is None:
        return {k: _read(f"{key}.{k}", kind, v, None, report) for k, v in value.items()}
    out = {}
    for k, v in value.items():
        if k in default:
            out[k] = _read(f"{key}.{k}", kind, v, default[k], report)
        else:
            report.unknown.append(f"{key}.{k}")
    for k, v in default.items():
        if k not in value:
            out[k] = copy.deepcopy(v)
            report.missing.append(f"{key}.{k}")
    return out


def _dataclass(key: str, value: dict, default: Any, report: _Report) -> Any:
    """A dataclass like ``default`` from its recorded dict: fields the dict lacks are ``default``'s."""
    cls = type(default)
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError):  # an annotation that cannot be resolved: read by the default's types
        hints = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k in value:
        if k not in fields:
            report.unknown.append(f"{key}.{k}")
    kwargs = {}
    for name, f in fields.items():
        if not f.init:
            continue
        if name in value:
            kwargs[name] = _read(f"{key}.{name}", hints.get(name), value[name], getattr(default, name), report)
        else:
            kwargs[name] = copy.deepcopy(getattr(default, name))
            report.missing.append(f"{key}.{name}")
    return cls(**kwargs)


def from_record(record: dict, default: T, root: str = "env", source: str = "the record") -> T:
    """A config dataclass like ``default`` from its recorded (JSON) dict ``record``.

    ``default`` gives the types and the value of every field the record lacks; those fields are
    named in one ``RecordWarning``. Keys ``default`` does not have raise one ``RecordError`` naming
    them all (``root.path.to.key``); so does a value of the wrong type. ``source`` (a file) starts
    each message.
    """
    if not isinstance(record, dict):
        raise RecordError(f"{source}: expected a JSON object for {root}, got {_show(record)}")
    report = _Report()
    try:
        out = _dataclass(root, record, default, report)
    except RecordError as e:
        raise RecordError(f"{source}: {e}") from e
    if report.unknown:
        them = "them" if len(report.unknown) > 1 else "it"
        raise RecordError(
            f"{source}: {', '.join(report.unknown)}: not in this code's config (recorded by other code? "
            f"rename or remove {them} in the record)"
        )
    if report.missing:
        warnings.warn(
            f"{source} has no value for {', '.join(report.missing)}: they take the current defaults",
            RecordWarning,
            stacklevel=2,
        )
    return out


def _rough_noise_pair(value: Any) -> Any:
    """``terrain.rough_noise`` recorded as one amplitude for every level: the pair (level 0, top)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value, value]
    return value


ENV_UPGRADES: dict[tuple[str, ...], Callable[[Any], Any]] = {("terrain", "rough_noise"): _rough_noise_pair}
"""Path in the ``env`` section -> function from an older recorded form of that field to today's
(a value already in today's form passes through unchanged)."""


ENV_RETIRED: dict[tuple[str, ...], Any] = {("commands", "turning_share"): 0.0}
"""Path in the ``env`` section of a field removed from the code -> its value that meant "off" (a
record holding that value reads as without the field). ``commands.turning_share`` lost its A/B
(``docs/ab_outcomes.md``, "Turning")."""


def _parent(record: dict, path: tuple[str, ...]) -> dict | None:
    """The dict in ``record`` that holds ``path``'s last key, or None where it does not."""
    node: Any = record
    for part in path[:-1]:
        node = node.get(part) if isinstance(node, dict) else None
    return node if isinstance(node, dict) and path[-1] in node else None


def _upgraded(record: dict, source: str = "the record") -> dict:
    """A copy of ``record`` with the ``ENV_UPGRADES`` applied and the ``ENV_RETIRED`` fields at
    their "off" value dropped (the record itself is not changed); ``RecordError`` for a retired
    field at any other value."""
    out = copy.deepcopy(record)
    for path, off in ENV_RETIRED.items():
        if (node := _parent(out, path)) is not None and (value := node.pop(path[-1])) != off:
            raise RecordError(
                f"{source}: env.{'.'.join(path)} = {_show(value)}: removed from the code (only {off!r}, "
                "off, reads); this code cannot rebuild the env that run trained in"
            )
    for path, upgrade in ENV_UPGRADES.items():
        if (node := _parent(out, path)) is not None:
            node[path[-1]] = upgrade(node[path[-1]])
    return out


def env_from_record(record: dict, default: Any = None, source: str = "the record") -> Any:
    """The ``envs.config.EnvCfg`` a run recorded (its ``config.json`` ``env`` section).

    ``default`` (the task's ``env_cfg()``; the CASBOT SE's paper tables, ``cfg.casbot.casbot_se_env_cfg()``,
    when not given) supplies the fields the record lacks. See the module docstring for the rules.
    """
    if default is None:
        from cfg.casbot import casbot_se_env_cfg

        default = casbot_se_env_cfg()
    if isinstance(record, dict):
        record = _upgraded(record, source)
    return from_record(record, default, "env", source)


NOISE_KEYS = ("init_std", "std_type", "std_range")
"""The action-noise settings of a model's ``distribution_cfg`` that :func:`update_from_record` restores."""


def update_from_record(record: dict, agent: Any, source: str = "the record") -> Any:
    """``agent`` (the task's ``RunnerCfg``, edited in place and returned) with the update a run
    recorded (its ``config.json`` ``agent`` section): every field of the algorithm, and each model's
    action-noise settings (``distribution_cfg``'s ``init_std``, ``std_type``, ``std_range``). A
    resumed run so trains on as it did when a task's defaults have changed since it was recorded
    (``cfg.agents.walking_update``). The networks come from the task (the checkpoint fixes them).

    The algorithm is read by the rules of :func:`from_record` (an unknown key raises
    ``RecordError``, a missing one warns); ``symmetry_cfg``, recorded only when on, is the task's
    where absent."""
    alg = record.get("algorithm")
    if isinstance(alg, dict):
        alg = dict(alg)
        if "symmetry_cfg" not in alg and hasattr(agent.algorithm, "symmetry_cfg"):
            alg["symmetry_cfg"] = dataclasses.asdict(agent.algorithm.symmetry_cfg)
        agent.algorithm = from_record(alg, agent.algorithm, "agent.algorithm", source)
    for name in ("actor", "critic", "student"):
        model, recorded = getattr(agent, name, None), record.get(name)
        if not (isinstance(model, dict) and isinstance(recorded, dict)):
            continue
        dist, rdist = model.get("distribution_cfg"), recorded.get("distribution_cfg")
        if isinstance(dist, dict) and isinstance(rdist, dict):
            dist.update({k: copy.deepcopy(rdist[k]) for k in NOISE_KEYS if k in rdist})
    return agent
