"""Read an episode MCAP back into the pipeline's dataclasses, robust to crashes and corruption.

The reader never trusts the file's summary section: a recording cut off by a crash has none, and a
seeking reader refuses it. Instead it streams the data section once with CRC validation
(``NonSeekingReader(validate_crcs=True)``, in file order) to learn the config, the complete steps and
where the file stops making sense, and streams it again to decode steps on demand. Steps are
delimited by their ``StepEnd`` markers, so a step cut in half is never returned.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.reader import NonSeekingReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from objcomp_replay import types as T
from objcomp_replay.errors import RecordingError, SchemaVersionError, TruncatedRecordingError
from recorders import episode_messages as em
from recorders import tagged_json
from recorders.msgs import SCHEMA_VERSION

KNOWN_SCHEMA_VERSIONS = (1, SCHEMA_VERSION)  # see recorders/msgs/__init__.py for what changed
_CONFIG_TYPE = em.TOPIC_TYPES[em.TOPIC_CONFIG]
_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class ChannelInfo:
    """One channel of the recording and how many messages the readable part holds."""

    topic: str
    schema: str
    message_count: int = 0


@dataclass
class StepSummary:
    """The headline of one step, read without decoding its images or belief."""

    step: int
    method: str
    action: str
    value: float
    stop: bool
    reward: float
    outcome: T.Outcome | None = None


@dataclass
class _Scan:
    config_msg: Any = None
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    n_steps: int = 0
    summary: dict[str, Any] | None = None
    cut_reason: str = ""


class EpisodeReader:
    """An episode recording: ``.config``, ``.steps()``, ``.summary``, ``.truncated``, ``.cut_reason``.

    Raises ``FileNotFoundError`` for a missing file, ``RecordingError`` for a file that is not an
    episode, ``SchemaVersionError`` for an unknown schema version. A damaged file (truncated, or a
    chunk failing its CRC) opens; ``steps()`` yields its complete steps and ``truncated`` /
    ``cut_reason`` say what went wrong; ``raise_if_truncated()`` turns that into an error.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"recording not found: {self.path}")
        if self.path.is_dir():
            raise RecordingError(f"{self.path} is a directory, not an episode recording")
        with open(self.path, "rb") as f:
            magic = f.read(len(_MCAP_MAGIC))
        if magic != _MCAP_MAGIC:
            raise RecordingError(f"{self.path} is not an MCAP file (it does not start with the "
                                 "MCAP magic bytes)")
        scan = self._scan()
        self._config_msg = scan.config_msg
        self.schema_version: int = int(scan.config_msg.schema_version)
        self.config: T.EpisodeConfig = em.config_from_msg(scan.config_msg)
        self.channels: list[ChannelInfo] = list(scan.channels.values())
        self.n_steps: int = scan.n_steps
        self.summary: dict[str, Any] | None = scan.summary
        self.cut_reason: str = scan.cut_reason
        self.truncated: bool = bool(scan.cut_reason)

    # -------------------------------------------------------------- streaming

    def _stream(self, on_cut: Callable[[str], None]) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """Messages in file order; a failure after the start is reported to ``on_cut``, not raised."""
        with open(self.path, "rb") as f:
            reader = NonSeekingReader(f, validate_crcs=True)
            it = reader.iter_messages(log_time_order=False)
            n = 0
            while True:
                try:
                    item = next(it)
                except StopIteration:
                    return
                except InvalidMagic as exc:
                    raise RecordingError(f"{self.path} is not an MCAP file ({exc})") from exc
                except EndOfFile:
                    on_cut(f"the file ends mid-record at byte {f.tell()} (writing was interrupted)")
                    return
                except Exception as exc:  # noqa: BLE001 - any failure past the start is damage
                    # CRCValidationError is a ValueError; zstd, struct and McapError: corrupt bytes
                    if n == 0 and f.tell() <= 8:
                        raise RecordingError(f"{self.path} is not an MCAP file ({exc})") from exc
                    if f.tell() >= self.path.stat().st_size:
                        on_cut(f"the file ends mid-record at byte {f.tell()} (writing was "
                               "interrupted)")
                    else:
                        on_cut(f"corrupt data near byte {f.tell()}: {type(exc).__name__}: {exc}")
                    return
                n += 1
                yield item

    def _scan(self) -> _Scan:
        scan = _Scan()
        decoders = _Decoders()
        pending = 0
        cut: list[str] = []
        for i, (schema, channel, message) in enumerate(self._stream(cut.append)):
            topic = channel.topic
            if i == 0:
                if topic != em.TOPIC_CONFIG or schema is None or schema.name != _CONFIG_TYPE:
                    raise RecordingError(
                        f"{self.path} is not an objcomp episode (first message is on {topic!r})")
                scan.config_msg = decoders.decode(schema, channel, message)
                version = getattr(scan.config_msg, "schema_version", None)
                if version not in KNOWN_SCHEMA_VERSIONS:
                    raise SchemaVersionError(
                        f"{self.path} uses objcomp_msgs schema version {version}; this toolkit "
                        f"reads {', '.join(map(str, KNOWN_SCHEMA_VERSIONS))}")
            info = scan.channels.get(topic)
            if info is None:
                info = scan.channels[topic] = ChannelInfo(topic, schema.name if schema else "")
            info.message_count += 1
            if topic == em.TOPIC_STEP_END:
                scan.n_steps += 1
                pending = 0
            elif topic == em.TOPIC_SUMMARY:
                scan.summary = tagged_json.loads(decoders.decode(schema, channel, message).summary_json)
            elif i > 0:
                pending += 1
        if scan.config_msg is None:
            reason = f": {cut[0]}" if cut else ""
            raise RecordingError(f"{self.path} holds no episode config{reason}")
        if cut:
            scan.cut_reason = f"{cut[0]}; {scan.n_steps} complete steps readable"
        elif pending:
            scan.cut_reason = (f"the last step is incomplete ({pending} messages without a step-end "
                               f"marker); {scan.n_steps} complete steps readable")
        return scan

    # -------------------------------------------------------------- public

    def steps(self) -> Iterator[T.StepRecord]:
        """Every complete step, in recorded order, as exact ``StepRecord``s."""
        for msgs in self._step_messages(topics=None):
            yield em.step_from_messages(msgs)

    def step_summaries(self) -> list[StepSummary]:
        """Per step: method, action, value, reward and outcome (decodes only the small messages)."""
        out = []
        for msgs in self._step_messages(topics={em.TOPIC_DECISION, em.TOPIC_OUTCOME,
                                                em.TOPIC_STEP_END}):
            d, end = msgs[em.TOPIC_DECISION], msgs[em.TOPIC_STEP_END]
            outcome = em.outcome_from_msg(msgs[em.TOPIC_OUTCOME]) if em.TOPIC_OUTCOME in msgs else None
            out.append(StepSummary(step=int(end.step), method=d.method,
                                   action=d.action.label or d.action.kind, value=float(d.value),
                                   stop=bool(d.stop), reward=float(end.reward), outcome=outcome))
        return out

    def raise_if_truncated(self) -> None:
        """Raise ``TruncatedRecordingError`` (with the complete step count) for a damaged file."""
        if self.truncated:
            raise TruncatedRecordingError(f"{self.path}: {self.cut_reason}",
                                          complete_steps=self.n_steps)

    def _step_messages(self, topics: set[str] | None) -> Iterator[dict[str, Any]]:
        decoders = _Decoders()
        msgs: dict[str, Any] = {}
        n_in_step = 0
        done = 0
        first = True
        for schema, channel, message in self._stream(lambda reason: None):
            if first:
                first = False
                continue  # the config
            topic = channel.topic
            if topic == em.TOPIC_SUMMARY:
                continue
            if topic != em.TOPIC_STEP_END:
                n_in_step += 1
                if topics is None or topic in topics:
                    msgs[topic] = decoders.decode(schema, channel, message)
                continue
            end = decoders.decode(schema, channel, message)
            if int(end.n_messages) != n_in_step:
                raise RecordingError(f"{self.path}: step {end.step} has {n_in_step} messages, its "
                                     f"step-end marker counts {end.n_messages}")
            msgs[topic] = end
            yield msgs
            done += 1
            if done >= self.n_steps:
                return
            msgs, n_in_step = {}, 0


class _Decoders:
    """CDR decoders built once per schema from the definition embedded in the file."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()

    def decode(self, schema: Schema | None, channel: Channel, message: Message) -> Any:
        decoder = self._factory.decoder_for(channel.message_encoding, schema)
        if decoder is None:
            raise RecordingError(f"channel {channel.topic!r} has no ROS 2 schema to decode it")
        try:
            return decoder(message.data)
        except Exception as exc:  # a malformed payload that passed its CRC (or had none)
            raise RecordingError(f"cannot decode a message on {channel.topic!r}: {exc}") from exc
