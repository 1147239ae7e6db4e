"""Invariants of the manipulation POMDP: rewards, locations, observations, step vs step_batch."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
from objcomp_replay.planning.manipulation.pomdp_model import (GRASP_REVEALED, LOC_GREEN, LOC_NONE, LOC_OFF,
                                                 LOC_RED, LOC_TABLE, OCC_SCALE, ManipulationPOMDP)
from objcomp_replay.planning.manipulation.success import SuccessParams, success_probability
from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_belief, make_percept
from objcomp_replay.types import Action


def pile():
    """Five patches: a tall blue block leaning on a red block, a red/blue pair, a loose box."""
    boxes = [BoxPatch(-0.10, -0.02, -0.05, 0.02, 0.06, 0.05),
             BoxPatch(-0.05, -0.015, -0.02, 0.015, 0.03, 0.95),
             BoxPatch(0.00, -0.02, 0.03, 0.02, 0.04, 0.9),
             BoxPatch(0.03, -0.02, 0.06, 0.02, 0.04, 0.1),
             BoxPatch(0.10, 0.05, 0.14, 0.08, 0.03, 0.5)]
    belief = make_belief([[0, 1, 2, 3, 4], [0, 0, 2, 3, 4], [0, 1, 2, 2, 4], [0, 0, 2, 2, 4]],
                         [0.4, 0.2, 0.3, 0.1])
    belief.hidden_prob = np.linspace(0.2, 0.6, len(belief.hypotheses))
    belief.hidden_p_red = 0.6
    return make_percept(boxes), belief


def model_for(task: str, hallucinate: bool = False) -> ManipulationPOMDP:
    pc, belief = pile()
    table = build_hypothesis_table(pc, belief)
    kw = dict(hidden_prob=belief.hidden_prob, hidden_p_red=belief.hidden_p_red) if hallucinate else {}
    return ManipulationPOMDP(table, task, range(table.n_hypotheses), PlannerConfig(), **kw)


def final_score(model: ManipulationPOMDP, state: bytes) -> float:
    d = model.describe(state)
    """Reward due for the visible hypotheses, from where the state says they are."""
    if model.task == "clearing":
        return float((d["loc"] == LOC_OFF).sum())
    red_in = d["loc"] == LOC_RED
    return float((red_in & (d["attr"] == 1)).sum() - (red_in & (d["attr"] == 0)).sum())


def hidden_score(model: ManipulationPOMDP, state: bytes, boxes: np.ndarray) -> float:
    """Reward due for moved hidden objects (``boxes``: destination code of each, per hypothesis)."""
    d = model.describe(state)
    gone = d["hidden"] == 2
    if model.task == "clearing":
        return float(gone.sum())
    red_in = gone & (boxes == LOC_RED)
    return float((red_in & (d["hidden_red"] == 1)).sum() - (red_in & (d["hidden_red"] == 0)).sum())


@pytest.mark.parametrize("task,hallucinate", [("clearing", False), ("search", False),
                                              ("search", True), ("clearing", True)])
def test_random_rollouts_keep_the_invariants(task: str, hallucinate: bool) -> None:
    model = model_for(task, hallucinate)
    rng = np.random.default_rng(3)
    states = model.initial_particles(200, rng)
    acts = [a for a in model.actions() if a.kind != "stop"]
    pick = np.random.default_rng(100)
    start = [model.describe(s) for s in states]
    totals = np.zeros(len(states))
    penalties = np.zeros(len(states))
    hidden_dest = np.full((len(states), model.H), -1)
    prev = start
    for step in range(8):
        if step in (0, 4):
            a = acts[-1]  # with hallucination: a revealed-object grasp, inapplicable at first
        elif step in (1, 2):
            a = acts[step - 1]  # a real move of the first hypothesis (red box in search)
        else:
            a = acts[int(pick.integers(len(acts)))]
        ns, obs, rew, term = model.step_batch(states, a, rng)
        assert len(ns) == len(obs) == rew.size == term.size == len(states) and not term.any()
        totals += rew
        for i, (s, o) in enumerate(zip(ns, obs)):
            d = model.describe(s)
            p = prev[i]
            o = model.decode_observation(o)
            hash(obs[i])
            assert d["comp"] == start[i]["comp"]
            # objects outside the composition stay outside; a moved object never reappears
            assert np.array_equal(d["loc"] == LOC_NONE, start[i]["loc"] == LOC_NONE)
            assert not np.any((p["loc"] > 0) & (d["loc"] != p["loc"]))
            changed = np.flatnonzero(d["loc"] != p["loc"])
            hid_changed = np.flatnonzero((d["hidden"] == 2) & (p["hidden"] != 2))
            if o[0] >= 0:  # observed move: exactly that hypothesis left the table
                assert changed.tolist() == [o[0]] and p["loc"][o[0]] == LOC_TABLE
                assert d["loc"][o[0]] == {"off_table": LOC_OFF, "red_box": LOC_RED,
                                          "green_box": LOC_GREEN}[a.destination]
                if p["hidden"][o[0]] == 0:
                    assert d["hidden"][o[0]] == 1 and o[1] in (0, 1)
                else:
                    assert o[1] == -1
                for h, r in zip(o[2::2], o[3::2]):
                    if h >= 0:  # readings are of objects of this composition still on the table
                        assert d["loc"][h] == LOC_TABLE and r in (0, 1)
            elif o[0] == -1:  # failure: nothing moved, nothing read
                assert changed.size == 0 and hid_changed.size == 0 and set(o[1:]) == {-1}
                assert rew[i] in (0.0, -model.config.invalid_action_penalty)
                penalties[i] += rew[i]
            else:  # a revealed hidden object was moved
                assert a.kind == GRASP_REVEALED and hid_changed.tolist() == [-2 - o[0]]
                assert p["hidden"][-2 - o[0]] == 1 and changed.size == 0
                hidden_dest[i, -2 - o[0]] = {"off_table": LOC_OFF, "red_box": LOC_RED,
                                             "green_box": LOC_GREEN}[a.destination]
            if task == "clearing":
                assert rew[i] in (0.0, 1.0, -model.config.invalid_action_penalty)
        states, prev = ns, [model.describe(s) for s in ns]
    due = np.array([final_score(model, s) + hidden_score(model, s, hidden_dest[i])
                    for i, s in enumerate(states)])
    assert np.allclose(totals, due + penalties)
    assert due.any()
    assert penalties.any() == hallucinate  # only revealed-object grasps can be inapplicable


def test_stop_is_terminal_and_free() -> None:
    model = model_for("search")
    states = model.initial_particles(10, np.random.default_rng(0))
    ns, obs, rew, term = model.step_batch(states, Action.stop(), np.random.default_rng(0))
    assert ns == states and term.all() and not rew.any() and len(set(obs)) == 1


def test_same_seed_same_result_and_inputs_untouched() -> None:
    model = model_for("search", True)
    a = [x for x in model.actions() if x.kind == "grasp"][2]
    s1 = model.initial_particles(50, np.random.default_rng(7))
    s2 = model.initial_particles(50, np.random.default_rng(7))
    assert s1 == s2
    copy = list(s1)
    r1 = model.step_batch(s1, a, np.random.default_rng(1))
    r2 = model.step_batch(s2, a, np.random.default_rng(1))
    assert r1[0] == r2[0] and r1[1] == r2[1] and np.array_equal(r1[2], r2[2])
    assert s1 == copy


def test_step_and_step_batch_have_the_same_distribution() -> None:
    model = model_for("search")
    state = model.initial_particles(1, np.random.default_rng(11))[0]
    d = model.describe(state)
    k = int(np.flatnonzero(d["loc"] == LOC_TABLE)[0])
    a = Action("grasp", k, "green_box")
    n = 3000
    rng = np.random.default_rng(5)
    single = [model.step(state, a, rng) for _ in range(n)]
    batch = model.step_batch([state] * n, a, np.random.default_rng(6))
    p1 = np.mean([model.decode_observation(o)[0] >= 0 for _, o, _, _ in single])
    p2 = np.mean([model.decode_observation(o)[0] >= 0 for o in batch[1]])
    assert 0.05 < p1 < 0.99
    assert abs(p1 - p2) < 4.0 * np.sqrt(p1 * (1 - p1) * 2 / n)
    vals1 = sorted({(o, r) for _, o, r, _ in single})
    vals2 = sorted(set(zip(batch[1], batch[2].tolist())))
    assert set(vals1) == set(vals2)


def test_a_failed_grasp_cannot_succeed_again_until_occlusion_changes() -> None:
    model = model_for("clearing")
    rng = np.random.default_rng(2)
    states = model.initial_particles(400, rng)
    a = Action("grasp", 1, "off_table")  # the red block, occluded by the tall blue one
    ns, obs, _, _ = model.step_batch(states, a, rng)
    failed = [s for s, o in zip(ns, obs) if model.decode_observation(o)[0] == -1]
    assert failed
    again = model.step_batch(failed, a, rng)
    assert all(model.decode_observation(o)[0] == -1 for o in again[1])
    # move the occluder (hypothesis 0 = patch 0 alone) away, then the grasp may succeed again
    top = Action("grasp", 0, "off_table")
    moved, obs2, _, _ = model.step_batch(failed * 5, top, rng)
    cleared = [s for s, o, f in zip(moved, obs2, failed * 5)
               if model.decode_observation(o)[0] == 0]
    assert cleared
    retry = model.step_batch(cleared, a, rng)
    assert any(model.decode_observation(o)[0] >= 0 for o in retry[1])


def test_revealed_hidden_objects_can_be_collected() -> None:
    model = model_for("search", True)
    rng = np.random.default_rng(4)
    states = model.initial_particles(400, rng)
    grab = Action(GRASP_REVEALED, -1, "red_box")
    _, obs, rew, _ = model.step_batch(states, grab, rng)
    assert np.allclose(rew, -model.config.invalid_action_penalty)  # nothing revealed yet
    ns, obs, rew, _ = model.step_batch(states, Action("grasp", 0, "green_box"), rng)
    revealed = [s for s, o in zip(ns, obs) if model.decode_observation(o)[1] >= 0]
    assert revealed
    _, obs, rew, _ = model.step_batch(revealed, grab, rng)
    moved = np.array([model.decode_observation(o)[0] <= -2 for o in obs])
    assert moved.mean() > 0.2 and set(rew[moved].tolist()) <= {1.0, -1.0}


def test_bad_inputs() -> None:
    pc, belief = pile()
    table = build_hypothesis_table(pc, belief)
    with pytest.raises(InputError):
        ManipulationPOMDP(table, "sorting", [0])
    with pytest.raises(InputError):
        ManipulationPOMDP(table, "search", [99])
    model = ManipulationPOMDP(table, "search", [0])
    with pytest.raises(InputError):
        model.step_batch([b"xx"], Action("grasp", 0, "red_box"), np.random.default_rng(0))
    with pytest.raises(InputError):
        model.step_batch(model.initial_particles(1, np.random.default_rng(0)),
                         Action("grasp", 1, "red_box"), np.random.default_rng(0))


def test_a_state_whose_composition_is_not_in_the_belief_is_refused() -> None:
    # the kernel's scans are cut per composition: an index outside the belief must not be read
    pc, belief = pile()
    model = ManipulationPOMDP(build_hypothesis_table(pc, belief), "search", [0])
    S = model.states_array(model.initial_particles(3, np.random.default_rng(0)))
    grasp = next(i for i, a in enumerate(model.actions()) if a.kind == "grasp")
    for bad in (-1, model.table.membership.shape[0]):
        T = S.copy()
        T[1, 0] = bad
        with pytest.raises(InputError, match=f"state 1 holds composition {bad}"):
            model.step_array(T, np.full(3, grasp), np.random.default_rng(0))
        with pytest.raises(InputError, match="composition"):
            model.step_batch(model._split(T), model.actions()[grasp], np.random.default_rng(0))


def test_a_blocked_grasp_waits_for_its_blocker_and_leaves_no_failure_behind() -> None:
    boxes = [BoxPatch(-0.04, -0.015, 0.04, 0.015, 0.03),  # bottom object
             BoxPatch(-0.01, 0.005, 0.01, 0.03, 0.07)]  # taller object over one of its contacts
    pc = make_percept(boxes)
    table = build_hypothesis_table(pc, make_belief([[0, 1]]))
    model = ManipulationPOMDP(table, "clearing", [0, 1], PlannerConfig())
    rng = np.random.default_rng(0)
    states = model.initial_particles(300, rng)
    bottom, top = Action("grasp", 0, "off_table"), Action("grasp", 1, "off_table")
    ns, obs, rew, _ = model.step_batch(states, bottom, rng)
    assert not rew.any() and ns == states  # blocked: no move, no failure recorded
    ns, obs, _, _ = model.step_batch(states, top, rng)
    cleared = [s for s, o in zip(ns, obs) if model.decode_observation(o)[0] == 1]
    _, _, rew, _ = model.step_batch(cleared, bottom, rng)
    assert rew.mean() > 0.5


@pytest.mark.parametrize("task,hallucinate", [("clearing", False), ("search", True)])
def test_step_array_with_mixed_actions_is_the_grouped_step_batch(task: str, hallucinate: bool) -> None:
    """One compiled call per layer (step_array) gives every row exactly what one step_batch call per
    action group gives it, random numbers included: the solver's two paths plan alike."""
    model = model_for(task, hallucinate)
    states = model.initial_particles(300, np.random.default_rng(11))
    # walk a few layers so that failures, moved and revealed objects are in the states
    pick = np.random.default_rng(12)
    S = model.states_array(states)
    for layer in range(4):
        acts = pick.integers(0, len(model.actions()), size=S.shape[0])
        rng_a, rng_b = np.random.default_rng(layer), np.random.default_rng(layer)
        NS, codes, rew, term = model.step_array(S, acts, rng_a)
        rows = list(S)
        for ai in np.unique(acts):  # the reference: increasing action index, array order within
            sel = np.flatnonzero(acts == ai)
            ns, obs, r, t = model.step_batch([rows[i].tobytes() for i in sel], model.actions()[ai], rng_b)
            for j, i in enumerate(sel):
                assert ns[j] == NS[i].tobytes()
                assert obs[j] == model.observation(int(codes[i]))
                assert r[j] == rew[i] and t[j] == term[i]
        assert rng_a.random() == rng_b.random()  # both paths drew the same amount
        S = NS
    with pytest.raises(InputError, match="action index"):
        model.step_array(S[:2], np.array([0, len(model.actions())]), np.random.default_rng(0))


