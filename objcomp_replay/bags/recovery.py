"""Read a damaged bag like a recovery tool: every whole message, and a list of what was lost.

Two readers with the part of rosbags' ``AnyReader`` interface that
:class:`objcomp_replay.bags.reader.BagSource` uses (``connections``, ``messages``,
``deserialize``); messages are decoded by a typestore built from the definitions embedded in the
bag, as ``AnyReader`` does. Both hold the whole messages in memory: they are the fallback for a
damaged recording, not the everyday reader.

**ROS 1** (:class:`Ros1ChunkReader`), chunk by chunk without the index, like ``rosbag reindex``.
A ROS 1 bag (format 2.0) keeps its connection and chunk index at the end of the file; a recording
cut off by a crash has none, and rosbags' reader refuses it. The data before the index is a plain
sequence of records, though: ``header_len u32, header, data_len u32, data``, the header a list of
``len u32, "name=value"`` fields whose ``op`` says the kind. Chunks (op 0x05) hold connection
(0x07) and message (0x02) records, compressed as named by their ``compression`` field (none, bz2,
lz4). This reader walks those records from the start, keeps every message that is whole (also
from a chunk cut in half: its compressed prefix is decompressed as a stream) and lists what it
could not read in ``damage``.

**rosbag2 with MCAP storage** (:class:`McapBagReader`): the bag's ``.mcap`` file walked by the
episode reader's recovery scan (objcomp_replay/mcap_scan.py), which skips a chunk failing
its CRC, reads the chunks after it and stops cleanly at a cut; rosbags' MCAP storage reader, like
the ``mcap`` library's seeking reader, refuses a file without its summary section.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag1.reader import normalize
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from rosbags.typesys.msg import normalize_msgtype

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_CHUNK, OP_CONNECTION = 0x02, 0x05, 0x07


@dataclass
class RecoveredConnection:
    """A connection (topic) found in the chunks; ``msgcount`` counts its whole messages."""

    id: int
    topic: str
    msgtype: str
    msgdef: str
    msgcount: int = 0


@dataclass
class _Message:
    time: int
    conn: int
    data: bytes


def _header(buf: bytes, at: int) -> tuple[dict[str, bytes], int] | None:
    """The header fields of the record at ``at`` and where its data length starts; None if cut."""
    if at + 4 > len(buf):
        return None
    (hlen,) = struct.unpack_from("<I", buf, at)
    end = at + 4 + hlen
    if end + 4 > len(buf):
        return None
    fields: dict[str, bytes] = {}
    pos = at + 4
    while pos < end:
        (flen,) = struct.unpack_from("<I", buf, pos)
        raw = buf[pos + 4:pos + 4 + flen]
        if pos + 4 + flen > end or b"=" not in raw:
            raise ValueError(f"malformed record header at byte {at}")
        name, value = raw.split(b"=", 1)
        fields[name.decode("ascii", "replace")] = value
        pos += 4 + flen
    return fields, end


def _records(buf: bytes) -> Iterator[tuple[dict[str, bytes], bytes, bool]]:
    """(header, data, whole) of each record; the last may be cut (``whole`` False)."""
    at = 0
    while at < len(buf):
        head = _header(buf, at)
        if head is None:
            return
        fields, dat = head
        (dlen,) = struct.unpack_from("<I", buf, dat)
        data = buf[dat + 4:dat + 4 + dlen]
        whole = dat + 4 + dlen <= len(buf)
        yield fields, data, whole
        if not whole:
            return
        at = dat + 4 + dlen


def _decompress(kind: bytes, data: bytes, whole: bool) -> bytes:
    """A chunk's records; for a cut chunk as much as the compressed prefix gives."""
    if kind == b"none":
        return data
    if kind == b"bz2":
        return bz2.decompress(data) if whole else bz2.BZ2Decompressor().decompress(data)
    if kind == b"lz4":
        import lz4.frame

        if whole:
            return lz4.frame.decompress(data)
        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    raise ValueError(f"unknown chunk compression {kind!r}")


@dataclass
class _RecoveredBag:
    """What both readers found: connections, whole messages (sorted by log time), damage."""

    path: Path
    connections: list[RecoveredConnection] = field(default_factory=list)
    damage: list[str] = field(default_factory=list)
    _messages: list[_Message] = field(default_factory=list)
    _typestore: Typestore | None = None

    def _finish(self, conns: dict[int, RecoveredConnection]) -> None:
        self.connections = sorted(conns.values(), key=lambda c: c.id)
        self._messages.sort(key=lambda m: m.time)  # stable: file order among equal times
        store = get_typestore(Stores.EMPTY)
        types: dict = {}
        for c in self.connections:
            types.update(get_types_from_msg(c.msgdef, c.msgtype))
        store.register(types)
        self._typestore = store

    cdr = False  # ROS 1 serialisation; the rosbag2 reader's messages are CDR

    def deserialize(self, raw: bytes, msgtype: str) -> object:
        assert self._typestore is not None, "open() first"
        if self.cdr:
            return self._typestore.deserialize_cdr(raw, msgtype)
        return self._typestore.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        self._messages = []

    def messages(self, connections: Collection[RecoveredConnection] = ()
                 ) -> Iterator[tuple[RecoveredConnection, int, bytes]]:
        wanted = {c.id for c in connections} if connections else {c.id for c in self.connections}
        by_id = {c.id: c for c in self.connections}
        for m in self._messages:
            if m.conn in wanted:
                yield by_id[m.conn], m.time, m.data


