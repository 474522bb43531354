"""Message decoding by channel encoding: ``cdr`` (ROS 2, with the channel's ``ros2msg``
schema, by mcap-ros2-support), ``json``, and ``protobuf`` (mcap-protobuf-support, when
installed). A topic's messages are decoded once per read, however many signals share it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from auvid.errors import LogError
from auvid.logs.readers.mcap.scan import McapScan

__all__ = ["decoder", "decoded", "decode_one", "short"]


def decoder(scan: McapScan, channel: Any, where: str) -> Callable[[bytes], Any]:
    """The function that decodes a message of ``channel`` from its bytes; a LogError naming
    the topic when its encoding or schema cannot be decoded."""
    enc = channel.message_encoding
    if enc == "json":
        return lambda data: json.loads(data)
    schema = scan.schemas.get(channel.schema_id)
    if enc == "cdr":
        from mcap_ros2.decoder import DecoderFactory

        try:
            dec = DecoderFactory().decoder_for(enc, schema)
        except Exception as e:  # the ROS 2 message parser rejects the schema text
            raise LogError(
                f"{where}: topic {channel.topic!r}: its ros2msg schema "
                f"{getattr(schema, 'name', '?')!r} cannot be parsed ({short(e)})"
            ) from None
        if dec is None:
            raise LogError(f"{where}: topic {channel.topic!r} has no ros2msg schema to decode it")
        return dec
    if enc == "protobuf":
        try:
            from mcap_protobuf.decoder import DecoderFactory as PbFactory
        except ImportError:
            raise LogError(
                f"{where}: topic {channel.topic!r} is protobuf; install mcap-protobuf-support"
            ) from None
        try:
            pb = PbFactory().decoder_for(enc, schema)
        except Exception as e:  # a corrupt FileDescriptorSet
            raise LogError(
                f"{where}: topic {channel.topic!r}: its protobuf schema cannot be read ({short(e)})"
            ) from None
        if pb is None:
            raise LogError(f"{where}: cannot decode protobuf topic {channel.topic!r}")
        return pb
    raise LogError(
        f"{where}: topic {channel.topic!r} uses message encoding {enc!r}; auvid reads cdr "
        "(ROS 2), json and protobuf"
    )


def short(e: BaseException) -> str:
    """A decoder's exception as a few words for a one-line error."""
    text = " ".join(str(e).split()) or type(e).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def decoded(scan: McapScan, topic: str, where: str, cache: dict[str, list[Any]]) -> list[Any]:
    """Every message of ``topic`` decoded, once per read even when several signals share it."""
    if topic not in cache:
        decoders: dict[int, Callable[[bytes], Any]] = {}
        out = []
        for i, m in enumerate(scan.messages.get(topic, [])):
            if m.channel_id not in decoders:  # a topic may be recorded on several channels
                decoders[m.channel_id] = decoder(scan, scan.channels[m.channel_id], where)
            out.append(decode_one(decoders[m.channel_id], m.data, where, topic, i))
        cache[topic] = out
    return cache[topic]


def decode_one(decode: Callable[[bytes], Any], data: bytes, where: str, topic: str, i: int) -> Any:
    """Message ``i`` of ``topic`` decoded; a LogError naming it when its bytes are bad."""
    try:
        return decode(data)
    except Exception as e:  # each decoder raises its own types for bad bytes
        raise LogError(
            f"{where}: topic {topic!r} message {i} cannot be decoded ({short(e)})"
        ) from None