def reference_grasp(model: ManipulationPOMDP, row: np.ndarray, slot: int, dest: int, u: float,
                    u_hid: float, u_read: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """§5.2's grasp written plainly, one particle (the compiled kernel's shortcuts must agree)."""
    from objcomp_replay.planning.manipulation.pomdp_kernel import ATTR_BIT, HID_SHIFT, HRED_BIT, LOC_MASK

    H, t, sp, ap = model.H, model.table, model.success_params, model.attr_params
    row = row.copy()
    obs = np.full(model._obs_len, -1, np.int16)
    code = row[1:1 + H].astype(np.int64)
    moved = [g for g in range(H) if (code[g] & LOC_MASK) > 1]

    def occ(h: int) -> float:
        o = t.occlusion[h]
        for g in moved:
            o -= t.occlusion_drop[h, g]
        return min(max(o, 0.0), 1.0)

    k = model.grasps[slot]
    best, pb, bocc = -1, 0.0, 0.0
    for x in model._cand[slot]:  # candidate order, the first of equals
        if (code[x] & LOC_MASK) == 1:
            pr = success_probability(t.quality[k, x], occ(x), sp)
            if pr > pb:
                best, pb, bocc = int(x), pr, occ(x)
    if best < 0 or any((code[b] & LOC_MASK) == 1 for b in model._blk[slot]):
        return row, obs, 0.0
    fx = row[model.o_fx + slot]
    if fx in (-2, best):
        ref = occ(k) if fx == -2 else bocc
        if abs(round(ref * OCC_SCALE) - row[model.o_fo + slot]) <= sp.same_occlusion_tol * OCC_SCALE:
            pb = 0.0
    if not u < pb:
        row[model.o_fx + slot], row[model.o_fo + slot] = best, int(round(bocc * OCC_SCALE))
        return row, obs, 0.0
    row[1 + best] = (code[best] & ~LOC_MASK) | (dest + 1)
    red = (code[best] & ATTR_BIT) != 0
    reward = 1.0 if dest == LOC_OFF else (1.0 if red else -1.0) if dest == LOC_RED else 0.0
    obs[0] = best
    if model.hallucinate and ((code[best] >> HID_SHIFT) & 3) == 1:
        row[1 + best] = (row[1 + best] & ~(3 << HID_SHIFT)) | (2 << HID_SHIFT)
        truth = int((code[best] & HRED_BIT) != 0)
        obs[1] = truth if u_hid < model._rev_accuracy else 1 - truth
    up = [(t.occlusion_drop[h, best], h) for h in range(H)
          if t.occlusion_drop[h, best] > 0 and (code[h] & LOC_MASK) == 1]
    up.sort(key=lambda v: (-v[0], v[1]))  # most uncovered first, lower index among equals
    for j, (_, h) in enumerate(sorted(up[:ap.max_readings], key=lambda v: v[1])):
        o = max(occ(h) - t.occlusion_drop[h, best], 0.0)
        acc = 1.0 - 0.5 * np.exp(ap.obs_a + ap.obs_b * 100.0 * (1.0 - o))
        truth = int((code[h] & ATTR_BIT) != 0)
        obs[2 + 2 * j], obs[3 + 2 * j] = h, truth if u_read[j] < acc else 1 - truth
    return row, obs, reward



def test_kernel_success_is_success_probability_on_random_inputs() -> None:
    """The kernel's success numbers are success.py's: exactly ``success_probability`` for random
    qualities, occlusions and success parameters, in the per-candidate table and in the formula
    the step loop applies after moves (so an edit of success.py cannot leave the POMDP behind)."""
    from objcomp_replay.planning.manipulation.pomdp_kernel import _success, unoccluded_success

    rng = np.random.default_rng(5)
    for _ in range(20):
        params = SuccessParams(p_max=float(rng.uniform(0.05, 1.0)),
                               occlusion_decay=float(rng.uniform(0.0, 4.0)),
                               quality_exponent=float(rng.choice([1.0, rng.uniform(0.05, 1.0)])))
        n_slots, H = int(rng.integers(1, 6)), int(rng.integers(1, 30))
        quality = rng.random((n_slots, H))
        quality[rng.random((n_slots, H)) < 0.2] = 1.0
        occ0 = rng.random(H)
        occ0[rng.random(H) < 0.2] = 0.0
        cand = [np.sort(rng.choice(H, size=int(rng.integers(0, H + 1)), replace=False))
                for _ in range(n_slots)]
        flat = np.concatenate(cand).astype(np.int64)
        off = np.concatenate([[0], np.cumsum([c.size for c in cand])]).astype(np.int64)
        got = unoccluded_success(flat, off, quality, params.p_max, params.occlusion_decay,
                                 params.quality_exponent, occ0)
        want = np.concatenate([success_probability(quality[i, c], occ0[c], params)
                               for i, c in enumerate(cand)])
        assert np.array_equal(got, want)
        for q, o in zip(rng.random(50), rng.random(50)):
            assert _success(q, o, params.p_max, params.occlusion_decay,
                            params.quality_exponent) == success_probability(q, o, params)


def clutter_model(task: str, hallucinate: bool) -> ManipulationPOMDP:
    """A 4x2 synthetic pile and its sampled belief (about 40 overlapping hypotheses, so moves
    change other candidates' occlusion and ties and blockers occur)."""
    from objcomp_replay.belief import estimate_belief
    from objcomp_replay.planning.manipulation import HistorySuccessModel
    from objcomp_replay.planning.manipulation.action_set import restrict_action_set
    from objcomp_replay.planning.manipulation.synthetic import pile as synthetic_pile
    from objcomp_replay.types import Workspace

    boxes, pair = synthetic_pile(4, 2, seed=0)
    pc = make_percept(boxes, pair_prob=pair)
    belief = estimate_belief(pc, [], success_model=HistorySuccessModel(), hallucinate=True,
                             workspace=Workspace(), seed=0)
    cfg = PlannerConfig()
    table = build_hypothesis_table(pc, belief, [], cfg)
    grasps = restrict_action_set(table.root_success(), table.hyp_prob, cfg.max_grasps).grasps
    kw = dict(hidden_prob=belief.hidden_prob, hidden_p_red=belief.hidden_p_red) if hallucinate else {}
    return ManipulationPOMDP(table, task, grasps, cfg, **kw)


@pytest.mark.parametrize("task,hallucinate,pile_kind", [("clearing", False, "small"),
                                                        ("search", True, "small"),
                                                        ("search", True, "clutter"),
                                                        ("clearing", False, "clutter")])
def test_compiled_grasp_is_the_plain_rule(task: str, hallucinate: bool, pile_kind: str) -> None:
    model = model_for(task, hallucinate) if pile_kind == "small" else clutter_model(task, hallucinate)
    S = model.states_array(model.initial_particles(400, np.random.default_rng(21)))
    grasps = [i for i, a in enumerate(model.actions()) if a.kind == "grasp"]
    pick = np.random.default_rng(22)
    R = max(model.attr_params.max_readings, 1)
    checked = moved_rows = rechosen = 0
    for layer in range(5):
        ai = grasps[int(pick.integers(len(grasps)))]
        slot, dest = model._grasp_of[model.actions()[ai]]
        U = np.random.default_rng(layer).random(S.shape[0] * (2 + R))
        NS, codes, rew, _ = model.step_array(S, np.full(S.shape[0], ai), np.random.default_rng(layer))
        P = S.shape[0]
        for p in range(P):
            row, obs, r = reference_grasp(model, S[p], slot, dest, U[p], U[P + p],
                                          U[2 * P + p * R:2 * P + (p + 1) * R])
            assert np.array_equal(row, NS[p]) and r == rew[p]
            assert obs.tobytes() == model.observation(int(codes[p]))
            checked += 1
            moved_rows += int(any((S[p, 1:1 + model.H] & 7) > 1))
            rechosen += int(obs[0] >= 0 and moved_rows and any(
                model.table.occlusion_drop[obs[0], g] != 0 for g in np.flatnonzero((S[p, 1:1 + model.H] & 7) > 1)))
        # walk on with random actions so that later layers see moved and failed hypotheses
        S, *_ = model.step_array(NS, pick.integers(1, len(model.actions()), P), np.random.default_rng(99))
    assert checked == 2000 and moved_rows > 500
    if pile_kind == "clutter":  # grasps of objects whose occlusion an earlier move changed
        assert rechosen > 50, rechosen
