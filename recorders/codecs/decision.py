"""Codec of a ``types.Decision`` (action values + the decision) and of a ``types.Outcome``."""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay import types as T
from objcomp_replay.errors import InputError
from recorders import tagged_json
from recorders.codecs.belief import _info_with_grasps, _split_info, grasp_from_msg, grasp_msg
from recorders.codecs.common import (_check_int64, _extra_kwargs, _extras, _mapped, _timings_fields,
                                     header)
from recorders.topics import TOPIC_ACTION_VALUES, TOPIC_DECISION, TOPIC_OUTCOME


_DECISION_FIELDS = _mapped(T.Decision, "method", "action", "value", "candidates", "values", "stop",
                           "grasp", "timings", "seed", "info", "hypothesis_grasps")
_OUTCOME_FIELDS = _mapped(T.Outcome, "success", "lifted_bodies", "destination", "reward",
                          "stopped", "sim_time")


def _action_msg(a: T.Action) -> dict[str, Any]:
    return {"kind": a.kind, "target": int(a.target), "destination": a.destination, "label": a.label}


def _action_from(m: Any) -> T.Action:
    return T.Action(kind=m.kind, target=int(m.target), destination=m.destination)


def decision_messages(d: T.Decision, stamp: float) -> list[tuple[str, dict[str, Any]]]:
    hdr = header(stamp)
    values = np.asarray(d.values, dtype=np.float64).reshape(-1)
    if len(values) != len(d.candidates):
        raise InputError(f"{len(d.candidates)} candidate actions but {len(values)} values")
    chosen = next((i for i, a in enumerate(d.candidates) if a == d.action), -1)
    stages, secs = _timings_fields(d.timings)
    return [
        (TOPIC_ACTION_VALUES, {"header": hdr, "method": d.method,
                               "candidates": [_action_msg(a) for a in d.candidates],
                               "values": values.tolist(), "chosen": chosen}),
        (TOPIC_DECISION, {
            "header": hdr, "method": d.method, "action": _action_msg(d.action),
            "value": float(d.value), "stop": bool(d.stop), "has_grasp": d.grasp is not None,
            "grasp": grasp_msg(d.grasp), "seed": _check_int64("decision.seed", d.seed),
            "timing_stages": stages, "timing_seconds": secs,
            "info_json": tagged_json.dumps(_info_with_grasps(d), "decision.info"), "extra_json": _extras(d, _DECISION_FIELDS),
        }),
    ]


def decision_from_messages(msgs: dict[str, Any]) -> T.Decision:
    av, dm = msgs[TOPIC_ACTION_VALUES], msgs[TOPIC_DECISION]
    info, grasps = _split_info(tagged_json.loads(dm.info_json) or {})
    return T.Decision(
        method=dm.method, action=_action_from(dm.action), value=float(dm.value),
        candidates=[_action_from(a) for a in av.candidates],
        values=np.array(av.values, dtype=np.float64), stop=bool(dm.stop),
        grasp=grasp_from_msg(dm.grasp) if dm.has_grasp else None,
        timings=dict(zip(dm.timing_stages, (float(s) for s in dm.timing_seconds))),
        seed=int(dm.seed), info=info, hypothesis_grasps=grasps,
        **_extra_kwargs(T.Decision, dm.extra_json))


def outcome_message(o: T.Outcome, stamp: float) -> tuple[str, dict[str, Any]]:
    return (TOPIC_OUTCOME, {
        "header": header(stamp), "success": bool(o.success),
        "lifted_bodies": [int(b) for b in o.lifted_bodies], "destination": o.destination,
        "reward": float(o.reward), "stopped": bool(o.stopped), "sim_time": float(o.sim_time),
        "extra_json": _extras(o, _OUTCOME_FIELDS)})


def outcome_from_msg(m: Any) -> T.Outcome:
    return T.Outcome(success=bool(m.success), lifted_bodies=[int(b) for b in m.lifted_bodies],
                     destination=m.destination, reward=float(m.reward), stopped=bool(m.stopped),
                     sim_time=float(m.sim_time), **_extra_kwargs(T.Outcome, m.extra_json))
