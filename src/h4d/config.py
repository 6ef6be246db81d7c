"""Typed, nested dataclass configs: YAML files plus `section.key=value` overrides.

    cfg = load_config(RunConfig, "cpu", builtin_dir)             # a shipped name or a YAML path
    cfg = apply_overrides(cfg, ["train.stage1.lr=3e-4", "model.encoder.gru_hidden=256"])
    text = dump_yaml(cfg)

Every value is checked against the dataclass's type hints (int, float, bool, str,
tuples, `X | None`, nested dataclasses); an unknown or mistyped key is an `InputError`
naming its dotted path and the file it came from. Dataclass `__post_init__` checks run
on every rebuild, so an override cannot produce a config its class would reject.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from h4d.errors import InputError
from h4d.io import write_text_atomic

T = TypeVar("T")
_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}


# ------------------------------------------------------------------ dict <-> dataclass
def to_dict(config: Any) -> dict:
    """A dataclass as plain YAML-friendly data (tuples become lists)."""
    if not dataclasses.is_dataclass(config):
        raise InputError(f"expected a dataclass config, got {type(config).__name__}")
    return _plain(dataclasses.asdict(config))


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def from_dict(kind: type[T], data: Any, source: str | Path | None = None, prefix: str = "") -> T:
    """Build dataclass `kind` from a mapping; missing keys keep their defaults."""
    where = prefix.rstrip(".") or kind.__name__
    if not isinstance(data, dict):
        raise InputError(f"'{where}' must be a mapping, got {type(data).__name__}", source)
    hints = typing.get_type_hints(kind)
    known = {f.name for f in dataclasses.fields(kind) if f.init}
    for key in data:
        if key not in known:
            raise InputError(
                f"unknown config key '{prefix}{key}' (known in '{where}': {', '.join(sorted(known))})", source
            )
    defaults = {f.name: f for f in dataclasses.fields(kind)}
    values = {}
    for name, value in data.items():
        base = _field_default(defaults[name])
        if dataclasses.is_dataclass(base) and isinstance(value, dict):
            # a partial section keeps the parent's own default for the keys it leaves out
            value = _merge(to_dict(base), value)
        values[name] = _coerce(hints[name], value, f"{prefix}{name}", source)
    try:
        return kind(**values)
    except InputError as exc:
        raise InputError(f"invalid config '{where}': {exc}", source) from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"invalid config '{where}': {exc}", source) from None


def _field_default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def _merge(base: dict, update: dict) -> dict:
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _coerce(hint: Any, value: Any, key: str, source: str | Path | None) -> Any:
    """Check `value` against type `hint`; strings from the command line are parsed."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null", "~")):
            if type(None) in args:
                return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, key, source)
            except InputError as exc:
                errors.append(str(exc))
        raise InputError(errors[0] if errors else f"'{key}' cannot be None", source)
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, source, prefix=f"{key}.")
    if origin is typing.Literal:
        if value not in args:
            raise InputError(f"'{key}' must be one of {list(args)}, got {value!r}", source)
        return value
    if origin in (tuple, list):
        if isinstance(value, str):
            value = _parse_sequence(value, key, source)
        if not isinstance(value, (list, tuple)):
            raise InputError(f"'{key}' must be a list, got {value!r}", source)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise InputError(f"'{key}' must have {len(args)} items, got {len(value)}", source)
            items = [_coerce(a, v, f"{key}[{i}]", source) for i, (a, v) in enumerate(zip(args, value))]
        else:
            item = args[0] if args else Any
            items = [_coerce(item, v, f"{key}[{i}]", source) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if hint is Any:
        return value
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _TRUE | _FALSE:
            return value.lower() in _TRUE
        raise InputError(f"'{key}' must be true or false, got {value!r}", source)
    if hint is int:
        if isinstance(value, bool):
            raise InputError(f"'{key}' must be an integer, got {value!r}", source)
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                number = float(value.replace("_", ""))
            except ValueError:
                number = None
            if number is not None and number.is_integer():
                return int(number)
        raise InputError(f"'{key}' must be an integer, got {value!r}", source)
    if hint is float:
        if isinstance(value, bool):
            raise InputError(f"'{key}' must be a number, got {value!r}", source)
        if isinstance(value, (int, float)):
            number = float(value)
        else:
            try:  # YAML 1.1 reads "1e-4" (no dot) as a string
                number = float(str(value).replace("_", ""))
            except ValueError:
                raise InputError(f"'{key}' must be a number, got {value!r}", source) from None
        if number != number:
            raise InputError(f"'{key}' is NaN", source)
        return number
    if hint is str:
        if not isinstance(value, str):
            raise InputError(f"'{key}' must be a string, got {value!r}", source)
        return value
    raise InputError(f"'{key}': unsupported config type {hint!r}", source)


def _parse_sequence(text: str, key: str, source: str | Path | None) -> list:
    try:
        parsed = yaml.safe_load(text if text.strip().startswith("[") else f"[{text}]")
    except yaml.YAMLError as exc:
        raise InputError(f"'{key}': cannot parse list {text!r} ({exc})", source) from None
    if not isinstance(parsed, list):
        raise InputError(f"'{key}' must be a list, got {text!r}", source)
    return parsed


# ------------------------------------------------------------------ files
def read_yaml(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("config file not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read config file ({exc})", path) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputError(
            f"malformed YAML ({getattr(exc, 'problem', exc)})", path, None if mark is None else mark.line + 1
        ) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(f"a config file must hold a mapping, got {type(data).__name__}", path)
    return data


def resolve_config_path(name_or_path: str | Path, builtin_dir: Path) -> Path:
    """A YAML path as given, else the shipped `builtin_dir/<name>.yaml`."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or candidate.exists():
        if not candidate.is_file():
            raise InputError("config file not found", candidate)
        return candidate
    shipped = builtin_dir / f"{name_or_path}.yaml"
    if not shipped.is_file():
        names = sorted(p.stem for p in builtin_dir.glob("*.yaml"))
        raise InputError(f"unknown config '{name_or_path}' (shipped: {', '.join(names)}; or give a .yaml path)")
    return shipped


def load_config(kind: type[T], name_or_path: str | Path, builtin_dir: Path, overrides: list[str] = ()) -> T:
    path = resolve_config_path(name_or_path, builtin_dir)
    config = from_dict(kind, read_yaml(path), path)
    return apply_overrides(config, overrides)


def dump_yaml(config: Any) -> str:
    return yaml.safe_dump(to_dict(config), sort_keys=False, default_flow_style=None)


def save_yaml(path: str | Path, config: Any) -> None:
    write_text_atomic(path, dump_yaml(config))


# ------------------------------------------------------------------ overrides
def parse_override(text: str) -> tuple[list[str], str]:
    """'a.b.c=value' -> (['a', 'b', 'c'], 'value')."""
    if "=" not in text:
        raise InputError(f"override {text!r} must look like section.key=value", "--set")
    key, value = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(parts):
        raise InputError(f"override {text!r} has an empty key", "--set")
    return parts, value.strip()


def apply_overrides(config: T, overrides: list[str] | tuple[str, ...]) -> T:
    """Return a new config with each `dotted.key=value` applied, typed and validated."""
    if not overrides:
        return config
    data = to_dict(config)
    for text in overrides:
        parts, value = parse_override(text)
        node, kind, prefix = data, type(config), ""
        for depth, part in enumerate(parts):
            hints = typing.get_type_hints(kind)
            if part not in node or part not in hints:
                known = ", ".join(sorted(node))
                raise InputError(
                    f"unknown config key '{prefix}{part}' (known in '{prefix.rstrip('.') or kind.__name__}': {known})",
                    "--set",
                )
            hint = _unwrap_optional(hints[part])
            last = depth == len(parts) - 1
            if last:
                if dataclasses.is_dataclass(hint):
                    raise InputError(f"'{prefix}{part}' is a section; set one of its keys", "--set")
                node[part] = _plain(_coerce(hints[part], value, prefix + part, "--set"))
            else:
                if not dataclasses.is_dataclass(hint) or not isinstance(node[part], dict):
                    raise InputError(f"'{prefix}{part}' is not a section", "--set")
                node, kind, prefix = node[part], hint, f"{prefix}{part}."
    return from_dict(type(config), data, "--set")


def _unwrap_optional(hint: Any) -> Any:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return hint


def diff_configs(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two `to_dict` trees."""
    keys = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key, "<missing>"), b.get(key, "<missing>")
        if isinstance(va, dict) and isinstance(vb, dict):
            keys += diff_configs(va, vb, f"{prefix}{key}.")
        elif va != vb:
            keys.append(f"{prefix}{key}")
    return keys
