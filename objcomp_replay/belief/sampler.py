"""Algorithms 2 and 3: exact start by coupling from the past, then ESS-controlled sampling.

``sample_compositions`` is the stable interface of docs/architecture.md. Independent groups of the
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

from . import cftp
from .labelling import canonical_rows
from .graph import adjacency, validate_graph_groups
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
    if not (np.isfinite(params.pair_logit_scale) and params.pair_logit_scale > 0.0):
        raise InputError(f"pair_logit_scale must be a positive number, got {params.pair_logit_scale}")
    if not 0.0 <= params.random_start_p_on <= 1.0:
        raise InputError("random_start_p_on must lie in [0, 1]")


_MASK64 = 0xFFFFFFFFFFFFFFFF


def group_seeds(seed: int, n_groups: int) -> list[np.random.Generator]:
    """One generator per group, derived from (seed, group index): groups do not share numbers."""
    return [np.random.default_rng(np.random.SeedSequence([int(seed) & _MASK64, g]))
            for g in range(n_groups)]


def sample_compositions(pair_prob: np.ndarray, edges: np.ndarray, *, n_samples: int = 2000,
                        n_ess: int = 200, n_start: int = 100, t_max: int = 131072, seed: int = 0,
                        params: MCMCParams | None = None) -> CompositionSamples:
    """Sample object compositions by Algorithms 1-3 (stable interface, see docs/architecture.md).

    ``params`` (optional) overrides the keyword figures and sets the less common knobs
    (``factorise_groups=False`` runs one chain over the whole graph, for checking).
    ``stats``: cftp_coalesced (all groups), cftp_T (max), ess_min (min), n_steps and cftp_steps
    (sums), n_groups, and ``groups``: the same figures per group with its patches.
    """
    if params is None:
        params = MCMCParams(n_samples=int(n_samples), n_ess=int(n_ess), n_start=int(n_start),
                            t_max=int(t_max))
    _check_params(params)
    p, e, labels_of = validate_graph_groups(pair_prob, edges)
    n = p.shape[0]
    if params.factorise_groups:
        n_groups = int(labels_of.max()) + 1 if n else 0
    else:
        n_groups = 1 if n else 0
    # one flat layout of all groups (patches and edges in group order, local edge numbering)
    # that the compiled code reads: per-group Python plumbing used to cost more than sampling
    # a small group
    if params.factorise_groups:
        pptr = np.zeros(n_groups + 1, np.int64)
        np.cumsum(np.bincount(labels_of, minlength=n_groups), out=pptr[1:])
        porder = np.argsort(labels_of, kind="stable")
        edge_group = labels_of[e[:, 0]]
        eorder = np.argsort(edge_group, kind="stable")
        eptr = np.zeros(n_groups + 1, np.int64)
        np.cumsum(np.bincount(edge_group, minlength=n_groups), out=eptr[1:])
    else:
        pptr = np.array([0, n] if n else [0], np.int64)
        porder = np.arange(n)
        eorder = np.arange(len(e))
        eptr = np.array([0, len(e)] if n else [0], np.int64)
    local = np.empty(n, np.int64)
    local[porder] = np.arange(n) - np.repeat(pptr[:-1], np.diff(pptr))
    ge = local[e[eorder]]
    m_of = np.diff(eptr)
    labels = np.empty((params.n_samples, n), np.int64)
    changed = np.zeros(params.n_samples, np.bool_)
    states_flat = np.empty(params.n_samples * len(e), np.uint8)
    info = np.zeros((n_groups, 4), np.int64)
    ess = np.full(n_groups, np.inf)
    eu, ev = np.ascontiguousarray(ge[:, 0]), np.ascontiguousarray(ge[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        for g in np.flatnonzero(m_of > 0).tolist():
            patches = porder[pptr[g]:pptr[g + 1]]
            sub = p[patches[:, None], patches]  # = p[np.ix_(patches, patches)], contiguous
            # numpy's log, as the per-group kernels always had; non-finite entries (only the
            # diagonal, never used, can be degenerate) are zeroed in the compiled call
            lr = np.log1p(-sub) - np.log(sub)
            if params.pair_logit_scale != 1.0:  # 1.0: the paper's chain, untouched bit for bit
                lr = lr * params.pair_logit_scale
            # as group_seeds(seed, n_groups)[g]; groups without connections need no generator.
            # One compiled call per group: a numba typed list of generators costs more to build
            # than these calls (each unboxes one generator)
            rng = np.random.default_rng(np.random.SeedSequence([int(seed) & _MASK64, g]))
            cftp.sample_group_into(rng, g, params.n_start, params.random_start_p_on,
                                    params.t_max, params.n_ess, params.dedup_every, porder, pptr,
                                    eu, ev, eptr, lr, labels, changed, states_flat, info, ess)
    if n:
        labels = cftp.finish_groups(porder, pptr, eptr, labels, changed, info)
    else:
        labels = np.zeros((params.n_samples, 0), np.int32)
    per_group: list[dict[str, Any]] = []
    states_out: list[np.ndarray] = []
    edges_out: list[np.ndarray] = []
    info_l = info.tolist() if n else []
    ess_l = ess.tolist() if n else []
    for g in range(n_groups):
        m = int(m_of[g])
        c, cftp_T, t, spent = info_l[g]
        per_group.append({"cftp_coalesced": bool(c), "cftp_T": cftp_T, "ess_min": ess_l[g],
                          "n_steps": t, "cftp_steps": spent, "n_edges": m,
                          "patches": porder[pptr[g]:pptr[g + 1]].tolist()})
        states_out.append(states_flat[params.n_samples * eptr[g]:
                                      params.n_samples * eptr[g + 1]].reshape(params.n_samples, m))
        edges_out.append(eorder[eptr[g]:eptr[g + 1]])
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
    """Renumber labels by first appearance per row (``labelling.canonical_rows``)."""
    return canonical_rows(np.ascontiguousarray(labels, dtype=np.int64))
