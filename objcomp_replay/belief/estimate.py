"""One belief estimate from one percept: sample, collapse, condition on the history, hallucinate."""

from __future__ import annotations

import time
from collections.abc import Sequence

from ..errors import InputError
from ..types import Belief, GraspRecord, Percept, Workspace
from .composition import build_belief
from .hallucination import hallucinate as add_hidden
from .history import GraspSuccessModel, condition_on_history
from .params import HallucinationParams, HistoryParams, MCMCParams
from .sampler import sample_compositions


def estimate_belief(percept: Percept, history: Sequence[GraspRecord] = (), *,
                    success_model: GraspSuccessModel | None = None, hallucinate: bool = False,
                    workspace: Workspace = Workspace(), params: MCMCParams = MCMCParams(),
                    seed: int = 0, history_params: HistoryParams = HistoryParams(),
                    hallucination_params: HallucinationParams = HallucinationParams()) -> Belief:
    """The belief over compositions of ``percept``'s patches given the grasp ``history``.

    ``seed`` fully determines the result (pass ``seeding.stage_seed(episode, step, "belief")``).
    ``stats`` gathers the sampler's figures, the history summary and, with ``hallucinate``,
    the volumes behind the hidden-object probabilities; ``stats["timings"]`` has seconds per part.
    """
    if not isinstance(percept, Percept):
        raise InputError(f"estimate_belief needs a Percept, got {type(percept).__name__}")
    t0 = time.perf_counter()
    res = sample_compositions(percept.pair_prob, percept.edges, seed=seed, params=params)
    t1 = time.perf_counter()
    belief = build_belief(res.labels, stats=res.stats, seed=seed)
    belief = condition_on_history(belief, percept, list(history), success_model, history_params)
    t2 = time.perf_counter()
    if hallucinate:
        belief = add_hidden(belief, percept, workspace, hallucination_params)
    t3 = time.perf_counter()
    belief.stats["timings"] = {"mcmc": t1 - t0, "history": t2 - t1, "hallucination": t3 - t2}
    return belief
