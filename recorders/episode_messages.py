"""The mapping between the pipeline's dataclasses and the recording's ROS 2 messages, both ways.

Each message family has one codec module holding both directions (``recorders/codecs/``), so the
writer and the reader cannot drift apart; the topic table is ``recorders/topics.py``. This module
assembles whole steps and re-exports every codec name, so ``episode_messages.X`` keeps working: every field
of every ``types`` dataclass is either mapped to a typed message field or, if this schema version has
no slot for it (a field someone added later), carried in the message's ``extra_json``. Arrays that a
replay compares bit for bit go as typed float64/int arrays or raw little-endian bytes, never through
a lossy conversion; the only lossy encodings (16UC1 depth, the quaternion pose) are for other tools
and have an exact twin next to them. Depth uses ``objcomp_replay.depth_codec``, the quantisation
the episode loop applies before perception, so the 16UC1 image alone is exact for simulated frames.
"""

from __future__ import annotations

from typing import Any

from objcomp_replay import types as T
from objcomp_replay.errors import RecordingError
from recorders.codecs.belief import (  # noqa: F401  (re-exported)
    HYPOTHESIS_GRASPS_KEY, _BELIEF_FIELDS, _GRASP_FIELDS, _hypothesis_grasps, _info_with_grasps,
    _split_info, belief_from_messages, belief_messages, grasp_from_msg, grasp_msg)
from recorders.codecs.common import (  # noqa: F401  (re-exported)
    _IMAGE_ENCODINGS, _check_int64, _extra_kwargs, _extras, _f64, _i64, _mapped, _stamp,
    _timings_fields, header, image_array, image_msg)
from recorders.codecs.config import (  # noqa: F401  (re-exported)
    _CONFIG_FIELDS, config_from_msg, config_msg, summary_msg)
from recorders.codecs.decision import (  # noqa: F401  (re-exported)
    _DECISION_FIELDS, _OUTCOME_FIELDS, _action_from, _action_msg, decision_from_messages,
    decision_messages, outcome_from_msg, outcome_message)
from recorders.codecs.frame import (  # noqa: F401  (re-exported)
    _FRAME_FIELDS, _camera_info, _pose, frame_from_messages, frame_messages)
from recorders.codecs.history import (  # noqa: F401  (re-exported)
    _RECORD_FIELDS, _STEP_FIELDS, _XYZ_DTYPE, history_from_msg, history_message,
    sim_state_from_msg, sim_state_message, step_info_message, xyz_cloud, xyz_points)
from recorders.codecs.percept import (  # noqa: F401  (re-exported)
    _PATCH_FIELDS, _PERCEPT_FIELDS, _POINT_DTYPE, _POINT_FIELDS, _counts_back, _optional_counts,
    _patch_cloud, percept_from_messages, percept_messages)
from recorders.topics import (  # noqa: F401  (re-exported)
    CAMERA_FRAME, REQUIRED_STEP_TOPICS, TOPIC_ACTION_VALUES, TOPIC_BELIEF, TOPIC_CONFIG,
    TOPIC_CONNECTIONS, TOPIC_DECISION, TOPIC_DEPTH, TOPIC_DEPTH_EXACT, TOPIC_FRAME,
    TOPIC_HISTORY, TOPIC_HYPOTHESES, TOPIC_INFO, TOPIC_OUTCOME, TOPIC_PATCHES, TOPIC_POSE,
    TOPIC_RGB, TOPIC_SIM_STATE, TOPIC_STEP_END, TOPIC_STEP_INFO, TOPIC_SUMMARY, TOPIC_TYPES,
    WORLD_FRAME)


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
