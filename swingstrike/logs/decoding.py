"""Decoding a log's messages from the schemas stored in the file itself.
"""

from __future__ import annotations

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from google.protobuf.message import Message as ProtoMessage
from mcap.records import Schema


class SchemaError(ValueError):
    """A schema stored in a log that does not yield a message class."""


# -- decoding from the schemas inside the file ---------------------------------------------------

def message_class_from_fds(fds_bytes: bytes, name: str) -> type[ProtoMessage]:
    """A protobuf class for ``name`` built only from a serialized FileDescriptorSet.

    Each call builds its own descriptor pool, so two schemas holding different versions
    of the same .proto file never clash.
    """
    try:
        fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    except DecodeError as exc:
        raise SchemaError(f"schema {name!r}: not a FileDescriptorSet ({exc})") from None
    pool = descriptor_pool.DescriptorPool()
    pending = {fd.name: fd for fd in fds.file}
    added: set[str] = set()

    def add(fd: descriptor_pb2.FileDescriptorProto, stack: tuple[str, ...]) -> None:
        if fd.name in added:
            return
        if fd.name in stack:
            raise SchemaError(f"schema {name!r}: import cycle through {fd.name}")
        for dep in fd.dependency:
            if dep in pending:
                add(pending[dep], (*stack, fd.name))
            elif dep not in added:
                raise SchemaError(f"schema {name!r}: {fd.name} imports {dep}, "
                                  "which the stored descriptor set lacks")
        try:
            pool.Add(fd)
        except (TypeError, ValueError) as exc:
            raise SchemaError(f"schema {name!r}: invalid file {fd.name}: {exc}") from None
        added.add(fd.name)

    for fd in fds.file:
        add(fd, ())
    try:
        desc = pool.FindMessageTypeByName(name)
    except KeyError:
        raise SchemaError(f"schema {name!r}: no such message in its descriptor set") from None
    return message_factory.GetMessageClass(desc)


class SchemaDecoder:
    """Decodes protobuf messages with classes built from the log's own schemas (no swingstrike.msgs)."""

    def __init__(self) -> None:
        self._classes: dict[tuple[int, bytes], type[ProtoMessage] | SchemaError] = {}

    def message_class(self, schema: Schema) -> type[ProtoMessage]:
        """The class for one MCAP schema record; raises SchemaError."""
        if schema.encoding != "protobuf":
            raise SchemaError(f"schema {schema.name!r}: encoding {schema.encoding!r} "
                              "is not protobuf")
        key = (schema.id, schema.data)
        cls = self._classes.get(key)
        if cls is None:
            try:
                cls = message_class_from_fds(schema.data, schema.name)
            except SchemaError as exc:
                cls = exc
            self._classes[key] = cls
        if isinstance(cls, SchemaError):
            raise cls
        return cls

    def decode(self, schema: Schema, data: bytes) -> ProtoMessage:
        """Parse one message; raises SchemaError or google.protobuf DecodeError."""
        msg = self.message_class(schema)()
        msg.ParseFromString(data)
        return msg


