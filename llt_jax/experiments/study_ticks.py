"""The route study's Hello-tick decisions, batched over the ticks of a chunk and over
flows (:mod:`llt_jax.experiments.study`, ``reroute="on_break"``).

Under ``"on_break"`` a policy's decision at tick k depends on the tick alone (the links
known then and their predictions), and a flow decides only at ticks: at t_start, at the
first tick at or after each break, and at every tick while it has no route. So the
graphs of all ticks of a chunk are laid side by side, tick k's N nodes as the block
``(k - k0) N .. (k - k0 + 1) N - 1``, and one forest
per weighting serves every decision of the chunk: its maximum spanning forest (Boruvka
over the links in merge order, :func:`~llt_jax.routing.forest.maximum_forest`) with
binary-lifting tables (:func:`~llt_jax.routing.forest.tree_lifts`) gives the max-min
value of every (flow, tick) at once, and one adjacency of the chunk's links carries
every weighting for the route searches. The forest of a disjoint union is the union of
the blocks' forests, and the rows keep each tick's own order, so every value and route
is the one a forest of that tick alone gives (ties by row, then node id).

The weightings: the truth at the tick (the oracle's, also the links "hops" knows and the
paired bound): true residual lifetimes down - t_k; ``"llt"`` and ``"let"``: their
predicted residual lifetimes E - t_k (a route is believed alive when its value exceeds
:data:`~llt_jax.experiments.study.EXPIRY_TOL`).

Flows advance in rounds: each round, every flow due in the chunk jumps to its first tick
with a route (from the (flow, tick) value matrix: each tick passed without one is a
route search), all the max-min decisions' routes of the round come from one batched
search (:func:`~llt_jax.experiments.study_routes.block_search`); a flow's next decision
is the first tick at or after its route's break. ``"hops"`` re-decides so often that
its route of every connected (flow, tick) of the chunk comes from one bit-mask search
(:func:`~llt_jax.experiments.study_routes.hop_search`) before the rounds, which read
it. A route's true lifetime at its tick is its links' earliest interval end minus the
tick (each known link's interval holds the tick), read from the links the search used:
what :func:`~llt_jax.experiments.study_views.route_truths` finds, without its search.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..batching import owner_index, run_positions, spans
from . import study_views as views
from ..routing.forest import (LinkAdjacency, adjacency_entries, lifted_lifetime_between,
                              link_lifts)
from .study_routes import adjacency_bits, block_locals, block_search, hop_search

__all__ = ["TICK_POLICIES", "Records", "RouteRows", "route_list", "route_rows", "TickFlows",
           "tick_flows", "decide_chunk"]

#: Policies that decide at Hello ticks only under ``reroute="on_break"``.
TICK_POLICIES = ("llt", "let", "hops", "oracle")


class Records(NamedTuple):
    """A block of route records (the columns of :class:`~llt_jax.experiments.study.RouteStudy`
    for one policy): flow, time, routes (a list of node-id arrays, or
    :class:`RouteRows`), predicted, actual, censored, used, switched, bound (NaN: not
    known yet)."""

    flow: np.ndarray
    time: np.ndarray
    routes: list
    predicted: np.ndarray
    actual: np.ndarray
    censored: np.ndarray
    used: np.ndarray
    switched: np.ndarray
    bound: np.ndarray


class RouteRows(NamedTuple):
    """Routes end to end (a :class:`Records` block's ``routes``, made without a Python
    loop per route): ``length`` (R,) int64 nodes of each route, ``nodes`` (sum of
    ``length``,) int64 their node ids, each route from source to destination."""

    length: np.ndarray
    nodes: np.ndarray


def route_rows(routes) -> RouteRows:
    """A :class:`Records` block's routes (a list of node-id arrays or :class:`RouteRows`)
    as RouteRows (the inverse of :func:`route_list`)."""
    if isinstance(routes, RouteRows):
        return routes
    return RouteRows(np.array([len(r) for r in routes], np.int64),
                     np.concatenate([np.asarray(r, np.int64) for r in routes]) if routes
                     else np.zeros(0, np.int64))


def route_list(routes) -> list:
    """A :class:`Records` block's routes as a list of node-id arrays (from
    :class:`RouteRows`, or the list itself)."""
    if not isinstance(routes, RouteRows):
        return list(routes)
    return np.split(routes.nodes, np.cumsum(routes.length)[:-1]) if routes.length.size else []


class TickFlows(NamedTuple):
    """Per policy, the flows' state between chunks: ``next_tick`` (F,) int64 index of
    each flow's next decision tick (the tick count when it decides no more);
    ``searches`` (F,) int64 route searches so far."""

    next_tick: np.ndarray
    searches: np.ndarray


def tick_flows(f: int) -> TickFlows:
    """The state of f flows before the first tick: all decide at tick 0."""
    return TickFlows(np.zeros(f, np.int64), np.zeros(f, np.int64))


def _weights(truth: views.Truth, ticks, links: views.ChunkLinks, weight: str) -> np.ndarray:
    """Each known link's lifetime at its tick under one weighting (module doc), s."""
    t = ticks[links.k]
    if weight == "oracle":
        return truth.down[links.iv] - t
    return np.maximum((links.e_llt if weight == "llt" else links.e_let) - t, 0.0)


