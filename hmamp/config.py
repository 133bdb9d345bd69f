"""Typed configuration: dataclasses in, YAML out, strict overrides from the command line.

Every run saves its full config as ``config.yaml``; ``load`` reads it back with
``yaml.safe_load`` and rejects unknown keys and ill-typed values.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from hmamp.errors import UserError
from hmamp.fileio import write_text

T = TypeVar("T")


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def _coerce(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise UserError(f"expected a mapping, got {value!r}", where)
        return from_dict(tp, value, where)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except UserError:
                pass
        raise UserError(f"ill-typed value {value!r}, expected {tp}", where)
    if origin in (tuple, list):
        if isinstance(value, str):
            value = [v for v in value.replace("[", "").replace("]", "").replace("(", "").replace(")", "").split(",") if v.strip()]
        if not isinstance(value, (list, tuple)):
            raise UserError(f"expected a list, got {value!r}", where)
        args = typing.get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise UserError(f"expected {len(args)} values, got {len(value)}", where)
            return tuple(_coerce(v, a, where) for v, a in zip(value, args))
        elem = args[0] if args else Any
        out = [_coerce(v, elem, where) for v in value]
        return tuple(out) if origin is tuple else out
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise UserError(f"ill-typed value {value!r}, expected true/false", where)
    if tp is int:
        if isinstance(value, bool):
            raise UserError(f"ill-typed value {value!r}, expected an integer", where)
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise UserError(f"ill-typed value {value!r}, expected an integer", where) from None
        if not f.is_integer():
            raise UserError(f"ill-typed value {value!r}, expected an integer", where)
        return int(f)
    if tp is float:
        if isinstance(value, bool):
            raise UserError(f"ill-typed value {value!r}, expected a number", where)
        try:
            return float(value)
        except (TypeError, ValueError):
            raise UserError(f"ill-typed value {value!r}, expected a number", where) from None
    if tp is str:
        if not isinstance(value, (str, int, float)):
            raise UserError(f"ill-typed value {value!r}, expected text", where)
        return str(value)
    if typing.get_origin(tp) is typing.Literal:
        if value not in typing.get_args(tp):
            raise UserError(f"value {value!r} is not one of {typing.get_args(tp)}", where)
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Build dataclass ``cls`` from ``data``, refusing unknown keys and ill-typed values."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - names
    if unknown:
        raise UserError(f"unknown option {sorted(unknown)[0]!r}", where)
    kwargs = {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def override(cfg: T, assignments: list[str]) -> T:
    """Apply ``a.b.c=value`` assignments (values parsed as YAML scalars) to a copy of ``cfg``."""
    data = to_dict(cfg)
    for item in assignments:
        if "=" not in item:
            raise UserError(f"expected KEY=VALUE, got {item!r}", "--set")
        key, raw = item.split("=", 1)
        node = data
        parts = key.strip().split(".")
        for p in parts[:-1]:
            if not isinstance(node.get(p), dict):
                raise UserError(f"unknown option {key!r}", "--set")
            node = node[p]
        if parts[-1] not in node:
            raise UserError(f"unknown option {key!r}", "--set")
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError:
            node[parts[-1]] = raw
    return from_dict(type(cfg), data, "--set")


def save(cfg: Any, path: str | Path) -> None:
    write_text(path, yaml.safe_dump(to_dict(cfg), sort_keys=False))


def load(cls: type[T], path: str | Path) -> T:
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise UserError("config file not found", str(p)) from None
    except yaml.YAMLError as e:
        raise UserError(f"invalid YAML: {str(e).splitlines()[0]}", str(p)) from None
    if not isinstance(data, dict):
        raise UserError("config must be a mapping", str(p))
    return from_dict(cls, data, str(p))
