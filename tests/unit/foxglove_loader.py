"""The rules of Foxglove Studio's JSON-Schema loader, in Python, for tests.

Foxglove's (and its open-source continuation Lichtblick's) MCAP support turns a channel's
``jsonschema`` into message definitions with ``parseJsonSchema``; a schema it cannot
convert makes the player skip the channel. Its documented behaviour, which this module
checks:

- an object schema must have ``"type": "object"`` and a ``properties`` object (it lists
  them; without one: "Cannot convert undefined or null to object");
- every property has one ``type`` out of boolean, string, number, integer, object, array
  (no unions: ``anyOf``, ``type`` lists or a missing ``type`` are "Unsupported type");
  ``oneOf`` is accepted only as an enum of numeric ``const`` alternatives;
- a string may only have ``contentEncoding`` base64;
- an array has ``items`` with one such type (objects in it follow the object rules; string
  items without ``contentEncoding``; no arrays of arrays);
- ``additionalProperties``, ``required`` and the like are not read.
"""

from __future__ import annotations

from typing import Any

SCALARS = ("boolean", "string", "number", "integer")


class UnsupportedSchemaError(ValueError):
    """The loader would reject the schema (and skip the channel)."""


def parse_json_schema(schema: dict[str, Any], name: str = "") -> dict[str, str]:
    """The flattened field types (``a.b`` -> type) the loader would offer, or raise
    ``UnsupportedSchemaError`` with the loader's message."""
    fields: dict[str, str] = {}
    _object(schema, name, [], fields)
    return fields


def _object(schema: dict[str, Any], type_name: str, path: list[str],
            fields: dict[str, str]) -> None:
    if schema.get("type") != "object":
        raise UnsupportedSchemaError(f'Expected "type": "object" for schema {type_name}')
    props = schema.get("properties")
    if not isinstance(props, dict):
        raise UnsupportedSchemaError(
            f"Cannot convert undefined or null to object ({'.'.join(path) or type_name})")
    for field_name, field in props.items():
        key = [*path, field_name]
        dotted = ".".join(key)
        if "oneOf" in field:
            if all(isinstance(a, dict) and isinstance(a.get("const"), (int, float))
                   for a in field["oneOf"]):
                fields[dotted] = "uint32"
                continue
            raise UnsupportedSchemaError(
                f"Unsupported type for {dotted}: oneOf alternatives must have number values")
        kind = field.get("type")
        if kind in SCALARS:
            encoding = field.get("contentEncoding")
            if kind == "string" and encoding not in (None, "base64"):
                raise UnsupportedSchemaError(f"Unsupported contentEncoding {encoding} for {dotted}")
            fields[dotted] = kind
        elif kind == "object":
            _object(field, f"{type_name}.{field_name}", key, fields)
        elif kind == "array":
            items = field.get("items")
            item_kind = items.get("type") if isinstance(items, dict) else None
            if item_kind in SCALARS:
                if item_kind == "string" and items.get("contentEncoding") is not None:
                    raise UnsupportedSchemaError(
                        f"Unsupported contentEncoding for array item {dotted}")
                fields[dotted] = f"{item_kind}[]"
            elif item_kind == "object":
                assert isinstance(items, dict)
                _object(items, f"{type_name}.{field_name}", [*key, "[]"], fields)
            else:
                raise UnsupportedSchemaError(
                    f"Unsupported type {_js(item_kind)} for array {dotted}")
        else:
            raise UnsupportedSchemaError(f"Unsupported type {_js(kind)} for {dotted}")


def _js(value: Any) -> str:
    """How JavaScript would print the offending type (undefined, a,b for lists)."""
    if value is None:
        return "undefined"
    if isinstance(value, list):
        return ",".join(map(str, value))
    return str(value)
