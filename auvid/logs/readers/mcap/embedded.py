"""What an MCAP file embeds besides its messages: the log config, and the message schemas.

A metadata record named ``auvid`` may carry the log config as JSON under the key
``config``; auvid's writers add its SHA-256 under ``config_sha256``, and a config that does
not match it is refused (records written by other tools, without a checksum, are read as
they are). A channel's ``ros2msg`` schema declares its fields' types, which inspection
lists (``float64``, ``int32``) where the decoded value alone would say ``float``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from auvid.errors import LogError
from auvid.logs.listing import ros2_field_types
from auvid.logs.readers.mcap.scan import McapScan

__all__ = [
    "METADATA_NAME",
    "CHECKSUM_KEY",
    "config_checksum",
    "embedded_config",
    "try_embedded_config",
    "schema_types",
]

METADATA_NAME = "auvid"
CHECKSUM_KEY = "config_sha256"


def config_checksum(config_json: str) -> str:
    """The SHA-256 of the embedded config's JSON text, as auvid's writers record it."""
    return hashlib.sha256(config_json.encode("utf-8")).hexdigest()


def embedded_config(
    metadata: dict[str, dict[str, str]], path: Path | str = "the log"
) -> dict[str, Any] | None:
    """The config in the ``auvid`` metadata record, checked against its checksum when it
    has one; None when there is no such record."""
    md = metadata.get(METADATA_NAME)
    if md is None or "config" not in md:
        return None
    text = md["config"]
    expected = md.get(CHECKSUM_KEY)
    if expected is not None and expected != config_checksum(text):
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config does not match its "
            f"checksum ({CHECKSUM_KEY}): it was changed or damaged after it was written; pass "
            "--config with the log's config instead"
        )
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record holds invalid JSON ({e})"
        ) from None
    except RecursionError:
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config is nested too deeply to be "
            "a config"
        ) from None
    if not isinstance(data, dict):
        raise LogError(
            f"{path}: the '{METADATA_NAME}' metadata record's config is not a JSON object of "
            "tables; pass --config"
        )
    return data


def try_embedded_config(
    metadata: dict[str, dict[str, str]], path: Path, required: bool
) -> dict[str, Any] | None:
    """The embedded config; a damaged one is an error only when it is ``required`` (no
    --config replaces it), else None."""
    try:
        return embedded_config(metadata, path)
    except LogError:
        if required:
            raise
        return None


def schema_types(
    scan: McapScan, channel: Any
) -> tuple[dict[str, dict[str, str]] | None, str | None]:
    """The declared field types of ``channel``'s ``ros2msg`` schema, by message type, and
    the type of its messages; (None, None) without such a schema (types then come from the
    decoded values), or when its text cannot be parsed."""
    schema = scan.schemas.get(channel.schema_id)
    if schema is None or schema.encoding != "ros2msg":
        return None, None
    try:
        return ros2_field_types(schema.name, schema.data.decode("utf-8", "replace")), schema.name
    except Exception:  # an odd schema text: types from the values instead
        return None, schema.name
