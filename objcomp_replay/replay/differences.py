"""Exact, explained comparison of recorded and re-computed stage outputs.

`verify` promises bit-identical replays, so every comparison here is exact (NaN equals NaN, nothing
else is forgiven) and says *how* two things differ — the first differing element and both values —
because "step 3 differs" alone sends a user hunting.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay.types import Belief, Decision, Grasp, Outcome, Percept


def array_difference(name: str, recorded: Any, replayed: Any) -> str | None:
    """None when equal bit for bit (NaN == NaN), else one phrase naming the first difference."""
    if recorded is None or replayed is None:
        if recorded is None and replayed is None:
            return None
        return f"{name}: recorded {'None' if recorded is None else 'present'}, " \
               f"replayed {'None' if replayed is None else 'present'}"
    a = np.asarray(recorded)
    b = np.asarray(replayed)
    if a.shape != b.shape:
        return f"{name}: shape {a.shape} recorded vs {b.shape} replayed"
    same = np.asarray(a == b)
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        same |= np.isnan(a) & np.isnan(b)
    if same.all():
        return None
    where = tuple(int(i) for i in np.argwhere(~same)[0])
    n_diff = int((~same).sum())
    return (f"{name}: {n_diff} of {a.size} element(s) differ, first at {list(where)}: "
            f"recorded {a[where].tolist()!r} vs replayed {b[where].tolist()!r}")


def value_difference(name: str, recorded: Any, replayed: Any) -> str | None:
    if recorded == replayed or (isinstance(recorded, float) and isinstance(replayed, float)
                                and np.isnan(recorded) and np.isnan(replayed)):
        return None
    return f"{name}: recorded {recorded!r} vs replayed {replayed!r}"


def _collect(*items: str | None) -> list[str]:
    return [d for d in items if d]


def percept_differences(recorded: Percept, replayed: Percept) -> list[str]:
    """What perception re-run on the recorded frame changed: segmentation, connections, features."""
    out = _collect(
        value_difference("percept.n_patches", recorded.n_patches, replayed.n_patches),
        array_difference("percept.patch_labels", recorded.patch_labels, replayed.patch_labels),
        array_difference("percept.edges", recorded.edges, replayed.edges),
        array_difference("percept.pair_prob", recorded.pair_prob, replayed.pair_prob),
        array_difference("percept.occluded_edges", recorded.occluded_edges,
                         replayed.occluded_edges),
        array_difference("percept.T_world_camera", recorded.T_world_camera,
                         replayed.T_world_camera))
    if out:
        return out
    for i, (p, q) in enumerate(zip(recorded.patches, replayed.patches)):
        for attr in ("n_pixels", "points", "centroid", "normal", "mean_rgb", "p_red", "area_m2",
                     "occlusion", "bbox", "group"):
            d = array_difference(f"percept.patches[{i}].{attr}", getattr(p, attr),
                                 getattr(q, attr))
            if d:
                return [d]
    return _collect(
        array_difference("percept.boundary_pixels", recorded.boundary_pixels,
                         replayed.boundary_pixels),
        array_difference("percept.occluding_pixels", recorded.occluding_pixels,
                         replayed.occluding_pixels))


def belief_differences(recorded: Belief, replayed: Belief) -> list[str]:
    """Compositions, their weights and the per-hypothesis attributes the planner reads."""
    out = _collect(
        array_difference("belief.labels", recorded.labels, replayed.labels),
        array_difference("belief.weights", recorded.weights, replayed.weights))
    if out:
        return out
    if [tuple(h) for h in recorded.hypotheses] != [tuple(h) for h in replayed.hypotheses]:
        return [f"belief.hypotheses: {len(recorded.hypotheses)} recorded vs "
                f"{len(replayed.hypotheses)} replayed, or different patch sets"]
    return _collect(
        array_difference("belief.hypothesis_prob", recorded.hypothesis_prob,
                         replayed.hypothesis_prob),
        array_difference("belief.hidden_prob", recorded.hidden_prob, replayed.hidden_prob),
        value_difference("belief.hidden_p_red", recorded.hidden_p_red, replayed.hidden_p_red),
        value_difference("belief.degenerate", recorded.degenerate, replayed.degenerate))


def _grasp_difference(recorded: Grasp | None, replayed: Grasp | None) -> str | None:
    if recorded is None and replayed is None:
        return None
    if recorded is None or replayed is None:
        return (f"decision.grasp: recorded {'none' if recorded is None else 'a grasp'} vs "
                f"replayed {'none' if replayed is None else 'a grasp'}")
    for attr in ("position", "yaw", "opening", "contacts"):
        d = array_difference(f"decision.grasp.{attr}", getattr(recorded, attr),
                             getattr(replayed, attr))
        if d:
            return d
    return value_difference("decision.grasp.hypothesis", tuple(recorded.hypothesis),
                            tuple(replayed.hypothesis))


def decision_differences(recorded: Decision, replayed: Decision) -> list[str]:
    """The choice first (what a user cares about), then value, candidates and the grasp."""
    return _collect(
        value_difference("decision.action", recorded.action.label, replayed.action.label),
        value_difference("decision.stop", recorded.stop, replayed.stop),
        value_difference("decision.value", float(recorded.value), float(replayed.value)),
        value_difference("decision.candidates", [a.label for a in recorded.candidates],
                         [a.label for a in replayed.candidates]),
        array_difference("decision.values", recorded.values, replayed.values),
        _grasp_difference(recorded.grasp, replayed.grasp))


def outcome_text(o: Outcome | None) -> str:
    """An outcome in one phrase, as ``info`` and ``diff`` print it."""
    if o is None:
        return "not executed"
    if o.stopped:
        return "stopped"
    lifted = ",".join(str(b) for b in o.lifted_bodies) or "-"
    return f"{'success' if o.success else 'failure'} lifted={lifted} to={o.destination or '-'}"
