"""Read an episode MCAP back into the pipeline's dataclasses, robust to crashes and corruption.

The reader never trusts the file's summary section: a recording cut off by a crash has none, and a
corrupt one may lie. It walks the data section with :mod:`objcomp_replay.mcap_scan`, which
skips a chunk failing its CRC and goes on with the later ones, and checks the data-section and
summary CRCs. Messages are grouped into steps by their log time (step k of the file is written at
``(k + 1) * NS_PER_STEP`` ns, see recorders/mcap_recorder.py); a step counts as complete only when
its ``StepEnd`` marker is there and counts exactly the messages read, so a step cut in half or
missing a lost chunk is never returned, and the steps after it still are.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from objcomp_replay import types as T
from objcomp_replay.errors import RecordingError, SchemaVersionError, TruncatedRecordingError
from objcomp_replay.mcap_scan import MAGIC, Damage, McapScan
from recorders.codecs.config import config_from_msg
from recorders.codecs.decision import outcome_from_msg
from recorders.episode_messages import step_from_messages
from recorders.topics import (TOPIC_CONFIG, TOPIC_DECISION, TOPIC_OUTCOME, TOPIC_STEP_END,
                              TOPIC_SUMMARY, TOPIC_TYPES)
from recorders import tagged_json
from recorders.mcap_recorder import INTERRUPTED_KEY, METADATA_NAME, NS_PER_STEP
from recorders.msgs import SCHEMA_VERSION

KNOWN_SCHEMA_VERSIONS = (1, SCHEMA_VERSION)  # see recorders/msgs/__init__.py for what changed
_CONFIG_TYPE = TOPIC_TYPES[TOPIC_CONFIG]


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
    complete: list[int] = field(default_factory=list)  # file positions of the complete steps
    step_numbers: dict[int, int] = field(default_factory=dict)  # position -> recorded step
    partial: dict[int, str] = field(default_factory=dict)  # position -> why it is incomplete
    summary: dict[str, Any] | None = None
    damage: list[Damage] = field(default_factory=list)


def _position(log_time: int) -> int:
    """Write position of the step a log time belongs to (0, 1, ...); -1 for the config."""
    return int(log_time // NS_PER_STEP) - 1


class EpisodeReader:
    """An episode recording: ``.config``, ``.steps()``, ``.summary``, ``.truncated``, ``.cut_reason``.

    Raises ``FileNotFoundError`` for a missing file, ``RecordingError`` for a file that is not an
    episode (or whose config is unreadable), ``SchemaVersionError`` for an unknown schema version.
    A damaged file opens: ``steps()`` yields every complete step (also those after a lost one),
    ``problems`` lists what was skipped or is missing (one sentence each, "corrupt" or "cut off"),
    ``interrupted`` says the episode stopped before its end, ``truncated`` is True when anything
    at all is wrong and ``cut_reason`` joins the problems; ``raise_if_truncated()`` raises them.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise RecordingError(f"{self.path} is a directory, not an episode recording")
        with open(self.path, "rb") as f:
            magic = f.read(len(MAGIC))
        if magic != MAGIC:
            raise RecordingError(f"{self.path} is not an MCAP file (it does not start with the "
                                 "MCAP magic bytes)")
        self._mcap = McapScan(self.path)
        scan = self._scan()
        self._config_msg = scan.config_msg
        self.schema_version: int = int(scan.config_msg.schema_version)
        self.config: T.EpisodeConfig = config_from_msg(scan.config_msg)
        self.channels: list[ChannelInfo] = list(scan.channels.values())
        self._complete = set(scan.complete)
        self.n_steps: int = len(scan.complete)
        self.summary: dict[str, Any] | None = scan.summary
        self.damage: list[Damage] = scan.damage
        self.interrupted: bool = bool(scan.summary and scan.summary.get(INTERRUPTED_KEY))
        self.problems: list[str] = self._problems(scan)
        self.truncated: bool = bool(self.problems)
        self.cut_reason: str = (f"{'; '.join(self.problems)}; {self.n_steps} complete steps "
                                "readable") if self.problems else ""

    # -------------------------------------------------------------- streaming

    def _messages(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        return self._mcap.messages()

    def _scan(self) -> _Scan:
        scan = _Scan()
        decoders = _Decoders()
        current, count = None, 0
        first = True
        for schema, channel, message in self._messages():
            topic = channel.topic
            if first:
                first = False
                if topic != TOPIC_CONFIG or schema is None or schema.name != _CONFIG_TYPE:
                    if self._mcap.damage:
                        raise RecordingError(f"{self.path}: the episode config is unreadable "
                                             f"({self._mcap.damage[0].text})")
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
            if topic in (TOPIC_CONFIG, TOPIC_SUMMARY):
                if topic == TOPIC_SUMMARY:
                    scan.summary = tagged_json.loads(
                        decoders.decode(schema, channel, message).summary_json)
                continue
            pos = _position(message.log_time)
            if pos != current:
                if current is not None and count:
                    scan.partial.setdefault(current, "no step-end marker")
                current, count = pos, 0
            if topic != TOPIC_STEP_END:
                count += 1
                continue
            end = decoders.decode(schema, channel, message)
            scan.step_numbers[pos] = int(end.step)
            if int(end.n_messages) == count:
                scan.complete.append(pos)
                scan.partial.pop(pos, None)
            else:
                scan.partial[pos] = (f"{count} of its {int(end.n_messages)} messages read")
            current, count = None, 0
        if current is not None and count:
            scan.partial.setdefault(current, "no step-end marker")
        scan.damage = list(self._mcap.damage)
        if scan.config_msg is None:
            reason = f": {scan.damage[0].text}" if scan.damage else ""
            raise RecordingError(f"{self.path} holds no episode config{reason}")
        return scan

    def _problems(self, scan: _Scan) -> list[str]:
        """One sentence per problem: each damaged part with the steps it cost, then the rest."""
        complete = set(scan.complete)
        offsets = [scan.step_numbers[p] - p for p in scan.complete]
        offset = offsets[0] if offsets else 0  # recorded step number minus write position
        last_complete = max(complete, default=-1)

        def name(p: int, span: tuple[int, int]) -> str:
            # the summary is one message at exactly (n_steps + 1) s; a step's messages follow
            # its second at 1 ns apart, so a lost chunk holding one whole-second message after
            # the last complete step was the summary (or, rarely, a step's first message alone)
            if p > last_complete and scan.summary is None and span[0] == span[1] \
                    and span[0] % NS_PER_STEP == 0:
                return f"the episode summary (or step {p + offset})"
            return f"step {p + offset}"

        out: list[str] = []
        named: set[int] = set()
        for d in scan.damage:
            span = d.log_times
            lost: list[int] = []
            if span is not None:
                first, last = _position(span[0]), _position(span[1])
                lost = [p for p in range(max(first, 0), last + 1) if p not in complete]
                named.update(lost)
            out.append(f"{', '.join(name(p, span) for p in lost)} lost: {d.text}"
                       if lost and span is not None else d.text)
        for p in sorted(set(scan.partial) - named - complete):
            out.append(f"step {p + offset} is incomplete ({scan.partial[p]})")
        if not any(d.in_data for d in scan.damage):
            out.extend(self._metadata_problems(scan))
        if scan.summary is None:
            if not any(d.cause == "cut off" for d in scan.damage):
                out.append("the episode has no summary (it was not closed)")
        elif scan.summary.get(INTERRUPTED_KEY):
            out.append(f"the episode was interrupted before its end "
                       f"({scan.summary.get(INTERRUPTED_KEY)})")
        return out

    def _metadata_problems(self, scan: _Scan) -> list[str]:
        """The Metadata record (no CRC of its own) must agree with the CRC-checked config."""
        meta = self._mcap.metadata.get(METADATA_NAME)
        if meta is None:
            return []
        c = config_from_msg(scan.config_msg)
        want = {"task": c.task, "method": c.method,
                "schema_version": str(int(scan.config_msg.schema_version))}
        bad = [k for k, v in want.items() if k in meta and meta[k] != v]
        if not bad:
            return []
        return [f"the {METADATA_NAME} Metadata record is corrupt (its {', '.join(bad)} "
                "disagree(s) with the CRC-checked episode config)"]

    # -------------------------------------------------------------- public

    def steps(self) -> Iterator[T.StepRecord]:
        """Every complete step, in recorded order, as exact ``StepRecord``s."""
        for msgs in self._step_messages(topics=None):
            yield step_from_messages(msgs)

    def step_summaries(self) -> list[StepSummary]:
        """Per step: method, action, value, reward and outcome (decodes only the small messages)."""
        out = []
        for msgs in self._step_messages(topics={TOPIC_DECISION, TOPIC_OUTCOME,
                                                TOPIC_STEP_END}):
            d, end = msgs[TOPIC_DECISION], msgs[TOPIC_STEP_END]
            outcome = outcome_from_msg(msgs[TOPIC_OUTCOME]) if TOPIC_OUTCOME in msgs else None
            out.append(StepSummary(step=int(end.step), method=d.method,
                                   action=d.action.label or d.action.kind, value=float(d.value),
                                   stop=bool(d.stop), reward=float(end.reward), outcome=outcome))
        return out

    def incomplete_error(self, done: str) -> TruncatedRecordingError:
        """The error a replay reports after processing the complete steps (``done`` says what)."""
        return TruncatedRecordingError(f"{self.path}: {'; '.join(self.problems)}; {done}",
                                       complete_steps=self.n_steps)

    def raise_if_truncated(self) -> None:
        """Raise ``TruncatedRecordingError`` (with the complete step count) for a damaged file."""
        if self.truncated:
            raise TruncatedRecordingError(f"{self.path}: {self.cut_reason}",
                                          complete_steps=self.n_steps)

    def _step_messages(self, topics: set[str] | None) -> Iterator[dict[str, Any]]:
        decoders = _Decoders()
        msgs: dict[str, Any] = {}
        current = None
        for schema, channel, message in self._messages():
            topic = channel.topic
            if topic in (TOPIC_CONFIG, TOPIC_SUMMARY):
                continue
            pos = _position(message.log_time)
            if pos not in self._complete:
                continue
            if pos != current:
                current, msgs = pos, {}
            if topic == TOPIC_STEP_END or topics is None or topic in topics:
                msgs[topic] = decoders.decode(schema, channel, message)
            if topic == TOPIC_STEP_END:
                yield msgs
                current, msgs = None, {}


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
