"""Typed, nested configuration: dataclasses loaded and overridden from YAML and
``--set key.path=value`` strings, with errors that list what is valid."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import importlib
import re
import types
import typing
from pathlib import Path
from typing import Any

import yaml

from lap_warp.errors import LapWarpError

_SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def did_you_mean(name: str, options) -> str:
    """``" (did you mean 'a1_flat'?)"`` for the options nearest ``name``, or "" where none is near."""
    close = difflib.get_close_matches(name, [str(o) for o in options], n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""


def import_reference(ref: str, where: str):
    """The object ``"module:attr"`` names, or a one-line error."""
    module, _, attr = ref.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as e:
        raise LapWarpError(f"{where}: cannot import '{ref}': {e}") from None
    return obj


def to_dict(cfg: Any) -> dict:
    """A plain nested dict of a dataclass config (for saving and logging)."""
    return dataclasses.asdict(cfg)


def _field_types(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _describe(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(value: Any, tp: Any, path: str) -> Any:
    """Check ``value`` against the annotation ``tp``; convert where lossless."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(tp)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, path)
            except LapWarpError as e:
                errors.append(str(e))
        raise LapWarpError(f"{path}: {value!r} is not a valid {_describe(tp)}")
    if origin is typing.Literal:
        if value not in typing.get_args(tp):
            raise LapWarpError(f"{path}: {value!r} is not one of {list(typing.get_args(tp))}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise LapWarpError(f"{path}: expected a list for {_describe(tp)}, got {value!r}")
        args = typing.get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis and len(args) != len(value):
            raise LapWarpError(f"{path}: expected {len(args)} items, got {len(value)}")
        item_types = [args[0]] * len(value) if (origin is list or (args and args[-1] is Ellipsis)) else args
        items = [_coerce(v, t, f"{path}[{i}]") for i, (v, t) in enumerate(zip(value, item_types))]
        return origin(items)
    if origin is dict:
        if not isinstance(value, dict):
            raise LapWarpError(f"{path}: expected a mapping, got {value!r}")
        key_t, val_t = typing.get_args(tp) or (Any, Any)
        return {_coerce(k, key_t, path): _coerce(v, val_t, f"{path}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        scalar = getattr(tp, "scalar_field", None)  # a config that a bare value stands for (a reward's weight)
        if scalar is not None and not isinstance(value, (dict, list, tuple)):
            return merge(tp(), {scalar: value}, path)
        if not isinstance(value, dict):
            raise LapWarpError(f"{path}: expected a mapping of {_describe(tp)} fields, got {value!r}")
        return merge(tp(), value, path)
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise LapWarpError(f"{path}: expected true or false, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        # PyYAML follows YAML 1.1, which reads 1e-6 (no dot, or no exponent sign) as a string.
        if isinstance(value, str) and _SCIENTIFIC.fullmatch(value.strip()):
            return float(value)
        raise LapWarpError(f"{path}: expected a number, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise LapWarpError(f"{path}: expected an integer, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise LapWarpError(f"{path}: expected a string, got {value!r}")
    return value


def merge(cfg: Any, updates: dict, path: str = "", whole: bool = False) -> Any:
    """A copy of the dataclass ``cfg`` with the nested ``updates`` applied.

    Dict-typed fields (the terms) take new keys and update the ones they name;
    ``whole``: the updates are a whole config (a saved one), and a dict field
    they name holds their entries alone. Dataclass fields reject unknown keys
    with the list of valid ones, and a key the class lists in its
    ``moved_fields`` (a ClassVar: old name -> where it went) with where it went.
    """
    cfg = copy.deepcopy(cfg)
    types_ = _field_types(type(cfg))
    for key, value in updates.items():
        where = f"{path}.{key}" if path else key
        if key not in types_:
            moved = getattr(type(cfg), "moved_fields", {})  # a key of an older version: where it went
            if key in moved:
                raise LapWarpError(f"config key '{where}' has moved to {moved[key]}")
            raise LapWarpError(f"unknown config key '{where}'{did_you_mean(key, types_)}; "
                               f"valid keys here: {sorted(types_)}")
        tp = types_[key]
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current) and isinstance(value, dict):
            setattr(cfg, key, merge(current, value, where, whole))
        elif isinstance(current, dict) and isinstance(value, dict):
            setattr(cfg, key, _merge_entries({} if whole else current, value, tp, where))
        else:
            setattr(cfg, key, _coerce(value, tp, where))
    return cfg


def check_moved(cfg: Any, path: str = "") -> None:
    """No attribute of ``cfg`` (dataclasses, nested) is set under a name its class lists in
    ``moved_fields``: Python code that sets one (``cfg.env.phase_cycle = 22``) would change nothing."""
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        return
    for key, where in getattr(type(cfg), "moved_fields", {}).items():
        if key in vars(cfg):
            raise LapWarpError(f"config key '{path}{key}' has moved to {where}")
    for f in dataclasses.fields(cfg):
        check_moved(getattr(cfg, f.name), f"{path}{f.name}.")


def from_dict(cls: type, data: dict) -> Any:
    """The config ``cls`` that ``data`` (``to_dict``'s, or a saved config.yaml's) describes whole."""
    return merge(cls(), data, whole=True)


def _merge_entries(current: dict, updates: dict, tp: Any, path: str) -> dict:
    """A dict field with ``updates``: new keys are added; an entry that is a config is
    updated field by field (a mapping) or through its ``scalar_field`` (a bare value)."""
    merged = dict(current)
    _, value_type = typing.get_args(tp) or (Any, Any)
    for key, value in updates.items():
        where = f"{path}.{key}"
        entry = merged.get(key)
        if value is None and dataclasses.is_dataclass(value_type):  # null removes an entry (a reward term)
            merged.pop(key, None)
        elif dataclasses.is_dataclass(entry) and isinstance(value, dict):
            merged[key] = merge(entry, value, where)
        elif dataclasses.is_dataclass(entry) and getattr(entry, "scalar_field", None) and \
                not isinstance(value, (list, tuple)):
            merged[key] = merge(entry, {entry.scalar_field: value}, where)
        else:
            merged[key] = _coerce(value, value_type, where)
    return merged


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's booleans: only true / false, so that a value
    such as ``off``, ``on``, ``yes`` or ``no`` stays the word it is (``--set eval.velocity=off``)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))


def read_yaml(text: str):
    """``text`` as YAML (safe, YAML 1.2's booleans)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506  (a SafeLoader)


def parse_overrides(items: list[str]) -> dict:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a": {"b": 1}, "c": [1, 2]}`` (values parsed as YAML)."""
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise LapWarpError(f"bad override '{item}': expected key.path=value")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key or any(not part for part in key.split(".")):
            raise LapWarpError(f"bad override '{item}': empty key")
        try:
            value = read_yaml(raw) if raw.strip() else ""
        except yaml.YAMLError as e:
            raise LapWarpError(f"bad override '{item}': value is not valid YAML ({yaml_problem(e)})") from None
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise LapWarpError(f"bad override '{item}': '{part}' is set twice")
        node[parts[-1]] = value
    return out


def yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's error (several lines, with a caret under the text) as one line: what and where."""
    problem = getattr(error, "problem", None) or str(error).strip().splitlines()[0]
    mark = getattr(error, "problem_mark", None)
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem


def load_yaml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise LapWarpError(f"config file not found: {path}")
    try:
        data = read_yaml(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise LapWarpError(f"config file {path} is not valid YAML: {yaml_problem(e)}") from None
    if not isinstance(data, dict):
        raise LapWarpError(f"config file {path} must hold a mapping at the top level")
    return data


# ------------------------------------------------------------------ values
# A value of the right type can still mean nothing (a negative rate, an empty
# layer list): each owner of a config section declares what its values may be,
# as a table of rules, and the front ends check the resolved config once, before
# anything is built or written.


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a config value may be: ``test(value)`` is true, ``valid`` says so in words."""

    test: typing.Callable[[Any], bool]
    valid: str


def at_least(least) -> Rule:
    return Rule(lambda v: v >= least, f">= {least}")  # a NaN compares false: refused too


def positive() -> Rule:
    return Rule(lambda v: 0 < v < float("inf"), "> 0 and finite")


def between(low, high) -> Rule:
    return Rule(lambda v: low <= v <= high, f"in [{low}, {high}]")


def one_of(*choices) -> Rule:
    return Rule(lambda v: v in choices, f"one of {', '.join(map(str, choices))}")


def non_empty(item: Rule | None = None) -> Rule:
    """A non-empty list, each item ``item`` where given."""
    valid = "a non-empty list" + (f" of values {item.valid}" if item else "")
    return Rule(lambda v: len(v) > 0 and (item is None or all(item.test(x) for x in v)), valid)


def each(item: Rule) -> Rule:
    return Rule(lambda v: all(item.test(x) for x in v), f"a list of values {item.valid}")


def _lookup(cfg: Any, path: str) -> Any:
    for part in path.split("."):
        cfg = cfg[part] if isinstance(cfg, dict) else getattr(cfg, part)
    return cfg


def check_values(cfg: Any, rules: dict[str, Rule], prefix: str = "") -> None:
    """Raise at the first value of ``cfg`` that breaks its rule: ``rules`` maps a
    dotted path under ``cfg`` to its ``Rule``; a value None (derived later) passes."""
    for path, rule in rules.items():
        value = _lookup(cfg, path)
        if value is None:
            continue
        try:
            ok = bool(rule.test(value))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            shown = list(value) if isinstance(value, tuple) else value
            raise LapWarpError(f"{prefix}{path} must be {rule.valid}, got {shown!r}")


def check_no_nan(cfg: Any, path: str = "") -> None:
    """No number anywhere in ``cfg`` (dataclasses, dicts, lists) is NaN: it never means anything."""
    if isinstance(cfg, float) and cfg != cfg:
        raise LapWarpError(f"{path}: NaN is not a valid value")
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        items = ((f.name, getattr(cfg, f.name)) for f in dataclasses.fields(cfg))
    elif isinstance(cfg, dict):
        items = cfg.items()
    elif isinstance(cfg, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(cfg))
    else:
        return
    for key, value in items:
        where = f"{path}{key}" if str(key).startswith("[") else (f"{path}.{key}" if path else str(key))
        check_no_nan(value, where)
