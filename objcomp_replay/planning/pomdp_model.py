"""The manipulation POMDP of §5.2 as a generative model for the PPGI solver.

A state particle is the bytes of one flat int32 array: immutable and hashable, and joining a batch
of them into one (P, D) array or cutting the result back into states are single C-level
operations, so ``step_batch`` is a handful of array operations over all particles instead of a
Python call per particle (np.stack of many small arrays cost more than the dynamics):

==========  =====  ==============================================================================
field       size   meaning
==========  =====  ==============================================================================
comp        1      index of the particle's composition in the belief
loc         H      per hypothesis: -1 not an object of this composition, 0 on the table,
                   1 red box, 2 green box, 3 off the table
attr        H      1 = fully red (sampled from the patches' colour and the occlusion)
hidden      H      object hidden behind the hypothesis: -1 none, 0 hidden, 1 revealed on the
                   table, 2 moved away (hallucination only; all -1 otherwise)
hidden_red  H      1 = that hidden object is fully red
fail_x      K      per offered grasp: hypothesis it last failed on (-1 never, -2 "any": failed in
                   the real history before planning)
fail_occ    K      that hypothesis's occlusion then, x 1e4 (the retry rule compares occlusions)
==========  =====  ==============================================================================

Dynamics (§5.2): a grasp acts on the on-table hypothesis of the particle's composition with the
highest success probability for it; success is quality x occlusion factor, zero when an on-table
object holds a patch in the fingers' path, and zero for a repeat of a failed grasp while the
hypothesis's occlusion is unchanged. A success moves the object, reveals what was hidden behind it
and lowers the occlusion of the objects it covered. The observation is a flat tuple of ints
``(moved, hidden_reading, h1, r1, h2, r2, ...)``, stored as the bytes of that int16 row
(``decode_observation`` gives the tuple back): the moved hypothesis (-1 failure, -2 - h for
the object revealed behind h, -3 stop), the colour reading of a revealed hidden object (-1 none),
and colour readings of the up to ``max_readings`` objects most uncovered by the move, sorted by
hypothesis (-1 padding), each correct with the occlusion-dependent reading accuracy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.planning.attributes import reading_accuracy
from objcomp_replay.planning.config import PlannerConfig
from objcomp_replay.planning.hypotheses import HypothesisTable
from objcomp_replay.planning.success import occlusion_factor
from objcomp_replay.types import TASKS, Action

LOC_NONE, LOC_TABLE, LOC_RED, LOC_GREEN, LOC_OFF = -1, 0, 1, 2, 3
DEST_CODE = {"red_box": LOC_RED, "green_box": LOC_GREEN, "off_table": LOC_OFF}
TASK_DESTINATIONS = {"clearing": ("off_table",), "search": ("red_box", "green_box")}
GRASP_REVEALED = "grasp-revealed"  # action kind: grasp the object revealed behind a moved one
OBS_FAIL, OBS_STOP = -1, -3
OCC_SCALE = 10_000


def task_destinations(task: str) -> tuple[str, ...]:
    if task not in TASKS:
        raise InputError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
    return TASK_DESTINATIONS[task]


class ManipulationPOMDP:
    """Grasp-and-place POMDP over a belief's compositions, for the clearing and search tasks.

    ``grasps`` are the hypothesis indices offered as grasps (the restricted action set); actions
    are stop, then each grasp to each of the task's destinations, then (with hallucination) the
    revealed-object grasps. ``hidden_prob``/``hidden_p_red`` switch hallucination on.
    """

    def __init__(self, table: HypothesisTable, task: str, grasps: Sequence[int],
                 config: PlannerConfig = PlannerConfig(), *, hidden_prob: np.ndarray | None = None,
                 hidden_p_red: float | None = None) -> None:
        self.table = table
        self.task = task
        self.destinations = task_destinations(task)
        self.config = config
        self.attr_params = config.attributes()
        self.success_params = config.success()
        H = table.n_hypotheses
        self.H = H
        self.grasps = [int(k) for k in grasps]
        for k in self.grasps:
            if not 0 <= k < H:
                raise InputError(f"grasp target {k} is not a hypothesis (H = {H})")
        self.K = len(self.grasps)
        self.hallucinate = hidden_prob is not None
        if self.hallucinate:
            hp = np.asarray(hidden_prob, dtype=np.float64)
            if hp.shape != (H,) or not np.all((hp >= 0) & (hp <= 1)):
                raise InputError(f"hidden_prob must be ({H},) probabilities, got shape {hp.shape}")
            self.hidden_prob = hp
            self.hidden_p_red = float(0.5 if hidden_p_red is None else hidden_p_red)
        else:
            self.hidden_prob = np.zeros(H)
            self.hidden_p_red = 0.0
        self.o_loc, self.o_attr, self.o_hid, self.o_hred = 1, 1 + H, 1 + 2 * H, 1 + 3 * H
        self.o_fx, self.o_fo = 1 + 4 * H, 1 + 4 * H + self.K
        self.size = 1 + 4 * H + 2 * self.K
        acts: list[Action] = [Action.stop()]
        self._grasp_of: dict[Action, tuple[int, int]] = {}
        for i, k in enumerate(self.grasps):
            for d in self.destinations:
                a = Action("grasp", k, d)
                acts.append(a)
                self._grasp_of[a] = (i, DEST_CODE[d])
        if self.hallucinate:
            for d in self.destinations:
                acts.append(Action(GRASP_REVEALED, -1, d))
        self._actions = tuple(acts)
        self._prepare()

    # ------------------------------------------------------------------ tables
    def _prepare(self) -> None:
        """Per offered grasp: the hypotheses it can act on, its blockers, the columns it reads."""
        t = self.table
        self.drop_t = np.ascontiguousarray(t.occlusion_drop.T)  # [g, x]: drop of x when g moves
        ok = t.feasible  # repeats are handled per particle: they expire when occlusion changes
        self._cand, self._blk, self._cols, self._reads = [], [], [], []
        for k in self.grasps:
            cand = np.flatnonzero(t.quality[k] > 0) if ok[k] else np.zeros(0, np.int64)
            reads = np.flatnonzero((t.occlusion_drop[:, cand] > 0).any(axis=1)) if cand.size else cand
            cols = np.union1d(np.union1d(cand, reads), [k]).astype(np.int64)
            self._cand.append(cand)
            self._blk.append(np.flatnonzero(t.blockers[k]))
            self._cols.append(cols)
            self._reads.append(reads)
        self._rev_success = float(occlusion_factor(self.attr_params.revealed_occlusion,
                                                   self.success_params))
        self._rev_accuracy = float(reading_accuracy(self.attr_params.revealed_occlusion,
                                                    self.attr_params))
        self._obs_len = 2 + 2 * self.attr_params.max_readings
        if self.H >= np.iinfo(np.int16).max - 2:
            raise InputError(f"too many hypotheses for the observation encoding ({self.H})")
        self._stop_obs = np.array((OBS_STOP,) + (-1,) * (self._obs_len - 1), np.int16).tobytes()

    def actions(self) -> tuple[Action, ...]:
        return self._actions

    # --------------------------------------------------------------- particles
    def initial_particles(self, n: int, rng: np.random.Generator, *, drawn=None) -> list[bytes]:
        """``n`` states drawn from the belief: composition by weight, then colours and hidden objects.

        ``drawn`` takes compositions and hidden objects already sampled elsewhere (the belief
        module's ``sample_hidden``: an object with ``composition`` (n,), ``hidden`` and
        ``hidden_red`` (n, H) boolean arrays), so both stages share one hallucination sampler.
        """
        t = self.table
        C = t.membership.shape[0]
        if C == 0:
            raise InputError("belief holds no compositions")
        H = self.H
        if drawn is not None:
            comp = np.asarray(drawn.composition, dtype=np.int64)
            n = comp.size
            member = t.membership[comp]
            hidden = np.asarray(drawn.hidden, dtype=bool) & member
            hidden_red = np.asarray(drawn.hidden_red, dtype=bool) & hidden
            if hidden.shape != (n, H):
                raise InputError(f"drawn hidden objects must be ({n}, {H}), got {hidden.shape}")
            attr_u = rng.random((n, H))
        else:
            comp = rng.choice(C, size=n, p=t.weights)
            member = t.membership[comp]
            attr_u = rng.random((n, H))
            hidden = member & (rng.random((n, H)) < self.hidden_prob[None, :])
            hidden_red = hidden & (rng.random((n, H)) < self.hidden_p_red)
        S = np.empty((n, self.size), dtype=np.int32)
        S[:, 0] = comp
        S[:, self.o_loc:self.o_loc + H] = np.where(member, LOC_TABLE, LOC_NONE)
        S[:, self.o_attr:self.o_attr + H] = member & (attr_u < t.p_red[None, :])
        if not self.hallucinate:
            hidden = np.zeros_like(hidden)
        S[:, self.o_hid:self.o_hid + H] = np.where(hidden, 0, -1)
        S[:, self.o_hred:self.o_hred + H] = hidden & hidden_red
        g = np.asarray(self.grasps, dtype=np.int64)
        S[:, self.o_fx:self.o_fx + self.K] = np.where(t.repeat[g], -2, -1)[None, :]
        S[:, self.o_fo:self.o_fo + self.K] = np.rint(t.occlusion[g] * OCC_SCALE).astype(np.int32)[None, :]
        return self._split(S)

    # ------------------------------------------------------------- encodings
    def _join(self, states: Sequence[bytes]) -> np.ndarray:
        try:
            buf = b"".join(states)
        except TypeError as exc:
            raise InputError("states of the manipulation POMDP are bytes (initial_particles)") from exc
        if len(buf) != len(states) * self.size * 4:
            raise InputError("a state does not belong to this manipulation POMDP (wrong size)")
        return np.frombuffer(buf, dtype=np.int32).reshape(len(states), self.size).copy()

    def _split(self, S: np.ndarray) -> list[bytes]:
        buf = np.ascontiguousarray(S, dtype=np.int32).tobytes()
        w = self.size * 4
        return [buf[i:i + w] for i in range(0, len(buf), w)]

    def _split_obs(self, obs: np.ndarray) -> list[bytes]:
        buf = np.ascontiguousarray(obs, dtype=np.int16).tobytes()
        w = self._obs_len * 2
        return [buf[i:i + w] for i in range(0, len(buf), w)]

    def state_array(self, state: bytes) -> np.ndarray:
        """The int32 array behind a state."""
        return np.frombuffer(state, dtype=np.int32)

    def decode_observation(self, obs: bytes) -> tuple[int, ...]:
        """An observation as its tuple of ints (moved, hidden_reading, h1, r1, ...)."""
        return tuple(int(v) for v in np.frombuffer(obs, dtype=np.int16))

    def describe(self, state: bytes) -> dict:
        """A readable view of one state (tests, debugging, replay tooltips)."""
        H = self.H
        state = self.state_array(state)
        return {"comp": int(state[0]),
                "loc": state[self.o_loc:self.o_loc + H].copy(),
                "attr": state[self.o_attr:self.o_attr + H].copy(),
                "hidden": state[self.o_hid:self.o_hid + H].copy(),
                "hidden_red": state[self.o_hred:self.o_hred + H].copy(),
                "fail_x": state[self.o_fx:self.o_fx + self.K].copy(),
                "fail_occ": state[self.o_fo:self.o_fo + self.K].copy()}

    # ------------------------------------------------------------------- steps
    def step(self, state: bytes, action: Action, rng: np.random.Generator
             ) -> tuple[bytes, bytes, float, bool]:
        """One step of one state: the batch step on a batch of one (one code path, one model)."""
        ns, obs, rew, term = self.step_batch([state], action, rng)
        return ns[0], obs[0], float(rew[0]), bool(term[0])

    def step_batch(self, states: Sequence[bytes], action: Action, rng: np.random.Generator
                   ) -> tuple[list[bytes], list[bytes], np.ndarray, np.ndarray]:
        """Step every state with the same action (vectorised over the particles)."""
        P = len(states)
        if action.kind == "stop":
            return list(states), [self._stop_obs] * P, np.zeros(P), np.ones(P, dtype=bool)
        if P == 0:
            return [], [], np.zeros(0), np.zeros(0, dtype=bool)
        S = self._join(states)
        if action.kind == GRASP_REVEALED and self.hallucinate:
            obs, rew = self._grasp_revealed(S, DEST_CODE[action.destination], rng)
        elif action in self._grasp_of:
            i, dest = self._grasp_of[action]
            obs, rew = self._grasp(S, i, dest, rng)
        else:
            raise InputError(f"action {action!r} is not an action of this model")
        return self._split(S), self._split_obs(obs), rew, np.zeros(P, dtype=bool)

    def _reward(self, dest: int, red: np.ndarray) -> np.ndarray:
        if dest == LOC_OFF:
            return np.ones(red.shape[0])
        if dest == LOC_RED:
            return np.where(red == 1, 1.0, -1.0)
        return np.zeros(red.shape[0])

    def _grasp(self, S: np.ndarray, i: int, dest: int, rng: np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray]:
        P, H = S.shape[0], self.H
        t, k = self.table, self.grasps[i]
        obs = np.full((P, self._obs_len), -1, dtype=np.int64)
        rew = np.zeros(P)
        u = rng.random(P)  # drawn for every action so streams do not depend on the scene
        cand, cols, reads = self._cand[i], self._cols[i], self._reads[i]
        if cand.size == 0:
            return obs, rew
        loc = S[:, self.o_loc:self.o_loc + H]
        moved = (loc > 0).astype(np.float64)
        occ_cols = np.clip(t.occlusion[cols][None, :] - moved @ self.drop_t[:, cols], 0.0, 1.0)
        pos = {int(c): j for j, c in enumerate(cols)}
        cj = np.array([pos[int(c)] for c in cand])
        occ_c = occ_cols[:, cj]
        p = t.quality[k, cand][None, :] * occlusion_factor(occ_c, self.success_params) \
            * (loc[:, cand] == LOC_TABLE)
        j = np.argmax(p, axis=1)
        r = np.arange(P)
        x = cand[j]
        pb = p[r, j]
        occ_x = occ_c[r, j]
        blk = self._blk[i]
        if blk.size:
            pb = np.where((loc[:, blk] == LOC_TABLE).any(axis=1), 0.0, pb)
        fx = S[:, self.o_fx + i]
        fo = S[:, self.o_fo + i]
        ref = np.where(fx == -2, occ_cols[:, pos[k]], occ_x)
        tol = self.success_params.same_occlusion_tol * OCC_SCALE
        repeat = ((fx == x) | (fx == -2)) & (np.abs(np.rint(ref * OCC_SCALE) - fo) <= tol)
        pb = np.where(repeat, 0.0, pb)
        ok = u < pb
        fail = ~ok
        S[fail, self.o_fx + i] = x[fail]
        S[fail, self.o_fo + i] = np.rint(occ_x[fail] * OCC_SCALE).astype(np.int32)
        rs, xs = r[ok], x[ok]
        if rs.size == 0:
            return obs, rew
        S[rs, self.o_loc + xs] = dest
        rew[rs] = self._reward(dest, S[rs, self.o_attr + xs])
        obs[rs, 0] = xs
        if self.hallucinate:
            hid = S[rs, self.o_hid + xs]
            rev = hid == 0
            if rev.any():
                rr, hx = rs[rev], xs[rev]
                S[rr, self.o_hid + hx] = 1
                truth = S[rr, self.o_hred + hx]
                right = rng.random(rr.size) < self._rev_accuracy
                obs[rr, 1] = np.where(right, truth, 1 - truth)
        R = self.attr_params.max_readings
        if R and reads.size:
            self._readings(S, obs, rs, xs, reads, occ_cols[ok][:, [pos[int(h)] for h in reads]], R, rng)
        return obs, rew

    def _readings(self, S: np.ndarray, obs: np.ndarray, rs: np.ndarray, xs: np.ndarray,
                  reads: np.ndarray, occ_reads: np.ndarray, R: int, rng: np.random.Generator) -> None:
        """Colour readings of the on-table objects whose occlusion the move lowered most."""
        drop = self.drop_t[xs[:, None], reads[None, :]]  # (m, |reads|) drop of each read column
        on = S[rs[:, None], self.o_loc + reads[None, :]] == LOC_TABLE
        score = np.where(on & (drop > 0), drop, 0.0)
        order = np.argsort(-score, axis=1, kind="stable")[:, :R]
        m = np.arange(rs.size)[:, None]
        valid = score[m, order] > 0
        h = np.where(valid, reads[order], np.iinfo(np.int64).max)
        srt = np.argsort(h, axis=1, kind="stable")
        order, valid, h = order[m, srt], valid[m, srt], h[m, srt]
        new_occ = np.clip(occ_reads[m, order] - drop[m, order], 0.0, 1.0)
        acc = reading_accuracy(new_occ, self.attr_params)
        right = rng.random(order.shape) < acc
        hh = np.where(valid, h, 0)
        truth = S[rs[:, None], self.o_attr + hh]
        val = np.where(right, truth, 1 - truth)
        cols = 2 + 2 * np.arange(order.shape[1])
        obs[rs[:, None], cols[None, :]] = np.where(valid, h, -1)
        obs[rs[:, None], cols[None, :] + 1] = np.where(valid, val, -1)

    def _grasp_revealed(self, S: np.ndarray, dest: int, rng: np.random.Generator
                        ) -> tuple[np.ndarray, np.ndarray]:
        P, H = S.shape[0], self.H
        obs = np.full((P, self._obs_len), -1, dtype=np.int64)
        u = rng.random(P)
        avail = S[:, self.o_hid:self.o_hid + H] == 1
        has = avail.any(axis=1)
        rew = np.where(has, 0.0, -self.config.invalid_action_penalty)
        h = np.argmax(avail, axis=1)
        ok = has & (u < self._rev_success)
        rs, hs = np.flatnonzero(ok), h[ok]
        if rs.size:
            S[rs, self.o_hid + hs] = 2
            rew[rs] = self._reward(dest, S[rs, self.o_hred + hs])
            obs[rs, 0] = -2 - hs
        return obs, rew
