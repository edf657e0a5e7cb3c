"""zenoh sessions and typed publication: every sample carries its encoding and schema name."""

from __future__ import annotations

import json
import struct
import time
from typing import Generic, TypeVar

import zenoh
from google.protobuf.message import DecodeError, Message

from swingstrike.msgs import UnknownSchema, message_class
from swingstrike.runtime.config import BusConfig

M = TypeVar("M", bound=Message)

_TIME = struct.Struct("<q")


class MalformedMessage(ValueError):
    """A sample that is not the message its key promises; the reason says how."""


def zenoh_config(bus: BusConfig, *, hub: bool = False) -> zenoh.Config:
    """A peer-mode config on loopback: the hub listens on ``bus.hub``, others connect to it."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    if hub:
        conf.insert_json5("listen/endpoints", json.dumps([bus.hub]))
    else:
        conf.insert_json5("listen/endpoints", json.dumps([bus.listen]))
        conf.insert_json5("connect/endpoints", json.dumps([bus.hub]))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(bus.multicast_scouting))
    conf.insert_json5("transport/shared_memory/enabled", json.dumps(bus.shared_memory))
    return conf


def open_session(bus: BusConfig, *, hub: bool = False) -> zenoh.Session:
    """Open a zenoh session with the project's settings (see :func:`zenoh_config`)."""
    return zenoh.open(zenoh_config(bus, hub=hub))


def encoding_of(cls: type[Message]) -> zenoh.Encoding:
    """``application/protobuf;<full message name>``: what every sample declares."""
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(cls.DESCRIPTOR.full_name)


def schema_of(sample: zenoh.Sample) -> str:
    """The schema name a sample declares, or '' when it declares none."""
    enc = str(sample.encoding)
    head, sep, schema = enc.partition(";")
    if head != "application/protobuf" or not sep:
        return ""
    return schema


def data_time_ns(sample: zenoh.Sample) -> int | None:
    """The data's own time (exposure, measurement) carried in the sample's attachment."""
    att = sample.attachment
    if att is None:
        return None
    raw = att.to_bytes()
    if len(raw) != _TIME.size:
        return None
    return _TIME.unpack(raw)[0]


def decode(sample: zenoh.Sample, cls: type[M]) -> M:
    """Parse a sample as ``cls``; raises MalformedMessage with the reason."""
    schema = schema_of(sample)
    want = cls.DESCRIPTOR.full_name
    if schema != want:
        raise MalformedMessage(f"{sample.key_expr}: encoding {str(sample.encoding)!r}, "
                               f"expected application/protobuf;{want}")
    msg = cls()
    try:
        msg.ParseFromString(sample.payload.to_bytes())
    except DecodeError as exc:
        raise MalformedMessage(f"{sample.key_expr}: payload is not a valid {want}: {exc}") from None
    return msg


def decode_any(sample: zenoh.Sample) -> Message:
    """Parse a sample with whatever registered type its encoding names."""
    schema = schema_of(sample)
    if not schema:
        raise MalformedMessage(f"{sample.key_expr}: no protobuf schema in encoding "
                               f"{str(sample.encoding)!r}")
    try:
        cls = message_class(schema)
    except UnknownSchema as exc:
        raise MalformedMessage(f"{sample.key_expr}: {exc}") from None
    return decode(sample, cls)


class TypedPublisher(Generic[M]):
    """Publishes one message type on one key, optionally through shared memory.

    Large payloads (frames) go through a zenoh shared-memory provider when the bus has
    shared memory on; allocation uses ``BlockOn(GarbageCollect())`` so it never blocks
    forever once buffers are in flight (ARCHITECTURE.md).
    """

    def __init__(self, session: zenoh.Session, key: str, cls: type[M], *,
                 shm_pool_bytes: int = 0, priority: zenoh.Priority | None = None,
                 express: bool = False, drop_when_congested: bool = False) -> None:
        self.key = key
        self.cls = cls
        self.encoding = encoding_of(cls)
        cc = zenoh.CongestionControl.DROP if drop_when_congested else zenoh.CongestionControl.BLOCK
        self.drop_when_congested = drop_when_congested
        self._pub = session.declare_publisher(key, encoding=self.encoding, priority=priority,
                                              express=express, congestion_control=cc)
        self._shm: zenoh.shm.ShmProvider | None = None
        if shm_pool_bytes > 0:
            self._shm = zenoh.shm.ShmProvider.default_backend(shm_pool_bytes)
            # A publisher that may drop never waits for a buffer either: while slow
            # subscribers hold the whole pool, its samples are dropped and counted.
            self._policy = (zenoh.shm.GarbageCollect() if drop_when_congested
                            else zenoh.shm.BlockOn(zenoh.shm.GarbageCollect()))
        self.sent = 0
        self.bytes_sent = 0
        self.dropped = 0              # samples not sent: no shared-memory buffer was free

    def put(self, msg: M, data_time_ns: int | None = None) -> None:
        """Serialise and publish; ``data_time_ns`` rides in the attachment for the recorder."""
        payload = msg.SerializeToString()
        self.put_bytes(payload, data_time_ns)

    def put_bytes(self, payload: bytes, data_time_ns: int | None = None) -> None:
        """Publish an already serialised ``cls`` message."""
        att = _TIME.pack(data_time_ns if data_time_ns is not None else time.monotonic_ns())
        if self._shm is not None and len(payload) > 4096:
            try:
                buf = self._shm.alloc(len(payload), self._policy)
            except zenoh.ZError:
                if not self.drop_when_congested:
                    raise
                self.dropped += 1
                return
            buf[:] = payload
            self._pub.put(buf, attachment=att)
        else:
            self._pub.put(payload, attachment=att)
        self.sent += 1
        self.bytes_sent += len(payload)

    def undeclare(self) -> None:
        self._pub.undeclare()
        self._shm = None
