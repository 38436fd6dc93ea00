"""ROS 1 bags without their index: what a cut-off recording leaves readable.

``rosbag record`` writes a bag's index (its connection and chunk-info records,
and the header's pointer to them) only when it closes the file.  A recording cut
off by a power loss, a full disk or a killed recorder has none, and readers that
start from the index (rosbags, rosbag) refuse it.  Its chunks are all there, in
order: :class:`ScannedBag` reads the file record by record (ROS bag format 2.0:
``<header length><header><data length><data>``, each header a list of
``<length>name=value`` fields, ``op`` telling the record's kind), opens each
chunk (uncompressed, bz2 or lz4; the last one as far as it was written), and
offers every complete message the way rosbags' ``AnyReader`` does, so that
:class:`~drivable.streams.BagStream` reads it like any bag.  Messages are
deserialised with the types their own connection records define.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ScannedConnection", "ScannedBag", "MAGIC"]

MAGIC = b"#ROSBAG V2.0\n"
OP_MESSAGE, OP_BAG_HEADER, OP_CHUNK, OP_CONNECTION = 0x02, 0x03, 0x05, 0x07


@dataclass(frozen=True)
class ScannedConnection:
    """A connection as rosbags names its fields (``topic``, ``msgtype``)."""

    id: int
    topic: str
    msgtype: str
    msgdef: str
    md5sum: str


def _fields(header: bytes) -> dict[str, bytes]:
    """A record header's ``name=value`` fields."""
    out, pos = {}, 0
    while pos + 4 <= len(header):
        (n,) = struct.unpack_from("<I", header, pos)
        field = header[pos + 4 : pos + 4 + n]
        pos += 4 + n
        name, _, value = field.partition(b"=")
        out[name.decode("ascii", "replace")] = value
    return out


def _records(buf: bytes) -> Iterator[tuple[dict[str, bytes], memoryview]]:
    """The complete records of a chunk's data; stops at a cut-off one."""
    view = memoryview(buf)
    end, pos = len(view), 0
    while pos + 8 <= end:
        (hlen,) = struct.unpack_from("<I", view, pos)
        if pos + 8 + hlen > end:
            break
        header = bytes(view[pos + 4 : pos + 4 + hlen])
        (dlen,) = struct.unpack_from("<I", view, pos + 4 + hlen)
        start = pos + 8 + hlen
        if start + dlen > end:
            break
        yield _fields(header), view[start : start + dlen]
        pos = start + dlen


def _open_chunk(fields: dict[str, bytes], data: memoryview) -> bytes:
    """A chunk's records, decompressed as far as its data goes."""
    kind = fields.get("compression", b"none").decode()
    if kind == "none":
        return bytes(data)
    if kind == "bz2":
        return bz2.BZ2Decompressor().decompress(bytes(data))
    if kind == "lz4":
        import lz4.frame

        dec = lz4.frame.LZ4FrameDecompressor()
        try:
            return dec.decompress(bytes(data))
        except RuntimeError:  # a chunk cut off inside a block
            return b""
    raise ValueError(f"chunk compression {kind!r} unknown")


def _msgtype(name: str) -> str:
    """``sensor_msgs/Image`` -> ``sensor_msgs/msg/Image`` (rosbags' names)."""
    pkg, _, typ = name.partition("/")
    return name if "/msg/" in name or not typ else f"{pkg}/msg/{typ}"


class ScannedBag:
    """A ROS 1 bag read record by record (see the module's docstring), as a
    context manager with ``AnyReader``'s ``connections``, ``start_time``, ``end_time``,
    ``messages()`` and ``deserialize()``; ``complete`` tells whether the file
    ended on a whole record."""

    is2 = False

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        with self.path.open("rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise ValueError(f"{self.path}: not a ROS 1 bag (format 2.0)")
        self.connections: list[ScannedConnection] = []
        self.start_time = self.end_time = None
        self.messages_found = 0
        self._file = None
        self.complete = True
        with self:
            conns: dict[int, ScannedConnection] = {}
            for fields, data in self._all_records():
                op = fields.get("op", b"\0")[0]
                if op == OP_CONNECTION:
                    cid = struct.unpack("<I", fields["conn"])[0]
                    if cid not in conns:
                        c = _fields(bytes(data))
                        conns[cid] = ScannedConnection(cid, fields["topic"].decode(), _msgtype(c["type"].decode()),
                                                       c.get("message_definition", b"").decode(), c.get("md5sum", b"").decode())
                elif op == OP_MESSAGE:
                    self.messages_found += 1
                    t = _time(fields)
                    self.start_time = t if self.start_time is None else min(self.start_time, t)
                    self.end_time = t + 1 if self.end_time is None else max(self.end_time, t + 1)
            self.connections = list(conns.values())
        self.start_time = self.start_time or 0
        self.end_time = self.end_time or self.start_time
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.typestore = get_typestore(Stores.EMPTY)
        types: dict = {}
        for c in self.connections:
            if c.msgdef:
                types.update(get_types_from_msg(c.msgdef, c.msgtype))
        self.typestore.register(types)

    def __enter__(self) -> "ScannedBag":
        self._file = self.path.open("rb")
        return self

    def __exit__(self, *exc) -> None:
        self._file.close()

    def _file_records(self) -> Iterator[tuple[dict[str, bytes], bytes]]:
        """The file's top-level records, read in order; sets ``complete``."""
        f = self._file
        f.seek(0, 2)
        size = f.tell()
        f.seek(len(MAGIC))
        while True:
            pos = f.tell()
            head = f.read(4)
            if len(head) < 4:
                break
            (hlen,) = struct.unpack("<I", head)
            header = f.read(hlen)
            dlen_raw = f.read(4)
            if len(header) < hlen or len(dlen_raw) < 4:
                break
            (dlen,) = struct.unpack("<I", dlen_raw)
            data = f.read(dlen)
            fields = _fields(header)
            if len(data) < dlen:  # cut off: a chunk's complete records are still read
                if fields.get("op", b"\0")[0] == OP_CHUNK:
                    yield fields, data
                break
            yield fields, data
            pos = f.tell()
        if pos < size:
            self.complete = False

    def _all_records(self) -> Iterator[tuple[dict[str, bytes], memoryview]]:
        """Every complete record, chunks opened: ``(fields, data)``."""
        self.complete = True
        for fields, data in self._file_records():
            op = fields.get("op", b"\0")[0]
            if op == OP_CHUNK:
                inner = _open_chunk(fields, memoryview(data))
                size = struct.unpack("<I", fields["size"])[0] if "size" in fields else len(inner)
                if len(inner) < size:
                    self.complete = False
                yield from _records(inner)
            elif op != OP_BAG_HEADER:
                yield fields, memoryview(data)

    def messages(self, connections=None, start: int | None = None, stop: int | None = None):
        """``(connection, time_ns, raw)`` of every complete message, in file order."""
        wanted = {c.id: c for c in (connections if connections is not None else self.connections)}
        for fields, data in self._all_records():
            if fields.get("op", b"\0")[0] != OP_MESSAGE:
                continue
            conn = wanted.get(struct.unpack("<I", fields["conn"])[0])
            if conn is None:
                continue
            t = _time(fields)
            if (start is not None and t < start) or (stop is not None and t >= stop):
                continue
            yield conn, t, bytes(data)

    def deserialize(self, raw: bytes, msgtype: str):
        return self.typestore.deserialize_ros1(raw, msgtype)


def _time(fields: dict[str, bytes]) -> int:
    sec, nsec = struct.unpack("<II", fields["time"])
    return sec * 1_000_000_000 + nsec