def decide_chunk(truth: views.Truth, ticks: np.ndarray, flows: np.ndarray,
                 links: views.ChunkLinks, k0: int, k1: int, policies, state: dict,
                 rows: dict, *, expiry_tol: float) -> None:
    """Every decision of the tick policies at ticks k0 <= k < k1 (module doc).

    Args:
      truth, ticks: the study's (:mod:`~llt_jax.experiments.study_views`).
      flows: (F, 2) int64 (source, destination).
      links: :func:`~llt_jax.experiments.study_views.chunk_links` of the chunk.
      policies: some of :data:`TICK_POLICIES`.
      state: policy -> :class:`TickFlows`, advanced in place.
      rows: policy -> list of :class:`Records` blocks, appended to.
      expiry_tol: s, a predicted route value at or below it is believed expired.
    """
    n, width = truth.n, k1 - k0
    kinds = ["oracle"] + [p for p in policies if p in ("llt", "let")]
    base = (links.k - k0) * n
    lo, hi = truth.i[links.iv] + base, truth.j[links.iv] + base
    weights = {w: _weights(truth, ticks, links, w) for w in kinds}
    cols = np.arange(width)
    src = flows[:, 0][:, None] + cols * n
    dst = flows[:, 1][:, None] + cols * n
    # the weightings' graphs side by side too (weighting g's nodes shifted by g n width):
    # one forest for them all, each block's forest the one it has alone
    g = np.repeat(np.arange(len(kinds)) * (n * width), lo.size)
    lifts = link_lifts(np.tile(lo, len(kinds)) + g, np.tile(hi, len(kinds)) + g,
                       np.concatenate([weights[w] for w in kinds]), len(kinds) * n * width)
    value = {w: lifted_lifetime_between(lifts, src + q * n * width, dst + q * n * width)
             for q, w in enumerate(kinds)}
    bound = value["oracle"]
    alive = {w: value[w] > (0.0 if w == "oracle" else expiry_tol) for w in kinds}
    adjacency, link = _side_by_side(adjacency_entries(lo, hi, n * width),
                                    [weights[w] for w in kinds], width * n)
    locals_ = block_locals(adjacency, n)
    # a known link's interval holds its tick, so a route's true residual lifetime at the
    # tick is its links' earliest interval end minus the tick (route_truths, looked up)
    link_down = truth.down[links.iv]
    entry_down = link_down[link]
    # a flow decides no earlier than its next tick, which only moves on
    hop_row = _hop_table(truth, flows, links, adjacency,
                         alive["oracle"] & (cols >= state["hops"].next_tick[:, None] - k0),
                         k0, width, link_down) if "hops" in policies else None
    t_end = truth.t_end
    while True:
        batch = []                                # (policy, flows, tick columns, values)
        for p in policies:
            w = p if p in ("llt", "let") else "oracle"
            nxt, searches = state[p]
            due = np.flatnonzero((nxt >= k0) & (nxt < k1))
            if not due.size:
                continue
            first = nxt[due] - k0
            ok = alive[w][due] & (cols >= first[:, None])
            found = ok.any(axis=1)
            at = np.argmax(ok, axis=1)
            searches[due] += np.where(found, at - first + 1, width - first)
            nxt[due[~found]] = k1
            if found.any():
                f, c = due[found], at[found]
                batch.append((p, kinds.index(w), f, c, value[w][f, c]))
        if not batch:
            return
        # one search for every max-min decision of the round, each in its policy's and
        # tick's block; "hops" reads its table
        f = np.concatenate([x[2] for x in batch])
        c = np.concatenate([x[3] for x in batch])
        hop = np.concatenate([np.full(x[2].size, x[0] == "hops") for x in batch])
        first, length = np.empty(f.size), np.empty(f.size, np.int64)
        found = []                                # (queries, their walks, their hops)
        q = np.flatnonzero(~hop)
        if q.size:
            block = (np.concatenate([np.full(x[2].size, x[1]) for x in batch])[q] * width
                     + c[q]) * n
            hops, walk, used = block_search(
                adjacency, flows[f[q], 0] + block, flows[f[q], 1] + block,
                np.concatenate([x[4] for x in batch])[q], block, n, locals_)
            first[q] = np.where(used >= 0, entry_down[used], np.inf).min(
                axis=1, initial=np.inf)
            found.append((q, walk, hops))
        q = np.flatnonzero(hop)
        if q.size:
            table, hop_first, hop_walk, hop_hops = hop_row
            r = table[f[q], c[q]]
            first[q] = hop_first[r]
            found.append((q, hop_walk[r], hop_hops[r]))
        # every route of the round end to end, source to destination, in batch order
        offset = np.zeros(f.size + 1, np.int64)
        for q, _, hops in found:
            length[q] = hops + 1
        np.cumsum(length, out=offset[1:])
        nodes = np.empty(offset[-1], np.int64)
        for q, walk, hops in found:
            row = owner_index(hops + 1)
            step = run_positions(hops + 1, row)
            nodes[spans(offset[q], hops + 1)] = walk[row, hops[row] - step]
        t = ticks[k0 + c]
        lives = np.maximum(first - t, 0.0)
        at = 0
        for p, _, fp, cp, b in batch:
            m = fp.size
            life_p, t_p = lives[at:at + m], t[at:at + m]
            state[p].next_tick[fp] = np.where(
                life_p > 0, np.searchsorted(ticks, t_p + life_p, side="left"), k0 + cp + 1)
            censored = (life_p > 0) & (t_p + life_p >= t_end)
            actual = np.where(censored, t_end - t_p, life_p)
            rows[p].append(Records(fp, t_p, RouteRows(length[at:at + m],
                                                      nodes[offset[at]:offset[at + m]]),
                                   np.full(m, np.nan) if p == "hops" else b, actual,
                                   censored, actual, np.zeros(m, bool), bound[fp, cp]))
            at += m


