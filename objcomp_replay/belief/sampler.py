"""Algorithms 2 and 3: exact start by coupling from the past, then ESS-controlled sampling.

``sample_compositions`` is the stable interface of ARCHITECTURE.md. Independent groups of the
candidate graph are sampled by separate chains with separate seeds and combined sample by sample:
under the prior the whole-graph chain's stationary law is the product of the groups' laws (each
step touches one group only), so the combination has the same distribution and each group's
chain mixes over its own few connections instead of waiting for the uniform edge choice to
come back to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from . import gibbs
from .graph import adjacency, groups_of, validate_graph
from .params import MCMCParams


@dataclass
class CompositionSamples:
    """Samples of object compositions: one canonical labelling per row, equally weighted."""

    labels: np.ndarray  # (n_samples, n_patches) int32
    weights: np.ndarray  # (n_samples,) float64, uniform
    stats: dict[str, Any] = field(default_factory=dict)
    states: list[np.ndarray] = field(default_factory=list)  # per group (n_samples, m_g) uint8 deltas
    group_edges: list[np.ndarray] = field(default_factory=list)  # per group indices into edges


@dataclass
class _Kernel:
    """The arrays the numba kernels need for one (sub)graph, in local patch numbering."""

    n: int
    eu: np.ndarray
    ev: np.ndarray
    ptr: np.ndarray
    nbr: np.ndarray
    eid: np.ndarray
    lr: np.ndarray  # log(P(c = 0) / P(c = 1)) per patch pair


def _kernel(pair_prob: np.ndarray, edges: np.ndarray) -> _Kernel:
    n = pair_prob.shape[0]
    ptr, nbr, eid = adjacency(n, edges)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.log1p(-pair_prob) - np.log(pair_prob)
    lr[~np.isfinite(lr)] = 0.0  # only the diagonal (never used) can be degenerate
    return _Kernel(n, np.ascontiguousarray(edges[:, 0]), np.ascontiguousarray(edges[:, 1]),
                   ptr, nbr, eid, np.ascontiguousarray(lr))


def sample_group(k: _Kernel, m: int, params: MCMCParams, rng: np.random.Generator
                 ) -> tuple[np.ndarray, dict[str, Any]]:
    """Algorithms 3 then 2 for one group (compiled as one call: ``gibbs.algorithms_2_3``).

    CFTP: start states all connected, all disconnected and N_start - 2 random ones (each
    connection on with ``random_start_p_on``), fixed across doublings; T = 2, 4, 8, ...; the
    numbers of times -T/2..-1 are reused when T doubles, only the older half is drawn fresh, as
    coupling from the past requires; it stops when every start has reached the same state at time
    0, or at T_max (then the all-connected start's state is used and ``cftp_coalesced`` is False).

    Sampling follows the pseudocode's counting: H starts as the CFTP state (t = 1); each round
    fills H up to T samples and doubles T; the minimum ESS over connections is tested after each
    round, so at most T_max / 2 samples are drawn unless CFTP itself ended at T_max, in which
    case one round of T samples still runs (H would otherwise be the single CFTP state). H is
    then pruned evenly to |H| by taking samples floor(k * len(H) / |H|), k = 0..|H|-1 (repeats
    only when len(H) < |H|).
    """
    states, coalesced, cftp_T, ess_min, t, spent = gibbs.algorithms_2_3(
        rng, m, params.n_start, params.random_start_p_on, params.t_max, params.n_ess,
        params.n_samples, params.dedup_every, k.eu, k.ev, k.ptr, k.nbr, k.eid, k.lr)
    stats = {"cftp_coalesced": bool(coalesced), "cftp_T": int(cftp_T), "ess_min": float(ess_min),
             "n_steps": int(t), "cftp_steps": int(spent), "n_edges": int(m)}
    return states, stats


def _check_params(params: MCMCParams) -> None:
    if params.n_samples < 1:
        raise InputError(f"n_samples must be >= 1, got {params.n_samples}")
    if params.n_ess < 1:
        raise InputError(f"n_ess must be >= 1, got {params.n_ess}")
    if params.n_start < 2:
        raise InputError(f"n_start must be >= 2 (all-on and all-off starts), got {params.n_start}")
    if params.t_max < 2:
        raise InputError(f"t_max must be >= 2, got {params.t_max}")
    if params.dedup_every < 1:
        raise InputError(f"dedup_every must be >= 1, got {params.dedup_every}")
    if not 0.0 <= params.random_start_p_on <= 1.0:
        raise InputError("random_start_p_on must lie in [0, 1]")


def group_seeds(seed: int, n_groups: int) -> list[np.random.Generator]:
    """One generator per group, derived from (seed, group index): groups do not share numbers."""
    return [np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFFFFFF, g]))
            for g in range(n_groups)]


def sample_compositions(pair_prob: np.ndarray, edges: np.ndarray, *, n_samples: int = 2000,
                        n_ess: int = 200, n_start: int = 100, t_max: int = 131072, seed: int = 0,
                        params: MCMCParams | None = None) -> CompositionSamples:
    """Sample object compositions by Algorithms 1-3 (stable interface, see ARCHITECTURE.md).

    ``params`` (optional) overrides the keyword figures and sets the less common knobs
    (``factorise_groups=False`` runs one chain over the whole graph, for checking).
    ``stats``: cftp_coalesced (all groups), cftp_T (max), ess_min (min), n_steps and cftp_steps
    (sums), n_groups, and ``groups``: the same figures per group with its patches.
    """
    if params is None:
        params = MCMCParams(n_samples=int(n_samples), n_ess=int(n_ess), n_start=int(n_start),
                            t_max=int(t_max))
    _check_params(params)
    p, e = validate_graph(pair_prob, edges)
    n = p.shape[0]
    labels_of = groups_of(n, e)
    if params.factorise_groups:
        n_groups = int(labels_of.max()) + 1 if n else 0
        members = [np.flatnonzero(labels_of == g) for g in range(n_groups)]
    else:
        members = [np.arange(n)] if n else []
    rngs = group_seeds(seed, len(members))
    labels = np.zeros((params.n_samples, n), np.int32)
    per_group: list[dict[str, Any]] = []
    states_out: list[np.ndarray] = []
    edges_out: list[np.ndarray] = []
    offset = 0
    for g, (patches, rng) in enumerate(zip(members, rngs)):
        local = np.full(n, -1, np.int64)
        local[patches] = np.arange(len(patches))
        if not params.factorise_groups:
            in_group = np.arange(len(e))
        else:
            in_group = np.flatnonzero(labels_of[e[:, 0]] == g) if len(e) else np.zeros(0, np.int64)
        ge = local[e[in_group]] if len(in_group) else np.zeros((0, 2), np.int64)
        m = len(ge)
        if m == 0:
            st = np.zeros((params.n_samples, 0), np.uint8)
            stats = {"cftp_coalesced": True, "cftp_T": 0, "ess_min": float("inf"), "n_steps": 0,
                     "cftp_steps": 0, "n_edges": 0}
        else:
            kern = _kernel(np.ascontiguousarray(p[np.ix_(patches, patches)]), ge)
            st, stats = sample_group(kern, m, params, rng)
        sub = gibbs.components_batch(st, len(patches), np.ascontiguousarray(ge[:, 0]),
                                     np.ascontiguousarray(ge[:, 1]))
        labels[:, patches] = sub + offset  # disjoint label ranges; canonicalised once below
        offset += len(patches)
        stats["patches"] = patches.tolist()
        per_group.append(stats)
        states_out.append(st)
        edges_out.append(in_group)
    if n:
        labels = _canonical_rows(labels)
    sampled = [s for s in per_group if s["n_edges"] > 0]
    stats_all: dict[str, Any] = {
        "cftp_coalesced": all(s["cftp_coalesced"] for s in per_group),
        "cftp_T": max((s["cftp_T"] for s in per_group), default=0),
        "ess_min": min((s["ess_min"] for s in sampled), default=float("inf")),
        "n_steps": sum(s["n_steps"] for s in per_group),
        "cftp_steps": sum(s["cftp_steps"] for s in per_group),
        "n_groups": len(per_group),
        "factorised": bool(params.factorise_groups),
        "groups": per_group,
        "params": {"n_samples": params.n_samples, "n_ess": params.n_ess,
                   "n_start": params.n_start, "t_max": params.t_max},
        "seed": int(seed),
    }
    weights = np.full(params.n_samples, 1.0 / params.n_samples)
    return CompositionSamples(labels, weights, stats_all, states_out, edges_out)


def _canonical_rows(labels: np.ndarray) -> np.ndarray:
    """Renumber labels by first appearance per row (compiled; rows of any non-negative labels)."""
    return gibbs.canonical_rows(np.ascontiguousarray(labels, dtype=np.int64))