@dataclass
class Ros1ChunkReader(_RecoveredBag):
    """The whole messages of a ROS 1 bag found by walking its chunks (see module docstring)."""

    def open(self) -> None:
        data = Path(self.path).read_bytes()
        if not data.startswith(MAGIC):
            raise ValueError("not a ROS 1 bag (format 2.0 magic missing)")
        conns: dict[int, RecoveredConnection] = {}
        n_chunks = 0
        try:
            for fields, body, whole in _records(memoryview(data)[len(MAGIC):].tobytes()):
                op = fields.get("op", b"\x00")[0]
                if op != OP_CHUNK:
                    continue
                n_chunks += 1
                try:
                    records = _decompress(fields.get("compression", b"none"), body, whole)
                except (ValueError, RuntimeError, OSError) as exc:  # lz4/bz2 errors on bad bytes
                    self.damage.append(f"chunk {n_chunks} of the bag is corrupt ({exc}); its "
                                       "messages were skipped")
                    continue
                cut = not whole
                for inner, payload, inner_whole in _records(records):
                    if not inner_whole:
                        cut = True
                        break
                    iop = inner.get("op", b"\x00")[0]
                    if iop == OP_CONNECTION:
                        self._connection(inner, payload, conns)
                    elif iop == OP_MSG:
                        sec, nsec = struct.unpack("<II", inner["time"])
                        cid = struct.unpack("<I", inner["conn"])[0]
                        if cid in conns:
                            stamp = sec * 1_000_000_000 + nsec
                            self._messages.append(_Message(stamp, cid, payload))
                            conns[cid].msgcount += 1
                if cut:
                    self.damage.append(f"the bag is cut off inside chunk {n_chunks} (no index "
                                       f"at its end); every whole message before the cut was read")
                    break
            else:
                if not self.damage and n_chunks:
                    self.damage.append("the bag's index is missing or damaged; its "
                                       f"{n_chunks} chunk(s) were read without it")
        except (ValueError, KeyError, struct.error, RuntimeError, OSError) as exc:
            # lz4/bz2 raise RuntimeError/OSError on corrupt input
            self.damage.append(f"chunk {n_chunks} of the bag is corrupt ({exc}); the chunks "
                               "after it were not read")
        self._finish(conns)

    @staticmethod
    def _connection(fields: dict[str, bytes], payload: bytes,
                    conns: dict[int, RecoveredConnection]) -> None:
        cid = struct.unpack("<I", fields["conn"])[0]
        if cid in conns:
            return
        info: dict[str, str] = {}
        pos = 0
        while pos + 4 <= len(payload):  # the data of a connection record is a header block
            (flen,) = struct.unpack_from("<I", payload, pos)
            name, _, value = payload[pos + 4:pos + 4 + flen].partition(b"=")
            info[name.decode()] = value.decode()
            pos += 4 + flen
        topic = fields["topic"].decode()
        conns[cid] = RecoveredConnection(cid, normalize(topic),
                                         normalize_msgtype(info["type"]),
                                         info.get("message_definition", ""))


@dataclass
class McapBagReader(_RecoveredBag):
    """The intact messages of a rosbag2 recording's ``.mcap`` file (a folder or the bare file)."""

    cdr = True

    def open(self) -> None:
        from objcomp_replay.mcap_scan import MAGIC as MCAP_MAGIC
        from objcomp_replay.mcap_scan import McapScan

        path = Path(self.path)
        files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
        if len(files) != 1 or files[0].suffix != ".mcap":
            raise ValueError("not a single-file rosbag2 recording with MCAP storage")
        with open(files[0], "rb") as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise ValueError(f"{files[0].name} is not an MCAP file")
        scan = McapScan(files[0])
        conns: dict[int, RecoveredConnection] = {}
        for schema, channel, message in scan.messages():
            if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
                continue
            conn = conns.get(channel.id)
            if conn is None:
                conn = conns[channel.id] = RecoveredConnection(
                    channel.id, channel.topic, schema.name, schema.data.decode())
            conn.msgcount += 1
            self._messages.append(_Message(int(message.log_time), channel.id, message.data))
        self.damage = [f"{files[0].name}: {d.text}" for d in scan.damage]
        self._finish(conns)
