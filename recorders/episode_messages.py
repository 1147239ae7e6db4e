"""The mapping between the pipeline's dataclasses and the recording's ROS 2 messages, both ways.

Each message family has one codec module holding both directions (``recorders/codecs/``), so the
writer and the reader cannot drift apart; the topic table is ``recorders/topics.py``. This module
assembles whole steps; a codec's names are imported from its own module. Every field of every
``types`` dataclass is either mapped to a typed message field or, if this schema version has no
slot for it (a field someone added later), carried in the message's ``extra_json``. Arrays that a
replay compares bit for bit go as typed float64/int arrays or raw little-endian bytes, never through
a lossy conversion; the only lossy encodings (16UC1 depth, the quaternion pose) are for other tools
and have an exact twin next to them. Depth uses ``objcomp_replay.depth_codec``, the quantisation
the episode loop applies before perception, so the 16UC1 image alone is exact for simulated frames.
"""

from __future__ import annotations

from typing import Any

from objcomp_replay import types as T
from objcomp_replay.errors import RecordingError
from recorders.codecs.belief import belief_from_messages, belief_messages
from recorders.codecs.common import _extra_kwargs
from recorders.codecs.decision import (decision_from_messages, decision_messages, outcome_from_msg,
                                       outcome_message)
from recorders.codecs.frame import frame_from_messages, frame_messages
from recorders.codecs.history import (history_from_msg, history_message, sim_state_from_msg,
                                      sim_state_message, step_info_message)
from recorders.codecs.percept import percept_from_messages, percept_messages
from recorders.topics import REQUIRED_STEP_TOPICS, TOPIC_HISTORY, TOPIC_OUTCOME, TOPIC_SIM_STATE, TOPIC_STEP_INFO


def step_messages(record: T.StepRecord) -> list[tuple[str, dict[str, Any]]]:
    """Every message of one step in writing order, the ``StepEnd`` marker excluded."""
    stamp = float(record.frame.stamp)
    msgs = frame_messages(record.frame)
    msgs += percept_messages(record.percept, stamp)
    msgs += belief_messages(record.belief, record.decision, stamp)
    msgs += decision_messages(record.decision, stamp)
    if record.outcome is not None:
        msgs.append(outcome_message(record.outcome, stamp))
    msgs.append(history_message(record.history, stamp))
    msgs.append(sim_state_message(record.sim_state, stamp))
    msgs.append(step_info_message(record, stamp))
    return msgs


def step_from_messages(msgs: dict[str, Any]) -> T.StepRecord:
    """Rebuild a ``StepRecord`` from the decoded messages of one complete step, keyed by topic."""
    missing = [t for t in REQUIRED_STEP_TOPICS if t not in msgs]
    if missing:
        raise RecordingError(f"step lacks the messages {', '.join(missing)}")
    si = msgs[TOPIC_STEP_INFO]
    return T.StepRecord(
        step=int(si.step), frame=frame_from_messages(msgs), percept=percept_from_messages(msgs),
        belief=belief_from_messages(msgs), decision=decision_from_messages(msgs),
        outcome=outcome_from_msg(msgs[TOPIC_OUTCOME]) if TOPIC_OUTCOME in msgs else None,
        history=history_from_msg(msgs[TOPIC_HISTORY]),
        seeds=dict(zip(si.seed_stages, (int(v) for v in si.seed_values))),
        timings=dict(zip(si.timing_stages, (float(s) for s in si.timing_seconds))),
        sim_state=sim_state_from_msg(msgs[TOPIC_SIM_STATE]),
        **_extra_kwargs(T.StepRecord, si.extra_json))
