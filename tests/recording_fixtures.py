"""Realistic, seeded StepRecords for recorder and reader tests (no sim or perception needed).

The shapes follow what the pipeline produces at 640x480: ~30 patches with a few hundred world points
each, ~50 distinct compositions, ~10 candidate actions, a grasp history growing with the step, a
pybullet-like state vector. Values are random but seeded, so every test sees the same records, and
they are irregular (not all zeros) so a codec that drops or reorders anything shows up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from objcomp_replay import types as T
from objcomp_replay.belief import MCMCParams
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.seeding import stage_rng, stage_seed
from objcomp_replay.depth_codec import quantise_depth

STAGES = ("render", "perceive", "belief", "decide", "execute")


def make_config(seed: int = 7, method: str = "pomdp", task: str = "search") -> T.EpisodeConfig:
    return T.EpisodeConfig(
        task=task, method=method, suite="test-suite", scene_index=3, seed=seed, max_steps=6,
        camera_noise=True,
        mcmc={"n_samples": 2000, "n_ess": 200, "n_start": 100, "t_max": 131072},
        planner={"horizon": 5, "width": 5, "n_particles": 500, "discount": 1.0,
                 "time_budget_s": None},
        software_version="0.1.0")


def _canonical(labels: np.ndarray) -> np.ndarray:
    """Relabel in order of first appearance, as Belief.labels requires."""
    out = np.empty_like(labels)
    for r, row in enumerate(labels):
        _, first, inv = np.unique(row, return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first))
        out[r] = order[inv]
    return out


def make_grasp(rng: np.random.Generator, hypothesis: tuple[int, ...]) -> T.Grasp:
    pos = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(0.01, 0.08)])
    yaw = float(rng.uniform(-np.pi, np.pi))
    opening = float(rng.uniform(0.02, 0.08))
    d = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * opening / 2
    return T.Grasp(position=pos, yaw=yaw, opening=opening, contacts=np.stack([pos - d, pos + d]),
                   hypothesis=hypothesis, top_z=float(pos[2] + rng.uniform(0.0, 0.05)))


def make_frame(rng: np.random.Generator, step: int, height: int, width: int) -> T.Frame:
    v, u = np.mgrid[0:height, 0:width]
    rgb = np.stack([(u * 255 // max(width - 1, 1)), (v * 255 // max(height - 1, 1)),
                    np.full_like(u, 90)], axis=-1).astype(np.int16)
    rgb += rng.integers(-6, 7, size=rgb.shape, dtype=np.int16)
    depth = 0.9 + 0.0004 * (v - height / 2) + rng.normal(0, 0.002, size=(height, width))
    gt_body = np.full((height, width), -1, np.int32)
    for b in range(5):
        size = max(min(height, width) // 6, 4)
        u0, v0 = int(rng.integers(0, width - size)), int(rng.integers(0, height - size))
        w, h = int(rng.integers(size // 2, size)), int(rng.integers(size // 2, size))
        gt_body[v0:v0 + h, u0:u0 + w] = b
        depth[v0:v0 + h, u0:u0 + w] -= rng.uniform(0.03, 0.12)
        rgb[v0:v0 + h, u0:u0 + w] = rng.integers(0, 256, size=3)
    depth[rng.random((height, width)) < 0.01] = 0.0  # invalid pixels
    gt_part = np.where(gt_body >= 0, gt_body * 3 + (u % 3), -1).astype(np.int32)
    R = Rotation.from_euler("xyz", [np.pi + rng.normal(0, 0.1), rng.normal(0, 0.1), 0.3]).as_matrix()
    T_wc = np.eye(4)
    T_wc[:3, :3] = R
    T_wc[:3, 3] = [0.02, -0.01, 0.9]
    K = np.array([[525.0, 0.0, (width - 1) / 2], [0.0, 525.0, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return T.Frame(rgb=np.clip(rgb, 0, 255).astype(np.uint8),
                   depth=quantise_depth(depth.astype(np.float32)), K=K, T_world_camera=T_wc,
                   stamp=2.5 * step + 0.125, gt_body=gt_body, gt_part=gt_part)


def make_percept(rng: np.random.Generator, height: int, width: int,
                 T_wc: np.ndarray, n_patches: int) -> T.Percept:
    rows = 5
    cols = int(np.ceil(n_patches / rows))
    labels = np.full((height, width), -1, np.int32)
    ch, cw = (height - 40) // rows, (width - 40) // cols
    patches = []
    for i in range(n_patches):
        r, c = divmod(i, cols)
        v0, u0 = 20 + r * ch, 20 + c * cw
        labels[v0:v0 + ch, u0:u0 + cw] = i
        k = int(rng.integers(40, 400))
        centroid = rng.uniform([-0.15, -0.15, 0.0], [0.15, 0.15, 0.1])
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        patches.append(T.Patch(
            index=i, n_pixels=ch * cw, points=centroid + rng.normal(0, 0.01, size=(k, 3)),
            centroid=centroid, normal=normal, mean_rgb=rng.random(3), p_red=float(rng.random()),
            area_m2=float(rng.uniform(1e-4, 4e-3)), occlusion=float(rng.random()),
            bbox=(u0, v0, u0 + cw, v0 + ch), group=i // 10))
    pp = rng.uniform(0.01, 0.99, size=(n_patches, n_patches))
    pp = np.triu(pp, 1)
    pp = pp + pp.T
    np.fill_diagonal(pp, 0.5)
    edges = np.array([(i, j) for i in range(n_patches) for j in range(i + 1, n_patches)
                      if (j == i + 1 and (i + 1) % cols) or j == i + cols], dtype=np.int64)
    occluded = edges[rng.random(len(edges)) < 0.2]
    boundary = rng.integers(0, 60, size=(n_patches, n_patches + 1)).astype(np.int64)
    occluding = (boundary * rng.random(boundary.shape)).astype(np.int64)
    return T.Percept(patch_labels=labels, patches=patches, pair_prob=pp, edges=edges,
                     T_world_camera=T_wc, occluded_edges=occluded, boundary_pixels=boundary,
                     occluding_pixels=occluding,
                     timings={"segment": 0.21, "features": 0.05, "pair_model": 0.011})


def make_belief(rng: np.random.Generator, n_patches: int, n_compositions: int,
                seed: int, hallucinate: bool) -> T.Belief:
    raw = rng.integers(0, 12, size=(n_compositions, n_patches))
    labels = np.unique(_canonical(raw).astype(np.int32), axis=0)
    C = len(labels)
    weights = rng.dirichlet(np.ones(C))
    hyps: list[tuple[int, ...]] = []
    index: dict[tuple[int, ...], int] = {}
    comp_h = []
    for row in labels:
        members = []
        for lab in np.unique(row):
            h = tuple(int(i) for i in np.flatnonzero(row == lab))
            if h not in index:
                index[h] = len(hyps)
                hyps.append(h)
            members.append(index[h])
        comp_h.append(np.array(members, dtype=np.int64))
    hprob = np.zeros(len(hyps))
    for w, m in zip(weights, comp_h):
        hprob[m] += w
    same = (labels[:, :, None] == labels[:, None, :]).astype(np.float64)
    same = np.tensordot(weights, same, axes=1)
    return T.Belief(
        labels=labels, weights=weights, hypotheses=hyps, composition_hypotheses=comp_h,
        hypothesis_prob=hprob, same_object=same,
        stats={"cftp_coalesced": True, "cftp_T": 4096, "ess_min": 187.25, "n_steps": 120000,
               "ess_trace": rng.random(8), "n_distinct": C, "pruned": (3, 1)},
        seed=seed, degenerate=False,
        hidden_prob=rng.random(len(hyps)) if hallucinate else None,
        hidden_p_red=0.25 if hallucinate else None)


def make_decision(rng: np.random.Generator, belief: T.Belief, method: str, seed: int,
                  n_candidates: int) -> T.Decision:
    order = np.argsort(-belief.hypothesis_prob)[:max(n_candidates - 1, 1)]
    cands = [T.Action("grasp", int(h), T.DESTINATIONS[k % 3]) for k, h in enumerate(order)]
    cands.append(T.Action.stop())
    values = rng.normal(0.0, 3.0, size=len(cands))
    best = int(np.argmax(values))
    action = cands[best]
    grasps = {int(h): make_grasp(rng, belief.hypotheses[int(h)]) for h in order}
    grasp = grasps[action.target] if action.kind == "grasp" else None
    return T.Decision(method=method, action=action, value=float(values[best]), candidates=cands,
                      values=values, stop=action.kind == "stop", grasp=grasp,
                      timings={"grasps": 0.031, "solve": 1.7}, seed=seed,
                      info={"iterations": 20, "root_value_std": np.float64(0.42),
                            "graph_nodes": (5, 25)}, hypothesis_grasps=grasps)


def make_step(step: int = 0, seed: int = 7, *, method: str = "pomdp", n_patches: int = 30,
              n_compositions: int = 50, n_candidates: int = 10, height: int = 480,
              width: int = 640, with_outcome: bool = True) -> T.StepRecord:
    """A complete StepRecord for ``step`` of an episode with ``seed`` (history: steps before)."""
    rng = stage_rng(seed, step, "test-fixture")
    frame = make_frame(rng, step, height, width)
    percept = make_percept(rng, height, width, frame.T_world_camera, n_patches)
    belief = make_belief(rng, n_patches, n_compositions, stage_seed(seed, step, "belief"),
                         hallucinate=method == "pomdp-hallucination")
    decision = make_decision(rng, belief, method, stage_seed(seed, step, "decide"), n_candidates)
    outcome = None
    if with_outcome:
        success = bool(rng.random() < 0.7) and not decision.stop
        outcome = T.Outcome(success=success, lifted_bodies=[int(rng.integers(0, 5))] if success else [],
                            destination=decision.action.destination, reward=float(rng.normal(2, 3)),
                            stopped=decision.stop, sim_time=3.2 * (step + 1))
    history = []
    for s in range(step):
        hrng = stage_rng(seed, s, "test-history")
        ok = bool(hrng.random() < 0.6)
        history.append(T.GraspRecord(
            step=s, grasp=make_grasp(hrng, (s, s + 1)), success=ok,
            target_points=hrng.normal(0, 0.05, size=(int(hrng.integers(50, 300)), 3)),
            occlusion=float(hrng.random()),
            moved_points=hrng.normal(0, 0.05, size=(80, 3)) if ok else None))
    return T.StepRecord(
        step=step, frame=frame, percept=percept, belief=belief, decision=decision, outcome=outcome,
        history=history, seeds={s: stage_seed(seed, step, s) for s in STAGES},
        timings={"render": 0.08, "perceive": 0.4, "belief": 1.1, "decide": 1.8, "execute": 0.9},
        sim_state=rng.normal(size=(12, 13)))


def make_empty_step(step: int = 4, seed: int = 8) -> T.StepRecord:
    """A cleared table (no patches, no compositions) seen by a real camera (no pose, no truth)."""
    rec = make_step(step, seed=seed, height=60, width=80, n_patches=3, n_compositions=4)
    f = rec.frame
    rec.frame = T.Frame(rgb=f.rgb, depth=f.depth, K=f.K, stamp=12.75)
    rec.percept = T.Percept(patch_labels=np.full((60, 80), -1, np.int32), patches=[],
                            pair_prob=np.zeros((0, 0)), edges=np.zeros((0, 2), np.int64),
                            T_world_camera=np.eye(4))
    rec.belief = T.Belief(labels=np.zeros((0, 0), np.int32), weights=np.zeros(0), hypotheses=[],
                          composition_hypotheses=[], hypothesis_prob=np.zeros(0),
                          same_object=np.zeros((0, 0)), degenerate=True)
    rec.decision = T.Decision(method="pomdp", action=T.Action.stop(), value=0.0,
                              candidates=[T.Action.stop()], values=np.zeros(1), stop=True)
    rec.outcome = T.Outcome(success=False, lifted_bodies=[], destination="", reward=0.0,
                            stopped=True, sim_time=12.75)
    rec.sim_state = None
    return rec


def assert_same(a: object, b: object, path: str = "record") -> None:
    """Deep equality with arrays compared bit for bit (dtype, shape and bytes; NaN == NaN)."""
    import dataclasses

    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), f"{path}: {type(a)} vs {type(b)}"
        assert a.dtype == b.dtype, f"{path}: dtype {a.dtype} vs {b.dtype}"
        assert a.shape == b.shape, f"{path}: shape {a.shape} vs {b.shape}"
        assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), f"{path}: values differ"
        return
    assert type(a) is type(b), f"{path}: type {type(a).__name__} vs {type(b).__name__}"
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, dict):
        assert list(a) == list(b), f"{path}: keys {list(a)} vs {list(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{path}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert (np.isnan(a) and np.isnan(b)) or np.float64(a).tobytes() == np.float64(b).tobytes(), \
            f"{path}: {a!r} vs {b!r}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


# --- small simulated episodes the replay tests share (recorded by the episode loop itself) ---
# Small MCMC and planner settings keep a step well under a second on a loaded two-core machine;
# they are recorded in the episode config, so replays use them too.
SMALL_MCMC = MCMCParams(n_samples=300, n_ess=50, n_start=10, t_max=8192)
SMALL_PLANNER = PlannerConfig(horizon=3, width=3, n_particles=60, iterations=4)


def record_episode(out_dir: Path, task: str, method: str, *, max_steps: int = 3, scene: int = 0,
                   seed: int = 0, rrd: bool = False) -> Path:
    """Simulate and record one small episode (320x240); returns its MCAP path."""
    from objcomp_replay.sim.runner import make_config, run_episode

    config = make_config(task, method, scene, seed, max_steps=max_steps, width=320, height=240,
                         mcmc=SMALL_MCMC, planner=SMALL_PLANNER)
    return run_episode(config, out_dir, rrd=rrd).mcap_path
