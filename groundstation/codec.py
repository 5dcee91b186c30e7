"""The one wire codec: a message as a single msgpack frame ``[version, type name, fields]``.

``fields`` is a map from field name to value (vectors as arrays). Decoding checks the version,
the type name, that the fields are exactly the type's fields, and then builds the message, so
every validation of :mod:`groundstation.messages` applies to what arrives. Anything wrong
raises :class:`DecodeError` and nothing else, so a bus consumer can count and drop it.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import TypeVar

import msgpack

from groundstation.messages import MESSAGE_TYPES, Message, MessageError

CODEC_VERSION = 1

M = TypeVar("M", bound=Message)


class DecodeError(ValueError):
    """Bytes that are not a valid frame of this codec version."""


@functools.cache
def _field_names(cls: type[Message]) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def encode(msg: Message) -> bytes:
    """One msgpack frame holding ``msg``; raises TypeError for a non-message."""
    cls = type(msg)
    if MESSAGE_TYPES.get(cls.__name__) is not cls:
        raise TypeError(f"not a registered message type: {cls.__name__}")
    fields = {name: getattr(msg, name) for name in _field_names(cls)}
    return msgpack.packb((CODEC_VERSION, cls.__name__, fields), use_bin_type=True)


def decode(data: bytes, expect: type[M] = Message) -> M:
    """The message in one frame; a frame of a type other than ``expect`` is an error too."""
    try:
        frame = msgpack.unpackb(data, raw=False, use_list=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise DecodeError(f"not a msgpack frame ({exc})") from None
    if type(frame) is not tuple or len(frame) != 3:
        raise DecodeError("frame must be [version, type, fields]")
    version, type_name, fields = frame
    if version != CODEC_VERSION or type(version) is not int:
        raise DecodeError(f"codec version {version!r}; this build reads {CODEC_VERSION}")
    cls = MESSAGE_TYPES.get(type_name) if type(type_name) is str else None
    if cls is None:
        raise DecodeError(f"unknown message type {type_name!r}")
    if not issubclass(cls, expect):
        raise DecodeError(f"expected {expect.__name__}, got {type_name}")
    if type(fields) is not dict:
        raise DecodeError(f"{type_name}: fields must be a map")
    names = _field_names(cls)
    if len(fields) != len(names) or not all(name in fields for name in names):
        missing = sorted(set(names) - set(fields))
        extra = sorted(str(k) for k in set(fields) - set(names))
        raise DecodeError(f"{type_name}: missing fields {missing}, unknown fields {extra}")
    try:
        return cls(**fields)
    except (MessageError, TypeError, ValueError) as exc:
        raise DecodeError(str(exc)) from None
