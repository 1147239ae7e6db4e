"""The true scene of a simulated recording's first step, in the terms of its belief.

The model experiment needs a world state of the manipulation POMDP. A simulated recording has the
truth: its ground-truth segmentation (``Frame.gt_body``) and the physical state (``sim_state``),
from which the world is rebuilt to see which objects the first view hides (``sim.visibility``).
The POMDP state can only hold compositions of the belief, so the truth becomes the belief
composition that agrees with the true segmentation on the most evaluated patch pairs (exact when
the belief holds it; ``TrueScene.agreement`` says how close it is).
"""

from __future__ import annotations

import numpy as np

from objcomp_replay.evaluation.labels import patch_truth
from objcomp_replay.reproduce.model_rollout import TrueScene
from objcomp_replay.types import Belief, EpisodeConfig, StepRecord


def closest_composition(belief: Belief, object_of: np.ndarray) -> tuple[int, float]:
    """Index of the composition agreeing with ``object_of`` (-1: excluded) on the most evaluated
    patch pairs (ties: the more probable), and that share of agreeing pairs."""
    idx = np.flatnonzero(object_of >= 0)
    if idx.size < 2:
        return belief.most_likely(), 1.0
    iu = np.triu_indices(idx.size, 1)
    t = object_of[idx]
    true_pairs = (t[:, None] == t[None, :])[iu]
    lab = belief.labels[:, idx]
    agree = np.array([np.mean((row[:, None] == row[None, :])[iu] == true_pairs) for row in lab])
    best = np.flatnonzero(agree == agree.max())
    c = int(best[np.argmax(belief.weights[best])])
    return c, float(agree[c])


def true_scene(record: StepRecord, config: EpisodeConfig, belief: Belief) -> TrueScene | None:
    """The truth of a simulated recording's step (None when it has no ground truth)."""
    frame = record.frame
    if frame.gt_body is None or record.sim_state is None:
        return None
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene
    from objcomp_replay.sim.visibility import hidden_behind, hidden_masks

    percept = record.percept
    gt = np.where(frame.gt_body >= 0, frame.gt_body + 1, 0)
    truth = patch_truth(percept.patch_labels, gt, percept.n_patches)
    body_of = truth.object_of - 1  # back to body ids (-2: excluded)
    comp, agreement = closest_composition(belief, truth.object_of)
    camera = CameraConfig(width=config.width, height=config.height, noise=False)
    with SimWorld(load_scene(config.suite, config.scene_index), camera=camera,
                  seed=config.seed) as world:
        world.restore_snapshot(record.sim_state)
        masks = hidden_masks(world)
        hidden = list(masks)
        red_of = {b: info.fully_red for b, info in world.objects.items()}
    H = len(belief.hypotheses)
    fully_red = np.zeros(H, bool)
    px = np.bincount(percept.patch_labels[percept.patch_labels >= 0], minlength=percept.n_patches)
    for k, h in enumerate(belief.hypotheses):
        bodies = [int(body_of[p]) for p in h if body_of[p] >= 0]
        if bodies:  # the object most of the hypothesis's pixels belong to
            weight: dict[int, int] = {}
            for p in h:
                if body_of[p] >= 0:
                    weight[int(body_of[p])] = weight.get(int(body_of[p]), 0) + int(px[p])
            fully_red[k] = red_of.get(max(weight, key=weight.__getitem__), False)
    members = set(int(k) for k in belief.composition_hypotheses[comp])
    behind = hidden_behind(percept.patch_labels, belief.hypotheses, masks)
    hid = np.zeros(H, bool)
    hred = np.zeros(H, bool)
    placed: set[int] = set()
    for k in sorted(behind):
        if k not in members:
            continue
        for b in behind[k]:
            if b not in placed and not hid[k]:
                hid[k], hred[k] = True, bool(red_of.get(b, False))
                placed.add(b)
    return TrueScene(composition=comp, fully_red=fully_red, hidden=hid, hidden_red=hred,
                     agreement=agreement, lost_hidden=len(set(hidden) - placed))
