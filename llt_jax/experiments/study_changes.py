"""The route study's ``reroute="on_change"`` decisions, batched over the decision instants
of a chunk of Hello ticks and over flows (:mod:`llt_jax.experiments.study`: the same
semantics, records and route searches as a simulation one Hello window at a time).

Under ``"on_change"`` a flow of ``"llt"``, ``"let"`` or ``"oracle"`` acts only at
*instants*: Hello ticks (decisions without a route) and trajectory changes (re-evaluating
the route in use, and deciding again at once after a switch); ``"hops"`` only at ticks
(it never switches: fewest hops over the links known then, the oracle's tick block).
What a policy reads at an instant x of the Hello window of tick k is a function of x
alone:

* ``"llt"``, ``"let"``: the links known at tick k weighed by their predicted residual
  lifetimes max(E - t_k, 0), where E is the tick's prediction re-made from both UAVs'
  states at the latest announcement by either end in (t_k, x]
  (:func:`~llt_jax.experiments.study_views.predict_at`); a route's value at x is its
  max-min weight minus (x - t_k);
* ``"oracle"``: the links truly up at x weighed by down - x (also the paired bound of a
  record picked at x).

So every instant of the chunk (its ticks and the distinct change instants) is one block
of N nodes, the blocks laid side by side as in :mod:`llt_jax.experiments.study_ticks`:
one maximum spanning forest per weighting (binary lifts) gives the max-min value of every
(flow, instant) at once, and each link's re-prediction is made once per (link,
announcement) in one batched call per chunk. The flows then advance in rounds: each flow
runs its events (breaks, changes on its route, switches) from the value matrices until it
needs a route, and every route needed in the round comes from one batched search
(:func:`~llt_jax.experiments.study_routes.block_routes`) and one
:func:`~llt_jax.experiments.study_views.route_truths`. Every value is the one a forest of
that instant alone gives (the max-min value does not depend on the forest's ties, and the
fewest-hop search only on the links and their weights).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import study_views as views
from ..routing.forest import LinkAdjacency, adjacency_entries, lifted_lifetime_between, link_lifts
from .study_routes import block_locals, block_routes
from .study_ticks import TickFlows, decide_chunk

__all__ = ["CHANGE_POLICIES", "ChangeFlow", "change_flows", "decide_changes",
           "next_change", "tick_time"]

#: Policies whose on_change decisions run here (the instant oracle keeps its own window
#: loop). "hops" never switches: it decides at ticks on the oracle's tick blocks (the
#: links known then), fewest hops.
CHANGE_POLICIES = ("llt", "let", "hops", "oracle")


class ChangeFlow:
    """State of one flow under one policy between rounds: with ``route`` None it decides
    at ``t``; otherwise the route in use was last evaluated at ``t`` and breaks at
    ``death`` (its record is ``row``). ``searches``: decisions made without a route."""

    __slots__ = ("t", "route", "death", "row", "searches")

    def __init__(self, t):
        self.t, self.route, self.death, self.row, self.searches = t, None, math.inf, -1, 0


def change_flows(f: int, t_start: float) -> list:
    """The state of f flows before the first tick: all decide at t_start."""
    return [ChangeFlow(t_start) for _ in range(f)]


class _Blocks(NamedTuple):
    """The instants of a chunk and what each weighting gives there.

    Attributes:
      x: (B,) s, the instants (ticks and change instants), sorted, distinct.
      k: (B,) their tick (the latest t_k <= x).
      value: weighting -> (F, B) max-min value of each flow at each instant.
      adjacency: (LinkAdjacency, its block locals) of every searched weighting's blocks
        side by side, weighting g's block b as block g * B + b; slot: weighting -> g.
      e: "llt"/"let" -> (M,) absolute expiries of the known links of every block, block b
        at rows ``start[b]:start[b + 1]`` in the order of its tick's chunk rows.
      start: (B + 1,) block offsets into ``e``; first: (B,) chunk row of block b's first
        link; lookup: (R,) sorted keys k * N**2 + i * N + j of the chunk's link rows.
    """

    x: np.ndarray
    k: np.ndarray
    value: dict
    adjacency: tuple
    slot: dict
    e: dict
    start: np.ndarray
    first: np.ndarray
    lookup: np.ndarray


def _side_by_side(parts, blocks: int, n: int):
    """(LinkAdjacency, block locals) of the weightings' links (``parts``: (lo, hi, w)
    numbered block by block), weighting g's blocks shifted by g * blocks."""
    shift = [g * blocks * n for g in range(len(parts))]
    lo = np.concatenate([x[0] + o for x, o in zip(parts, shift)])
    hi = np.concatenate([x[1] + o for x, o in zip(parts, shift)])
    w = np.concatenate([x[2] for x in parts])
    indptr, neighbour, link = adjacency_entries(lo, hi, len(parts) * blocks * n)
    adj = LinkAdjacency(indptr, neighbour, w[link])
    return adj, block_locals(adj, n)


