"""Opening ROS 1 bags and rosbag2 recordings through rosbags' AnyReader, with errors a user can act on.

rosbags raises its own exception types with terse messages (or a bare FileNotFoundError listing
PosixPath reprs); a user who typed a wrong topic needs to see which topics the bag *does* have.
Everything here turns those into :class:`~objcomp_replay.errors.BagError` with that listing.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
from rosbags.highlevel import AnyReader

from objcomp_replay.bags.messages import header_stamp_ns
from objcomp_replay.bags.recovery import McapBagReader, Ros1ChunkReader
from objcomp_replay.errors import BagError


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: its name, message type (ROS 2 spelling) and message count."""

    name: str
    msgtype: str
    count: int


def bag_kind(path: Path) -> str:
    """'ros1' for a ``.bag`` file, 'ros2' for a rosbag2 folder or a bare ``.mcap``/``.db3`` file."""
    return "ros1" if path.suffix == ".bag" else "ros2"


#: how each format's files begin: a ROS 1 bag, MCAP (rosbag2's default storage), SQLite (.db3)
BAG_MAGICS = {"a ROS 1 bag": b"#ROSBAG V2.0\n", "MCAP": b"\x89MCAP0\r\n",
              "SQLite": b"SQLite format 3\x00"}


def not_a_bag_reason(path: Path) -> str:
    """Why ``path`` cannot be any recording this reader opens ("" when it may be one).

    Checked from the first bytes (a file) or the entries (a folder) before rosbags is asked,
    whose errors for such input name a text encoding or a missing metadata file instead.
    A file that starts like a bag but is cut or damaged is left to the readers and the recovery.
    """
    if path.is_dir():
        entries = [p.name for p in path.iterdir()]
        if not entries:
            return (f"{path} is an empty folder, not a rosbag2 recording (which holds "
                    "metadata.yaml and its .mcap or .db3 files)")
        storage = [n for n in entries if n.endswith((".mcap", ".db3"))]
        if "metadata.yaml" not in entries and not storage:
            return (f"{path} is a folder without metadata.yaml or .mcap/.db3 files, not a "
                    "rosbag2 recording")
        return ""
    if not path.is_file():
        return ""
    with open(path, "rb") as f:
        head = f.read(16)
    if not head:
        return f"{path} is an empty file, not a ROS bag"
    if any(head.startswith(m) for m in BAG_MAGICS.values()):
        return ""
    return (f"{path} is not a ROS bag: its first bytes are those of no ROS 1 bag, MCAP or "
            "SQLite (.db3) file")


