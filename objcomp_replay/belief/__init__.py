"""Belief stage (paper section 4): MCMC over object compositions, history weighting, hallucination.

Public entry points::

    sample_compositions(pair_prob, edges, *, n_samples, n_ess, n_start, t_max, seed)
    estimate_belief(percept, history=(), *, success_model=None, hallucinate=False,
                    workspace=Workspace(), params=MCMCParams(), seed=0) -> types.Belief
    build_belief(sample_labels, *, stats=None, seed=0) -> types.Belief   (prior, no history)
    condition_on_history(belief, percept, history, success_model, params) -> types.Belief
    hallucinate(belief, percept, workspace, params) -> types.Belief
    sample_hidden(belief, rng, n_particles) -> HiddenParticles
    hypothesis_occlusion(percept, patch_set) -> float
"""

from .composition import build_belief
from .estimate import estimate_belief
from .hallucination import HiddenParticles, hallucinate, sample_hidden
from .history import GraspSuccessModel, condition_on_history, unique_grasps
from .occlusion import hypothesis_occlusion
from .params import HallucinationParams, HistoryParams, MCMCParams
from .sampler import CompositionSamples, sample_compositions

__all__ = ["CompositionSamples", "GraspSuccessModel", "HallucinationParams", "HiddenParticles",
           "HistoryParams", "MCMCParams", "build_belief", "condition_on_history",
           "estimate_belief", "hallucinate", "hypothesis_occlusion", "sample_compositions",
           "sample_hidden", "unique_grasps"]