def _announced(sim, x: np.ndarray, k: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Per link row (block b's i, j), the latest announcement by either end in
    (t_k, x] (-inf when none): ``at`` of each row, blocks concatenated."""
    n = sim.truth.n
    out = []
    lo = np.searchsorted(sim.change_t, sim.ticks[k], side="right")
    hi = np.searchsorted(sim.change_t, x, side="right")
    for b in range(x.size):
        ib, jb = i[b], j[b]
        if hi[b] == lo[b]:
            out.append(np.full(ib.size, -np.inf))
            continue
        last = np.full(n, -np.inf)
        np.maximum.at(last, sim.change_u[lo[b]:hi[b]], sim.change_t[lo[b]:hi[b]])
        out.append(np.maximum(last[ib], last[jb]))
    return out


def _blocks(sim, links: views.ChunkLinks, k0: int, k1: int, policies) -> _Blocks:
    """Every instant of ticks k0 <= k < k1 and its values (module doc)."""
    truth, ticks, n = sim.truth, sim.ticks, sim.truth.n
    t0, t1 = ticks[k0], tick_time(sim, k1)
    c = sim.change_t[(sim.change_t >= t0) & (sim.change_t < t1)]
    x = np.unique(np.r_[ticks[k0:k1], c])
    k = views.tick_of(ticks, x)
    row_lo = np.searchsorted(links.k, k, side="left")
    row_hi = np.searchsorted(links.k, k, side="right")
    count = row_hi - row_lo
    start = np.r_[0, np.cumsum(count)].astype(np.int64)
    rows = np.repeat(row_lo - start[:-1], count) + np.arange(start[-1])   # chunk rows
    blk = np.repeat(np.arange(x.size), count)
    iv = links.iv[rows]
    i, j = truth.i[iv], truth.j[iv]
    value, parts, e = {}, {}, {}
    src = sim.flows[:, 0][:, None] + np.arange(x.size) * n
    dst = sim.flows[:, 1][:, None] + np.arange(x.size) * n
    base = blk * n
    # the predicting policies: the tick's rows, re-predicted at announcements
    wanted = [p for p in ("llt", "let") if p in policies]
    if wanted:
        at = np.concatenate(_announced(sim, x, k, np.split(i, start[1:-1]),
                                       np.split(j, start[1:-1]))) if x.size else np.zeros(0)
        redo = np.flatnonzero(at > -np.inf)
        # one prediction per (link row of the chunk, announcement)
        pair, inverse = np.unique(np.stack([rows[redo].astype(np.float64), at[redo]], 1),
                                  axis=0, return_inverse=True)
        pr = pair[:, 0].astype(np.int64)
        for p in wanted:
            tick_e = links.e_llt if p == "llt" else links.e_let
            eb = tick_e[rows].copy()
            if pr.size:
                made = views.predict_at(sim.plan, sim.ranges, truth.i[links.iv[pr]],
                                        truth.j[links.iv[pr]], pair[:, 1], p,
                                        horizon=sim.horizon, tol=sim.tol)
                eb[redo] = made[inverse.reshape(-1)]
            w = np.maximum(eb - ticks[k][blk], 0.0)
            value[p] = lifted_lifetime_between(link_lifts(i + base, j + base, w, n * x.size),
                                               src, dst)
            parts[p] = (i + base, j + base, w)
            e[p] = eb
    # the oracle's: the links truly up at each instant, weighed by down - x
    near = np.flatnonzero((truth.up < t1) & (truth.down > t0))   # the chunk's intervals
    n_up, n_down = truth.up[near], truth.down[near]
    up = [near[(n_up <= xb) & (n_down > xb)] for xb in x]
    cnt = np.array([u.size for u in up], np.int64)
    ob = np.repeat(np.arange(x.size), cnt)
    up = np.concatenate(up) if up else np.zeros(0, np.int64)
    oi, oj = truth.i[up] + ob * n, truth.j[up] + ob * n
    w = truth.down[up] - x[ob]
    value["oracle"] = lifted_lifetime_between(link_lifts(oi, oj, w, n * x.size), src, dst)
    if "oracle" in policies:
        parts["oracle"] = (oi, oj, w)
    lookup = links.k * (n * n) + truth.key[links.iv]
    slot = {p: g for g, p in enumerate(parts)}
    return _Blocks(x, k, value, _side_by_side(list(parts.values()), x.size, n), slot, e,
                   start, row_lo, lookup)


def _predicted_now(sim, blocks: _Blocks, policy: str, b: np.ndarray, route,
                   t: np.ndarray) -> np.ndarray:
    """Predicted residual lifetimes at instants t (blocks b) of the route in use: its
    least expiry as the policy knows it then (a link not known at the tick: expired)."""
    n = sim.truth.n
    lo, hi = np.minimum(route[:-1], route[1:]), np.maximum(route[:-1], route[1:])
    key = blocks.k[b][:, None] * (n * n) + (lo * n + hi)[None, :]
    lk = blocks.lookup
    pos = np.minimum(np.searchsorted(lk, key), max(lk.size - 1, 0))
    known = lk[pos] == key if lk.size else np.zeros(key.shape, bool)
    at = (blocks.start[b] - blocks.first[b])[:, None] + pos
    e = blocks.e[policy]
    return np.min(np.where(known, e[np.where(known, at, 0)], t[:, None]), axis=1) - t


def next_change(sim, policy: str, route, t: float) -> float:
    """The next trajectory change after t that the policy re-evaluates at: of a UAV on its
    route; the oracles, any UAV's (their bound covers every decision instant)."""
    if policy in ("oracle", "oracle_instant"):
        k = int(np.searchsorted(sim.change_t, t, side="right"))
        return float(sim.change_t[k]) if k < sim.change_t.size else math.inf
    c = sim.change_pad[route]
    return float(np.min(np.where(c > t, c, math.inf)))


def _tick_at_or_after(sim, t: float) -> float:
    """The first Hello tick at or after t (t_end when none is left)."""
    k = int(np.searchsorted(sim.ticks, t, side="left"))
    return float(sim.ticks[k]) if k < sim.ticks.size else sim.truth.t_end


def tick_time(sim, k: int) -> float:
    """t_k, s, or t_end past the last tick (the end of the Hello window of tick k - 1)."""
    return float(sim.ticks[k]) if k < sim.ticks.size else sim.truth.t_end


def _instants(sim, policy: str, route, t: float, until: float) -> np.ndarray:
    """The instants in (t, until) the policy re-evaluates its route at: the trajectory
    changes of a UAV on the route (the oracle: of any UAV), sorted (an instant of two
    UAVs' changes twice: the same evaluation, so no dedup)."""
    if policy == "oracle":
        lo = np.searchsorted(sim.change_t, t, side="right")
        return sim.change_t[lo:np.searchsorted(sim.change_t, until, side="left")]
    c = sim.change_pad[route].reshape(-1)
    return np.sort(c[(c > t) & (c < until)])


def _step(sim, blocks: _Blocks, policy: str, f: int, fl: ChangeFlow, rows: list, t1: float,
          expiry_tol: float):
    """Run flow f until it needs a route (returns (instant, threshold, predicted)) or
    reaches t1 (returns None). The route in use is re-evaluated at all its instants
    before its break and t1 at once (the first that finds a better route switches)."""
    value = blocks.value[policy]
    while True:
        if fl.route is None:
            if fl.t >= t1:
                return None
            fl.searches += 1
            b = int(np.searchsorted(blocks.x, fl.t))
            raw = float(value[f, b])
            k = int(blocks.k[b])
            if policy == "oracle":
                pred, ok = raw, raw > 0
            else:
                pred = raw - (fl.t - float(sim.ticks[k]))
                ok = pred > expiry_tol
            if ok:
                return b, raw, pred
            fl.t = tick_time(sim, k + 1)            # the retry time
            continue
        c = _instants(sim, policy, fl.route, fl.t, min(fl.death, t1))
        b = np.searchsorted(blocks.x, c)
        if policy == "oracle":
            better = value[f, b] > fl.death - c
        else:
            best = value[f, b] - (c - sim.ticks[blocks.k[b]])
            better = best > expiry_tol
            if better.any():
                better &= _predicted_now(sim, blocks, policy, b, fl.route, c) < best
        if better.any():
            # switch: decide again at once
            fl.t = float(c[np.argmax(better)])
            rec = rows[fl.row]
            rec[6], rec[7] = fl.t - rec[1], True
            fl.route = None
            continue
        if fl.death >= t1:                          # still in use at the chunk's end
            if c.size:
                fl.t = float(c[-1])
            return None
        fl.t = _tick_at_or_after(sim, fl.death)     # the route breaks
        fl.route = None


def decide_changes(sim, links: views.ChunkLinks, k0: int, k1: int, policies, state: dict,
                   rows: dict, *, expiry_tol: float) -> None:
    """Every on_change decision of ``policies`` (some of :data:`CHANGE_POLICIES`) in the
    Hello windows of ticks k0 <= k < k1 (module doc).

    Args:
      sim: the study's simulation context (:class:`llt_jax.experiments.study._Sim`, with
        ``change_pad``: (N, S) each UAV's change times inside the window, inf padded).
      links: :func:`~llt_jax.experiments.study_views.chunk_links` of the chunk.
      state: policy -> list of :class:`ChangeFlow`, advanced in place.
      rows: policy -> list of record rows ``[flow, time, route, predicted, actual,
        censored, used, switched, bound]``, appended to.
      expiry_tol: s, a predicted route value at or below it is believed expired.
    """
    if "hops" in policies:
        _decide_hops(sim, links, k0, k1, state["hops"], rows["hops"], expiry_tol)
        policies = [p for p in policies if p != "hops"]
        if not policies:
            return
    blocks = _blocks(sim, links, k0, k1, policies)
    truth, n = sim.truth, sim.truth.n
    t1 = tick_time(sim, k1)
    bound = blocks.value["oracle"]
    adj, locals_ = blocks.adjacency
    # rounds: every policy's flows up to their next search (a flow that reached t1 is
    # done with the chunk)
    going = [(p, f) for p in policies for f in range(len(state[p]))]
    while True:
        due = [(p, f) + got for p, f in going
               if (got := _step(sim, blocks, p, f, state[p][f], rows[p], t1, expiry_tol))
               is not None]
        if not due:
            return
        going = [d[:2] for d in due]
        f = np.array([d[1] for d in due], np.int64)
        b = np.array([d[2] for d in due], np.int64)
        base = (np.array([blocks.slot[d[0]] for d in due], np.int64) * blocks.x.size + b) * n
        routes = block_routes(adj, sim.flows[f, 0] + base, sim.flows[f, 1] + base,
                              np.array([d[3] for d in due]), base, n, locals_)
        routes = [r - o for r, o in zip(routes, base)]
        t = blocks.x[b]
        lives = views.route_truths(truth, routes, t)
        for q, (p, fq, bq, _, pred) in enumerate(due):
            fl, life, tq = state[p][fq], float(lives[q]), float(t[q])
            censored = life > 0 and tq + life >= truth.t_end
            actual = truth.t_end - tq if censored else life
            rows[p].append([fq, tq, routes[q], pred, actual, censored, actual, False,
                            float(bound[fq, bq])])
            if life > 0:
                fl.route, fl.death, fl.row = routes[q], tq + life, len(rows[p]) - 1
            else:                                   # dead on arrival: wait for news
                fl.t = tick_time(sim, int(blocks.k[bq]) + 1)


def _decide_hops(sim, links: views.ChunkLinks, k0: int, k1: int, flows: list, rows: list,
                 expiry_tol: float) -> None:
    """The "hops" decisions of ticks k0 <= k < k1: it never switches, so on_change gives
    it the decisions of on_break (at ticks only, the links known then), made by
    :func:`~llt_jax.experiments.study_ticks.decide_chunk` (its bit-mask fewest-hop
    search of every connected (flow, tick)). ``flows``: its :class:`ChangeFlow` list, each
    held between chunks as ``t`` = its next decision tick (no route kept: nothing is
    re-evaluated); ``rows`` appended to."""
    nxt = np.searchsorted(sim.ticks, [fl.t for fl in flows], side="left")
    state = {"hops": TickFlows(nxt, np.array([fl.searches for fl in flows], np.int64))}
    got = {"hops": []}
    decide_chunk(sim.truth, sim.ticks, sim.flows, links, k0, k1, ["hops"], state, got,
                 expiry_tol=expiry_tol)
    for fl, k, s in zip(flows, state["hops"].next_tick.tolist(),
                        state["hops"].searches.tolist()):
        fl.t, fl.searches = tick_time(sim, k), s
    for r in got["hops"]:
        rows.extend([f, t, route, p, a, c, u, sw, b] for f, t, route, p, a, c, u, sw, b in
                    zip(r.flow.tolist(), r.time.tolist(), r.routes, r.predicted.tolist(),
                        r.actual.tolist(), r.censored.tolist(), r.used.tolist(),
                        r.switched.tolist(), r.bound.tolist()))
