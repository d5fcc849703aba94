"""Dataclasses as JSON: the JSON Schema of a message type, and a checked decode of a message.

The record's message types (:mod:`gaitlab.events`, :mod:`gaitlab.recording`) are dataclasses;
their JSON Schemas are generated from the fields' types and ``doc`` metadata here, so there is no
hand-kept second copy to drift. :func:`decode` is the other direction: a JSON object read from a
record becomes the dataclass again, every value checked against its field's type, so a record
that says ``"policy": "abc"`` is refused with one line instead of failing later.

Supported field types: ``bool``, ``int``, ``float`` (JSON ``null`` stands for NaN, since JSON has
no NaN), ``str``, ``str`` enums, ``list[T]``, ``dict[str, T]``, ``T | None``, ``Any`` and nested
dataclasses.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from typing import Any, Union

#: metadata key of a field's description in the schema
DOC = "doc"


class DecodeError(ValueError):
    """A JSON value does not fit the field it is read into (the message names the field)."""


def doc(text: str, **field_args: Any) -> Any:
    """A dataclass field with a description for its JSON Schema."""
    return dataclasses.field(metadata={DOC: text}, **field_args)


# ----------------------------------------------------------------------------- schema


def json_schema(cls: type, title: str, description: str = "") -> dict[str, Any]:
    """The JSON Schema of dataclass ``cls`` (every field, its type and its description)."""
    schema = _object_schema(cls)
    return {"title": title, "description": description or (cls.__doc__ or "").strip().split("\n\n")[0], **schema}


def _object_schema(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    properties: dict[str, Any] = {}
    required: list[str] = []
    for f in dataclasses.fields(cls):
        prop = _type_schema(hints[f.name])
        if f.metadata.get(DOC):
            prop = {**prop, "description": f.metadata[DOC]}
        properties[f.name] = prop
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    return {"type": "object", "properties": properties, "required": required}


def _type_schema(hint: Any) -> dict[str, Any]:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return {}
    if _is_optional(hint):
        inner = _type_schema(_without_none(hint))
        return {"anyOf": [inner, {"type": "null"}]}
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return {"type": "string", "enum": [member.value for member in hint]}
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _object_schema(hint)
    if origin is list:
        return {"type": "array", "items": _type_schema(args[0])}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(args[1])}
    simple: dict[Any, dict[str, Any]] = {bool: {"type": "boolean"}, int: {"type": "integer"}, str: {"type": "string"},
              float: {"type": ["number", "null"]}}  # null: NaN, which JSON cannot write
    if hint in simple:
        return simple[hint]
    raise TypeError(f"no JSON Schema for the type {hint!r}")


def _is_optional(hint: Any) -> bool:
    return typing.get_origin(hint) in (Union, types.UnionType) and type(None) in typing.get_args(hint)


def _without_none(hint: Any) -> Any:
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if len(args) == 1 else Union[tuple(args)]


# ----------------------------------------------------------------------------- decoding


def decode(cls: type, data: Any, where: str = "") -> Any:
    """``data`` (parsed JSON) as dataclass ``cls``; unknown keys are ignored, bad values raise DecodeError."""
    if not isinstance(data, dict):
        raise DecodeError(f"{where or cls.__name__} is {type(data).__name__}, not an object")
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            values[f.name] = _value(hints[f.name], data[f.name], f"{where}.{f.name}" if where else f.name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise DecodeError(f"{where or cls.__name__} has no {f.name!r}")
    return cls(**values)


def _value(hint: Any, value: Any, where: str) -> Any:
    if hint is Any:
        return value
    if _is_optional(hint):
        return None if value is None else _value(_without_none(hint), value, where)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            choices = ", ".join(str(m.value) for m in hint)
            raise DecodeError(f"{where} is {value!r}, not one of {choices}") from None
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return decode(hint, value, where)
    return _plain(hint, value, where)


def _plain(hint: Any, value: Any, where: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        _expect(isinstance(value, list), where, value, "a list")
        return [_value(args[0], item, f"{where}[{i}]") for i, item in enumerate(value)]
    if origin is dict:
        _expect(isinstance(value, dict), where, value, "an object")
        return {str(k): _value(args[1], v, f"{where}.{k}") for k, v in value.items()}
    if hint is float:
        if value is None:
            return math.nan
        _expect(isinstance(value, (int, float)) and not isinstance(value, bool), where, value, "a number")
        return float(value)
    if hint is int:
        _expect(isinstance(value, int) and not isinstance(value, bool), where, value, "an integer")
        return int(value)
    if hint is bool:
        _expect(isinstance(value, bool), where, value, "true or false")
        return value
    if hint is str:
        _expect(isinstance(value, str), where, value, "text")
        return value
    raise TypeError(f"cannot decode the type {hint!r}")


def _expect(ok: bool, where: str, value: Any, what: str) -> None:
    if not ok:
        shown = repr(value) if len(repr(value)) < 40 else repr(value)[:37] + "..."
        raise DecodeError(f"{where} is {shown}, not {what}")


# ----------------------------------------------------------------------------- encoding


def encode(value: Any) -> Any:
    """A dataclass (or anything holding them) as plain JSON values: enums by value, NaN and inf as null."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: encode(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [encode(v) for v in value]
    return value