class BagSource:
    """An open recording: topic listing, per-topic time stamps and message streams.

    Use as a context manager. Messages are read twice by the importer (stamps first, then the
    chosen messages) so a long bag never has to be held in memory. A ROS 1 bag that rosbags
    cannot open (cut off by a crash, index damaged) is read chunk by chunk instead, a rosbag2
    recording with MCAP storage by the recovery scan (bags/recovery.py), unless ``recover`` is off;
    ``damage`` then says what was lost.
    """

    def __init__(self, path: Path | str, *, recover: bool = True) -> None:
        self.path = Path(path)
        self.recover = recover  # read a damaged ROS 1 bag's chunks without its index
        if not self.path.exists():
            raise FileNotFoundError(f"bag not found: {self.path}")
        self._reader: AnyReader | Ros1ChunkReader | McapBagReader | None = None
        self.damage: list[str] = []  # what could not be read of a damaged bag (empty: whole)

    def __enter__(self) -> "BagSource":
        not_a_bag = not_a_bag_reason(self.path)
        if not_a_bag:  # before rosbags' errors about encodings and metadata files
            raise BagError(not_a_bag)
        try:
            self._reader = AnyReader([self.path])
            self._reader.open()
        except BagError:
            raise
        except Exception as exc:  # rosbags raises several unrelated types for unreadable input
            self._reader = None
            if self.recover and self._recover():
                return self
            fix = "rosbag reindex" if self.kind == "ros1" else "ros2 bag reindex"
            raise BagError(f"cannot read {self.path} as a ROS 1 bag or rosbag2 recording: "
                           f"{type(exc).__name__}: {exc} (a recording cut off mid-write can be "
                           f"repaired with `{fix}`)") from None
        return self

    def _recover(self) -> bool:
        """Fall back to a recovery reader (a cut-off or damaged bag); True when it found any
        message."""
        reader = Ros1ChunkReader(self.path) if self.kind == "ros1" else McapBagReader(self.path)
        try:
            reader.open()
        except Exception:  # noqa: BLE001 - not a bag at all: the caller reports rosbags' error
            return False
        if not any(c.msgcount for c in reader.connections):
            return False
        if self._reader is not None:
            self._reader.close()
        self._reader = reader
        self.damage = list(reader.damage)
        return True

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    @property
    def reader(self) -> AnyReader | Ros1ChunkReader | McapBagReader:
        if self._reader is None:
            raise BagError("bag is not open")
        return self._reader

    @property
    def kind(self) -> str:
        return bag_kind(self.path)

    def topics(self) -> dict[str, TopicInfo]:
        """Every topic of the bag (connections of one topic merged)."""
        out: dict[str, TopicInfo] = {}
        for c in self.reader.connections:
            prev = out.get(c.topic)
            out[c.topic] = TopicInfo(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0))
        return dict(sorted(out.items()))

    def listing(self) -> str:
        """'topic (type, n msgs); ...' for error messages."""
        return "; ".join(f"{t.name} ({t.msgtype}, {t.count} msgs)" for t in self.topics().values())

    def require(self, topic: str, msgtypes: Sequence[str], role: str) -> TopicInfo:
        """The topic, checked to exist with one of ``msgtypes``; else a BagError listing the bag."""
        topics = self.topics()
        if topic not in topics:
            raise BagError(f"{role} topic {topic!r} is not in {self.path.name}; the bag has: "
                           f"{self.listing() or 'no topics'}")
        info = topics[topic]
        if info.msgtype not in msgtypes:
            raise BagError(f"{role} topic {topic!r} has type {info.msgtype}, expected "
                           f"{' or '.join(msgtypes)}; the bag has: {self.listing()}")
        if info.count == 0:
            raise BagError(f"{role} topic {topic!r} has no messages in {self.path.name}")
        return info

    def _connections(self, topics: Sequence[str]) -> list:
        return [c for c in self.reader.connections if c.topic in set(topics)]

    def _decode(self, conn: object, raw: bytes) -> object:
        try:
            return self.reader.deserialize(raw, conn.msgtype)
        except Exception as exc:
            raise BagError(f"a {conn.msgtype} message on {conn.topic} cannot be decoded "
                           f"(corrupt bag?): {exc}") from None

    def messages(self, topics: Sequence[str]) -> Iterator[tuple[str, int, int, object]]:
        """(topic, index within that topic, log time ns, decoded message) in log-time order."""
        counters = {t: 0 for t in topics}
        try:
            for conn, log_ns, raw in self.reader.messages(connections=self._connections(topics)):
                idx = counters[conn.topic]
                counters[conn.topic] = idx + 1
                yield conn.topic, idx, int(log_ns), self._decode(conn, raw)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"reading {self.path.name} failed (truncated or corrupt?): "
                           f"{type(exc).__name__}: {exc}") from None

    def stamps(self, topics: Sequence[str]) -> dict[str, np.ndarray]:
        """Per topic, the int64 nanosecond time stamp of every message, in bag order.

        The header stamp (sensor time) is what pairs colour with depth; a topic whose headers are
        all zero (some drivers never fill them) falls back to the time the message was logged.
        This is the first full pass over the bag: when a chunk turns out to be unreadable here
        (rosbags opened the bag from its intact index), the recovery reader takes over for this
        and every later pass, so the frames in the intact chunks are still imported.
        """
        try:
            header, logged = self._stamp_lists(topics)
        except BagError:
            if not self.recover or not isinstance(self._reader, AnyReader) or not self._recover():
                raise
            header, logged = self._stamp_lists(topics)
        out = {}
        for t in topics:
            h = np.asarray(header[t], dtype=np.int64)
            out[t] = h if h.size and np.any(h != 0) else np.asarray(logged[t], dtype=np.int64)
        return out

    def _stamp_lists(self, topics: Sequence[str]) -> tuple[dict[str, list[int]],
                                                           dict[str, list[int]]]:
        header: dict[str, list[int]] = {t: [] for t in topics}
        logged: dict[str, list[int]] = {t: [] for t in topics}
        for topic, _, log_ns, msg in self.messages(topics):
            header[topic].append(header_stamp_ns(msg))
            logged[topic].append(log_ns)
        return header, logged