def _hop_table(truth: views.Truth, flows, links: views.ChunkLinks, adjacency: LinkAdjacency,
               connected, k0: int, width: int, link_down):
    """The "hops" route of every (flow, tick) of the chunk with a route, in one batch of
    :func:`~llt_jax.experiments.study_routes.hop_search` over the oracle's copy of the
    known links (the first ``width`` blocks of ``adjacency``): a hops flow re-decides so
    often that one search of them all costs less than a search per round.

    Returns:
      ``(table, first, walk, hops)``: (F, width) row of each (flow, tick column), -1
      where no route; per row its route's earliest link interval end, s, its walk from
      the destination back (local ids, :func:`~..study_routes.block_search`) and hops.
    """
    n = truth.n
    bits = adjacency_bits(adjacency, n, n * width)
    fq, cq = np.nonzero(connected)
    block = cq * n
    hops, walk = hop_search(bits, flows[fq, 0] + block, flows[fq, 1] + block, block, n)
    # the route's links by (tick, pair), one interval each: chunk_links sorts them so
    key = (links.k - k0) * n * n + truth.key[links.iv]
    order = np.arange(key.size) if np.all(key[1:] > key[:-1]) else np.argsort(key)
    a, z = walk[:, :-1], walk[:, 1:]
    row = order[np.minimum(np.searchsorted(key[order], (cq * n)[:, None] * n
                                           + np.minimum(a, z) * n + np.maximum(a, z)),
                           key.size - 1)]
    on = np.arange(a.shape[1]) < hops[:, None]
    first = np.where(on, link_down[np.where(on, row, 0)], np.inf).min(axis=1,
                                                                      initial=np.inf)
    table = np.full(connected.shape, -1, np.int64)
    table[fq, cq] = np.arange(fq.size)
    return table, first, walk, hops


def _side_by_side(entries, weights, block: int) -> tuple[LinkAdjacency, np.ndarray]:
    """One CSR adjacency of the same links under several weightings, weighting g's copy
    of the nodes shifted by g * block (``entries``:
    :func:`~llt_jax.routing.forest.adjacency_entries`), and each of its entries' link."""
    indptr, neighbour, link = entries
    g = len(weights)
    size = neighbour.size
    return LinkAdjacency(
        np.concatenate([indptr[:-1] + q * size for q in range(g)]
                       + [np.array([g * size], np.int64)]),
        np.concatenate([neighbour.astype(np.int64) + q * block for q in range(g)]),
        np.concatenate([w[link] for w in weights])), np.tile(link, g)
