"""The four decision methods of §6 behind one function, ``decide``.

best-segmentation and max-utility are the greedy baselines (one composition / expectation over
compositions, immediate reward only); pomdp and pomdp-hallucination plan several moves ahead with
PPGI over belief particles. ``decide`` is a pure function of its inputs and seed: the replay
re-runs it on recorded inputs and must obtain the identical decision (timings aside).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import HypothesisTable, build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP, task_destinations
from objcomp_replay.types import METHODS, Action, Belief, Decision, GraspRecord, Percept

__all__ = ["PlannerConfig", "decide", "immediate_values"]

STOP_TIE_TOLERANCE = 1e-9  # value gain over stopping below which a POMDP method stops
_STREAM_PARTICLES = 1
_STREAM_SOLVER = 2


def _sub_seed(seed: int, stream: int) -> int:
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFFFFFF, stream])
    return int(ss.generate_state(1, dtype=np.uint64)[0]) & ((1 << 63) - 1)


def immediate_values(table: HypothesisTable, success: np.ndarray, grasps: Sequence[int], task: str,
                     weights: np.ndarray, *, observed_red: bool = False) -> np.ndarray:
    """(len(grasps), n_destinations) expected immediate reward of each grasp and destination.

    Per composition the grasp acts on its object with the highest success probability (as in the
    POMDP's dynamics). Search's red box pays +1 for a fully red object and -1 otherwise, so its
    expectation is p_success (2 P(red) - 1); with ``observed_red`` the object is taken to be red
    as observed (best-segmentation acts on its observation as if it were the truth).
    """
    dests = task_destinations(task)
    out = np.zeros((len(grasps), len(dests)))
    member = table.membership
    rows = np.arange(member.shape[0])
    for i, k in enumerate(grasps):
        m = success[k][None, :] * member
        j = np.argmax(m, axis=1)
        p = m[rows, j]
        for d, dest in enumerate(dests):
            if dest == "off_table":
                v = p
            elif dest == "red_box":
                v = p if observed_red else p * (2.0 * table.p_red[j] - 1.0)
            else:
                v = np.zeros_like(p)
            out[i, d] = float(np.dot(weights, v))
    return out


def _decision(method: str, table: HypothesisTable, candidates: list[Action], values: np.ndarray,
              chosen: int, seed: int, timings: dict[str, float], info: dict) -> Decision:
    action = candidates[chosen]
    grasp = None
    if action.kind == "grasp":
        g = table.geometry[action.target]
        grasp = g.grasp if g is not None else None
    # the grasp of every hypothesis the method valued, so recordings can show them all in 3D
    targets = sorted({a.target for a in candidates if a.kind == "grasp"})
    grasps = {k: geo.grasp for k in targets
              if 0 <= k < len(table.geometry) and (geo := table.geometry[k]) is not None}
    return Decision(method=method, action=action, value=float(values[chosen]),
                    candidates=candidates, values=np.asarray(values, dtype=np.float64),
                    stop=action.kind == "stop", grasp=grasp, timings=timings, seed=int(seed),
                    info=info, hypothesis_grasps=grasps)


def _greedy(method: str, table: HypothesisTable, success: np.ndarray, task: str,
            weights: np.ndarray, grasps: list[int], observed_red: bool) -> tuple[list[Action], np.ndarray, int]:
    dests = task_destinations(task)
    vals = immediate_values(table, success, grasps, task, weights, observed_red=observed_red)
    candidates = [Action.stop()]
    values = [0.0]
    for i, k in enumerate(grasps):
        for d, dest in enumerate(dests):
            if observed_red and dest == "green_box":
                continue  # best-segmentation only puts observed-red objects in the red box
            candidates.append(Action("grasp", int(k), dest))
            values.append(float(vals[i, d]))
    values_arr = np.array(values)
    chosen = int(np.argmax(values_arr))  # stop (index 0) wins ties: no expected gain, no move
    if values_arr[chosen] <= 1e-12:
        chosen = 0
    return candidates, values_arr, chosen


def decide(method: str, belief: Belief, percept: Percept, history: Sequence[GraspRecord],
           task: str, *, config: PlannerConfig = PlannerConfig(), seed: int = 0,
           solver_iterations: int | None = None) -> Decision:
    """Choose the next action with one of the four methods (types.METHODS).

    With ``config.time_budget_s`` set, the POMDP methods plan until the clock says stop and record
    the improvement passes that completed in ``info["iterations"]``; a replay passes that number
    back as ``solver_iterations`` to re-run exactly those passes without a clock (bit for bit).
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    task_destinations(task)
    if not isinstance(config, PlannerConfig):
        raise InputError(f"config must be a PlannerConfig, got {type(config).__name__}")
    if len(belief.weights) != belief.labels.shape[0] or len(belief.composition_hypotheses) != len(belief.weights):
        raise InputError(f"belief has {belief.labels.shape[0]} compositions but "
                         f"{len(belief.weights)} weights / {len(belief.composition_hypotheses)} member lists")
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    table = build_hypothesis_table(percept, belief, history, config)
    if table.n_hypotheses == 0 or table.weights.size == 0:  # nothing on the table to act on
        timings["total"] = time.perf_counter() - t0
        return _decision(method, table, [Action.stop()], np.zeros(1), 0, seed, timings,
                         {"n_hypotheses": table.n_hypotheses, "n_compositions": int(table.weights.size)})
    success = table.root_success()
    timings["tables"] = time.perf_counter() - t0
    info: dict = {"n_hypotheses": table.n_hypotheses, "n_compositions": int(table.weights.size)}
    graspable = [k for k in range(table.n_hypotheses) if success[k].max() > 0]

    if method in ("best-segmentation", "max-utility"):
        t = time.perf_counter()
        if method == "best-segmentation":
            c = belief.most_likely() if table.weights.size else 0
            weights = np.zeros_like(table.weights)
            weights[c] = 1.0
            members = set(int(h) for h in belief.composition_hypotheses[c])
            grasps = [k for k in graspable if k in members]
            if task == "search":
                thr = config.attributes().observed_red_threshold
                grasps = [k for k in grasps if table.p_red[k] > thr]
            info["composition"] = int(c)
            candidates, values, chosen = _greedy(method, table, success, task, weights, grasps,
                                                 observed_red=task == "search")
        else:
            candidates, values, chosen = _greedy(method, table, success, task, table.weights,
                                                 graspable, observed_red=False)
        timings["greedy"] = time.perf_counter() - t
        timings["total"] = time.perf_counter() - t0
        return _decision(method, table, candidates, values, chosen, seed, timings, info)

    # POMDP methods
    from objcomp_replay.planning.ppgi import PPGI  # the generic solver, imported where needed

    t = time.perf_counter()
    restricted = restrict_action_set(success, table.hyp_prob, config.max_grasps)
    timings["action_set"] = time.perf_counter() - t
    info.update({"action_set": list(restricted.grasps), "action_set_value": restricted.value,
                 "action_set_full_value": restricted.full_value,
                 "action_set_ratio": restricted.ratio})
    hidden_prob = hidden_p_red = None
    if method == "pomdp-hallucination":
        if belief.hidden_prob is None:
            raise InputError("pomdp-hallucination needs a belief with hidden_prob "
                             "(estimate the belief with hallucination on)")
        hidden_prob = np.asarray(belief.hidden_prob, dtype=np.float64)
        hidden_p_red = 0.5 if belief.hidden_p_red is None else float(belief.hidden_p_red)
    if not restricted.grasps and hidden_prob is None:
        timings["total"] = time.perf_counter() - t0
        return _decision(method, table, [Action.stop()], np.zeros(1), 0, seed, timings, info)
    model = ManipulationPOMDP(table, task, restricted.grasps, config, hidden_prob=hidden_prob,
                              hidden_p_red=hidden_p_red)
    rng = np.random.default_rng(_sub_seed(seed, _STREAM_PARTICLES))
    drawn = None
    if hidden_prob is not None:
        from objcomp_replay.belief.hallucination import sample_hidden  # one sampler for both stages

        if belief.hidden_p_red is not None:
            drawn = sample_hidden(belief, rng, config.n_particles)
    particles = model.initial_particles(config.n_particles, rng, drawn=drawn)
    t = time.perf_counter()
    planner = PPGI.from_settings(model, config.solver(), seed=_sub_seed(seed, _STREAM_SOLVER))
    if solver_iterations is not None:
        planner = planner.fixed(int(solver_iterations))
    graph = planner.plan(particles)
    timings["solver"] = time.perf_counter() - t
    av = graph.action_values
    # candidates the robot can execute now (revealed-object grasps only exist inside the plan)
    candidates = [a for a in model.actions() if a.kind in ("stop", "grasp")]
    values = np.array([float(av.get(a, np.nan)) for a in candidates])
    if graph.action in candidates:
        chosen = candidates.index(graph.action)
    else:
        chosen = int(np.nanargmax(values)) if np.isfinite(values).any() else 0
    # a move expected to gain nothing over stopping is not worth making (the solver breaks ties
    # at random; the robot should not shuffle objects for no expected reward)
    if not values[chosen] > values[0] + STOP_TIE_TOLERANCE:
        chosen = 0
    stats = graph.stats
    info.update({"graph_value": float(graph.value), "solver_action": getattr(graph.action, "label", str(graph.action)),
                 "iterations": int(stats.iterations) if stats else 0,
                 "improvements": int(stats.improvements) if stats else 0,
                 "stopped_by_budget": bool(stats.stopped_by_budget) if stats else False,
                 "particle_steps": int(stats.particle_steps) if stats else 0})
    timings["total"] = time.perf_counter() - t0
    return _decision(method, table, candidates, values, chosen, seed, timings, info)
