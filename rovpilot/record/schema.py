"""JSON Schema (draft 2020-12 subset, fully inlined) for a recorded msgspec Struct.

Viewers such as Foxglove read the MCAP schema to offer field paths in plot panels; they
cope best with a self-contained schema, so nested Structs are inlined instead of using
``$defs``/``$ref`` as ``msgspec.json.schema`` would.

Foxglove's JSON-Schema loader (``parseJsonSchema`` of its MCAP support) gives every field
one ``type`` and reads ``properties`` of every object: it rejects unions (``anyOf``) and
objects without ``properties``. So ``T | None`` is written as an optional (not required)
``T``, a dict as an object with empty ``properties`` (its entries in
``additionalProperties``, which the loader ignores), and any other union is refused.
Non-finite floats are written as numbers too (``recorder.finite_json``).
"""

from __future__ import annotations

import inspect
from typing import Any

import msgspec
import msgspec.inspect as mi

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"


def json_schema(struct_type: type[msgspec.Struct], title: str | None = None) -> dict[str, Any]:
    """The inlined JSON schema of ``struct_type``; ``title`` defaults to its schema name."""
    schema = _convert(mi.type_info(struct_type))
    schema["title"] = title or getattr(struct_type, "schema_name", "") or struct_type.__name__
    doc = inspect.getdoc(struct_type)
    if doc:
        schema["description"] = doc.split("\n\n")[0].replace("\n", " ")
    return schema


def schema_bytes(struct_type: type[msgspec.Struct]) -> bytes:
    """The schema as the bytes stored in the MCAP Schema record."""
    return msgspec.json.encode(json_schema(struct_type))


def _convert(t: mi.Type) -> dict[str, Any]:
    if isinstance(t, mi.FloatType):
        return {"type": "number"}
    if isinstance(t, mi.IntType):
        return {"type": "integer"}
    if isinstance(t, mi.BoolType):
        return {"type": "boolean"}
    if isinstance(t, mi.StrType):
        return {"type": "string"}
    if isinstance(t, mi.NoneType):
        return {"type": "null"}
    if isinstance(t, (mi.ListType, mi.VarTupleType)):
        return {"type": "array", "items": _convert(t.item_type)}
    if isinstance(t, mi.DictType):
        return {"type": "object", "properties": {},
                "additionalProperties": _convert_value(t.value_type)}
    if isinstance(t, mi.UnionType):
        return _convert(_optional_of(t))
    if isinstance(t, mi.StructType):
        return {
            "type": "object",
            "properties": {f.encode_name: _convert(f.type) for f in t.fields},
            "required": [f.encode_name for f in t.fields
                         if f.required and not isinstance(f.type, mi.UnionType)],
        }
    raise TypeError(f"no JSON schema mapping for {t!r}")


def _optional_of(t: mi.UnionType) -> mi.Type:
    """The ``T`` of ``T | None``; other unions have no Foxglove representation."""
    rest = [u for u in t.types if not isinstance(u, mi.NoneType)]
    if len(rest) != 1 or len(rest) == len(t.types):
        raise TypeError(f"unions other than T | None cannot be recorded: {t!r}")
    return rest[0]


def _convert_value(t: mi.Type) -> dict[str, Any]:
    """Schema of a dict's values: a union of scalar and array is allowed here, where the
    viewer's loader does not look (it reads ``properties`` only)."""
    if isinstance(t, mi.UnionType):
        return {"anyOf": [_convert(u) for u in t.types]}
    return _convert(t)
