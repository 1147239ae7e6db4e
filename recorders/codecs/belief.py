"""Codec of a ``types.Belief`` and the grasps it shows (``Grasp`` messages, the per-hypothesis
grasps of ``Decision.hypothesis_grasps``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay import types as T
from objcomp_replay.errors import InputError, RecordingError
from recorders import tagged_json
from recorders.codecs.common import (_check_int64, _extra_kwargs, _extras, _f64, _i64, _mapped,
                                     header)
from recorders.topics import TOPIC_BELIEF, TOPIC_HYPOTHESES


_BELIEF_FIELDS = _mapped(T.Belief, "labels", "weights", "hypotheses", "composition_hypotheses",
                         "hypothesis_prob", "same_object", "stats", "seed", "degenerate",
                         "hidden_prob", "hidden_p_red")
_GRASP_FIELDS = _mapped(T.Grasp, "position", "yaw", "opening", "contacts", "hypothesis", "top_z")


def grasp_msg(g: T.Grasp | None) -> dict[str, Any]:
    if g is None:
        return {"position": [0.0] * 3, "yaw": 0.0, "opening": 0.0, "contacts": [0.0] * 6,
                "hypothesis": [], "top_z": 0.0, "extra_json": ""}
    return {"position": _f64(g.position), "yaw": float(g.yaw), "opening": float(g.opening),
            "contacts": _f64(g.contacts), "hypothesis": [int(i) for i in g.hypothesis],
            "top_z": float(g.top_z), "extra_json": _extras(g, _GRASP_FIELDS)}


def grasp_from_msg(m: Any) -> T.Grasp:
    return T.Grasp(position=np.array(m.position, dtype=np.float64), yaw=float(m.yaw),
                   opening=float(m.opening),
                   contacts=np.array(m.contacts, dtype=np.float64).reshape(2, 3),
                   hypothesis=tuple(int(i) for i in m.hypothesis), top_z=float(m.top_z),
                   **_extra_kwargs(T.Grasp, m.extra_json))


def _hypothesis_grasps(decision: T.Decision, n_hyp: int) -> list[T.Grasp | None]:
    """Per-hypothesis grasps (``Decision.hypothesis_grasps``), one slot per hypothesis; the chosen
    grasp fills its slot when the decision's maker gave no table."""
    out: list[T.Grasp | None] = [None] * n_hyp
    for h, g in (decision.hypothesis_grasps or {}).items():
        if 0 <= h < n_hyp:
            out[int(h)] = g
    if decision.grasp is not None and 0 <= decision.action.target < n_hyp \
            and out[decision.action.target] is None:
        out[decision.action.target] = decision.grasp
    return out


HYPOTHESIS_GRASPS_KEY = "hypothesis_grasps"  # where info_json carries Decision.hypothesis_grasps


def _info_with_grasps(d: T.Decision) -> dict[str, Any]:
    """``Decision.info`` as recorded: the per-hypothesis grasps ride last under their key."""
    if d.hypothesis_grasps is None:
        return d.info
    return {**d.info, HYPOTHESIS_GRASPS_KEY: d.hypothesis_grasps}


def _split_info(info: dict[str, Any]) -> tuple[dict[str, Any], dict[int, T.Grasp] | None]:
    """The recorded info back into (info, hypothesis_grasps)."""
    info = dict(info)
    raw = info.pop(HYPOTHESIS_GRASPS_KEY, None)
    if raw is None:
        return info, None
    if not isinstance(raw, dict) or not all(isinstance(g, T.Grasp) for g in raw.values()):
        raise RecordingError("decision.info hypothesis_grasps is not a table of grasps")
    return info, {int(h): g for h, g in raw.items()}


def belief_messages(belief: T.Belief, decision: T.Decision,
                    stamp: float) -> list[tuple[str, dict[str, Any]]]:
    hdr = header(stamp)
    labels = np.asarray(belief.labels)
    if labels.ndim != 2:
        raise InputError(f"belief.labels must be (C, n), got shape {labels.shape}")
    C, n = labels.shape
    H = len(belief.hypotheses)
    hyp_prob = np.asarray(belief.hypothesis_prob, dtype=np.float64).reshape(-1)
    hidden = (np.asarray(belief.hidden_prob, dtype=np.float64).reshape(-1)
              if belief.hidden_prob is not None else np.zeros(H))
    if len(hyp_prob) != H or len(hidden) != H:
        raise InputError(f"{H} hypotheses but {len(hyp_prob)} probabilities / {len(hidden)} hidden")
    grasps = _hypothesis_grasps(decision, H)
    members = [np.asarray(c) for c in belief.composition_hypotheses]
    offsets = np.cumsum([0] + [len(m) for m in members]).tolist()
    m_dtype = members[0].dtype.str if members else np.dtype(np.int64).str
    return [
        (TOPIC_BELIEF, {
            "header": hdr, "n_compositions": C, "n_patches": n,
            "labels": np.asarray(labels, dtype=np.int32).ravel().tolist(),
            "weights": _f64(belief.weights), "same_object": _f64(belief.same_object),
            "seed": _check_int64("belief.seed", belief.seed), "degenerate": bool(belief.degenerate),
            "entropy": float(belief.entropy()) if C else 0.0,
            "stats_json": tagged_json.dumps(belief.stats, "belief.stats"), "extra_json": _extras(belief, _BELIEF_FIELDS),
        }),
        (TOPIC_HYPOTHESES, {
            "header": hdr,
            "hypotheses": [{"patches": [int(i) for i in h], "probability": float(hyp_prob[k]),
                            "hidden_prob": float(hidden[k]), "has_grasp": grasps[k] is not None,
                            "grasp": grasp_msg(grasps[k])}
                           for k, h in enumerate(belief.hypotheses)],
            "composition_offsets": offsets,
            "composition_members": _i64(np.concatenate(members)) if members else [],
            "composition_members_dtype": m_dtype,
            "has_hidden_prob": belief.hidden_prob is not None,
            "has_hidden_p_red": belief.hidden_p_red is not None,
            "hidden_p_red": float(belief.hidden_p_red) if belief.hidden_p_red is not None else 0.0,
        }),
    ]


def belief_from_messages(msgs: dict[str, Any]) -> T.Belief:
    bm, hm = msgs[TOPIC_BELIEF], msgs[TOPIC_HYPOTHESES]
    C, n = int(bm.n_compositions), int(bm.n_patches)
    members = np.array(hm.composition_members, dtype=np.int64).astype(
        np.dtype(hm.composition_members_dtype))
    off = list(hm.composition_offsets)
    return T.Belief(
        labels=np.array(bm.labels, dtype=np.int32).reshape(C, n),
        weights=np.array(bm.weights, dtype=np.float64),
        hypotheses=[tuple(int(i) for i in h.patches) for h in hm.hypotheses],
        composition_hypotheses=[members[off[c]:off[c + 1]].copy() for c in range(len(off) - 1)],
        hypothesis_prob=np.array([h.probability for h in hm.hypotheses], dtype=np.float64),
        same_object=np.array(bm.same_object, dtype=np.float64).reshape(n, n),
        stats=tagged_json.loads(bm.stats_json) or {}, seed=int(bm.seed),
        degenerate=bool(bm.degenerate),
        hidden_prob=(np.array([h.hidden_prob for h in hm.hypotheses], dtype=np.float64)
                     if hm.has_hidden_prob else None),
        hidden_p_red=float(hm.hidden_p_red) if hm.has_hidden_p_red else None,
        **_extra_kwargs(T.Belief, bm.extra_json))
