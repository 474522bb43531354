"""Which fields of a report its JSON Schema leaves without a description."""

from __future__ import annotations

from typing import Any


def _deref(root: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    """``node`` with its $ref, oneOf/anyOf/allOf branches and if/then/else merged in: the
    union of what any branch says (descriptions, properties)."""
    out = dict(node)
    seen = 0
    while "$ref" in out and seen < 20:
        ref = out.pop("$ref")
        target = root
        for part in ref.removeprefix("#/").split("/"):
            target = target[part]
        out = {**target, **out}
        seen += 1
    for key in ("oneOf", "anyOf", "allOf"):
        for b in out.pop(key, []):
            b = _deref(root, b)
            out.setdefault("description", b.get("description"))
            if out.get("description") is None:
                out.pop("description")
            out["properties"] = {**b.get("properties", {}), **out.get("properties", {})}
            if isinstance(b.get("additionalProperties"), dict):
                out.setdefault("additionalProperties", b["additionalProperties"])
            if "items" in b:
                out.setdefault("items", b["items"])
    for key in ("then", "else"):
        b = out.pop(key, None)
        if isinstance(b, dict):
            b = _deref(root, b)
            out["properties"] = {**b.get("properties", {}), **out.get("properties", {})}
    out.pop("if", None)
    return out


def undocumented(schema: dict[str, Any], data: Any) -> list[str]:
    """Paths in ``data`` (a report) whose field has no description in ``schema``. A field
    described without ``properties`` of its own covers what is inside it (a free-form table
    such as the log config, documented elsewhere)."""
    missing: list[str] = []

    def walk(node: dict[str, Any], value: Any, path: str, named: bool) -> None:
        node = _deref(schema, node)
        has = bool(node.get("description"))
        if named and not has:
            missing.append(path)
        props = node.get("properties", {})
        addl = node.get("additionalProperties")
        if isinstance(value, dict):
            if has and not props and not isinstance(addl, dict):
                return  # described as a whole
            for k, v in value.items():
                if k in props:
                    walk(props[k], v, f"{path}.{k}", True)
                elif isinstance(addl, dict):
                    walk(addl, v, f"{path}.{k}", False)
                else:
                    missing.append(f"{path}.{k} (not in the schema)")
        elif isinstance(value, list):
            items = node.get("items")
            if isinstance(items, dict):
                for i, v in enumerate(value[:3]):
                    walk(items, v, f"{path}[{i}]", False)

    walk(schema, data, "", False)
    return sorted(set(missing))
